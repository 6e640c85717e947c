"""Reproduce the EMG results of docs/emg.md (writes docs/results/emg/).

    python scripts/evaluate_emg.py [--data ../shared/data] [--out docs/results/emg] [--only NAME ...]

Experiments:
  select   the recogniser's feature set and classifier, chosen by leave-one-cycle-out cross-validation on the 3DC
           *training* cycles of each participant (4 folds, a whole cycle of all 11 classes held out each time);
           the test cycles are not looked at.
  3dc      per-participant accuracy on the 3DC test cycles (train: the 4 train cycles, test: the 4 test cycles,
           per window: 200 ms every 50 ms), the chosen method beside the LDA-on-TD4 floor and the other candidates.
  myo      the same on the Myo data (about 200 Hz): per participant, train on sessions 1-2, test on session 3;
           windows labelled by their last sample (rest or the file's gesture).
  figure   raw EMG, envelope, V(t) and the mitra grasp command of a real power grip (3DC participant 1, test
           cycle 0): the recogniser (trained on the train cycles) picks the posture, V(t) adds the force (Eqs. 9-10,
           K = 60); rest threshold and V = 1 calibrated on that person's train cycle 0.
Takes about 5 minutes on 2 CPU cores.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from provenance import provenance, script_command  # scripts/provenance.py

from handsyn.atomic import atomic_write_text
from handsyn.emg import RestThreshold, linear_envelope
from handsyn.emg.features import FEATURE_SETS
from handsyn.emg.grasp import GRASP_POSTURES, EmgGraspController
from handsyn.emg.readers import MYO_CLASSES, THREEDC_CLASSES, list_emg_files, read_3dc_file, read_myo_file
from handsyn.emg.recognizer import EMG_MODELS, EmgGestureClassifier, make_emg_model
from handsyn.evaluation import confusion_table, group_splits
from handsyn.robots import SynergyMapping, load_robot
from handsyn.viz import pyplot, save_figure

ROOT = Path(__file__).resolve().parents[1]
PARTICIPANTS_3DC = ("Participant1", "Participant2")
FLOOR = ("td4", "lda")


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _3dc(data: Path, part: str, split: str) -> list:
    return [read_3dc_file(i.path) for i in list_emg_files(data / "emg_3dc" / part / split, "3dc")]


def _features(recs: list, feature_set: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Window features and labels per recording (deadzone 0: the features do not depend on the training data)."""
    probe = EmgGestureClassifier(feature_set=feature_set).fit(recs[:2] if len({r.label for r in recs[:2]}) > 1
                                                              else recs)
    X, Y = [], []
    for r in recs:
        F, _ = probe.recording_features(r)
        X.append(F)
        Y.append(np.full(len(F), r.label))
    return X, Y


def select(data: Path, out: Path, results: dict) -> None:
    rows = {}
    for part in PARTICIPANTS_3DC:
        recs = _3dc(data, part, "train")
        cycles = np.array([r.cycle for r in recs])
        for fs in FEATURE_SETS:
            X, Y = _features(recs, fs)
            for model in EMG_MODELS:
                accs = []
                for tr, te in group_splits(cycles):  # leave one cycle out
                    est = make_emg_model(model).fit(np.concatenate([X[i] for i in tr]),
                                                    np.concatenate([Y[i] for i in tr]))
                    Xt, Yt = np.concatenate([X[i] for i in te]), np.concatenate([Y[i] for i in te])
                    accs.append(float(np.mean(est.predict(Xt) == Yt)))
                rows.setdefault(f"{fs}/{model}", {})[part] = float(np.mean(accs))
                log(f"select {part} {fs}/{model}: leave-one-cycle-out {np.mean(accs):.4f}")
    for key, v in rows.items():
        v["mean"] = float(np.mean([v[p] for p in PARTICIPANTS_3DC]))
    best = max(rows, key=lambda k: rows[k]["mean"])
    results["select_3dc_train_cycles_loco"] = {"accuracy": rows, "chosen": best}
    log(f"chosen by cross-validation on the training cycles: {best} ({rows[best]['mean']:.4f})")


def _score_pairs(train: list, test: list, configs: list[tuple[str, str]]) -> dict[str, float]:
    return {f"{fs}/{m}": EmgGestureClassifier(feature_set=fs, model=m).fit(train).score(test) for fs, m in configs}


