"""The paper's Table 2 (accuracy vs training samples per class) and Table 3 (test time per sample) on real skeletons.

Protocol (docs/body.md): one key frame per sequence (:func:`~handsyn.body.features.key_frames`), the
fused descriptive-joint features with min-max scaling fitted on the training samples only; for each of
``n_splits`` random splits the subjects are halved (subject-disjoint: nobody is in both halves), ``n`` samples
per class are drawn from the training half and every sequence of the test half is classified by kNN (k = 3) with
Euclidean, PCA (10), LDA (6) and LMNN distances and by the energy-based LMNN classifier.
"""
from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import pandas as pd

from handsyn.body.skeletons import SkeletonSet, joint_indices
from handsyn.errors import InputError
from handsyn.body.energy import EnergyClassifier, metric_knn
from handsyn.body.features import DESCRIPTIVE_JOINTS, REFERENCE_JOINT, FusedFeatures, key_frames
from handsyn.body.sequences import BodySequenceRecognizer
from handsyn.evaluation import PROTOCOLS, subject_splits
from handsyn.viz.figures import pyplot, save_figure

__all__ = ["PAPER_TABLE2", "PAPER_TABLE3", "CLASSIFIERS", "PROTOCOLS", "keyframe_rows", "paper_tables", "plot_table2",
           "sequence_accuracy"]

CLASSIFIERS: tuple[str, ...] = ("KNN (Euclidean)", "KNN (PCA)", "KNN (LDA)", "KNN (LMNN)", "Energy (LMNN)")
_N = (4, 6, 8, 10, 12, 14)
#: Xiao et al. Table 2: accuracy % (mean, std) on their 12 gestures x 25 people, by training samples per class.
PAPER_TABLE2: dict[str, dict[int, tuple[float, float]]] = {
    "KNN (Euclidean)": dict(zip(_N, [(86.51, 2.89), (89.56, 2.43), (91.47, 2.21), (93.00, 1.15), (93.33, 0.73),
                                     (92.27, 2.30)])),
    "KNN (PCA)": dict(zip(_N, [(73.81, 4.78), (84.04, 5.41), (79.31, 3.09), (86.11, 2.75), (88.21, 4.17),
                               (86.67, 3.70)])),
    "KNN (LDA)": dict(zip(_N, [(79.68, 5.33), (90.44, 2.56), (92.35, 2.44), (92.44, 1.34), (94.74, 0.84),
                               (93.48, 1.38)])),
    "KNN (LMNN)": dict(zip(_N, [(86.67, 2.18), (90.35, 2.56), (92.16, 1.80), (93.67, 1.34), (93.85, 1.48),
                                (93.48, 1.15)])),
    "Energy (LMNN)": dict(zip(_N, [(90.00, 3.40), (92.28, 0.85), (94.31, 2.04), (95.22, 1.50), (95.64, 1.39),
                                   (96.52, 2.37)])),
}
#: Xiao et al. Table 3: ms per test sample (i5-2430M, one core).
PAPER_TABLE3: dict[str, dict[int, float]] = {
    "KNN (LDA)": dict(zip(_N, [0.0317, 0.0398, 0.0414, 0.0469, 0.0498, 0.0649])),
    "KNN (LMNN)": dict(zip(_N, [0.0239, 0.0282, 0.0328, 0.0342, 0.0418, 0.0525])),
    "Energy (LMNN)": dict(zip(_N, [0.0959, 0.1074, 0.1273, 0.1359, 0.1610, 0.1943])),
}


def keyframe_rows(data: SkeletonSet, n_keyframes: int = 1, descriptive: Sequence[str] = DESCRIPTIVE_JOINTS,
                  reference: str = REFERENCE_JOINT) -> tuple[np.ndarray, tuple[str, ...]]:
    """One flat fused-input row per sequence (its key frames' joints), and the joint names of the rows."""
    need = (*descriptive, reference)
    idx = joint_indices(data.joints, need, "the key-frame features")
    rows = []
    for i, s in zip(data.ids, data.sequences):
        try:
            rows.append(key_frames(s[:, idx], need, n_keyframes, descriptive, reference).reshape(-1))
        except InputError as exc:
            raise InputError(f"{i}: {exc}") from None
    return np.stack(rows), need


def _make(name: str):
    if name == "Energy (LMNN)":
        return EnergyClassifier(k=3)
    return metric_knn(name[5:-1].lower(), k=3)


