"""Model files of every kind: a damaged file is one clear error at load time, never a traceback or a model that
fails later. Tiny models are trained here on the small fixtures (static: Kazuhito keypoints; dynamic and start/stop:
synthetic trajectories, SHREC'17 fixture landmarks and asl-letter landmarks; synergies: the packaged gesture
table)."""
from __future__ import annotations

import io
import json
import struct
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _fuzz import FUZZ, clean_or_valid, mutated, write_zip, zip_members
from hypothesis import given
from hypothesis import strategies as st

from handsyn.datasets.landmark_table import landmarks_array
from handsyn.datasets.public import read_kazuhito_keypoints
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import ModelFileError
from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
from handsyn.gestures.dynamic.startstop import StartStopSVM
from handsyn.gestures.static_classifier import StaticGestureClassifier
from handsyn.persist import load_model
from handsyn.persist.model_file import MAX_ARRAYS_BYTES
from handsyn.synergies.library import GestureLibrary
from handsyn.synergies.gesture_table import synthetic_gesture_profiles
from handsyn.synergies.reconstruct import SparseSynergyReconstructor

FIX = Path(__file__).parent / "fixtures"


def _trajectories(n: int = 24) -> tuple[list[np.ndarray], list[str]]:
    """Circles clockwise / counter-clockwise and straight moves, 16 steps (the point_history window)."""
    rng = np.random.default_rng(0)
    t = np.linspace(0, 2 * np.pi, 16)
    seqs, labels = [], []
    for i in range(n):
        kind = i % 3
        if kind == 2:
            xy = np.stack([t / 6, 0.2 * t / 6], 1)
        else:
            xy = 0.3 * np.stack([np.cos(t), (1 if kind == 0 else -1) * np.sin(t)], 1)
        seqs.append(xy - xy[0] + rng.normal(0, 0.01, xy.shape))
        labels.append(("cw", "ccw", "move")[kind])
    return seqs, labels


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("models")
    out: dict[str, Path] = {}
    kp = read_kazuhito_keypoints(FIX / "static" / "keypoint_sample.csv")
    StaticGestureClassifier(model="logreg").fit_table(kp).save(d / "static.hsm")
    out["static"] = d / "static.hsm"
    # the lsqr LDA with shrinkage (no xbar_/scalings_, a covariance_) on the angle features: the ASL default
    StaticGestureClassifier(model="lda-shrinkage", feature_set="landmarks+angles").fit_table(kp).save(
        d / "static-lda.hsm")
    out["static-lda"] = d / "static-lda.hsm"
    seqs, labels = _trajectories()
    for method in ("temporal", "hmm-global"):
        DynamicGestureModel(method, input_kind="trajectory").fit(seqs, labels).save(d / f"{method}.hsm")
        out[method] = d / f"{method}.hsm"
    shrec = read_shrec17(FIX / "shrec17")   # landmark temporal model: shrinkage LDA, 4 key frames + duration
    DynamicGestureModel("temporal").fit([s.landmarks for s in shrec], [s.label14 for s in shrec]).save(
        d / "temporal-landmarks.hsm")
    out["temporal-landmarks"] = d / "temporal-landmarks.hsm"
    asl = pd.read_csv(FIX / "static" / "asl_letters_sample.csv")
    X = np.stack([StartStopSVM.features(x) for x in landmarks_array(asl)])
    StartStopSVM().fit(X, np.where(asl["label"] == "A", "start", "stop")).save(d / "startstop.hsm")
    out["startstop"] = d / "startstop.hsm"
    names, P = synthetic_gesture_profiles(12)
    rec = SparseSynergyReconstructor(n_synergies=3, shifts=[0, 10]).fit(P)
    lib = GestureLibrary(rec, trained_on=list(names))
    lib.add(names[0], P[0])
    lib.save(d / "synergy.hsyn")
    out["synergy"] = d / "synergy.hsyn"
    return out