def eval_3dc(data: Path, out: Path, results: dict) -> None:
    configs = [(fs, m) for fs in FEATURE_SETS for m in EMG_MODELS]
    table = {}
    for part in PARTICIPANTS_3DC:
        train, test = _3dc(data, part, "train"), _3dc(data, part, "test")
        table[part] = _score_pairs(train, test, configs)
        log(f"3dc {part}: " + ", ".join(f"{k} {v:.4f}" for k, v in table[part].items()))
        # confusion of the default model on this participant
        clf = EmgGestureClassifier().fit(train)
        names = [THREEDC_CLASSES[k] for k in range(11)]
        truth, pred = [], []
        for r in test:
            p = clf.predict_recording(r)[1]
            truth.append(np.full(len(p), r.label))
            pred.append(p)
        conf = confusion_table(np.take(names, np.concatenate(truth)), np.take(names, np.concatenate(pred)),
                               labels=names)
        atomic_write_text(out / f"3dc_{part.lower()}_confusion.csv",
                          conf.rename_axis(index="true \\ predicted").to_csv(lineterminator="\n"))
    mean = {k: float(np.mean([table[p][k] for p in PARTICIPANTS_3DC])) for k in table[PARTICIPANTS_3DC[0]]}
    results["3dc_train_to_test_cycles"] = {"per_participant": table, "mean": mean,
                                           "split": "per participant: 4 train cycles -> 4 test cycles; per window "
                                                    "(200 ms every 50 ms)"}
    default = f"{EmgGestureClassifier().feature_set}/{EmgGestureClassifier().model}"
    floor = "/".join(FLOOR)
    md = ["| participant | LDA on TD4 (floor) | default: LDA on td4log+ar | best other candidate |",
          "|---|---|---|---|"]
    for part in PARTICIPANTS_3DC:
        others = {k: v for k, v in table[part].items() if k not in (default, floor)}
        bk = max(others, key=others.get)
        md.append(f"| {part} | {100 * table[part][floor]:.1f} % | {100 * table[part][default]:.1f} % | "
                  f"{bk} {100 * others[bk]:.1f} % |")
    md.append(f"| mean | {100 * mean[floor]:.1f} % | {100 * mean[default]:.1f} % | |")
    md += ["", "All candidates (test cycles):", "", "| method | " + " | ".join(PARTICIPANTS_3DC) + " | mean |",
           "|---|" + "---|" * (len(PARTICIPANTS_3DC) + 1)]
    for k in mean:
        md.append(f"| {k} | " + " | ".join(f"{100 * table[p][k]:.1f} %" for p in PARTICIPANTS_3DC)
                  + f" | {100 * mean[k]:.1f} % |")
    atomic_write_text(out / "3dc_accuracy.md", "\n".join(md) + "\n")


def eval_myo(data: Path, out: Path, results: dict) -> None:
    root = data / "emg_myo" / "_readings_right_hand"
    people = sorted({p.name.split("-")[0] for p in root.iterdir() if p.is_dir()})
    table = {}
    for person in people:
        def recs(sessions: tuple[str, ...]) -> list:
            return [read_myo_file(i.path) for s in sessions for i in list_emg_files(root / f"{person}-{s}", "myo")]
        train, test = recs(("1", "2")), recs(("3",))
        table[person] = _score_pairs(train, test, [FLOOR, ("td4log+ar", "lda")])
        log(f"myo {person}: {table[person]}")
    mean = {k: float(np.mean([table[p][k] for p in people])) for k in table[people[0]]}
    results["myo_sessions_1_2_to_3"] = {"per_participant": table, "mean": mean, "classes": MYO_CLASSES,
                                        "split": "per participant: sessions 1-2 -> session 3; per window (200 ms "
                                                 "every 50 ms), labelled by its last sample"}


