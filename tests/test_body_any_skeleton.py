"""Any skeleton layout, the compact default model and open-set rejection, on real skeletons.

Fixtures: ``tests/fixtures/skeletons/utkinect_openni15_small.npz`` (UTKinect subjects 1-4 cut to the 15 OpenNI
joints, no hip or shoulder centre) and ``msr3d_small.npz`` (MSRAction3D, 20 Kinect joints); see SOURCE.md there.
"""
from __future__ import annotations

import io
import json
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import SHARED_DATA, shared_path
from handsyn.body.joint_names import canonical_layout, canonical_name, require_joints, to_canonical
from handsyn.body.live import BodyStreamRecognizer
from handsyn.body.model_file import load_body_model, save_body_model
from handsyn.body.rejection import REJECT_LABEL, calibrate_threshold, operating_point
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.body.skeletons import MSR3D_JOINTS, SkeletonSet, read_msr3d, read_skeleton_npz, write_skeleton_npz
from handsyn.cli import main
from handsyn.errors import InputError, ModelFileError

FIX = Path(__file__).parent / "fixtures" / "skeletons"
OPENNI = FIX / "utkinect_openni15_small.npz"
MSR_SMALL = FIX / "msr3d_small.npz"
COCO17 = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder", "left_elbow",
          "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
          "right_ankle")
KINECT_V2 = ("spine_base", "spine_mid", "neck", "head", "shoulder_left", "elbow_left", "wrist_left", "hand_left",
             "shoulder_right", "elbow_right", "wrist_right", "hand_right", "hip_left", "knee_left", "ankle_left",
             "foot_left", "hip_right", "knee_right", "ankle_right", "foot_right", "spine_shoulder", "hand_tip_left",
             "thumb_left", "hand_tip_right", "thumb_right")


@pytest.fixture(scope="module")
def openni() -> SkeletonSet:
    return read_skeleton_npz(OPENNI)


# -- the vocabulary ------------------------------------------------------------------------------------------------
def test_openni15_gets_both_centres_derived_from_real_joints(openni):
    layout = canonical_layout(openni.joints)
    assert layout.derived == {"shoulder_center": ("left_shoulder", "right_shoulder"),
                              "hip_center": ("left_hip", "right_hip")}
    assert "spine" in layout.names and "neck" in layout.names   # torso -> spine; neck kept as itself
    seq = openni.sequences[0]
    out = layout.apply(seq)
    j = list(openni.joints)
    np.testing.assert_allclose(out[:, layout.names.index("hip_center")],
                               (seq[:, j.index("left_hip")] + seq[:, j.index("right_hip")]) / 2)
    np.testing.assert_allclose(out[:, layout.names.index("spine")], seq[:, j.index("torso")])


@pytest.mark.parametrize("names, derived", [
    (KINECT_V2, set()),                                               # every reference joint is given
    (COCO17, {"shoulder_center", "hip_center", "spine", "head"}),
    (MSR3D_JOINTS, set()),
])
def test_common_layouts_reach_the_reference_joints(names, derived):
    layout = canonical_layout(names)
    assert set(layout.derived) == derived
    for need in ("hip_center", "shoulder_center", "spine", "head", "left_shoulder", "right_hip"):
        assert need in layout.names
    if names is KINECT_V2:
        assert canonical_name("spine_base") == "hip_center" and canonical_name("hand_tip_left") == "left_hand_tip"
        assert layout.names[layout.source.index("spine_shoulder")] == "shoulder_center"


def test_mediapipe_pose_33_names_get_head_hands_and_centres():
    mp33 = ("nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
            "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
            "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
            "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
            "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index")
    layout = canonical_layout(mp33)
    assert {"head", "left_hand", "right_hand", "hip_center", "shoulder_center", "spine"} <= set(layout.derived)
    assert layout.names[layout.source.index("left_foot_index")] == "left_foot"
    x = np.random.default_rng(0).normal(size=(3, 33, 3))
    out = layout.apply(x)
    np.testing.assert_allclose(out[:, layout.names.index("head")], (x[:, 7] + x[:, 8]) / 2)
    # spine = mean of the two (derived) centres, each weighing one half
    np.testing.assert_allclose(out[:, layout.names.index("spine")], (x[:, 11] + x[:, 12] + x[:, 23] + x[:, 24]) / 4)


