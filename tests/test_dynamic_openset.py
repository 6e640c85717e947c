"""Open-set rejection of dynamic gesture models (:mod:`handsyn.gestures.dynamic.openset`): the threshold calibrated
on held-out training subjects, stored in the model file and checked on load, overridden at predict time, honoured
by ``command-loop``; on the small SHREC'17 fixture and on real SHREC'17 subsets (skipped without shared data)."""
from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.dynamic import DynamicGestureModel

FIX = Path(__file__).parent / "fixtures" / "shrec17"
TAUGHT = (1, 3, 5, 6, 7, 14)           # the thesis's six commands (scripts/evaluate_dynamic.py)
TRAIN_SUBJECTS = [2, 3, 4, 7, 8, 9, 10, 11, 12]
TEST_SUBJECTS = [25, 26]


@pytest.fixture(scope="module")
def fixture_model():
    s = read_shrec17(FIX)
    m = DynamicGestureModel("temporal").fit([x.landmarks for x in s], [x.label14 for x in s],
                                            groups=[x.subject for x in s])
    return m, s


@pytest.fixture(scope="module")
def real():
    """A temporal model taught six SHREC'17 gestures by 9 subjects, and every gesture of 2 other subjects."""
    root = shared_path("shrec17")
    tr = read_shrec17(root, gestures=list(TAUGHT), subjects=TRAIN_SUBJECTS)
    m = DynamicGestureModel("temporal").fit([s.landmarks for s in tr], [s.gesture for s in tr],
                                            groups=[s.subject for s in tr])
    te = read_shrec17(root, subjects=TEST_SUBJECTS)
    truth = np.array([str(s.gesture) for s in te])
    return m, [s.landmarks for s in te], truth, np.isin(truth, m.classes_)


def test_threshold_is_calibrated_on_held_out_subjects(real):
    m, X, truth, known = real
    r = m.rejection_
    assert r["score"] == "distance" and r["calibration"] == "subjects" and r["folds"] == len(TRAIN_SUBJECTS)   # one subject out each
    assert r["target"] == 0.95 and 0.93 <= r["known_passed"] <= 0.97   # the 95 % quantile of held-out scores
    q = r["known_quantiles"]
    assert math.isfinite(r["threshold"]) and q["0.90"] < r["threshold"] <= q["0.98"]
    nov = m.novelty(X)
    assert nov[~known].mean() > nov[known].mean()
    # on new people: most known gestures still pass and are named right; more untaught ones are garbage than
    # with the margin rule alone
    pred, _ = m.predict(X)
    base, _ = m.predict(X, threshold=math.inf)
    assert np.mean(pred[known] == truth[known]) >= 0.85
    assert np.mean(pred[~known] == "garbage") > np.mean(base[~known] == "garbage") + 0.03
    # the most novel untaught sequence is rejected, the most familiar known one passes, named right
    i, j = np.flatnonzero(~known)[nov[~known].argmax()], np.flatnonzero(known)[nov[known].argmin()]
    assert pred[i] == "garbage" and base[i] != "garbage"
    assert pred[j] == truth[j]


def test_reject_data_trains_a_garbage_class(real):
    m, X, truth, known = real
    root = shared_path("shrec17")
    tr = read_shrec17(root, gestures=list(TAUGHT), subjects=TRAIN_SUBJECTS)
    idle = read_shrec17(root, gestures=[9, 10], subjects=TRAIN_SUBJECTS)    # swipes up / down: the non-gestures
    r = DynamicGestureModel("temporal").fit([s.landmarks for s in tr], [s.gesture for s in tr],
                                            groups=[s.subject for s in tr],
                                            reject_sequences=[s.landmarks for s in idle],
                                            reject_groups=[s.subject for s in idle])
    assert "garbage" in r.classes_ and r.rejection_["n_reject"] == len(idle)
    assert r.rejection_["known_passed"] >= 0.90 and r.rejection_["reject_rejected"] > 0.5
    pred, _ = r.predict(X)
    swipes = np.isin(truth, ["9", "10"])
    assert np.mean(pred[swipes] == "garbage") >= 0.8        # the kind of motion it was shown, of new people
    assert np.mean(pred[known] == truth[known]) >= 0.75       # the price: swipe right is near them (0.78 measured)
    assert np.mean(m.predict(X)[0][swipes] == "garbage") < 0.5   # without them, far fewer


