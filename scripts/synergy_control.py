"""Synergy-control results on the real CyberGlove grasps (West & Hogan, 4 subjects): Tables I-III analogues,
few-sensor control and the paired tables for ``handsyn pls fit``.

    python scripts/synergy_control.py [--data ../shared/data/cyberglove_grasps] [-o OUT_DIR] [--no-paired-tables]

Writes ``OUT_DIR/results.json`` (with its provenance), ``OUT_DIR/tables.md``, ``OUT_DIR/new_users.md`` (new-user
synergies per subject: every method of ``handsyn synergies evaluate`` at k = 2 and 3, left out and in the gallery)
and the paired tables ``glove_human.csv`` / ``sr_fingers_robot.csv`` (human glove angles in degrees with a
``subject`` column; the rule's robot angles in rad; about 3 MB, left out with ``--no-paired-tables``).
Every held-out number is leave-one-subject-out; the robot postures come from the stated rule in
:mod:`handsyn.pls.pairing` (the paper's person-chosen pairs are not available).
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from provenance import provenance  # scripts/provenance.py

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.datasets.cyberglove import load_cyberglove_grasps
from handsyn.robots import load_robot
from handsyn.pls.pairing import postures_from_glove
from handsyn.pls.law import PLSControlLaw, error_summary

ROOT = Path(__file__).resolve().parents[1]
THUMB = ("T_Rot", "T_MCP", "T_IP", "T_ABD")
FINGERS = tuple(f"{f}_{j}" for f in "IMRL" for j in ("MCP", "PIP", "DIP", "ABD"))
HAND = THUMB + FINGERS                       # the 5-fingered hand: palm arch and wrist left out
RT, RF = ("rt_j1", "rt_j2", "rt_j3"), ("rf_j1", "rf_j2", "rf_j3")
STRETCH = {"thumb": ("T_MCP", "T_IP"), "index": ("I_MCP", "I_PIP", "I_DIP"), "middle": ("M_MCP", "M_PIP", "M_DIP")}
"""A stretch sensor along a digit's back lengthens with the sum of its flexion angles."""


def pca_share(Z: np.ndarray, n: int = 2) -> list[float]:
    """Variance share (%) of the first ``n`` principal components of the centred Z."""
    s = np.linalg.svd(Z - Z.mean(axis=0), compute_uv=False) ** 2
    return (100 * s[:n] / s.sum()).tolist()


def table_one(H: pd.DataFrame, R: pd.DataFrame) -> dict[str, list[float]]:
    """PCA variance of the 5- and 7-fingered hand, whole and per sub-synergy group (Tables I/III form)."""
    groups = {"5-finger: whole hand": (HAND, ()), "5-finger: thumb": (THUMB, ()), "5-finger: 4 fingers": (FINGERS, ()),
              "7-finger: whole": (HAND, RT + RF), "7-finger: thumb+RT": (THUMB, RT),
              "7-finger: 4 fingers+RF": (FINGERS, RF)}
    out = {}
    for name, (h, r) in groups.items():
        Z = np.concatenate([np.radians(H[list(h)].to_numpy()), R[list(r)].to_numpy()], axis=1)
        out[name] = pca_share(Z)
    return out


def pls_tables(H: pd.DataFrame, R: pd.DataFrame, subj: np.ndarray, k: int) -> dict[str, dict]:
    """Table II (variance per PLS component, whole and per group) and the held-out error distribution (Fig. 8)."""
    X, Y = H[list(HAND)].to_numpy(), R[list(RT + RF)].to_numpy()
    settings = {"X -> Y": None, "sub-synergy groups": ["thumb:T_*=rt_*", "fingers:I_*,M_*,R_*,L_*=rf_*"]}
    out = {}
    for name, groups in settings.items():
        law = PLSControlLaw(k, groups, HAND, RT + RF).fit(X, Y)
        E = np.empty_like(Y)
        for s in np.unique(subj):
            te = subj == s
            E[te] = PLSControlLaw(k, groups, HAND, RT + RF).fit(X[~te], Y[~te]).errors(X[te], Y[te])
        out[name] = {"variance": {v.name: {"input": (100 * v.x).tolist(), "output": (100 * v.y).tolist(),
                                           "joint": (100 * v.joint).tolist()} for v in law.variance_},
                     "held_out": error_summary(np.degrees(E)), "training": error_summary(np.degrees(law.errors(X, Y)))}
    return out


