"""Save and load :class:`~handsyn.body.sequences.BodySequenceRecognizer` as a handsyn model file.

Kind ``"body-gesture-model"``, version 1: JSON parameters (method, joints, classes, metadata; for a model trained
with ``method="auto"`` the chosen method plus ``auto``: its candidates, inner scores and how it chose; ``reject``: the
open-set novelty threshold, or null, how it was calibrated and, for the two-model novelty of
:mod:`handsyn.body.novelty`, ``novelty: "two-model"``, the terms' centre, scale and weights, the model's and its
partner's training scales and the partner's parameters, its arrays stored under ``partner.``; absent in older
files: the one-model ratio) and NumPy arrays (the compact model's bone lengths
and class prototypes, float16; the moving-pose reference bone lengths, training frame descriptors and their class
indices; the temporal
classifier's arrays; or the key-frame min-max range, the LMNN map and the training set of the energy / kNN
classifier; for ``fused-energy``, ``needs_hands: true``, the hand weight and how it was chosen, the parts read, and
the arrays of :class:`~handsyn.body.fused.FusedPostureClassifier`: mean training angles of each hand, min-max
range, column weights, the LMNN map and the energy classifier's training set), validated for shape, dtype and
finiteness on load. Every file says whether its model reads hands (``needs_hands``; absent in older files:
false), so a prediction without hand landmarks fails with one clear error. No pickle.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline

from handsyn.errors import ModelFileError, excerpt
from handsyn.body.energy import EnergyClassifier
from handsyn.body.features import FusedFeatures
from handsyn.body.fused import (FUSED_BODY_JOINTS, FUSED_PARTS, FUSED_REFERENCE_JOINT, HAND_VALUES,
                                FusedPostureClassifier)
from handsyn.body.lmnn import LMNN
from handsyn.body.moving_pose import MovingPoseClassifier
from handsyn.body.novelty import NOVELTY_KINDS, TWO_MODEL_METHODS
from handsyn.body.prototypes import PosePrototypeClassifier
from handsyn.body.sequences import BODY_METHODS, HAND_METHODS, BodySequenceRecognizer
from handsyn.gestures.dynamic.temporal import TemporalFeatureClassifier
from handsyn.persist import load_model, save_model

__all__ = ["BODY_MODEL_KIND", "save_body_model", "load_body_model"]

BODY_MODEL_KIND = "body-gesture-model"
BODY_MODEL_VERSION = 1


def save_body_model(model: BodySequenceRecognizer, path: str | os.PathLike[str],
                    metadata: dict[str, Any] | None = None) -> Path:
    """Write a fitted recogniser (atomically)."""
    method = model.chosen_method_ if model.method == "auto" else model.method
    params: dict[str, Any] = {"method": method, "joints": list(model.joints_),
                              "descriptive_joints": list(model.descriptive_joints),
                              "reference_joint": model.reference_joint, "k": int(model.k),
                              "classes": model.classes_.tolist(), "metadata": dict(metadata or {})}
    if model.method == "auto":
        params["auto"] = {"candidates": list(model.candidates),
                          "inner_scores": {c: float(v) for c, v in model.inner_scores_.items()},
                          "selection": str(model.selection_)}
    params["needs_hands"] = bool(model.needs_hands_)
    thr = float(getattr(model, "reject_threshold_", float("nan")))
    params["reject"] = {"threshold": None if np.isnan(thr) else thr,
                        "how": str(getattr(model, "reject_how_", "not calibrated"))}
    partner_arrays: dict[str, np.ndarray] = {}
    if getattr(model, "reject_novelty_", "ratio") == "two-model":
        partner = model.partner_
        q, partner_arrays = _compact_state(partner.chosen_method_, partner)
        rp, rl = model._two_views()
        params["reject"].update({"novelty": "two-model", "centre": [float(v) for v in model.reject_centre_],
                                 "scale": [float(v) for v in model.reject_scale_],
                                 "weights": [float(v) for v in model.reject_weights_],
                                 "train_scales": [float(rp.estimator_.train_ratio_), float(rl.lda_train_margin_)],
                                 "partner": {"method": partner.chosen_method_, **q}})
        partner_arrays = {f"partner.{k}": v for k, v in partner_arrays.items()}
    if method in TWO_MODEL_METHODS:
        q, arrays = _compact_state(method, model)
        params.update(q)
    elif method == "moving-pose":
        mp = model.estimator_
        params.update({"n_neighbors": int(mp.n_neighbors), "velocity_weight": float(mp.velocity_weight),
                       "acceleration_weight": float(mp.acceleration_weight)})
        arrays = {"mp.bone_lengths": mp.bone_lengths_, "mp.frames": mp.frames_, "mp.frame_labels": mp.frame_labels_}
    elif method.startswith("temporal"):
        spec, arrays = model.estimator_.to_state()
        params["temporal"] = spec
    elif method in HAND_METHODS:
        fp = model.estimator_
        params["fused"] = {"hand_weight": float(fp.hand_weight), "parts": str(fp.parts), "n_body": int(fp.n_body),
                           "mu": float(fp.clf_.mu), "temperature": float(fp.temperature_),
                           "selection": str(model.hand_weight_selection_)}
        arrays = {"fused.hand_mean": fp.hand_mean_, "fused.min": fp.data_min_, "fused.range": fp.data_range_,
                  "fused.weights": fp.weights_, "lmnn.L": fp.clf_.lmnn_.components_, "train.z": fp.clf_.train_z_,
                  "train.y": fp.clf_.train_y_, "train.target_d": fp.clf_.train_target_d_}
    else:
        feat, clf = model.estimator_.named_steps["features"], model.estimator_.named_steps["clf"]
        arrays = {"feat.min": feat.data_min_, "feat.range": feat.data_range_}
        if isinstance(clf, EnergyClassifier):
            params["mu"] = float(clf.mu)
            arrays.update({"lmnn.L": clf.lmnn_.components_, "train.z": clf.train_z_, "train.y": clf.train_y_,
                           "train.target_d": clf.train_target_d_})
        else:
            lmnn = model.estimator_.named_steps["map"]
            arrays.update({"lmnn.L": lmnn.components_, "train.z": clf._fit_X,
                           "train.y": np.searchsorted(model.classes_, clf.classes_[clf._y])})
    return save_model(path, BODY_MODEL_KIND, BODY_MODEL_VERSION, params, {**arrays, **partner_arrays})


def _compact_state(method: str, model: BodySequenceRecognizer) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """JSON parameters and arrays of a moving-pose-prototypes or temporal-lda model's estimator."""
    if method == "moving-pose-prototypes":
        pp = model.estimator_
        q = {"n_prototypes": int(pp.n_prototypes), "velocity_weight": float(pp.velocity_weight),
             "acceleration_weight": float(pp.acceleration_weight), "temperature": float(pp.temperature_)}
        # float16 halves the file; distances move by < 1e-3 of their size (docs/body.md)
        return q, {"pp.bone_lengths": pp.bone_lengths_, "pp.prototypes": pp.prototypes_.astype(np.float16),
                   "pp.prototype_labels": pp.prototype_labels_.astype(np.int16)}
    spec, arrays = model.estimator_.to_state()
    return {"temporal": spec}, arrays


