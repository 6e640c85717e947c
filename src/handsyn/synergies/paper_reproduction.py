"""Reproduction of the offline experiment of Olikkal et al. (2024) §5.1 (variance explained, sparse reconstruction).

Fold design (28 folds, 20 training / 8 testing gestures, each gesture tested exactly 8 times): with the 28
gestures in table order indexed 0..27, fold k tests gestures ``(k + d) mod 28`` for the offsets
``d ∈ {0, 3, 7, 10, 14, 17, 21, 24}`` (``floor(j · 28 / 8)``, j = 0..7) and trains on the other 20. Every gesture
is in exactly one test position per offset, hence tested 8 times in total; the offsets are spread over the
table so a test set mixes letters and numbers rather than taking a contiguous block (which would, e.g., test
all numbers together). The paper does not publish its splits; this is a balanced cyclic design with the same
counts.

The online variant (§3.4, §5.2): for each gesture, synergies are learned from the other 27 and the gesture is
reconstructed from their bank.
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError
from handsyn.evaluation import cyclic_splits
from handsyn.hand.angles import PAPER_JOINTS, to_pixels
from handsyn.hand_topology import N_LANDMARKS
from handsyn.synergies.bank import paper_shifts
from handsyn.synergies.extraction import TimeVaryingSynergies
from handsyn.synergies.gesture_table import synthetic_gesture_postures, synthetic_gesture_profiles
from handsyn.synergies.movements import movement_windows, shift_benefit
from handsyn.synergies.profiles import DEFAULT_N_SAMPLES, end_posture_from_landmarks, posture_to_velocity_profile
from handsyn.synergies.reconstruct import SparseSynergyReconstructor, reconstruction_accuracy
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["PAPER_RESULTS", "reproduce_olikkal", "results_markdown", "write_reproduction"]

PAPER_RESULTS: dict[str, Any] = {
    "variance_1": 0.656, "variance_1_2": 0.80, "variance_1_6": 0.985, "n_synergies_98": 6,
    "mean_accuracy": 0.957, "worst_gestures": ["7", "8", "Q"], "others_above": 0.90,
}
"""The paper's numbers (§5.1, Fig. 6): variance by synergy 1, 1–2, 1–6; synergies for 98 %; mean accuracy."""

FIG5_GESTURES = ("E", "X", "3")


