"""Training of the compact temporal network (:mod:`.motion_net`) with NumPy alone: the default backend.

A hand-written forward and backward pass of exactly the network of :func:`.motion_net_train.build_torch_net`
(the same layers, batch normalisation in training mode with running statistics, leaky ReLU 0.2, channel dropout
0.1 after the branch, pooling and body stages and dropout 0.5 after the dense layers), the same initialisation
rule (PyTorch's default: uniform in +-1/sqrt(fan_in)), AdamW with PyTorch's one-cycle schedule (cosine, 15 %
warm-up, learning rate from max/25 to max/25e4, beta1 cycled 0.95 -> 0.85 -> 0.95), label smoothing and the same
augmentation (:mod:`.motion_net_train`). The random streams differ from PyTorch's, so the two backends train
different (equally good) networks from the same seed; each is deterministic for a seed.

Activations are kept as (batch, time, channels), float32 while training (float64 for the gradient check): a
'same' convolution of kernel ``k`` is one matrix product of the time-shifted inputs (B * T, k * C) with the
weights (k * C, O). The returned weights have batch normalisation folded in, the layout
:func:`~handsyn.gestures.dynamic.motion_net.motion_net_forward` reads.

Why NumPy (measured 2026-12-25 on 2 shared cores, one thread, filters 16, 32 frames, batch 64): it adds no
dependency and trains an epoch of SHREC'17's 1 568 training sequences in about 2.6 s at load 2-5 (2.5-4 min for
60 epochs at load 6-11, ``benchmarks/bench_motion_net_train.py``). JAX 0.10.2 on CPU (in the registries; jax +
jaxlib + ml_dtypes + opt_einsum: 89 MB to download, 383 MB installed, 30 s to install) ran the same forward +
backward pass about 2x faster (94 against 192 ms a batch, same process, load 7) after a 27 s compilation per batch
shape: not worth a 383 MB core dependency. PyTorch from the registries is the CUDA build (torch 2.14.1 554 MB plus
about 2.4 GB of nvidia-* and triton wheels); the CPU-only index is not served, so it stays the optional extra.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from handsyn.errors import InputError

__all__ = ["BRANCHES", "init_params", "forward_backward", "fold_params", "train_motion_net_numpy",
           "one_cycle"]

LEAK = 0.2
BN_EPS = 1e-5
BN_MOMENTUM = 0.1
BRANCHES = (("jcd", 210), ("slow", 63), ("fast", 63))


def _layers(filters: int, n_classes: int, duration: bool) -> list[tuple[str, int, int, int]]:
    """(name, kernel, input channels, output channels) of every layer, ``kernel`` 0 for a dense layer."""
    F = filters
    out = []
    for branch, n_in in BRANCHES:
        out += [(f"{branch}.0", 1, n_in, 2 * F), (f"{branch}.1", 3, 2 * F, F), (f"{branch}.2", 1, F, F)]
    for i, (o, n_in) in enumerate(((2 * F, 3 * F), (2 * F, 2 * F), (4 * F, 2 * F), (4 * F, 4 * F),
                                   (8 * F, 4 * F), (8 * F, 8 * F))):
        out.append((f"body.{i}", 3, n_in, o))
    out += [("head.0", 0, 8 * F + int(duration), 128), ("head.1", 0, 128, 128), ("out", 0, 128, n_classes)]
    return out


def init_params(filters: int, n_classes: int, duration: bool, rng: np.random.Generator,
                dtype: Any = np.float32) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Trainable parameters (``NAME.w`` (k * C, O), ``NAME.g``/``NAME.beta`` of the batch normalisation; ``out.b``)
    and the running statistics (``NAME.mean``, ``NAME.var``) of a fresh network."""
    params: dict[str, np.ndarray] = {}
    stats: dict[str, np.ndarray] = {}
    for name, k, c, o in _layers(filters, n_classes, duration):
        fan_in = c * max(k, 1)
        bound = 1.0 / np.sqrt(fan_in)
        params[f"{name}.w"] = rng.uniform(-bound, bound, size=(fan_in, o)).astype(dtype)
        if name == "out":
            params["out.b"] = rng.uniform(-bound, bound, size=o).astype(dtype)
            continue
        params[f"{name}.g"] = np.ones(o, dtype)
        params[f"{name}.beta"] = np.zeros(o, dtype)
        stats[f"{name}.mean"] = np.zeros(o, dtype)
        stats[f"{name}.var"] = np.ones(o, dtype)
    return params, stats