def _ols(Xtr: np.ndarray, Ytr: np.ndarray) -> np.ndarray:
    A = np.concatenate([Xtr, np.ones((len(Xtr), 1))], axis=1)
    return np.linalg.lstsq(A, Ytr, rcond=None)[0]


def _apply(W: np.ndarray, X: np.ndarray) -> np.ndarray:
    return X @ W[:-1] + W[-1]


def few_sensors(G: np.ndarray, dof: tuple[str, ...], R: np.ndarray) -> dict:
    """All 23 joints (and the SR fingers) from 3 sensors, leave-one-subject-out, and the best 3-joint choice."""
    S = G.shape[0]
    idx = {n: dof.index(n) for n in dof}
    stretch = np.stack([G[..., [idx[j] for j in js]].sum(axis=-1) for js in STRETCH.values()], axis=-1)
    res: dict = {"sensors": {k: list(v) for k, v in STRETCH.items()}}
    per_joint, overall, mean_base, robot = [], [], [], []
    chosen, best_err = [], []
    triples = list(itertools.combinations(range(len(dof)), 3))
    for u in range(S):
        tr = [s for s in range(S) if s != u]
        Xtr, Ytr = stretch[tr].reshape(-1, 3), G[tr].reshape(-1, len(dof))
        W = _ols(Xtr, Ytr)
        E = np.degrees(np.abs(_apply(W, stretch[u]) - G[u]))
        per_joint.append(E.mean(axis=0))
        overall.append(float(E.mean()))
        mean_base.append(float(np.degrees(np.abs(Ytr.mean(axis=0) - G[u]).mean())))
        Wr = _ols(Xtr, R[tr].reshape(-1, R.shape[2]))
        robot.append(error_summary(np.degrees(_apply(Wr, stretch[u]) - R[u])))
        # the best 3 glove joints, chosen on the training subjects only (least squares through the Gram matrix)
        A = np.concatenate([Ytr, np.ones((len(Ytr), 1))], axis=1)
        gram, cross, yy = A.T @ A, A.T @ Ytr, float(np.sum(Ytr ** 2))
        best, best_sse = None, np.inf
        for t in triples:
            c = list(t) + [len(dof)]
            sol = np.linalg.solve(gram[np.ix_(c, c)], cross[c])
            sse = yy - float(np.sum(cross[c] * sol))
            if sse < best_sse:
                best, best_sse = t, sse
        W3 = _ols(Ytr[:, list(best)], Ytr)
        best_err.append(float(np.degrees(np.abs(_apply(W3, G[u][:, list(best)]) - G[u]).mean())))
        chosen.append([dof[i] for i in best])
    res["stretch_mae_deg"] = overall
    res["stretch_mae_mean"] = float(np.mean(overall))
    res["per_joint_mae_deg"] = dict(zip(dof, np.mean(per_joint, axis=0).tolist()))
    res["mean_posture_mae_mean"] = float(np.mean(mean_base))
    res["best_triple"] = chosen
    res["best_triple_mae_deg"] = best_err
    res["best_triple_mae_mean"] = float(np.mean(best_err))
    res["stretch_to_sr_fingers"] = {"within_10deg": float(np.mean([r["within"] for r in robot])),
                                    "mae_deg": float(np.mean([r["mae"] for r in robot]))}
    return res