def _use(kind: str, path: Path) -> None:
    """Load a model and predict with it: either step may fail, but only with a HandsynError."""
    seqs, _ = _trajectories(3)
    if kind in ("static", "static-lda"):
        m = StaticGestureClassifier.load(path)
        kp = read_kazuhito_keypoints(FIX / "static" / "keypoint_sample.csv")
        labels, proba = m.predict_table(kp)
        assert len(labels) == len(kp) and np.isfinite(proba).all()
    elif kind in ("temporal", "hmm-global"):
        m = DynamicGestureModel.load(path)
        labels, score = m.predict(seqs)
        assert len(labels) == 3 and np.isfinite(score).all()
    elif kind == "temporal-landmarks":
        m = DynamicGestureModel.load(path)
        labels, score = m.predict([s.landmarks for s in read_shrec17(FIX / "shrec17", subjects=[25])][:3])
        assert len(labels) == 3 and np.isfinite(score).all()
    elif kind == "startstop":
        m = StartStopSVM.load(path)
        asl = pd.read_csv(FIX / "static" / "asl_letters_sample.csv")
        assert set(m.predict(np.stack([m.features(x) for x in landmarks_array(asl)]))) <= {"start", "stop"}
    else:
        lib = GestureLibrary.load(path)
        entry = next(iter(lib.entries.values()))
        assert np.isfinite(lib.reconstructor.encode(entry.profile)).all()


KINDS = ("static", "static-lda", "temporal", "hmm-global", "temporal-landmarks", "startstop", "synergy")


def _check(models, kind: str, data: bytes, tmp: Path) -> None:
    p = tmp / f"case{models[kind].suffix}"
    p.write_bytes(data)
    clean_or_valid(lambda: _use(kind, p))


def test_every_seed_model_loads_and_predicts(models):
    for kind in KINDS:
        _use(kind, models[kind])


@FUZZ
@given(st.sampled_from(KINDS), st.data())
def test_mutated_model_bytes(models, tmp_path_factory, kind, data):
    _check(models, kind, data.draw(mutated(models[kind].read_bytes())), tmp_path_factory.mktemp("m"))


_JSON = st.recursive(st.none() | st.booleans() | st.integers(-(10 ** 30), 10 ** 30) | st.floats(allow_nan=False)
                     | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
                     | st.dictionaries(st.text(max_size=4), inner, max_size=3), max_leaves=8)


def _paths(obj, prefix=()):
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:20]):
            out += _paths(v, prefix + (i,))
    return out


@FUZZ
@given(st.sampled_from(KINDS), st.data())
def test_retyped_manifest_fields(models, tmp_path_factory, kind, data):
    """Any manifest value (params included) replaced by a JSON value of another type, or deleted."""
    members = zip_members(models[kind])
    man = json.loads(members["manifest.json"])
    path = data.draw(st.sampled_from(_paths(man)[1:]))
    parent = man
    for k in path[:-1]:
        parent = parent[k]
    if data.draw(st.booleans()) and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = data.draw(_JSON)
    members["manifest.json"] = json.dumps(man).encode()
    _check(models, kind, write_zip(members), tmp_path_factory.mktemp("m"))


