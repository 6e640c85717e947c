"""The arm loop's live outputs and command link (issue 23): the composed arm + hand model written out as one MJCF
file is the model the loop controls; a Foxglove client sees every arm and hand joint and the whole chain's /tf; the
MCAP carries the same channels; the browser view draws the arm robot; ``--link`` sends every arm and hand joint
over a real socket to ``handsyn robots serve ARM_HAND_ROBOT``, which keeps its safety (limits, stale stream -> safe
posture, no network bind without a token)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import FIXTURES, one_error_line, shared_path
from test_arm_loop import _standing

from handsyn.body.skeletons import KINECT_V1_JOINTS, SkeletonSet, write_skeleton_npz
from handsyn.cli.main import main
from handsyn.link import CommandClient, CommandServer, LogBackend, read_joint_states
from handsyn.link.thread import ServerThread
from handsyn.robots import MODELS_ENV
from handsyn.robots.arm_hand import composed_robot, compose_model, write_composed
from handsyn.robots.arm_hand_spec import load_arm_hand
from handsyn.robots.kinematics import RobotKinematics
from handsyn.runtime.arm_loop import ArmLoopConfig, run_arm_loop

from handsyn.mujoco_gl import configure_gl  # noqa: E402

configure_gl()
import mujoco  # noqa: E402

ARM6_MITRA = FIXTURES / "robots" / "arm6" / "arm6_mitra.yaml"
SRC = Path(__file__).resolve().parents[1] / "src"


def _skeleton(tmp_path: Path, n: int = 45) -> Path:
    return write_skeleton_npz(tmp_path / "raise.npz", SkeletonSet([_standing(n)], KINECT_V1_JOINTS,
                                                                   ids=np.array(["a"])))


def _menagerie(monkeypatch) -> None:
    monkeypatch.setenv(MODELS_ENV, os.pathsep.join([str(shared_path("robot_hands")), str(shared_path("robot_arms"))]))


# ---- the composed model, written out ----------------------------------------------------------------------
def _check_written(name: str, tmp_path: Path) -> None:
    spec = load_arm_hand(name)
    model = compose_model(spec)
    path = write_composed(spec, tmp_path)
    cwd = os.getcwd()
    os.chdir(tmp_path.anchor)         # the file's assets are absolute: it loads from anywhere
    try:
        written = RobotKinematics(composed_robot(spec, path))
    finally:
        os.chdir(cwd)
    m2 = written.model
    assert (m2.nbody, m2.njnt, m2.ngeom, m2.nmesh, m2.nu) == (model.nbody, model.njnt, model.ngeom, model.nmesh,
                                                              model.nu)
    assert np.array_equal(m2.mesh_vert, model.mesh_vert)
    live = RobotKinematics(spec.robot, model=model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(spec.robot.lower, spec.robot.upper)
        live.set_command(q)
        written.set_command(q)
        worst = max(worst, float(np.abs(live.data.geom_xpos - written.data.geom_xpos).max()))
    assert worst < 1e-5, f"{name}: the written model's geoms are {worst} m off the composed model's"


def test_the_written_composed_model_is_the_composed_model(tmp_path):
    _check_written(str(ARM6_MITRA), tmp_path)


@pytest.mark.parametrize("name", ["iiwa_mitra", "iiwa_leap", "dual_iiwa_mitra"])
def test_the_shipped_arm_robots_written_out(tmp_path, monkeypatch, name):
    _menagerie(monkeypatch)
    _check_written(name, tmp_path)


# ---- Foxglove: a real WebSocket client; the MCAP beside it ------------------------------------------------
def _foxglove_run(tmp_path: Path, robot: str, source: Path, max_frames: int | None = None) -> dict[str, Any]:
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    from test_foxglove import watch_run

    from handsyn.live import FoxgloveSink

    sink = FoxgloveSink(port=0)
    cfg = ArmLoopConfig(source=str(source), robot=robot, record=tmp_path / "arm.mcap", sinks=[sink],
                        realtime=True, max_frames=max_frames)
    return {**watch_run(run_arm_loop, cfg, sink), "mcap": tmp_path / "arm.mcap"}


def _mcap_topics(path: Path) -> dict[str, int]:
    from mcap.reader import make_reader

    out: dict[str, int] = {}
    with open(path, "rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            out[channel.topic] = out.get(channel.topic, 0) + 1
    return out


def _check_whole_chain(run: dict[str, Any], spec: Any) -> None:
    """/joint_states: every joint of the composed model (arm and hand); /tf: every body, agreeing with MuJoCo's
    kinematics of the composed model the loop controls (not only of the file written out)."""
    from test_foxglove import _check_tf_matches_mujoco

    by_topic, report = run["by_topic"], run["report"]
    model = compose_model(spec)
    joints = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, model.nbody)}
    arm_joints = set(spec.arm.joints)
    hand_bodies = {b for b in bodies if b.startswith("hand/")}
    assert arm_joints and hand_bodies
    sink = report["sinks"]["foxglove"]
    assert sink["errors"] == 0 and sink["clients"] >= 1, sink
    assert sink["handled"] + sink["dropped"] == sink["published"] == report["frames"]
    cmds = [m for _, m in by_topic["/handsyn/joint_command"]]
    assert cmds and all(list(m.name) == list(spec.robot.joints) for m in cmds)   # arm joints then hand joints
    q = np.array([m.position for m in cmds])
    assert np.all(q >= spec.robot.lower - 1e-9) and np.all(q <= spec.robot.upper + 1e-9)
    assert np.ptp(q[:, spec.arm_slice], axis=0).max() > 0.2        # the arm moved (the person raised theirs)
    states = {t: m for t, m in by_topic["/joint_states"]}
    assert all(list(m.name) == joints for m in states.values()) and arm_joints <= set(joints)
    tfs = {t: m for t, m in by_topic["/tf"]}
    assert {t.child_frame_id for m in tfs.values() for t in m.transforms} >= bodies
    common = sorted(set(states) & set(tfs))
    assert len(common) >= 5
    worst = max(_check_tf_matches_mujoco(states[t], tfs[t], model) for t in common)
    assert worst < 1e-5, f"/tf disagrees with the composed model's kinematics by {worst}"
    desc = by_topic["/robot_description"][0][1].data
    assert "<mujoco" in desc and 'name="hand/' in desc            # the arm's MJCF with the hand in it
    scene_frames = {e["frame_id"] for e in by_topic["/robot_scene"][0][1]["entities"]}
    assert scene_frames & hand_bodies and scene_frames - hand_bodies   # arm links and hand links drawn


def test_foxglove_sees_every_arm_and_hand_joint_and_the_whole_chain(tmp_path):
    run = _foxglove_run(tmp_path, str(ARM6_MITRA), _skeleton(tmp_path))
    _check_whole_chain(run, load_arm_hand(str(ARM6_MITRA)))
    # the MCAP: every command (arm and hand joints) and the Foxglove channels of the hand loop's recordings
    report = run["report"]
    msgs = read_joint_states(run["mcap"])
    assert len(msgs) == report["frames"] == 45 and msgs[0]["name"] == report["joints"]
    topics = _mcap_topics(run["mcap"])
    assert topics["/joint_states"] == topics["/tf"] == 45
    assert topics["/robot_description"] == topics["/robot_scene"] == 1


@pytest.mark.slow
def test_foxglove_and_the_mcap_of_the_iiwa_on_the_gesture_video(tmp_path, monkeypatch):
    """Real MediaPipe Pose + Hands on the shared video, the iiwa with the Mitra hand: the whole chain on /tf, and the
    MCAP holds the hand loop's channels, the person's hand included."""
    _menagerie(monkeypatch)
    video = shared_path("hand_media", "samples_gesture_test_video.mp4")
    run = _foxglove_run(tmp_path, "iiwa_mitra", video, max_frames=60)
    spec = load_arm_hand("iiwa_mitra")
    assert run["report"]["frames_with_person"] > 10 and run["report"]["frames_with_hand"] > 10
    _check_whole_chain(run, spec)
    hands = [m for _, m in run["by_topic"]["/hand/landmarks"] if m["entities"]]
    assert hands and len(hands[-1]["entities"][0]["spheres"]) == 21
    topics = _mcap_topics(run["mcap"])
    assert topics["/handsyn/joint_command"] == topics["/joint_states"] == topics["/tf"] == 60
    assert topics["/hand/landmarks"] >= run["report"]["frames_with_hand"] and topics["/robot_scene"] == 1


# ---- the view ----------------------------------------------------------------------------------------------
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_the_view_draws_the_arm_robot_from_the_loop(tmp_path):
    pytest.importorskip("viser")
    from handsyn.live import ViewSink

    sink = ViewSink(f"127.0.0.1:{_free_port()}", max_hz=30.0)
    r = run_arm_loop(ArmLoopConfig(source=str(_skeleton(tmp_path)), robot=str(ARM6_MITRA), sinks=[sink],
                                   realtime=True))
    view = r["sinks"]["view"]
    assert view["errors"] == 0 and view["draw_errors"] == 0, view
    assert view["drawn"] >= 10 and view["handled"] + view["dropped"] == view["published"] == 45


def test_the_person_arm_is_drawn_where_the_palm_target_is(tmp_path):
    """The segments the view draws beside the robot end at the (unfiltered) palm: near the palm target the arm
    reached, after the filter settled, for a person holding their arm out still."""
    from handsyn.runtime.arm_loop import ArmHandController, person_arm_segments

    c = ArmHandController(str(ARM6_MITRA), KINECT_V1_JOINTS)
    seq = _standing(90)
    for j in seq:
        f = c.step(j, None, 1 / 30)
    segs = person_arm_segments(c, seq[-1])
    assert segs is not None and segs.shape == (4, 2, 3)       # the shoulder line, then upper arm, forearm, hand
    assert np.allclose(segs[1, 0], c.model.shoulder)           # the person's shoulder at the robot's
    palm = segs[-1, 1]                                         # Kinect hand point: the palm is wrist-hand midway
    mid = (segs[-1, 0] + segs[-1, 1]) / 2
    assert np.linalg.norm(mid - f.target.position) < 0.01, (mid, f.target.position, palm)
    assert person_arm_segments(c, None) is None


# ---- the command link -------------------------------------------------------------------------------------
class _Received(LogBackend):
    """A robot backend that keeps every command the server applied and, once per accepted joint command (not on
    the watchdog's catch-up steps between commands), the target the server had just received."""

    def __init__(self, spec: Any) -> None:
        super().__init__(spec)
        self.server: CommandServer | None = None
        self.applied: list[np.ndarray] = []
        self.targets: list[np.ndarray] = []
        self._seen: float | None = None

    def apply(self, positions: np.ndarray, t: float) -> None:
        super().apply(positions, t)
        self.applied.append(np.array(positions, dtype=float))
        assert self.server is not None
        stamp = self.server.watchdog.last_command_t
        if stamp is not None and stamp != self._seen:
            self._seen = stamp
            self.targets.append(self.server.actuator.target.copy())


def test_the_link_sends_every_arm_and_hand_joint_over_a_socket(tmp_path):
    spec = load_arm_hand(str(ARM6_MITRA))
    backend = _Received(spec.robot)
    server = CommandServer(spec.robot, backend=backend, stale_timeout=2.0)
    backend.server = server
    with ServerThread(server) as srv:
        r = run_arm_loop(ArmLoopConfig(source=str(_skeleton(tmp_path)), robot=str(ARM6_MITRA),
                                       link=f"tcp://127.0.0.1:{srv.port}", record=tmp_path / "sent.mcap"))
        time.sleep(0.2)
        counts = srv.call(lambda: dict(server.counts))
    assert r["realtime"] and r["commands_sent"] == r["frames"] == 45 and r["link_errors"] == 0
    assert r["link_replies"]["errors"] == {} and counts["joint_command"] == 45
    sent = np.array([m["position"] for m in read_joint_states(tmp_path / "sent.mcap")])
    received = np.array(backend.targets)
    assert received.shape == sent.shape == (45, len(spec.robot.joints))
    dq = float(np.abs(received - sent).max())
    assert dq < 1e-12, f"the server received commands {dq} rad off those sent"
    applied = np.array(backend.applied)
    assert np.all(applied >= spec.robot.lower - 1e-9) and np.all(applied <= spec.robot.upper + 1e-9)


def _serve(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, int]:
    port_file = tmp_path / "port"
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""), "OMP_NUM_THREADS": "1"}
    env.pop("HANDSYN_LINK_TOKEN", None)
    proc = subprocess.Popen([sys.executable, "-m", "handsyn", "robots", "serve", *args, "--port", "0",
                             "--port-file", str(port_file)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    t0 = time.monotonic()
    while not (port_file.exists() and port_file.read_text().strip()):
        if proc.poll() is not None or time.monotonic() - t0 > 90:
            proc.kill()
            raise AssertionError(f"the server did not start: {proc.communicate()}")
        time.sleep(0.05)
    return proc, int(port_file.read_text())


def _stop(proc: subprocess.Popen) -> tuple[str, str]:
    import signal

    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return out, err


@pytest.mark.parametrize("sim", [False, True], ids=["log", "sim"])
def test_robots_serve_an_arm_robot_with_the_same_safety(tmp_path, sim):
    spec = load_arm_hand(str(ARM6_MITRA)).robot
    proc, port = _serve(tmp_path, str(ARM6_MITRA), "--stale-timeout", "0.3", *(["--sim"] if sim else []))
    try:
        with CommandClient(f"tcp://127.0.0.1:{port}") as client:
            assert client.robot == spec.name
            outside = spec.upper.copy()
            outside[0] += 0.5                                  # the arm's first joint past its limit: refused
            client.send_joint_command(outside)
            inside = (spec.lower + spec.upper) / 2
            inside[-1] = spec.upper[-1]                        # a hand joint at its limit: taken
            client.send_joint_command(inside)
            st = client.status()
            assert client.errors.get("out_of_limits") == 1, client.errors
            assert np.allclose(st["target"], inside) and not st["safe"]
            time.sleep(1.0)                                    # no command for longer than the stale timeout
            st = client.status()
            assert st["safe"] and np.allclose(st["target"], spec.safe), st
    finally:
        out, _ = _stop(proc)
    assert f"robot {spec.name} listening on tcp://127.0.0.1:{port}" in out


def test_serve_refuses_an_arm_robot_on_the_network_without_a_token(capsys, monkeypatch):
    monkeypatch.delenv("HANDSYN_LINK_TOKEN", raising=False)
    assert main(["robots", "serve", str(ARM6_MITRA), "--host", "0.0.0.0", "--port", "0", "--duration", "3"]) == 2
    assert one_error_line(capsys).startswith("handsyn: error: refusing to serve robot arm6_mitra on 0.0.0.0 "
                                             "without a token")


def test_run_link_to_a_served_arm_robot_end_to_end(tmp_path, capsys):
    """`handsyn run --robot ARM --link` to `handsyn robots serve ARM` in another process: every command arrives."""
    proc, port = _serve(tmp_path, str(ARM6_MITRA), "--log", str(tmp_path / "applied.jsonl"))
    try:
        rc = main(["run", "--source", str(_skeleton(tmp_path)), "--robot", str(ARM6_MITRA), "--link",
                   f"tcp://127.0.0.1:{port}", "--json"])
        out = capsys.readouterr().out
    finally:
        _stop(proc)
    assert rc == 0
    r = json.loads(out[out.index("{"):])
    assert r["commands_sent"] == 45 and r["link_errors"] == 0 and r["link_replies"]["errors"] == {}
    applied = [json.loads(line)["positions"] for line in (tmp_path / "applied.jsonl").read_text().splitlines()]
    assert len(applied) >= 45 and all(len(a) == len(r["joints"]) for a in applied)


def test_a_wrong_robot_server_is_refused(tmp_path, capsys):
    from handsyn.robots import load_robot

    with ServerThread(CommandServer(load_robot("mitra"))) as srv:
        rc = main(["run", "--source", str(_skeleton(tmp_path)), "--robot", str(ARM6_MITRA), "--link",
                   f"tcp://127.0.0.1:{srv.port}"])
    assert rc == 2
    assert "is 'mitra', not 'arm6_mitra'" in one_error_line(capsys)



@pytest.mark.skipif(__import__("importlib").util.find_spec("rclpy") is not None, reason="rclpy is importable here")
def test_ros2_without_rclpy_is_one_error_with_an_arm_robot(tmp_path, capsys):
    assert main(["run", "--source", str(_skeleton(tmp_path)), "--robot", str(ARM6_MITRA), "--ros2"]) == 2
    err = one_error_line(capsys)
    assert "rclpy is not importable" in err and "source /opt/ros/jazzy/setup.bash" in err


def test_run_prints_the_live_outputs_of_an_arm_run(tmp_path, capsys):
    pytest.importorskip("foxglove")
    assert main(["run", "--source", str(_skeleton(tmp_path)), "--robot", str(ARM6_MITRA), "--foxglove", "0"]) == 0
    out = capsys.readouterr().out
    line = next(s for s in out.splitlines() if s.startswith("foxglove ws://127.0.0.1:"))
    assert "of 45 frames published" in line and "0 errors" in line


@pytest.mark.parametrize("name", ["A" * 300, "A" * 300 + ".yaml"])
def test_a_robot_name_too_long_for_the_file_system_is_an_input_error(name):
    """(fuzz arm-hand: an arm named by a 300-character name raised OSError ENAMETOOLONG from the file lookup)"""
    from handsyn.errors import InputError
    from handsyn.robots import load_robot
    from handsyn.robots.arm_hand_spec import is_arm_robot

    assert not is_arm_robot(name)
    with pytest.raises(InputError, match="AAAA"):
        load_arm_hand(name)
    with pytest.raises(InputError, match="AAAA"):
        load_robot(name)


def test_view_replays_an_arm_robot_run(tmp_path):
    # handsyn view RUN.mcap of an arm + hand run: the robot named by the MCAP (an arm + hand robot, not a hand)
    # is composed again and every arm and hand joint is replayed (the packaged dual_iiwa_mitra needs no Menagerie)
    pytest.importorskip("mcap_ros2")
    from handsyn.link import JointStateRecorder
    from handsyn.live.view_replay import read_recording

    robot = load_arm_hand("dual_iiwa_mitra").robot
    p = tmp_path / "dual.mcap"
    qs = [robot.lower + (0.3 + 0.05 * k) * (robot.upper - robot.lower) for k in range(5)]
    with JointStateRecorder(p, frame_id=robot.name) as rec:
        for k, q in enumerate(qs):
            rec.write_ns(robot.joints, q, 1_700_000_000_000_000_000 + k * 33_333_333)
    r = read_recording(p)
    assert r.robot.name == "dual_iiwa_mitra" and r.robot.joints == robot.joints and len(r.events) == 5
    for e, q in zip(r.events, qs):
        np.testing.assert_allclose(e.result.command, q, atol=1e-12)
    kin = RobotKinematics(r.robot)         # the composed model the view draws, written for the replay
    assert kin.model.njnt >= len(robot.joints)
    assert main(["view", str(p), "--check"]) == 0