def test_round_trip_override_and_margin_only(fixture_model, tmp_path):
    m, s = fixture_model
    X = [x.landmarks for x in s]
    assert m.rejection_["calibration"] == "subjects" and m.rejection_["folds"] == 4
    path = m.save(tmp_path / "m.zip")
    m2 = DynamicGestureModel.load(path)
    assert m2.scorer_.path_lda is not None and len(m2.scorer_.means) == 2   # descriptor LDA + palm-path LDA
    assert m2.rejection == "distance" and m2.rejection_ == m.rejection_ and m2.threshold == m.threshold
    np.testing.assert_allclose(m2.novelty(X), m.novelty(X))
    assert np.array_equal(m2.predict(X)[0], m.predict(X)[0])
    # overrides: a threshold below every score rejects all; inf and a huge one reject nothing by novelty
    nov = m.novelty(X)
    assert (m.predict(X, threshold=nov.min() - 1)[0] == "garbage").all()
    assert np.array_equal(m.predict(X, threshold=math.inf)[0], m.predict(X, threshold=1e9)[0])
    labels, _, reasons = m.decide(X, threshold=nov.min() - 1)
    assert all(r.startswith("untaught (distance novelty ") and "> threshold" in r for r in reasons)
    labels, _, reasons = m.decide(X, threshold=math.inf, margin=1.0)   # the margin rule alone: ambiguous
    assert (labels == "garbage").all() and all(r.startswith("ambiguous (margin rule: ") for r in reasons)
    labels, _, reasons = m.decide(X, threshold=math.inf, margin=0)
    assert (labels != "garbage").all() and reasons == [""] * len(X)
    m2.set_threshold(nov.min() - 1)
    assert m2.threshold == nov.min() - 1 and (m2.predict(X)[0] == "garbage").all()
    m2.set_threshold(None)
    assert m2.threshold == m.threshold
    for bad in (float("nan"), -math.inf, "0.5", True):
        with pytest.raises(InputError, match="threshold"):
            m.predict(X[:1], threshold=bad)
    # the margin rule alone: nothing stored, nothing rejected for novelty, and the file loads as before
    mm = DynamicGestureModel("temporal", rejection="margin").fit(X, [x.label14 for x in s])
    assert mm.rejection_ is None and mm.threshold == math.inf
    mm2 = DynamicGestureModel.load(mm.save(tmp_path / "mm.zip"))
    assert mm2.rejection == "margin" and mm2.rejection_ is None
    assert np.array_equal(mm2.predict(X)[0], mm.predict(X)[0])
    # without subjects the calibration holds out stratified sequences, and says so
    ms = DynamicGestureModel("temporal").fit(X, [x.label14 for x in s])
    assert ms.rejection_["calibration"] == "sequences"


def test_certainty_score_for_other_methods(fixture_model):
    _, s = fixture_model
    X = [x.landmarks for x in s]
    m = DynamicGestureModel("temporal-logreg").fit(X, [x.label14 for x in s], groups=[x.subject for x in s])
    assert m.rejection_["score"] == "certainty" and 0.0 <= m.threshold <= 1.0
    assert ((m.novelty(X) >= 0) & (m.novelty(X) <= 1)).all()
    with pytest.raises(InputError, match=r"rejection 'distance' needs a method with an LDA \(temporal, "
                                         r"temporal-ensemble, net-ensemble\)"):
        DynamicGestureModel("temporal-logreg", rejection="distance").fit(X, [x.label14 for x in s])
    for bad, msg in ((dict(rejection="open"), "unknown rejection"), (dict(reject_target=1.0), "reject_target"),
                     (dict(calibration_folds=1), "calibration_folds")):
        with pytest.raises(InputError, match=msg):
            DynamicGestureModel("temporal", **bad).fit(X, [x.label14 for x in s])


