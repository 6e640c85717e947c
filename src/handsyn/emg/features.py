"""Windows of EMG and their time-domain features (Hudgins et al. 1993 and common additions).

Features per channel of a window ``x`` (n_window samples):

``mav``   mean absolute value, mean |x|
``wl``    waveform length, sum |x[i+1] - x[i]|
``zc``    zero crossings: sign changes with |x[i+1] - x[i]| >= deadzone
``ssc``   slope sign changes: local extrema with a slope on either side of at least the deadzone
``rms``     root mean square (used through logrms)
``logvar`` log of the variance (the window's power, on a log scale)
``hjorth`` Hjorth mobility and complexity (activity is the variance)
``ar4``   coefficients of a 4th-order autoregressive model (least squares)
``logmav``, ``logwl``, ``logrms``  the logarithm of mav, wl, rms (amplitude grows multiplicatively with
          effort, and a log makes class distributions closer to the Gaussians LDA assumes)
``tdpsd`` the 6 time-domain power-spectral descriptors of Al-Timemy, Khushaba et al. (IEEE TNSRE 2016): log
          moments m0, m0 - m2, m0 - m4 (root-squared moments of the signal and its 1st / 2nd differences, power-
          normalised with lambda = 0.1), sparseness, irregularity factor and waveform-length ratio, each taken as
          the orientation between the descriptors of ``x`` and of ``log(x^2)`` (``-2ab / (a^2 + b^2)``)
``logcov`` the matrix logarithm of the window's channel covariance, upper triangle (off-diagonal entries times
          sqrt 2): the log-Euclidean tangent vector of the covariance, n (n + 1) / 2 values for n channels; it
          holds each channel's power and how channels co-activate, which single-channel features miss

Feature sets: ``"td4"`` = mav, wl, zc, ssc (Hudgins' set, the standard baseline); ``"td4log+ar"`` = logmav,
logwl, zc, ssc, logrms, logvar, hjorth, ar4 (12 per channel; the previous default); ``"tdpsd+cov"`` = tdpsd and
logcov (6 per channel + 55 for 10 channels; the default, chosen by leave-one-cycle-out cross-validation on the
3DC training cycles, ``scripts/evaluate_emg.py --only select``). wl, zc and ssc are divided by the window length,
so a model holds for nearby window lengths.
"""
from __future__ import annotations

import numpy as np

from handsyn.errors import InputError

__all__ = ["FEATURE_SETS", "window_starts", "sliding_windows", "td_features", "feature_names"]

FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "td4": ("mav", "wl", "zc", "ssc"),
    "td4log+ar": ("logmav", "logwl", "zc", "ssc", "logrms", "logvar", "hjorth", "ar4"),
    "tdpsd+cov": ("tdpsd", "logcov"),
}
_WIDTH = {"hjorth": 2, "ar4": 4, "tdpsd": 6}
_TDPSD_LAMBDA = 0.1
_TINY = 1e-12
_LOG_EPS = 1e-3  # file units; keeps the log of a flat channel finite


def window_starts(n_samples: int, window: int, step: int) -> np.ndarray:
    """First sample of every full window, shape (n_windows,); empty when the signal is shorter than a window."""
    if window < 2 or step < 1:
        raise InputError(f"window must be >= 2 samples and step >= 1, got window={window}, step={step}")
    if n_samples < window:
        return np.zeros(0, dtype=int)
    return np.arange(0, n_samples - window + 1, step, dtype=int)


