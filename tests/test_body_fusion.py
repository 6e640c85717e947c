"""Hand + body fusion from one camera (issue 21 §4, paper 004): ``pose --with-hands``, ``fused-energy``,
``train body --with-hands``, the model file, the missing-hand rule and the one error for input without hands.

The recordings are real: ``fixtures/skeletons/gesture_hands.npz`` is MediaPipe Pose + Hands on the shared gesture
video (``scripts/fusion_recordings.py``), and one test runs the real detectors on that video.
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import one_error_line, shared_path
from handsyn.body.fused import HAND_VALUES, FusedPostureClassifier, fused_frame_rows, hand_frame_features
from handsyn.body.live import BodyStreamRecognizer
from handsyn.body.model_file import load_body_model, save_body_model
from handsyn.body.pose import POSE_JOINTS
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.body.skeletons import SkeletonSet, read_skeleton_npz, write_skeleton_npz
from handsyn.cli.main import main
from handsyn.errors import InputError, ModelFileError

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "gesture_hands.npz"


def _split(block: int = 3) -> tuple[SkeletonSet, SkeletonSet]:
    s = read_skeleton_npz(FIXTURE)
    return s.subset(s.subjects != block), s.subset(s.subjects == block)


def _fit(s: SkeletonSet, **kw) -> BodySequenceRecognizer:
    kw.setdefault("hand_weight", 1.0)
    kw.setdefault("reject", False)
    return BodySequenceRecognizer("fused-energy", **kw).fit(s.sequences, s.labels, s.joints, subjects=s.subjects,
                                                            hands=s.hands)


def test_the_fixture_holds_real_hands_where_the_video_shows_them():
    s = read_skeleton_npz(FIXTURE)
    assert len(s) == 62 and s.hands is not None and s.joints == POSE_JOINTS
    for lab, h in zip(s.labels, s.hands):
        seen = np.isfinite(h).all(axis=(2, 3)).mean(0)     # share of frames each hand is seen (left, right)
        if lab == "arms_down":
            assert seen.max() == 0          # the hands are below the picture
        elif lab.startswith("right_"):
            assert seen[0] == 0 and seen[1] > 0.5
        else:                              # the mirrored video: the same hand, now the subject's left
            assert seen[1] == 0 and seen[0] > 0.5


def test_an_unseen_hand_is_explicit_a_flag_and_the_training_mean_never_zeros():
    s = read_skeleton_npz(FIXTURE)
    h = s.hands[int(np.flatnonzero(s.labels == "right_thumb_up")[0])]
    f = hand_frame_features(h)
    assert f.shape == (5, HAND_VALUES)
    assert (f[:, 0] == 0).all() and np.isnan(f[:, 1:16]).all()           # left: not seen, no angles
    assert (f[:, 16] == 1).all() and np.isfinite(f[:, 17:]).all()        # right: seen, 15 angles
    tr, _ = _split()
    m = _fit(tr)
    fp = m.estimator_
    rows = fused_frame_rows(s.sequences[0][:2], s.hands[0][:2], s.joints)   # arms_down: no hand at all
    filled = fp._filled(rows)
    assert np.allclose(filled[:, 22:37], fp.hand_mean_[0]) and np.allclose(filled[:, 38:], fp.hand_mean_[1])
    assert fp.hand_mean_[1].min() > 1.0        # a real hand's mean angles, not a straight (0 degree) hand


def test_fusion_names_unseen_time_blocks_and_both_parts_count():
    # leave the last time block out: its clips are later frames of each hold than every training clip
    tr, te = _split(3)
    m = _fit(tr)
    assert m.needs_hands_ and m.chosen_method_ == "fused-energy"
    acc = np.mean(m.predict(te.sequences, te.joints, hands=te.hands) == te.labels)
    assert acc >= 0.9
    p = m.predict_proba(te.sequences, te.joints, hands=te.hands)
    assert p.shape == (len(te), 5) and np.allclose(p.sum(1), 1)
    # the same clips with both hands hidden: the thumbs-up are no longer thumbs-up of the right hand
    hidden = [np.full_like(h, np.nan) for h in te.hands]
    thumbs = te.labels == "right_thumb_up"
    pred = m.predict(te.sequences, te.joints, hands=hidden)
    assert np.mean(pred[thumbs] == "right_thumb_up") < np.mean(
        m.predict(te.sequences, te.joints, hands=te.hands)[thumbs] == "right_thumb_up")


def test_hand_weight_is_chosen_on_subject_disjoint_folds():
    tr, _ = _split(3)
    m = _fit(tr, hand_weight=None)
    assert m.hand_weight_ in (0.25, 0.5, 1.0, 2.0, 4.0)
    assert m.hand_weight_selection_.startswith("leave one subject out, 2 subjects: 0.25 ")


def test_a_model_with_hands_given_no_hands_is_one_clear_error(tmp_path, capsys):
    tr, te = _split(3)
    m = _fit(tr)
    with pytest.raises(InputError, match="trained with hands .* but the input has none"):
        m.predict(te.sequences, te.joints)
    with pytest.raises(InputError, match="the camera stream has none"):
        BodyStreamRecognizer(m, POSE_JOINTS, window=5, hop=5, source="camera")
    path = tmp_path / "fused.hsm"
    save_body_model(m, path)
    body_only = SkeletonSet(te.sequences, te.joints, te.labels, te.subjects, te.ids)
    write_skeleton_npz(tmp_path / "body.npz", body_only)
    assert main(["predict-seq", str(path), str(tmp_path / "body.npz"), "--format", "skeleton-npz",
                 "-o", str(tmp_path / "p.csv")]) == 2
    line = one_error_line(capsys)
    assert "fused.hsm: this body model was trained with hands" in line and "body.npz has none" in line
    assert "handsyn pose --with-hands" in line
    # hand arrays present but no hand seen in any frame: the same error, saying so
    blind = SkeletonSet(te.sequences, te.joints, te.labels, te.subjects, te.ids,
                        hands=[np.full_like(h, np.nan) for h in te.hands])
    write_skeleton_npz(tmp_path / "blind.npz", blind)
    assert main(["evaluate-body", "--data", str(tmp_path / "blind.npz"), "--format", "skeleton-npz",
                 "--model", str(path)]) == 2
    assert "no hand is seen in any of its 100 frames" in one_error_line(capsys)


def test_social_run_refuses_a_model_that_reads_hands_on_a_recording_without_them_at_once(tmp_path, capsys):
    tr, te = _split(3)
    path = tmp_path / "fused.hsm"
    save_body_model(_fit(tr), path)
    body_only = tmp_path / "body.npz"
    write_skeleton_npz(body_only, SkeletonSet(te.sequences, te.joints, te.labels, te.subjects, te.ids))
    assert main(["social", "run", "--skeleton", str(body_only), "--model", str(path), "-o", str(tmp_path / "s")]) == 2
    line = one_error_line(capsys)
    assert "a replayed skeleton recording has none" in line and "handsyn pose --with-hands" in line
    assert not (tmp_path / "s").exists()     # nothing started


@pytest.mark.slow
def test_social_run_reacts_to_the_fused_models_gestures_of_an_unseen_block(tmp_path, capsys):
    """A skeleton-npz recorded with hands (real Pose + Hands) replayed to the social robot: the fused model, trained
    on the other two blocks of the video, recognises the held-out block's thumbs from the hands it carries."""
    tr, te = _split(3)
    path = tmp_path / "fused.hsm"
    save_body_model(_fit(tr, reject=True), path)
    rec = tmp_path / "block3.npz"
    write_skeleton_npz(rec, te)
    table = tmp_path / "reactions.yaml"
    table.write_text("reactions:\n  praise: {expression: happy, motion: none, utterance: Thank you.}\n"
                     "  weakly_agree: {expression: head_nod, motion: none}\n"
                     "aliases: {right_thumb_up: praise, left_thumb_up: weakly_agree}\n")
    out = tmp_path / "s"
    assert main(["social", "run", "--skeleton", str(rec), "--model", str(path), "--reactions", str(table),
                 "--window", "5", "--hop", "5", "--speed", "10", "--no-render", "-o", str(out)]) == 0
    ev = json.loads((out / "events.json").read_text())
    assert ev["status"] == "completed", ev["status"]
    per = ev["perception"]
    assert per["bad_frames"] == 0 and per["decisions"] == len(np.concatenate(te.sequences)) // 5, per
    said = [r.get("label", r.get("gesture")) for r in ev["reactions"]]
    # block 3 shows right thumbs first, then left ones (the mirrored video): both are answered, in that order
    assert "right_thumb_up" in said and "left_thumb_up" in said, said
    assert said.index("right_thumb_up") < said.index("left_thumb_up"), said