def fold_params(params: dict[str, np.ndarray], stats: dict[str, np.ndarray], filters: int, n_classes: int,
                duration: bool) -> dict[str, np.ndarray]:
    """The folded float64 weights ``NAME`` ((O, C, k) or (O, C)) and ``NAME.b`` of :func:`.motion_net.layer_shapes`."""
    out: dict[str, np.ndarray] = {}
    for name, k, c, o in _layers(filters, n_classes, duration):
        w = params[f"{name}.w"].astype(np.float64)
        w = w.reshape(k, c, o).transpose(2, 1, 0) if k else w.T          # (O, C, k) or (O, C)
        if name == "out":
            out[name], out["out.b"] = w.copy(), params["out.b"].astype(np.float64)
            continue
        g = params[f"{name}.g"].astype(np.float64) / np.sqrt(stats[f"{name}.var"].astype(np.float64) + BN_EPS)
        out[name] = w * g.reshape((-1,) + (1,) * (w.ndim - 1))
        out[f"{name}.b"] = params[f"{name}.beta"].astype(np.float64) - stats[f"{name}.mean"] * g
    return out


# -- layers: forward returns (output, cache), backward takes the cache ---------------------------------------
def _shifted(x: np.ndarray, k: int) -> np.ndarray:
    """(B, T, C) -> (B, T, k * C): the k time-shifted copies of a zero-padded x ('same' cross-correlation)."""
    if k == 1:
        return x
    T = x.shape[1]
    xp = np.pad(x, ((0, 0), (k // 2, k // 2), (0, 0)))
    return np.concatenate([xp[:, j:j + T] for j in range(k)], axis=2)


def _unshift(dcols: np.ndarray, k: int, c: int) -> np.ndarray:
    """Adjoint of :func:`_shifted`: (B, T, k * C) -> (B, T, C)."""
    if k == 1:
        return dcols
    B, T = dcols.shape[:2]
    p = k // 2
    dxp = np.zeros((B, T + 2 * p, c), dcols.dtype)
    for j in range(k):
        dxp[:, j:j + T] += dcols[:, :, j * c:(j + 1) * c]
    return dxp[:, p:p + T]


def _bn_act(z: np.ndarray, g: np.ndarray, beta: np.ndarray, name: str, stats: dict[str, np.ndarray] | None,
            momentum: float = BN_MOMENTUM) -> tuple[np.ndarray, tuple]:
    """Batch normalisation (training mode: batch statistics over all but the channel axis; the running statistics
    in ``stats`` updated as PyTorch does) and the leaky ReLU."""
    axes = tuple(range(z.ndim - 1))
    n = int(np.prod(z.shape[:-1]))
    mu = z.mean(axes)
    zc = z - mu
    var = (zc * zc).mean(axes)
    inv = 1.0 / np.sqrt(var + BN_EPS)
    xhat = zc * inv
    a = xhat * g + beta
    if stats is not None:
        m = momentum   # 1: the batch's own statistics (biased variance), for the folding test
        unbiased = n / max(n - 1, 1) if momentum < 1 else 1.0
        stats[f"{name}.mean"] = (1 - m) * stats[f"{name}.mean"] + m * mu
        stats[f"{name}.var"] = (1 - m) * stats[f"{name}.var"] + m * var * unbiased
    pos = a > 0
    return np.where(pos, a, LEAK * a), (xhat, inv, g, pos, axes, n)


def _bn_act_back(dout: np.ndarray, cache: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gradients (dz, dg, dbeta) of :func:`_bn_act`."""
    xhat, inv, g, pos, axes, n = cache
    da = np.where(pos, dout, LEAK * dout)
    dg = (da * xhat).sum(axes)
    dbeta = da.sum(axes)
    dxhat = da * g
    dz = (inv / n) * (n * dxhat - dxhat.sum(axes) - xhat * (dxhat * xhat).sum(axes))
    return dz, dg, dbeta


def _pool(x: np.ndarray) -> tuple[np.ndarray, tuple]:
    """Max-pooling by 2 over time of (B, T, C) (a last odd frame dropped, as PyTorch's MaxPool1d(2))."""
    B, T, C = x.shape
    t = T // 2
    r = x[:, :2 * t].reshape(B, t, 2, C)
    second = r[:, :, 1] > r[:, :, 0]          # ties go to the first, as PyTorch
    return np.where(second, r[:, :, 1], r[:, :, 0]), (second, T)


def _pool_back(dout: np.ndarray, cache: tuple) -> np.ndarray:
    second, T = cache
    B, t, C = dout.shape
    dx = np.zeros((B, T, C), dout.dtype)
    dx[:, 0:2 * t:2] = np.where(second, 0, dout)
    dx[:, 1:2 * t:2] = np.where(second, dout, 0)
    return dx


def _channel_dropout(x: np.ndarray, p: float, rng: np.random.Generator | None) -> tuple[np.ndarray, Any]:
    """Dropout of whole channels per sequence (PyTorch's dropout1d) on (B, T, C); ``rng`` None: no dropout."""
    if rng is None or p == 0:
        return x, None
    mask = (rng.random((x.shape[0], 1, x.shape[2])) >= p).astype(x.dtype) / (1 - p)
    return x * mask, mask


def _dropout(x: np.ndarray, p: float, rng: np.random.Generator | None) -> tuple[np.ndarray, Any]:
    if rng is None or p == 0:
        return x, None
    mask = (rng.random(x.shape) >= p).astype(x.dtype) / (1 - p)
    return x * mask, mask


def _drop_back(d: np.ndarray, mask: Any) -> np.ndarray:
    return d if mask is None else d * mask


def _motion(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slow and fast motion (B, T, 63), (B, ceil(T / 2), 63) of poses (B, T, 21, 3), the first step zero."""
    f = pose.reshape(pose.shape[0], pose.shape[1], -1)
    slow = np.concatenate([np.zeros_like(f[:, :1]), np.diff(f, axis=1)], axis=1)
    g = f[:, ::2]
    return slow, np.concatenate([np.zeros_like(g[:, :1]), np.diff(g, axis=1)], axis=1)


def forward_backward(params: dict[str, np.ndarray], pose: np.ndarray, jcd: np.ndarray,
                     log_length: np.ndarray | None, y: np.ndarray, n_classes: int, label_smoothing: float = 0.1,
                     stats: dict[str, np.ndarray] | None = None, rng: np.random.Generator | None = None,
                     momentum: float = BN_MOMENTUM, return_logits: bool = False) -> Any:
    """Loss (mean label-smoothed cross-entropy) of one batch in training mode, and its gradient per parameter.

    Parameters
    ----------
    params : dict
        :func:`init_params` layout.
    pose : ndarray (B, T, 21, 3)
    jcd : ndarray (B, T, 210)
    log_length : ndarray (B,) or None
        None for a network without the duration input.
    y : ndarray of int (B,)
    stats : dict, optional
        Running batch-normalisation statistics, updated in place (none: left alone).
    rng : numpy Generator, optional
        Source of the dropout masks (none: no dropout, as for the gradient check).
    momentum : float
        Of the running statistics (PyTorch's 0.1); 1 stores the batch's own statistics.
    return_logits : bool
        Also return the logits (B, M): ``(loss, grads, logits)``.
    """
    dt = params["out.w"].dtype
    slow, fast = _motion(pose.astype(dt, copy=False))
    caches: dict[str, Any] = {}
    outs = []
    for branch, x in (("jcd", jcd.astype(dt, copy=False)), ("slow", slow), ("fast", fast)):
        h = x
        for i, k in enumerate((1, 3, 1)):
            name = f"{branch}.{i}"
            cols = _shifted(h, k)
            h, bn = _bn_act(cols @ params[f"{name}.w"], params[f"{name}.g"], params[f"{name}.beta"], name, stats,
                            momentum)
            drop = None
            if i < 2:
                h, drop = _channel_dropout(h, 0.1, rng)
            caches[name] = (cols, bn, drop, k, cols.shape[2] // k)
        pool = None
        if branch != "fast":
            h, pool = _pool(h)
        h, drop = _channel_dropout(h, 0.1, rng)
        caches[f"{branch}.out"] = (pool, drop)
        outs.append(h)
    widths = [o.shape[2] for o in outs]
    h = np.concatenate(outs, axis=2)
    for i in range(6):
        name = f"body.{i}"
        cols = _shifted(h, 3)
        h, bn = _bn_act(cols @ params[f"{name}.w"], params[f"{name}.g"], params[f"{name}.beta"], name, stats,
                        momentum)
        pool = drop = None
        if i in (1, 3):
            h, pool = _pool(h)
            h, drop = _channel_dropout(h, 0.1, rng)
        caches[name] = (cols, bn, pool, drop, h.shape[2] if pool is None else None)
    h, drop_top = _channel_dropout(h, 0.1, rng)
    T_top = h.shape[1]
    arg = h.argmax(axis=1)                                                  # (B, C)
    h = np.take_along_axis(h, arg[:, None], axis=1)[:, 0]
    n_top = h.shape[1]
    if log_length is not None:
        h = np.concatenate([h, (np.asarray(log_length, dt) - 4.0)[:, None]], axis=1)
    for name in ("head.0", "head.1"):
        x_in = h
        h, bn = _bn_act(x_in @ params[f"{name}.w"], params[f"{name}.g"], params[f"{name}.beta"], name, stats,
                        momentum)
        h, drop = _dropout(h, 0.5, rng)
        caches[name] = (x_in, bn, drop)
    z = h @ params["out.w"] + params["out.b"]

    # loss and its gradient
    B = len(y)
    zs = z - z.max(1, keepdims=True)
    logp = zs - np.log(np.exp(zs).sum(1, keepdims=True))
    q = np.full((B, n_classes), label_smoothing / n_classes, dt)
    q[np.arange(B), y] += 1 - label_smoothing
    loss = float(-(q * logp).sum() / B)
    dz = (np.exp(logp) - q) / B

    grads: dict[str, np.ndarray] = {"out.w": h.T @ dz, "out.b": dz.sum(0)}
    dh = dz @ params["out.w"].T
    for name in ("head.1", "head.0"):
        x_in, bn, drop = caches[name]
        dpre, grads[f"{name}.g"], grads[f"{name}.beta"] = _bn_act_back(_drop_back(dh, drop), bn)
        grads[f"{name}.w"] = x_in.T @ dpre
        dh = dpre @ params[f"{name}.w"].T
    dh = dh[:, :n_top]
    dtop = np.zeros((B, T_top, n_top), dt)
    np.put_along_axis(dtop, arg[:, None], dh[:, None], axis=1)
    dh = _drop_back(dtop, drop_top)
    for i in reversed(range(6)):
        name = f"body.{i}"
        cols, bn, pool, drop, _ = caches[name]
        if pool is not None:
            dh = _pool_back(_drop_back(dh, drop), pool)
        dpre, grads[f"{name}.g"], grads[f"{name}.beta"] = _bn_act_back(dh, bn)
        w = params[f"{name}.w"]
        grads[f"{name}.w"] = cols.reshape(-1, cols.shape[2]).T @ dpre.reshape(-1, w.shape[1])
        dh = _unshift(dpre @ w.T, 3, w.shape[0] // 3)
    start = 0
    for (branch, _), width in zip(BRANCHES, widths):
        d = dh[:, :, start:start + width]
        start += width
        pool, drop = caches[f"{branch}.out"]
        d = _drop_back(d, drop)
        if pool is not None:
            d = _pool_back(d, pool)
        for i in (2, 1, 0):
            name = f"{branch}.{i}"
            cols, bn, drop, k, c = caches[name]
            dpre, grads[f"{name}.g"], grads[f"{name}.beta"] = _bn_act_back(_drop_back(d, drop), bn)
            w = params[f"{name}.w"]
            grads[f"{name}.w"] = cols.reshape(-1, cols.shape[2]).T @ dpre.reshape(-1, w.shape[1])
            if i > 0:                                                        # the inputs need no gradient
                d = _unshift(dpre @ w.T, k, c)
    return (loss, grads, z) if return_logits else (loss, grads)


def one_cycle(step: int, total: int, max_lr: float, pct_start: float = 0.15) -> tuple[float, float]:
    """Learning rate and Adam beta1 at ``step`` (0-based) of PyTorch's OneCycleLR (cosine, div_factor 25,
    final_div_factor 1e4, momentum cycled 0.95 -> 0.85 -> 0.95)."""
    initial, final = max_lr / 25.0, max_lr / 25.0 / 1e4
    end_up = float(pct_start * total) - 1
    if step <= end_up:
        pct, (lr0, lr1), (m0, m1) = step / end_up, (initial, max_lr), (0.95, 0.85)
    else:
        pct, (lr0, lr1), (m0, m1) = (step - end_up) / (total - 1 - end_up), (max_lr, final), (0.85, 0.95)
    c = (np.cos(np.pi * min(pct, 1.0)) + 1) / 2
    return lr1 + (lr0 - lr1) * c, m1 + (m0 - m1) * c


def _rotations(rng: np.random.Generator, n: int, degrees: float) -> np.ndarray:
    ang = (rng.random((n, 3)) * 2 - 1) * np.deg2rad(degrees)
    (cx, cy, cz), (sx, sy, sz) = np.cos(ang).T, np.sin(ang).T
    o, z = np.ones(n), np.zeros(n)
    rx = np.stack([o, z, z, z, cx, -sx, z, sx, cx], 1).reshape(n, 3, 3)
    ry = np.stack([cy, z, sy, z, o, z, -sy, z, cy], 1).reshape(n, 3, 3)
    rz = np.stack([cz, -sz, z, sz, cz, z, z, z, o], 1).reshape(n, 3, 3)
    return rz @ ry @ rx


def augment_batch(pose2: np.ndarray, jcd2: np.ndarray, length: np.ndarray, n_frames: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A randomly cropped (up to 10 % each end), time-warped, rotated (15 degrees), scaled (10 %) and jittered
    (0.01) batch at ``n_frames`` from sequences at twice the frames (as :mod:`.motion_net_train`)."""
    B, T2 = pose2.shape[:2]
    start = rng.random(B) * 0.1
    end = 1 - rng.random(B) * 0.1
    gamma = np.exp((rng.random(B) * 2 - 1) * 0.25)
    t = (start[:, None] + (end - start)[:, None] * np.linspace(0, 1, n_frames)[None] ** gamma[:, None]) * (T2 - 1)
    i0 = np.clip(np.floor(t).astype(int), 0, T2 - 2)
    w = (t - i0).astype(pose2.dtype)
    b = np.arange(B)[:, None]
    pose = pose2[b, i0] * (1 - w)[..., None, None] + pose2[b, i0 + 1] * w[..., None, None]
    jcd = jcd2[b, i0] * (1 - w)[..., None] + jcd2[b, i0 + 1] * w[..., None]
    scale = (1 + (rng.random((B, 1, 1)) * 2 - 1) * 0.1).astype(pose2.dtype)
    rot = _rotations(rng, B, 15.0).astype(pose2.dtype)
    pose = (pose @ rot.transpose(0, 2, 1)[:, None]) * scale[:, None] \
        + 0.01 * rng.standard_normal(pose.shape).astype(pose2.dtype)
    return pose, jcd * scale, np.log(length * (end - start))


def train_motion_net_numpy(pose: np.ndarray, jcd: np.ndarray, pose2: np.ndarray, jcd2: np.ndarray,
                           log_length: np.ndarray, y: np.ndarray, n_classes: int, filters: int = 16,
                           duration: bool = True, epochs: int = 60, batch_size: int = 64,
                           learning_rate: float = 2e-3, weight_decay: float = 1e-4, label_smoothing: float = 0.1,
                           augment: bool = True, n_threads: int = 1, seed: int = 0,
                           return_state: bool = False) -> Any:
    """Train the network with NumPy; returns the folded weights (and ``(params, stats)`` with ``return_state``).

    Parameters as :func:`.motion_net_train.train_motion_net`; ``n_threads`` BLAS threads while training.
    """
    if epochs < 1 or batch_size < 2:
        raise InputError(f"epochs must be >= 1 and batch_size >= 2, got {epochs} and {batch_size}")
    rng = np.random.default_rng(seed)
    params, stats = init_params(filters, n_classes, duration, rng)
    f32 = np.float32
    P, J, P2, J2 = (np.ascontiguousarray(a, dtype=f32) for a in (pose, jcd, pose2, jcd2))
    length = np.exp(np.asarray(log_length, dtype=float))
    y = np.asarray(y, dtype=int)
    n, T = P.shape[:2]
    m1 = {k: np.zeros_like(v) for k, v in params.items()}
    m2 = {k: np.zeros_like(v) for k, v in params.items()}
    steps_per_epoch = int(np.ceil(n / batch_size))
    total = epochs * steps_per_epoch
    step = 0          # scheduler steps (every batch, skipped ones too, as the PyTorch trainer)
    t_adam = 0        # optimiser steps
    beta2, eps = 0.999, 1e-8
    with threadpool_limits(limits=max(1, int(n_threads)), user_api="blas"):
        for _ in range(epochs):
            perm = rng.permutation(n)
            for s in range(steps_per_epoch):
                idx = perm[s * batch_size:(s + 1) * batch_size]
                lr, beta1 = one_cycle(step, total, learning_rate)
                step += 1
                if len(idx) < 2:   # batch normalisation needs two samples
                    continue
                if augment:
                    p, j, ll = augment_batch(P2[idx], J2[idx], length[idx], T, rng)
                else:
                    p, j, ll = P[idx], J[idx], np.log(length[idx])
                _, grads = forward_backward(params, p, j, ll if duration else None, y[idx], n_classes,
                                            label_smoothing, stats, rng)
                t_adam += 1
                bc1, bc2 = 1 - beta1 ** t_adam, 1 - beta2 ** t_adam
                for key, w in params.items():
                    g = grads[key]
                    w *= f32(1 - lr * weight_decay)
                    m, v = m1[key], m2[key]
                    m *= f32(beta1)
                    m += f32(1 - beta1) * g
                    v *= f32(beta2)
                    v += f32(1 - beta2) * g * g
                    w -= f32(lr / bc1) * m / (np.sqrt(v) / f32(np.sqrt(bc2)) + f32(eps))
    weights = fold_params(params, stats, filters, n_classes, duration)
    return (weights, (params, stats)) if return_state else weights
