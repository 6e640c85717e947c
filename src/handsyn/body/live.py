"""Body gestures from a live skeleton stream, and the recognised-gesture record robot reactions consume.

:class:`BodyStreamRecognizer` keeps the last ``window`` valid frames of a stream (one (J, 3) skeleton per call,
metres) and, every ``hop`` frames, classifies the window with a fitted
:class:`~handsyn.body.sequences.BodySequenceRecognizer`. A bad frame (wrong shape, NaN or inf in a joint
the model reads) is skipped and counted, never raised: a live loop must not die on one frame. For a moving-pose
model the votes of frames far enough from both ends of the window (whose descriptors no longer change as it
slides) are kept, so a decision searches neighbours only for the frames near the window's ends and the new ones;
the scores are those of ``predict_proba`` on the window.

:class:`DecisionGate` turns those decisions into acted-on gestures or *idle*: a decision passes only when it
scores at least ``min_score`` and the last ``hold`` decisions agree on its label, so a window straddling two
actions (or the pause between them) does not set off a reaction.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from handsyn.body.skeletons import joint_indices
from handsyn.errors import InputError
from handsyn.body.moving_pose import MovingPoseClassifier
from handsyn.body.sequences import BodySequenceRecognizer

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
    """

    label: str
    score: float
    time: float
    source: str
    scores: dict[str, float] = field(default_factory=dict)
    n_frames: int = 0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"label": self.label, "score": self.score, "time": self.time, "source": self.source,
                "scores": dict(self.scores), "n_frames": self.n_frames}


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
    """

    def __init__(self, model: BodySequenceRecognizer, joint_names: Sequence[str], window: int = 40, hop: int = 10,
                 source: str = "stream"):
        if window < model.min_frames or hop < 1:
            raise InputError(f"window must hold at least {model.min_frames} frames and hop at least 1, "
                             f"got {window} and {hop}")
        self.model = model
        self.joint_names = tuple(joint_names)
        self._idx = joint_indices(self.joint_names, model.joints_, "this body model")
        self.window = int(window)
        self.hop = int(hop)
        self.source = source
        self.counters = StreamCounters()
        self._buf: deque[np.ndarray] = deque(maxlen=self.window)
        self._since = 0
        self._count = 0                           # valid frames seen: absolute index of the next one
        self._votes: dict[int, np.ndarray] = {}   # moving-pose: absolute frame index -> its (window-free) votes
        est = getattr(model, "estimator_", None)
        self._mp = est if isinstance(est, MovingPoseClassifier) else None

    def push(self, frame: np.ndarray, t: float) -> RecognisedGesture | None:
        """Add one skeleton frame (J, 3) taken at time ``t`` (s); returns a decision every ``hop`` valid frames."""
        self.counters.frames += 1
        try:
            f = np.asarray(frame, dtype=float)
        except (TypeError, ValueError):
            self.counters.bad_frames += 1
            return None
        if f.shape != (len(self.joint_names), 3) or not np.isfinite(f[self._idx]).all():
            self.counters.bad_frames += 1
            return None
        self._buf.append(f)
        self._count += 1
        self._since += 1
        if len(self._buf) < self.window or self._since < self.hop:
            return None
        self._since = 0
        seq = np.stack(self._buf)
        p = self._moving_pose_scores(seq) if self._mp is not None else \
            self.model.predict_proba([seq], self.joint_names)[0]
        best = int(np.argmax(p))
        self.counters.decisions += 1
        return RecognisedGesture(str(self.model.classes_[best]), float(p[best]), float(t), self.source,
                                 {str(c): float(v) for c, v in zip(self.model.classes_, p)}, len(seq))

    def _moving_pose_scores(self, seq: np.ndarray) -> np.ndarray:
        """Vote shares of the window ``seq`` (W, J, 3), reusing the votes of its interior frames."""
        mp, c, W = self._mp, self._mp.context, len(seq)
        first = self._count - W                      # absolute index of the window's first frame
        D = mp.frame_descriptors(seq[:, self._idx])
        inner = range(c, W - c)                      # descriptors independent of where the window ends
        todo = [i for i in range(W) if i not in inner or first + i not in self._votes]
        votes = np.zeros((W, len(mp.classes_)))
        if todo:
            votes[todo] = mp.descriptor_votes(D[todo])
        for i in inner:
            a = first + i
            if a in self._votes:
                votes[i] = self._votes[a]
            else:
                self._votes[a] = votes[i].copy()
        for a in [a for a in self._votes if a < first + c]:
            del self._votes[a]
        total = votes.sum(0)
        return total / total.sum()

    def reset(self) -> None:
        """Forget the buffered frames (e.g. after the person left the view)."""
        self._buf.clear()
        self._since = 0
        self._votes.clear()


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