def test_spine_weights_a_given_centre_like_a_derived_one():
    layout = canonical_layout(["shoulder_center", "left_hip", "right_hip", "head"])
    x = np.random.default_rng(1).normal(size=(2, 4, 3))
    spine = layout.apply(x)[:, layout.names.index("spine")]
    np.testing.assert_allclose(spine, 0.5 * x[:, 0] + 0.25 * (x[:, 1] + x[:, 2]))
    np.testing.assert_allclose(layout.weights() @ x[0], layout.apply(x[0]))


def test_a_lost_source_joint_makes_the_derived_joint_nan(openni):
    seq = openni.sequences[0].copy()
    seq[3, list(openni.joints).index("left_hip")] = np.nan
    out = canonical_layout(openni.joints).apply(seq)
    assert np.isnan(out[3, -1]).all() and np.isfinite(out[4, -1]).all()


def test_nothing_to_derive_from_names_what_is_missing_and_what_was_found(openni):
    keep = [list(openni.joints).index(j) for j in ("head", "neck", "left_hand", "right_hand")]
    few = SkeletonSet([s[:, keep] for s in openni.sequences], ("head", "neck", "left_hand", "right_hand"),
                      openni.labels, openni.subjects)
    with pytest.raises(InputError) as e:
        BodySequenceRecognizer("moving-pose-prototypes").fit(few.sequences, few.labels, few.joints)
    msg = str(e.value)
    assert "hip_center (or, to derive it, left_hip + right_hip)" in msg
    assert "shoulder_center (or, to derive it, left_shoulder + right_shoulder)" in msg
    assert "it has: head, neck, left_hand, right_hand" in msg
    with pytest.raises(InputError, match="'spine_base' and 'hip_center' both name the joint 'hip_center'"):
        canonical_layout(["spine_base", "hip_center", "head"])
    with pytest.raises(InputError, match="needs joint[(]s[)] left_wrist, which the skeleton lacks"):
        require_joints(openni.joints, ["left_wrist"])


# -- the compact default on a real 15-joint skeleton, through the CLI -------------------------------------------
def _split_npz(data: SkeletonSet, tmp: Path) -> tuple[Path, Path]:
    tr, te = tmp / "train.npz", tmp / "test.npz"
    write_skeleton_npz(tr, data.subset(data.subjects <= 3))
    write_skeleton_npz(te, data.subset(data.subjects == 4))
    return tr, te


def test_openni15_npz_trains_and_predicts_with_auto_through_the_cli(openni, tmp_path, capsys):
    tr, te = _split_npz(openni, tmp_path)
    model = tmp_path / "m.hsm"
    assert main(["train", "body", "--data", str(tr), "--format", "skeleton-npz", "-o", str(model)]) == 0
    out = capsys.readouterr().out
    assert "auto chose" in out and "rejection: novelty above" in out
    assert main(["predict-seq", str(model), str(te), "--format", "skeleton-npz", "-o", str(tmp_path / "p.csv")]) == 0
    p = pd.read_csv(tmp_path / "p.csv")
    truth = openni.labels[openni.subjects == 4]
    assert list(p.columns) == ["id", "predicted", "score", "novelty", "decision"]
    assert np.mean(p["predicted"] == truth) >= 0.7          # an unseen subject, 10 actions (chance 0.1)
    assert set(p["decision"]) <= set(openni.labels) | {REJECT_LABEL}
    m, _ = load_body_model(model)
    assert "hip_center" in m.joints_ and "shoulder_center" in m.joints_ and np.isfinite(m.reject_threshold_)
    assert model.stat().st_size <= 2 * 2 ** 20
    # predict-seq's --threshold overrides the stored point: off never refuses, 0 refuses every novel sequence
    stored = np.mean(p["decision"] == REJECT_LABEL)
    for thr, refused in (("off", 0.0), ("0", float(np.mean(p["novelty"] > 0)))):
        assert main(["predict-seq", str(model), str(te), "--format", "skeleton-npz", "--threshold", thr,
                     "-o", str(tmp_path / "q.csv")]) == 0
        assert np.mean(pd.read_csv(tmp_path / "q.csv")["decision"] == REJECT_LABEL) == refused
    assert 0.0 < stored < float(np.mean(p["novelty"] > 0))
    capsys.readouterr()
    assert main(["predict-seq", str(model), str(te), "--format", "skeleton-npz", "--margin", "0.1",
                 "-o", str(tmp_path / "q.csv")]) == 2
    assert "a body model has no margin rule" in capsys.readouterr().err