def sliding_windows(x: np.ndarray, window: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows of ``x`` (n_samples, n_channels) as a read-only view (n_windows, window, n_channels), and starts."""
    a = np.asarray(x, dtype=float)
    starts = window_starts(a.shape[0], window, step)
    if not len(starts):
        return np.zeros((0, window, a.shape[1])), starts
    view = np.lib.stride_tricks.sliding_window_view(a, window, axis=0)[::step]   # (n_win, n_ch, window)
    return view.transpose(0, 2, 1), starts


def feature_names(feature_set: str, channel_names: tuple[str, ...] | list[str]) -> list[str]:
    """Column names ``<feature>_<channel>`` in the order :func:`td_features` returns them."""
    out: list[str] = []
    for f in _features_of(feature_set):
        if f == "logcov":
            i, j = np.triu_indices(len(channel_names))
            out += [f"cov_{channel_names[a]}_{channel_names[b]}" for a, b in zip(i, j)]
            continue
        w = _WIDTH.get(f, 1)
        for k in range(w):
            tag = f if w == 1 else f"{f}{k + 1}"
            out += [f"{tag}_{c}" for c in channel_names]
    return out


def _features_of(feature_set: str) -> tuple[str, ...]:
    try:
        return FEATURE_SETS[feature_set]
    except KeyError:
        raise InputError(f"unknown EMG feature set {feature_set!r}; expected one of "
                         f"{', '.join(FEATURE_SETS)}") from None


def _ar_coefficients(w: np.ndarray, order: int) -> np.ndarray:
    """Least-squares AR coefficients, (n_windows, order, n_channels), for windows (n_win, n, n_ch)."""
    n_win, n, n_ch = w.shape
    y = w[:, order:, :]                                               # (n_win, n - order, n_ch)
    lags = np.stack([w[:, order - k - 1: n - k - 1, :] for k in range(order)], axis=-1)  # (.., n_ch, order)
    A = lags.transpose(0, 2, 1, 3)                                    # (n_win, n_ch, n - order, order)
    b = y.transpose(0, 2, 1)[..., None]                               # (n_win, n_ch, n - order, 1)
    ata = A.transpose(0, 1, 3, 2) @ A + 1e-9 * np.eye(order)          # ridge keeps flat windows solvable
    atb = A.transpose(0, 1, 3, 2) @ b
    coef = np.linalg.solve(ata, atb)[..., 0]                          # (n_win, n_ch, order)
    return coef.transpose(0, 2, 1)


def _spectral_moments(s: np.ndarray) -> np.ndarray:
    """The 6 log descriptors of Khushaba's time-domain spectral moments, (n_win, 6, n_ch), of (n_win, n, n_ch)."""
    n = s.shape[1]
    lam = _TDPSD_LAMBDA
    d1 = np.diff(s, axis=1)
    d2 = np.diff(d1, axis=1)
    m0 = (np.sqrt((s ** 2).sum(axis=1)) / (n - 1)) ** lam / lam
    m2 = np.sqrt((d1 ** 2).sum(axis=1) / (n - 1)) ** lam / lam
    m4 = np.sqrt((d2 ** 2).sum(axis=1) / (n - 1)) ** lam / lam
    sparse = m0 / np.sqrt(np.abs((m0 - m2) * (m0 - m4)) + _TINY)
    irregular = m2 / np.sqrt(m0 * m4 + _TINY)
    wl_ratio = np.sqrt(np.abs(d1).sum(axis=1) / (np.abs(d2).sum(axis=1) + _TINY))
    return np.log(np.abs(np.stack([m0, m0 - m2, m0 - m4, sparse, irregular, wl_ratio], axis=1)) + _TINY)


def _tdpsd(w: np.ndarray) -> list[np.ndarray]:
    a = _spectral_moments(w)
    b = _spectral_moments(np.log(w ** 2 + _TINY))
    f = -2.0 * a * b / (a * a + b * b + _TINY)                         # (n_win, 6, n_ch)
    return [f[:, k] for k in range(f.shape[1])]


def _log_covariance(w: np.ndarray) -> np.ndarray:
    """Upper triangle of logm(channel covariance) (n_win, n_ch (n_ch + 1) / 2); off-diagonals times sqrt 2 so the
    vector's norm is the log-Euclidean distance."""
    n_win, n, n_ch = w.shape
    c = np.einsum("wnc,wnd->wcd", w, w) / n
    # a relative ridge keeps a window with a flat or duplicated channel positive definite
    ridge = 1e-6 * np.trace(c, axis1=1, axis2=2) / n_ch + _TINY
    c += ridge[:, None, None] * np.eye(n_ch)
    ev, v = np.linalg.eigh(c)
    logm = (v * np.log(ev)[:, None, :]) @ v.transpose(0, 2, 1)
    i, j = np.triu_indices(n_ch)
    return logm[:, i, j] * np.where(i == j, 1.0, np.sqrt(2.0))


def td_features(windows: np.ndarray, feature_set: str = "td4", deadzone: np.ndarray | float = 0.0) -> np.ndarray:
    """Time-domain features of EMG windows.

    Parameters
    ----------
    windows : ndarray (n_windows, window, n_channels)
        High-pass filtered EMG (no DC offset), any units.
    feature_set : {"td4", "td4log+ar", "tdpsd+cov"}
    deadzone : float or ndarray (n_channels,)
        Smallest step that counts for ``zc`` and ``ssc``, in the signal's units (noise rejection).

    Returns
    -------
    ndarray (n_windows, n_features)
        Features grouped by feature, then channel (see :func:`feature_names`).
    """
    w = np.asarray(windows, dtype=float)
    if w.ndim != 3 or w.shape[1] < 5:
        raise InputError(f"windows must have shape (n_windows, window >= 5, n_channels), got {w.shape}")
    n = w.shape[1]
    dz = np.broadcast_to(np.asarray(deadzone, dtype=float), (w.shape[2],))
    d = np.diff(w, axis=1)                                             # (n_win, n - 1, n_ch)
    cols: list[np.ndarray] = []
    for f in _features_of(feature_set):
        if f in ("mav", "logmav"):
            mav = np.abs(w).mean(axis=1)
            cols.append(mav if f == "mav" else np.log(mav + _LOG_EPS))
        elif f in ("wl", "logwl"):
            wl = np.abs(d).sum(axis=1) / n
            cols.append(wl if f == "wl" else np.log(wl + _LOG_EPS))
        elif f == "zc":
            cross = (w[:, :-1] * w[:, 1:] < 0) & (np.abs(d) >= dz)
            cols.append(cross.sum(axis=1) / n)
        elif f == "ssc":
            turn = (d[:, :-1] * d[:, 1:] < 0) & ((np.abs(d[:, :-1]) >= dz) | (np.abs(d[:, 1:]) >= dz))
            cols.append(turn.sum(axis=1) / n)
        elif f == "logrms":
            cols.append(np.log(np.sqrt((w ** 2).mean(axis=1)) + _LOG_EPS))
        elif f == "logvar":
            cols.append(np.log(w.var(axis=1) + 1e-12))
        elif f == "hjorth":
            v0 = w.var(axis=1) + 1e-12
            v1 = d.var(axis=1) + 1e-12
            v2 = np.diff(d, axis=1).var(axis=1) + 1e-12
            mob = np.sqrt(v1 / v0)
            cols += [mob, np.sqrt(v2 / v1) / mob]
        elif f == "ar4":
            c = _ar_coefficients(w, 4)
            cols += [c[:, k] for k in range(4)]
        elif f == "tdpsd":
            cols += _tdpsd(w)
        elif f == "logcov":
            cols.append(_log_covariance(w))
    return np.concatenate(cols, axis=1)
