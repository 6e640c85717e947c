"""The finger-state rules of Olikkal et al. (2024) §2.3.1 for the 24 static ASL letters and 9 numbers.

The rule table lives in ``gestures/data/asl_static_rules.csv`` (one row per gesture: thumb open/closed, each
finger open/half/closed, and two cues we add to the paper's states, both optional per rule: the hand's
orientation ``up``/``side``/``down`` from :func:`handsyn.hand.hand_pitch` -- the paper's CMC/wrist joint -- and
whether index and middle are ``together`` or ``apart`` from :func:`handsyn.hand.abduction_angles`). Gestures
whose rows are identical cannot be told apart by the rules (e.g. M N S T); :meth:`StaticRuleRecognizer.ambiguous_groups`
lists them. A frame is assigned the rule with the fewest mismatching cues; ties go to the earlier row.
"""
from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from importlib import resources

import numpy as np

from handsyn.hand.angles import abduction_angles, check_landmark_batch, hand_pitch, to_pixels
from handsyn.hand.finger_states import CLOSED, HALF_OPEN, OPEN, FingerStateThresholds, finger_states

__all__ = ["GestureRule", "StaticRuleRecognizer", "load_rules", "recognize_rules"]

_STATE = {"open": OPEN, "half": HALF_OPEN, "closed": CLOSED, "-": -1}
_ORIENT = {"up": 0, "side": 1, "down": 2, "-": -1}
_SPREAD = {"together": 0, "apart": 1, "-": -1}
UNKNOWN = "unknown"


@dataclass(frozen=True)
class GestureRule:
    """One row of the rule table: target cue values (-1 = don't care)."""

    gesture: str
    kind: str
    cues: tuple[int, ...]  # thumb, index, middle, ring, pinky, orientation, index_middle
    notes: str


def load_rules() -> list[GestureRule]:
    """The bundled rule table (33 gestures), read once per process."""
    return list(_bundled_rules())


@functools.lru_cache(maxsize=1)
def _bundled_rules() -> tuple[GestureRule, ...]:
    text = resources.files("handsyn.gestures").joinpath("data/asl_static_rules.csv").read_text(encoding="utf-8")
    rules = []
    for row in csv.DictReader(text.splitlines()):
        cues = tuple(_STATE[row[f]] for f in ("thumb", "index", "middle", "ring", "pinky"))
        cues += (_ORIENT[row["orientation"]], _SPREAD[row["index_middle"]])
        rules.append(GestureRule(row["gesture"], row["kind"], cues, row["notes"]))
    return tuple(rules)