def _arrays(members: dict[str, bytes]) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(members["arrays.npz"]), allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _with_arrays(members: dict[str, bytes], arrays: dict[str, np.ndarray], pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_zip({**members, "arrays.npz": buf.getvalue()})


@FUZZ
@given(st.sampled_from(KINDS), st.data())
def test_arrays_of_wrong_shape_dtype_or_value(models, tmp_path_factory, kind, data):
    members = zip_members(models[kind])
    arrays = _arrays(members)
    name = data.draw(st.sampled_from(sorted(arrays)))
    a = arrays[name]
    how = data.draw(st.sampled_from(("flat", "empty", "nan", "str", "extra", "scalar", "transpose", "int", "bool")))
    if how == "flat":
        a = a.reshape(-1)
    elif how == "empty":
        a = a.reshape(-1)[:0]
    elif how == "nan" and a.size:
        a = a.astype(float)
        a.flat[data.draw(st.integers(0, a.size - 1))] = np.nan
    elif how == "str":
        a = a.astype(str)
    elif how == "extra":
        a = np.concatenate([a.reshape(-1), np.ones(1, a.dtype)]) if a.dtype.kind != "U" else a[None]
    elif how == "scalar":
        a = np.array(data.draw(st.sampled_from((0, -1, 7, 10 ** 12))))
    elif how == "transpose":
        a = a.T if a.ndim == 2 else a[None]
    elif how == "int":
        a = a.astype(np.int64) if a.dtype.kind in "fb" else np.full(a.shape, -3)
    else:
        a = a.astype(bool) if a.dtype.kind != "U" else a
    arrays[name] = a
    _check(models, kind, _with_arrays(members, arrays), tmp_path_factory.mktemp("m"))


# -- one regression test per class of damage seen in the fuzz run ----------------------------------------------
def _rewrite(src: Path, dest: Path, **changes: bytes) -> Path:
    members = zip_members(src)
    members.update(changes)
    dest.write_bytes(write_zip(members))
    return dest


def _patch_headers(data: bytes, offsets: dict[bytes, int], fn) -> bytes:
    b = bytearray(data)
    for sig, off in offsets.items():
        i = b.find(sig)
        while i >= 0:
            struct.pack_into("<H", b, i + off, fn(struct.unpack_from("<H", b, i + off)[0]))
            i = b.find(sig, i + 4)
    return bytes(b)


def test_encrypted_member(models, tmp_path):
    p = tmp_path / "enc.hsm"
    p.write_bytes(_patch_headers(models["static"].read_bytes(), {b"PK\x03\x04": 6, b"PK\x01\x02": 8},
                                 lambda v: v | 1))
    with pytest.raises(ModelFileError, match="enc.hsm: member 'manifest.json' of the model file is encrypted"):
        StaticGestureClassifier.load(p)


@pytest.mark.parametrize("method", [zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA, 99])
def test_unsupported_compression(models, tmp_path, method):
    members = zip_members(models["temporal"])
    if method == 99:  # a method zipfile cannot even read
        data = _patch_headers(write_zip(members, zipfile.ZIP_STORED), {b"PK\x03\x04": 8, b"PK\x01\x02": 10},
                              lambda v: 99)
    else:
        data = write_zip(members, method)
    p = tmp_path / "odd.hsm"
    p.write_bytes(data)
    with pytest.raises(ModelFileError, match=f"uses compression method {method}; handsyn writes stored or deflated"):
        DynamicGestureModel.load(p)


def test_deeply_nested_manifest(models, tmp_path):
    p = _rewrite(models["startstop"], tmp_path / "deep.hsm",
                 **{"manifest.json": b'{"format": "handsyn-model", "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"})
    with pytest.raises(ModelFileError, match="manifest.json nests deeper than 32 levels"):
        StartStopSVM.load(p)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("arrays", [None], "'arrays' must be a list of array names"),
    ("params", [["a"]], "'params' must be an object"),
    ("kind_version", "1", "'kind_version' must be an integer"),
    ("kind", ["synergy-model"], "'kind' must be a string"),
])
def test_wrong_typed_manifest_fields(models, tmp_path, field, value, message):
    man = json.loads(zip_members(models["synergy"])["manifest.json"])
    man[field] = value
    p = _rewrite(models["synergy"], tmp_path / "typed.hsyn", **{"manifest.json": json.dumps(man).encode()})
    with pytest.raises(ModelFileError, match=message):
        GestureLibrary.load(p)


def test_members_are_whitelisted(models, tmp_path):
    p = _rewrite(models["static"], tmp_path / "extra.hsm", **{"../evil": b"x"})
    with pytest.raises(ModelFileError, match="unexpected member '../evil'"):
        load_model(p)


def test_zip_bomb_is_refused_before_decompressing(models, tmp_path):
    members = zip_members(models["static"])
    buf = io.BytesIO()
    np.savez_compressed(buf, **_arrays(members), bomb=np.zeros(MAX_ARRAYS_BYTES // 8 + 1))
    p = tmp_path / "bomb.hsm"
    p.write_bytes(write_zip({**members, "arrays.npz": buf.getvalue()}))
    assert p.stat().st_size < 2_000_000
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match="arrays need more than 128 MB"):
        load_model(p)
    assert time.perf_counter() - t0 < 5.0


def test_object_and_nan_arrays(models, tmp_path):
    members = zip_members(models["startstop"])
    arrays = _arrays(members)
    arrays["mean"] = arrays["mean"].copy()
    arrays["mean"][0] = np.nan
    p = tmp_path / "nan.hsm"
    p.write_bytes(_with_arrays(members, arrays))
    with pytest.raises(ModelFileError, match="array 'mean' holds NaN or infinite values"):
        StartStopSVM.load(p)
    arrays = _arrays(members)
    arrays["mean"] = np.array([{"a": 1}], dtype=object)
    p.write_bytes(_with_arrays(members, arrays))
    with pytest.raises(ModelFileError, match="array 'mean' has dtype 'object'"):
        StartStopSVM.load(p)


@pytest.mark.parametrize(("kind", "array", "message"), [
    ("static", "pipeline.1.coef_", "coef_ has shape"),
    ("static-lda", "pipeline.1.covariance_", "covariance_ has shape"),
    ("static-lda", "pipeline.1.means_", "means_ has shape"),
    ("temporal", "pipe.1.coef_", "coef_ has shape"),
    ("hmm-global", "transmat", "inconsistent array shapes in HMM classifier state"),
    ("temporal-landmarks", "lda.coef", "inconsistent LDA array shapes"),
    ("synergy", "library_profiles", "library profiles must have shape"),
])
def test_array_shapes_are_checked_at_load(models, tmp_path, kind, array, message):
    """An array that does not fit the model fails at load, not later in predict_proba."""
    members = zip_members(models[kind])
    arrays = _arrays(members)
    arrays[array] = arrays[array][..., :-1]
    p = tmp_path / f"shape{models[kind].suffix}"
    p.write_bytes(_with_arrays(members, arrays))
    loader = {"static": StaticGestureClassifier.load, "static-lda": StaticGestureClassifier.load,
              "temporal": DynamicGestureModel.load, "hmm-global": DynamicGestureModel.load,
              "temporal-landmarks": DynamicGestureModel.load, "synergy": GestureLibrary.load}[kind]
    with pytest.raises(ModelFileError, match=message):
        loader(p)


def test_bad_estimator_parameters_are_refused(models, tmp_path):
    man = json.loads(zip_members(models["static"])["manifest.json"])
    man["params"]["pipeline"]["steps"][1]["params"]["C"] = "strong"
    p = _rewrite(models["static"], tmp_path / "param.hsm", **{"manifest.json": json.dumps(man).encode()})
    with pytest.raises(ModelFileError, match="bad parameters for LogisticRegression"):
        StaticGestureClassifier.load(p)


def test_a_pipeline_must_end_with_a_classifier(models, tmp_path):
    """A pipeline cut to its scaler used to load and fail with AttributeError on classes_."""
    man = json.loads(zip_members(models["static"])["manifest.json"])
    man["params"]["pipeline"]["steps"] = man["params"]["pipeline"]["steps"][:1]
    p = _rewrite(models["static"], tmp_path / "scaler.hsm", **{"manifest.json": json.dumps(man).encode()})
    with pytest.raises(ModelFileError, match="scaler.hsm: corrupt static-gesture model .*not a classifier"):
        StaticGestureClassifier.load(p)


@pytest.mark.parametrize("array, value, message", [
    ("synergies", 1e200, r"synergies hold 1e\+200, beyond \+-1e6"),          # finite, but the Gram matrix overflowed
    ("library_codes", np.inf, r"array 'library_codes' holds NaN or infinite values"),   # the loader's own check
])
def test_synergy_arrays_that_reach_the_l1_solver_are_refused_at_load(models, tmp_path, array, value, message):
    """Fuzz (seed 19): a huge synergy value became inf in G = B Bᵀ, a LinAlgError inside LAPACK at predict time."""
    members = zip_members(models["synergy"])
    arrays = _arrays(members)
    arrays[array] = arrays[array].astype(float).copy()
    arrays[array].flat[0] = value
    p = tmp_path / "big.hsyn"
    p.write_bytes(_with_arrays(members, arrays))
    with pytest.raises(ModelFileError, match=message):
        GestureLibrary.load(p)


@pytest.mark.parametrize("kind, field", [("synergy", ("params", "l1_penalty_scale")), ("temporal", ("params", "method"))])
def test_a_long_bad_manifest_string_is_quoted_short(models, tmp_path, kind, field):
    """Fuzz (seed 19): a 1,000-character method / penalty-scale name was echoed whole in the one-line error."""
    man = json.loads(zip_members(models[kind])["manifest.json"])
    man[field[0]][field[1]] = "A" * 1000
    p = _rewrite(models[kind], tmp_path / f"long{models[kind].suffix}", **{"manifest.json": json.dumps(man).encode()})
    loader = {"synergy": GestureLibrary.load, "temporal": DynamicGestureModel.load}[kind]
    with pytest.raises(ModelFileError) as exc:
        loader(p)
    assert "AAAA" in str(exc.value) and len(str(exc.value)) < 300, str(exc.value)


def test_mlp_classes_that_are_not_labels_are_refused_at_load(tmp_path):
    """Fuzz (seed 20): an MLP's classes_ of floats (1e308, 1, 2) reached LabelBinarizer ("Unknown label type")."""
    p = tmp_path / "mlp.hsm"
    StaticGestureClassifier(model="mlp").fit_table(read_kazuhito_keypoints(FIX / "static" / "keypoint_sample.csv")
                                                   ).save(p)
    members = zip_members(p)
    arrays = _arrays(members)
    key = next(k for k in arrays if k.endswith(".classes_"))
    arrays[key] = np.array([1e308, 1.0, 2.0])[: len(arrays[key])]
    p.write_bytes(_with_arrays(members, arrays))
    with pytest.raises(ModelFileError, match=r"MLPClassifier\): classes_ .* are not class labels"):
        StaticGestureClassifier.load(p)
