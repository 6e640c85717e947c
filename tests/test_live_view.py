"""The live view's parts without a browser (issue 22 §1): the address and token rules, the robot's meshes and their
forward kinematics, the view sink over real HTTP / WebSocket clients (several at once, the token gate), recordings
for ``handsyn view``, and the CLI's errors. The browser test is tests/test_live_view_browser.py."""
from __future__ import annotations

import asyncio
import json
import socket
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.live.view_address import (check_port_free, check_view_bind, parse_view_address, request_allowed)

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "tests" / "fixtures"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ---- address and token --------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, host, port", [("8080", "127.0.0.1", 8080), ("0.0.0.0:9000", "0.0.0.0", 9000),
                                              ("[::1]:8081", "::1", 8081), ("localhost:1", "localhost", 1),
                                              (" 65535 ", "127.0.0.1", 65535)])
def test_view_addresses_parse(text, host, port):
    a = parse_view_address(text)
    assert (a.host, a.port) == (host, port)


@pytest.mark.parametrize("text", ["", "abc", "0", "65536", "host:", ":80", "::1:80", "a b:80", "[::1]80", "[zz]:80",
                                  "\u0661\u0662", "1e3", "-1", "127.0.0.1:80:80", "x" * 300 + ":80", "123456",
                                  "a" * 64 + ".com:80", "a..b:80"])
def test_bad_view_addresses_are_one_clear_error(text):
    with pytest.raises(InputError, match=r"--view"):
        parse_view_address(text)


def test_a_view_off_loopback_needs_a_token():
    with pytest.raises(InputError, match="token"):
        check_view_bind(parse_view_address("0.0.0.0:8080"), None)
    with pytest.raises(InputError, match="empty"):
        check_view_bind(parse_view_address("0.0.0.0:8080"), "  ")
    check_view_bind(parse_view_address("0.0.0.0:8080"), "s3cret")
    check_view_bind(parse_view_address("127.0.0.1:8080"), None)
    check_view_bind(parse_view_address("[::1]:8080"), None)


def test_a_busy_port_is_one_clear_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        with pytest.raises(InputError, match="in use"):
            check_port_free(parse_view_address(str(port)))
    check_port_free(parse_view_address(str(port)))


def test_requests_need_the_token_off_loopback():
    assert request_allowed(None, "10.1.2.3", "/", None) == (True, False)
    assert request_allowed("tok", "127.0.0.1", "/", None) == (True, False)
    assert request_allowed("tok", "::ffff:127.0.0.1", "/", None) == (True, False)
    assert request_allowed("tok", "10.1.2.3", "/", None) == (False, False)
    assert request_allowed("tok", "10.1.2.3", "/?token=nope", None) == (False, False)
    assert request_allowed("tok", "10.1.2.3", "/?token=tok", None) == (True, True)
    assert request_allowed("tok", "10.1.2.3", "/", "a=b; handsyn_view_token=tok") == (True, False)
    assert request_allowed("tok", "10.1.2.3", "/", "handsyn_view_token=tok2") == (False, False)
    assert request_allowed("tok", "127.0.0.1", "/", None, trust_loopback=False) == (False, False)


# ---- the robot's meshes ------------------------------------------------------------------------------------
def test_robot_meshes_follow_forward_kinematics_on_their_own_data():
    mujoco = pytest.importorskip("mujoco")
    from handsyn.live.view_meshes import RobotMeshes
    from handsyn.robots import load_robot

    spec = load_robot("mitra")
    m = RobotMeshes(spec)
    assert len(m.meshes) >= 10 and m.has_palm
    for gm in m.meshes:
        assert gm.vertices.dtype == np.float32 and gm.faces.max() < len(gm.vertices)
    rest_pos, rest_quat = m.poses(spec.safe)
    cmd = spec.lower + 0.8 * (spec.upper - spec.lower)
    pos, quat = m.poses(cmd)
    # an independent MjData at the same joint positions gives the same geom poses
    d = mujoco.MjData(m.model)
    d.qpos[:] = m.kin.qpos(cmd)
    mujoco.mj_forward(m.model, d)
    geoms = [gm.geom for gm in m.meshes]
    np.testing.assert_allclose(pos, d.geom_xpos[geoms], atol=1e-9)
    R = np.empty(9)
    for q, g in zip(quat, geoms):
        mujoco.mju_quat2Mat(R, q)
        np.testing.assert_allclose(R, d.geom_xmat[g], atol=1e-9)
    moved = np.linalg.norm(pos - rest_pos, axis=1) > 1e-3
    assert 5 <= moved.sum() < len(geoms)          # the fingers move, the palm does not
    lo, hi = m.bounds(pos, quat)
    assert np.all(hi - lo < 0.5) and np.all(hi - lo > 0.02)


