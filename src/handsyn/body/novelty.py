"""Two-model novelty of a body gesture: how far two different views of the sequence disagree with the named class.

``auto``'s two candidates see a gesture differently: ``moving-pose-prototypes`` as a bag of frames (pose, velocity,
acceleration; no order), ``temporal-lda`` as one descriptor of the whole movement in time. An untaught gesture
that is a near relative of a taught one (MSRAction3D's draw x / draw tick / draw circle) can fool one view, less
often both. The model trains the other candidate beside the one it uses (its *partner*, ``partner_`` of
:class:`~handsyn.body.sequences.BodySequenceRecognizer`) and scores each sequence, at the class ``c`` the model
names, by two terms:

- prototypes: ``(d_c / min_{j != c} d_j - 1) / (1 - r)``, ``d`` the mean nearest-prototype distance per class and
  ``r`` the model's median best/second-best distance ratio on its own training sequences (``train_ratio_``): -1 at
  the model's typical confidence, 0 at a tie, above 0 where another class fits better;
- temporal-lda: ``(max_{j != c} z_j - z_c) / m``, ``z`` the LDA's log scores and ``m`` its median best-minus-second
  margin on its own training sequences (``lda_train_margin_``).

Dividing by the model's own training scale matters: the calibration models (trained on fewer subjects) and the
final one differ several-fold in raw LDA margins (UTKinect subjects 1-6, median training margin 344-850 in the
calibration folds against 150-500 in the models trained on all six), which is what left the old
best-over-second-best threshold lopsided (60.8 % named right / 92.4 % rejected) when ``auto`` picked temporal-lda.

Each term is then centred and scaled by its median and inter-quartile range (/ 1.349) over the calibration folds'
held-out *taught* sequences (:func:`robust_scaling`; :mod:`handsyn.body.rejection`: training subjects only, no
examples of what to reject), weighted by :data:`TWO_MODEL_WEIGHTS` and mapped into (0, 1) by the logistic
function (:func:`combine_terms`), so a threshold reads as the one-model novelties do (0.5: a typical taught
gesture scores around here; larger: less like any taught gesture).

Chosen on training subjects only (MSRAction3D odd subjects, UTKinect subjects 1-6;
``python benchmarks/bench_body_novelty.py``, docs/results/body/bench_body_novelty.json) by the balanced rate of the
calibration folds: the two-model score 76.1 % (MSRAction3D, named by the prototypes) and 76.3 % (UTKinect, named by
temporal-lda), 73.8 / 74.3 % with the other model naming, against 74.2 / 67.9 % (57.8 / 71.8 %) for the one-model
ratios; absolute distances (to the nearest prototypes of the named class, their 90th percentile over frames, the
full Mahalanobis distance to the class mean under the LDA's shrunk covariance) scored 53.5-61.9 %, per-class
thresholds no better. The temporal-lda weight is flat from 0.25 to 0.5 (75.0-75.2 % mean over the four): 0.35.
Dividing by the training scales ties on the calibration folds (it cannot show there: every calibration model has
the same number of subjects); it was kept for the drift measured on training data above, and the test split
confirms it (UTKinect named by temporal-lda 78.9 / 79.7 % named right / rejected with it, 70.0 / 84.8 % without).
"""
from __future__ import annotations

import numpy as np

__all__ = ["NOVELTY_KINDS", "TWO_MODEL_METHODS", "TWO_MODEL_WEIGHTS", "prototype_term", "lda_term",
           "lda_train_margin", "robust_scaling", "combine_terms"]

#: How a body model scores novelty: its own best-over-second-best ratio, or the two-model score of this module.
NOVELTY_KINDS: tuple[str, ...] = ("ratio", "two-model")
#: The two views (term order of :func:`combine_terms`): each is the other's partner.
TWO_MODEL_METHODS: tuple[str, str] = ("moving-pose-prototypes", "temporal-lda")
#: Weights of the (prototypes, temporal-lda) terms (module docstring: chosen on training subjects only).
TWO_MODEL_WEIGHTS: tuple[float, float] = (1.0, 0.35)


def _at_and_best_other(scores: np.ndarray, pred: np.ndarray, best: str) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(scores, dtype=float)
    rows = np.arange(len(s))
    at = s[rows, pred]
    other = s.copy()
    other[rows, pred] = np.inf if best == "min" else -np.inf
    return at, (other.min(1) if best == "min" else other.max(1))


def prototype_term(distances: np.ndarray, pred: np.ndarray, train_ratio: float) -> np.ndarray:
    """Prototype term (n,) of class distances (n, C) at the named classes ``pred`` (n,) (module docstring)."""
    at, other = _at_and_best_other(distances, pred, "min")
    return (at / np.maximum(other, 1e-12) - 1.0) / max(1.0 - float(train_ratio), 1e-6)


def lda_term(log_scores: np.ndarray, pred: np.ndarray, train_margin: float) -> np.ndarray:
    """Temporal-lda term (n,) of log scores (n, C) at the named classes ``pred`` (n,) (module docstring)."""
    at, other = _at_and_best_other(log_scores, pred, "max")
    return (other - at) / max(float(train_margin), 1e-9)


def lda_train_margin(log_scores: np.ndarray) -> float:
    """Median best-minus-second log score (resubstitution margin) of a model's training sequences (n, C)."""
    s = np.sort(np.asarray(log_scores, dtype=float), axis=1)
    return float(np.median(s[:, -1] - s[:, -2]))


def robust_scaling(terms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (K,) and scale (K,) of terms (n, K): median and inter-quartile range / 1.349 (the standard deviation
    where the IQR is 0; 1 where both are)."""
    t = np.asarray(terms, dtype=float)
    centre = np.median(t, axis=0)
    scale = (np.quantile(t, 0.75, axis=0) - np.quantile(t, 0.25, axis=0)) / 1.349
    scale = np.where(scale > 1e-12, scale, t.std(axis=0))
    return centre, np.where(scale > 1e-12, scale, 1.0)


def combine_terms(terms: np.ndarray, centre: np.ndarray, scale: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Novelty (n,) in (0, 1): the logistic function of the weighted sum of the scaled terms (n, K)."""
    x = (np.asarray(terms, dtype=float) - np.asarray(centre, dtype=float)) / np.asarray(scale, dtype=float)
    return 1.0 / (1.0 + np.exp(-np.clip(x @ np.asarray(weights, dtype=float), -700.0, 700.0)))