def paper_tables(data: SkeletonSet, samples_per_class: Sequence[int] = _N, n_splits: int = 5, seed: int = 0,
                 classifiers: Sequence[str] = CLASSIFIERS, n_keyframes: int = 1) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run the Table 2 / Table 3 protocol.

    Returns
    -------
    accuracy : DataFrame
        Rows: classifier x samples per class; columns ``mean``, ``std`` (%, over splits), ``paper_mean``,
        ``paper_std``, ``n_train_subjects``, ``n_test`` (test sequences per split, mean).
    timing : DataFrame
        Rows: classifier x samples per class; ``ms_per_sample`` (median over splits of predict time / test
        samples, one call for the whole test half), ``fit_ms``, ``paper_ms``.
    """
    if data.labels is None or data.subjects is None:
        raise InputError(f"{data.source}: the protocol needs labels and subjects")
    X, need = keyframe_rows(data, n_keyframes)
    y = data.labels
    subjects = np.unique(data.subjects)
    if len(subjects) < 2:
        raise InputError(f"{data.source}: subject-disjoint splits need at least 2 subjects")
    rng = np.random.default_rng(seed)
    classes = np.unique(y)
    acc: dict[tuple[str, int], list[float]] = {}
    tms: dict[tuple[str, int], list[float]] = {}
    fms: dict[tuple[str, int], list[float]] = {}
    n_test = {}
    for _ in range(n_splits):
        perm = rng.permutation(subjects)
        train_subj = perm[: len(perm) // 2]
        in_train = np.isin(data.subjects, train_subj)
        te = np.flatnonzero(~in_train)
        for n in samples_per_class:
            tr = np.concatenate([rng.choice(np.flatnonzero(in_train & (y == c)),
                                            size=min(n, int((in_train & (y == c)).sum())), replace=False)
                                 for c in classes])
            feat = FusedFeatures(joint_names=need, n_frames=n_keyframes).fit(X[tr])
            Ftr, Fte = feat.transform(X[tr]), feat.transform(X[te])
            n_test.setdefault(n, []).append(len(te))
            for name in classifiers:
                t0 = time.perf_counter()
                clf = _make(name).fit(Ftr, y[tr])
                t1 = time.perf_counter()
                pred = clf.predict(Fte)
                t2 = time.perf_counter()
                acc.setdefault((name, n), []).append(100.0 * float(np.mean(pred == y[te])))
                tms.setdefault((name, n), []).append(1e3 * (t2 - t1) / len(te))
                fms.setdefault((name, n), []).append(1e3 * (t1 - t0))
    rows, trows = [], []
    for (name, n), v in acc.items():
        pm, ps = PAPER_TABLE2.get(name, {}).get(n, (np.nan, np.nan))
        rows.append({"classifier": name, "samples_per_class": n, "mean": np.mean(v), "std": np.std(v),
                     "paper_mean": pm, "paper_std": ps, "n_train_subjects": len(subjects) // 2,
                     "n_test": float(np.mean(n_test[n]))})
        trows.append({"classifier": name, "samples_per_class": n, "ms_per_sample": np.median(tms[(name, n)]),
                      "fit_ms": np.median(fms[(name, n)]),
                      "paper_ms": PAPER_TABLE3.get(name, {}).get(n, np.nan)})
    return pd.DataFrame(rows), pd.DataFrame(trows)


def plot_table2(accuracy: pd.DataFrame, path: str, title: str = "") -> None:
    """Accuracy vs samples per class, ours (solid, std bars) beside the paper's (dashed)."""
    fig, ax = pyplot().subplots(figsize=(7, 4.5))
    for i, (name, g) in enumerate(accuracy.groupby("classifier", sort=False)):
        col = f"C{i}"
        ax.errorbar(g["samples_per_class"], g["mean"], yerr=g["std"], color=col, marker="o", capsize=3,
                    label=f"{name} (ours)")
        if g["paper_mean"].notna().any():
            ax.plot(g["samples_per_class"], g["paper_mean"], color=col, ls="--", alpha=0.6)
    ax.set_xlabel("training samples per class")
    ax.set_ylabel("accuracy on unseen subjects (%)")
    ax.set_title(title or "Table 2 analogue (solid: ours; dashed: paper)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    save_figure(fig, path)


def sequence_accuracy(data: SkeletonSet, method: str, protocol: str = "odd-even") -> dict[str, float]:
    """Accuracy (%) of a :class:`~handsyn.body.sequences.BodySequenceRecognizer` method on unseen
    subjects, pooled over the folds of ``protocol``; also the mean fit time (s) and predict time per sequence (ms)."""
    if data.labels is None or data.subjects is None:
        raise InputError(f"{data.source}: cross-subject evaluation needs labels and subjects")
    right = total = 0
    fit_s, pred_ms = [], []
    for itr, ite in subject_splits(data.subjects, protocol):
        t0 = time.perf_counter()
        # closed-set accuracy: no rejection threshold to calibrate (benchmarks/bench_body_openset.py measures it)
        m = BodySequenceRecognizer(method, reject=False).fit([data.sequences[i] for i in itr], data.labels[itr],
                                                             data.joints, subjects=data.subjects[itr])
        t1 = time.perf_counter()
        pred = m.predict([data.sequences[i] for i in ite], data.joints)
        t2 = time.perf_counter()
        right += int(np.sum(pred == data.labels[ite]))
        total += len(ite)
        fit_s.append(t1 - t0)
        pred_ms.append(1e3 * (t2 - t1) / len(ite))
    return {"accuracy": 100.0 * right / total, "n_test": total, "n_folds": len(fit_s),
            "fit_s": float(np.mean(fit_s)), "predict_ms_per_sequence": float(np.median(pred_ms))}