def _array(p: Path, arrays: dict[str, np.ndarray], name: str, ndim: int, kind: str = "f") -> np.ndarray:
    if name not in arrays:
        raise ModelFileError(f"{p}: array {name!r} missing")
    a = arrays[name]
    if a.ndim != ndim or a.dtype.kind not in (kind, "i" if kind == "f" else kind, "u" if kind == "i" else kind):
        raise ModelFileError(f"{p}: array {name!r} has shape {a.shape} and dtype {a.dtype}, expected {ndim}-D "
                             f"{'floats' if kind == 'f' else 'integers'}")
    if kind == "f" and not np.isfinite(a).all():
        raise ModelFileError(f"{p}: array {name!r} holds NaN or inf")
    return a.astype(float) if kind == "f" else a.astype(int)


def _moving_pose(p: Path, q: dict[str, Any], a: dict[str, np.ndarray], joints: tuple[str, ...],
                 n_classes: int) -> MovingPoseClassifier:
    k = q["n_neighbors"]
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise ModelFileError(f"{p}: n_neighbors must be a positive integer, got {k!r}")
    wv, wa = float(q["velocity_weight"]), float(q["acceleration_weight"])
    if not (np.isfinite(wv) and np.isfinite(wa)):
        raise ModelFileError(f"{p}: moving-pose weights must be finite, got {wv}, {wa}")
    mp = MovingPoseClassifier(joints, n_neighbors=k, velocity_weight=wv, acceleration_weight=wa)
    mp.bone_lengths_ = _array(p, a, "mp.bone_lengths", 1)
    mp.frames_ = _array(p, a, "mp.frames", 2).astype(np.float32)
    mp.frame_labels_ = _array(p, a, "mp.frame_labels", 1, "i")
    J, (N, D) = len(joints), mp.frames_.shape
    if mp.bone_lengths_.shape != (J,) or D != 9 * J or len(mp.frame_labels_) != N or N < k \
            or mp.frame_labels_.min() < 0 or mp.frame_labels_.max() >= n_classes:
        raise ModelFileError(f"{p}: inconsistent moving-pose arrays (joints {J}, bone lengths "
                             f"{mp.bone_lengths_.shape}, frames {mp.frames_.shape}, labels {mp.frame_labels_.shape}, "
                             f"{n_classes} classes, {k} neighbours)")
    mp.classes_ = np.asarray(q["classes"], dtype=str)
    mp._index()
    return mp


