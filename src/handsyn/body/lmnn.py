"""Large-margin nearest-neighbour metric learning (Weinberger & Saul, JMLR 10, 2009), vectorised NumPy.

LMNN learns a linear map L (d_out x d) so that squared distances ``D(x_i, x_j) = ||L (x_i - x_j)||^2`` pull each
point's k *target neighbours* (its k nearest same-class points in the starting metric, fixed) close while pushing
*impostors* (points of other classes) at least one unit further away than any target neighbour (Eq. 13 there):

    eps(L) = (1 - mu) sum_{i, j~>i} D_ij  +  mu sum_{i, j~>i, l: y_l != y_i} [1 + D_ij - D_il]_+

The (sub)gradient is ``2 L X^T (Lap W) X``, W the pair weights -- (1 - mu) plus mu per active triple on each target
pair, minus mu per active triple on each impostor pair -- and ``Lap W = diag(rowsum + colsum) - W - W^T``, so one
evaluation costs O(n^2 d + n d^2) without forming any outer product. L-BFGS minimises it from a PCA, LDA or
identity start (the L parametrisation keeps the metric L^T L positive semi-definite by construction).
"""
from __future__ import annotations


import numpy as np
from scipy.optimize import minimize
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.decomposition import PCA
from sklearn.utils.validation import check_is_fitted

from handsyn.errors import InputError
from handsyn.estimators import ShapedInputMixin

__all__ = ["LMNN", "lmnn_loss_grad", "target_neighbours", "squared_distances"]

_BLOCK = 256  # rows of the (block, k, n) hinge tensor evaluated at once


