"""Synergy model files and the library of learned gestures (pickle-free, versioned).

A synergy model file is a :mod:`handsyn.persist` container (ZIP of ``manifest.json`` + ``arrays.npz``) of kind
``"synergy-model"``, version 1:

params
    ``joints`` (joint names, in profile row order), ``n_samples`` (T), ``shifts`` (bank shifts, samples),
    ``l1_penalty``, ``l1_penalty_scale`` (``l``, ``l_scale`` in files of handsyn 0.1.0, still read), ``tol``,
    ``variance_threshold``, ``n_synergies`` (the hyper-parameters),
    ``trained_on`` (names of the training gestures, or a description), ``joint_groups`` (sub-synergy groups or
    null), ``library`` (one object per learned
    gesture: ``name``, ``accuracy`` (1 − Eq. 5 error, in [−inf, 1]), ``source``, ``mode``).
arrays
    ``synergies`` (k, n_joints, T), ``explained_variance_ratio`` (k,), ``all_explained_variance_ratio`` (r,),
    ``component_group`` (k,) (joint group of each synergy, ``"all"`` without sub-synergies),
    ``library_profiles`` (n, n_joints, T) and ``library_codes`` (n, n_bank) of the learned gestures.

The bank is rebuilt from the synergies and shifts on load, so the file cannot disagree with itself.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float, shorten
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.persist import load_model, save_model
from handsyn.synergies._checks import as_profile
from handsyn.synergies.reconstruct import SparseSynergyReconstructor, reconstruction_accuracy

__all__ = ["MODEL_KIND", "MODEL_KIND_VERSION", "LibraryEntry", "GestureLibrary"]

MODEL_KIND = "synergy-model"
MODEL_KIND_VERSION = 1


@dataclass(frozen=True)
class LibraryEntry:
    """A gesture learned from one demonstration.

    Attributes
    ----------
    name : str
    profile : ndarray, shape (n_joints, T)
        Degrees per sample.
    code : ndarray, shape (n_bank,)
        Sparse code (Eq. 4).
    accuracy : float
        1 − Eq. (5) error of the reconstruction.
    source : str
        Where the demonstration came from (file name).
    mode : str
        ``"posture"`` (end posture → Gaussian profile) or ``"movement"`` (recorded velocities).
    """

    name: str
    profile: np.ndarray
    code: np.ndarray
    accuracy: float
    source: str = ""
    mode: str = "posture"


class GestureLibrary:
    """A fitted :class:`SparseSynergyReconstructor` and the gestures learned with it.

    Parameters
    ----------
    reconstructor : SparseSynergyReconstructor
        Fitted.
    trained_on : list of str, optional
        Names of the training gestures (for the record).
    joints : sequence of str
        Joint names of the profile rows.
    """

    def __init__(self, reconstructor: SparseSynergyReconstructor, trained_on: list[str] | None = None,
                 joints: tuple[str, ...] | list[str] = PAPER_JOINTS) -> None:
        if not hasattr(reconstructor, "bank_"):
            raise InputError("GestureLibrary: the reconstructor is not fitted")
        self.reconstructor = reconstructor
        self.trained_on = list(trained_on or [])
        self.joints = tuple(joints)
        self.entries: dict[str, LibraryEntry] = {}

    def add(self, name: str, profile: np.ndarray, source: str = "", mode: str = "posture",
            replace: bool = False) -> LibraryEntry:
        """Learn a gesture from a single demonstration's profile: encode it, record its accuracy.

        Raises
        ------
        InputError
            Empty name, a name already in the library (unless ``replace``), or a bad profile.
        """
        if not name or not str(name).strip():
            raise InputError("gesture name: must not be empty")
        if name in self.entries and not replace:
            raise InputError(f"gesture {name!r} is already in the library "
                             "(use replace=True, or --replace on the command line, to overwrite it)")
        r = self.reconstructor
        P = as_profile(profile, r.n_features_in_, f"profile of {name!r}", r.n_samples_)
        code = r.encode(P)
        acc = reconstruction_accuracy(P, r.decode(code))
        entry = LibraryEntry(str(name), P.copy(), code, float(acc), str(source), str(mode))
        self.entries[entry.name] = entry
        return entry

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model file atomically (never half a model)."""
        r = self.reconstructor
        names = list(self.entries)
        n_bank = r.bank_.shape[0]
        profiles = (np.stack([self.entries[n].profile for n in names]) if names
                    else np.zeros((0, r.n_features_in_, r.n_samples_)))
        codes = np.stack([self.entries[n].code for n in names]) if names else np.zeros((0, n_bank))
        params: dict[str, Any] = {
            "joints": list(self.joints), "n_samples": r.n_samples_, "shifts": r.shifts_.tolist(),
            "l1_penalty": float(r.l1_penalty), "l1_penalty_scale": r.l1_penalty_scale, "tol": float(r.tol),
            "variance_threshold": float(r.variance_threshold), "n_synergies": r.n_synergies,
            "trained_on": self.trained_on,
            "joint_groups": ({g: list(v) for g, v in r.joint_groups.items()} if r.joint_groups else None),
            "library": [{"name": n, "accuracy": self.entries[n].accuracy, "source": self.entries[n].source,
                         "mode": self.entries[n].mode} for n in names],
        }
        arrays = {"synergies": r.synergies_, "explained_variance_ratio": r.explained_variance_ratio_,
                  "all_explained_variance_ratio": r.all_explained_variance_ratio_,
                  "component_group": r.component_group_.astype(str),
                  "library_profiles": profiles, "library_codes": codes}
        return save_model(path, MODEL_KIND, MODEL_KIND_VERSION, params, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GestureLibrary:
        """Read a model file written by :meth:`save`.

        Raises
        ------
        InputError
            The file does not exist.
        ModelFileError
            Not a synergy model, an unsupported version, or inconsistent content.
        """
        m = load_model(path, kind=MODEL_KIND, supported_versions=(MODEL_KIND_VERSION,))
        p, a = m.params, m.arrays
        _check_params(p, a, path)
        try:
            syn = np.asarray(a["synergies"], dtype=float)
            joints = tuple(p["joints"])
            if syn.ndim != 3 or syn.shape[1] != len(joints) or syn.shape[2] != int(p["n_samples"]):
                raise ModelFileError(f"{path}: synergies have shape {syn.shape}, inconsistent with "
                                     f"{len(joints)} joints x {p['n_samples']} samples")
            if not np.isfinite(syn).all():
                raise ModelFileError(f"{path}: synergies hold NaN or infinite values")
            if np.abs(syn).max(initial=0.0) > 1e6:   # unit-norm components: a huge value overflows the Gram matrix
                raise ModelFileError(f"{path}: synergies hold {np.abs(syn).max():.3g}, beyond +-1e6 (each synergy "
                                     f"is a unit-norm component)")
            r = SparseSynergyReconstructor(n_synergies=p.get("n_synergies"),
                                           variance_threshold=float(p["variance_threshold"]),
                                           shifts=[int(s) for s in p["shifts"]],
                                           l1_penalty=float(p["l1_penalty"] if "l1_penalty" in p else p["l"]),
                                           l1_penalty_scale=str(p.get("l1_penalty_scale", p.get("l_scale"))),
                                           tol=float(p["tol"]), n_joints=len(joints),
                                           joint_groups=p.get("joint_groups"))
            groups = a.get("component_group")
            r._set_state(syn, a["explained_variance_ratio"], a["all_explained_variance_ratio"], r.shifts,
                         None if groups is None else [str(g) for g in groups])
            lib = cls(r, trained_on=list(p.get("trained_on", [])), joints=joints)
            entries = p.get("library", [])
            profs, codes = a["library_profiles"], a["library_codes"]
            if profs.shape[0] != len(entries) or codes.shape != (len(entries), r.bank_.shape[0]):
                raise ModelFileError(f"{path}: the library lists {len(entries)} gestures but holds "
                                     f"{profs.shape[0]} profiles and codes of shape {codes.shape}")
            for e, prof, code in zip(entries, profs, codes):
                lib.entries[str(e["name"])] = LibraryEntry(str(e["name"]), np.asarray(prof, float),
                                                           np.asarray(code, float), float(e["accuracy"]),
                                                           str(e.get("source", "")), str(e.get("mode", "posture")))
        except ModelFileError as exc:
            if str(path) in str(exc):
                raise  # already names the file
            raise ModelFileError(f"{path}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise ModelFileError(f"{path}: {exc}") from None
            raise ModelFileError(f"{path}: malformed synergy model ({type(exc).__name__}: "
                                 f"{shorten(str(exc))})") from None
        return lib


def _check_params(p: dict[str, Any], a: dict[str, np.ndarray], path: str | os.PathLike[str]) -> None:
    """Types of every parameter of a synergy model file and the shapes of its arrays, before anything is built."""
    def bad(what: str, value: Any) -> ModelFileError:
        return ModelFileError(f"{path}: malformed synergy model ({what}, got {excerpt(value)})")

    def finite(v: Any) -> bool:
        return finite_float(v) is not None

    def whole(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    joints = p.get("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints) or \
            len(set(joints)) != len(joints):
        raise bad("'joints' must be a list of distinct joint names", joints)
    T = p.get("n_samples")
    if not whole(T) or not 2 <= T <= 100_000:
        raise bad("'n_samples' must be an integer in 2..100000", T)
    shifts = p.get("shifts")
    if not isinstance(shifts, list) or not shifts or not all(whole(v) and abs(v) < T for v in shifts):
        raise bad(f"'shifts' must be a list of integers between -{T} and {T}", shifts)
    penalty = "l1_penalty" if "l1_penalty" in p else "l"  # "l" in files of handsyn 0.1.0
    for key in (penalty, "tol", "variance_threshold"):  # values: checked by the reconstructor, naming the field
        if not finite(p.get(key)):
            raise bad(f"{key!r} must be a finite number", p.get(key))
    if p.get("n_synergies") is not None and not (whole(p["n_synergies"]) and p["n_synergies"] >= 1):
        raise bad("'n_synergies' must be a positive integer or null", p["n_synergies"])
    groups = p.get("joint_groups")
    if groups is not None and not (isinstance(groups, dict) and all(
            isinstance(v, list) and all(isinstance(j, str) for j in v) for v in groups.values())):
        raise bad("'joint_groups' must map group names to lists of joint names", groups)
    trained = p.get("trained_on", [])
    if not isinstance(trained, list) or not all(isinstance(t, str) for t in trained):
        raise bad("'trained_on' must be a list of gesture names", trained)
    lib = p.get("library", [])
    if not isinstance(lib, list) or not all(
            isinstance(e, dict) and isinstance(e.get("name"), str) and finite(e.get("accuracy"))
            and isinstance(e.get("source", ""), str) and isinstance(e.get("mode", "posture"), str) for e in lib):
        raise bad("'library' must list {name, accuracy, source, mode} entries", lib)
    if len({e["name"] for e in lib}) != len(lib):
        raise bad("'library' names a gesture twice", [e["name"] for e in lib])
    for key in ("synergies", "explained_variance_ratio", "all_explained_variance_ratio", "library_profiles",
                "library_codes"):
        if key not in a:
            raise ModelFileError(f"{path}: malformed synergy model (no array {key!r})")
        if a[key].dtype.kind not in "fiu":
            raise bad(f"array {key!r} must hold numbers", str(a[key].dtype))
    k = a["synergies"].shape[0] if a["synergies"].ndim == 3 else -1
    for key, shape in (("explained_variance_ratio", (k,)), ("component_group", (k,))):
        if key in a and a[key].shape != shape:
            raise bad(f"array {key!r} must have shape {shape}", a[key].shape)
    if a["all_explained_variance_ratio"].ndim != 1:
        raise bad("array 'all_explained_variance_ratio' must be 1-D", a["all_explained_variance_ratio"].shape)
    if a["library_profiles"].shape[1:] != (len(joints), T) or a["library_profiles"].ndim != 3:
        raise bad(f"library profiles must have shape (n, {len(joints)}, {T})", a["library_profiles"].shape)
    if a["library_codes"].ndim != 2:
        raise bad("library codes must be 2-D", a["library_codes"].shape)