def test_compact_model_reads_the_kinect_layout_of_the_same_people(openni, tmp_path):
    """Trained on OpenNI names, it predicts the same skeletons given under Kinect v2 names (aliases)."""
    v2 = {"neck": "neck", "torso": "spine_mid", "head": "head"}
    rename = [v2.get(j, j.replace("left_", "").replace("right_", "") + ("_left" if j.startswith("left_") else
                                                                        "_right" if j.startswith("right_") else ""))
              for j in openni.joints]
    tr = openni.subset(openni.subjects <= 3)
    te = openni.subset(openni.subjects == 4)
    m = BodySequenceRecognizer("moving-pose-prototypes", reject=False).fit(tr.sequences, tr.labels, tr.joints)
    np.testing.assert_allclose(m.predict_proba(te.sequences, rename), m.predict_proba(te.sequences, te.joints))


def _msr_folder(tmp: Path) -> Path:
    """MSRAction3D text files (20 rows of x y z confidence per frame) written from the msr3d_small fixture."""
    s = read_skeleton_npz(MSR_SMALL)
    order = [list(s.joints).index(j) for j in MSR3D_JOINTS]
    folder = tmp / "real_world_coordinates"
    folder.mkdir(parents=True)
    names = {"high_arm_wave": 1, "hand_clap": 10, "bend": 13}
    reps: dict[tuple[str, int], int] = {}
    for seq, lab, subj in zip(s.sequences, s.labels, s.subjects):
        e = reps[(lab, subj)] = reps.get((lab, subj), 0) + 1
        rows = np.nan_to_num(seq[:, order], nan=0.0).reshape(-1, 3)
        np.savetxt(folder / f"a{names[lab]:02d}_s{int(subj):02d}_e{e:02d}_skeleton3D.txt",
                   np.hstack([rows, np.ones((len(rows), 1))]), fmt="%.4f")
    return tmp


def test_every_body_format_trains_and_predicts_with_auto(tmp_path, capsys):
    msr = _msr_folder(tmp_path / "msr")
    cases = [(msr, "msr3d"), (MSR_SMALL, "skeleton-npz"), (OPENNI, "skeleton-npz")]
    utk = SHARED_DATA / "kinect_skeletons" / "UTKinect" / "joints"
    if utk.is_dir():   # three subjects' recordings of the real data set (without ../shared/data: the others)
        small = tmp_path / "utk" / "joints"
        small.mkdir(parents=True)
        lines = (utk / "actionLabel.txt").read_text().splitlines()
        keep, on = [], False
        for ln in lines:
            if re.fullmatch(r"s\d\d_e\d\d", ln.strip()):
                on = ln.strip()[:3] in ("s01", "s02", "s03")
                if on:
                    shutil.copy(utk / f"joints_{ln.strip()}.txt", small)
            if on:
                keep.append(ln)
        (small / "actionLabel.txt").write_text("\n".join(keep) + "\n")
        cases.append((small, "utkinect"))
    for path, fmt in cases:
        model = tmp_path / f"{fmt}_{Path(path).stem}.hsm"
        assert main(["train", "body", "--data", str(path), "--format", fmt, "-o", str(model)]) == 0, (path, fmt)
        out = tmp_path / f"{fmt}_{Path(path).stem}.csv"
        assert main(["predict-seq", str(model), str(path), "--format", fmt, "-o", str(out)]) == 0
        p = pd.read_csv(out)
        assert len(p) > 0 and p["predicted"].notna().all() and (p["novelty"] >= 0).all()
    capsys.readouterr()


