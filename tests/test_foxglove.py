"""``handsyn run --foxglove`` and the MCAP recording's Foxglove channels, checked from outside.

One live run on the bundled video feeds a :class:`FoxgloveSink` and records an MCAP. A real WebSocket client
(``websockets``, subprotocol ``foxglove.sdk.v1``, the successor of ``foxglove.websocket.v1`` that foxglove-sdk
0.30 speaks) subscribes to every channel and decodes it with the ``mcap_ros2`` CDR decoder or JSON; the MCAP is read
back with the ``mcap`` package's reader. The link poses of ``/tf`` are checked against MuJoCo's own forward
kinematics of the ``/joint_states`` positions, the scene against the MJCF's geoms.
"""
from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from collections import Counter
from typing import Any

import numpy as np
import pytest

pytest.importorskip("foxglove")
import websockets  # noqa: E402  (the test extra)

from mcap.reader import make_reader  # noqa: E402
from mcap.records import Schema  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from handsyn.cli.main import main  # noqa: E402
from handsyn.demo import media_path  # noqa: E402
from handsyn.errors import InputError  # noqa: E402
from handsyn.live import FoxgloveSink, parse_address  # noqa: E402
from handsyn.robots import load_robot, resolve_mjcf  # noqa: E402
from handsyn.runtime import LoopConfig, run_loop  # noqa: E402

from handsyn.mujoco_gl import configure_gl  # noqa: E402

configure_gl()
import mujoco  # noqa: E402

TOPICS = {"/joint_states", "/handsyn/joint_command", "/tf", "/robot_description", "/robot_scene",
          "/hand/landmarks", "/hand/gesture"}
N_FRAMES = 45


# ---- the address -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, want", [(None, ("127.0.0.1", 8765)), ("", ("127.0.0.1", 8765)),
                                        ("9000", ("127.0.0.1", 9000)), ("localhost:0", ("localhost", 0)),
                                        ("127.0.0.2:8765", ("127.0.0.2", 8765)), ("[::1]:8765", ("::1", 8765))])
def test_parse_address(text, want):
    assert parse_address(text) == want


@pytest.mark.parametrize("text, says", [("0.0.0.0:8765", "not a loopback"), ("8.8.8.8:1", "no authentication"),
                                        ("host:port", "give PORT"), ("99999", "not in 0..65535"),
                                        (":80", "give PORT"), ("127.0.0.1:8765:1", "give PORT"),
                                        ("[::1" + "1" * 70 + "]:1", "not an IPv6 address"),
                                        ("a" * 64 + ":1", "not a host name")])
def test_parse_address_refuses(text, says):
    with pytest.raises(InputError, match=says):
        parse_address(text)