def test_live_stream_with_hands_decides_and_counts_frames_without_them():
    tr, te = _split(3)
    m = _fit(tr)
    live = BodyStreamRecognizer(m, POSE_JOINTS, window=5, hop=5, source="camera", with_hands=True)
    i = int(np.flatnonzero(te.labels == "right_thumb_up")[0])
    got = [live.push(f, t / 25, hands=h) for t, (f, h) in enumerate(zip(te.sequences[i], te.hands[i]))]
    assert got[-1] is not None and got[-1].label == "right_thumb_up" and got[:-1] == [None] * 4
    assert live.push(te.sequences[i][0], 1.0) is None and live.counters.bad_frames == 1   # no hands: bad frame


def test_model_file_round_trip_and_validation(tmp_path):
    tr, te = _split(3)
    m = _fit(tr, reject=True)
    assert np.isfinite(m.reject_threshold_)
    path = tmp_path / "fused.hsm"
    save_body_model(m, path, metadata={"with_hands": True})
    back, meta = load_body_model(path)
    assert back.needs_hands_ and meta["with_hands"] and back.hand_weight_ == 1.0
    a = m.predict_open(te.sequences, te.joints, hands=te.hands)
    assert list(back.predict_open(te.sequences, te.joints, hands=te.hands)) == list(a)
    np.testing.assert_allclose(back.novelty(te.sequences, te.joints, hands=te.hands),
                               m.novelty(te.sequences, te.joints, hands=te.hands), rtol=1e-9)
    # a file claiming no hands for a fused model, or a bad array, is refused naming the key
    import json

    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    pj = next(n for n in members if n.endswith(".json") and b"needs_hands" in members[n])
    doc = json.loads(members[pj])
    params = doc.get("params", doc)
    params["needs_hands"] = False
    bad = tmp_path / "bad.hsm"
    with zipfile.ZipFile(bad, "w") as z:
        for n, b in members.items():
            z.writestr(n, json.dumps(doc).encode() if n == pj else b)
    with pytest.raises(ModelFileError, match="needs_hands False disagrees with method 'fused-energy'"):
        load_body_model(bad)