def squared_distances(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances (len(A), len(B)), clipped at 0."""
    d = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
    return np.maximum(d, 0.0)


def target_neighbours(Z: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
    """Indices (n, k) of each point's k nearest same-class points in ``Z`` (itself excluded)."""
    D = squared_distances(Z, Z)
    np.fill_diagonal(D, np.inf)
    D[y[:, None] != y[None, :]] = np.inf
    return np.argsort(D, axis=1, kind="stable")[:, :k]


def lmnn_loss_grad(L: np.ndarray, X: np.ndarray, y: np.ndarray, targets: np.ndarray, mu: float = 0.5
                   ) -> tuple[float, np.ndarray, int]:
    """LMNN objective, its gradient with respect to L, and the number of active (margin-violating) triples.

    Parameters
    ----------
    L : ndarray (d_out, d)
    X : ndarray (n, d)
    y : ndarray (n,)
        Integer class codes.
    targets : ndarray of int (n, k)
    mu : float
        Weight of the push (impostor) term.
    """
    n, k = targets.shape
    Z = X @ L.T
    D = squared_distances(Z, Z)
    rows = np.arange(n)[:, None]
    d_t = D[rows, targets]                                      # (n, k)
    D_imp = np.where(y[:, None] != y[None, :], D, np.inf)       # only other-class points can be impostors
    W = np.zeros((n, n))
    push, active = 0.0, 0
    n_l = np.empty((n, k))
    for s in range(0, n, _BLOCK):
        e = slice(s, min(s + _BLOCK, n))
        h = (1.0 + d_t[e, :, None]) - D_imp[e, None, :]         # (b, k, n): hinge argument of each triple
        act = h > 0
        push += float(np.maximum(h, 0.0).sum())
        n_l[e] = act.sum(2)                                     # active impostors per target pair
        W[e] -= mu * act.sum(1)                                 # active target pairs per impostor pair
    active = int(n_l.sum())
    W[rows, targets] += (1.0 - mu) + mu * n_l                   # targets of one row are distinct: no add.at
    loss = (1.0 - mu) * float(d_t.sum()) + mu * push
    deg = W.sum(0) + W.sum(1)
    # X^T (diag(deg) - W - W^T) X without forming the Laplacian
    inner = (X * deg[:, None]).T @ X - X.T @ ((W + W.T) @ X)
    grad = 2.0 * L @ inner
    return loss, grad, active


class LMNN(ShapedInputMixin, TransformerMixin, BaseEstimator):
    """Large-margin nearest-neighbour metric learning as a scikit-learn transformer.

    Parameters
    ----------
    k : int
        Target neighbours per point (3 in the paper and in Weinberger & Saul).
    mu : float
        Push-term weight in [0, 1] (0.5 there).
    n_components : int, optional
        Output dimension d_out (default: the input dimension).
    init : {"pca", "lda", "identity"}
        Starting map; target neighbours are chosen in its metric.
    max_iter : int
        L-BFGS iterations.
    tol : float
        Stop when one L-BFGS step lowers the objective by less than this fraction of it (the hinge terms
        make the objective piecewise quadratic, so the gradient never vanishes).

    Attributes
    ----------
    components_ : ndarray (d_out, d)
        The learned map L; ``transform(X) = X @ L.T``.
    n_iter_ : int
    loss_ : float
        Objective at the end.
    n_active_ : int
        Margin-violating triples at the end.
    n_features_in_ : int
    """

    _input_name = "LMNN"
    _target_required = True  # the class labels choose the target neighbours

    def __init__(self, k: int = 3, mu: float = 0.5, n_components: int | None = None, init: str = "pca",
                 max_iter: int = 200, tol: float = 1e-5):
        self.k = k
        self.mu = mu
        self.n_components = n_components
        self.init = init
        self.max_iter = max_iter
        self.tol = tol

    def _initial(self, X: np.ndarray, codes: np.ndarray) -> np.ndarray:
        d = X.shape[1]
        m = self.n_components or d
        if self.init == "identity":
            return np.eye(m, d)
        if self.init == "pca":
            m = min(m, d, len(X))
            return PCA(n_components=m).fit(X).components_
        if self.init == "lda":
            m = min(m, len(np.unique(codes)) - 1, d)
            lda = LinearDiscriminantAnalysis(n_components=m, solver="eigen", shrinkage="auto").fit(X, codes)
            return lda.scalings_[:, :m].T
        raise InputError(f"unknown LMNN init {self.init!r}; use 'pca', 'lda' or 'identity'")

    def fit(self, X: np.ndarray, y: np.ndarray) -> "LMNN":
        """Learn L from training rows (n, d) and labels (n,)."""
        X, y = self._validate_shaped(X, y, classes=True, dtype=np.float64, ensure_min_samples=2)
        if not 0.0 <= self.mu <= 1.0:
            raise InputError(f"LMNN: mu must lie in [0, 1], got {self.mu}")
        _, codes, counts = np.unique(y, return_inverse=True, return_counts=True)
        if counts.min() < 2:
            raise InputError("LMNN: every class needs at least 2 training samples (a target neighbour)")
        k = int(min(self.k, counts.min() - 1))
        L0 = self._initial(X, codes)
        targets = target_neighbours(X @ L0.T, codes, k)
        shape = L0.shape

        def fun(v: np.ndarray) -> tuple[float, np.ndarray]:
            loss, g, _ = lmnn_loss_grad(v.reshape(shape), X, codes, targets, self.mu)
            return loss, g.ravel()

        res = minimize(fun, L0.ravel(), jac=True, method="L-BFGS-B",
                       options={"maxiter": int(self.max_iter), "ftol": self.tol, "gtol": 1e-10})
        self.components_ = res.x.reshape(shape)
        self.loss_, _, self.n_active_ = lmnn_loss_grad(self.components_, X, codes, targets, self.mu)
        self.n_iter_ = int(res.nit)
        self.targets_ = targets
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Map rows (n, d) to the learned space (n, d_out)."""
        check_is_fitted(self, "components_")
        X = self._validate_shaped(X, reset=False, dtype=np.float64)
        return X @ self.components_.T
