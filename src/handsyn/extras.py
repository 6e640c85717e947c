"""The optional parts of handsyn (pip extras) and the one error that names a missing one.

``pip install handsyn`` installs the core: landmarks (MediaPipe, OpenCV), hand kinematics, gestures, synergies
(NumPy, SciPy, scikit-learn, pandas, numba). Everything else is an extra, named for what it adds
(:data:`EXTRAS`): ``pip install 'handsyn[sim]'``, or ``'handsyn[all]'`` for every extra but ``train-net``.

A command that needs an extra calls :func:`require` before it does any work; a missing one is a
:class:`MissingExtraError` whose message is the one line the CLI prints (here cut in two)::

    handsyn: error: handsyn run --render needs the 'video' extra (imageio-ffmpeg is not installed):
    pip install 'handsyn[video]'

:func:`require` looks the packages up with :func:`importlib.util.find_spec`, without importing them (importing
MuJoCo fixes its GL backend, which :mod:`handsyn.mujoco_gl` must choose first). An import that still fails later,
deep in a library call, is named the same way by the CLI (:func:`extra_of` maps the module to its extra).
"""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass

from handsyn.errors import HandsynError

__all__ = ["Extra", "EXTRAS", "MissingExtraError", "missing_extras", "require", "require_for", "extra_of",
           "missing_message"]


@dataclass(frozen=True)
class Extra:
    """One pip extra: what it adds, and the distributions it installs with the top-level module of each."""

    adds: str
    packages: tuple[tuple[str, str], ...]   # (distribution name, top-level import name)


#: Every extra of ``pyproject.toml`` except ``all`` and the development ones (``test``, ``bench``); the tests
#: check that the two agree.
EXTRAS: dict[str, Extra] = {
    "sim": Extra("MuJoCo: robot kinematics and the mappings that need them (vector, direction), simulation, "
                 "rendering (run, demo, command-loop, pls pair --mapping vector|direction, robots serve --sim, arms, "
                 "social)", (("mujoco", "mujoco"),)),
    "video": Extra("writing MP4 videos (FFmpeg): demo, run --render, arms --render, social run",
                   (("imageio-ffmpeg", "imageio_ffmpeg"),)),
    "speech": Extra("offline speech with phoneme timings (espeak-ng): say, social run",
                    (("espeakng-loader", "espeakng_loader"),)),
    "qp": Extra("the dual-arm velocity QP's solver (DAQP): arms, social run", (("daqp", "daqp"),)),
    "social": Extra("the social robot: speech, the dual-arm QP and the ZeroMQ message bus of social run",
                    (("espeakng-loader", "espeakng_loader"), ("daqp", "daqp"), ("pyzmq", "zmq"))),
    "mcap": Extra("recording commands as MCAP (ROS 2 JointState): run/robots serve/arms --record",
                  (("mcap", "mcap"), ("mcap-ros2-support", "mcap_ros2"))),
    "foxglove": Extra("a live Foxglove WebSocket server of the run (robot, /tf, hand, gesture): run --foxglove",
                      (("foxglove-sdk", "foxglove"), ("mcap-ros2-support", "mcap_ros2"))),
    "view": Extra("the live browser 3-D view (viser): run --view, view", (("viser", "viser"),)),
    "lsl": Extra("live EMG over Lab Streaming Layer: emg live, emg replay", (("pylsl", "pylsl"),)),
    "ray": Extra("landmarks on a Ray cluster: landmarks --ray", (("ray", "ray"),)),
    "hmmlearn": Extra("hmmlearn's HMM as the dynamic-gesture backend: train dynamic --backend hmmlearn",
                      (("hmmlearn", "hmmlearn"),)),
    "train-net": Extra("the optional PyTorch trainer of the temporal network: MotionNetClassifier(backend='torch')",
                       (("torch", "torch"),)),
}

# module -> the extra named for it: the first extra listing it (daqp -> qp, espeakng_loader -> speech, zmq -> social)
_EXTRA_OF_MODULE: dict[str, str] = {}
for _name, _extra in EXTRAS.items():
    for _, _mod in _extra.packages:
        _EXTRA_OF_MODULE.setdefault(_mod, _name)


class MissingExtraError(HandsynError, ModuleNotFoundError):
    """A command or function needs an extra that is not installed; the message names it and the pip command."""


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):   # a finder that refuses the name, or a broken half-imported module
        return False


def missing_extras(*extras: str) -> dict[str, list[str]]:
    """The extras among ``extras`` that are not installed -> their missing distributions (``{}``: all there).

    Raises
    ------
    KeyError
        An unknown extra name (a programming error).
    """
    out: dict[str, list[str]] = {}
    for name in extras:
        dists = [dist for dist, mod in EXTRAS[name].packages if not _installed(mod)]
        if dists:
            out[name] = dists
    return out


def missing_message(what: str, missing: dict[str, list[str]]) -> str:
    """``WHAT needs the 'sim' extra (mujoco is not installed): pip install 'handsyn[sim]'`` for ``missing``
    (extra -> its missing distributions), one line."""
    names = list(missing)
    dists = [d for ds in missing.values() for d in ds]
    extras = " and ".join(f"'{n}'" for n in names)
    return (f"{what} needs the {extras} extra{'s' if len(names) > 1 else ''} ({', '.join(dists)} "
            f"{'is' if len(dists) == 1 else 'are'} not installed): pip install 'handsyn[{','.join(names)}]'")


def require(*extras: str, what: str) -> None:
    """Raise :class:`MissingExtraError` unless every extra in ``extras`` is installed.

    Parameters
    ----------
    *extras : str
        Names from :data:`EXTRAS` (``"sim"``, ``"video"``, ...).
    what : str
        What needs them, as the user said it (``"handsyn run --render"``): the start of the message.
    """
    missing = missing_extras(*extras)
    if missing:
        raise MissingExtraError(missing_message(what, missing))


def require_for(command: str, *needs: tuple[str | None, str]) -> None:
    """:func:`require` for one run of ``command``: ``needs`` are (option, extra) pairs for what this run uses
    (option None: the command itself); the message names the command and the options whose extras are missing.

    Examples
    --------
    >>> require_for("handsyn run", (None, "sim"), ("--render", "video"))   # doctest: +SKIP
    MissingExtraError: handsyn run --render needs the 'video' extra (imageio-ffmpeg is not installed): ...
    """
    missing = missing_extras(*dict.fromkeys(extra for _, extra in needs))
    if missing:
        options = dict.fromkeys(opt for opt, extra in needs if opt and extra in missing)
        raise MissingExtraError(missing_message(" ".join([command, *options]), missing))


def extra_of(module: str | None) -> str | None:
    """The extra that installs ``module`` (a dotted name: its top level counts), or None for any other module."""
    if not module:
        return None
    return _EXTRA_OF_MODULE.get(module.split(".", 1)[0])
