"""The rule recogniser for one frame of the live loop: compiled cues and a table of every cue combination.

The cues take 7 values with 2·3⁴·3·2 = 972 combinations, so the best rule of each combination is tabulated once
(with :meth:`StaticRuleRecognizer.mismatch`, the reference) and a frame costs its cues plus one look-up. The NumPy
reference is :meth:`StaticRuleRecognizer.predict`; ``tests/test_kernels.py`` checks both agree on every frame of
the bundled video.
"""
from __future__ import annotations

import math

import numpy as np

from handsyn.gestures.static_rules import UNKNOWN, StaticRuleRecognizer
from handsyn.hand_topology import N_LANDMARKS
from handsyn.jit import jit_enabled, njit

__all__ = ["FrameRuleRecognizer", "common_proba_kernel", "nearest_class_distance2", "rule_cues_kernel"]

_DEG = 180.0 / math.pi
# extension-ratio landmark pairs (numerator, denominator) of handsyn.hand.finger_states, per digit
_RATIO_FROM = np.array([4, 9, 8, 5, 12, 9, 16, 13, 20, 17], dtype=np.int64)
_RATIO_TO = np.array([17, 0, 0, 0, 0, 0, 0, 0, 0, 0], dtype=np.int64)
_RADIX = np.array([3, 3, 3, 3, 3, 3, 2], dtype=np.int64)   # thumb takes 0 or 2 (coded 0/1 below)


