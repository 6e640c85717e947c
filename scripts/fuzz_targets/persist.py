"""Fuzz target of the generic declared persistence (``handsyn.persist.declared``, issue 20):

* ``declared-model``: a model file of each class on it (``StartStopSVM``, ``PLSControlLaw``, ``GestureLibrary``: the
  kind-version-1 fixtures of ``tests/fixtures/models`` and files written by today's ``save``), mutated like every
  model file (``harness.model_mutate``) or by a declared key set to a random JSON value, dropped, renamed to an
  unknown key, or an array of another dtype or rank; then loaded by ``load_declared`` and used once (a decision,
  a prediction, a sparse code). A clean case loads and gives finite outputs, or raises a ``HandsynError``; a model
  that loads but then fails or answers NaN counts against the loader.
"""
from __future__ import annotations

import io
import json
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np

_INPUTS: dict[str, np.ndarray] = {}


def _declared_mutate(harness: Any, rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
    """Damage one declared key (JSON or array), else the model-file mutations of the harness."""
    if rng.random() < 0.5:
        return harness.model_mutate(rng, data, path)
    members = harness._read_zip(path)
    man = json.loads(members["manifest.json"])
    params = man["params"]
    with np.load(io.BytesIO(members["arrays.npz"]), allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    r = rng.random()
    if r < 0.45 and params:
        key = rng.choice(sorted(params))
        sub = rng.random()
        if sub < 0.6:
            params[key] = harness._random_value(rng)
            what = "key-value"
        elif sub < 0.8:
            del params[key]
            what = "key-dropped"
        else:
            params[rng.choice(("x", key + "_", key.upper(), "coef_", "__class__"))] = params.pop(key)
            what = "key-renamed"
    elif r < 0.55:
        params[rng.choice(("unknown", "metadata2", "pickle"))] = harness._random_value(rng)
        what = "key-extra"
    else:
        key = rng.choice(sorted(arrays))
        a = arrays[key]
        sub = rng.random()
        if sub < 0.3:
            arrays[key] = a.astype(rng.choice((bool, np.int8, np.float32, np.uint64))) if a.dtype.kind != "U" \
                else np.zeros(a.shape)
            what = "array-dtype"
        elif sub < 0.6:
            arrays[key] = a[None] if rng.random() < 0.5 else a.reshape(-1)
            what = "array-rank"
        elif sub < 0.8:
            arrays[rng.choice(("stowaway", key + ".0", "pipeline.0.mean_"))] = arrays.pop(key)
            what = "array-renamed"
        else:
            arrays[key] = harness._array_mutate(rng, a)
            what = "array-value"
        man["arrays"] = sorted(arrays)
    members["manifest.json"] = json.dumps(man).encode()
    members["arrays.npz"] = harness._npz_bytes(arrays)
    return what, harness._write_zip(members)


def _use(path: Path) -> None:
    """Load with the declared loader of the seed's class and use the model once."""
    from handsyn.gestures.dynamic.startstop import STARTSTOP_SCHEMA
    from handsyn.persist.declared import load_declared
    from handsyn.pls.law import LAW_SCHEMA
    from handsyn.synergies.library import LIBRARY_SCHEMA

    name = path.name
    with np.errstate(all="ignore"):
        if name.startswith("startstop"):
            out = load_declared(path, STARTSTOP_SCHEMA).decision_function(_INPUTS["startstop_X"])
        elif name.startswith("pls"):
            out = load_declared(path, LAW_SCHEMA).predict(_INPUTS["pls_X"])
        else:
            lib = load_declared(path, LIBRARY_SCHEMA)
            out = lib.reconstructor.encode(_INPUTS["synergy_P"][0])
            for e in lib.entries.values():
                assert np.isfinite(lib.reconstructor.decode(e.code)).all(), "a library entry decodes to NaN"
    assert np.isfinite(out).all(), "a loaded model answers NaN or inf"


def targets(harness: Any, work: Path) -> list:
    # imported here, before the harness forks its cases
    from handsyn.gestures.dynamic.startstop import StartStopSVM
    from handsyn.pls.law import PLSControlLaw
    from handsyn.synergies.library import GestureLibrary

    src = harness.FIX / "models"
    if not (src / "v1_expected.npz").is_file():
        return []
    with np.load(src / "v1_expected.npz") as z:
        _INPUTS.update({k: z[k] for k in z.files})
    seeds = work / "seeds-persist"
    files = [seeds / "startstop_v1.hsm", seeds / "pls_v1.hpls", seeds / "synergy_v1.hsyn",
             seeds / "startstop_now.hsm", seeds / "pls_now.hpls", seeds / "synergy_now.hsyn"]
    if not (seeds / "DONE").is_file():
        seeds.mkdir(parents=True, exist_ok=True)
        for f in files[:3]:
            shutil.copy(src / f.name, f)
        StartStopSVM.load(files[0]).save(files[3], metadata={"from": "startstop_v1.hsm"})
        X = _INPUTS["pls_X"]
        Y = np.stack([X[:, :3].sum(1), X[:, 3:9].mean(1)], 1)
        PLSControlLaw(2, ["t:x0,x1,x2=y0", "f:x3,x4,x5,x6,x7,x8=y1"]).fit(X, Y).save(files[4], extra={"note": "fuzz"})
        GestureLibrary.load(files[2]).save(files[5])
        (seeds / "DONE").write_text("")
    mutate = lambda rng, data, path: _declared_mutate(harness, rng, data, path)  # noqa: E731
    return [harness.Target("declared-model", [str(f) for f in files], lambda p, s: [], mutate, "", call=_use)]
