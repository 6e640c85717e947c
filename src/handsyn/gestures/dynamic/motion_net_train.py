"""Training of the compact temporal network (:mod:`.motion_net`) with PyTorch, the optional extra ``train-net``.

PyTorch is imported only when a network is trained (:func:`require_torch`); the default install reads and runs
trained networks with NumPy alone. Training: AdamW with a one-cycle learning-rate schedule, label smoothing, and
(``augment``) per batch a random time crop (up to 10 % at each end) and power-law time warp (exponent
``exp(U(-0.25, 0.25))``) of the sequence resampled to twice the frames, a random rotation (up to 15 degrees about
each axis), scaling (up to 10 %) and Gaussian jitter (0.01 hand lengths). The returned weights have batch
normalisation folded in, as :func:`~handsyn.gestures.dynamic.motion_net.motion_net_forward` reads them.
"""
from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from handsyn.errors import InputError

__all__ = ["EXTRA", "require_torch", "build_torch_net", "fold_batch_norm", "train_motion_net"]

EXTRA = "train-net"
LEAK = 0.2


def require_torch() -> Any:
    """The ``torch`` module, or an :class:`InputError` that names the optional extra to install."""
    try:
        return importlib.import_module("torch")
    except ImportError:
        raise InputError(f"training the temporal network needs PyTorch, which the default install leaves out: "
                         f"pip install 'handsyn[{EXTRA}]' (or any CPU build of torch)") from None


