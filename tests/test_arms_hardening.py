"""Issue 18, the social robot's arms: `arms assembly` and `arms handshake` end every run in a clear answer.

The assembly's summary is printed and written (--serve --json), every queued task is carried out or reported
(never cut silently), a listener off loopback checks a token; a handshake out of reach exits 3; the recurrent
network QP solver stops on an unreachable target; --to takes negative coordinates.
"""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from handsyn.cli.main import build_parser, main
from handsyn.link import CommandClient
from handsyn.link.client import LinkError
from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.qp_ik import ExactQPSolver, RecurrentNetworkSolver, xi_bounds
from handsyn.social.assembly import AssemblyBackend

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve_in_thread(argv: list[str]) -> tuple[threading.Thread, dict]:
    out: dict = {}

    def run() -> None:
        out["rc"] = main(argv)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th, out


def _connect(port: int, token: str | None = None) -> CommandClient:
    t0 = time.monotonic()
    while True:   # the server thread builds the MuJoCo cell first
        try:
            return CommandClient(f"tcp://127.0.0.1:{port}", token=token)
        except LinkError as exc:
            if "cannot reach" not in str(exc) or time.monotonic() - t0 > 20:
                raise
            time.sleep(0.05)


def _send_tasks(c: CommandClient, names: tuple[str, ...]) -> None:
    """Send the tasks and close once the cell has acknowledged each (closing earlier may drop the last ones)."""
    for name in names:
        c.send_task_command(name, score=0.9)
    t0 = time.monotonic()
    while c.acks < len(names) and time.monotonic() - t0 < 20:
        time.sleep(0.01)
    c.close()
    assert c.acks == len(names)


# ---- 1. --serve --json writes the summary --------------------------------------------------------------------------
def test_assembly_serve_writes_its_json_summary(tmp_path, capsys):
    out = tmp_path / "cell.json"
    rc = main(["arms", "assembly", "--serve", "--port", "0", "--duration", "0.2", "--json", str(out)])
    assert rc == 0
    summary = json.loads(out.read_text())
    assert summary["tasks"] == [] and summary["task_report"] == [] and summary["placed"] == []
    printed = capsys.readouterr().out
    assert json.loads(printed[printed.index("{"):]) == summary   # the same summary on stdout


# ---- 2. queued tasks are finished (or reported) when the link stops --------------------------------------------
def test_tasks_queued_when_the_link_stops_are_carried_out_and_listed(tmp_path):
    """next + previous sent at once: the cell (real time) is still on the first pick when --duration ends; on
    main the queued `previous` never ran and the summary did not say so."""
    port = _free_port()
    out = tmp_path / "cell.json"
    th, res = _serve_in_thread(["arms", "assembly", "--serve", "--port", str(port), "--duration", "1.5",
                                "--json", str(out)])
    c = _connect(port)
    _send_tasks(c, ("next", "previous"))
    th.join(60)
    assert res["rc"] == 0
    summary = json.loads(out.read_text())
    assert summary["task_report"] == [{"task": "next", "status": "done"}, {"task": "previous", "status": "done"}]
    assert summary["placed"] == [] and summary["held"] is None and summary["unfinished_tasks"] == 0
    # the queue was carried out after the link stopped (simulated time, whatever the machine's load)
    assert summary["simulated_s"] > summary["simulated_when_link_stopped_s"] + 0.5


def test_a_task_ended_by_the_finish_limit_is_reported_and_exits_3(tmp_path, capsys):
    port = _free_port()
    out = tmp_path / "cell.json"
    th, res = _serve_in_thread(["arms", "assembly", "--serve", "--port", str(port), "--duration", "1",
                                "--finish-limit", "0", "--json", str(out)])
    c = _connect(port)
    _send_tasks(c, ("next", "next", "stop", "previous", "next"))   # a pick and place takes ~5 s
    th.join(60)
    assert res["rc"] == 3
    rep = json.loads(out.read_text())["task_report"]
    # the first pick may or may not have started when the stop came (the messages arrive together)
    assert [r["status"] for r in rep][1:] == ["not run", "done", "done", "unfinished"]
    assert (rep[0]["status"], rep[0]["why"][:13]) in (("interrupted", "stop came at "),
                                                       ("not run", "dropped by st"))
    assert rep[1]["why"] == "dropped by stop while queued"
    assert rep[3]["why"] == "nothing placed: nothing to undo" and "--finish-limit 0 s" in rep[4]["why"]
    err = capsys.readouterr().err
    assert "handsyn: 1 task(s) unfinished: next (not finished within --finish-limit 0 s" in err