def _prototypes(p: Path, q: dict[str, Any], a: dict[str, np.ndarray], joints: tuple[str, ...],
                n_classes: int) -> PosePrototypeClassifier:
    k, temp = q["n_prototypes"], float(q["temperature"])
    if not isinstance(k, int) or isinstance(k, bool) or k < 1:
        raise ModelFileError(f"{p}: n_prototypes must be a positive integer, got {k!r}")
    wv, wa = float(q["velocity_weight"]), float(q["acceleration_weight"])
    if not (np.isfinite(wv) and np.isfinite(wa) and np.isfinite(temp) and temp > 0):
        raise ModelFileError(f"{p}: prototype model weights and temperature must be finite (temperature > 0), got "
                             f"{wv}, {wa}, {temp}")
    pp = PosePrototypeClassifier(joints, n_prototypes=k, velocity_weight=wv, acceleration_weight=wa)
    pp.bone_lengths_ = _array(p, a, "pp.bone_lengths", 1)
    pp.prototypes_ = _array(p, a, "pp.prototypes", 2).astype(np.float32)
    pp.prototype_labels_ = _array(p, a, "pp.prototype_labels", 1, "i")
    J, (N, D) = len(joints), pp.prototypes_.shape
    lab = pp.prototype_labels_
    if pp.bone_lengths_.shape != (J,) or D != 9 * J or len(lab) != N or N < n_classes \
            or np.any(np.diff(lab) < 0) or not np.array_equal(np.unique(lab), np.arange(n_classes)):
        raise ModelFileError(f"{p}: inconsistent prototype arrays (joints {J}, bone lengths {pp.bone_lengths_.shape}, "
                             f"prototypes {pp.prototypes_.shape}, labels {lab.shape}: every one of the {n_classes} "
                             f"classes needs prototypes, grouped in class order)")
    pp.classes_ = np.asarray(q["classes"], dtype=str)
    pp.temperature_ = temp
    pp._index()
    return pp


