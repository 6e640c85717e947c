"""Body gestures from a live skeleton stream, and the recognised-gesture record robot reactions consume.

:class:`BodyStreamRecognizer` keeps the last ``window`` valid frames of a stream (one (J, 3) skeleton per call,
metres) and, every ``hop`` frames, classifies the window with a fitted
:class:`~handsyn.body.sequences.BodySequenceRecognizer`. A bad frame (wrong shape, NaN or inf in a joint
the model reads) is skipped and counted, never raised: a live loop must not die on one frame. For a moving-pose
model the votes of frames far enough from both ends of the window (whose descriptors no longer change as it
slides) are kept, so a decision searches neighbours only for the frames near the window's ends and the new ones;
the scores are those of ``predict_proba`` on the window; the compact ``moving-pose-prototypes`` model keeps each
interior frame's class distances the same way. The stream's joints may be of any layout of
:mod:`handsyn.body.joint_names` (aliases resolved, reference joints derived, per frame).

Open-set rejection: a decision whose window's novelty exceeds the threshold (the model's calibrated
``reject_threshold_`` unless ``reject_threshold`` is given) is labelled :data:`~handsyn.body.rejection.REJECT_LABEL`
-- none of the taught gestures -- and its ``novelty`` is recorded. A model with the two-model novelty
(:mod:`handsyn.body.novelty`) scores each window by both of its views: the prototypes' frame distances cached as
above, the temporal-lda descriptor of the window computed whole.

:class:`DecisionGate` turns those decisions into acted-on gestures or *idle*: a decision passes only when it
scores at least ``min_score`` and the last ``hold`` decisions agree on its label, so a window straddling two
actions (or the pause between them) does not set off a reaction.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from handsyn.body.joint_names import canonical_layout, require_joints
from handsyn.errors import InputError
from handsyn.body.moving_pose import MovingPoseClassifier
from handsyn.body.prototypes import PosePrototypeClassifier
from handsyn.body.rejection import REJECT_LABEL
from handsyn.body.sequences import BodySequenceRecognizer, hands_required_message
from handsyn.gestures.dynamic.temporal import resample_sequence

__all__ = ["RecognisedGesture", "BodyStreamRecognizer", "StreamCounters", "DecisionGate"]


@dataclass(frozen=True)
class RecognisedGesture:
    """One recognised body gesture (the input of robot reactions).

    Attributes
    ----------
    label : str
        The gesture, e.g. ``"high_arm_wave"``.
    score : float
        Its score in [0, 1] (the model's probability, or softmax of negative energies for the energy classifier).
    time : float
        Stream time of the last frame it was recognised from, seconds.
    source : str
        Where the frames came from (file, camera, ``"kinect"``, ...).
    scores : dict of str to float
        Score of every class the model knows.
    n_frames : int
        Valid frames the decision used.
    novelty : float
        How unlike every taught gesture the window was (:meth:`BodySequenceRecognizer.novelty
        <handsyn.body.sequences.BodySequenceRecognizer.novelty>`); NaN when not measured.
    """

    label: str
    score: float
    time: float
    source: str
    scores: dict[str, float] = field(default_factory=dict)
    n_frames: int = 0
    novelty: float = float("nan")

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form (``novelty`` None when not measured)."""
        return {"label": self.label, "score": self.score, "time": self.time, "source": self.source,
                "scores": dict(self.scores), "n_frames": self.n_frames,
                "novelty": None if np.isnan(self.novelty) else self.novelty}


@dataclass
class StreamCounters:
    """Frames seen, skipped as bad, and decisions made."""

    frames: int = 0
    bad_frames: int = 0
    decisions: int = 0


class BodyStreamRecognizer:
    """Sliding-window recognition of body gestures on a live skeleton stream.

    Parameters
    ----------
    model : BodySequenceRecognizer
        Fitted.
    joint_names : sequence of str (J,)
        Joint names of the stream's frames.
    window : int
        Frames per decision (about one gesture; MSRAction3D gestures are 30-60 frames at 15 Hz).
    hop : int
        Frames between decisions.
    source : str
        Put into each :class:`RecognisedGesture`.
    reject_threshold : float, optional
        Novelty above which a decision is :data:`~handsyn.body.rejection.REJECT_LABEL` (default: the model's
        ``reject_threshold_``; NaN or inf: never reject).
    with_hands : bool
        The stream brings each frame's hands (``push(..., hands=)``). A model that reads hands
        (``needs_hands_``) on a stream without them is refused here, at once, with one clear error.
    """

    def __init__(self, model: BodySequenceRecognizer, joint_names: Sequence[str], window: int = 40, hop: int = 10,
                 source: str = "stream", reject_threshold: float | None = None, with_hands: bool = False):
        if model.needs_hands_ and not with_hands:
            raise InputError(hands_required_message(f"the {source} stream"))
        if window < model.min_frames or hop < 1:
            raise InputError(f"window must hold at least {model.min_frames} frames and hop at least 1, "
                             f"got {window} and {hop}")
        self.model = model
        self.joint_names = tuple(joint_names)
        self._layout = canonical_layout(self.joint_names)
        self._names = self._layout.names
        self._idx = require_joints(self._layout, model.joints_, "this body model")
        # the stream joints the model's joints come from: a frame is bad when one of these is not finite
        self._src = np.unique(np.concatenate([self._layout.sources[i] for i in self._idx]))
        t = getattr(model, "reject_threshold_", float("nan")) if reject_threshold is None else reject_threshold
        if not isinstance(t, (int, float)) or isinstance(t, bool) or (np.isfinite(t) and t < 0):
            raise InputError(f"reject threshold must be a number >= 0 (or NaN / inf: never reject), got {t!r}")
        self.reject_threshold = float(t)
        self.window = int(window)
        self.hop = int(hop)
        self.source = source
        self.counters = StreamCounters()
        self._buf: deque[np.ndarray] = deque(maxlen=self.window)
        self._hands: deque[np.ndarray] | None = deque(maxlen=self.window) if model.needs_hands_ else None
        self._since = 0
        self._count = 0                           # valid frames seen: absolute index of the next one
        self._votes: dict[int, np.ndarray] = {}   # absolute frame index -> its (window-free) votes or distances
        est = getattr(model, "estimator_", None)
        self._two = getattr(model, "reject_novelty_", "ratio") == "two-model"
        self._views = model._two_views() if self._two else None   # (prototypes model, temporal-lda model)
        if self._views is not None:
            est = self._views[0].estimator_   # the prototypes' per-frame distances are cached, as the model's own
            lda = self._views[1]
            # the temporal-lda view's joints, then the hip and shoulder centres, among the window's joints
            self._lda_idx = require_joints(self._layout, [*lda.joints_, "hip_center", "shoulder_center"],
                                           "this body model")
            # the scalars of handsyn.body.novelty for one window at a time (the same formulas, no array calls)
            self._scales = (max(1.0 - float(est.train_ratio_), 1e-6), max(float(lda.lda_train_margin_), 1e-9))
            self._combine = tuple(zip(*(np.asarray(v, dtype=float).tolist() for v in
                                        (model.reject_centre_, model.reject_scale_, model.reject_weights_))))
        self._mp = est if isinstance(est, MovingPoseClassifier) and not isinstance(est, PosePrototypeClassifier) \
            else None
        self._pp = est if isinstance(est, PosePrototypeClassifier) else None
        self._lda_maps: tuple | None = None
        self._classes = [str(c) for c in model.classes_]

    def push(self, frame: np.ndarray, t: float, hands: np.ndarray | None = None) -> RecognisedGesture | None:
        """Add one skeleton frame (J, 3) taken at time ``t`` (s), with its hands (2, 21, 3) (left, right; NaN:
        not seen) for a model that reads them; returns a decision every ``hop`` valid frames. A frame without
        its hands (None or of another shape) is bad for such a model."""
        self.counters.frames += 1
        if self._hands is not None:
            h = None if hands is None else np.asarray(hands, dtype=float)
            if h is None or h.shape != (2, 21, 3):
                self.counters.bad_frames += 1
                return None
        try:
            f = np.asarray(frame, dtype=float)
        except (TypeError, ValueError):
            self.counters.bad_frames += 1
            return None
        if f.shape != (len(self.joint_names), 3) or not np.isfinite(f[self._src]).all():
            self.counters.bad_frames += 1
            return None
        self._buf.append(self._layout.apply(f))
        if self._hands is not None:
            self._hands.append(h)
        self._count += 1
        self._since += 1
        if len(self._buf) < self.window or self._since < self.hop:
            return None
        self._since = 0
        seq = np.stack(self._buf)
        if self._two:
            rp, rl = self._views
            dist = self._window_rows(seq, self._pp.frame_distances).mean(0)[None]
            z = self._lda_scores(seq)
            if rp is self.model:
                p, pred = self._pp.scores_from_distances(dist)[0], dist.argmin(1)
            else:
                e = np.exp(z - z.max(1, keepdims=True))
                p, pred = (e / e.sum(1, keepdims=True))[0], z.argmax(1)
            novelty = self._two_model_novelty(dist[0], z[0], int(pred[0]))
        elif self._pp is not None:
            dist = self._window_rows(seq, self._pp.frame_distances).mean(0)
            p, novelty = self._pp.scores_from_distances(dist[None])[0], float(self._pp.novelty_from_distances(dist))
        elif self._mp is not None:
            total = self._window_rows(seq, self._mp.descriptor_votes).sum(0)
            p = total / total.sum()
            top = np.sort(np.log(np.clip(p, 1e-300, None)))   # as BodySequenceRecognizer.novelty
            novelty = float(np.exp(top[-2] - top[-1])) if len(top) > 1 else 0.0
        else:
            hs = None if self._hands is None else [np.stack(self._hands)]
            p = self.model.predict_proba([seq], self._names, hands=hs)[0]
            novelty = float(self.model.novelty([seq], self._names, hands=hs)[0])
        best = int(np.argmax(p))
        self.counters.decisions += 1
        label = self._classes[best]
        if np.isfinite(self.reject_threshold) and novelty > self.reject_threshold:
            label = REJECT_LABEL
        return RecognisedGesture(label, float(p[best]), float(t), self.source,
                                 dict(zip(self._classes, np.asarray(p, dtype=float).tolist())), len(seq), novelty)

    def _two_model_novelty(self, dist: np.ndarray, z: np.ndarray, c: int) -> float:
        """:func:`~handsyn.body.novelty.combine_terms` of the two terms of one window (class distances (C,), log
        scores (C,), the class named), in Python floats."""
        d, zs = dist.tolist(), z.tolist()
        other_d = min(v for j, v in enumerate(d) if j != c)
        other_z = max(v for j, v in enumerate(zs) if j != c)
        terms = ((d[c] / max(other_d, 1e-12) - 1.0) / self._scales[0], (other_z - zs[c]) / self._scales[1])
        x = sum(w * (t - centre) / scale for t, (centre, scale, w) in zip(terms, self._combine))
        return 1.0 / (1.0 + math.exp(-min(max(x, -700.0), 700.0)))

    def _lda_scores(self, seq: np.ndarray) -> np.ndarray:
        """The temporal-lda view's log scores (1, C) of the window (W, J, 3): what its ``_log_scores`` gives on
        :func:`~handsyn.body.sequences.normalised_body_frames` of the window, without the per-call joint look-ups and
        input checks (every buffered frame is finite in these joints), and the linear parts of
        :func:`~handsyn.gestures.dynamic.temporal.temporal_descriptor` (resampling, key frames, mean, velocity
        pyramid) as two matrix products (:func:`_descriptor_maps`)."""
        est = self._views[1].estimator_
        s = seq[:, self._lda_idx]
        root, neck = s[:, -2:-1], s[:, -1]
        torso = float(np.median(np.linalg.norm(neck - root[:, 0], axis=1)))
        if not torso > 1e-6:   # a degenerate window (no torso): this view has no opinion, a live loop goes on
            return np.zeros((1, len(self._classes)))
        x = ((s[:, :-2] - root) / torso).reshape(len(s), -1)
        key = (len(x), est.n_resample, est.n_keyframes)
        if self._lda_maps is None or self._lda_maps[0] != key:
            self._lda_maps = (key, *_descriptor_maps(*key))
        _, R, A = self._lda_maps
        r, lin = R @ x, A @ x
        k = est.n_keyframes
        v = np.diff(r, axis=0) * est.n_resample
        parts = [lin[:k].ravel(), lin[k], r.std(0), r.min(0), r.max(0), lin[k + 1:].ravel(), np.abs(v).mean(0)]
        d = np.concatenate(parts + ([np.log([float(len(x))])] if est.duration else []))
        z = ((d - est.scale_mean_) / est.scale_scale_) @ est.coef_.T + est.intercept_
        return (np.hstack([np.zeros(1), z]) if z.shape[0] == 1 else z)[None]

    def _window_rows(self, seq: np.ndarray, per_frame) -> np.ndarray:
        """Per-frame rows (W, C) of the window ``seq`` (W, J, 3): ``per_frame(descriptors)`` (votes or class
        distances), reusing the rows of its interior frames."""
        mp = self._pp if self._pp is not None else self._mp
        c, W = mp.context, len(seq)
        first = self._count - W                      # absolute index of the window's first frame
        inner = range(c, W - c)                      # descriptors independent of where the window ends
        todo = [i for i in range(W) if i not in inner or first + i not in self._votes]
        votes = np.zeros((W, len(mp.classes_)))
        if todo:
            votes[todo] = per_frame(self._descriptors(mp, seq[:, self._idx], todo))
        for i in inner:
            a = first + i
            if a in self._votes:
                votes[i] = self._votes[a]
            else:
                self._votes[a] = votes[i].copy()
        for a in [a for a in self._votes if a < first + c]:
            del self._votes[a]
        return votes

    @staticmethod
    def _descriptors(mp: MovingPoseClassifier, seq: np.ndarray, todo: list[int]) -> np.ndarray:
        """Descriptors of the frames ``todo`` (sorted) of the window ``seq``, computed from only the frames they
        depend on: a descriptor reads +-``context`` frames, so the head and the tail of the window are described
        separately (the same values as describing the whole window)."""
        c, W = mp.context, len(seq)
        if len(todo) > 4 * c + 2:                    # the first decision: every frame
            return mp.frame_descriptors(seq)[todo]
        head = [i for i in todo if i < c]
        tail = [i for i in todo if i >= c]
        parts = []
        if head:
            parts.append(mp.frame_descriptors(seq[:min(W, head[-1] + c + 1)])[head])
        if tail:
            a = max(0, tail[0] - c)
            if a < (head[-1] + 1 if head else 0) + c:   # the two segments would overlap: describe them together
                return mp.frame_descriptors(seq)[todo]
            parts.append(mp.frame_descriptors(seq[a:])[[i - a for i in tail]])
        return np.vstack(parts)

    def reset(self) -> None:
        """Forget the buffered frames (e.g. after the person left the view)."""
        self._buf.clear()
        self._since = 0
        self._votes.clear()


def _descriptor_maps(T: int, n_resample: int, n_keyframes: int) -> tuple[np.ndarray, np.ndarray]:
    """The linear maps of :func:`~handsyn.gestures.dynamic.temporal.temporal_descriptor` for T-frame input.

    Returns ``R`` (n_resample, T), the linear resampling (``R @ x`` equals ``resample_sequence(x, n_resample)``),
    and ``A`` (n_keyframes + 1 + 7, T): the key frames, the mean and the velocity pyramid's 1 + 2 + 4 segment
    means, each a weighting of the input frames.
    """
    R = resample_sequence(np.eye(T), n_resample)
    key = R[np.linspace(0, n_resample - 1, n_keyframes).round().astype(int)]
    V = np.diff(R, axis=0) * n_resample
    pyramid = [seg.mean(0) for parts in (1, 2, 4) for seg in np.array_split(V, parts)]
    return R, np.vstack([key, R.mean(0)[None], np.stack(pyramid)])


class DecisionGate:
    """Idle unless the last ``hold`` decisions agree on one label, each scoring at least ``min_score``.

    Parameters
    ----------
    min_score : float in [0, 1]
        A decision scoring less is idle (and breaks the run of agreeing decisions).
    hold : int
        Consecutive agreeing, confident decisions needed before they pass (1: every confident decision passes).

    ``update(g)`` takes each decision of a :class:`BodyStreamRecognizer` (only frames that made one) and returns
    it when it passes, else None (idle). Every agreeing decision after the ``hold``-th passes too.
    """

    def __init__(self, min_score: float = 0.0, hold: int = 1):
        if not 0.0 <= float(min_score) <= 1.0:
            raise InputError(f"min_score must be in [0, 1], got {min_score}")
        if int(hold) != hold or hold < 1:
            raise InputError(f"hold must be a positive integer, got {hold}")
        self.min_score = float(min_score)
        self.hold = int(hold)
        self._label: str | None = None
        self._run = 0

    def update(self, g: RecognisedGesture) -> RecognisedGesture | None:
        """The decision ``g`` if it passes, None for idle."""
        if g.score < self.min_score:
            self._label, self._run = None, 0
            return None
        self._run = self._run + 1 if g.label == self._label else 1
        self._label = g.label
        return g if self._run >= self.hold else None

    def reset(self) -> None:
        """Forget the run of decisions."""
        self._label, self._run = None, 0
