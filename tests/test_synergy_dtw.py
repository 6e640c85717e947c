"""DTW (handsyn.synergies.dtw) against a brute-force minimum over every warping path, and the alignment it gives."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.errors import InputError
from handsyn.synergies.dtw import align_to_template, dtw, frame_distances


def _brute(C: np.ndarray) -> tuple[float, set[tuple[tuple[int, int], ...]]]:
    """Minimum path cost over every monotone path (1,0)/(0,1)/(1,1) from (0,0) to (n-1,m-1), and the optimal paths."""
    n, m = C.shape
    best, paths = np.inf, set()

    def walk(i: int, j: int, acc: float, path: tuple) -> None:
        nonlocal best, paths
        acc += C[i, j]
        path = path + ((i, j),)
        if (i, j) == (n - 1, m - 1):
            if acc < best - 1e-12:
                best, paths = acc, {path}
            elif abs(acc - best) <= 1e-12:
                paths.add(path)
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < n and j + dj < m:
                walk(i + di, j + dj, acc, path)

    walk(0, 0, 0.0, ())
    return best, paths


@pytest.mark.parametrize("n,m", [(1, 1), (1, 4), (4, 1), (3, 5), (5, 3), (5, 5), (6, 4)])
def test_dtw_matches_brute_force(n: int, m: int) -> None:
    rng = np.random.default_rng(n * 10 + m)
    for _ in range(5):
        a, b = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        cost, path = dtw(a, b)
        best, optimal = _brute(frame_distances(a, b))
        assert cost == pytest.approx(best, rel=1e-12, abs=1e-12)
        assert tuple(map(tuple, path.tolist())) in optimal


def test_band_is_a_constraint_and_full_band_is_exact() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    full, _ = dtw(a, b)
    assert dtw(a, b, band=1.0)[0] == pytest.approx(full)
    narrow, path = dtw(a, b, band=0.01)            # widened to 2 samples around the diagonal
    assert narrow >= full - 1e-12
    assert np.all(np.abs(path[:, 0] - path[:, 1]) <= 2)


def test_align_recovers_a_time_warp() -> None:
    """A template played with a nonlinear time warp (and twice as many frames) comes back onto its own axis."""
    t = np.linspace(0, 1, 100)
    template = np.stack([np.sin(2 * np.pi * t), np.cos(3 * np.pi * t), t ** 2], axis=1)
    s = np.linspace(0, 1, 230) ** 1.7                  # slow start, fast end
    warped = np.stack([np.sin(2 * np.pi * s), np.cos(3 * np.pi * s), s ** 2], axis=1)
    aligned = align_to_template(warped, template)
    assert aligned.shape == template.shape
    assert np.max(np.abs(aligned - template)) < 0.05
    # a plain linear resampling of the same recording is much further off: the warp is what DTW undoes
    linear = np.stack([np.interp(t, np.linspace(0, 1, 230), warped[:, j]) for j in range(3)], axis=1)
    assert np.max(np.abs(linear - template)) > 0.4


def test_bad_input_is_refused() -> None:
    with pytest.raises(InputError, match="values per frame"):
        dtw(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="NaN"):
        dtw(np.array([[0.0], [np.nan]]), np.zeros((2, 1)))
    with pytest.raises(InputError, match="band"):
        dtw(np.zeros((3, 1)), np.zeros((3, 1)), band=0.0)