def test_skeleton_npz_hands_are_validated(tmp_path):
    s = read_skeleton_npz(FIXTURE)
    s = s.subset(np.flatnonzero(s.labels == "right_thumb_up")[:3])
    assert np.isfinite(s.hands[1][:, 1]).all()     # the right hand seen in every frame
    arrays = {f"seq{i:03d}": q for i, q in enumerate(s.sequences)}
    arrays["joints"] = np.array(s.joints)
    hands = {f"hands{i:03d}": h for i, h in enumerate(s.hands)}

    def write(extra: dict) -> Path:
        p = tmp_path / "h.npz"
        np.savez(p, **arrays, **extra)
        return p

    assert read_skeleton_npz(write(hands)).hands is not None
    assert read_skeleton_npz(write({})).hands is None
    with pytest.raises(InputError, match="hands002 has no partner"):
        read_skeleton_npz(write({k: v for k, v in hands.items() if k != "hands002"}))
    with pytest.raises(InputError, match="hands001 has shape \\(5, 21, 3\\), expected \\(5 frames of seq001"):
        read_skeleton_npz(write({**hands, "hands001": hands["hands001"][:, 1]}))
    part = hands["hands001"].copy()
    part[2, 1, 4, 0] = np.nan
    with pytest.raises(InputError, match="hands001 frame 2: the right hand is partly NaN"):
        read_skeleton_npz(write({**hands, "hands001": part}))
    far = hands["hands001"].copy()
    far[0, 1, 0, 2] = 50.0
    with pytest.raises(InputError, match="right hand landmark 0, z = 50: not a hand world landmark"):
        read_skeleton_npz(write({**hands, "hands001": far}))