def reproduce_olikkal(n_samples: int = DEFAULT_N_SAMPLES, shifts: Sequence[int] | None = None, l1_penalty: float = 0.01,
                      variance_threshold: float = 0.98, n_synergies: int | None = 6,
                      l_sweep: Sequence[float] = (0.001, 0.01, 0.1),
                      gestures: tuple[list[str], np.ndarray] | None = None) -> dict[str, Any]:
    """Run the 28-fold cross-validation and the online variant on the synthetic gestures.

    Parameters
    ----------
    n_samples : int
        T.
    shifts : sequence of int, optional
        Bank shifts (default five, :func:`~handsyn.synergies.bank.paper_shifts`).
    l1_penalty : float
        Relative regularisation of Eq. (4) (see :class:`SparseSynergyReconstructor`).
    variance_threshold : float
        Eq. (3) threshold, used for ``n_synergies_98`` per fold.
    n_synergies : int, optional
        Synergies in the bank (the paper uses six); None: as many as the threshold gives in each fold.
    l_sweep : sequence of float
        Extra relative l values whose mean accuracy is reported (sensitivity; the paper gives no l).
    gestures : (names, profiles), optional
        Run the same experiment on other profiles (n, 11, T) (e.g. real ones); the fold design keeps the paper's
        test fraction: ``cyclic_splits(n, round(8 n / 28))`` (:mod:`handsyn.evaluation`).

    Returns
    -------
    dict
        JSON-ready results: see ``docs/synergies.md`` for the keys.
    """
    names, profiles = synthetic_gesture_profiles(n_samples) if gestures is None else gestures
    n = len(names)
    folds = list(cyclic_splits(n, 8 if n == 28 else max(1, round(8 * n / 28))))
    cum = []
    cum_centred = []
    n98 = []
    acc: dict[str, list[float]] = {str(g): [] for g in names}
    names = [str(g) for g in names]
    sweep: dict[float, list[float]] = {float(v): [] for v in l_sweep}
    fold_records = []
    examples: dict[str, Any] = {}
    for k, (train, test) in enumerate(folds):
        model = SparseSynergyReconstructor(n_synergies=n_synergies, variance_threshold=variance_threshold,
                                           shifts=shifts, l1_penalty=l1_penalty).fit(profiles[train])
        ratio = model.all_explained_variance_ratio_
        cum.append(np.cumsum(ratio)[:12])
        centred = TimeVaryingSynergies(n_synergies=1, center=True).fit(profiles[train])
        cum_centred.append(np.cumsum(centred.all_explained_variance_ratio_["all"])[:12])
        n98.append(int(np.searchsorted(np.cumsum(ratio), variance_threshold - 1e-12) + 1))
        rec_fold = {"fold": k, "test": [names[i] for i in test], "accuracy": {}}
        for i in test:
            rec = model.reconstruct(profiles[i])
            a = reconstruction_accuracy(profiles[i], rec)
            acc[names[i]].append(a)
            rec_fold["accuracy"][names[i]] = a
            if names[i] in FIG5_GESTURES and names[i] not in examples:
                examples[names[i]] = {"fold": k, "original": profiles[i], "reconstructed": rec,
                                      "n_nonzero": int(np.count_nonzero(model.last_code_.coef))}
        for v in sweep:
            m2 = SparseSynergyReconstructor(n_synergies=n_synergies, shifts=shifts, l1_penalty=v)
            m2._set_state(model.synergies_, model.explained_variance_ratio_, ratio, model.shifts_)
            sweep[v] += [m2.accuracy(profiles[i]) for i in test]
        fold_records.append(rec_fold)
        if k == 0:
            first_synergies = model.synergies_[:3]
    cum_arr = np.array(cum)
    cum_c = np.array(cum_centred)
    per_gesture = {g: float(np.mean(v)) for g, v in acc.items()}
    online = {}
    for i, g in enumerate(names):
        m = SparseSynergyReconstructor(n_synergies=n_synergies, shifts=shifts, l1_penalty=l1_penalty)
        m.fit(np.delete(profiles, i, 0))
        online[g] = m.accuracy(profiles[i])
    worst = sorted(per_gesture, key=per_gesture.get)[:3]
    per_syn = [{"synergy": j + 1, "variance_ratio_mean": float(np.mean(np.diff(cum_arr, prepend=0, axis=1)[:, j])),
                "cumulative_mean": float(cum_arr[:, j].mean()), "cumulative_min": float(cum_arr[:, j].min()),
                "cumulative_max": float(cum_arr[:, j].max()),
                "cumulative_mean_centred_pca": float(cum_c[:, j].mean())} for j in range(cum_arr.shape[1])]
    return {
        "paper": PAPER_RESULTS,
        "settings": {"n_samples": n_samples, "shifts": list(model.shifts_.tolist()), "l_relative": l1_penalty,
                     "variance_threshold": variance_threshold, "n_synergies_in_bank": model.n_synergies_,
                     "pca": "uncentred SVD of the cascaded velocity matrix (rows = gestures)",
                     "folds": "cyclic, offsets floor(j*28/8), j=0..7", "n_folds": len(folds),
                     "gestures": names},
        "variance_1": float(cum_arr[:, 0].mean()),
        "variance_1_2": float(cum_arr[:, 1].mean()),
        "variance_1_6": float(cum_arr[:, 5].mean()),
        "variance_centred_pca": {"variance_1": float(cum_c[:, 0].mean()), "variance_1_2": float(cum_c[:, 1].mean()),
                                 "variance_1_6": float(cum_c[:, 5].mean()),
                                 "n_synergies_98": int(np.median(
                                     [np.searchsorted(c, variance_threshold - 1e-12) + 1 for c in cum_c]))},
        "n_synergies_98": int(np.median(n98)),
        "n_synergies_98_by_fold": n98,
        "mean_accuracy": float(np.mean(list(per_gesture.values()))),
        "per_gesture_accuracy": per_gesture,
        "per_gesture_accuracy_min": {g: float(np.min(v)) for g, v in acc.items()},
        "tests_per_gesture": {g: len(v) for g, v in acc.items()},
        "worst_gestures": worst,
        "gestures_above_90": int(sum(v > 0.90 for v in per_gesture.values())),
        "mean_accuracy_without_5": float(np.mean([v for g, v in per_gesture.items() if g != "5"])),
        "online_accuracy": online,
        "online_mean_accuracy": float(np.mean(list(online.values()))),
        "l_sweep_mean_accuracy": {str(v): float(np.mean(a)) for v, a in sweep.items()},
        "per_synergy": per_syn,
        "folds": fold_records,
        "_figures": {"cum": cum_arr, "first_synergies": first_synergies, "examples": examples},
    }


