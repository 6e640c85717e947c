"""Fuzz target for arm + hand robot descriptions (issue 23 §1):

* ``arm-hand``: an arm + hand YAML (``arm:``, ``hand:``, ``mount:``, ``teleop:``; or ``sides:`` of a two-armed robot)
  mutated as text or as a YAML tree, loaded (:func:`handsyn.robots.arm_hand_spec.load_arm_hand`) and composed with
  MuJoCo (:func:`handsyn.robots.arm_hand.compose_model`). Seeds: the capsule test arm of tests/fixtures/robots/arm6
  with the packaged Mitra hand (its arm named by absolute path, so a case found anywhere finds it) and the packaged
  ``dual_iiwa_mitra``; no shared data needed.
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any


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

    return [harness.Target("arm-hand", [str(seeds / "arm6_mitra.yaml"), str(seeds / "dual_iiwa_mitra.yaml")],
                           lambda p, s: [], lambda rng, data, path: harness.yaml_mutate(rng, data), ".yaml",
                           call=load)]
