"""``handsyn synergies evaluate``: synergies for new users (Tucker, PCA, robust PCA, user PCA, auto) by the protocol.

The protocol (docs/synergy-control.md): a user adapts from every 16th sample of their recording and is scored by
the mean absolute error (deg) of the least-squares reconstruction (Eq. 6) of all the other samples from k synergies.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from handsyn.errors import InputError
from handsyn.cli.options import ADAPT_STEP, NEW_USER_METHODS as METHODS

__all__ = ["add_evaluate", "run_evaluate"]


def _subject_list(text: str) -> list[int]:
    try:
        return [int(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        raise argparse.ArgumentTypeError(f"subjects must be comma-separated integers, got {text!r}") from None


def add_evaluate(s: argparse._SubParsersAction) -> None:
    """Add ``evaluate`` to the ``synergies`` sub-commands."""
    e = s.add_parser(
        "evaluate", help="new-user synergies: tucker | pca | rpca | user-pca | auto, MAE by the protocol",
        description="Fit synergies on training subjects and adapt them to new users from every 16th sample of "
                    "their recording; score the mean absolute error (deg) of the other samples reconstructed "
                    "from k synergies. With --test: fit on all --train subjects, adapt to each --test subject; "
                    "without: leave-one-subject-out within --train. NPZ files in the reach_to_grasp.npz layout "
                    "(X_by_subject (samples, joints, subjects), radians). Prints a table, then one JSON line.")
    e.add_argument("--train", required=True, metavar="NPZ", help="training subjects")
    e.add_argument("--test", metavar="NPZ", help="new users (same samples and joints as --train)")
    e.add_argument("--train-subjects", type=_subject_list, metavar="N,N,...", help="use only these subjects")
    e.add_argument("--test-subjects", type=_subject_list, metavar="N,N,...", help="use only these subjects")
    e.add_argument("--method", choices=METHODS, default="auto", help="default auto (the recommended method)")
    e.add_argument("--k", type=int, default=2, help="number of synergies (default 2)")
    e.add_argument("--tucker-rank", type=int, default=8, metavar="J2", help="tucker: sample-mode rank (default 8)")
    e.add_argument("--step", type=int, default=ADAPT_STEP,
                   help=f"adapt from every STEP-th sample (default {ADAPT_STEP}: 250 of 4000)")
    e.add_argument("--in-gallery", action="store_true",
                   help="score the training subjects themselves with all of them in the gallery (paper Fig. 6)")
    e.set_defaults(func=run_evaluate)


def run_evaluate(args: argparse.Namespace) -> int:
    """Handler of ``handsyn synergies evaluate``."""
    import numpy as np
    from handsyn.synergies.new_user import (NewUserSynergies, evaluate_in_gallery, evaluate_left_out,
                                            load_subject_recordings)
    if args.k < 1:
        raise InputError(f"--k must be a positive integer, got {args.k}")
    if args.step < 1:
        raise InputError(f"--step must be a positive integer, got {args.step}")
    X, labels, _ = load_subject_recordings(args.train, args.train_subjects)
    if args.k > X.shape[2]:
        raise InputError(f"--k {args.k}: {args.train} has only {X.shape[2]} joints")
    T, tlabels = None, []
    if args.in_gallery and args.test:
        raise InputError("--in-gallery scores the training subjects; leave out --test")
    if args.test:
        T, tlabels, _ = load_subject_recordings(args.test, args.test_subjects)
        if T.shape[1:] != X.shape[1:]:
            raise InputError(f"{args.test}: (samples, joints) {T.shape[1:]} differ from {args.train}'s "
                             f"{X.shape[1:]}; the protocol pairs them sample by sample")
    elif not args.in_gallery and X.shape[0] < 2:
        raise InputError(f"{args.train}: leave-one-subject-out needs two or more subjects, it holds "
                         f"{X.shape[0]}; give --test")
    model = NewUserSynergies(args.method, args.k, tucker_rank=args.tucker_rank, step=args.step)
    t0 = time.perf_counter()
    try:   # what the protocol itself refuses (too few adaptation samples for k, too short a recording)
        if args.in_gallery:
            res, names, split = evaluate_in_gallery(X, model), labels, "training subjects, all in the gallery"
        elif T is not None:
            res, names, split = evaluate_left_out(X, model, T), tlabels, f"fit on subjects {labels}"
        else:
            res, names, split = evaluate_left_out(X, model), labels, "leave-one-subject-out"
    except InputError as exc:
        raise InputError(f"{args.test or args.train}: {exc}") from None
    seconds = time.perf_counter() - t0
    mae = {str(names[i]): float(np.degrees(v)) for i, v in res.items()}
    mean = float(np.mean(list(mae.values())))
    n_ad = len(range(0, X.shape[1], args.step))
    out = sys.stdout
    print(f"method {args.method}, k = {args.k}, {split}; adapt from {n_ad} of {X.shape[1]} samples "
          f"(every {args.step}th), score the other {X.shape[1] - n_ad}; {seconds:.1f} s", file=out)
    print("subject  MAE (deg)", file=out)
    for s, v in mae.items():
        print(f"{s:>7}  {v:9.3f}", file=out)
    print(f"{'mean':>7}  {mean:9.3f}", file=out)
    print(json.dumps({"method": args.method, "k": args.k, "subjects": mae, "mean": mean}), file=out)
    return 0
