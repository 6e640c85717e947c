r"""Joint angular-velocity profiles: the paper's Gaussian profiles (Eq. 1) and real ones from landmark sequences.

A *profile* is an array of shape (n_joints, T): the angular velocity of each joint in degrees per sample over T
samples of normalised time. Its sum over time is the joint's displacement, so a profile and a reference posture
give back the end posture exactly (:func:`velocity_profile_to_posture`).

Olikkal et al. (2024) Eq. (1) turns an end posture into velocities with one Gaussian bell,

.. math:: \varphi(t) = \frac{1}{\sqrt{2\pi\sigma^2}} e^{-(t-\mu)^2 / 2\sigma^2},

scaled per joint so its integral over the T samples equals the joint's excursion from the open-palm reference.
Real movements (a video of a hand closing) go through :func:`handsyn.hand.angles.paper_joint_angles`, are
resampled to T + 1 instants of normalised time and differenced, which gives the same shape and the same
"sum = displacement" property, so everything downstream runs on both.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError
from handsyn.hand.angles import PAPER_JOINTS, paper_joint_angles
from handsyn.landmark_checks import check_landmarks
from handsyn.synergies._checks import as_profile, as_vector

__all__ = [
    "N_JOINTS", "DEFAULT_N_SAMPLES", "gaussian_bell", "posture_to_velocity_profile",
    "velocity_profile_to_posture", "angles_to_velocity_profile", "smooth_angles", "landmarks_to_velocity_profile",
    "end_posture_from_landmarks",
]

N_JOINTS = len(PAPER_JOINTS)
"""The 11 joints of the paper (:data:`handsyn.hand.angles.PAPER_JOINTS`)."""
DEFAULT_N_SAMPLES = 100
DEFAULT_SIGMA_FRACTION = 0.1
"""Default Gaussian width: sigma = 0.1 T, so the bell (±4 sigma) fits in the window with room for time shifts."""


def gaussian_bell(n_samples: int, mu: float | None = None, sigma: float | None = None) -> np.ndarray:
    """Eq. (1) sampled at t = 0..T-1 and normalised to sum to 1.

    Parameters
    ----------
    n_samples : int
        T, the number of samples (>= 1).
    mu : float, optional
        Centre in samples; default (T - 1) / 2.
    sigma : float, optional
        Standard deviation in samples; default 0.1 T.

    Returns
    -------
    ndarray, shape (T,)
        Non-negative weights summing to 1 (a discrete bell-shaped velocity of unit displacement).
    """
    n = _check_n_samples(n_samples)
    mu = (n - 1) / 2.0 if mu is None else float(mu)
    sigma = DEFAULT_SIGMA_FRACTION * n if sigma is None else float(sigma)
    if not np.isfinite(mu) or not np.isfinite(sigma) or sigma <= 0:
        raise InputError(f"gaussian_bell: sigma must be a positive number of samples, got {sigma}")
    t = np.arange(n, dtype=float)
    bell = np.exp(-0.5 * ((t - mu) / sigma) ** 2) / np.sqrt(2 * np.pi * sigma ** 2)
    total = bell.sum()
    if total <= 0:
        raise InputError(f"gaussian_bell: the bell (mu={mu}, sigma={sigma}) lies outside the {n} samples")
    return bell / total


def posture_to_velocity_profile(end_posture_deg: np.ndarray, n_samples: int = DEFAULT_N_SAMPLES,
                                reference_deg: np.ndarray | None = None, *, mu: float | None = None,
                                sigma: float | None = None) -> np.ndarray:
    """Gaussian angular-velocity profile (Eq. 1) taking each joint from the reference to the end posture.

    Parameters
    ----------
    end_posture_deg : ndarray, shape (11,)
        End posture, degrees, in :data:`~handsyn.hand.angles.PAPER_JOINTS` order.
    n_samples : int
        T, samples of normalised time.
    reference_deg : ndarray, shape (11,), optional
        Start posture (degrees); default the open palm (all zeros).
    mu, sigma : float, optional
        Bell centre and width in samples (see :func:`gaussian_bell`).

    Returns
    -------
    ndarray, shape (11, T)
        Angular velocity, degrees per sample; ``profile.sum(axis=1) == end - reference``.
    """
    end = as_vector(end_posture_deg, N_JOINTS, "end_posture_deg")
    ref = np.zeros(N_JOINTS) if reference_deg is None else as_vector(reference_deg, N_JOINTS, "reference_deg")
    return np.outer(end - ref, gaussian_bell(n_samples, mu=mu, sigma=sigma))


def velocity_profile_to_posture(profile: np.ndarray, reference_deg: np.ndarray | None = None) -> np.ndarray:
    """Integrate a profile back to its end posture.

    Parameters
    ----------
    profile : ndarray, shape (11, T)
        Angular velocity, degrees per sample.
    reference_deg : ndarray, shape (11,), optional
        Start posture; default zeros (open palm).

    Returns
    -------
    ndarray, shape (11,)
        End posture, degrees.
    """
    prof = as_profile(profile, N_JOINTS)
    ref = np.zeros(N_JOINTS) if reference_deg is None else as_vector(reference_deg, N_JOINTS, "reference_deg")
    return ref + prof.sum(axis=1)


def angles_to_velocity_profile(angles_deg: np.ndarray, n_samples: int = DEFAULT_N_SAMPLES,
                               timestamps_ms: np.ndarray | None = None, smooth_frames: int | None = None
                               ) -> np.ndarray:
    """Time-normalised angular velocities of a recorded joint-angle trajectory.

    The trajectory is linearly resampled at T + 1 evenly spaced instants between its first and last frame
    (by timestamp when given, else by frame index) and differenced, so the result sums to
    ``angles[-1] - angles[0]`` per joint.

    Parameters
    ----------
    angles_deg : ndarray, shape (n_frames, n_joints)
        Joint angles, degrees; at least 2 frames, no NaN.
    n_samples : int
        T.
    timestamps_ms : ndarray, shape (n_frames,), optional
        Strictly increasing frame times, milliseconds.
    smooth_frames : int, optional
        Savitzky–Golay window (odd, frames; order 2) applied to the angles first. Landmark jitter is amplified
        by differencing; a window of about a third of a second (e.g. 11 frames at 30 fps) removes most of it.
        Skipped when the trajectory is shorter than the window.

    Returns
    -------
    ndarray, shape (n_joints, T)
        Degrees per sample of normalised time.
    """
    n = _check_n_samples(n_samples)
    ang = np.asarray(angles_deg, dtype=float)
    if ang.ndim != 2 or ang.shape[1] == 0:
        raise InputError(f"angles_deg: expected shape (n_frames, n_joints), got {ang.shape}")
    if ang.shape[0] < 2:
        raise InputError(f"angles_deg: a movement needs at least 2 frames, got {ang.shape[0]}")
    bad = ~np.isfinite(ang).all(axis=1)
    if bad.any():
        raise InputError(f"angles_deg: {int(bad.sum())} frames hold NaN (first: frame {int(np.flatnonzero(bad)[0])}); "
                         "drop frames without a hand first")
    if timestamps_ms is None:
        t = np.arange(ang.shape[0], dtype=float)
    else:
        t = np.asarray(timestamps_ms, dtype=float)
        if t.shape != (ang.shape[0],) or not np.all(np.isfinite(t)):
            raise InputError(f"timestamps_ms: expected {ang.shape[0]} finite values, got shape {t.shape}")
        if np.any(np.diff(t) <= 0):
            raise InputError("timestamps_ms: must be strictly increasing")
    if smooth_frames is not None:
        ang = smooth_angles(ang, smooth_frames)
    grid = np.linspace(t[0], t[-1], n + 1)
    resampled = np.stack([np.interp(grid, t, ang[:, j]) for j in range(ang.shape[1])])
    return np.diff(resampled, axis=1)


def smooth_angles(angles_deg: np.ndarray, window_frames: int) -> np.ndarray:
    """Savitzky–Golay smoothing (order 2) of a joint-angle trajectory (n_frames, n_joints) along frames.

    Trajectories shorter than the window are returned unchanged.
    """
    if isinstance(window_frames, bool) or not isinstance(window_frames, (int, np.integer)) \
            or window_frames < 3 or window_frames % 2 == 0:
        raise InputError(f"smooth_frames: must be an odd integer >= 3, got {window_frames!r}")
    ang = np.asarray(angles_deg, dtype=float)
    if ang.shape[0] < window_frames:
        return ang
    from scipy.signal import savgol_filter

    return savgol_filter(ang, int(window_frames), 2, axis=0)


def landmarks_to_velocity_profile(landmarks: np.ndarray, n_samples: int = DEFAULT_N_SAMPLES,
                                  timestamps_ms: np.ndarray | None = None, smooth_frames: int | None = None
                                  ) -> np.ndarray:
    """Profile of a recorded movement: landmarks → :func:`paper_joint_angles` → :func:`angles_to_velocity_profile`.

    Parameters
    ----------
    landmarks : ndarray, shape (n_frames, 21, 2|3)
        One hand per frame, isotropic units (pixels or metres; see :func:`handsyn.hand.angles.to_pixels`).
    n_samples : int
        T.
    timestamps_ms : ndarray, shape (n_frames,), optional
    smooth_frames : int, optional
        See :func:`angles_to_velocity_profile`.

    Returns
    -------
    ndarray, shape (11, T)
        Degrees per sample; the first frame is the reference posture.
    """
    lm = check_landmarks(landmarks, lead="n_frames")
    return angles_to_velocity_profile(paper_joint_angles(lm), n_samples, timestamps_ms, smooth_frames)


def end_posture_from_landmarks(landmarks: np.ndarray) -> np.ndarray:
    """End posture of a held static gesture: the per-joint median of :func:`paper_joint_angles` over frames.

    Parameters
    ----------
    landmarks : ndarray, shape (n_frames, 21, 2|3) or (21, 2|3)

    Returns
    -------
    ndarray, shape (11,)
        Degrees. Frames with NaN are ignored; all-NaN input raises :class:`InputError`.
    """
    lm = check_landmarks(landmarks, lead="n_frames", promote=True)
    ok = np.isfinite(lm).all(axis=(1, 2))
    if not ok.any():
        raise InputError(f"landmarks: {len(lm)} of {len(lm)} frames hold NaN or infinite values (no hand in any "
                         f"frame)")
    return np.median(paper_joint_angles(lm[ok]), axis=0)


def _check_n_samples(n_samples: int) -> int:
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise InputError(f"n_samples: must be a positive integer, got {n_samples!r}")
    return int(n_samples)
