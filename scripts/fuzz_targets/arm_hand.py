"""Fuzz target for arm + hand robot descriptions (issue 23 §1):

* ``arm-hand``: an arm + hand YAML (``arm:``, ``hand:``, ``mount:``, ``teleop:``; or ``sides:`` of a two-armed robot)
  mutated as text or as a YAML tree, loaded (:func:`handsyn.robots.arm_hand_spec.load_arm_hand`) and composed with
  MuJoCo (:func:`handsyn.robots.arm_hand.compose_model`). Seeds: the capsule test arm of tests/fixtures/robots/arm6
  with the packaged Mitra hand (its arm named by absolute path, so a case found anywhere finds it) and the packaged
  ``dual_iiwa_mitra``; no shared data needed.
* ``arm-link``: the command link in front of an arm + hand robot (``handsyn robots serve ARM_HAND_ROBOT``, what
  ``handsyn run --robot ARM --link`` talks to): a recorded session (hello, joint commands of every arm and hand
  joint, list and object form, status) mutated and written raw to a served arm6_mitra by a fake peer; the case
  passes when the server still answers a fresh client and every command it applied, and its target, lie within the
  composed robot's joint limits.
"""
from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _session(spec: Any) -> bytes:
    t = time.time()
    msgs: list[dict[str, Any]] = [{"v": 1, "type": "hello", "seq": 0, "t": t, "client": "handsyn"}]
    for k in range(1, 7):
        q = spec.lower + (spec.upper - spec.lower) * (k / 7)
        msgs.append({"v": 1, "type": "joint_command", "seq": k, "t": t + k / 30, "robot": spec.name,
                     "positions": [round(float(v), 6) for v in q]})
    msgs.append({"v": 1, "type": "joint_command", "seq": 7, "t": t + 0.3, "robot": spec.name,
                 "positions": {spec.joints[0]: 0.1, spec.joints[-1]: float(spec.upper[-1])}})
    msgs.append({"v": 1, "type": "status", "seq": 99, "t": t + 0.4})
    return b"".join(json.dumps(m).encode() + b"\n" for m in msgs)


def _arm_link(path: Path, yaml: Path, send_as_peer: Callable[[int, bytes], None]) -> Any:
    import numpy as np

    from handsyn.link import CommandClient, CommandServer, LogBackend, ServerThread
    from handsyn.robots.arm_hand_spec import load_arm_hand

    spec = load_arm_hand(yaml).robot
    applied: list[Any] = []

    class Kept(LogBackend):
        def apply(self, positions: Any, t: float) -> None:
            super().apply(positions, t)
            applied.append(np.array(positions, dtype=float))

    server = CommandServer(spec, Kept(spec), stale_timeout=1e9)
    with ServerThread(server) as srv:
        send_as_peer(srv.port, path.read_bytes())
        with CommandClient(f"tcp://127.0.0.1:{srv.port}") as c:   # still serving
            status = c.status(timeout=3.0)
    if status.get("robot") != spec.name or len(status.get("target", [])) != spec.n_joints:
        raise RuntimeError(f"the arm robot stopped answering: {str(status)[:200]}")
    for q in applied + [np.asarray(status["target"], dtype=float)]:
        if q.shape != (spec.n_joints,) or np.any(q < spec.lower - 1e-9) or np.any(q > spec.upper + 1e-9):
            raise RuntimeError(f"a command outside the arm + hand robot's limits was applied: {q.tolist()}")
    return status


def targets(harness: Any, work: Path) -> list:
    from handsyn.robots.arm_hand import compose_model
    from handsyn.robots.arm_hand_spec import load_arm_hand

    fixture = harness.FIX / "robots" / "arm6"
    if not fixture.is_dir():
        return []
    seeds = work / "seeds-arm-hand"
    if not (seeds / "DONE").is_file():
        shutil.rmtree(seeds, ignore_errors=True)
        seeds.mkdir(parents=True)
        for f in ("arm6.xml", "arm6.yaml"):
            shutil.copy(fixture / f, seeds / f)
        text = (fixture / "arm6_mitra.yaml").read_text().replace("robot: arm6.yaml", f"robot: {seeds / 'arm6.yaml'}")
        (seeds / "arm6_mitra.yaml").write_text(text)
        shipped = Path(harness.__file__).resolve().parents[1] / "src" / "handsyn" / "robots" / "data" / "arm_hands"
        shutil.copy(shipped / "dual_iiwa_mitra.yaml", seeds / "dual_iiwa_mitra.yaml")
        (seeds / "DONE").write_text("")

    def load(p: Path) -> Any:
        return compose_model(load_arm_hand(p))

    session = seeds / "arm_link_session.jsonl"
    if not session.is_file():
        session.write_bytes(_session(load_arm_hand(seeds / "arm6_mitra.yaml").robot))
    return [harness.Target("arm-hand", [str(seeds / "arm6_mitra.yaml"), str(seeds / "dual_iiwa_mitra.yaml")],
                           lambda p, s: [], lambda rng, data, path: harness.yaml_mutate(rng, data), ".yaml",
                           call=load),
            harness.Target("arm-link", [str(session)], lambda p, s: [],
                           lambda rng, data, path: harness.text_mutate(rng, data), ".jsonl",
                           call=lambda p: _arm_link(p, seeds / "arm6_mitra.yaml", harness.send_as_peer))]