def _fused(p: Path, q: dict[str, Any], a: dict[str, np.ndarray], m: BodySequenceRecognizer,
           n_classes: int) -> FusedPostureClassifier:
    """Restore a ``fused-energy`` model's :class:`FusedPostureClassifier`, every array checked against the others."""
    f = q["fused"]
    if not isinstance(f, dict):
        raise ModelFileError(f"{p}: 'fused' must be an object, got {excerpt(f)}")
    w, parts, nb, mu, temp = f["hand_weight"], f["parts"], f["n_body"], f["mu"], f["temperature"]
    if isinstance(temp, bool) or not isinstance(temp, (int, float)) or not (np.isfinite(temp) and temp > 0):
        raise ModelFileError(f"{p}: fused temperature must be a number > 0, got {excerpt(temp)}")
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not (np.isfinite(w) and w > 0):
        raise ModelFileError(f"{p}: fused hand_weight must be a number > 0, got {excerpt(w)}")
    if parts not in FUSED_PARTS:
        raise ModelFileError(f"{p}: fused parts must be one of {', '.join(FUSED_PARTS)}, got {excerpt(parts)}")
    if tuple(m.joints_) != (*FUSED_BODY_JOINTS, FUSED_REFERENCE_JOINT) or nb != 3 * len(FUSED_BODY_JOINTS):
        raise ModelFileError(f"{p}: a fused model reads joints {', '.join((*FUSED_BODY_JOINTS, FUSED_REFERENCE_JOINT))} "
                             f"(n_body {3 * len(FUSED_BODY_JOINTS)}), the file names {', '.join(m.joints_)} "
                             f"(n_body {excerpt(nb)})")
    if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not 0 <= mu <= 1:
        raise ModelFileError(f"{p}: fused mu must be a number in [0, 1], got {excerpt(mu)}")
    if not isinstance(f.get("selection", ""), str):
        raise ModelFileError(f"{p}: fused selection must be text")
    fp = FusedPostureClassifier(n_body=nb, hand_weight=float(w), parts=parts, k=m.k)
    D = nb + HAND_VALUES
    fp.hand_mean_ = _array(p, a, "fused.hand_mean", 2)
    fp.data_min_ = _array(p, a, "fused.min", 1)
    fp.data_range_ = _array(p, a, "fused.range", 1)
    fp.weights_ = _array(p, a, "fused.weights", 1)
    L = _array(p, a, "lmnn.L", 2)
    Z = _array(p, a, "train.z", 2)
    y = _array(p, a, "train.y", 1, "i")
    td = _array(p, a, "train.target_d", 2)
    keep = int(np.sum(fp.weights_ > 0))
    if fp.hand_mean_.shape != (2, 15) or fp.data_min_.shape != (D,) or fp.data_range_.shape != (D,) \
            or fp.weights_.shape != (D,) or np.any(fp.weights_ < 0) or np.any(fp.data_range_ <= 0) \
            or L.shape[1] != keep or Z.shape[1] != L.shape[0] or len(y) != len(Z) or len(td) != len(Z) \
            or len(y) == 0 or y.min() < 0 or y.max() >= n_classes:
        raise ModelFileError(f"{p}: inconsistent fused model arrays (row width {D}, hand means {fp.hand_mean_.shape}, "
                             f"min {fp.data_min_.shape}, range {fp.data_range_.shape}, weights {fp.weights_.shape} "
                             f"({keep} used), L {L.shape}, training set {Z.shape}, labels {y.shape}, target "
                             f"distances {td.shape}, {n_classes} classes)")
    clf = EnergyClassifier(k=m.k, mu=float(mu))
    lmnn = LMNN(k=m.k)
    lmnn.components_, lmnn.n_features_in_ = L, keep
    clf.lmnn_, clf.classes_, clf.n_features_in_ = lmnn, m.classes_, keep
    clf.train_z_, clf.train_y_, clf.train_target_d_ = Z, y, td
    fp.clf_, fp.classes_, fp.n_features_in_, fp.temperature_ = clf, m.classes_, D, float(temp)
    m.hand_weight_, m.hand_weight_selection_ = float(w), str(f.get("selection", ""))
    m.fused_parts = parts
    return fp