def test_fused_posture_classifier_refuses_bad_rows():
    with pytest.raises(InputError, match="recording 0 has shape \\(3, 10\\)"):
        FusedPostureClassifier().fit([np.zeros((3, 10))], ["a"])
    with pytest.raises(InputError, match="hand_weight must be a number > 0"):
        FusedPostureClassifier(hand_weight=0).fit([np.zeros((3, 53))], ["a"])
    rows = np.zeros((2, 53))
    rows[:, 21] = 0.5
    with pytest.raises(InputError, match="presence flags must be 0 or 1"):
        FusedPostureClassifier().fit([rows], ["a"])


@pytest.mark.slow
def test_real_pose_and_hands_on_the_shared_video(tmp_path, capsys):
    video = shared_path("hand_media", "samples_gesture_test_video.mp4")
    assert main(["pose", str(video), "--with-hands", "--max-frames", "70", "--labels", "x", "--subject", "1",
                 "-o", str(tmp_path / "v.npz")]) == 0
    assert "left hand seen in 0 of 70 frames" in capsys.readouterr().out
    s = read_skeleton_npz(tmp_path / "v.npz")
    seq, h = s.sequences[0], s.hands[0]
    assert seq.shape == (70, len(POSE_JOINTS), 3) and h.shape == (70, 2, 21, 3)
    assert np.isfinite(seq).all()                                       # her body is in every frame
    seen = np.isfinite(h).all(axis=(2, 3))
    assert not seen[:20].any()                                          # arms down: no hand in the picture
    assert seen[62:, 1].all() and not seen[:, 0].any()                  # the thumbs-up: her right hand
    ang = hand_frame_features(h[62:])[:, 17:]
    # the thumb-up: the four fingers curled (their PIP joints), the thumb straight (its IP joint)
    assert np.median(ang[:, [4, 7, 10, 13]]) > 60 and np.median(ang[:, 2]) < 40
    # the recording trains with the fixture's classes and is recognised (the fixture's blocks 1-2 train)
    tr, _ = _split(3)
    m = _fit(tr)
    pred = m.predict([seq[62:70]], s.joints, hands=[h[62:70]])
    assert pred[0] == "right_thumb_up"


def test_train_body_with_hands_cli(tmp_path, capsys):
    tr, te = _split(3)
    write_skeleton_npz(tmp_path / "train.npz", tr)
    write_skeleton_npz(tmp_path / "test.npz", te)
    model = tmp_path / "fused.hsm"
    assert main(["train", "body", "--data", str(tmp_path / "train.npz"), "--format", "skeleton-npz",
                 "--with-hands", "-o", str(model)]) == 0
    out = capsys.readouterr().out
    assert "hand weight" in out and "leave one subject out, 2 subjects" in out and "trained fused-energy" in out
    assert main(["evaluate-body", "--data", str(tmp_path / "test.npz"), "--format", "skeleton-npz",
                 "--model", str(model)]) == 0
    acc = float(capsys.readouterr().out.split("accuracy ")[1].split(" %")[0])
    assert acc >= 90.0
    assert main(["train", "body", "--data", str(tmp_path / "train.npz"), "--format", "skeleton-npz",
                 "--with-hands", "--method", "temporal-lda", "-o", str(model)]) == 2
    assert "--with-hands trains fused-energy" in one_error_line(capsys)


def test_reject_data_with_hands_is_a_class_of_the_fused_model_and_needs_its_hands():
    s = read_skeleton_npz(FIXTURE)
    # arms_down (the hands below the picture) as the user's non-gesture, the other 4 gestures taught
    rej, taught = s.subset(s.labels == "arms_down"), s.subset(s.labels != "arms_down")
    tr, te = taught.subset(taught.subjects != 3), taught.subset(taught.subjects == 3)
    fit = lambda **kw: BodySequenceRecognizer("fused-energy", hand_weight=1.0).fit(   # noqa: E731
        tr.sequences, tr.labels, tr.joints, subjects=tr.subjects, hands=tr.hands, reject_sequences=rej.sequences,
        reject_subjects=rej.subjects, **kw)
    m = fit(reject_hands=rej.hands)
    assert "unknown" in m.classes_ and "--reject-data" in m.reject_how_
    assert set(m.predict(rej.sequences, rej.joints, hands=rej.hands)) == {"unknown"}   # trained on them
    assert np.mean(m.predict_open(te.sequences, te.joints, hands=te.hands) == te.labels) >= 0.8
    with pytest.raises(InputError, match="--reject-data"):
        fit()
