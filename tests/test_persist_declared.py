"""The generic declared persistence (handsyn.persist.declared) and the classes on it: StartStopSVM, PLSControlLaw,
GestureLibrary, EmgGestureClassifier, StaticGestureClassifier, CommonGestureClassifier, DynamicGestureModel. Round
trips give equal predictions; files written before (tests/fixtures/models/*_v1.*, emg_v2.hsm, static_v3.hsm,
dynamic_*_v1.hsm, made by the hand-written savers; the shipped common model is its own old file) load and predict as
they did; every kind of damage to a stored key (wrong dtype, wrong rank, missing, unknown extra) is one
ModelFileError naming file and key; nothing is ever unpickled."""
from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from handsyn.datasets.landmark_table import landmarks_array
from handsyn.emg import list_emg_files, read_3dc_file
from handsyn.emg.recognizer import EMG_SCHEMA, EmgGestureClassifier
from handsyn.datasets.public import read_kazuhito_keypoints
from handsyn.errors import ModelFileError
from handsyn.gestures.dynamic.startstop import STARTSTOP_SCHEMA, StartStopSVM
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.gestures.dynamic.dynamic_model import DYNAMIC_SCHEMA, DynamicGestureModel
from handsyn.gestures.common_gesture_model import COMMON_SCHEMA, CommonGestureClassifier, common_model_path
from handsyn.gestures.static_classifier import STATIC_SCHEMA, StaticGestureClassifier
from handsyn.persist.declared import (REQUIRED, Array, Estimator, Nested, Param, Schema, Value, load_declared, number,
                                     save_declared)
from handsyn.pls.law import LAW_SCHEMA, PLSControlLaw
from handsyn.synergies.gesture_table import synthetic_gesture_profiles
from handsyn.synergies.library import LIBRARY_SCHEMA, GestureLibrary
from handsyn.synergies.reconstruct import SparseSynergyReconstructor

FIX = Path(__file__).parent / "fixtures"
MODELS = FIX / "models"
EXPECTED = np.load(MODELS / "v1_expected.npz")
EXPECTED2 = np.load(MODELS / "v2_expected.npz")


def _emg_recs(part: str) -> list:
    return [read_3dc_file(i.path) for i in list_emg_files(FIX / "emg" / "3dc" / part, "3dc")]


def _emg_decisions(clf: EmgGestureClassifier) -> tuple[np.ndarray, np.ndarray]:
    out = [clf.predict_recording(r) for r in _emg_recs("test")]
    return np.concatenate([o[1] for o in out]), np.concatenate([o[2] for o in out])


# -- real models of the three classes ---------------------------------------------------------------------------
def _startstop() -> tuple[StartStopSVM, np.ndarray]:
    asl = pd.read_csv(FIX / "static" / "asl_letters_sample.csv")
    X = np.stack([StartStopSVM.features(x) for x in landmarks_array(asl)])
    return StartStopSVM().fit(X, np.where(asl["label"] == "A", "start", "stop")), X


def _law() -> tuple[PLSControlLaw, np.ndarray]:
    """A law of one robot joint (a 1-D target) on the fixture's 20 human joint angles."""
    X = EXPECTED["pls_X"]
    y = EXPECTED["pls_Y"][:, 0] + np.random.default_rng(0).normal(0, 0.05, len(X))
    return PLSControlLaw(2, input_names=[f"h{i}" for i in range(X.shape[1])]).fit(X, y), X


def _library() -> tuple[GestureLibrary, np.ndarray]:
    names, P = synthetic_gesture_profiles(12)
    lib = GestureLibrary(SparseSynergyReconstructor(n_synergies=3, shifts=[-10, 0, 10]).fit(P),
                         trained_on=list(names))
    lib.add(names[0], P[0], source="a.csv")
    lib.add(names[1], P[1], mode="movement")
    return lib, P[:4]


def _codes(lib: GestureLibrary, P: np.ndarray) -> np.ndarray:
    return np.stack([lib.reconstructor.encode(p) for p in P])