def markdown(t1: dict, t2: dict, fs: dict, k: int) -> str:
    lines = ["## Table I/III analogue: PCA variance (%) on the real glove grasps, pooled, each subject centred",
             "", "| group | PC1 | PC2 | PC1+PC2 |", "|---|---|---|---|"]
    lines += [f"| {g} | {a:.1f} | {b:.1f} | {a + b:.1f} |" for g, (a, b) in t1.items()]
    lines += ["", f"## Table II analogue: variance (%) per PLS component (input / output), {k} components", "",
              "| setting | group | PC1 in | PC1 out | PC2 in | PC2 out | PC1+2 in | PC1+2 out | held-out within ±10° |",
              "|---|---|---|---|---|---|---|---|---|"]
    for name, r in t2.items():
        for g, v in r["variance"].items():
            i, o = v["input"], v["output"]
            lines.append(f"| {name} | {g} | {i[0]:.1f} | {o[0]:.1f} | {i[1]:.1f} | {o[1]:.1f} | {i[0] + i[1]:.1f} | "
                         f"{o[0] + o[1]:.1f} | {100 * r['held_out']['within']:.1f} % |")
    lines += ["", "## Few sensors (leave-one-subject-out)", "",
              f"- 3 stretch sensors (thumb, index, middle flexion sums) -> 23 joints: MAE "
              f"{fs['stretch_mae_mean']:.2f} deg (per subject {', '.join(f'{v:.2f}' for v in fs['stretch_mae_deg'])}); "
              f"the training-mean posture: {fs['mean_posture_mae_mean']:.2f} deg",
              f"- best 3 glove joints (chosen on the training subjects): MAE {fs['best_triple_mae_mean']:.2f} deg; "
              f"chosen: {'; '.join(', '.join(t) for t in fs['best_triple'])}",
              f"- 3 stretch sensors -> SR fingers (rule pairs): {100 * fs['stretch_to_sr_fingers']['within_10deg']:.1f} % "
              f"within ±10°, MAE {fs['stretch_to_sr_fingers']['mae_deg']:.2f} deg",
              f"- calibrated (each user's own mean posture subtracted, as a zero-pose calibration would): stretch "
              f"sensors {fs['calibrated']['stretch_mae_mean']:.2f} deg (mean posture "
              f"{fs['calibrated']['mean_posture_mae_mean']:.2f}), best 3 joints "
              f"{fs['calibrated']['best_triple_mae_mean']:.2f} deg "
              f"({'; '.join(', '.join(t) for t in fs['calibrated']['best_triple'])}), SR fingers "
              f"{100 * fs['calibrated']['stretch_to_sr_fingers']['within_10deg']:.1f} % within ±10°", "",
              "Per joint, uncalibrated, 3 stretch sensors:", "",
              "| joint | " + " | ".join(fs["per_joint_mae_deg"]) + " |",
              "|---|" + "---|" * len(fs["per_joint_mae_deg"]),
              "| MAE (deg) | " + " | ".join(f"{v:.1f}" for v in fs["per_joint_mae_deg"].values()) + " |"]
    return "\n".join(lines) + "\n"


NEW_USER_METHODS = ("tucker", "pca", "rpca", "user-pca", "auto")
NEW_USER_KS = (2, 3)