def test_task_report_of_a_task_list_run():
    b = AssemblyBackend()
    b.run_tasks(["previous", "next", "home", "open"])
    assert b.report() == [{"task": "previous", "status": "done", "why": "nothing placed: nothing to undo"},
                          {"task": "next", "status": "done"}, {"task": "home", "status": "done"},
                          {"task": "open", "status": "done"}]
    b.task("next")
    b.apply(b.spec.safe, 0.0)           # a joint command replaces queued motion
    assert b.report()[-1] == {"task": "next", "status": "not run", "why": "dropped by a joint command while queued"}
    b.task("next")
    b.run_tasks([], max_s=0.5)
    b.give_up("test")
    assert b.report()[-1]["status"] == "unfinished" and b.unfinished == 1


def test_assembly_help_documents_the_exit_status(capsys):
    with pytest.raises(SystemExit):
        main(["arms", "assembly", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0" in text and "3 a task was unfinished" in text and "--token" in text


# ---- 3. an unreachable handshake exits 3 ---------------------------------------------------------------------------
def test_unreachable_handshake_exits_3_with_the_summary(tmp_path, capsys):
    out = tmp_path / "hs.json"
    assert main(["arms", "handshake", "--to", "-1,0,1", "--json", str(out)]) == 3
    summary = json.loads(out.read_text())
    assert summary["reached"] is False and summary["within_limits"] and summary["person_hand_m"] == [-1, 0, 1]
    captured = capsys.readouterr()
    assert "out of reach" in captured.err and json.loads(captured.out)["reached"] is False
    with pytest.raises(SystemExit):
        main(["arms", "handshake", "--help"])
    assert "3 the point is out of reach" in " ".join(capsys.readouterr().out.split())


# ---- 4. the network solver stops on an unreachable target --------------------------------------------------------
def _far_step(ik: DualArmIK) -> tuple[np.ndarray, ...]:
    q = ik.spec.safe.copy()
    p, J = ik.jacobian(q)
    tg = p.copy()
    tg[1] = [2.0, 0.0, 1.0]
    v = ik.gain * (tg - p)
    v *= np.minimum(1.0, ik.max_speed / np.linalg.norm(v, axis=1, keepdims=True).clip(1e-12))
    lo, hi = xi_bounds(q, ik.spec.lower, ik.spec.upper, ik.spec.velocity, ik.nu)
    return J, v.ravel(), lo, hi


def test_network_solver_stops_early_on_an_unreachable_target_with_the_best_effort():
    """On main the network ran its 20,000 steps and ~10,000 fallback steps on every such control step."""
    from handsyn.robots.qp_ik import unreachable

    ik = DualArmIK("dual_iiwa")
    J, rdot, lo, hi = _far_step(ik)
    r = RecurrentNetworkSolver().solve(J, rdot, lo, hi)
    exact = ExactQPSolver("daqp").solve(J, rdot, lo, hi)
    assert not r.feasible and r.iterations < 2000
    assert np.all(r.velocity >= lo) and np.all(r.velocity <= hi)
    assert np.abs(r.velocity - exact.velocity).max() < 1e-6     # the same least-squares best effort as DAQP
    assert unreachable(J, rdot, lo, hi, rdot - J @ r.velocity)
    assert not unreachable(J, J @ hi, lo, hi, np.ones(J.shape[0]))   # reachable at the bounds: never certified


def test_network_solver_time_bound_gives_a_best_effort_within_the_limits():
    ik = DualArmIK("dual_iiwa")
    J, rdot, lo, hi = _far_step(ik)
    r = RecurrentNetworkSolver(max_steps=3).solve(J, rdot, lo, hi)
    assert not r.feasible and r.iterations <= 6 and np.all(r.velocity >= lo) and np.all(r.velocity <= hi)
    with pytest.raises(Exception, match="max_seconds must be a finite number"):
        RecurrentNetworkSolver(max_seconds=float("nan"))
    with pytest.raises(Exception, match="network_seconds must be a finite number"):
        DualArmIK("dual_iiwa", solver="network", network_seconds=0)


def test_numba_network_stops_early_on_an_unreachable_target():
    from handsyn.robots.qp_ik_numba import network_solve_numba

    ik = DualArmIK("dual_iiwa")
    J, rdot, lo, hi = _far_step(ik)
    r = network_solve_numba(J, rdot, lo, hi)
    assert not r.feasible and r.iterations < 2000
    np.testing.assert_allclose(r.velocity, RecurrentNetworkSolver().solve(J, rdot, lo, hi).velocity, atol=1e-9)


# ---- 5. a listener off loopback checks a token -------------------------------------------------------------------
def test_assembly_off_loopback_needs_a_token_and_the_option_exists(capsys, monkeypatch):
    monkeypatch.delenv("HANDSYN_LINK_TOKEN", raising=False)
    assert main(["arms", "assembly", "--serve", "--host", "0.0.0.0", "--duration", "0"]) == 2
    err = capsys.readouterr().err
    assert "without a token" in err and "--token" in err
    args = build_parser().parse_args(["arms", "assembly", "--serve", "--token", "s3cret", "--insecure"])
    assert args.token == "s3cret" and args.insecure


def test_assembly_with_a_token_refuses_a_client_without_it(tmp_path):
    port = _free_port()
    out = tmp_path / "cell.json"
    th, res = _serve_in_thread(["arms", "assembly", "--serve", "--port", str(port), "--duration", "1.5",
                                "--token", "s3cret", "--json", str(out)])
    with pytest.raises(LinkError, match="refused the connection"):
        _connect(port, token="wrong")
    with pytest.raises(LinkError, match="refused the connection"):
        _connect(port)
    good = _connect(port, token="s3cret")
    _send_tasks(good, ("hover",))
    th.join(60)
    assert res["rc"] == 0
    assert json.loads(out.read_text())["tasks"] == ["hover"]


# ---- 6. negative coordinates -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--to", "-1,0,1"], ["--to=-1,0,1"], ["--to", "-.5,-2e-1,1"]])
def test_to_takes_negative_coordinates(argv):
    args = build_parser().parse_args(["arms", "handshake", *argv])
    assert args.to == argv[-1].removeprefix("--to=")


def test_bad_to_is_one_clear_error(capsys):
    assert main(["arms", "handshake", "--to", "-1,0"]) == 2
    assert "three numbers x,y,z" in capsys.readouterr().err
    assert main(["arms", "handshake", "--to", "1e999,0,1"]) == 2
    assert main(["arms", "assembly", "--tasks", "x" * 5000]) == 2
    assert len(capsys.readouterr().err) < 300


# ---- 7. scripts/assembly_session.py --------------------------------------------------------------------------------
def test_assembly_session_script_names_what_it_does_and_a_missing_data_folder(tmp_path):
    script = ROOT / "scripts" / "assembly_session.py"
    doc = script.read_text()
    assert "swipe" not in doc and "clockwise" in doc.lower()
    r = subprocess.run([sys.executable, str(script), "--shrec", str(tmp_path / "nope"), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "SHREC'17 folder" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_assembly_session_default_data_path_is_the_shared_data_folder():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import assembly_session
    finally:
        sys.path.pop(0)
    assert assembly_session.default_shrec(env={}) == ROOT.parent / "shared" / "data" / "shrec17"
    assert assembly_session.default_shrec(env={"HANDSYN_SHARED_DATA": "/d"}) == Path("/d/shrec17")