def asl_letter_profiles(path: str | os.PathLike[str], n_samples: int = DEFAULT_N_SAMPLES,
                        image_size: tuple[int, int] = (640, 480)) -> tuple[list[str], np.ndarray]:
    """Real end-posture profiles of the table's letters from ``asl_letters.csv`` (raw MediaPipe landmarks).

    Each letter's end posture is the per-joint median of :func:`~handsyn.hand.angles.paper_joint_angles` over its
    frames (image coordinates scaled to ``image_size`` pixels, 4:3 assumed: the recording's size is not given),
    turned into a Gaussian profile from the open palm like the synthetic ones.
    """
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: asl_letters.csv not found")
    df = pd.read_csv(p)
    cols = [f"{a}{i}" for i in range(N_LANDMARKS) for a in "xyz"]
    missing = [c for c in ["label", *cols] if c not in df.columns]
    if missing:
        raise InputError(f"{p}: missing columns {', '.join(missing[:4])}")
    names, profiles = [], []
    for g in synthetic_gesture_postures():
        rows = df[df["label"].astype(str) == g]
        if len(rows) == 0:
            continue
        lm = to_pixels(rows[cols].to_numpy(float).reshape(-1, N_LANDMARKS, 3), *image_size)
        names.append(g)
        profiles.append(posture_to_velocity_profile(end_posture_from_landmarks(lm), n_samples))
    if len(names) < 3:
        raise InputError(f"{p}: fewer than 3 of the table's gestures found")
    return names, np.stack(profiles)


def real_data_summary(path: str | os.PathLike[str], n_samples: int = DEFAULT_N_SAMPLES, l1_penalty: float = 0.01,
                      shifts: Sequence[int] | None = None) -> dict[str, Any]:
    """The experiment on real postures (:func:`asl_letter_profiles`) and synthetic synergies tested on them."""
    names, profiles = asl_letter_profiles(path, n_samples)
    res = reproduce_olikkal(n_samples, shifts, l1_penalty, gestures=(names, profiles), l_sweep=())
    synthetic = SparseSynergyReconstructor(n_synergies=6, shifts=shifts, l1_penalty=l1_penalty).fit(
        synthetic_gesture_profiles(n_samples)[1])
    cross = {g: synthetic.accuracy(p) for g, p in zip(names, profiles)}
    keys = ("variance_1", "variance_1_2", "variance_1_6", "n_synergies_98", "mean_accuracy", "worst_gestures",
            "per_gesture_accuracy", "online_mean_accuracy", "gestures_above_90")
    out = {k: res[k] for k in keys}
    out.update({"source": str(path), "gestures": names, "n_test_per_fold": len(res["folds"][0]["test"]),
                "synthetic_synergies_on_real_accuracy": cross,
                "synthetic_synergies_on_real_mean_accuracy": float(np.mean(list(cross.values())))})
    return out


