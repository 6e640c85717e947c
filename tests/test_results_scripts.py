"""scripts/evaluate_dynamic.py rewrites an experiment's results whole and records the commit that made them;
scripts/mimicry_bound.py's ceiling is an optimum."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from handsyn.robots import load_robot
from handsyn.robots.mimicry import RobotFingerDirections

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "fixtures"


def _script(name: str):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(ROOT / "scripts"))


def _git(*args: str) -> str | None:
    """git's answer in this checkout; None outside one (a source tarball), where provenance records None too."""
    try:
        r = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    except OSError:
        return None
    return r.stdout.strip() if r.returncode == 0 else None


@pytest.fixture
def keypoint_data(tmp_path):
    data = tmp_path / "data" / "mediapipe_keypoints"
    data.mkdir(parents=True)
    (data / "keypoint.csv").write_text((FIXTURES / "static" / "keypoint_sample.csv").read_text())
    return tmp_path / "data"


def test_evaluate_dynamic_rewrites_whole_and_records_the_commit(keypoint_data, tmp_path):
    ev = _script("evaluate_dynamic")
    out = tmp_path / "results"
    out.mkdir()
    # leftovers of an earlier run: a method that no longer exists, a stale number, the old merged file
    (out / "startstop_temporal-lda_confusion.csv").write_text("stale\n")
    (out / "startstop.json").write_text(json.dumps({"results": {"startstop_before_the_fix": {"accuracy": 0.1}}}))
    (out / "point_history_hmm_confusion.csv").write_text("another experiment's file\n")
    assert ev.main(["--data", str(keypoint_data), "--out", str(out), "--only", "startstop"]) == 0
    assert sorted(f.name for f in out.iterdir()) == ["point_history_hmm_confusion.csv", "startstop.json",
                                                      "startstop_keypoint_confusion.csv"]
    doc = json.loads((out / "startstop.json").read_text())
    assert set(doc["results"]) == {"startstop_keypoint"}
    assert 0.5 < doc["results"]["startstop_keypoint"]["accuracy"] <= 1.0   # 14 test rows, two poses
    prov = doc["provenance"]
    assert prov["commit"] == _git("rev-parse", "HEAD") and isinstance(prov["dirty"], (bool, type(None)))
    assert prov["date"].endswith("Z") and "--only startstop" in prov["command"]


def test_provenance_stamp_rewrites_a_results_file(tmp_path):
    pv = _script("provenance")
    f = tmp_path / "results.json"
    f.write_text(json.dumps({"mean_accuracy": 0.9, "provenance": {"commit": "old"}}))
    pv.stamp(f, command="handsyn synergies reproduce-olikkal -o x")
    doc = json.loads(f.read_text())
    assert doc["mean_accuracy"] == 0.9 and doc["provenance"]["commit"] == _git("rev-parse", "HEAD")
    assert doc["provenance"]["command"] == "handsyn synergies reproduce-olikkal -o x"
    # local changes count, except the outputs of `make results` themselves
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)docs/results",
                  ":(exclude)docs/images")
    assert doc["provenance"]["dirty"] is (None if status is None else bool(status))


def test_mimicry_ceiling_reaches_any_reachable_direction_and_never_falls_below_the_command():
    """scripts/mimicry_bound.py: the digit's joints are the ones that move it, and the optimum is an optimum."""
    mb = _script("mimicry_bound")
    spec = load_robot("mitra")
    rd = RobotFingerDirections(spec)
    rng = np.random.default_rng(0)
    index = rd.digits.index("index")
    joints = mb.digit_joints(rd, spec.reference.copy(), index)
    assert len(joints) >= 1 and all(spec.joints[j].lower().startswith("index") for j in joints), \
        [spec.joints[j] for j in joints]
    for d in range(len(rd.digits)):
        js = mb.digit_joints(rd, spec.reference.copy(), d)
        q = spec.lower + rng.uniform(0.2, 0.8, spec.n_joints) * (spec.upper - spec.lower)
        target = rd.from_command(q)[d]             # a direction the robot can reach
        start = spec.reference.copy()
        start[js] = spec.lower[js] + 0.05 * (spec.upper[js] - spec.lower[js])
        assert mb.ceiling(rd, start, target, d, js) > 0.999, rd.digits[d]
        person = np.array([0.0, -0.6, 0.8])        # pointing back into the palm: not reachable by every digit
        at_cmd = float(person @ rd.from_command(start)[d])
        assert at_cmd - 1e-9 <= mb.ceiling(rd, start, person, d, js) <= 1.0