class StaticRuleRecognizer:
    """Recognise static ASL gestures from finger states by the rule table.

    Parameters
    ----------
    thresholds : FingerStateThresholds, optional
        Finger-state thresholds.
    up_below_deg, down_above_deg : float
        Hand pitch (deg) below which the hand points ``up`` and above which it points ``down``.
    apart_above_deg : float
        Index-middle abduction (deg) above which the two fingers are ``apart``.
    max_mismatch : float
        Frames whose best rule mismatches more cues than this are ``"unknown"`` (a half-open vs open/closed
        mismatch counts 0.5).
    gestures : sequence of str, optional
        Restrict to these gestures (e.g. the letters only).
    """

    def __init__(self, thresholds: FingerStateThresholds | None = None, up_below_deg: float = 50.0,
                 down_above_deg: float = 130.0, apart_above_deg: float = 12.0, max_mismatch: float = 1.0,
                 gestures: list[str] | None = None) -> None:
        self.thresholds = thresholds or FingerStateThresholds()
        self.up_below_deg = up_below_deg
        self.down_above_deg = down_above_deg
        self.apart_above_deg = apart_above_deg
        self.max_mismatch = max_mismatch
        rules = load_rules()
        if gestures is not None:
            keep = set(gestures)
            rules = [r for r in rules if r.gesture in keep]
        self.rules = rules
        self._targets = np.array([r.cues for r in rules])

    @property
    def gestures(self) -> list[str]:
        """Gesture names in table order."""
        return [r.gesture for r in self.rules]

    def ambiguous_groups(self) -> list[list[str]]:
        """Groups of gestures with identical rules (indistinguishable by the rules)."""
        groups: dict[tuple[int, ...], list[str]] = {}
        for r in self.rules:
            groups.setdefault(r.cues, []).append(r.gesture)
        return [g for g in groups.values() if len(g) > 1]

    def cues(self, landmarks: np.ndarray, image_size: tuple[float, float] | None = None) -> np.ndarray:
        """Observed cues per frame.

        Parameters
        ----------
        landmarks : ndarray, shape (n, 21, 2|3) or (21, 2|3), or flat rows (n, 42|63)
            Isotropic landmarks, or image-normalised ones with ``image_size`` = (width, height) pixels.

        Returns
        -------
        ndarray of int, shape (n, 7)
            Thumb, index, middle, ring, pinky states, orientation (0 up, 1 side, 2 down), index-middle (0/1).
        """
        lm = check_landmark_batch(landmarks)
        if image_size is not None:
            lm = to_pixels(lm, *image_size)
        out = np.empty((len(lm), 7), dtype=int)
        out[:, :5] = finger_states(lm, self.thresholds)
        pitch = hand_pitch(lm)
        out[:, 5] = np.where(pitch < self.up_below_deg, 0, np.where(pitch > self.down_above_deg, 2, 1))
        out[:, 6] = abduction_angles(lm)[..., 1] > self.apart_above_deg
        return out

    def mismatch(self, cues: np.ndarray) -> np.ndarray:
        """Mismatch of each frame against each rule, shape (n, n_rules)."""
        obs = cues[:, None, :]
        tgt = self._targets[None, :, :]
        diff = (obs != tgt) & (tgt >= 0)
        # half-open is between open and closed: a one-step miss on a finger costs half
        half = diff & (np.abs(obs - tgt) == 1)
        half[..., 5:] = False
        half[..., 0] = False
        return diff.sum(-1) - 0.5 * half.sum(-1)

    def predict_with_score(self, landmarks: np.ndarray,
                           image_size: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Gesture per frame and a score in [0, 1] (1 = every cue matches).

        Frames with NaN landmarks are ``"unknown"`` with score 0.

        Returns
        -------
        gestures : ndarray of str, shape (n,)
        score : ndarray of float, shape (n,)
        """
        lm = check_landmark_batch(landmarks)
        finite = np.isfinite(lm).all(axis=(-2, -1))
        cues = self.cues(np.where(finite[:, None, None], lm, 0.0), image_size)
        mm = self.mismatch(cues)
        best = np.argmin(mm, axis=1)
        best_mm = mm[np.arange(len(mm)), best]
        score = 1.0 - best_mm / cues.shape[1]
        names = np.array([self.rules[b].gesture for b in best], dtype=object)
        names[~finite | (best_mm > self.max_mismatch)] = UNKNOWN
        score = np.where(finite, score, 0.0)
        return names.astype(str), score

    def predict(self, landmarks: np.ndarray, image_size: tuple[float, float] | None = None) -> np.ndarray:
        """Gesture per frame (``"unknown"`` when no rule fits), ndarray of str, shape (n,)."""
        return self.predict_with_score(landmarks, image_size)[0]


def recognize_rules(landmarks: np.ndarray, image_size: tuple[float, float] | None = None) -> np.ndarray:
    """Recognise static ASL gestures with the default rule recogniser; ndarray of str, shape (n,).

    Parameters
    ----------
    landmarks : ndarray, shape (n, 21, 2|3) or flat rows (n, 42|63)
        Isotropic landmarks, or image-normalised with ``image_size`` = (width, height).
    """
    return _default_recognizer().predict(landmarks, image_size)


@functools.lru_cache(maxsize=1)
def _default_recognizer() -> StaticRuleRecognizer:
    return StaticRuleRecognizer()