def _reject(p: Path, r: Any, m: BodySequenceRecognizer) -> None:
    """Restore the open-set threshold (absent in older files: no rejection) and what novelty it thresholds."""
    m.reject_novelty_ = "ratio"
    if r is None:
        m.reject_threshold_, m.reject_how_ = float("nan"), "not calibrated (a model file without 'reject')"
        return
    if not isinstance(r, dict) or not isinstance(r.get("how", ""), str):
        raise ModelFileError(f"{p}: 'reject' must be an object with 'threshold' and 'how', got {excerpt(r)}")
    t = r.get("threshold")
    if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not np.isfinite(t)):
        raise ModelFileError(f"{p}: reject threshold must be a finite number or null, got {excerpt(t)}")
    m.reject_threshold_ = float("nan") if t is None else float(t)
    m.reject_how_ = str(r.get("how", ""))
    kind = r.get("novelty", "ratio")
    if kind not in NOVELTY_KINDS:
        raise ModelFileError(f"{p}: reject novelty must be one of {', '.join(NOVELTY_KINDS)}, got {excerpt(kind)}")
    if kind == "two-model":
        if m.chosen_method_ not in TWO_MODEL_METHODS:
            raise ModelFileError(f"{p}: a two-model novelty needs a {' or '.join(TWO_MODEL_METHODS)} model, the file "
                                 f"holds {m.chosen_method_!r}")
        vals = {}
        for key in ("centre", "scale", "weights", "train_scales"):
            v = r.get(key)
            if not isinstance(v, list) or len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                             or not np.isfinite(x) for x in v):
                raise ModelFileError(f"{p}: reject {key} must list 2 finite numbers, got {excerpt(v)}")
            vals[key] = np.asarray(v, dtype=float)
        if np.any(vals["scale"] <= 0) or np.any(vals["weights"] < 0) or np.any(vals["train_scales"] <= 0):
            raise ModelFileError(f"{p}: reject scale and train_scales must be > 0 and weights >= 0, got "
                                 f"{excerpt(r.get('scale'))}, {excerpt(r.get('train_scales'))}, "
                                 f"{excerpt(r.get('weights'))}")
        if t is not None and not 0.0 <= t <= 1.0:
            raise ModelFileError(f"{p}: a two-model reject threshold is a novelty in [0, 1], got {excerpt(t)}")
        m.reject_novelty_ = "two-model"
        m.reject_centre_, m.reject_scale_, m.reject_weights_ = vals["centre"], vals["scale"], vals["weights"]
        m._train_scales = vals["train_scales"]


def _partner(p: Path, r: dict[str, Any], a: dict[str, np.ndarray], m: BodySequenceRecognizer) -> None:
    """Restore a two-model novelty's partner (the other compact method, its arrays under ``partner.``)."""
    q = r.get("partner")
    other = next(x for x in TWO_MODEL_METHODS if x != m.chosen_method_)
    if not isinstance(q, dict) or q.get("method") != other:
        raise ModelFileError(f"{p}: a two-model novelty of a {m.chosen_method_} model needs a {other} partner, got "
                             f"{excerpt(q)}")
    sub = {k[len("partner."):]: v for k, v in a.items() if k.startswith("partner.")}
    partner = BodySequenceRecognizer(other, joints=list(m.joints_), reject=False, second_opinion=False)
    partner.joints_, partner.classes_, partner.chosen_method_ = m.joints_, m.classes_, other
    partner.estimator_ = _compact_estimator(p, other, {**q, "classes": m.classes_.tolist()}, sub, m.joints_,
                                            len(m.classes_))
    ratio, margin = m._train_scales
    rp, rl = (m, partner) if m.chosen_method_ == TWO_MODEL_METHODS[0] else (partner, m)
    rp.estimator_.train_ratio_, rl.lda_train_margin_ = float(ratio), float(margin)
    m.partner_ = partner
    del m._train_scales