@njit
def rule_cues_kernel(lm: np.ndarray, width: float, height: float, params: np.ndarray, rfrom: np.ndarray,
                     rto: np.ndarray, out: np.ndarray) -> int:
    """:meth:`StaticRuleRecognizer.cues` of one frame into ``out``; returns the row of the combination table, or
    -1 (``out`` untouched) when a landmark is NaN or inf (the caller then asks the reference).

    lm (21, 3) image-normalised landmarks; params = (finger_open, finger_closed, thumb_open, up_below_deg,
    down_above_deg, apart_above_deg); out (7,) int64.
    """
    for i in range(N_LANDMARKS):
        for c in range(3):
            if not math.isfinite(lm[i, c]):
                return -1
    p = np.empty((N_LANDMARKS, 3))
    for i in range(N_LANDMARKS):
        p[i, 0] = lm[i, 0] * width
        p[i, 1] = lm[i, 1] * height
        p[i, 2] = lm[i, 2] * width
    for f in range(5):
        a, b = rfrom[2 * f], rto[2 * f]
        c, d = rfrom[2 * f + 1], rto[2 * f + 1]
        x0, y0 = p[a, 0] - p[b, 0], p[a, 1] - p[b, 1]
        x1, y1 = p[c, 0] - p[d, 0], p[c, 1] - p[d, 1]
        r = math.sqrt(x0 * x0 + y0 * y0) / math.sqrt(x1 * x1 + y1 * y1)
        if f == 0:
            out[0] = 2 if r >= params[2] else 0
        else:
            out[f] = 2 if r >= params[0] else (0 if r < params[1] else 1)
    dx, dy = p[9, 0] - p[0, 0], p[9, 1] - p[0, 1]
    pitch = math.atan2(abs(dx * -1.0 - dy * 0.0), dx * 0.0 + dy * -1.0) * _DEG
    out[5] = 0 if pitch < params[3] else (2 if pitch > params[4] else 1)
    u0, u1, u2 = p[5, 0] - p[0, 0], p[5, 1] - p[0, 1], p[5, 2] - p[0, 2]
    w0, w1, w2 = p[17, 0] - p[0, 0], p[17, 1] - p[0, 1], p[17, 2] - p[0, 2]
    n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / nn, n1 / nn, n2 / nn
    # index (5->6) and middle (9->10) proximal phalanges projected onto the palm plane
    a0, a1, a2 = p[6, 0] - p[5, 0], p[6, 1] - p[5, 1], p[6, 2] - p[5, 2]
    s = a0 * n0 + a1 * n1 + a2 * n2
    a0, a1, a2 = a0 - s * n0, a1 - s * n1, a2 - s * n2
    b0, b1, b2 = p[10, 0] - p[9, 0], p[10, 1] - p[9, 1], p[10, 2] - p[9, 2]
    s = b0 * n0 + b1 * n1 + b2 * n2
    b0, b1, b2 = b0 - s * n0, b1 - s * n1, b2 - s * n2
    dot = a0 * b0 + a1 * b1 + a2 * b2
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    abd = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), dot) * _DEG
    out[6] = 1 if abd > params[5] else 0
    code = 0
    for k in range(7):   # mixed radix (3, 3, 3, 3, 3, 3, 2); the thumb's 0/2 counts as 0/1
        code = code * (2 if k == 6 else 3) + (out[k] // 2 if k == 0 else out[k])
    return code


_TIPS = np.array([4, 8, 12, 16, 20], dtype=np.int64)
_BASES = np.array([2, 5, 9, 13, 17], dtype=np.int64)
_MCPS = np.array([5, 9, 13, 17], dtype=np.int64)
_DIRECTIONS = np.array([0, 9, 2, 4, 5, 8, 9, 12, 13, 16, 17, 20, 3, 4, 6, 8], dtype=np.int64)


@njit
def common_proba_kernel(lm: np.ndarray, width: float, height: float, mean: np.ndarray, scale: np.ndarray,
                        w1: np.ndarray, b1: np.ndarray, w2: np.ndarray, b2: np.ndarray, fist: int, none: int,
                        finger_open: float, out: np.ndarray, z: np.ndarray) -> int:
    """The ``common`` model's class probabilities of one hand into ``out`` (n_classes,); returns the best class, or
    -1 (``out`` untouched) when a landmark is NaN or inf (the caller then asks the reference). ``z`` (34,) receives
    the standardised features (what :func:`nearest_class_distance2` reads for the open-set check).

    The reference is :meth:`CommonGestureClassifier.predict_proba` with the image size: the 34
    :func:`~handsyn.gestures.common_gesture_model.common_features` of the hand in pixels, the scaler (``mean``,
    ``scale`` (34,)), the MLP's ReLU layer (``w1`` (34, h), ``b1`` (h,)) and softmax layer (``w2`` (h, k), ``b2`` (k,)),
    then :func:`~handsyn.gestures.common_gesture_model.finger_check` (``fist``, ``none``: class indices, -1 when
    absent).
    lm (21, 3) image-normalised landmarks, width/height in pixels.
    """
    for i in range(N_LANDMARKS):
        for c in range(2):
            if not math.isfinite(lm[i, c]):
                return -1
    x = np.empty(N_LANDMARKS)
    y = np.empty(N_LANDMARKS)
    for i in range(N_LANDMARKS):
        x[i] = (lm[i, 0] - lm[0, 0]) * width
        y[i] = (lm[i, 1] - lm[0, 1]) * height
    palm = math.sqrt(x[9] * x[9] + y[9] * y[9])
    if not palm > 0:
        palm = 1.0
    cx = (x[0] + x[5] + x[9] + x[13] + x[17]) / 5.0
    cy = (y[0] + y[5] + y[9] + y[13] + y[17]) / 5.0
    f = np.empty(34)
    for k in range(5):
        t, b = _TIPS[k], _BASES[k]
        f[k] = math.sqrt(x[t] * x[t] + y[t] * y[t]) / palm
        f[5 + k] = math.sqrt(x[b] * x[b] + y[b] * y[b]) / palm
        f[10 + k] = math.sqrt((x[t] - cx) ** 2 + (y[t] - cy) ** 2) / palm
    for k, j in enumerate((5, 17, 8)):
        f[15 + k] = math.sqrt((x[4] - x[j]) ** 2 + (y[4] - y[j]) ** 2) / palm
    for k in range(8):
        a, b = _DIRECTIONS[2 * k], _DIRECTIONS[2 * k + 1]
        vx, vy = x[b] - x[a], y[b] - y[a]
        n = math.sqrt(vx * vx + vy * vy)
        if not n > 0:
            n = 1.0
        f[18 + 2 * k] = vx / n
        f[19 + 2 * k] = vy / n
    for k in range(34):
        f[k] = (f[k] - mean[k]) / scale[k]
        z[k] = f[k]
    nh, nc = w1.shape[1], w2.shape[1]
    h = np.empty(nh)
    for j in range(nh):
        acc = b1[j]
        for k in range(34):
            acc += f[k] * w1[k, j]
        h[j] = acc if acc > 0 else 0.0
    top = -np.inf
    for c in range(nc):
        acc = b2[c]
        for j in range(nh):
            acc += h[j] * w2[j, c]
        out[c] = acc
        if acc > top:
            top = acc
    total = 0.0
    for c in range(nc):
        out[c] = math.exp(out[c] - top)
        total += out[c]
    for c in range(nc):
        out[c] /= total
    if fist >= 0:
        open4 = True
        for m in _MCPS:
            tip = m + 3
            r = math.sqrt(x[tip] * x[tip] + y[tip] * y[tip]) / math.sqrt(x[m] * x[m] + y[m] * y[m])
            if not r >= finger_open:
                open4 = False
        if open4:
            out[fist] = 0.0
            total = 0.0
            for c in range(nc):
                total += out[c]
            if not total > 0:       # the fist had it all: none (every class when the model has no none)
                for c in range(nc):
                    out[c] = 1.0 if (c == none or none < 0) else 0.0
                total = 1.0 if none >= 0 else float(nc)
            for c in range(nc):
                out[c] /= total
    best = 0
    for c in range(1, nc):
        if out[c] > out[best]:
            best = c
    return best


@njit
def nearest_class_distance2(z: np.ndarray, means: np.ndarray, chol: np.ndarray) -> float:
    """The smallest squared Mahalanobis distance of standardised features ``z`` (d,) to the class means ``means``
    (K, d) with precisions ``P_k = L_k L_k^T`` (``chol`` (K, d, d), lower triangular): ``min_k |L_k^T (z - mu_k)|^2``.

    The reference is :meth:`CommonGestureClassifier.refused`'s distance (``gestures/static_openset.py``).
    """
    K, d = means.shape
    best = np.inf
    r = np.empty(d)
    for k in range(K):
        total = 0.0
        for i in range(d):
            acc = 0.0
            for j in range(i, d):          # L is lower triangular: L[j, i] = 0 for j < i
                acc += chol[k, j, i] * (z[j] - means[k, j])
            r[i] = acc
            total += acc * acc
            if total >= best:
                break
        if total < best:
            best = total
    return best


def _cue_code(cues: np.ndarray) -> np.ndarray:
    """Row index of cue vectors (..., 7) in the combination table."""
    c = np.asarray(cues, dtype=np.int64).copy()
    c[..., 0] //= 2
    code = np.zeros(c.shape[:-1], dtype=np.int64)
    for k in range(7):
        code = code * _RADIX[k] + c[..., k]
    return code


class FrameRuleRecognizer:
    """:class:`StaticRuleRecognizer` for one frame at a time, compiled.

    Parameters
    ----------
    recognizer : StaticRuleRecognizer, optional
        The rules and thresholds (default: the default recogniser).
    jit : bool, optional
        False: every frame goes through the NumPy reference :meth:`StaticRuleRecognizer.predict`.
    """

    def __init__(self, recognizer: StaticRuleRecognizer | None = None, jit: bool | None = None) -> None:
        self.recognizer = recognizer or StaticRuleRecognizer()
        self.jit = jit_enabled(jit)
        r, th = self.recognizer, self.recognizer.thresholds
        self._params = np.array([th.finger_open, th.finger_closed, th.thumb_open, r.up_below_deg,
                                 r.down_above_deg, r.apart_above_deg], dtype=float)
        grids = np.meshgrid(*[np.arange(n) for n in _RADIX], indexing="ij")
        combos = np.stack([g.ravel() for g in grids], axis=-1)
        combos[:, 0] *= 2                                          # thumb states are CLOSED 0 / OPEN 2
        assert np.array_equal(_cue_code(combos), np.arange(len(combos)))
        mm = r.mismatch(combos)
        best = np.argmin(mm, axis=1)
        ok = mm[np.arange(len(mm)), best] <= r.max_mismatch
        names = np.array([ru.gesture for ru in r.rules] + [UNKNOWN], dtype=object)
        self._table = [str(v) for v in names[np.where(ok, best, len(r.rules))]]      # 972 gestures, one per cue combination
        self._scores = [float(v) for v in 1.0 - mm[np.arange(len(mm)), best] / combos.shape[1]]
        self._cues = np.empty(7, dtype=np.int64)
        if self.jit:
            warm = np.full((N_LANDMARKS, 3), 0.5) + np.arange(3 * N_LANDMARKS).reshape(N_LANDMARKS, 3) * 1e-3
            self.predict_one(warm, (640, 480))

    def predict_one(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None) -> str:
        """Gesture of one frame: ``image_landmarks`` (21, 3) normalised with ``image_size`` (width, height) pixels,
        or isotropic without it (as :meth:`StaticRuleRecognizer.predict`)."""
        return self.predict_one_scored(image_landmarks, image_size)[0]

    def predict_one_scored(self, image_landmarks: np.ndarray, image_size: tuple[float, float] | None = None
                           ) -> tuple[str, float]:
        """Gesture of one frame and its score, the fraction of cues the best rule matches (as
        :meth:`StaticRuleRecognizer.predict_with_score`)."""
        if not self.jit:
            names, score = self.recognizer.predict_with_score(np.asarray(image_landmarks, dtype=float)[None],
                                                              image_size)
            return str(names[0]), float(score[0])
        lm = np.ascontiguousarray(image_landmarks, dtype=float)
        code = -1
        if lm.shape == (N_LANDMARKS, 3):
            if image_size is None:
                code = rule_cues_kernel(lm, 1.0, 1.0, self._params, _RATIO_FROM, _RATIO_TO, self._cues)
            else:
                code = rule_cues_kernel(lm, float(image_size[0]), float(image_size[1]), self._params, _RATIO_FROM,
                                        _RATIO_TO, self._cues)
        if code < 0:     # a wrong shape or a NaN/inf landmark: the reference's answer (or its error)
            names, score = self.recognizer.predict_with_score(lm[None] if lm.ndim == 2 else lm, image_size)
            return str(names[0]), float(score[0])
        return self._table[code], self._scores[code]