def test_round_trips_give_equal_predictions(tmp_path):
    ss, X = _startstop()
    back = StartStopSVM.load(ss.save(tmp_path / "ss.hsm", metadata={"trained": "asl A"}))
    np.testing.assert_array_equal(back.decision_function(X), ss.decision_function(X))
    assert back.get_params() == ss.get_params() and back.classes_.tolist() == ["stop", "start"]

    law, X = _law()   # a 1-D target: its 1-D predictions come back too
    back = PLSControlLaw.load(law.save(tmp_path / "law.hpls", extra={"note": "x"}))
    assert law.predict(X).ndim == 1
    np.testing.assert_array_equal(back.predict(X), law.predict(X))
    assert back.extra_ == {"note": "x"} and back.input_names_ == law.input_names_

    X = EXPECTED["pls_X"]
    Y = np.stack([X[:, :3].sum(1), X[:, 3:9].mean(1)], 1)
    law = PLSControlLaw(2, ["t:h0,h1,h2=y0", "f:h3,h4,h5,h6,h7,h8=y1"], input_names=[f"h{i}" for i in range(20)],
                        output_names=["y0", "y1"]).fit(X, Y)
    back = PLSControlLaw.load(law.save(tmp_path / "groups.hpls"))
    np.testing.assert_array_equal(back.predict(X), law.predict(X))
    assert back.get_params()["groups"] == law.groups and back.groups_ == law.groups_

    lib, P = _library()
    back = GestureLibrary.load(lib.save(tmp_path / "lib.hsyn"))
    np.testing.assert_array_equal(_codes(back, P), _codes(lib, P))
    assert list(back.entries) == list(lib.entries) and back.entries["B"].mode == "movement"
    assert back.reconstructor.get_params() == {**lib.reconstructor.get_params(), "shifts": [-10, 0, 10]}


def test_files_of_the_hand_written_savers_still_load_and_predict_the_same():
    ss = StartStopSVM.load(MODELS / "startstop_v1.hsm")
    np.testing.assert_array_equal(ss.decision_function(EXPECTED["startstop_X"]), EXPECTED["startstop_decision"])
    law = PLSControlLaw.load(MODELS / "pls_v1.hpls")
    np.testing.assert_array_equal(law.predict(EXPECTED["pls_X"]), EXPECTED["pls_Y"])
    assert law.extra_["held_out_errors"]["mae"] > 0 and law.get_params()["groups"] is None
    lib = GestureLibrary.load(MODELS / "synergy_v1.hsyn")
    np.testing.assert_array_equal(_codes(lib, EXPECTED["synergy_P"]), EXPECTED["synergy_codes"])
    assert list(lib.entries) == ["A", "B"] and lib.reconstructor.n_joints == 11


def test_emg_classifier_round_trips_and_its_hand_written_v2_file_loads(tmp_path):
    old = EmgGestureClassifier.load(MODELS / "emg_v2.hsm")
    pred, score = _emg_decisions(old)
    np.testing.assert_array_equal(pred, EXPECTED2["emg_pred"])
    np.testing.assert_array_equal(score, EXPECTED2["emg_score"])
    assert old.channel_shift == 2 and old.feature_set == "td4" and old.model_ == "slda"
    assert old.metadata["note"].startswith("written by EmgGestureClassifier.save")
    back = EmgGestureClassifier.load(old.save(tmp_path / "again.hsm", metadata={"p": 1}))
    np.testing.assert_array_equal(_emg_decisions(back)[1], score)
    np.testing.assert_array_equal(back.channel_profile_, old.channel_profile_)
    assert back.get_params() == old.get_params() and back.metadata == {"p": 1}
    clf = EmgGestureClassifier(model="logreg").fit(_emg_recs("train"))   # a fresh fit, another classifier
    back = EmgGestureClassifier.load(clf.save(tmp_path / "logreg.hsm"))
    for a, b in zip(_emg_decisions(back), _emg_decisions(clf)):
        np.testing.assert_array_equal(a, b)


def test_static_classifier_round_trips_and_its_hand_written_v3_file_loads(tmp_path):
    kp = read_kazuhito_keypoints(FIX / "static" / "keypoint_sample.csv")
    old = StaticGestureClassifier.load(MODELS / "static_v3.hsm")
    pred, score = old.predict_table(kp)
    np.testing.assert_array_equal(np.asarray(pred, str), EXPECTED2["static_pred"])
    np.testing.assert_array_equal(score, EXPECTED2["static_score"])
    assert old.model_ == "logreg" and old.novelty_ is not None and old.novelty_.means.shape[0] == len(old.classes_)
    back = StaticGestureClassifier.load(old.save(tmp_path / "again.hsm"))
    for a, b in zip(back.predict_table(kp), (pred, score)):
        np.testing.assert_array_equal(a, b)
    lm = landmarks_array(kp)
    np.testing.assert_array_equal(back.novelty(lm), old.novelty(lm))
    assert back.get_params() == old.get_params() and back.selection_ == old.selection_
    assert back.reject_threshold_ == old.reject_threshold_
    clf = StaticGestureClassifier(model="lda-shrinkage", feature_set="landmarks+angles").fit_table(kp)
    back = StaticGestureClassifier.load(clf.save(tmp_path / "lda.hsm"))
    np.testing.assert_array_equal(back.predict_proba(lm), clf.predict_proba(lm))


