"""From continuous feature frames to a short sequence of global cluster IDs (thesis Ch. 4.3, steps 3-5).

1. :func:`kmeans_silhouette` clusters the frames of one recording with k-means, k chosen in a range by the
   simplified silhouette of Eq. 3.1 (distances to centroids), giving local cluster IDs 0..k-1;
2. :func:`histogram_filter` replaces every ID by the most common ID in a centred window (9 in the thesis) and
   :func:`compress` removes consecutive repeats;
3. :class:`GestureDictionary` translates local IDs to global ones: each local centroid is looked up in a KD-tree
   (``scipy.spatial.cKDTree``) of the known centroids; farther than ``threshold`` it becomes a new entry.
   :func:`calibrate_threshold` finds the threshold that gives a dictionary of a chosen size: the thesis gives no
   value, and a fixed number means nothing without the scale of the features (see docs/dynamic.md).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["kmeans", "simplified_silhouette", "kmeans_silhouette", "histogram_filter", "compress",
           "GestureDictionary", "calibrate_threshold"]


def kmeans(X: np.ndarray, k: int, rng: np.random.Generator, n_iter: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Lloyd's k-means with k-means++ seeding, for the few dozen frames of one recording.

    Returns
    -------
    centroids : ndarray (k, F)
    labels : ndarray of int (T,)
    """
    T = len(X)
    cent = np.empty((k, X.shape[1]))
    cent[0] = X[rng.integers(T)]
    d2 = ((X - cent[0]) ** 2).sum(1)
    for j in range(1, k):
        tot = d2.sum()
        idx = rng.choice(T, p=d2 / tot) if tot > 0 else rng.integers(T)
        cent[j] = X[idx]
        d2 = np.minimum(d2, ((X - cent[j]) ** 2).sum(1))
    labels = np.zeros(T, dtype=np.intp)
    for it in range(n_iter):
        dist = ((X[:, None, :] - cent[None]) ** 2).sum(-1)
        new = dist.argmin(1)
        if it and (new == labels).all():
            break
        labels = new
        for j in range(k):
            m = labels == j
            if m.any():
                cent[j] = X[m].mean(0)
    return cent, labels


def simplified_silhouette(X: np.ndarray, centroids: np.ndarray, labels: np.ndarray) -> float:
    """Mean of ``(b - a) / max(a, b)`` with ``a`` the distance to the own centroid, ``b`` to the next nearest."""
    d = np.sqrt(((X[:, None, :] - centroids[None]) ** 2).sum(-1))
    a = d[np.arange(len(X)), labels]
    d[np.arange(len(X)), labels] = np.inf
    b = d.min(1)
    den = np.maximum(a, b)
    return float(np.mean(np.where(den > 0, (b - a) / np.where(den > 0, den, 1), 0.0)))