def test_menagerie_meshes_are_read(robot_models):
    pytest.importorskip("mujoco")
    from handsyn.live.view_meshes import RobotMeshes
    from handsyn.robots import load_robot

    m = RobotMeshes(load_robot("allegro"))
    assert m.n_vertices > 1000
    assert all(gm.geom >= 0 for gm in m.meshes)
    lo, hi = m.bounds(*m.poses(m.spec.safe))
    assert np.all(hi - lo < 0.5)


@pytest.fixture
def robot_models(monkeypatch):
    import os
    shared = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
    models = shared / "robot_hands"
    if not (models / "wonik_allegro").is_dir():
        pytest.skip(f"no menagerie robot models in {models}")
    monkeypatch.setenv("HANDSYN_ROBOT_MODELS", str(models))


# ---- the sink over real clients ---------------------------------------------------------------------------
def _events(n: int = 60):
    from handsyn.live.view_replay import read_recording
    rec = read_recording(FIX / "hand_media_landmarks.csv")
    ev = rec.events
    return rec, [ev[i % len(ev)] for i in range(n)]


async def _ws_messages(url: str, cookie: str | None = None, seconds: float = 3.0) -> tuple[int, int]:
    """(messages, bytes) a WebSocket client of the view receives in ``seconds``."""
    import viser
    from websockets.asyncio.client import connect

    headers = {"Cookie": cookie} if cookie else None
    n = size = 0
    async with connect(url, subprotocols=[f"viser-v{viser.__version__}"], additional_headers=headers,
                       max_size=None, open_timeout=10) as ws:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            try:
                m = await asyncio.wait_for(ws.recv(), timeout=max(t_end - time.monotonic(), 0.01))
                n, size = n + 1, size + len(m)
            except asyncio.TimeoutError:
                break
    return n, size


@pytest.mark.slow
def test_view_sink_serves_several_clients_and_drops_rather_than_blocks():
    pytest.importorskip("viser")
    from handsyn.live.view import ViewSink

    rec, events = _events(80)
    port = _free_port()
    sink = ViewSink(f"127.0.0.1:{port}", max_hz=20)
    sink.open(rec.robot)
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as r:
            page = r.read().decode("utf-8", "replace")
        assert '<div id="root">' in page and "<script" in page and "https://" not in page.split("<script")[0]

        async def clients() -> list[int]:
            return await asyncio.gather(*(_ws_messages(f"ws://127.0.0.1:{port}") for _ in range(3)))

        publish_s: list[float] = []

        def feed() -> None:
            for e in events:
                t0 = time.perf_counter()
                sink.publish(e)
                publish_s.append(time.perf_counter() - t0)
                time.sleep(0.02)    # 50 frames/s offered, 20 a second drawn

        import threading
        feeder = threading.Thread(target=feed)
        feeder.start()
        counts = asyncio.run(clients())
        feeder.join()
    finally:
        report = sink.close()
    assert max(publish_s) < 0.05                    # publish never waits for the view
    for n, size in counts:                          # three browsers at once: each gets the scene, then updates
        assert n >= 5 and size > 20_000, counts
    assert report["errors"] == 0 and report["draw_errors"] == 0
    assert report["dropped"] + report["dropped_in_view"] > 20 and report["drawn"] >= 3
    assert report["frames_with_hand_drawn"] >= 3


@pytest.mark.slow
def test_the_token_gate_refuses_requests_without_the_token():
    pytest.importorskip("viser")
    from websockets.exceptions import InvalidStatus

    from handsyn.live.view import ViewSink

    rec, events = _events(5)
    port = _free_port()
    sink = ViewSink(f"127.0.0.1:{port}", token="s3cret", trust_loopback=False)
    sink.open(rec.robot)
    try:
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
        assert err.value.code == 403
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/?token=wrong", timeout=10)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/?token=s3cret", timeout=10) as r:
            assert r.status == 200 and b'<div id="root">' in r.read()
            cookie = r.headers["Set-Cookie"].split(";")[0]
        assert cookie == "handsyn_view_token=s3cret"
        with pytest.raises(InvalidStatus):
            asyncio.run(_ws_messages(f"ws://127.0.0.1:{port}", seconds=1))
        for e in events:
            sink.publish(e)
        n, size = asyncio.run(_ws_messages(f"ws://127.0.0.1:{port}", cookie=cookie, seconds=2))
        assert n >= 1 and size > 20_000             # the scene, meshes and all, through the gate
    finally:
        report = sink.close()
    assert report["errors"] == 0


# ---- recordings and the CLI --------------------------------------------------------------------------------
def _mcap(path: Path, n: int = 30) -> Path:
    pytest.importorskip("mcap_ros2")
    from handsyn.link import JointStateRecorder
    from handsyn.robots import load_robot

    spec = load_robot("mitra")
    with JointStateRecorder(path, frame_id="mitra") as rec:
        for k in range(n):
            q = spec.lower + (0.5 + 0.4 * np.sin(k / 5)) * (spec.upper - spec.lower)
            rec.write_ns(spec.joints, q, 1_700_000_000_000_000_000 + k * 33_333_333)
    return path


