"""`make results*` without the shared data: one clear message, a non-zero exit, nothing deleted or installed.

The check runs when make reads the Makefile, before any recipe (so before `setup` could install anything and
before a results folder is removed); the dry run (`make -n`) goes first, so a broken check fails the test
without a real run ever starting.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ["results", "results-static", "results-olikkal", "results-emg", "results-synergy-control",
           "results-mimicry", "results-body", "results-dynamic"]

pytestmark = pytest.mark.skipif(shutil.which("make") is None or shutil.which("git") is None
                                or not (ROOT / ".git").exists(),
                                reason="needs make, git and a git checkout of the repository")


def _docs_results_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "--", "docs/results", "docs/images"], cwd=ROOT,
                          capture_output=True, text=True, check=True).stdout


def _make(*args: str, venv: Path) -> subprocess.CompletedProcess:
    # VENV points at a folder that does not exist and PYTHON at `false`: were the check to let a recipe run,
    # `setup` would fail at once instead of installing anything
    return subprocess.run(["make", "-C", str(ROOT), *args, f"VENV={venv}", "PYTHON=false"],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("target", TARGETS)
def test_results_target_without_shared_data_stops_before_touching_anything(target, tmp_path):
    before = _docs_results_status()
    venv = tmp_path / "no-venv"
    for dry in (True, False):
        r = _make(*(["-n"] if dry else []), target, "SHARED_DATA=/nonexistent", venv=venv)
        assert r.returncode != 0, (dry, r.stdout)
        assert "SHARED_DATA=/nonexistent does not exist" in r.stderr, r.stderr
        assert "SHARED_DATA=/path/to/shared/data" in r.stderr and "nothing was run or deleted" in r.stderr
        assert "rm -rf" not in r.stdout and "Traceback" not in r.stderr
    assert _docs_results_status() == before
    assert not venv.exists()


def test_results_names_each_missing_input(tmp_path):
    data = tmp_path / "data"
    (data / "asl_letters").mkdir(parents=True)
    (data / "asl_letters" / "asl_letters.csv").write_text("")
    before = _docs_results_status()
    r = _make("results-static", "results-olikkal", f"SHARED_DATA={data}", venv=tmp_path / "no-venv")
    assert r.returncode != 0
    assert f"input not found: {data}/hand_media/human_hand_video.mp4 {data}/mediapipe_keypoints/keypoint.csv;" \
        in r.stderr, r.stderr
    assert str(data / "asl_letters") not in r.stderr.split("input not found:")[1].split(";")[0]
    assert _docs_results_status() == before


def test_other_targets_do_not_check_the_shared_data(tmp_path):
    """`make -n clean` (or test, demo) with no shared data is not refused: only results targets read it."""
    r = _make("-n", "clean", "SHARED_DATA=/nonexistent", venv=tmp_path / "no-venv")
    assert r.returncode == 0, r.stderr
    assert "rm -rf" in r.stdout


def test_recorded_command_is_one_a_user_can_run_from_the_repository_root(monkeypatch, tmp_path):
    """Paths inside the checkout are recorded relative to its root, and the make target beside the command."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("provenance_script", ROOT / "scripts" / "provenance.py")
    prov = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prov)
    cmd = prov.script_command([str(ROOT / "scripts" / "evaluate_dynamic.py"), "--out",
                               str(ROOT / "docs" / "results" / "dynamic"), f"--cache={ROOT}/build/cache",
                               "--data", "../shared/data", "--only", "history"])
    assert cmd == ("python scripts/evaluate_dynamic.py --out docs/results/dynamic --cache=build/cache "
                   "--data ../shared/data --only history")
    monkeypatch.setenv("HANDSYN_RESULTS_TARGET", "make results-dynamic")
    p = prov.provenance("python scripts/evaluate_dynamic.py")
    assert p["make"] == "make results-dynamic" and p["command"] == "python scripts/evaluate_dynamic.py"
    assert isinstance(p["dirty"], bool) and len(p["commit"]) == 40


def test_partial_dynamic_run_records_its_experiments_in_the_make_command(tmp_path):
    """`make results-dynamic DYNAMIC_ONLY='history'` reruns only those experiments: the make command each file
    records says so (a bare `make results-dynamic` would rerun all of them)."""
    data = tmp_path / "data"
    (data / "shrec17").mkdir(parents=True)
    (data / "mediapipe_keypoints").mkdir()
    for name in ("point_history.csv", "keypoint.csv"):
        (data / "mediapipe_keypoints" / name).write_text("")
    venv = tmp_path / "no-venv"
    r = _make("-n", "results-dynamic", f"SHARED_DATA={data}", "DYNAMIC_ONLY=history startstop", venv=venv)
    assert r.returncode == 0, r.stderr
    assert (f"HANDSYN_RESULTS_TARGET='make results-dynamic SHARED_DATA={data} "
            "DYNAMIC_ONLY=\"history startstop\"'") in r.stdout, r.stdout
    assert "--only history startstop" in r.stdout and "rm -rf docs/results/dynamic" not in r.stdout
    r = _make("-n", "results-dynamic", f"SHARED_DATA={data}", venv=venv)
    assert f"HANDSYN_RESULTS_TARGET='make results-dynamic SHARED_DATA={data}'" in r.stdout, r.stdout
    assert not venv.exists()


def test_images_record_the_commit_that_made_them(tmp_path):
    """`make images` (the last part of `make results`) writes docs/images/provenance.json beside the pictures it
    makes, with the command and the make target."""
    data = tmp_path / "shared"                      # the inputs make checks before anything runs
    (data / "robot_hands").mkdir(parents=True)
    (data / "hand_media").mkdir()
    (data / "hand_media" / "samples_gesture_test_video.mp4").write_bytes(b"")
    r = _make("-n", "images", f"SHARED_DATA={data}", venv=tmp_path / "no-venv")
    assert r.returncode == 0, r.stderr
    assert (f"HANDSYN_RESULTS_TARGET='make images SHARED_DATA={data}' " in r.stdout
            and "scripts/provenance.py record docs/images/provenance.json" in r.stdout), r.stdout
    assert "docs/images/side_by_side.png docs/images/demo_frame.png" in r.stdout