def figure(data: Path, out: Path, results: dict) -> None:
    base = data / "emg_3dc" / "Participant1"
    rec = read_3dc_file(base / "test" / "EMG" / "3dc_EMG_gesture_0_7.txt")
    rest = read_3dc_file(base / "train" / "EMG" / "3dc_EMG_gesture_0_0.txt")
    strong = read_3dc_file(base / "train" / "EMG" / "3dc_EMG_gesture_0_7.txt")
    thr = RestThreshold(k=3.0).fit(linear_envelope(rest)).set_maximum(linear_envelope(strong))
    env = linear_envelope(rec)
    v = thr.activation(env)
    spec = load_robot("mitra")
    mapping = SynergyMapping.from_gestures(spec)
    ctrl = EmgGraspController(mapping, gain=60.0)
    clf = EmgGestureClassifier().fit(_3dc(data, "Participant1", "train"))
    starts, pred, _ = clf.predict_recording(rec)
    # EMG alone drives the hand: the latest decision picks the posture (power grip, else the safe posture), and
    # V(t) adds the grasp force (Eqs. 9-10); every command passes the safety filter
    decision = np.full(rec.n_samples, -1)
    for s, p in zip(starts, pred):
        decision[s + clf.window_ - 1:] = p
    dt = 1.0 / rec.rate_hz
    q = np.stack([ctrl.command(GRASP_POSTURES["power_grip"], v[i], dt) if decision[i] == 7
                  else ctrl.filter(spec.safe, dt) for i in range(rec.n_samples)])
    t = rec.times()
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    channels = (0, 3, 6)
    for ch in channels:
        axes[0].plot(t, rec.data[:, ch], lw=0.4, label=rec.channel_names[ch])
    axes[0].set_ylabel("raw EMG (ADC counts)")
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    axes[0].set_title("3DC participant 1, power grip, test cycle 0 (calibrated on train cycle 0)")
    for ch in channels:
        line, = axes[1].plot(t, env[:, ch], label=f"envelope {rec.channel_names[ch]}")
        axes[1].axhline(thr.threshold_[ch], color=line.get_color(), ls=":", lw=0.8)
    axes[1].set_ylabel("linear envelope\n(30 Hz HP, |.|, 1 Hz LP)")
    axes[1].legend(loc="upper right", fontsize=8, ncol=3)
    axes[2].plot(t, v, color="k", label="V(t), mean over channels")
    axes[2].step(starts / rec.rate_hz + clf.window_ / rec.rate_hz, pred == 7, where="post", color="tab:green",
                 alpha=0.6, label="recogniser says power grip")
    axes[2].set_ylabel("activation V(t)")
    axes[2].legend(loc="upper right", fontsize=8)
    for j, name in enumerate(spec.joints):
        axes[3].plot(t, q[:, j], label=name)
    base_q = mapping.map_posture(GRASP_POSTURES["power_grip"])
    axes[3].axhline(spec.upper[1], color="grey", ls="--", lw=0.8, label="finger limit")
    axes[3].axhline(base_q[1], color="tab:orange", ls=":", lw=1.0, label="index, posture alone (V = 0)")
    axes[3].set_ylabel("mitra command (rad)\nEqs. 9-10, K = 60")
    axes[3].set_xlabel("time (s)")
    axes[3].legend(loc="lower right", fontsize=7, ncol=3)
    fig.tight_layout()
    save_figure(fig, out / "power_grip_envelope_command.png")
    held = decision == 7
    results["figure_power_grip"] = {"file": str(rec.source).split("shared/data/")[-1], "V_median": float(np.median(v)),
                                    "V_peak": float(v.max()), "gain_K": 60.0,
                                    "extra_closure_rad_median_while_gripping": float(
                                        np.median(q[held][:, 1:] - base_q[1:])),
                                    "recognised_power_grip_windows": float(np.mean(pred == 7))}
    log(f"figure: {results['figure_power_grip']}")


EXPERIMENTS = {"select": select, "3dc": eval_3dc, "myo": eval_myo, "figure": figure}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "emg")
    ap.add_argument("--only", nargs="*", choices=tuple(EXPERIMENTS), default=None)
    args = ap.parse_args(argv)
    if not (args.data / "emg_3dc").is_dir():
        print(f"{args.data / 'emg_3dc'} not found; pass --data", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "results.json"
    # --only reruns a part: the other experiments' entries are kept, and their commits under "provenance_of"
    results = json.loads(path.read_text()) if path.exists() else {}
    results.pop("provenance", None)
    stamps = results.pop("provenance_of", {})
    started = provenance(script_command([__file__, *(argv if argv is not None else sys.argv[1:])]))
    with threadpool_limits(limits=1):
        for name in args.only or EXPERIMENTS:
            EXPERIMENTS[name](args.data, args.out, results)
            stamps[name] = started
            atomic_write_text(path, json.dumps({**results, "provenance": started, "provenance_of": stamps},
                                               indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
