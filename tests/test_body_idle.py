"""``train body --idle``: an ``idle`` class cut from UTKinect's unannotated frames, treated as no gesture live."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.body.skeletons import (IDLE_LABEL, read_utkinect_idle, read_utkinect_recording,
                                    write_skeleton_npz)
from handsyn.body import load_body_model

FIXTURE_NPZ = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


def _annotated(label_file: Path) -> dict[str, list[tuple[int, int]]]:
    """Annotated segments (frame ids) per recording, read straight from actionLabel.txt (NaN rows skipped)."""
    out: dict[str, list[tuple[int, int]]] = {}
    cur = ""
    for ln in (x.strip() for x in label_file.read_text().splitlines()):
        if ln and ":" not in ln:
            cur = ln
            out[cur] = []
        elif ln and "NaN" not in ln:
            a, b = ln.split(":")[1].split()
            out[cur].append((int(a), int(b)))
    return out


def test_idle_pieces_lie_outside_every_annotated_segment():
    joints = shared_path("kinect_skeletons/UTKinect/joints")
    idle = read_utkinect_idle(joints, subjects=[1, 2, 3])
    segs = _annotated(joints / "actionLabel.txt")
    assert len(idle) > 10 and set(idle.labels) == {IDLE_LABEL} and set(idle.subjects) == {1, 2, 3}
    cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for piece, pid in zip(idle.sequences, idle.ids):
        rec, first = pid.rsplit(f"_{IDLE_LABEL}_", 1)
        if rec not in cache:
            cache[rec] = read_utkinect_recording(joints / f"joints_{rec}.txt")
        ids, frames = cache[rec]
        k = int(np.flatnonzero(ids == int(first))[0])
        assert 20 <= len(piece) <= 60
        np.testing.assert_array_equal(piece, frames[k:k + len(piece)])   # consecutive frames of the recording
        inside = [(a, b) for a, b in segs[rec] for f in ids[k:k + len(piece)] if a <= f <= b]
        assert not inside, (pid, inside[:1])


def test_idle_needs_whole_recordings(tmp_path, capsys):
    for fmt, data, why in (("msr3d", tmp_path, "msr3d holds already-segmented actions"),
                           ("skeleton-npz", FIXTURE_NPZ, "no unannotated frames between them")):
        rc = main(["train", "body", "--data", str(data), "--format", fmt, "--idle", "-o", str(tmp_path / "m.zip")])
        err = capsys.readouterr().err
        assert rc == 2 and "--idle needs whole recordings" in err and why in err, err
    assert not (tmp_path / "m.zip").exists()


# the idle model takes ~1.5 min to train (the two-model novelty's calibration folds): both tests that use it run on
# one xdist worker (make test's --dist loadgroup), so it is trained once, not once per worker
IDLE_MODEL_GROUP = pytest.mark.xdist_group("body_idle_model")


@pytest.fixture(scope="module")
def idle_model(tmp_path_factory):
    """temporal-lda with an idle class, trained by the CLI on UTKinect subjects 2-10 (subject 1 held out)."""
    src = shared_path("kinect_skeletons/UTKinect/joints")
    d = tmp_path_factory.mktemp("utk")
    lines = src.joinpath("actionLabel.txt").read_text().splitlines()
    keep, out = False, []
    for ln in lines:   # the label file without subject 1 (its joints files stay where they are, linked)
        if ln.strip() and ":" not in ln:
            keep = not ln.strip().startswith("s01_")
        if keep:
            out.append(ln)
    (d / "actionLabel.txt").write_text("\n".join(out) + "\n")
    for f in src.glob("joints_s*.txt"):
        (d / f.name).symlink_to(f)
    model = d / "idle.zip"
    assert main(["train", "body", "--data", str(d), "--format", "utkinect", "--method", "temporal-lda", "--idle",
                 "-o", str(model)]) == 0
    return model


@IDLE_MODEL_GROUP
def test_trained_model_has_the_idle_class_and_predict_seq_says_idle(tmp_path, idle_model):
    model, meta = load_body_model(idle_model)
    assert IDLE_LABEL in model.classes_ and len(model.classes_) == 11 and meta["idle_pieces"] > 50
    src = shared_path("kinect_skeletons/UTKinect/joints")
    idle = read_utkinect_idle(src, subjects=[1])   # the unseen subject's unannotated pieces
    proba = model.predict_proba(idle.sequences, idle.joints)
    assert np.mean(model.classes_[proba.argmax(1)] == IDLE_LABEL) > 0.5
    # predict-seq writes the label string itself
    npz = write_skeleton_npz(tmp_path / "idle.npz", idle)
    out = tmp_path / "p.csv"
    assert main(["predict-seq", str(idle_model), str(npz), "--format", "skeleton-npz", "-o", str(out)]) == 0
    text = out.read_text()
    assert f",{IDLE_LABEL}," in text


@IDLE_MODEL_GROUP
def test_social_run_reacts_to_no_idle_decision(tmp_path, idle_model):
    joints = shared_path("kinect_skeletons/UTKinect/joints")
    out = tmp_path / "out"
    assert main(["social", "run", "--skeleton", str(joints / "joints_s01_e01.txt"), "--model", str(idle_model),
                 "-o", str(out), "--speed", "20", "--no-render"]) == 0
    ev = json.loads((out / "events.json").read_text())
    assert ev["status"] == "completed" and ev["perception"]["idle_decisions"] > 0
    assert ev["perception"]["idle_decisions"] < ev["perception"]["decisions"]
    labels = [r.get("label", r.get("gesture")) for r in ev["reactions"]]
    assert IDLE_LABEL not in labels and IDLE_LABEL not in (ev.get("unanswered") or {})
    assert [r for r in ev["reactions"] if "gesture" in r]   # the real gestures are still answered
