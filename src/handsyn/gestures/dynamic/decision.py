"""The comparator of the thesis (Ch. 4.4, step 7): accept the best gesture only when its certainty beats the
runner-up's by more than a margin (10 %), otherwise answer "garbage"."""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from handsyn.errors import InputError, excerpt

__all__ = ["GARBAGE", "DEFAULT_MARGIN", "apply_margin", "certainty_from_loglik", "check_margin",
           "MarginRuleMixin"]

GARBAGE = "garbage"
DEFAULT_MARGIN = 0.10


def check_margin(margin: object, name: str = "margin") -> float:
    """The garbage margin as a float in [0, 1], the one rule for training, prediction and model files.

    Certainties sum to 1, so the gap between the two best lies in [0, 1]: 0 never rejects, 1 rejects every
    sequence, and anything outside (or NaN) has no meaning.

    Raises
    ------
    InputError
        ``margin`` is not a real number in [0, 1] (``name`` says where it came from, e.g. ``--margin``).
    """
    if isinstance(margin, (bool, np.bool_)) or not isinstance(margin, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number in [0, 1] (0 never rejects), got {excerpt(margin)}")
    try:
        m = float(margin)
    except OverflowError:
        m = math.inf
    if not 0.0 <= m <= 1.0:   # also NaN
        raise InputError(f"{name} must be in [0, 1] (the gap between the two best certainties; 0 never "
                         f"rejects, 0.10 in the thesis), got {excerpt(margin)}")
    return m


def certainty_from_loglik(loglik: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
    """Certainty levels (rows summing to 1) from per-model log-likelihoods (n, M).

    With ``lengths`` (n,) the log-likelihoods are divided by the sequence length first (per-symbol geometric
    mean), which keeps certainties of long sequences from saturating at 0/1; without, it is the Bayes posterior
    under a uniform gesture prior.
    """
    ll = np.asarray(loglik, dtype=float)
    if lengths is not None:
        ll = ll / np.maximum(np.asarray(lengths, dtype=float), 1.0)[:, None]
    ll = np.where(np.isfinite(ll), ll, -1e300)
    z = ll - ll.max(axis=1, keepdims=True)
    p = np.exp(z)
    return p / p.sum(axis=1, keepdims=True)


def apply_margin(certainty: np.ndarray, classes: np.ndarray, margin: float = DEFAULT_MARGIN
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Labels with the garbage rule.

    Parameters
    ----------
    certainty : ndarray (n, M)
        Certainty of each gesture, rows summing to 1.
    classes : ndarray (M,)
        Gesture label of each column.
    margin : float
        Minimum gap between the two largest certainties (0.10 in the thesis); 0 never rejects.

    Returns
    -------
    labels : ndarray of str (n,)
        Best gesture, or :data:`GARBAGE`.
    score : ndarray (n,)
        Certainty of the best gesture.
    gap : ndarray (n,)
        Best minus runner-up certainty.
    """
    margin = check_margin(margin)
    c = np.asarray(certainty, dtype=float)
    order = np.argsort(-c, axis=1)
    best = c[np.arange(len(c)), order[:, 0]]
    second = c[np.arange(len(c)), order[:, 1]] if c.shape[1] > 1 else np.zeros(len(c))
    gap = best - second
    labels = np.asarray(classes).astype(str)[order[:, 0]].astype(object)
    if margin > 0:
        labels[gap <= margin] = GARBAGE
    return labels.astype(str), best, gap


class MarginRuleMixin:
    """``predict`` and ``predict_with_garbage`` for a classifier with ``predict_proba``, ``classes_``, ``margin``."""

    def predict(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Most probable gesture per sequence (no garbage), shape (n,)."""
        proba = self.predict_proba(X)  # raises NotFittedError before fit
        return self.classes_[proba.argmax(1)]

    def predict_with_garbage(self, X: Sequence[np.ndarray], margin: float | None = None
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Labels with the margin rule, best certainty and gap; see :func:`apply_margin`."""
        return apply_margin(self.predict_proba(X), self.classes_, self.margin if margin is None else margin)