def kmeans_silhouette(X: np.ndarray, k_min: int = 2, k_max: int = 8, seed: int = 0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Cluster ``X`` (T, F) with the k in ``[k_min, k_max]`` that maximises :func:`simplified_silhouette`.

    A recording with fewer distinct frames than ``k_min`` gets one cluster per distinct frame.
    """
    X = np.asarray(X, dtype=float)
    n_distinct = len(np.unique(X, axis=0))
    if n_distinct <= k_min:
        uniq, labels = np.unique(X, axis=0, return_inverse=True)
        return uniq, labels.ravel().astype(np.intp)
    best = None
    for k in range(k_min, min(k_max, n_distinct - 1) + 1):
        cent, lab = kmeans(X, k, np.random.default_rng(seed + k))
        s = simplified_silhouette(X, cent, lab)
        if best is None or s > best[0]:
            best = (s, cent, lab)
    if best is None:  # k_min == n_distinct - 1 < k_min: fall back to k_min
        cent, lab = kmeans(X, k_min, np.random.default_rng(seed))
        return cent, lab
    return best[1], best[2]


def histogram_filter(ids: np.ndarray, window: int = 9) -> np.ndarray:
    """Replace each ID by the most frequent ID in the centred window (ties keep the current ID if tied, else
    the smallest); the window shrinks at the ends."""
    ids = np.asarray(ids, dtype=np.intp)
    if window <= 1 or len(ids) == 0:
        return ids.copy()
    h = window // 2
    n = int(ids.max()) + 1
    onehot = np.zeros((len(ids) + 1, n))
    onehot[1:][np.arange(len(ids)), ids] = 1
    cum = onehot.cumsum(0)
    lo = np.clip(np.arange(len(ids)) - h, 0, len(ids))
    hi = np.clip(np.arange(len(ids)) + h + 1, 0, len(ids))
    counts = cum[hi] - cum[lo]
    best = counts.max(1)
    own = counts[np.arange(len(ids)), ids]
    return np.where(own == best, ids, counts.argmax(1))


def compress(ids: np.ndarray) -> np.ndarray:
    """Remove consecutive repeated IDs: ``[3, 3, 1, 1, 3] -> [3, 1, 3]``."""
    ids = np.asarray(ids)
    if len(ids) == 0:
        return ids.copy()
    keep = np.r_[True, ids[1:] != ids[:-1]]
    return ids[keep]


class GestureDictionary:
    """Global cluster dictionary: centroid -> global ID, nearest-neighbour search in a KD-tree.

    Parameters
    ----------
    threshold : float
        Euclidean distance (in standardised feature units) within which a centroid reuses an existing entry.

    Attributes
    ----------
    centroids_ : ndarray (n_entries, F)
    """

    def __init__(self, threshold: float, centroids: np.ndarray | None = None):
        self.threshold = float(threshold)
        self.centroids_ = np.empty((0, 0)) if centroids is None else np.asarray(centroids, dtype=float)
        self._tree = cKDTree(self.centroids_) if len(self.centroids_) else None
        self._pending: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self.centroids_) + len(self._pending)

    def _flush(self) -> None:
        if self._pending:
            new = np.asarray(self._pending)
            self.centroids_ = new if not len(self.centroids_) else np.vstack([self.centroids_, new])
            self._pending = []
            self._tree = cKDTree(self.centroids_)

    def add(self, centroids: np.ndarray) -> np.ndarray:
        """Global IDs of ``centroids`` (k, F), adding the ones farther than ``threshold`` from every entry."""
        ids = np.empty(len(centroids), dtype=np.intp)
        for j, c in enumerate(np.asarray(centroids, dtype=float)):
            best_d, best_i = np.inf, -1
            if self._tree is not None:
                best_d, best_i = self._tree.query(c)
            if self._pending:
                dp = np.linalg.norm(np.asarray(self._pending) - c, axis=1)
                jp = int(dp.argmin())
                if dp[jp] < best_d:
                    best_d, best_i = dp[jp], len(self.centroids_) + jp
            if best_d <= self.threshold:
                ids[j] = best_i
            else:
                ids[j] = len(self)
                self._pending.append(c)
                if len(self._pending) >= 32:
                    self._flush()
        return ids

    def freeze(self) -> "GestureDictionary":
        """Finish training: build the final KD-tree."""
        self._flush()
        return self

    def lookup(self, centroids: np.ndarray, unknown: int | None) -> np.ndarray:
        """Global IDs of ``centroids`` without adding entries.

        A centroid farther than ``threshold`` from every entry gets ``unknown``; with ``unknown=None`` every
        centroid gets its nearest entry (the thesis's "ID of the nearest cluster centroid").
        """
        self._flush()
        d, i = self._tree.query(np.asarray(centroids, dtype=float))
        if unknown is None:
            return np.asarray(i, dtype=np.intp)
        return np.where(d <= self.threshold, i, unknown).astype(np.intp)


def calibrate_threshold(centroids: np.ndarray, size: int, n_steps: int = 24) -> float:
    """Smallest threshold (to a factor of about 1.03) whose dictionary of ``centroids`` has at most ``size`` entries.

    Bisection in log-space between the smallest and the largest nearest-neighbour scale of ``centroids`` (k, F),
    adding them in the given (training) order, as :class:`GestureDictionary` does during training.
    """
    C = np.asarray(centroids, dtype=float)
    if size < 1:
        raise ValueError(f"dictionary size must be at least 1, got {size}")
    if len(C) <= size:
        return 0.0
    spread = float(np.linalg.norm(C.max(0) - C.min(0)))
    lo, hi = max(spread * 1e-6, 1e-12), max(spread, 1e-12)
    for _ in range(n_steps):
        mid = float(np.sqrt(lo * hi))
        if _dictionary_size(C, mid) > size:
            lo = mid
        else:
            hi = mid
    return hi


def _dictionary_size(C: np.ndarray, threshold: float) -> int:
    d = GestureDictionary(threshold)
    d.add(C)
    return len(d)