def test_the_shipped_common_model_loads_unchanged_and_round_trips(tmp_path):
    photos = pd.read_csv(FIX / "hand_media_landmarks.csv")
    # the shipped file before issue 21 section 6 (kind version 2: the distance check, no confidence check)
    previous = CommonGestureClassifier.load(MODELS / "common_v2.hsm")
    pred, score = previous.predict_table(photos)
    assert list(pred) == list(EXPECTED2["common_pred"])
    np.testing.assert_array_equal(score, EXPECTED2["common_score"])
    assert previous.confidence_threshold_ == 0.0 and previous.reject_accept == 0.99
    shipped = CommonGestureClassifier.load(common_model_path())
    assert shipped.get_params()["rotation_deg"]["closed_fist"] == 180.0 and shipped.reject_accept == 0.99
    pred, score = shipped.predict_table(photos)
    back = CommonGestureClassifier.load(shipped.save(tmp_path / "again.hsm", provenance={"note": "x"}))
    for a, b in zip(back.predict_table(photos), (pred, score)):
        np.testing.assert_array_equal(a, b)
    lm = landmarks_array(photos)
    np.testing.assert_array_equal(back.novelty(lm), shipped.novelty(lm))
    assert back.get_params() == shipped.get_params() and back.reject_threshold_ == shipped.reject_threshold_
    assert back.confidence_threshold_ == shipped.confidence_threshold_ > 0
    members, params, arrays = _parts(common_model_path())   # version 1: no open set, never refuses
    for key in ("reject_accept", "novelty", "confidence_accept", "confidence"):
        params.pop(key, None)
    man = json.loads(members["manifest.json"])
    man["kind_version"] = 1
    members["manifest.json"] = json.dumps(man).encode()
    old = CommonGestureClassifier.load(_write(tmp_path / "v1.hsm", members, params,
                                              {k: a for k, a in arrays.items() if not k.startswith("novelty")}))
    assert old.novelty_ is None and old.reject_threshold_ == float("inf") and old.confidence_threshold_ == 0.0
    np.testing.assert_array_equal(old.predict_proba(lm), shipped.predict_proba(lm))


def test_dynamic_models_round_trip_and_their_hand_written_files_load(tmp_path):
    dyn = np.load(MODELS / "dynamic_expected.npz")
    X = [x.landmarks for x in read_shrec17(FIX / "shrec17")]
    old = DynamicGestureModel.load(MODELS / "dynamic_temporal_v1.hsm")   # distance rejection with a palm path
    np.testing.assert_array_equal(old.predict_proba(X), dyn["temporal_proba"])
    labels, score = old.predict(X)
    assert list(labels) == list(dyn["temporal_labels"])
    np.testing.assert_array_equal(score, dyn["temporal_score"])
    assert old.rejection == "distance" and old.scorer_.path_lda is not None
    back = DynamicGestureModel.load(old.save(tmp_path / "again.hsm", metadata={"n": 1}))
    np.testing.assert_array_equal(back.predict_proba(X), dyn["temporal_proba"])
    np.testing.assert_array_equal(back.predict(X)[1], score)
    assert back.rejection_ == old.rejection_ and back.metadata == {"n": 1} and back.features_ == old.features_
    assert _members(tmp_path / "again.hsm").keys() == _members(MODELS / "dynamic_temporal_v1.hsm").keys()
    _, p_old, a_old = _parts(MODELS / "dynamic_temporal_v1.hsm")
    _, p_new, a_new = _parts(tmp_path / "again.hsm")
    assert sorted(p_old) == sorted(p_new) and sorted(a_old) == sorted(a_new)   # the same layout, key for key
    hmm = DynamicGestureModel.load(MODELS / "dynamic_hmm_v1.hsm")   # the margin rule alone: no rejection key
    np.testing.assert_array_equal(hmm.predict_proba(list(dyn["hmm_X"])), dyn["hmm_proba"])
    assert hmm.rejection_ is None and hmm.rejection == "margin"
    back = DynamicGestureModel.load(hmm.save(tmp_path / "hmm.hsm"))
    np.testing.assert_array_equal(back.predict_proba(list(dyn["hmm_X"])), dyn["hmm_proba"])
    assert "rejection" not in _parts(tmp_path / "hmm.hsm")[1]