def _compact_estimator(p: Path, method: str, q: dict[str, Any], a: dict[str, np.ndarray], joints: tuple[str, ...],
                       n_classes: int) -> Any:
    """The estimator of a moving-pose-prototypes or temporal-lda model (parameters ``q``, arrays ``a``)."""
    if method == "moving-pose-prototypes":
        return _prototypes(p, q, a, joints, n_classes)
    est = TemporalFeatureClassifier.from_state(q["temporal"], a)
    if est.n_features_in_ != 3 * len(joints):
        raise ModelFileError(f"{p}: classifier reads {est.n_features_in_} features per frame, {len(joints)} joints "
                             f"give {3 * len(joints)}")
    if est.classifier != "lda" and method == "temporal-lda":
        raise ModelFileError(f"{p}: a temporal-lda model holds a {excerpt(est.classifier)} classifier")
    return est


def _auto(p: Path, auto: Any, m: BodySequenceRecognizer) -> None:
    """Restore what ``method="auto"`` recorded: the model stays a model of its chosen method."""
    if not isinstance(auto, dict):
        raise ModelFileError(f"{p}: 'auto' must be an object, got {type(auto).__name__}")
    cands, scores = auto["candidates"], auto["inner_scores"]
    if not isinstance(cands, list) or not cands or any(c not in BODY_METHODS for c in cands):
        raise ModelFileError(f"{p}: auto candidates {cands!r} are not body methods")
    if not isinstance(scores, dict) or any(c not in cands for c in scores) \
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v <= 100
                       for v in scores.values()):
        raise ModelFileError(f"{p}: auto inner scores {scores!r} must map candidates to accuracies 0-100")
    if m.chosen_method_ not in cands:
        raise ModelFileError(f"{p}: method {m.chosen_method_!r} is not one of the auto candidates {cands}")
    m.method, m.candidates = "auto", tuple(str(c) for c in cands)
    m.inner_scores_ = {str(c): float(v) for c, v in scores.items()}
    m.selection_ = str(auto["selection"])


#: Most joints a body model may name (Kinect v1: 20, v2: 25, MediaPipe Pose: 33).
MAX_MODEL_JOINTS = 100
_JOINT_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")


def _joint_names(p: Path, value: Any, key: str) -> None:
    """Raise :class:`ModelFileError` unless ``value`` lists at most :data:`MAX_MODEL_JOINTS` snake_case names."""
    if not isinstance(value, list) or not 0 < len(value) <= MAX_MODEL_JOINTS:
        raise ModelFileError(f"{p}: corrupt body model ({key!r} must list 1 to {MAX_MODEL_JOINTS} joint names, got "
                             f"{excerpt(value)})")
    bad = [v for v in value if not (isinstance(v, str) and _JOINT_NAME.match(v))]
    if bad:
        raise ModelFileError(f"{p}: corrupt body model ({key!r} holds {excerpt(bad[0])}, not a snake_case joint "
                             f"name)")