# -- model file ---------------------------------------------------------------------------------------------------
def test_compact_model_file_round_trip_and_validation(openni, tmp_path):
    m = BodySequenceRecognizer("moving-pose-prototypes").fit(openni.sequences, openni.labels, openni.joints,
                                                             subjects=openni.subjects)
    assert np.isfinite(m.reject_threshold_) and "subject folds" in m.reject_how_
    path = save_body_model(m, tmp_path / "m.hsm")
    loaded, _ = load_body_model(path)
    p0, p1 = m.predict_proba(openni.sequences, openni.joints), loaded.predict_proba(openni.sequences, openni.joints)
    np.testing.assert_allclose(p1, p0, atol=2e-3)            # float16 prototypes in the file
    assert np.mean(p1.argmax(1) == p0.argmax(1)) >= 0.98
    np.testing.assert_allclose(loaded.novelty(openni.sequences, openni.joints),
                               m.novelty(openni.sequences, openni.joints), atol=2e-3)
    assert loaded.reject_threshold_ == m.reject_threshold_ and loaded.reject_how_ == m.reject_how_
    with zipfile.ZipFile(path) as z:
        manifest, raw = json.loads(z.read("manifest.json")), z.read("arrays.npz")
    params = manifest["params"]
    with np.load(io.BytesIO(raw)) as arrays:
        assert "pp.prototypes" in arrays.files and not any("frames" in n for n in arrays.files)
        assert arrays["pp.prototypes"].dtype == np.float16

    def rewrite(name: str, edit) -> Path:
        q = json.loads(json.dumps(manifest))
        edit(q["params"])
        dest = tmp_path / name
        with zipfile.ZipFile(dest, "w") as z:
            z.writestr("manifest.json", json.dumps(q))
            z.writestr("arrays.npz", raw)
        return dest

    assert "reject" in params
    for i, edit in enumerate([lambda q: q["reject"].update(threshold="high"),
                              lambda q: q["reject"].update(threshold=float("inf")),
                              lambda q: q.update(reject=[1, 2]),
                              lambda q: q.update(temperature=-1.0),
                              lambda q: q.update(n_prototypes=0)]):
        with pytest.raises(ModelFileError):
            load_body_model(rewrite(f"bad{i}.hsm", edit))


def test_compact_default_on_msraction3d_20_actions_cross_subject(tmp_path):
    """The headline: standard cross-subject split (odd subjects train, even test), >= 92 %, file <= 2 MB."""
    d = read_msr3d(shared_path("kinect_skeletons", "MSRAction3D"))
    tr, te = d.subset(d.subjects % 2 == 1), d.subset(d.subjects % 2 == 0)
    m = BodySequenceRecognizer("moving-pose-prototypes", reject=False).fit(tr.sequences, tr.labels, tr.joints)
    acc = np.mean(m.predict(te.sequences, te.joints) == te.labels)
    assert acc >= 0.92, acc
    path = save_body_model(m, tmp_path / "msr.hsm")
    assert path.stat().st_size <= 2 * 2 ** 20
    loaded, _ = load_body_model(path)
    assert np.mean(loaded.predict(te.sequences, te.joints) == te.labels) >= 0.92


# -- rejection ----------------------------------------------------------------------------------------------------
def test_operating_point_balances_named_right_and_rejected():
    nk = np.array([0.1, 0.2, 0.3, 0.4])
    ck = np.array([True, True, True, False])
    nu = np.array([0.35, 0.5, 0.6])
    t, named, rej = operating_point(nk, ck, nu)
    assert 0.3 < t < 0.35 and named == 0.75 and rej == 1.0


def test_rejection_on_real_untaught_actions_and_an_unseen_subject(openni, tmp_path):
    untaught = ["clap_hands", "wave_hands", "throw"]
    tr = openni.subset((openni.subjects <= 3) & ~np.isin(openni.labels, untaught))
    te = openni.subset(openni.subjects == 4)
    m = BodySequenceRecognizer("moving-pose-prototypes").fit(tr.sequences, tr.labels, tr.joints,
                                                             subjects=tr.subjects)
    assert np.isfinite(m.reject_threshold_)
    pred = m.predict_open(te.sequences, te.joints)
    is_new = np.isin(te.labels, untaught)
    assert REJECT_LABEL not in set(m.predict(te.sequences, te.joints))
    rejected_new, rejected_known = np.mean(pred[is_new] == REJECT_LABEL), np.mean(pred[~is_new] == REJECT_LABEL)
    assert rejected_new > rejected_known                       # the untaught are refused more often
    assert np.all(m.predict_open(te.sequences, te.joints, threshold=1.0) != REJECT_LABEL)   # novelty <= 1
    assert np.all(m.predict_open(te.sequences, te.joints, threshold=0.0) == REJECT_LABEL)
    # --reject-data: the untaught sequences of the training subjects as explicit non-gestures are trained as the
    # class REJECT_LABEL: the new subject's performances of those kinds are answered with it even without a threshold
    extra = openni.subset((openni.subjects <= 3) & np.isin(openni.labels, untaught))
    m2 = BodySequenceRecognizer("moving-pose-prototypes").fit(tr.sequences, tr.labels, tr.joints,
                                                              subjects=tr.subjects, reject_sequences=extra.sequences,
                                                              reject_subjects=extra.subjects)
    assert "--reject-data" in m2.reject_how_ and REJECT_LABEL in m2.classes_ and REJECT_LABEL not in m.classes_
    plain2, pred2 = m2.predict(te.sequences, te.joints), m2.predict_open(te.sequences, te.joints)
    assert np.mean(plain2[is_new] == REJECT_LABEL) >= 0.5 and np.mean(plain2[~is_new] == REJECT_LABEL) == 0
    assert np.mean(pred2[is_new] == REJECT_LABEL) >= rejected_new
    assert np.mean(pred2[~is_new] == REJECT_LABEL) <= rejected_known
    with pytest.raises(InputError, match="'unknown' is the answer for rejected sequences"):
        BodySequenceRecognizer("moving-pose-prototypes").fit(
            tr.sequences, np.where(tr.labels == "walk", REJECT_LABEL, tr.labels), tr.joints, subjects=tr.subjects,
            reject_sequences=extra.sequences)