# -- damage to each kind of stored key ---------------------------------------------------------------------------
def _members(p: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(p) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write(p: Path, members: dict[str, bytes], params: dict | None = None,
           arrays: dict[str, np.ndarray] | None = None) -> Path:
    members = dict(members)
    if params is not None:
        man = json.loads(members["manifest.json"])
        man["params"], man["arrays"] = params, sorted(arrays) if arrays is not None else man["arrays"]
        members["manifest.json"] = json.dumps(man).encode()
    if arrays is not None:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        members["arrays.npz"] = buf.getvalue()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    p.write_bytes(buf.getvalue())
    return p


def _parts(p: Path) -> tuple[dict[str, bytes], dict, dict[str, np.ndarray]]:
    m = _members(p)
    with np.load(io.BytesIO(m["arrays.npz"]), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return m, json.loads(m["manifest.json"])["params"], arrays


CASES = [(STARTSTOP_SCHEMA, StartStopSVM, MODELS / "startstop_v1.hsm"), (LAW_SCHEMA, PLSControlLaw,
         MODELS / "pls_v1.hpls"), (LIBRARY_SCHEMA, GestureLibrary, MODELS / "synergy_v1.hsyn"),
         (EMG_SCHEMA, EmgGestureClassifier, MODELS / "emg_v3.hsm"),
         (STATIC_SCHEMA, StaticGestureClassifier, MODELS / "static_v3.hsm"),
         (COMMON_SCHEMA, CommonGestureClassifier, common_model_path()),
         (DYNAMIC_SCHEMA, DynamicGestureModel, MODELS / "dynamic_temporal_v1.hsm"),
         (DYNAMIC_SCHEMA, DynamicGestureModel, MODELS / "dynamic_hmm_v1.hsm")]
IDS = ["startstop", "pls", "synergy", "emg", "static", "common", "dynamic-temporal", "dynamic-hmm"]


def _array_keys(schema: Schema) -> list[str]:
    return [k for k, how in schema.file_keys() if how == "array"]


def _json_keys(schema: Schema) -> list[str]:
    aliases = {"l", "l_scale"}
    return [k for k, how in schema.file_keys() if how == "json" and k not in aliases]


def _with_default(schema: Schema) -> set[str]:
    """File keys a file may lack (written before the key existed)."""
    out: set[str] = set()
    for f in schema.fields:
        if isinstance(f, Nested):
            out |= _with_default(f.schema)
        elif getattr(f, "default", REQUIRED) is not REQUIRED:
            out.add(f.file_key)
    return out


@pytest.mark.parametrize("schema, cls, src", CASES, ids=IDS)
def test_every_array_of_wrong_dtype_rank_or_missing_names_file_and_key(tmp_path, schema, cls, src):
    members, params, arrays = _parts(src)
    for key in _array_keys(schema):
        a = arrays[key]
        wrong_dtype = np.zeros(a.shape) if a.dtype.kind == "U" else np.ones(a.shape, bool)
        for how, bad in (("dtype", wrong_dtype), ("rank", a[None]), ("missing", None)):
            changed = {k: v for k, v in arrays.items() if k != key}
            if bad is not None:
                changed[key] = bad
            p = _write(tmp_path / f"{key}-{how}{src.suffix}", members, params, changed)
            if how == "missing" and key == "component_group":
                cls.load(p)   # files before it: every synergy of the group "all"
                continue
            with pytest.raises(ModelFileError, match=rf"{p.name}: .*array '{key}'"):
                cls.load(p)


_WRONG = {"str": "x" * 5, "list": [[1]], "number": -3.5, "object": {"a": 1}}


@pytest.mark.parametrize("schema, cls, src", CASES, ids=IDS)
def test_every_json_key_of_wrong_type_missing_or_unknown_names_file_and_key(tmp_path, schema, cls, src):
    members, params, arrays = _parts(src)
    for key in _json_keys(schema):
        if key not in params:
            continue
        for how in ("wrong", "missing"):
            changed = dict(params)
            if how == "missing":
                del changed[key]
            else:  # a JSON value of a type the key never holds
                have = type(params[key])
                changed[key] = next(v for v in _WRONG.values() if not isinstance(v, have) and
                                    not (have in (int, float) and isinstance(v, (int, float))))
            p = _write(tmp_path / f"{key}-{how}{src.suffix}", members, changed, arrays)
            if how == "missing" and key in _with_default(schema):
                try:   # a default stands in; it may still disagree with the rest (a library of 0 gestures, 2 profiles)
                    cls.load(p)
                except ModelFileError as exc:
                    assert str(exc).startswith(f"{p}: "), str(exc)
                continue
            # file and key named: the generic words, or a class's own (EMG's channel_shift and classes, and the
            # static-gesture and dynamic files, keep the hand-written loaders' words)
            label = re.escape(schema.error_label)
            with pytest.raises(ModelFileError, match=rf"{p.name}: ({label} \((parameter )?)?'?{key}'? "):
                cls.load(p)
    for extra in ("unknown_key", "coef_"):
        p = _write(tmp_path / f"extra{src.suffix}", members, {**params, extra: 1}, arrays)
        label = re.escape(schema.error_label)
        with pytest.raises(ModelFileError, match=rf"{p.name}: {label} \('{extra}' is not a field"):
            cls.load(p)
    p = _write(tmp_path / f"extra-array{src.suffix}", members, params, {**arrays, "stowaway": np.ones(2)})
    with pytest.raises(ModelFileError, match=rf"{p.name}: array 'stowaway' is not part of a {schema.kind} model"):
        cls.load(p)


def test_a_missing_required_key_is_named(tmp_path):
    members, params, arrays = _parts(MODELS / "startstop_v1.hsm")
    for key in ("C", "gamma", "standardize", "intercept", "gamma_value"):
        p = _write(tmp_path / "m.hsm", members, {k: v for k, v in params.items() if k != key}, arrays)
        with pytest.raises(ModelFileError, match=rf"m.hsm: malformed start-stop-svm file \('{key}' is missing\)"):
            StartStopSVM.load(p)
    p = _write(tmp_path / "m.hsm", members, {**params, "C": -1}, arrays)
    with pytest.raises(ModelFileError, match=r"\('C' must be a positive number, got -1\)"):
        StartStopSVM.load(p)
    p = _write(tmp_path / "m.hsm", members, params, {**arrays, "scale": arrays["scale"][:-1]})
    with pytest.raises(ModelFileError, match=r"m.hsm: malformed start-stop-svm file \(inconsistent array shapes"):
        StartStopSVM.load(p)


# -- the generic layer on its own: a nested scikit-learn estimator -----------------------------------------------
class _Scored:
    """A tiny handsyn-style object: one parameter, a fitted pipeline and a threshold."""

    def __init__(self, margin: float = 0.5) -> None:
        self.margin = margin

    def get_params(self, deep: bool = False) -> dict:
        return {"margin": self.margin}


_SCORED = Schema(_Scored, "test-scored", 1, (Param("margin", number(low=0, high=1)),
                                             Estimator("pipeline_", classifier=True),
                                             Value("threshold_", number()), Array("weights_", "f", 1)))


def test_a_nested_scikit_learn_estimator_round_trips_and_its_arrays_are_checked(tmp_path):
    X = EXPECTED["startstop_X"]
    y = (X[:, 0] > np.median(X[:, 0])).astype(int)
    obj = _Scored(0.3)
    obj.pipeline_ = make_pipeline(StandardScaler(), LogisticRegression()).fit(X, y)
    obj.threshold_, obj.weights_ = 0.25, np.arange(3.0)
    p = save_declared(obj, tmp_path / "s.hsm", _SCORED)
    back = load_declared(p, _SCORED)
    np.testing.assert_array_equal(back.pipeline_.predict_proba(X), obj.pipeline_.predict_proba(X))
    assert back.margin == 0.3 and back.threshold_ == 0.25 and back.weights_.tolist() == [0, 1, 2]
    members, params, arrays = _parts(p)
    bad = _write(tmp_path / "b.hsm", members, params, {**arrays, "pipeline.1.stray_": np.ones(1)})
    with pytest.raises(ModelFileError, match=r"b.hsm: array 'pipeline.1.stray_' is not part of estimator 'pipeline'"):
        load_declared(bad, _SCORED)
    coef = arrays["pipeline.1.coef_"]
    bad = _write(tmp_path / "c.hsm", members, params, {**arrays, "pipeline.1.coef_": coef[:, :-1]})
    with pytest.raises(ModelFileError, match=r"c.hsm: malformed test-scored file \(estimator 'pipeline.1'.*coef_"):
        load_declared(bad, _SCORED)
    with pytest.raises(ModelFileError, match=r"s.hsm: holds a 'test-scored' model, expected 'start-stop-svm'"):
        StartStopSVM.load(p)


def test_no_pickle_is_ever_used(tmp_path, monkeypatch):
    """Loading reads every array with allow_pickle=False; an object array in a file is refused, never unpickled."""
    import pickle

    calls = []
    real = np.lib.format.read_array

    def spy(fp, allow_pickle=False, **kw):
        calls.append(allow_pickle)
        return real(fp, allow_pickle=allow_pickle, **kw)

    monkeypatch.setattr(np.lib.format, "read_array", spy)
    monkeypatch.setattr(pickle, "loads", lambda *a, **k: pytest.fail("pickle.loads called"))
    monkeypatch.setattr(pickle, "load", lambda *a, **k: pytest.fail("pickle.load called"))
    for _, cls, src in CASES:
        cls.load(src)
    assert calls and not any(calls)
    members, params, arrays = _parts(MODELS / "pls_v1.hpls")
    buf = io.BytesIO()
    np.savez(buf, **{**arrays, "coef": np.array([{"a": 1}], dtype=object)}, allow_pickle=True)
    p = _write(tmp_path / "obj.hpls", {**members, "arrays.npz": buf.getvalue()})
    with pytest.raises(ModelFileError, match="obj.hpls: array 'coef' has dtype 'object'"):
        PLSControlLaw.load(p)


def test_a_law_gain_beyond_any_joint_angle_is_refused_at_load(tmp_path):
    """Fuzz (declared-model, seed 2, case 672): a coefficient of 1e308 loaded, and predict answered inf."""
    members, params, arrays = _parts(MODELS / "pls_v1.hpls")
    coef = arrays["coef"].copy()
    coef[0, 0] = 1e308
    p = _write(tmp_path / "huge.hpls", members, params, {**arrays, "coef": coef})
    with pytest.raises(ModelFileError, match=r"huge.hpls: array 'coef' holds 1e\+308, beyond \+-1e\+06"):
        PLSControlLaw.load(p)


def test_a_schema_refuses_a_key_declared_twice():
    with pytest.raises(ValueError, match="keys declared twice: C"):
        Schema(StartStopSVM, "x", 1, (Param("C", number()), Value("C_", number())))


@pytest.mark.parametrize("src", [MODELS / "dynamic_temporal_v1.hsm", MODELS / "dynamic_hmm_v1.hsm"],
                         ids=["temporal", "hmm"])
def test_every_array_of_a_dynamic_model_missing_names_file_and_key(tmp_path, src):
    """The arrays a classifier's own state names (State fields): each one missing is refused by its from_state or
    the open-set reader, naming it (without the palm path's coef, the second open-set space is one too many, and
    that is named); one that no part writes again is refused."""
    members, params, arrays = _parts(src)
    for key in arrays:
        p = _write(tmp_path / f"{key}-missing.hsm", members, params, {k: v for k, v in arrays.items() if k != key})
        with pytest.raises(ModelFileError) as exc:
            DynamicGestureModel.load(p)
        named = "openset.means.1" if key == "openset.path.coef" else key.split(".")[-1]
        assert str(exc.value).startswith(f"{p}: ") and named in str(exc.value), str(exc.value)
    p = _write(tmp_path / "stowaway.hsm", members, params, {**arrays, "stowaway": np.ones(2)})
    with pytest.raises(ModelFileError, match=r"stowaway.hsm: array 'stowaway' is not part of a dynamic-gesture"):
        DynamicGestureModel.load(p)
    p = _write(tmp_path / "extra.hsm", members, {**params, "unknown_key": 1}, arrays)
    with pytest.raises(ModelFileError, match=r"extra.hsm: corrupt dynamic gesture model \('unknown_key' is not a"):
        DynamicGestureModel.load(p)