def test_cli_refuses_a_network_address_before_starting(capsys):
    rc = main(["run", "--source", str(media_path("human_hand_video.mp4")), "--foxglove", "0.0.0.0:8765"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "not a loopback address" in err and "ssh -L" in err


# ---- one live run, watched by a WebSocket client and recorded --------------------------------------------------
async def _watch(url: str, done: threading.Event, out: dict[str, Any]) -> None:
    """Connect (retrying until the server is up), subscribe to everything advertised, collect until the run ends."""
    ws = None
    for _ in range(300):
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                          max_size=None)
            break
        except OSError:
            await asyncio.sleep(0.05)
    assert ws is not None, f"no server at {url}"
    out["subprotocol"] = ws.subprotocol
    channels: dict[int, dict[str, Any]] = {}
    subs: dict[int, int] = {}
    out["messages"] = messages = []
    async with ws:
        while True:
            try:
                raw = await asyncio.wait_for(ws.recv(), 0.5)
            except asyncio.TimeoutError:
                if done.is_set():
                    return
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(raw, str):
                msg = json.loads(raw)
                out.setdefault("ops", []).append(msg["op"])
                if msg["op"] == "advertise":
                    new = []
                    for c in msg["channels"]:
                        channels[c["id"]] = c
                        subs[len(subs)] = c["id"]
                        new.append({"id": len(subs) - 1, "channelId": c["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            opcode, sub_id, log_time = struct.unpack_from("<BIQ", raw)
            if opcode == 1:   # message data
                messages.append((channels[subs[sub_id]], log_time, bytes(raw[13:])))
    out["channels"] = channels


def _decode(channel: dict[str, Any], payload: bytes, factory: DecoderFactory) -> Any:
    if channel["encoding"] == "json":
        return json.loads(payload)
    schema = Schema(id=channel["id"], name=channel["schemaName"], encoding=channel["schemaEncoding"],
                    data=channel["schema"].encode())
    decoder = factory.decoder_for(channel["encoding"], schema)
    assert decoder is not None, channel
    return decoder(payload)


def watch_run(loop: Any, cfg: Any, sink: Any) -> dict[str, Any]:
    """Run ``loop(cfg)`` in a thread while a websocket client watches ``sink`` (a FoxgloveSink in ``cfg.sinks``);
    returns the loop's report, what the client saw, and its messages decoded by topic ((log time, message))."""
    from mcap_ros2.decoder import DecoderFactory

    result: dict[str, Any] = {}
    done = threading.Event()

    def run() -> None:
        try:
            result["report"] = loop(cfg)
        except BaseException as exc:   # surfaced by the assertions below
            result["error"] = exc
        finally:
            done.set()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    while not sink.url and not done.is_set():
        time.sleep(0.01)
    seen: dict[str, Any] = {}
    if sink.url:
        asyncio.run(_watch(sink.url, done, seen))
    thread.join(timeout=120)
    assert "error" not in result, result.get("error")
    factory = DecoderFactory()
    by_topic: dict[str, list[tuple[int, Any]]] = {}
    for channel, log_time, payload in seen.get("messages", []):
        by_topic.setdefault(channel["topic"], []).append((log_time, _decode(channel, payload, factory)))
    return {"report": result["report"], "seen": seen, "by_topic": by_topic}


@pytest.fixture(scope="module")
def live_run(tmp_path_factory) -> dict[str, Any]:
    mcap = tmp_path_factory.mktemp("foxglove") / "run.mcap"
    sink = FoxgloveSink(port=0)
    cfg = LoopConfig(source=str(media_path("human_hand_video.mp4")), robot="mitra", max_frames=N_FRAMES,
                     realtime=True, record=mcap, sinks=[sink])
    return {**watch_run(run_loop, cfg, sink), "mcap": mcap}


def _mjcf_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(resolve_mjcf(load_robot("mitra"))))


def _world_poses(tf_transforms: list[Any]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World (position, rotation matrix) of every frame, composing the parent -> child transforms."""
    edges = {t.child_frame_id: t for t in tf_transforms}
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = {"world": (np.zeros(3), np.eye(3))}

    def pose(frame: str) -> tuple[np.ndarray, np.ndarray]:
        if frame not in poses:
            t = edges[frame]
            p, r = pose(t.header.frame_id)
            q = t.transform.rotation
            m = np.empty(9)
            mujoco.mju_quat2Mat(m, np.array([q.w, q.x, q.y, q.z]))
            tr = t.transform.translation
            poses[frame] = (p + r @ np.array([tr.x, tr.y, tr.z]), r @ m.reshape(3, 3))
        return poses[frame]

    for child in edges:
        pose(child)
    return poses


def _check_tf_matches_mujoco(joint_states: Any, tf: Any, model: mujoco.MjModel) -> float:
    """Largest distance (m) between a body's /tf-composed world position and MuJoCo's at /joint_states."""
    data = mujoco.MjData(model)
    for name, q in zip(joint_states.name, joint_states.position):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q
    mujoco.mj_kinematics(model, data)
    poses = _world_poses(tf.transforms)
    err = 0.0
    for b in range(1, model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        p, r = poses[name]
        err = max(err, float(np.linalg.norm(p - data.xpos[b])), float(np.abs(r - data.xmat[b].reshape(3, 3)).max()))
    return err


@pytest.mark.slow
def test_a_websocket_client_decodes_every_channel_of_a_live_run(live_run):
    seen, by_topic, report = live_run["seen"], live_run["by_topic"], live_run["report"]
    assert seen["subprotocol"] == "foxglove.sdk.v1"
    assert {"serverInfo", "advertise"} <= set(seen["ops"])
    assert set(by_topic) == TOPICS
    sink_rep = report["sinks"]["foxglove"]
    assert sink_rep["errors"] == 0 and sink_rep["clients"] >= 1
    assert sink_rep["handled"] + sink_rep["dropped"] == sink_rep["published"] == N_FRAMES
    model, spec = _mjcf_model(), load_robot("mitra")
    joints = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, model.nbody)}

    cmds = [m for _, m in by_topic["/handsyn/joint_command"]]
    assert all(list(m.name) == list(spec.joints) for m in cmds)
    positions = np.array([m.position for m in cmds])
    assert np.all(positions >= spec.lower - 1e-9) and np.all(positions <= spec.upper + 1e-9)
    assert np.ptp(positions, axis=0).max() > 0.05            # the robot moved during the run

    states = {t: m for t, m in by_topic["/joint_states"]}
    assert all(list(m.name) == joints for m in states.values())
    tfs = {t: m for t, m in by_topic["/tf"]}
    assert {t.child_frame_id for m in tfs.values() for t in m.transforms} == bodies | {"hand"}
    common = sorted(set(states) & set(tfs))
    assert len(common) >= 5
    worst = max(_check_tf_matches_mujoco(states[t], tfs[t], model) for t in common)
    assert worst < 1e-6, f"/tf disagrees with MuJoCo's kinematics of /joint_states by {worst}"

    desc = by_topic["/robot_description"][0][1].data
    assert desc.lstrip().startswith("<!--") or "<mujoco" in desc
    scene = by_topic["/robot_scene"][0][1]
    _check_scene(scene, model)

    marks = [m for _, m in by_topic["/hand/landmarks"] if m["entities"]]
    assert marks, "no hand drawn"
    e = marks[-1]["entities"][0]
    assert e["frame_id"] == "hand" and len(e["spheres"]) == 21
    pts = np.array([[s["pose"]["position"][k] for k in "xyz"] for s in e["spheres"]])
    assert np.isfinite(pts).all() and 0.05 < np.linalg.norm(pts.max(0) - pts.min(0)) < 0.4   # a hand, in metres
    gestures = {m["gesture"] for _, m in by_topic["/hand/gesture"] if m["hand"]}
    assert gestures and gestures <= set(report["gestures"]) | {""}


def _check_scene(scene: dict[str, Any], model: mujoco.MjModel) -> None:
    """One entity per body with visible geoms, locked to the body's frame, one primitive per geom."""
    want: dict[str, int] = {}
    for g in range(model.ngeom):
        b = model.geom_bodyid[g]
        if b > 0 and model.geom_group[g] <= 2:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            # a capsule is drawn as a cylinder and two spheres
            want[name] = want.get(name, 0) + (3 if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE else 1)
    got = {e["frame_id"]: sum(len(e[k]) for k in ("cubes", "spheres", "cylinders", "triangles"))
           for e in scene["entities"]}
    assert got == want
    assert all(e["frame_locked"] for e in scene["entities"])


@pytest.mark.slow
def test_the_recording_opens_with_an_independent_reader(live_run):
    report, mcap = live_run["report"], live_run["mcap"]
    model = _mjcf_model()
    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {"/joint_states": "sensor_msgs/msg/JointState",
                          "/handsyn/joint_command": "sensor_msgs/msg/JointState",
                          "/tf": "tf2_msgs/msg/TFMessage", "/robot_description": "std_msgs/msg/String",
                          "/robot_scene": "foxglove.SceneUpdate", "/hand/landmarks": "foxglove.SceneUpdate",
                          "/hand/gesture": "handsyn.Gesture"}
        counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
        assert counts["/tf"] == counts["/joint_states"] == counts["/handsyn/joint_command"] == report["recorded"]
        assert counts["/hand/landmarks"] == counts["/hand/gesture"] == report["frames_with_hand"]
        assert counts["/robot_scene"] == counts["/robot_description"] == 1
        ros: dict[str, dict[int, Any]] = {}
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=["/joint_states", "/tf"]):
            ros.setdefault(channel.topic, {})[message.log_time] = decoded
        json_msgs: dict[str, list[Any]] = {}
        for _schema, channel, message in reader.iter_messages(topics=["/robot_scene", "/hand/landmarks",
                                                                      "/hand/gesture"]):
            assert channel.message_encoding == "json"
            json_msgs.setdefault(channel.topic, []).append(json.loads(message.data))
    worst = max(_check_tf_matches_mujoco(ros["/joint_states"][t], ros["/tf"][t], model) for t in ros["/tf"])
    assert worst < 1e-6
    _check_scene(json_msgs["/robot_scene"][0], model)
    assert all(len(m["entities"][0]["spheres"]) == 21 for m in json_msgs["/hand/landmarks"])
    named = Counter(m["gesture"] for m in json_msgs["/hand/gesture"] if m["gesture"])
    assert named == Counter(report["gestures"])          # the gesture of every frame, as the run counted them


@pytest.mark.slow
def test_old_readers_still_read_the_commands(live_run):
    from handsyn.link import read_joint_states

    report = live_run["report"]
    msgs = read_joint_states(live_run["mcap"])
    assert len(msgs) == report["recorded"]
    assert all(m["name"] == list(load_robot("mitra").joints) and m["frame_id"] == "mitra" for m in msgs)
    every = read_joint_states(live_run["mcap"], topic=None)   # both JointState channels, nothing else
    assert len(every) == 2 * report["recorded"]


def test_layout_names_the_published_topics():
    """The shipped layout draws the robot and the hand in its 3-D panel and reads only topics a run publishes."""
    from importlib.resources import files

    from handsyn.link.channels import CHANNELS

    layout = json.loads((files("handsyn") / "data" / "foxglove" / "handsyn_layout.json").read_text())
    panels = layout["configById"]
    three_d = panels["3D!handsyn"]
    assert {"/robot_scene", "/hand/landmarks"} <= {t for t, v in three_d["topics"].items() if v["visible"]}
    assert set(three_d["topics"]) <= set(CHANNELS)
    paths = [panels["Indicator!gesture"]["path"], panels["RawMessages!gesture"]["topicPath"],
             *(p["value"] for p in panels["Plot!commands"]["paths"])]
    assert {p.split(".")[0] for p in paths} <= set(CHANNELS)

    def leaves(node):   # the panels the split tree shows
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