def test_reject_data_in_another_joint_order_is_brought_to_the_training_layout(openni):
    from handsyn.body.joint_names import to_layout

    perm = np.random.default_rng(0).permutation(len(openni.joints))
    names = [openni.joints[i] for i in perm]
    shuffled = [q[:, perm] for q in openni.sequences[:3]]
    back, missing = to_layout(shuffled, names, openni.joints)
    assert missing == [] and all(np.array_equal(a, b, equal_nan=True) for a, b in zip(back, openni.sequences[:3]))
    # a joint the training layout has and the non-gestures lack: NaN, and named when the model reads it
    keep = [i for i, j in enumerate(names) if j != "left_elbow"]
    cut, missing = to_layout([q[:, keep] for q in shuffled], [names[i] for i in keep], openni.joints)
    assert missing == ["left_elbow"] and np.isnan(cut[0][:, list(openni.joints).index("left_elbow")]).all()
    tr = openni.subset(openni.subjects <= 3)
    with pytest.raises(InputError, match="--reject-data skeletons lack joint.s. left_elbow"):
        BodySequenceRecognizer("moving-pose-prototypes").fit(
            tr.sequences, tr.labels, tr.joints, subjects=tr.subjects,
            reject_sequences=[q[:, keep] for q in shuffled], reject_joint_names=[names[i] for i in keep])


def test_train_body_reject_data_through_the_cli_refuses_those_kinds_for_a_new_subject(openni, tmp_path, capsys):
    untaught = ["clap_hands", "wave_hands", "throw"]
    tr, rej, te = tmp_path / "train.npz", tmp_path / "idle.npz", tmp_path / "test.npz"
    write_skeleton_npz(tr, openni.subset((openni.subjects <= 3) & ~np.isin(openni.labels, untaught)))
    write_skeleton_npz(rej, openni.subset((openni.subjects <= 3) & np.isin(openni.labels, untaught)))
    write_skeleton_npz(te, openni.subset(openni.subjects == 4))
    model = tmp_path / "m.hsm"
    assert main(["train", "body", "--data", str(tr), "--format", "skeleton-npz", "--reject-data", str(rej),
                 "-o", str(model)]) == 0
    assert "--reject-data non-gestures as the class 'unknown'" in capsys.readouterr().out
    m, _ = load_body_model(model)   # the class survives the model file
    assert REJECT_LABEL in m.classes_ and (m.partner_ is None or REJECT_LABEL in m.partner_.classes_)
    assert main(["predict-seq", str(model), str(te), "--format", "skeleton-npz", "-o", str(tmp_path / "p.csv")]) == 0
    p = pd.read_csv(tmp_path / "p.csv")
    truth = openni.labels[openni.subjects == 4]
    new = np.isin(truth, untaught)
    assert np.mean(p["decision"][new] == REJECT_LABEL) >= 0.5                  # 6 of those kinds, a new subject
    assert np.mean(p["decision"][~new] == truth[~new]) >= 0.8                 # 14 taught ones still named


def test_calibration_needs_subjects_and_classes(openni):
    one = openni.subset(openni.subjects == 1)
    m = BodySequenceRecognizer("moving-pose-prototypes").fit(one.sequences, one.labels, one.joints,
                                                             subjects=one.subjects)
    assert np.isnan(m.reject_threshold_) and "needs >= 2 subjects" in m.reject_how_
    assert REJECT_LABEL not in set(m.predict_open(one.sequences, one.joints))
    with pytest.raises(InputError, match=">= 2 subjects and >= 3 classes"):
        calibrate_threshold(lambda x, y: None, lambda m, x: (None, None), one.sequences, one.labels,
                            one.subjects)


