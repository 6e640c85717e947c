"""The assembly cell carries out task commands (home, hover, next, open, previous, stop), in MuJoCo and over the link."""
from __future__ import annotations

import time

import numpy as np
from _shrec_session import gesture_stream, shrec_session_parts, write_session_table

from handsyn.cli.main import main
from handsyn.link import CommandClient, CommandServer, ServerThread
from handsyn.social.assembly import PART_SIZE, AssemblyBackend


def test_next_stacks_the_parts_on_the_fixture_and_previous_undoes():
    b = AssemblyBackend()
    homes = [p.home.copy() for p in b.parts]
    b.run_tasks(["next", "next", "next"])
    assert b.placed == [0, 1, 2] and b.held is None
    for n, k in enumerate(b.placed):
        np.testing.assert_allclose(b.parts[k].pos, b.fixture + [0, 0, PART_SIZE / 2 + n * PART_SIZE], atol=1e-9)
    b.run_tasks(["next"])
    assert b.log[-1] == "assembly complete: nothing to place"
    b.run_tasks(["previous"])
    assert b.placed == [0, 1]
    np.testing.assert_allclose(b.parts[2].pos, homes[2], atol=1e-9)
    assert b.safety.clamped == 0 and b.spec.within_limits(b.q)


def test_stop_and_home_always_win():
    b = AssemblyBackend()
    b.task("next")
    for _ in range(150):
        b.control_step()
    b.task("stop")
    assert b.idle
    q = b.q.copy()
    for _ in range(50):
        b.control_step()
    np.testing.assert_allclose(b.q, q)                     # holds still
    b.task("next")
    for _ in range(100):
        b.control_step()
    b.task("home")
    b.run_tasks([])
    for _ in range(600):
        b.control_step()
    np.testing.assert_allclose(b.q, b.spec.safe, atol=1e-9)
    assert b.placed == []


def test_hover_goes_above_the_next_part_and_open_releases():
    b = AssemblyBackend()
    b.run_tasks(["hover"])
    hand = b.ik.hands(b.sim.positions())[0]
    assert np.linalg.norm(hand - (b.parts[0].pos + [0, 0, 0.12])) < 0.02
    b.run_tasks(["open"])
    assert b.sim.positions()[-1] > 0.035


def test_task_commands_over_the_link_drive_the_cell():
    b = AssemblyBackend(realtime=8.0)
    with ServerThread(CommandServer(b.spec, b, stale_timeout=1e9)) as srv:
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:
            for name in ("hover", "next"):                # a recorded command sequence
                c.send_task_command(name, score=0.9)
            t0 = time.monotonic()
            while (b.placed != [0] or not b.idle) and time.monotonic() - t0 < 60:
                time.sleep(0.1)
            assert c.errors == {} or not sum(c.errors.values())
    assert b.tasks == ["hover", "next"] and b.placed == [0]


def test_assembly_cli_bad_task(capsys):
    assert main(["arms", "assembly", "--tasks", "next,dance"]) == 2
    assert "unknown task 'dance'" in capsys.readouterr().err


def test_recorded_shrec17_gestures_drive_the_assembly_through_the_command_loop(tmp_path, capsys):
    """Real SHREC'17 hands of an unseen subject (26), replayed through handsyn command-loop: start/stop SVM on the
    left hand, the dynamic-gesture model on the right; its task commands go over the link to the assembly cell."""
    import json

    ss, dyn, fist, open_, test = shrec_session_parts()   # the same real-data session as the live tests
    nxt = [s for s in test if s.gesture == 5]
    prv = [s for s in test if s.gesture == 6]
    frames, t = [], 0.0
    for seq in (nxt[0], nxt[1], prv[0]):
        f, t = gesture_stream(fist, open_, seq.landmarks, t0=t + 33)
        frames += f
    table = write_session_table(frames, tmp_path / "session.csv")
    ss.save(tmp_path / "ss.zip")
    dyn.save(tmp_path / "dyn.zip")
    b = AssemblyBackend(realtime=10.0)
    with ServerThread(CommandServer(b.spec, b, stale_timeout=1e9)) as srv:
        rc = main(["command-loop", "--startstop", str(tmp_path / "ss.zip"), "--model", str(tmp_path / "dyn.zip"),
                   "--table", str(table), "--link", f"tcp://127.0.0.1:{srv.port}"])
        assert rc == 0
        t0 = time.monotonic()
        while (len(b.tasks) < 3 or not b.idle) and time.monotonic() - t0 < 90:
            time.sleep(0.1)
    detected = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    detected = [e for e in detected if e["kind"] == "DETECTED"]
    assert [e["command"] for e in detected] == ["next", "next", "previous"] == b.tasks
    assert b.placed == [0] and b.held is None                    # two stacked, the second taken back
    np.testing.assert_allclose(b.parts[1].pos, b.parts[1].home, atol=1e-9)