def new_users(npz: Path) -> tuple[list[dict], str]:
    """MAE (deg) per subject of each new-user method (k = 2, 3), left out (leave-one-subject-out) and in the
    gallery (all four subjects fitted), the protocol of ``handsyn synergies evaluate``; rows and a markdown table."""
    from handsyn.synergies.new_user import (ADAPT_STEP, NewUserSynergies, evaluate_in_gallery, evaluate_left_out,
                                            load_subject_recordings)

    X, labels, _ = load_subject_recordings(str(npz), None)
    rows = []
    for k, method in itertools.product(NEW_USER_KS, NEW_USER_METHODS):
        for split, run in (("left out", evaluate_left_out), ("training", evaluate_in_gallery)):
            res = run(X, NewUserSynergies(method, k))
            mae = {str(labels[i]): float(np.degrees(v)) for i, v in res.items()}
            rows.append({"split": split, "method": method, "k": k, "subjects": mae,
                         "mean": float(np.mean(list(mae.values())))})
    n_ad = len(range(0, X.shape[1], ADAPT_STEP))
    subjects = list(rows[0]["subjects"])
    md = ["# New-user synergies on the CyberGlove grasps: MAE (deg) per subject", "",
          f"Protocol: adapt from every {ADAPT_STEP}th sample ({n_ad} of {X.shape[1]}), score the other "
          f"{X.shape[1] - n_ad} samples, each reconstructed from k",
          "synergies by least squares (Eq. 6); MAE over all 23 joints. Left out = leave-one-subject-out over "
          "subjects 1-4",
          "(Fig. 7 form); training = all four subjects in the gallery (Fig. 6 form, `--in-gallery`).",
          f"Reproduce: `python scripts/synergy_control.py` (this file), one row: `handsyn synergies evaluate --train "
          f"../shared/data/cyberglove_grasps/{npz.name} --method M --k K [--in-gallery]`.", "",
          "| split | method | k | " + " | ".join(f"subject {s}" for s in subjects) + " | mean |",
          "|---|---|---|" + "---|" * (len(subjects) + 1)]
    md += [f"| {r['split']} | {r['method']} | {r['k']} | " + " | ".join(f"{v:.2f}" for v in r["subjects"].values())
           + f" | {r['mean']:.2f} |" for r in rows]
    return rows, "\n".join(md) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "cyberglove_grasps"))
    ap.add_argument("-o", "--output", default="synergy_control_out")
    ap.add_argument("-k", type=int, default=3, help="PLS components (default 3, as in the paper)")
    ap.add_argument("--no-paired-tables", action="store_true",
                    help="do not write glove_human.csv / sr_fingers_robot.csv (about 3 MB)")
    args = ap.parse_args(argv)
    prov = provenance()
    data = load_cyberglove_grasps(args.data)
    spec = load_robot("sr_fingers")
    G = data.angles                                                        # (S, N, 23) rad
    R = np.stack([postures_from_glove(g, data.dof, spec) for g in G])    # (S, N, 6) rad
    subj = np.repeat(data.subjects, G.shape[1])
    Gc = G - G.mean(axis=1, keepdims=True)
    Rc = R - R.mean(axis=1, keepdims=True)
    Hc = pd.DataFrame(np.degrees(Gc.reshape(-1, G.shape[2])), columns=data.dof)
    Rcd = pd.DataFrame(Rc.reshape(-1, R.shape[2]), columns=spec.joints)
    H = pd.DataFrame(np.degrees(G.reshape(-1, G.shape[2])), columns=data.dof)
    Rd = pd.DataFrame(R.reshape(-1, R.shape[2]), columns=spec.joints)
    with threadpool_limits(1):
        t1 = table_one(Hc, Rcd)
        t2 = pls_tables(H, Rd, subj, args.k)
        fs = few_sensors(G, data.dof, R)
        fs["calibrated"] = few_sensors(Gc, data.dof, Rc)   # each user's mean posture known (a glove calibration)
        data_path = Path(args.data)
        nu_rows, nu_md = new_users(data_path if data_path.suffix == ".npz" else data_path / "reach_to_grasp.npz")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", json.dumps({"table_1": t1, "table_2": t2, "few_sensors": fs,
                                                        "new_users": nu_rows, "provenance": prov}, indent=2) + "\n")
    md = markdown(t1, t2, fs, args.k)
    atomic_write_text(out / "tables.md", md)
    atomic_write_text(out / "new_users.md", nu_md)
    written = ["results.json", "tables.md", "new_users.md"]
    if not args.no_paired_tables:
        with atomic_path(out / "glove_human.csv") as tmp:
            H.assign(subject=subj).to_csv(tmp, index=False)
        with atomic_path(out / "sr_fingers_robot.csv") as tmp:
            Rd.to_csv(tmp, index=False)
        written += ["glove_human.csv", "sr_fingers_robot.csv"]
    print(md)
    print(nu_md)
    print(f"wrote {out}/: {', '.join(written)}")


if __name__ == "__main__":
    sys.exit(main())