def test_train_body_reject_threshold_option_is_stored(openni, tmp_path, capsys):
    tr, _ = _split_npz(openni, tmp_path)
    for given, expect in (("0.5", 0.5), ("off", None)):
        model = tmp_path / f"m_{given}.hsm"
        assert main(["train", "body", "--data", str(tr), "--format", "skeleton-npz", "--method",
                     "moving-pose-prototypes", "--reject-threshold", given, "-o", str(model)]) == 0
        m, _ = load_body_model(model)
        assert (np.isnan(m.reject_threshold_) if expect is None else m.reject_threshold_ == expect)
    with pytest.raises(SystemExit):
        main(["train", "body", "--data", str(tr), "--format", "skeleton-npz", "--reject-threshold", "-1", "-o",
              str(tmp_path / "x.hsm")])
    capsys.readouterr()


# -- live ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["moving-pose-prototypes", "moving-pose"])
@pytest.mark.parametrize("hop", [1, 3])
def test_live_decisions_equal_predict_proba_on_the_window(openni, method, hop):
    m = BodySequenceRecognizer(method, reject=False).fit(openni.sequences, openni.labels, openni.joints)
    frames = np.concatenate(openni.sequences[:12])
    stream = BodyStreamRecognizer(m, openni.joints, window=20, hop=hop)
    checked = 0
    for k, f in enumerate(frames):
        g = stream.push(f, k / 15)
        if g is not None and checked < 15:
            ref = m.predict_proba([frames[k - 19:k + 1]], openni.joints)[0]
            np.testing.assert_allclose(list(g.scores.values()), ref, atol=1e-5)   # float32 distances
            np.testing.assert_allclose(g.novelty, m.novelty([frames[k - 19:k + 1]], openni.joints)[0], atol=1e-4)
            checked += 1
    assert checked == 15


def test_live_rejects_at_the_stored_or_given_threshold(openni):
    m = BodySequenceRecognizer("moving-pose-prototypes", reject=False).fit(openni.sequences, openni.labels,
                                                                           openni.joints)
    frames = np.concatenate(openni.sequences[:6])
    for thr, expect_all_rejected in ((0.0, True), (float("inf"), False)):
        stream = BodyStreamRecognizer(m, openni.joints, window=20, hop=5, reject_threshold=thr)
        labels = [g.label for k, f in enumerate(frames) if (g := stream.push(f, k / 15)) is not None]
        assert labels and all((lab == REJECT_LABEL) == expect_all_rejected for lab in labels)
    with pytest.raises(InputError, match="reject threshold"):
        BodyStreamRecognizer(m, openni.joints, reject_threshold=-0.5)


def test_to_canonical_keeps_a_vocabulary_skeleton_as_it_is():
    s = read_skeleton_npz(MSR_SMALL)
    seqs, names = to_canonical(s.sequences[:2], s.joints)
    assert names == s.joints and all(a is b or np.array_equal(a, b, equal_nan=True)
                                     for a, b in zip(seqs, s.sequences[:2]))


def test_social_perception_treats_a_rejected_decision_as_no_gesture(tmp_path):
    from handsyn.body.recording import read_recording
    from handsyn.social.bus import _Recogniser

    s = read_skeleton_npz(MSR_SMALL)
    m = BodySequenceRecognizer("moving-pose-prototypes", reject=False).fit(s.sequences, s.labels, s.joints)
    path = save_body_model(m, tmp_path / "m.hsm")
    one = tmp_path / "one.npz"
    write_skeleton_npz(one, s.subset([0]))
    rec = read_recording(one)
    for thr, rejected in ((0.0, True), (None, False)):   # None: the model's own (not calibrated: never)
        r = _Recogniser(rec.frame_ids, rec.joint_names, "one.npz", None, str(path), window=10, hop=3, min_score=0.0,
                        reject_threshold=thr)
        passed = [r.push(i, f, t)[1] for i, (f, t) in enumerate(zip(rec.joints, rec.times))]
        c = r.counters()
        assert c["decisions"] > 0
        assert (c["rejected_decisions"] == c["decisions"] and all(p is None for p in passed)) if rejected else \
            (c["rejected_decisions"] == 0 and any(p is not None for p in passed))
