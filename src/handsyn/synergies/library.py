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

from handsyn.errors import InputError, ModelFileError, excerpt, finite_float
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.persist.declared import (Array, Nested, Param, Schema, Value, list_of, load_declared, names, number,
                                     optional, save_declared, text)
from handsyn.synergies._checks import as_profile
from handsyn.synergies.reconstruct import SparseSynergyReconstructor, reconstruction_accuracy

__all__ = ["MODEL_KIND", "MODEL_KIND_VERSION", "LibraryEntry", "GestureLibrary", "LIBRARY_SCHEMA", "RECONSTRUCTOR_SCHEMA"]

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
        """Write the model file atomically (never half a model), as :data:`LIBRARY_SCHEMA` declares it."""
        return save_declared(self, path, LIBRARY_SCHEMA)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GestureLibrary:
        """Read a model file written by :meth:`save`.

        Raises
        ------
        InputError
            The file does not exist.
        ModelFileError
            Not a synergy model, an unsupported version, or inconsistent content (the message names the key).
        """
        return load_declared(path, LIBRARY_SCHEMA)


def _shifts(v: Any) -> list[int]:
    if not isinstance(v, list) or not v or len(v) > 10_000 or \
            not all(isinstance(s, int) and not isinstance(s, bool) and abs(s) < 100_000 for s in v):
        raise ValueError(f"must be a list of integer shifts (samples), got {excerpt(v)}")
    return list(v)


def _joint_groups(v: Any) -> dict[str, list[str | int]] | None:
    if v is None:
        return None
    if not (isinstance(v, dict) and all(isinstance(g, list) and all(isinstance(j, (str, int)) and not isinstance(
            j, bool) for j in g) for g in v.values())):
        raise ValueError(f"must map group names to lists of joint names, got {excerpt(v)}")
    return {str(k): list(g) for k, g in v.items()}


def _entry(e: Any) -> dict[str, Any]:
    if not (isinstance(e, dict) and isinstance(e.get("name"), str) and finite_float(e.get("accuracy")) is not None
            and isinstance(e.get("source", ""), str) and isinstance(e.get("mode", "posture"), str)):
        raise ValueError(f"must be a {{name, accuracy, source, mode}} entry, got {excerpt(e)}")
    return {"name": e["name"], "accuracy": float(e["accuracy"]), "source": e.get("source", ""),
            "mode": e.get("mode", "posture")}


def _build_reconstructor(v: dict[str, Any]) -> SparseSynergyReconstructor:
    syn, T = v["synergies_"], v["n_samples_"]
    n_joints = syn.shape[1] if v["n_joints"] is None else v["n_joints"]
    if syn.shape[1:] != (n_joints, T):
        raise ModelFileError(f"synergies have shape {syn.shape}, inconsistent with {n_joints} joints x {T} samples")
    if np.abs(syn).max(initial=0.0) > 1e6:   # unit-norm components: a huge value overflows the Gram matrix
        raise ModelFileError(f"synergies hold {np.abs(syn).max():.3g}, beyond +-1e6 (each synergy is a unit-norm "
                             "component)")
    k = syn.shape[0]
    for key in ("explained_variance_ratio_", "component_group_"):
        if v[key] is not None and v[key].shape != (k,):
            raise ModelFileError(f"array {key[:-1]!r} must have shape ({k},), got {v[key].shape}")
    if not all(abs(s) < T for s in v["shifts"]):
        raise ModelFileError(f"'shifts' must be a list of integers between -{T} and {T}, got {excerpt(v['shifts'])}")
    r = SparseSynergyReconstructor(n_synergies=v["n_synergies"], variance_threshold=v["variance_threshold"],
                                   shifts=v["shifts"], l1_penalty=v["l1_penalty"],
                                   l1_penalty_scale=v["l1_penalty_scale"], tol=v["tol"], n_joints=n_joints,
                                   joint_groups=v["joint_groups"])
    groups = v["component_group_"]
    r._set_state(syn, v["explained_variance_ratio_"], v["all_explained_variance_ratio_"], r.shifts,
                 None if groups is None else [str(g) for g in groups])
    return r