def build_torch_net(filters: int, n_classes: int, duration: bool) -> Any:
    """The PyTorch module of the network (layer names as :func:`~.motion_net.layer_shapes`)."""
    torch = require_torch()
    nn, fn = torch.nn, torch.nn.functional
    F = filters

    def conv(i: int, o: int, k: int) -> Any:
        return nn.Sequential(nn.Conv1d(i, o, k, padding=k // 2, bias=False), nn.BatchNorm1d(o))

    def dense(i: int, o: int) -> Any:
        return nn.Sequential(nn.Linear(i, o, bias=False), nn.BatchNorm1d(o))

    class MotionNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.layers = nn.ModuleDict()
            for branch, n_in in (("jcd", 210), ("slow", 63), ("fast", 63)):
                self.layers[f"{branch}_0"] = conv(n_in, 2 * F, 1)
                self.layers[f"{branch}_1"] = conv(2 * F, F, 3)
                self.layers[f"{branch}_2"] = conv(F, F, 1)
            for i, (o, n_in) in enumerate(((2 * F, 3 * F), (2 * F, 2 * F), (4 * F, 2 * F), (4 * F, 4 * F),
                                           (8 * F, 4 * F), (8 * F, 8 * F))):
                self.layers[f"body_{i}"] = conv(n_in, o, 3)
            self.layers["head_0"] = dense(8 * F + int(duration), 128)
            self.layers["head_1"] = dense(128, 128)
            self.layers["out"] = nn.Linear(128, n_classes)
            self.duration = duration

        def forward(self, pose: Any, jcd: Any, log_length: Any) -> Any:
            B, T = pose.shape[:2]
            f = pose.reshape(B, T, -1)
            slow = torch.cat([torch.zeros_like(f[:, :1]), f[:, 1:] - f[:, :-1]], 1)
            g = f[:, ::2]
            fast = torch.cat([torch.zeros_like(g[:, :1]), g[:, 1:] - g[:, :-1]], 1)
            L, drop = self.layers, self.training
            outs = []
            for branch, x in (("jcd", jcd), ("slow", slow), ("fast", fast)):
                h = x.transpose(1, 2)
                for i in range(3):
                    h = fn.dropout1d(fn.leaky_relu(L[f"{branch}_{i}"](h), LEAK), 0.1, drop) if i < 2 else \
                        fn.leaky_relu(L[f"{branch}_{i}"](h), LEAK)
                if branch != "fast":
                    h = fn.max_pool1d(h, 2)
                outs.append(fn.dropout1d(h, 0.1, drop))
            h = torch.cat(outs, 1)
            for i in range(6):
                h = fn.leaky_relu(L[f"body_{i}"](h), LEAK)
                if i in (1, 3):
                    h = fn.dropout1d(fn.max_pool1d(h, 2), 0.1, drop)
            h = fn.dropout1d(h, 0.1, drop).amax(-1)
            if self.duration:
                h = torch.cat([h, log_length[:, None] - 4.0], 1)
            for name in ("head_0", "head_1"):
                h = fn.dropout(fn.leaky_relu(L[name](h), LEAK), 0.5, drop)
            return L["out"](h)

    return MotionNet()


def fold_batch_norm(net: Any) -> dict[str, np.ndarray]:
    """The network's weights with each batch normalisation folded into its layer: ``NAME`` and ``NAME.b``
    (float64), the layout :func:`~.motion_net.motion_net_forward` reads."""
    out: dict[str, np.ndarray] = {}
    for key, mod in net.layers.items():
        name = key.replace("_", ".")
        if key == "out":
            out[name] = mod.weight.detach().double().numpy().copy()
            out[f"{name}.b"] = mod.bias.detach().double().numpy().copy()
            continue
        lin, bn = mod[0], mod[1]
        w = lin.weight.detach().double().numpy()
        g = bn.weight.detach().double().numpy() / np.sqrt(bn.running_var.detach().double().numpy() + bn.eps)
        out[name] = w * g.reshape((-1,) + (1,) * (w.ndim - 1))
        out[f"{name}.b"] = bn.bias.detach().double().numpy() - bn.running_mean.detach().double().numpy() * g
    return out


def _rotations(torch: Any, n: int, degrees: float, gen: Any) -> Any:
    ang = (torch.rand(n, 3, generator=gen) * 2 - 1) * np.deg2rad(degrees)
    (cx, cy, cz), (sx, sy, sz) = ang.cos().T, ang.sin().T
    o, z = torch.ones(n), torch.zeros(n)
    rx = torch.stack([o, z, z, z, cx, -sx, z, sx, cx], 1).view(n, 3, 3)
    ry = torch.stack([cy, z, sy, z, o, z, -sy, z, cy], 1).view(n, 3, 3)
    rz = torch.stack([cz, -sz, z, sz, cz, z, z, z, o], 1).view(n, 3, 3)
    return rz @ ry @ rx


def _augment(torch: Any, pose2: Any, jcd2: Any, length: Any, n_frames: int, gen: Any) -> tuple[Any, Any, Any]:
    """A randomly cropped, warped, rotated, scaled and jittered batch from sequences at 2 * n_frames."""
    B, T2 = pose2.shape[:2]
    start = torch.rand(B, generator=gen) * 0.1
    end = 1 - torch.rand(B, generator=gen) * 0.1
    gamma = torch.exp((torch.rand(B, generator=gen) * 2 - 1) * 0.25)
    t = (start[:, None] + (end - start)[:, None] * torch.linspace(0, 1, n_frames)[None] ** gamma[:, None]) * (T2 - 1)
    i0 = t.floor().long().clamp(0, T2 - 2)
    w = t - i0
    b = torch.arange(B)[:, None]
    pose = pose2[b, i0] * (1 - w)[..., None, None] + pose2[b, i0 + 1] * w[..., None, None]
    jcd = jcd2[b, i0] * (1 - w)[..., None] + jcd2[b, i0 + 1] * w[..., None]
    scale = 1 + (torch.rand(B, 1, 1, generator=gen) * 2 - 1) * 0.1
    rot = _rotations(torch, B, 15.0, gen)
    pose = (pose @ rot.transpose(1, 2)[:, None]) * scale[:, None] + 0.01 * torch.randn(pose.shape, generator=gen)
    return pose, jcd * scale, torch.log(length * (end - start))


def train_motion_net(pose: np.ndarray, jcd: np.ndarray, pose2: np.ndarray, jcd2: np.ndarray,
                     log_length: np.ndarray, y: np.ndarray, n_classes: int, filters: int = 16,
                     duration: bool = True, epochs: int = 60, batch_size: int = 64, learning_rate: float = 2e-3,
                     weight_decay: float = 1e-4, label_smoothing: float = 0.1, augment: bool = True,
                     n_threads: int = 1, seed: int = 0, return_module: bool = False) -> Any:
    """Train the network; returns the folded weights (and the PyTorch module with ``return_module``).

    Parameters
    ----------
    pose, jcd : ndarray (n, T, 21, 3), (n, T, 210)
        Inputs at ``T`` frames (:func:`~.motion_net.net_inputs`), used without augmentation.
    pose2, jcd2 : ndarray (n, 2 T, 21, 3), (n, 2 T, 210)
        The same sequences at twice the frames, the source of the augmented batches.
    log_length : ndarray (n,)
        log of each sequence's length in frames.
    y : ndarray of int (n,)
        Class index of each sequence, 0 .. n_classes - 1.
    """
    torch = require_torch()
    fn = torch.nn.functional
    if epochs < 1 or batch_size < 2:
        raise InputError(f"epochs must be >= 1 and batch_size >= 2, got {epochs} and {batch_size}")
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(max(1, int(n_threads)))
    try:
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        net = build_torch_net(filters, n_classes, duration)
        n, T = pose.shape[:2]
        as_t = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32)  # noqa: E731
        P, J, P2, J2 = as_t(pose), as_t(jcd), as_t(pose2), as_t(jcd2)
        length = torch.exp(as_t(log_length))
        Y = torch.as_tensor(np.asarray(y), dtype=torch.long)
        opt = torch.optim.AdamW(net.parameters(), lr=learning_rate, weight_decay=weight_decay)
        steps_per_epoch = int(np.ceil(n / batch_size))
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, learning_rate, total_steps=epochs * steps_per_epoch,
                                                    pct_start=0.15)
        net.train()
        for _ in range(epochs):
            perm = torch.randperm(n, generator=gen)
            for s in range(steps_per_epoch):
                idx = perm[s * batch_size:(s + 1) * batch_size]
                if len(idx) < 2:   # batch normalisation needs two samples
                    sched.step()
                    continue
                if augment:
                    p, j, ll = _augment(torch, P2[idx], J2[idx], length[idx], T, gen)
                else:
                    p, j, ll = P[idx], J[idx], torch.log(length[idx])
                loss = fn.cross_entropy(net(p, j, ll), Y[idx], label_smoothing=label_smoothing)
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
        net.eval()
        weights = fold_batch_norm(net)
    finally:
        torch.set_num_threads(previous_threads)
    return (weights, net) if return_module else weights