def movement_summary(angles_deg: np.ndarray, source: str, window_frames: int = 20, smooth_frames: int | None = 11,
                     n_samples: int = DEFAULT_N_SAMPLES, l1_penalty: float = 0.01) -> dict[str, Any]:
    """What the bank's time shifts buy on a real movement recording (see :mod:`handsyn.synergies.movements`).

    Windows of ``window_frames`` frames, leave-one-window-out, 6 synergies; shift sets: none (0 only), the
    paper's five, and dense (every shift −0.2 T … 0.2 T); raw and smoothed angles.
    """
    span = int(round(0.2 * n_samples))
    sets = {"none": [0], "paper (5)": list(paper_shifts(n_samples)), "dense": list(range(-span, span + 1))}
    out: dict[str, Any] = {"source": source, "window_frames": window_frames, "smooth_frames": smooth_frames,
                           "n_frames": int(np.asarray(angles_deg).shape[0])}
    for label, sm in (("raw", None), ("smoothed", smooth_frames)):
        if label == "smoothed" and sm is None:
            continue
        P = movement_windows(angles_deg, window_frames, n_samples=n_samples, smooth_frames=sm)
        out["n_windows"] = int(P.shape[0])
        out[label] = shift_benefit(P, sets, n_synergies=6, l1_penalty=l1_penalty)
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def results_markdown(res: dict[str, Any]) -> str:
    """The reproduction table (ours beside the paper's) as Markdown."""
    p = res["paper"]
    pg = res["per_gesture_accuracy"]
    c = res["variance_centred_pca"]
    lines = [
        "# Olikkal et al. (2024) offline experiment, reproduced",
        "",
        f"Generated by `handsyn synergies reproduce-olikkal`; T = {res['settings']['n_samples']} samples, "
        f"bank = {res['settings']['n_synergies_in_bank']} synergies x shifts {res['settings']['shifts']}, "
        f"l = {res['settings']['l_relative']} x l_max per gesture, {res['settings']['n_folds']} folds "
        "(20 train / 8 test, each gesture tested 8 times).",
        "",
        "| quantity | paper | ours | ours, centred PCA |",
        "|---|---|---|---|",
        *(f"| variance explained, {label} | {_pct(p[key])} | {_pct(res[key])} | {_pct(c[key])} |"
          for label, key in (("synergy 1", "variance_1"), ("synergies 1-2", "variance_1_2"),
                             ("synergies 1-6", "variance_1_6"))),
        f"| synergies for 98 % (Eq. 3) | {p['n_synergies_98']} | {res['n_synergies_98']} | {c['n_synergies_98']} |",
        f"| mean reconstruction accuracy (28 folds) | {_pct(p['mean_accuracy'])} | {_pct(res['mean_accuracy'])} | - |",
        f"| worst gestures | Seven, Eight, Q | {', '.join(res['worst_gestures'])} | - |",
        f"| gestures above 90 % | 25 of 28 | {res['gestures_above_90']} of 28 | - |",
        f"| online model mean accuracy (gesture left out) | (not given) | {_pct(res['online_mean_accuracy'])} | - |",
        "",
        "Mean accuracy for other l (relative): "
        + ", ".join(f"l = {k}: {_pct(v)}" for k, v in res["l_sweep_mean_accuracy"].items()) + ".",
        "",
        "## Per-gesture accuracy (mean over its 8 test folds; online = synergies learned without it)",
        "",
        "| gesture | accuracy | min over folds | online |",
        "|---|---|---|---|",
    ]
    for g in sorted(pg, key=pg.get):
        lines.append(f"| {g} | {_pct(pg[g])} | {_pct(res['per_gesture_accuracy_min'][g])} | "
                     f"{_pct(res['online_accuracy'][g])} |")
    real = res.get("real_asl_letters")
    if real:
        lines += ["", f"## The same experiment on real postures ({len(real['gestures'])} letters of "
                  "`asl_letters.csv`, MediaPipe)", "",
                  "| quantity | synthetic (above) | real postures |", "|---|---|---|",
                  f"| variance explained, synergy 1 / 1-2 / 1-6 | {_pct(res['variance_1'])} / "
                  f"{_pct(res['variance_1_2'])} / {_pct(res['variance_1_6'])} | {_pct(real['variance_1'])} / "
                  f"{_pct(real['variance_1_2'])} / {_pct(real['variance_1_6'])} |",
                  f"| synergies for 98 % | {res['n_synergies_98']} | {real['n_synergies_98']} |",
                  f"| mean accuracy, cross-validated ({real['n_test_per_fold']} test gestures per fold) | "
                  f"{_pct(res['mean_accuracy'])} | {_pct(real['mean_accuracy'])} |",
                  f"| worst | {', '.join(res['worst_gestures'])} | {', '.join(real['worst_gestures'])} |",
                  f"| synthetic synergies reconstructing the real postures | - | "
                  f"{_pct(real['synthetic_synergies_on_real_mean_accuracy'])} |"]
    mov = res.get("real_movement")
    if mov:
        lines += ["", f"## Time shifts on a real movement ({mov['source']}: {mov['n_frames']} frames, "
                  f"{mov['n_windows']} windows of {mov['window_frames']} frames, leave-one-window-out, 6 synergies)",
                  "", "| shifts | raw angles | smoothed (Savitzky-Golay, "
                  f"{mov['smooth_frames']} frames) | coefficients used (smoothed) |", "|---|---|---|---|"]
        for name, raw in mov["raw"].items():
            sm = mov.get("smoothed", {}).get(name)
            lines.append(f"| {name}: {raw['n_shifts']} shift(s) | {_pct(raw['mean_accuracy'])} | "
                         + (f"{_pct(sm['mean_accuracy'])} | {sm['mean_nonzero']:.1f}" if sm else "- | -") + " |")
    lines += ["", "Figures: `variance_explained.png`, `synergies_fig7.png`, `reconstruction_fig5.png`, "
              "`gesture_error_fig6.png`. See `docs/synergies.md` for where and why these numbers differ.", ""]
    return "\n".join(lines)