def _rewrite(src: Path, dest: Path, fn) -> Path:
    with zipfile.ZipFile(src) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    man = json.loads(members["manifest.json"])
    arrays = dict(np.load(io.BytesIO(members["arrays.npz"])))
    fn(man, arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    members["manifest.json"], members["arrays.npz"] = json.dumps(man).encode(), buf.getvalue()
    with zipfile.ZipFile(dest, "w") as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    return dest


def _params(man):
    return man["params"]


@pytest.mark.parametrize("key, change", [
    ("rejection.threshold", lambda man, a: _params(man)["rejection"].update(threshold="high")),
    ("rejection.threshold", lambda man, a: _params(man)["rejection"].update(threshold=None)),
    ("rejection.score", lambda man, a: _params(man)["rejection"].update(score="energy")),
    ("rejection.target", lambda man, a: _params(man)["rejection"].update(target=1.5)),
    ("rejection", lambda man, a: _params(man).update(rejection=[1, 2])),
    ("openset.means.0", lambda man, a: a.update({"openset.means.0": a["openset.means.0"][:, :1]})),
    ("openset.precision.0", lambda man, a: a.update({"openset.precision.0": np.full((1, 1), np.nan)})),
    ("openset.path.scale", lambda man, a: a.update({"openset.path.scale": np.zeros_like(a["openset.path.scale"])})),
    ("openset.path.coef", lambda man, a: a.update({"openset.path.coef": a["openset.path.coef"][:, :5]})),
    ("openset.means.1", lambda man, a: a.update({"openset.means.1": a["openset.means.1"][:, :1]})),
])
def test_corrupt_operating_point_is_a_model_file_error(fixture_model, tmp_path, key, change):
    m, _ = fixture_model
    src = m.save(tmp_path / "m.zip")
    if "params" not in json.loads(zipfile.ZipFile(src).read("manifest.json")):
        pytest.skip("manifest keeps the parameters elsewhere")
    bad = _rewrite(src, tmp_path / "bad.zip", change)
    with pytest.raises(ModelFileError) as exc:
        DynamicGestureModel.load(bad)
    assert str(bad) in str(exc.value) and key in str(exc.value)


def test_cli_threshold_and_reject_data(tmp_path, capsys):
    from handsyn.cli.main import main

    model = tmp_path / "m.zip"
    assert main(["train", "dynamic", "--data", str(FIX), "--format", "shrec17", "-o", str(model),
                 "--method", "temporal"]) == 0
    out = capsys.readouterr().out
    assert "garbage threshold" in out and "held-out subjects pass" in out
    pred = tmp_path / "p.csv"
    assert main(["predict-seq", str(model), str(FIX), "--format", "shrec17", "-o", str(pred),
                 "--threshold=-1e9"]) == 0
    assert f"{len(read_shrec17(FIX))} rejected as garbage" in capsys.readouterr().out
    assert main(["predict-seq", str(model), str(FIX), "--format", "shrec17", "-o", str(pred),
                 "--threshold", "inf", "--margin", "0"]) == 0
    assert "(0 rejected as garbage)" in capsys.readouterr().out
    assert main(["predict-seq", str(model), str(FIX), "--format", "shrec17", "-o", str(pred),
                 "--threshold", "high"]) == 2
    assert "--threshold must be a number" in capsys.readouterr().err
    assert main(["train", "dynamic", "--data", str(FIX), "--format", "shrec17", "-o", str(model),
                 "--reject-target", "1.2"]) == 2
    assert "--reject-target must be in [0.5, 1)" in capsys.readouterr().err
    # non-gesture examples: the fixture itself stands in (every sequence of --reject-data is garbage)
    r = tmp_path / "r.zip"
    assert main(["train", "dynamic", "--data", str(FIX), "--format", "shrec17", "-o", str(r), "--method",
                 "temporal", "--reject-data", str(FIX)]) == 0
    assert "of non-gestures rejected" in capsys.readouterr().out
    assert "garbage" in DynamicGestureModel.load(r).classes_


def test_command_loop_issues_no_command_for_an_untaught_motion(real, tmp_path, capsys):
    """The product path: a stream with a known gesture and an untaught one, replayed by ``command-loop``."""
    from _shrec_session import gesture_stream, shrec_session_parts, write_session_table

    from handsyn.cli.main import main

    m, X, truth, known = real
    ss, _, fist, open_, _ = shrec_session_parts()
    pred, _ = m.predict(X)
    nov = m.novelty(X)
    i = np.flatnonzero(~known)[nov[~known].argmax()]                       # rejected (test above)
    j = np.flatnonzero(known & (pred == truth))[nov[known & (pred == truth)].argmin()]
    first, t = gesture_stream(fist, open_, X[j])
    second, _ = gesture_stream(fist, open_, X[i], t0=t)
    table = write_session_table(first + second, tmp_path / "session.csv")
    ss.save(tmp_path / "ss.zip")
    m.save(tmp_path / "dyn.zip")
    args = ["command-loop", "--startstop", str(tmp_path / "ss.zip"), "--model", str(tmp_path / "dyn.zip"),
            "--table", str(table), "--command", f"{truth[j]}=next"]
    for extra, want in (([], [truth[j]]), (["--threshold", "inf"], [truth[j], "untaught"])):
        assert main(args + extra) == 0
        out, err = capsys.readouterr()
        events = [json.loads(ln) for ln in out.splitlines() if ln.startswith("{")]
        detected = [e["label"] for e in events if e["kind"] == "DETECTED"]
        assert [e["kind"] for e in events].count("START") == 2
        summary = json.loads(err.strip().splitlines()[-1])     # strict JSON: no Infinity
        if extra:   # without the stored rejection the untaught motion becomes some taught gesture
            assert len(detected) == 2 and detected[0] == truth[j] and detected[1] != "garbage"
            assert "command-loop: garbage threshold inf (set at run time)" in err
            assert summary["garbage_threshold"] is None and summary["threshold_from"] == "set at run time"
        else:
            assert detected == want
            garbage = [e for e in events if e["kind"] == "GARBAGE"]
            assert len(garbage) == 1 and garbage[0]["reason"].startswith("untaught (distance novelty ")
            assert f"command-loop: garbage threshold {m.threshold:.4g} (training subjects)" in err
            assert summary["garbage_threshold"] == m.threshold and summary["threshold_from"] == "training subjects"
    # a model calibrated to the person says so before the first frame and in the summary
    from handsyn.gestures.dynamic import calibrate_to_person

    mine = np.flatnonzero(known)[:6]
    calibrate_to_person(m, [X[k] for k in mine], truth[mine], person="ann").save(tmp_path / "ann.zip")
    assert main(args[:4] + [str(tmp_path / "ann.zip")] + args[5:]) == 0
    err = capsys.readouterr().err
    assert "(calibrated for ann from 6 recordings)" in err.splitlines()[0]
    assert json.loads(err.strip().splitlines()[-1])["threshold_from"] == "calibrated for ann from 6 recordings"


@pytest.fixture(scope="module")
def net_model():
    """A net ensemble (2 epochs: the mechanics, not the accuracy) on the SHREC'17 fixture, default rejection."""
    s = read_shrec17(FIX)
    seqs = [x.landmarks for x in s]
    m = DynamicGestureModel("net-ensemble", classifier_params={"net_params": {"epochs": 2}}).fit(
        seqs, [x.label14 for x in s], groups=[x.subject for x in s])
    return m, s, seqs


def test_net_ensemble_default_novelty_is_distance_plus_network_energy(net_model, tmp_path):
    """The net ensemble's default novelty: its temporal member's LDA (and palm-path LDA) distance plus the energy of
    its network, each z-scored by held-out known scores of networks trained again on the other subjects; stored,
    checked on load, and named in the refusal reason. ``rejection="distance"`` still gives the LDA distance alone
    (no network refit), and its files still load."""
    from handsyn.gestures.dynamic.openset import distance_member, energy, member_features

    m, s, seqs = net_model
    r = m.rejection_
    assert r["score"] == "distance-energy" and r["calibration"] == "subjects" and r["folds"] == 3
    assert set(r["zscore"]) == {"distance", "energy"} and all(sd > 0 for _, sd in r["zscore"].values())
    assert 0.93 <= r["known_passed"] <= 0.97 and math.isfinite(r["threshold"])
    X = m._features(seqs, None)
    clf = m.classifier_
    parts = m.scorer_.components(clf, X, paths=m._paths(m.scorer_, seqs))
    # the distance part is the LDA distance of the temporal member; the energy part the network's -logsumexp
    member = distance_member(clf)
    assert member is clf.temporal_
    assert np.allclose(parts["distance"], m.scorer_.distance(member, member_features(clf, X),
                                                             m._paths(m.scorer_, seqs)))
    z = clf.net_.decision_function(X)
    assert np.allclose(parts["energy"], -np.log(np.exp(z).sum(1)))
    assert np.allclose(energy(z, clf.classes_, clf.classes_[:1]), -z[:, 0])
    (md, sd), (me, se) = r["zscore"]["distance"], r["zscore"]["energy"]
    nov = m.novelty(seqs)
    assert np.allclose(nov, (parts["distance"] - md) / sd + (parts["energy"] - me) / se)
    # one pass of the network in decide gives the same rule; the reason names the score and its parts
    t = float(np.median(nov))
    labels, _, reasons = m.decide(seqs, threshold=t)
    assert np.array_equal(labels == "garbage", nov > t)
    i = int(np.argmax(nov))
    assert reasons[i].startswith(f"untaught (distance-energy novelty {nov[i]:.3g} > threshold {t:.3g}: distance "
                                 f"z ") and ", energy z " in reasons[i]
    back = DynamicGestureModel.load(m.save(tmp_path / "net.zip"))
    assert back.rejection == "distance-energy" and back.rejection_ == r and back.scorer_.zscore == m.scorer_.zscore
    assert np.allclose(back.novelty(seqs), nov) and np.array_equal(back.predict(seqs)[0], m.predict(seqs)[0])
    # the old novelty on request: the LDA distance alone, calibrated by refitting only the LDA (a file of that
    # kind, as main wrote for net-ensemble before, loads and scores the same)
    d = DynamicGestureModel("net-ensemble", classifier_params={"net_params": {"epochs": 2}},
                            rejection="distance").fit(seqs, [x.label14 for x in s], groups=[x.subject for x in s])
    assert d.rejection_["score"] == "distance" and "zscore" not in d.rejection_ and d.rejection_["folds"] == 4
    dback = DynamicGestureModel.load(d.save(tmp_path / "dist.zip"))
    assert dback.rejection == "distance" and np.allclose(dback.novelty(seqs), d.novelty(seqs))
    assert np.allclose(d.novelty(seqs), d.scorer_.distance(d.classifier_.temporal_,
                                                           member_features(d.classifier_, d._features(seqs, None)),
                                                           d._paths(d.scorer_, seqs)))
    with pytest.raises(InputError, match="rejection 'distance-energy' needs the net-ensemble method"):
        DynamicGestureModel("temporal", rejection="distance-energy").fit(seqs, [x.label14 for x in s])


@pytest.mark.parametrize("key, change", [
    ("rejection.zscore", lambda man, a: _params(man)["rejection"].pop("zscore")),
    ("rejection.zscore", lambda man, a: _params(man)["rejection"]["zscore"].pop("energy")),
    ("rejection.zscore.energy", lambda man, a: _params(man)["rejection"]["zscore"].update(energy=[0.0, 0.0])),
    ("rejection.zscore.distance", lambda man, a: _params(man)["rejection"]["zscore"].update(distance=["a", 1])),
    ("rejection.zscore.distance", lambda man, a: _params(man)["rejection"]["zscore"].update(distance=[1.0])),
])
def test_corrupt_distance_energy_point_is_a_model_file_error(net_model, tmp_path, key, change):
    m, _, _ = net_model
    bad = _rewrite(m.save(tmp_path / "m.zip"), tmp_path / "bad.zip", change)
    with pytest.raises(ModelFileError) as exc:
        DynamicGestureModel.load(bad)
    assert str(bad) in str(exc.value) and key in str(exc.value)


def test_distance_energy_on_a_model_without_network_is_a_model_file_error(fixture_model, tmp_path):
    m, _ = fixture_model   # temporal: an LDA, no network

    def change(man, a):
        _params(man)["rejection"].update(score="distance-energy", zscore={"distance": [0, 1], "energy": [0, 1]})
    bad = _rewrite(m.save(tmp_path / "m.zip"), tmp_path / "bad.zip", change)
    with pytest.raises(ModelFileError, match="rejection.score.*network and LDA"):
        DynamicGestureModel.load(bad)


@pytest.mark.slow
def test_network_energy_separates_untaught_gestures_of_new_people_better_than_the_distance_alone():
    """Real SHREC'17: a net ensemble (20 epochs) taught six gestures by 9 subjects, every gesture of 2 other
    subjects. The default novelty (distance + energy) ranks untaught sequences above known ones far more often than
    the LDA distance of the same model (AUROC measured 0.80 against 0.66), and at a cut passing 90 % of the known
    gestures it rejects more untaught ones; the stored point still names most known gestures right."""
    from sklearn.metrics import roc_auc_score

    def auroc(k, u):   # untaught above known
        return roc_auc_score(np.r_[np.zeros(len(k)), np.ones(len(u))], np.r_[k, u])

    root = shared_path("shrec17")
    tr = read_shrec17(root, gestures=list(TAUGHT), subjects=TRAIN_SUBJECTS)
    te = read_shrec17(root, subjects=TEST_SUBJECTS)
    m = DynamicGestureModel("net-ensemble", classifier_params={"net_params": {"epochs": 20}}).fit(
        [s.landmarks for s in tr], [s.gesture for s in tr], groups=[s.subject for s in tr])
    assert m.rejection_["score"] == "distance-energy" and m.rejection_["folds"] == 3
    X = [s.landmarks for s in te]
    truth = np.array([str(s.gesture) for s in te])
    known = np.isin(truth, m.classes_)
    new = m.novelty(X)
    dist = m.scorer_.distance(m.classifier_, m._features(X, None), m._paths(m.scorer_, X))
    assert auroc(new[known], new[~known]) >= auroc(dist[known], dist[~known]) + 0.08
    cut = lambda s: np.mean(s[~known] > np.quantile(s[known], 0.90))
    assert cut(new) >= cut(dist) + 0.10
    pred, _ = m.predict(X)
    assert np.mean(pred[known] == truth[known]) >= 0.85