def test_view_reads_a_run_recording(tmp_path, capsys):
    from handsyn.live.view_replay import read_recording

    p = _mcap(tmp_path / "run.mcap")
    rec = read_recording(p)
    assert rec.kind == "mcap" and rec.robot.name == "mitra" and len(rec.events) == 30
    assert rec.frames_with_hand == 0
    assert rec.duration_s == pytest.approx(29 * 0.033333333, abs=1e-6)
    assert main(["view", str(p), "--check", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["frames"] == 30 and got["robot"] == "mitra" and got["kind"] == "mcap"


def test_view_replays_the_hand_and_gesture_of_a_run_recording(tmp_path):
    # handsyn run --record writes /hand/landmarks and /hand/gesture beside the commands at the same log time:
    # the replay draws that hand (the same world landmarks) and names that gesture; a frame without a hand has none
    pytest.importorskip("mcap_ros2")
    from handsyn.link import JointStateRecorder
    from handsyn.live.view_replay import read_recording
    from handsyn.robots import load_robot

    spec = load_robot("mitra")
    rng = np.random.default_rng(0)
    hands = [rng.normal(0, 0.03, (21, 3)) for _ in range(6)]
    p = tmp_path / "run_hands.mcap"
    with JointStateRecorder(p, frame_id="mitra") as rec:
        for k in range(6):
            rec.write_ns(spec.joints, spec.safe, 1_700_000_000_000_000_000 + k * 33_333_333)
            rec.write_hand(None if k == 3 else hands[k], None if k == 3 else ("open_palm", "closed_fist")[k % 2],
                           "Left", frame=k)
    r = read_recording(p)
    assert len(r.events) == 6 and r.frames_with_hand == 5
    for k, e in enumerate(r.events):
        if k == 3:
            assert e.hands == [] and e.result.gesture is None
            continue
        np.testing.assert_allclose(e.hands[0].world_landmarks, hands[k], atol=1e-12)
        assert e.hands[0].handedness == "Left" and e.result.gesture == ("open_palm", "closed_fist")[k % 2]


def test_view_reads_a_landmark_table_through_the_pipeline():
    from handsyn.live.view_replay import read_recording

    rec = read_recording(FIX / "hand_media_landmarks.csv")
    assert rec.kind == "landmarks" and rec.frames_with_hand > 0
    e = next(e for e in rec.events if e.hands)
    assert e.hands[0].world_landmarks.shape == (21, 3) and e.result.ok
    assert np.all(e.result.command >= rec.robot.lower - 1e-9) and np.all(e.result.command <= rec.robot.upper + 1e-9)
    assert any(ev.result.gesture for ev in rec.events)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "wrong-robot"])
def test_bad_recordings_are_one_clear_error(tmp_path, capsys, damage):
    p = _mcap(tmp_path / "run.mcap")
    data = p.read_bytes()
    if damage == "truncate":
        p.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        p.write_bytes(data[:40] + bytes(range(256)) * 4 + data[40 + 1024:])
    elif damage == "empty":
        p.write_bytes(b"")
    argv = ["view", str(p), "--check"] + (["--robot", "allegro"] if damage == "wrong-robot" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("handsyn: error:"), err


def test_a_table_without_world_landmarks_is_refused(tmp_path, capsys):
    import pandas as pd
    df = pd.read_csv(FIX / "hand_media_landmarks.csv")
    df = df[[c for c in df.columns if not c.startswith("w")]]
    p = tmp_path / "image_only.csv"
    df.to_csv(p, index=False)
    assert main(["view", str(p), "--check"]) == 2
    assert "world landmarks" in capsys.readouterr().err


@pytest.mark.parametrize("view, match", [("0.0.0.0:8080", "token"), ("99999", "outside 1-65535"),
                                         ("nope:", "expected")])
def test_run_view_errors_come_before_the_run(capsys, monkeypatch, view, match):
    monkeypatch.delenv("HANDSYN_VIEW_TOKEN", raising=False)
    from handsyn.demo import media_path
    assert main(["run", "--source", str(media_path("human_hand_video.mp4")), "--view", view, "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("handsyn: error:") and match in err[0], err


def test_run_view_on_a_busy_port_is_one_clear_error(capsys):
    from handsyn.demo import media_path
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert main(["run", "--source", str(media_path("human_hand_video.mp4")), "--view", str(port), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("handsyn: error:") and "in use" in err[-1], err


@pytest.mark.slow
def test_handsyn_view_replays_a_run_recording(tmp_path, capsys):
    pytest.importorskip("viser")
    p = _mcap(tmp_path / "run.mcap")
    port = _free_port()
    assert main(["view", str(p), "--port", str(port), "--exit", "--speed", "4", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["frames"] == 30 and got["view"]["frames"] == 30
    assert got["view"]["errors"] == 0 and got["view"]["drawn"] >= 3 and got["view"]["draw_errors"] == 0
    assert got["view"]["url"] == f"http://127.0.0.1:{port}/"