def load_body_model(path: str | os.PathLike[str]) -> tuple[BodySequenceRecognizer, dict[str, Any]]:
    """Read a body model; returns the recogniser and its metadata. Bad files raise :class:`ModelFileError`."""
    p = Path(path)
    lm = load_model(p, kind=BODY_MODEL_KIND, supported_versions=(BODY_MODEL_VERSION,))
    q, a = lm.params, lm.arrays
    try:
        method = str(q["method"])
        if method not in BODY_METHODS + HAND_METHODS:
            raise ModelFileError(f"{p}: unknown body method {method!r}")
        needs = q.get("needs_hands", False)
        if not isinstance(needs, bool) or needs != (method in HAND_METHODS):
            raise ModelFileError(f"{p}: needs_hands {excerpt(needs)} disagrees with method {method!r} (hands are "
                                 f"read by {', '.join(HAND_METHODS)} only)")
        _joint_names(p, q["joints"], "joints")
        _joint_names(p, q["descriptive_joints"], "descriptive_joints")
        m = BodySequenceRecognizer(method, joints=list(q["joints"]), descriptive_joints=list(q["descriptive_joints"]),
                                   reference_joint=str(q["reference_joint"]), k=int(q["k"]))
        m.joints_ = tuple(str(j) for j in q["joints"])
        m.classes_ = np.asarray(q["classes"], dtype=str)
        m.chosen_method_ = method
        if "auto" in q:
            _auto(p, q["auto"], m)
        C = len(m.classes_)
        _reject(p, q.get("reject"), m)
        if method == "moving-pose-prototypes":
            m.estimator_ = _prototypes(p, q, a, m.joints_, C)
            m.n_prototypes = m.estimator_.n_prototypes
        elif method == "moving-pose":
            m.estimator_ = _moving_pose(p, q, a, m.joints_, C)
            m.n_neighbors = m.estimator_.n_neighbors
        elif method in HAND_METHODS:
            m.estimator_ = _fused(p, q, a, m, C)
        elif method.startswith("temporal"):
            m.estimator_ = TemporalFeatureClassifier.from_state(q["temporal"], a)
            if m.estimator_.n_features_in_ != 3 * len(m.joints_):
                raise ModelFileError(f"{p}: classifier reads {m.estimator_.n_features_in_} features per frame, "
                                     f"{len(m.joints_)} joints give {3 * len(m.joints_)}")
        else:
            feat = FusedFeatures(joint_names=m.joints_, descriptive_joints=m.descriptive_joints,
                                 reference_joint=m.reference_joint)
            feat.data_min_ = _array(p, a, "feat.min", 1)
            feat.data_range_ = _array(p, a, "feat.range", 1)
            feat.n_features_in_ = 3 * len(m.joints_)
            d = 3 * len(m.descriptive_joints)
            L = _array(p, a, "lmnn.L", 2)
            Z = _array(p, a, "train.z", 2)
            y = _array(p, a, "train.y", 1, "i")
            if feat.data_min_.shape != (d,) or feat.data_range_.shape != (d,) or L.shape[1] != d \
                    or Z.shape[1] != L.shape[0] or len(y) != len(Z) or y.min() < 0 or y.max() >= C:
                raise ModelFileError(f"{p}: inconsistent key-frame model arrays (features {d}, L {L.shape}, "
                                     f"training set {Z.shape}, labels {y.shape})")
            lmnn = LMNN(k=m.k)
            lmnn.components_, lmnn.n_features_in_ = L, d
            if method == "keyframe-energy":
                clf = EnergyClassifier(k=m.k, mu=float(q["mu"]))
                clf.lmnn_, clf.classes_, clf.n_features_in_ = lmnn, m.classes_, d
                clf.train_z_, clf.train_y_ = Z, y
                clf.train_target_d_ = _array(p, a, "train.target_d", 2)
                if len(clf.train_target_d_) != len(Z):
                    raise ModelFileError(f"{p}: train.target_d has {len(clf.train_target_d_)} rows, not {len(Z)}")
                m.estimator_ = Pipeline([("features", feat), ("clf", clf)])
            else:
                knn = KNeighborsClassifier(n_neighbors=m.k).fit(Z, m.classes_[y])
                m.estimator_ = Pipeline([("features", feat), ("map", lmnn), ("clf", knn)])
        m.partner_ = None
        if m.reject_novelty_ == "two-model":
            _partner(p, q["reject"], a, m)
        scored = np.asarray(getattr(m.estimator_, "classes_", m.classes_), dtype=str)
        if m.partner_ is not None and not np.array_equal(np.asarray(m.partner_.estimator_.classes_, dtype=str),
                                                         m.classes_):
            raise ModelFileError(f"{p}: corrupt body model (its partner scores other classes than "
                                 f"{excerpt(m.classes_.tolist())})")
        if len(m.classes_) < 2 or not np.array_equal(scored, m.classes_):
            raise ModelFileError(f"{p}: corrupt body model (it names classes {excerpt(m.classes_.tolist())}, its "
                                 f"classifier scores {excerpt(scored.tolist())})")
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ModelFileError):
            raise
        raise ModelFileError(f"{p}: corrupt body model ({type(exc).__name__}: {exc})") from None
    meta = q.get("metadata") or {}
    if not isinstance(meta, dict):
        raise ModelFileError(f"{p}: corrupt body model ('metadata' must be an object, got {type(meta).__name__})")
    return m, dict(meta)
