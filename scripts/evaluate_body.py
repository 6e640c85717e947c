"""Reproduce the whole-sequence body results of docs/body.md (writes docs/results/body/).

    python scripts/evaluate_body.py [--data ../shared/data] [--out docs/results/body] [--only sequences auto]

Experiments (each writes NAME.json with its provenance, scripts/provenance.py):
  sequences  accuracy on unseen subjects of every body method (``handsyn evaluate-body --protocol ...``):
             MSRAction3D odd-even for the actions all, AS1, AS2, AS3 and upper; MSRAction3D all odd-loso
             (moving-pose, temporal-lda, keyframe-energy: the model-selection protocol); UTKinect loso. One CSV
             per run, named as the CLI names it (sequences_<data>_<actions>_<protocol>.csv), and sequences.json.
  auto       method auto (an inner subject-disjoint cross-validation inside each training fold picks
             moving-pose or temporal-lda) beside the two candidates, MSRAction3D all odd-even and UTKinect loso;
             auto.json also records auto's choice and inner scores per outer fold.
The paper's Table 2/3 analogues (``handsyn evaluate-body`` without --protocol), the social gate
(scripts/select_social_gate.py) and the timings (benchmarks/bench_body.py) are run by ``make results-body``.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits

from provenance import provenance, script_command  # scripts/provenance.py

from handsyn.atomic import atomic_path, atomic_write_text
from handsyn.cli.body import read_body_data
from handsyn.body.evaluation import sequence_accuracy
from handsyn.body.sequences import BODY_METHODS

ROOT = Path(__file__).resolve().parents[1]
MSR, UTK = ("kinect_skeletons/MSRAction3D", "msr3d"), ("kinect_skeletons/UTKinect", "utkinect")
SELECTION_METHODS = ("moving-pose", "temporal-lda", "keyframe-energy")
AUTO_METHODS = ("auto", "moving-pose", "temporal-lda")
SPLIT_NOTE = ("odd-even: subjects 1,3,5,7,9 train, 2,4,6,8,10 test (MSRAction3D); loso: leave one subject out "
              "(UTKinect); odd-loso: leave one odd subject out among the odd subjects only (model selection)")


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _run(data: Path, where: tuple[str, str], actions: str, protocol: str, methods: tuple[str, ...] | list[str],
         out: Path | None) -> tuple[list[dict], list[dict]]:
    """One ``evaluate-body --protocol`` run: its rows (also written as the CLI's CSV into ``out`` unless None) and
    auto's choices."""
    path, fmt = where
    skeletons = read_body_data(str(data / path), fmt, actions)
    name = Path(path).name
    rows, choices = [], []
    catch = _AutoChoices()
    logger = logging.getLogger("handsyn.body.sequences")
    logger.addHandler(catch)
    level = logger.level
    logger.setLevel(logging.INFO)
    try:
        for m in methods:
            log(f"{name} {actions} {protocol} {m}")
            r = sequence_accuracy(skeletons, m, protocol)
            rows.append({"data": name, "actions": actions, "protocol": protocol, "method": m, **r})
            log(f"  -> {r['accuracy']:.1f} % of {r['n_test']} sequences, fit {r['fit_s']:.2f} s")
            if m == "auto":
                choices = list(catch.choices)
    finally:
        logger.removeHandler(catch)
        logger.setLevel(level)
    csv = f"sequences_{name.lower()}_{actions}_{protocol}.csv"
    if out is not None:
        with atomic_path(out / csv) as tmp:
            pd.DataFrame(rows).round(4).to_csv(tmp, index=False)
    return [{"file": csv, **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}}
            for r in rows], choices


class _AutoChoices(logging.Handler):
    """Collects method auto's choice per fit (its INFO line: chosen method and inner scores)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.choices: list[dict[str, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.msg == "body method auto chose %s: %s" and len(record.args or ()) == 2:
            chosen, selection = record.args
            self.choices.append({"chosen": str(chosen), "selection": str(selection)})


def sequences(data: Path, out: Path) -> dict:
    rows: list[dict] = []
    for actions in ("all", "AS1", "AS2", "AS3", "upper"):
        rows += _run(data, MSR, actions, "odd-even", BODY_METHODS, out)[0]
    rows += _run(data, MSR, "all", "odd-loso", SELECTION_METHODS, out)[0]
    rows += _run(data, UTK, "all", "loso", BODY_METHODS, out)[0]
    return {"experiment": "body sequences on unseen subjects", "split_note": SPLIT_NOTE, "results": rows,
            "see_also": "auto.json, social_gate.json (scripts/select_social_gate.py), bench_body_live.csv "
                        "(benchmarks/bench_body.py --parts live)"}


def auto(data: Path, out: Path) -> dict:
    msr_rows, msr_choices = _run(data, MSR, "all", "odd-even", AUTO_METHODS, None)
    utk_rows, utk_choices = _run(data, UTK, "all", "loso", AUTO_METHODS, None)
    return {"experiment": "body method auto: inner subject-disjoint CV picks moving-pose or temporal-lda",
            "split_note": "MSRAction3D odd-even: subjects 1,3,5,7,9 train, 2,4,6,8,10 test, auto's inner CV leaves "
                          "one odd subject out; UTKinect loso: 10 outer folds, auto's inner CV leaves one of the 9 "
                          "training subjects out inside each",
            "load_note": "fit_s is the mean fit time per outer fold, in the same run for all three methods, on "
                         "whatever machine ran it (see provenance)",
            "results": [{k: v for k, v in r.items() if k != "file"} for r in msr_rows + utk_rows],
            "auto_choices_per_outer_fold": {"MSRAction3D": msr_choices, "UTKinect": utk_choices}}


EXPERIMENTS = {"sequences": sequences, "auto": auto}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "body")
    ap.add_argument("--only", nargs="*", choices=tuple(EXPERIMENTS), help="run only these experiments")
    args = ap.parse_args(argv)
    for path, _ in (MSR, UTK):
        if not (args.data / path).is_dir():
            print(f"{args.data / path} not found; pass --data (the shared data folder)", file=sys.stderr)
            return 2
    args.out.mkdir(parents=True, exist_ok=True)
    command = script_command([__file__, *(argv if argv is not None else sys.argv[1:])])
    with threadpool_limits(limits=1):
        for name in args.only or EXPERIMENTS:
            started = provenance(command)
            doc = EXPERIMENTS[name](args.data, args.out)
            atomic_write_text(args.out / f"{name}.json", json.dumps({**doc, "provenance": started}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