def _build_library(v: dict[str, Any]) -> GestureLibrary:
    r, joints = v["reconstructor"], v["joints"]
    if r.n_features_in_ != len(joints):
        raise ModelFileError(f"synergies have shape {r.synergies_.shape}, inconsistent with {len(joints)} joints x "
                             f"{r.n_samples_} samples")
    lib = GestureLibrary(r, trained_on=v["trained_on"], joints=joints)
    entries, profs, codes = v["library"], v["library_profiles"], v["library_codes"]
    if profs.shape[1:] != (len(joints), r.n_samples_):
        raise ModelFileError(f"library profiles must have shape (n, {len(joints)}, {r.n_samples_}), got "
                             f"{profs.shape}")
    if len({e["name"] for e in entries}) != len(entries):
        raise ModelFileError(f"'library' names a gesture twice: {excerpt([e['name'] for e in entries])}")
    if profs.shape[0] != len(entries) or codes.shape != (len(entries), r.bank_.shape[0]):
        raise ModelFileError(f"the library lists {len(entries)} gestures but holds {profs.shape[0]} profiles and "
                             f"codes of shape {codes.shape}")
    for e, prof, code in zip(entries, profs, codes):
        lib.entries[e["name"]] = LibraryEntry(e["name"], prof, code, e["accuracy"], e["source"], e["mode"])
    return lib


def _library_arrays(lib: GestureLibrary) -> tuple[np.ndarray, np.ndarray]:
    r, names = lib.reconstructor, list(lib.entries)
    profiles = (np.stack([lib.entries[n].profile for n in names]) if names
                else np.zeros((0, r.n_features_in_, r.n_samples_)))
    codes = np.stack([lib.entries[n].code for n in names]) if names else np.zeros((0, r.bank_.shape[0]))
    return profiles, codes


#: The fitted reconstructor, its keys beside the library's (``l`` / ``l_scale``: files of handsyn 0.1.0; no
#: ``n_joints`` before 2026-12-25: the synergies' second axis). Its own checks name a bad penalty or tolerance.
RECONSTRUCTOR_SCHEMA = Schema(SparseSynergyReconstructor, MODEL_KIND, MODEL_KIND_VERSION, (
    Param("n_synergies", optional(number(integer=True, positive=True))),
    Param("variance_threshold", number()),
    Param("shifts", _shifts, get=lambda r: r.shifts_.tolist()),
    Param("l1_penalty", number(), aliases=("l",)),
    Param("l1_penalty_scale", text(), aliases=("l_scale",)),
    Param("tol", number()),
    Param("n_joints", optional(number(integer=True, positive=True)), default=None),
    Param("joint_groups", _joint_groups, default=None),
    Value("n_samples_", number(integer=True, low=2, high=100_000)),
    Array("synergies_", "f", 3),
    Array("explained_variance_ratio_", "f", 1),
    Array("all_explained_variance_ratio_", "f", 1),
    Array("component_group_", "U", 1, default=None),
), build=_build_reconstructor)

#: The synergy model file: the reconstructor, the training record and the learned gestures.
LIBRARY_SCHEMA = Schema(GestureLibrary, MODEL_KIND, MODEL_KIND_VERSION, (
    Nested("reconstructor", RECONSTRUCTOR_SCHEMA),
    Param("joints", names(distinct=True, nonempty=True, as_tuple=True), get=lambda lib: list(lib.joints)),
    Param("trained_on", names(), default=[]),
    Value(None, list_of(_entry), key="library", default=[],
          get=lambda lib: [{"name": n, "accuracy": e.accuracy, "source": e.source, "mode": e.mode}
                           for n, e in lib.entries.items()]),
    Array(None, "f", 3, key="library_profiles", get=lambda lib: _library_arrays(lib)[0]),
    Array(None, "f", 2, key="library_codes", get=lambda lib: _library_arrays(lib)[1]),
), build=_build_library)
