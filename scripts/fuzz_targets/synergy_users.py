"""Fuzz targets of a new user's synergies and of real-movement libraries (issue 24 §1, §4):

* ``user-synergies``: a user synergy file (``handsyn synergies adapt``'s kind ``user-synergies``), mutated like every
  model file, loaded and turned into the synergy mapping of a robot (what ``run --synergies`` does);
* ``glove-table``: a user's glove table (23 DoF columns in radians and a ``motion`` column: two of subject 4's raw
  grasps, shortened) through ``synergies adapt --glove`` (skipped without ../shared/data);
* ``movement-npz``: a camera recording (``world`` landmarks and ``t``, the first 200 frames of the bundled video's
  MediaPipe fixture), its arrays or bytes damaged, through ``synergies real-movements`` beside the intact fixture.
"""
from __future__ import annotations

import io
import os
import random
import zipfile
from pathlib import Path
from typing import Any

import numpy as np


def _npz_mutate(harness: Any, rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
    """One array damaged (shape, dtype, NaN, huge values: the harness' array mutations), else the byte mutations."""
    if rng.random() < 0.6:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        k = rng.choice(sorted(arrays))
        with zipfile.ZipFile(path) as zf:
            members = {n: zf.read(n) for n in zf.namelist()}
        buf = io.BytesIO()
        np.save(buf, harness._array_mutate(rng, arrays[k]), allow_pickle=False)
        members[k + ".npy"] = buf.getvalue()
        return f"array:{k}", harness._write_zip(members)
    return harness.text_mutate(rng, data)


def targets(harness: Any, work: Path) -> list:
    import pandas as pd

    import handsyn.cli.synergies_adapt  # noqa: F401 - imported before the harness forks its cases
    import handsyn.cli.synergies_real  # noqa: F401
    from handsyn.hand.angles import PAPER_JOINTS
    from handsyn.robots import load_robot
    from handsyn.robots.mapping.synergy import SynergyMapping
    from handsyn.synergies.new_user import UserSynergies
    from handsyn.synergies.user_model import UserSynergyModel

    seeds = work / "seeds-synergy-users"
    user, npz = seeds / "user.hsyn", seeds / "movement.npz"
    fixture = harness.FIX / "human_hand_video_landmarks.npz"
    gallery = harness.SHARED / "cyberglove_grasps" / "reach_to_grasp.npz"
    raw = harness.SHARED / "cyberglove_grasps" / "reach_to_grasp_raw.npz"
    glove = seeds / "glove.csv"
    if not (seeds / "DONE").is_file():
        seeds.mkdir(parents=True, exist_ok=True)
        rng = np.random.default_rng(0)
        B = np.linalg.qr(rng.normal(size=(11, 2)))[0] * 20
        off = rng.uniform(10, 50, 11)
        UserSynergyModel.from_synergies(UserSynergies(off, B), "pca", PAPER_JOINTS,
                                        off + rng.normal(size=(30, 2)) @ B.T, {"seed": 0}).save(user)
        with np.load(fixture, allow_pickle=False) as z:
            w = z["world"][:200]
        np.savez(npz, world=w, t=np.arange(len(w)) * 1000 / 30.0)
        if gallery.is_file() and raw.is_file():
            with np.load(gallery, allow_pickle=False) as g, np.load(raw, allow_pickle=False) as r:
                dof = [str(d) for d in g["dof"]]
                parts = [pd.DataFrame(r[f"s4_{o}_angles"][:300], columns=dof).assign(motion=o)
                         for o in ("scissors", "zip_tie")]
            pd.concat(parts).to_csv(glove, index=False)
        (seeds / "DONE").write_text("")
    spec = load_robot("mitra")
    out = str(work / f"out-synusers-{os.getpid()}.hsyn")

    def use_user(p: Path) -> Any:
        return SynergyMapping.from_user(spec, UserSynergyModel.load(p), jit=False)

    out_targets = [
        harness.Target("user-synergies", [str(user)], lambda p, s: [], harness.model_mutate, ".hsyn", call=use_user),
        harness.Target("movement-npz", [str(npz)],
                       lambda p, s: ["synergies", "real-movements", "--landmarks", str(p), str(fixture)],
                       lambda rng, data, path: _npz_mutate(harness, rng, data, path), ".npz"),
    ]
    if glove.is_file():
        out_targets.append(harness.Target(
            "glove-table", [str(glove)],
            lambda p, s: ["synergies", "adapt", "--gallery", str(gallery), "--gallery-subjects", "1,2,3", "--glove",
                          str(p), "--method", "user-pca", "-o", out],
            lambda rng, data, path: harness.text_mutate(rng, data), ".csv"))
    return out_targets
