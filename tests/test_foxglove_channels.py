"""The per-frame encoders of :mod:`handsyn.link.channels` write exactly the bytes of the general ones (mcap_ros2's
CDR encoder of the ROS 2 definitions, ``json.dumps`` of the Foxglove dicts), and :class:`RobotFrames`' link poses
are MuJoCo's."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")

from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from handsyn.link import channels as ch  # noqa: E402
from handsyn.link.robot_frames import RobotFrames  # noqa: E402

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def frames() -> RobotFrames:
    return RobotFrames("mitra")


def _decode(topic: str, data: bytes):
    spec = ch.CHANNELS[topic]
    schema = Schema(id=1, name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data)
    dec = DecoderFactory().decoder_for("cdr", schema)
    return dec(data)


@pytest.mark.parametrize("stamp_ns", [0, 1, 1_766_000_000_123_456_789, 2**31 * 10**9 - 1])
def test_tf_template_is_the_general_encoding(frames, stamp_ns):
    cmd = RNG.uniform(frames.spec.lower, frames.spec.upper)
    t, q = frames.transforms(cmd)
    fast = ch.TFEncoder(frames.parents, frames.children).encode(t, q, stamp_ns)
    general = ch.encoder(ch.CHANNELS[ch.TF])(ch.tf_msg(frames.parents, frames.children, t, q, stamp_ns))
    assert fast == general
    msg = _decode(ch.TF, fast)
    assert [x.child_frame_id for x in msg.transforms] == frames.children
    assert msg.transforms[3].transform.rotation.w == pytest.approx(q[3, 3], abs=0)
    assert msg.transforms[0].header.stamp.nanosec == stamp_ns % 10**9


def test_joint_state_template_is_the_general_encoding(frames):
    q = frames.joint_positions(RNG.uniform(frames.spec.lower, frames.spec.upper))
    fast = ch.JointStateEncoder(frames.joint_names, "mitra").encode(q, 123_456_789_012)
    general = ch.encoder(ch.CHANNELS[ch.JOINT_STATES])(ch.joint_state_msg(frames.joint_names, q, 123_456_789_012,
                                                                          "mitra"))
    assert fast == general
    with pytest.raises(ValueError, match="expected 14 joint positions"):
        ch.JointStateEncoder(frames.joint_names).encode(q[:3], 0)


@pytest.mark.parametrize("label", ["", "Right: open_palm", 'quote " and \\ and \u00e9'])
def test_landmarks_template_is_json_dumps(label):
    lm = RNG.normal(0, 0.04, size=(21, 3))
    fast = ch.landmarks_json(lm, 1_766_000_000_000_000_001, label)
    assert json.loads(fast) == ch.landmarks_msg(lm, 1_766_000_000_000_000_001, label)
    assert fast == json.dumps(ch.landmarks_msg(lm, 1_766_000_000_000_000_001, label), separators=(",", ":")).encode()
    gone = json.loads(ch.landmarks_json(None, 5))
    assert gone["entities"] == [] and gone["deletions"][0]["id"] == "hand"


def test_a_non_finite_hand_is_deleted_not_written(frames):
    enc = ch.FrameEncoder(frames.spec.joints, "mitra", frames)
    lm = np.full((21, 3), np.nan)
    (topic, data), (_, gesture) = enc.hand(lm, "fist", "Left", 7)
    assert topic == ch.LANDMARKS and json.loads(data)["entities"] == []
    assert json.loads(gesture)["hand"] is False


def test_link_poses_are_mujocos(frames):
    import mujoco

    cmd = RNG.uniform(frames.spec.lower, frames.spec.upper)
    t, q = frames.transforms(cmd)
    m = frames.model
    d = mujoco.MjData(m)
    d.qpos[:] = frames.kin.qpos(cmd)
    mujoco.mj_kinematics(m, d)
    world = {"world": (np.zeros(3), np.eye(3))}
    for parent, child, ti, qi in zip(frames.parents, frames.children, t, q):
        p, r = world[parent]
        rm = np.empty(9)
        mujoco.mju_quat2Mat(rm, np.array([qi[3], *qi[:3]]))
        world[child] = (p + r @ ti, r @ rm.reshape(3, 3))
    for b in range(1, m.nbody):
        p, r = world[frames.body_names[b]]
        np.testing.assert_allclose(p, d.xpos[b], atol=1e-12)
        np.testing.assert_allclose(r, d.xmat[b].reshape(3, 3), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_a_mesh_hand_is_drawn_from_its_own_triangles():
    """A Menagerie hand (Allegro: 21 meshes): each mesh one triangle list, vertices shared through indices."""
    import os

    from handsyn.errors import InputError

    if not os.environ.get("HANDSYN_ROBOT_MODELS"):
        pytest.skip("$HANDSYN_ROBOT_MODELS is not set (the Menagerie hand models, ../shared/data/robot_hands)")
    try:
        frames = RobotFrames("allegro")
    except InputError as exc:
        pytest.skip(f"no Allegro MJCF: {exc}")
    m = frames.model
    scene = ch.robot_scene_msg(frames.geoms(), 0, "allegro")
    lists = [t for e in scene["entities"] for t in e["triangles"]]
    visible = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and m.geom_group[g] <= 2]
    assert len(lists) == len(visible) == 21
    assert sum(len(t["indices"]) for t in lists) == 3 * sum(int(m.mesh_facenum[m.geom_dataid[g]]) for g in visible)
    for t in lists:
        assert max(t["indices"]) < len(t["points"]) and len(t["indices"]) % 3 == 0
    assert len(json.dumps(scene)) < 2_000_000