def write_reproduction(res: dict[str, Any], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``results.json``, ``olikkal_table.md`` and the four figures into ``out_dir``; returns the paths."""
    plt = pyplot()

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = res["_figures"]
    written = []
    public = {k: v for k, v in res.items() if not k.startswith("_")}
    atomic_write_text(out / "results.json", json.dumps(public, indent=2, allow_nan=False) + "\n")
    atomic_write_text(out / "olikkal_table.md", results_markdown(res))
    written += [out / "results.json", out / "olikkal_table.md"]

    cum = figs["cum"]
    k = np.arange(1, cum.shape[1] + 1)
    ratio = np.diff(cum, prepend=0, axis=1)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar(k, ratio.mean(axis=0) * 100, color="tab:blue", alpha=0.6, label="per synergy (mean of 28 folds)")
    ax.errorbar(k, cum.mean(axis=0) * 100, yerr=[(cum.mean(0) - cum.min(0)) * 100, (cum.max(0) - cum.mean(0)) * 100],
                color="k", marker="o", capsize=3, label="cumulative (min-max over folds)")
    ax.axhline(98, color="tab:red", ls="--", lw=1, label="98 % (Eq. 3)")
    ax.plot([1, 2, 6], [65.6, 80, 98.5], "s", color="tab:orange", label="paper")
    ax.set_xlabel("synergy")
    ax.set_ylabel("variance explained (%)")
    ax.set_xticks(k)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    save_figure(fig, out / "variance_explained.png", dpi=110)

    syn = figs["first_synergies"]
    fig, axes = plt.subplots(1, syn.shape[0], figsize=(12, 4), sharey=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        for jj, name in enumerate(PAPER_JOINTS):
            ax.plot(syn[j, jj], label=name, lw=1.2)
        ax.set_title(f"synergy {j + 1}")
        ax.set_xlabel("sample")
    np.atleast_1d(axes)[0].set_ylabel("angular velocity (per unit activation)")
    np.atleast_1d(axes)[-1].legend(fontsize=7, ncol=1, loc="upper right")
    fig.suptitle("First three synthetic kinematic synergies per joint (fold 1; cf. Fig. 7)")
    fig.tight_layout()
    save_figure(fig, out / "synergies_fig7.png", dpi=110)

    ex = figs["examples"]
    fig, axes = plt.subplots(1, len(ex), figsize=(13, 4), sharey=True)
    for ax, (g, e) in zip(np.atleast_1d(axes), ex.items()):
        for jj, name in enumerate(PAPER_JOINTS):
            line, = ax.plot(e["original"][jj], lw=1.5, label=name)
            ax.plot(e["reconstructed"][jj], ls="--", lw=1.2, color=line.get_color())
        acc = reconstruction_accuracy(e["original"], e["reconstructed"])
        ax.set_title(f"{g}: accuracy {100 * acc:.1f} % (fold {e['fold'] + 1}, {e['n_nonzero']} coefficients)")
        ax.set_xlabel("sample")
    np.atleast_1d(axes)[0].set_ylabel("deg / sample (solid: original, dashed: reconstructed)")
    np.atleast_1d(axes)[0].legend(fontsize=6, loc="upper left", ncol=2)
    fig.tight_layout()
    save_figure(fig, out / "reconstruction_fig5.png", dpi=110)

    pg = res["per_gesture_accuracy"]
    names = list(pg)
    err = [100 * (1 - pg[g]) for g in names]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    ax.bar(names, err, color=["tab:red" if g in res["worst_gestures"] else "tab:blue" for g in names])
    ax.axhline(10, color="k", ls=":", lw=1, label="10 % error (90 % accuracy)")
    ax.set_ylabel("mean reconstruction error, Eq. 5 (%)")
    ax.set_title(f"Per-gesture error over the 28 folds (mean accuracy {100 * res['mean_accuracy']:.1f} %; cf. Fig. 6)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "gesture_error_fig6.png", dpi=110)
    written += [out / f for f in ("variance_explained.png", "synergies_fig7.png", "reconstruction_fig5.png",
                                  "gesture_error_fig6.png")]
    return written
