"""Grasp force from EMG on the robot's synergies (Kim et al., paper 003 §2.2, Eqs. 9-10).

The person's grasp posture gives synergy coefficients ``c`` (:class:`~handsyn.robots.SynergyMapping`). While the
posture is held, the EMG activation V(t) (:class:`handsyn.emg.RestThreshold`) increases the coefficients along
their own direction, so every coefficient changes at the same ratio and the grasp closes further into the object,
which a position-controlled hand turns into grasp force:

    c_r = c + K V(t) c / |c|        (Eq. 9)
    q_r = B_r c_r                   (Eq. 10)

The paper's synergies are uncentred (``q = B c``), so ``c`` is measured from the straight hand (all joint angles 0)
and raising it along ``c / |c|`` scales the whole grasp: every joint closes further. Our
:class:`~handsyn.robots.SynergyMapping` is centred (``q = q_mean + B_r S (p - p_mean)``, ``S`` the human synergies);
we keep the paper's meaning by taking ``c = S p`` (the coefficients of the posture ``p`` from the straight hand), so

    q_r = q_mean + B_r (c_r - S p_mean) = q(p) + K V(t) B_r c / |c|.

Every command then passes the robot's :class:`~handsyn.robots.SafetyFilter` (joint and velocity limits): however
strong the EMG, the robot never leaves its limits. The straight hand (``|c| = 0``) has no grasp direction and is
left as it is.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handsyn.emg.envelope import PAPER_ENVELOPE, EnvelopeSpec, RestThreshold, linear_envelope
from handsyn.emg.readers import EmgRecording
from handsyn.errors import InputError, ModelFileError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.robots.mapping.synergy import SynergyMapping
from handsyn.persist import load_model, save_model
from handsyn.robots.safety import SafetyFilter

__all__ = ["GRASP_POSTURES", "grasp_coefficients", "EmgGraspController", "EmgCalibration", "CALIBRATION_ENV",
           "default_calibration_path", "self_normalised_threshold", "StalePolicy", "GripSupervisor"]

# Pre-grasp postures (deg, the paper's 11 joints: thumb mcp, ip, index/middle/ring/pinky mcp, pip, wrist cmc) for
# the 3DC grasp classes. Chosen by hand, not measured: power = the fingers wrapped round a ~5 cm cylinder (the
# synthetic "O"), chuck = thumb, index, middle closing, pinch = thumb and index (the synthetic "F"), open = "5".
GRASP_POSTURES: dict[str, np.ndarray] = {
    "power_grip": np.array([35, 35, 50, 65, 50, 65, 50, 65, 50, 65, 0], dtype=float),
    "chuck_grip": np.array([30, 30, 50, 60, 50, 60, 0, 0, 0, 0, 0], dtype=float),
    "pinch_grip": np.array([30, 30, 50, 60, 0, 0, 0, 0, 0, 0, 0], dtype=float),
    "open_hand": np.array([-10, 0, -15, 0, -15, 0, -15, 0, -15, 0, 0], dtype=float),
}


def grasp_coefficients(c: np.ndarray, activation: np.ndarray | float, gain: float) -> np.ndarray:
    """Eq. 9: ``c_r = c + K V c / |c|``.

    Parameters
    ----------
    c : ndarray (k,) or (n, k)
        Synergy coefficients of the held posture.
    activation : float or ndarray (n,)
        V(t) >= 0 (negative values count as 0).
    gain : float
        K, coefficient units per unit of V.

    Returns
    -------
    ndarray, the shape of ``c`` broadcast against ``activation``: (k,) or (n, k)
    """
    c = np.asarray(c, dtype=float)
    v = np.maximum(np.asarray(activation, dtype=float), 0.0)
    if not np.isfinite(gain):
        raise InputError(f"gain K must be finite, got {gain}")
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    direction = np.divide(c, norm, out=np.zeros_like(c), where=norm > 1e-12)
    return c + float(gain) * v[..., None] * direction if v.ndim else c + float(gain) * float(v) * direction


class EmgGraspController:
    """Robot commands from a held grasp posture and the EMG activation (Eqs. 9-10 + the safety filter).

    Parameters
    ----------
    mapping : SynergyMapping
        Fitted; gives the human synergies (``c`` of a posture) and the robot synergies ``B_r`` (Eq. 8).
    gain : float
        K of Eq. 9, coefficient units (deg along the synergies) per unit V(t).
    max_dt : float
        Longest time step credited to the rate limiter, s.
    """

    def __init__(self, mapping: SynergyMapping, gain: float = 60.0, max_dt: float = 0.1) -> None:
        if not hasattr(mapping, "robot_synergies_"):
            raise InputError("EmgGraspController needs a fitted SynergyMapping (SynergyMapping.from_gestures)")
        self.mapping = mapping
        self.gain = float(gain)
        self.filter = SafetyFilter(mapping.spec, max_dt=max_dt)

    def targets(self, posture_deg: np.ndarray, activation: np.ndarray | float) -> np.ndarray:
        """Unfiltered robot targets, Eq. 10: (n_joints,) for a scalar V, (n, n_joints) for V of shape (n,).

        Parameters
        ----------
        posture_deg : ndarray (11,)
            Held human posture, deg (paper joints).
        activation : float or ndarray (n,)
        """
        p = np.asarray(posture_deg, dtype=float)
        if p.shape != (len(PAPER_JOINTS),) or not np.isfinite(p).all():
            raise InputError(f"posture must be 11 finite joint angles (deg), got shape {p.shape}")
        m = self.mapping
        c = m.human_synergies_ @ p                    # from the straight hand, as in the paper's q = B c
        c_r = grasp_coefficients(c, activation, self.gain)
        return m.robot_mean_ + (c_r - m.human_synergies_ @ m.human_mean_) @ m.robot_synergies_.T

    def command(self, posture_deg: np.ndarray, activation: float, dt: float) -> np.ndarray:
        """The next safe command (n_joints,), rad, ``dt`` s after the previous one.

        A non-finite activation holds the previous command (the filter counts it) rather than raising.
        """
        v = float(activation)
        if not np.isfinite(v):
            return self.filter(np.full(self.mapping.spec.n_joints, np.nan), dt)
        return self.filter(self.targets(posture_deg, v), dt)

    def run(self, posture_deg: np.ndarray, activation: np.ndarray, rate_hz: float) -> np.ndarray:
        """Safe commands (n, n_joints) for an activation series V (n,) sampled at ``rate_hz``, from the current
        filter state."""
        v = np.asarray(activation, dtype=float)
        targets = self.targets(posture_deg, np.where(np.isfinite(v), v, 0.0))
        targets[~np.isfinite(v)] = np.nan
        dt = 1.0 / float(rate_hz)
        return np.stack([self.filter(t, dt) for t in targets]) if len(v) else targets


# ---------------------------------------------------------------------------------------------------------------
# calibration: the rest threshold and the maximal voluntary contraction (MVC) of one person, stored
CALIBRATION_KIND = "emg-grasp-calibration"
CALIBRATION_VERSION = 1
#: Environment variable naming the stored calibration that ``handsyn emg grasp`` uses by default.
CALIBRATION_ENV = "HANDSYN_EMG_CALIBRATION"


def default_calibration_path() -> Path:
    """Where ``handsyn emg calibrate`` stores, and ``emg grasp`` looks for, the calibration:
    ``$HANDSYN_EMG_CALIBRATION``, else ``~/.config/handsyn/emg_calibration.hsm``."""
    env = os.environ.get(CALIBRATION_ENV, "").strip()
    return Path(env).expanduser() if env else Path.home() / ".config" / "handsyn" / "emg_calibration.hsm"


@dataclass(frozen=True)
class EmgCalibration:
    """One person's rest threshold and maximal contraction: V(t) = 1 at the MVC (Eqs. 9-10 take V normalised).

    Attributes
    ----------
    threshold : ndarray (n_channels,)
        Rest envelope mean + ``k`` standard deviations, envelope units (ADC counts).
    scale : ndarray (n_channels,)
        Envelope above threshold at the MVC's 95th percentile (V = 1); inf for a channel that did not rise above its
        threshold in the MVC (left out of V).
    rate_hz : float
        Sampling rate of the recordings, Hz.
    envelope : EnvelopeSpec
        Envelope filters the threshold and scale were measured with.
    k : float
        Threshold standard deviations.
    sources : dict
        The rest and MVC recordings (names), for the record.
    """

    threshold: np.ndarray
    scale: np.ndarray
    rate_hz: float
    envelope: EnvelopeSpec = PAPER_ENVELOPE
    k: float = 3.0
    sources: dict = field(default_factory=dict)

    @property
    def n_channels(self) -> int:
        return len(self.threshold)

    @classmethod
    def from_recordings(cls, rest: EmgRecording, mvc: EmgRecording | list[EmgRecording],
                        envelope: EnvelopeSpec = PAPER_ENVELOPE, k: float = 3.0) -> EmgCalibration:
        """Calibrate from a rest recording and maximal contractions of the same person (same armband).

        Several MVC recordings count together (V = 1 at the 95th percentile of all their envelopes).

        Raises
        ------
        InputError
            The recordings differ in channels or rate, or the MVC never rises above the rest threshold.
        """
        mvcs = [mvc] if isinstance(mvc, EmgRecording) else list(mvc)
        if not mvcs:
            raise InputError("calibration needs at least one maximal contraction (MVC) recording")
        for m in mvcs:
            if rest.n_channels != m.n_channels or rest.rate_hz != m.rate_hz:
                raise InputError(f"{m.source}: the MVC recording has {m.n_channels} channels at {m.rate_hz:g} Hz, "
                                 f"the rest recording {rest.source} {rest.n_channels} at {rest.rate_hz:g} Hz")
        thr = RestThreshold(k=k).fit(linear_envelope(rest, spec=envelope))
        try:
            thr.set_maximum(np.vstack([linear_envelope(m, spec=envelope) for m in mvcs]))
        except InputError as exc:
            raise InputError(f"{', '.join(str(m.source) for m in mvcs)}: {exc}") from None
        return cls(thr.threshold_.copy(), thr.scale_.copy(), float(rest.rate_hz), envelope, float(k),
                   {"rest": str(rest.source), "mvc": [str(m.source) for m in mvcs]})

    def rest_threshold(self) -> RestThreshold:
        """A fitted :class:`RestThreshold` (mean over channels) giving this calibration's V(t)."""
        thr = RestThreshold(k=self.k)
        thr.threshold_ = np.asarray(self.threshold, dtype=float).copy()
        thr.scale_ = np.asarray(self.scale, dtype=float).copy()
        thr.n_features_in_ = self.n_channels
        return thr

    def check(self, rec_channels: int, rate_hz: float, source: str) -> None:
        """Raise :class:`InputError` unless a recording of ``rec_channels`` channels at ``rate_hz`` fits."""
        if rec_channels != self.n_channels or abs(rate_hz - self.rate_hz) > 1e-6 * self.rate_hz:
            raise InputError(f"{source}: {rec_channels} channels at {rate_hz:g} Hz, but the calibration was made "
                             f"on {self.n_channels} channels at {self.rate_hz:g} Hz (another armband?); run "
                             f"'handsyn emg calibrate' on this one")

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the calibration as a handsyn model file (safe ZIP, no pickle)."""
        used = np.isfinite(self.scale)
        params = {"rate_hz": self.rate_hz, "k": self.k, "sources": dict(self.sources),
                  "envelope": {"highpass_hz": self.envelope.highpass_hz, "lowpass_hz": self.envelope.lowpass_hz,
                               "order": self.envelope.order}}
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        return save_model(p, CALIBRATION_KIND, CALIBRATION_VERSION, params,
                          {"threshold": np.asarray(self.threshold, float),
                           "scale": np.where(used, self.scale, 1.0), "used": used})

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> EmgCalibration:
        """Read a calibration; every stored value is checked (:class:`ModelFileError` naming file and key)."""
        p = Path(path)
        lm = load_model(p, kind=CALIBRATION_KIND, supported_versions=(CALIBRATION_VERSION,))
        q, a = lm.params, lm.arrays

        def bad(key: str, why: str) -> ModelFileError:
            return ModelFileError(f"{p}: {key}: {why}")

        for key in ("threshold", "scale", "used"):
            if key not in a:
                raise bad(key, "array missing")
        thr, scale, used = a["threshold"], a["scale"], a["used"]
        if thr.ndim != 1 or not len(thr) or thr.dtype.kind not in "fiu" or not np.all(np.isfinite(thr)) \
                or np.any(thr < 0):
            raise bad("threshold", f"must be finite envelope values >= 0, one per channel; got {thr.shape} "
                                   f"{thr.dtype}")
        if scale.shape != thr.shape or scale.dtype.kind not in "fiu" or not np.all(np.isfinite(scale)) \
                or np.any(scale <= 0):
            raise bad("scale", f"must be finite values > 0, shape {thr.shape}; got {scale.shape} {scale.dtype}")
        if used.shape != thr.shape or used.dtype != bool or not used.any():
            raise bad("used", f"must be booleans of shape {thr.shape} with at least one channel used")
        try:
            rate = float(q["rate_hz"])
            k = float(q["k"])
            env = q["envelope"]
            spec = EnvelopeSpec(float(env["highpass_hz"]), float(env["lowpass_hz"]), int(env["order"]))
            sources = dict(q.get("sources") or {})
        except (KeyError, TypeError, ValueError, OverflowError, AttributeError, InputError) as exc:
            raise ModelFileError(f"{p}: parameters: {type(exc).__name__}: {exc}") from None
        if not (np.isfinite(rate) and rate > 0):
            raise bad("rate_hz", f"must be a positive number of Hz, got {rate}")
        if not (np.isfinite(k) and k >= 0):
            raise bad("k", f"must be a finite number >= 0, got {k}")
        return cls(thr.astype(float), np.where(used, scale.astype(float), np.inf), rate, spec, k, sources)


def self_normalised_threshold(rest_envelope: np.ndarray, envelope: np.ndarray, k: float = 3.0) -> RestThreshold:
    """No calibration: V = 1 at this recording's own strongest activity (95th percentile of ``envelope``).

    A stand-in only (the force then depends on how hard this one recording was gripped), used with a warning;
    it keeps V(t) dimensionless, so raw ADC units never reach the joint targets.
    """
    thr = RestThreshold(k=k).fit(rest_envelope)
    try:
        thr.set_maximum(envelope)
    except InputError:                  # nothing above rest: V = 0 throughout
        thr.scale_ = np.full(thr.n_features_in_, np.finfo(float).max)
    return thr


# ---------------------------------------------------------------------------------------------------------------
# what the grip does when a stream stops
@dataclass(frozen=True)
class StalePolicy:
    """How the grip answers a stream that stops (times in s).

    Attributes
    ----------
    emg_timeout_s : float
        EMG older than this is stale (the armband streams every few ms; 0.25 s is ~50 missed chunks).
    emg_hold_s : float
        Stale EMG: the last activation is held this long (a drop-out of a moment does not drop the object) ...
    emg_relax_s : float
        ... then V eases to 0 over this long: the grip relaxes to the held posture (no added force), it never
        squeezes on a command nobody is giving. The posture alone (V = 0) does not hold a weighted object (Fig.
        10a), so the object is let go; ``inf`` here (or for ``emg_hold_s``) keeps the last grip until the EMG
        returns instead.
    camera_timeout_s : float
        A posture older than this is stale.
    camera_hold_s : float
        Stale camera: the last posture is held this long, then the hand goes to the robot's safe posture.
    """

    emg_timeout_s: float = 0.25
    emg_hold_s: float = 0.5
    emg_relax_s: float = 1.0
    camera_timeout_s: float = 0.5
    camera_hold_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("emg_timeout_s", "emg_hold_s", "emg_relax_s", "camera_timeout_s", "camera_hold_s"):
            v = getattr(self, name)
            forever = name.endswith(("hold_s", "relax_s"))      # inf: hold (or relax) until the stream returns
            if not (isinstance(v, (int, float)) and not np.isnan(v) and v >= 0 and (forever or np.isfinite(v))):
                raise InputError(f"StalePolicy.{name} must be a number of s >= 0"
                                 f"{' (inf: until the stream returns)' if forever else ', finite'}, got {v!r}")


class GripSupervisor:
    """Safe grasp commands from two live streams, the EMG activation and the camera's grasp posture.

    Each control tick takes the newest sample of each stream (or None when nothing new arrived) and returns the
    next command through the controller's safety filter. Stale EMG: hold the last V, then ease it to 0 (the
    posture, no added force). Stale camera: hold the last posture, then go to the robot's safe posture (open). No
    posture ever received: the safe posture.

    Parameters
    ----------
    controller : EmgGraspController
    policy : StalePolicy

    Attributes
    ----------
    state : str
        ``"live"``, ``"emg_hold"``, ``"emg_relax"``, ``"camera_hold"`` or ``"safe"`` after the last tick.
    commanded_v : float
        The activation the last tick used (after hold / relax; 0 in the safe posture).
    """

    def __init__(self, controller: EmgGraspController, policy: StalePolicy | None = None) -> None:
        self.controller = controller
        self.policy = policy or StalePolicy()
        self.reset()

    def reset(self, posture: np.ndarray | None = None) -> None:
        """Forget both streams; the robot is at ``posture`` (default: safe)."""
        self._v, self._t_emg = 0.0, -np.inf
        self._posture: np.ndarray | None = None
        self._t_cam = -np.inf
        self.state = "safe"
        self.commanded_v = 0.0
        self.controller.filter.reset(posture)

    def tick(self, t: float, dt: float, activation: float | None = None,
             posture_deg: np.ndarray | None = None) -> np.ndarray:
        """The command (n_joints,) rad at time ``t`` s; ``activation`` / ``posture_deg`` are new samples, if any."""
        pol = self.policy
        if activation is not None and np.isfinite(activation):
            self._v, self._t_emg = max(float(activation), 0.0), float(t)
        if posture_deg is not None:
            p = np.asarray(posture_deg, dtype=float)
            if p.shape == (len(PAPER_JOINTS),) and np.isfinite(p).all():
                self._posture, self._t_cam = p.copy(), float(t)
        spec = self.controller.mapping.spec
        cam_age = t - self._t_cam
        if self._posture is None or cam_age > pol.camera_timeout_s + pol.camera_hold_s:
            self.state, self.commanded_v = "safe", 0.0
            return self.controller.filter(spec.safe, dt)
        emg_age = t - self._t_emg - pol.emg_timeout_s
        if emg_age <= 0:
            v, self.state = self._v, "live"
        elif emg_age <= pol.emg_hold_s:
            v, self.state = self._v, "emg_hold"
        else:
            ease = 1.0 - (emg_age - pol.emg_hold_s) / pol.emg_relax_s if pol.emg_relax_s > 0 else 0.0   # inf: 1
            v, self.state = self._v * max(ease, 0.0), "emg_relax"
        if cam_age > pol.camera_timeout_s:
            self.state = "camera_hold"
        self.commanded_v = v
        return self.controller.filter(self.controller.targets(self._posture, v), dt)
