"""``handsyn emg envelope|train|predict|adapt|calibrate|grasp|live|replay``: EMG files and LSL streams -> envelope,
gesture recogniser, session adaptation, grasp commands."""
from __future__ import annotations

import argparse
import contextlib
import csv
import importlib
import math
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from handsyn.atomic import atomic_path
from handsyn.errors import InputError, excerpt
from handsyn.extras import require
from handsyn.cli.options import (EMG_FEATURE_SETS as FEATURE_SETS, EMG_FORMATS, EMG_MODELS, GRASP_POSTURES,
                                 MAX_MODEL_WINDOW_MS)

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd
    from handsyn.emg.envelope import EnvelopeSpec, RestThreshold
    from handsyn.emg.grasp import EmgGraspController

__all__ = ["register"]

#: ``emg replay`` streams this long after a receiver appears: it shows when its inlet asks for the stream's
#: description, and the samples pushed before the inlet has subscribed (about 0.5 s later) never reach it
REPLAY_SETTLE_S = 1.0
#: Largest K of Eq. 9 (deg per unit V): raw ADC-count activations can need a small K, never a larger one; beyond
#: this every command is at a joint limit (and near 1e308 K*V overflows).
MAX_GAIN = 1e6


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add ``emg envelope``, ``emg train``, ``emg predict``, ``emg adapt``, ``emg calibrate`` and ``emg grasp``."""
    emg = sub.add_parser("emg", help="surface EMG: envelope, grasp/wrist-motion recogniser, grasp force",
                         description="Surface EMG files (3DC armband, Myo armband): the linear envelope of Kim et "
                                     "al., a per-person gesture recogniser, and grasp commands (Eqs. 9-10).")
    emg.set_defaults(func=lambda args: _help(emg))
    cmds = emg.add_subparsers(dest="emg_command", metavar="COMMAND")

    def add_input_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--format", choices=EMG_FORMATS, default=None,
                       help="file format (default: from the file name or the values per line)")
        p.add_argument("--rate", type=float, default=None,
                       help="sampling rate, Hz (default: the format's, 1000 for 3dc, 200 for myo)")

    e = cmds.add_parser("envelope", help="linear envelope (and V(t) above a rest threshold) of one EMG file",
                        description="Zero-phase linear envelope of every channel: high-pass, rectify, low-pass "
                                    "(4th-order Butterworth, 30 Hz / 1 Hz by default, Kim et al.). With --rest, "
                                    "also the rest threshold and the activation V(t) (mean over channels).")
    e.add_argument("file", help="EMG file")
    add_input_opts(e)
    e.add_argument("--highpass", type=float, default=30.0, help="high-pass cut-off, Hz (default 30)")
    e.add_argument("--lowpass", type=float, default=1.0, help="low-pass cut-off, Hz (default 1)")
    e.add_argument("--order", type=int, default=4, help="Butterworth order (default 4)")
    e.add_argument("--rest", default=None, help="rest recording of the same person (threshold calibration)")
    e.add_argument("--k", type=float, default=3.0, help="threshold = rest mean + k * rest std (default 3)")
    e.add_argument("-o", "--output", required=True, help="output CSV: time_s, env_<channel>..., [activation]")
    e.set_defaults(func=_envelope)

    t = cmds.add_parser("train", help="train a per-person gesture recogniser on a folder of EMG files",
                        description="Train a windowed time-domain-feature recogniser on every file of DIR (one "
                                    "person; 3DC files are labelled by their name, Myo files per sample).")
    t.add_argument("--data", required=True, help="folder of EMG files (searched recursively)")
    t.add_argument("--format", choices=EMG_FORMATS, required=True)
    t.add_argument("--model", choices=EMG_MODELS, default="auto",
                   help="classifier (default auto: LDA, with Ledoit-Wolf shrinkage (slda) when there are few "
                        "training windows; chosen by measurement)")
    t.add_argument("--features", choices=tuple(FEATURE_SETS), default="tdpsd+cov",
                   help="feature set (default tdpsd+cov: TD-PSD + channel log-covariance; td4log+ar the previous "
                        "default; td4 = Hudgins' MAV, WL, ZC, SSC, the standard baseline)")
    t.add_argument("--window-ms", type=float, default=250.0, help="window length, ms (default 250)")
    t.add_argument("--step-ms", type=float, default=50.0, help="step between windows, ms (default 50)")
    t.add_argument("--label-delay", default="auto", metavar="MS|auto",
                   help="per-sample (cue) labels, Myo: a window takes the cue this many ms before its last sample, "
                        "and windows across a change are left out (default auto: the person's reaction delay, "
                        "measured on these files' EMG; 0: the cue at the window's end)")
    t.add_argument("--no-recenter", dest="recenter", action="store_false",
                   help="do not re-centre each session's features on their mean (sessions: the files' folders)")
    t.add_argument("-o", "--output", required=True, help="model file to write")
    t.set_defaults(func=_train)

    p = cmds.add_parser("predict", help="recognise the gesture of every window of every EMG file",
                        description="One row per window: file (its name; the path relative to DIR when names "
                                    "repeat), start (first sample of the window), predicted (class number), "
                                    "score (its probability).")
    p.add_argument("model", help="model file from 'handsyn emg train'")
    p.add_argument("data", help="folder of EMG files, or one file")
    p.add_argument("--format", choices=EMG_FORMATS, required=True)
    p.add_argument("-o", "--output", required=True, help="output CSV")
    p.add_argument("--align", default=None, metavar="PATH",
                   help="EMG file or folder of this session (unlabelled, a few seconds of the usual gestures): "
                        "undo a rotation of the armband by whole electrodes before predicting")
    p.add_argument("--adapt", default=None, metavar="PATH",
                   help="EMG file or folder of this session (unlabelled, e.g. 10 s of each gesture's recording): "
                        "--align, then re-centre the features on this session and adapt the class means to it "
                        "(labels are not read)")
    p.set_defaults(func=_predict)

    ad = cmds.add_parser("adapt", help="adapt a recogniser to a new session from unlabelled EMG, and save it",
                         description="Align the channels, re-centre the features and adapt the class means of a "
                                     "model from unlabelled EMG of a new session (e.g. 10 s of each gesture's "
                                     "recording), and write the adapted model (for 'emg live' or 'emg predict').")
    ad.add_argument("model", help="model file from 'handsyn emg train'")
    ad.add_argument("data", help="EMG file or folder of the new session (labels are not read)")
    ad.add_argument("--format", choices=EMG_FORMATS, required=True)
    ad.add_argument("-o", "--output", required=True, help="adapted model file to write")
    ad.set_defaults(func=_adapt)

    c = cmds.add_parser("calibrate", help="store a person's rest threshold and maximal contraction for emg grasp",
                        description="Measure the rest threshold (rest envelope mean + k std per channel) and the "
                                    "maximal voluntary contraction (MVC: its envelope's 95th percentile counts as "
                                    "V = 1) of one person on one armband, and store them; 'emg grasp' then reads "
                                    "V(t) normalised to this MVC by default (Eqs. 9-10 take V normalised).")
    c.add_argument("--rest", required=True, help="rest recording (relaxed forearm)")
    c.add_argument("--max", dest="maximum", required=True, nargs="+", metavar="MVC",
                   help="maximal contraction recording(s) of the same person (several count together)")
    add_input_opts(c)
    c.add_argument("--k", type=float, default=3.0, help="threshold = rest mean + k * rest std (default 3)")
    c.add_argument("-o", "--output", default=None,
                   help="calibration file (default: the stored one, $HANDSYN_EMG_CALIBRATION or "
                        "~/.config/handsyn/emg_calibration.hsm)")
    c.set_defaults(func=_calibrate)

    g = cmds.add_parser("grasp", help="robot grasp commands from EMG and a held posture (Eqs. 9-10), optionally "
                                      "on a simulated object with contact",
                        description="V(t) above the rest threshold, normalised to the person's calibrated maximal "
                                    "contraction, raises the held posture's synergy coefficients (Eq. 9) and the "
                                    "robot synergies turn them into joint targets (Eq. 10); every command passes "
                                    "the robot's joint and velocity limits. V(t) is normalised by --calibration, "
                                    "else --rest with --max, else the stored calibration ('emg calibrate'); with "
                                    "none, by this recording's own strongest contraction, with a warning. With "
                                    "--sim the commands close the hand on an object in MuJoCo (contact physics) "
                                    "and the grip force, penetration, slip and time to grip are measured.")
    g.add_argument("file", nargs="?", default=None, help="EMG file of the grasp (or --lsl-name for a live stream)")
    add_input_opts(g)
    g.add_argument("--calibration", default=None, metavar="FILE", help="calibration from 'handsyn emg calibrate'")
    g.add_argument("--rest", default=None, help="rest recording of the same person (threshold calibration)")
    g.add_argument("--max", dest="maximum", default=None, nargs="+", metavar="MVC",
                   help="maximal voluntary contraction(s) (MVC) of the same person, with --rest: their envelope "
                        "(95th percentile, per channel) counts as V = 1")
    g.add_argument("--raw-activation", action="store_true", help=argparse.SUPPRESS)   # refused, with why
    g.add_argument("--robot", default="mitra", help="robot name or YAML (default mitra)")
    g.add_argument("--grasp", choices=tuple(GRASP_POSTURES), default="power_grip", help="held posture")
    g.add_argument("--posture-landmarks", default=None, metavar="TABLE",
                   help="the camera's choice of grasp: a landmark table (handsyn landmarks CSV/Parquet); the "
                        "posture is the 11 paper joint angles of row --row (instead of --grasp)")
    g.add_argument("--row", type=int, default=0, help="row of --posture-landmarks (default 0)")
    g.add_argument("--gain", type=float, default=60.0,
                   help="K of Eq. 9, deg along the synergies per unit V (default 60: at V = 1, the MVC, a power "
                        "grip closes about a third further)")
    sim = g.add_argument_group("simulated contact (--sim)")
    sim.add_argument("--sim", action="store_true", help="close the hand on a free object in MuJoCo")
    sim.add_argument("--object", choices=("auto", "capsule", "sphere"), default="auto",
                     help="object shape, fitted to the posture (default auto: a handle for the power grip, a ball "
                          "else)")
    sim.add_argument("--mass", type=float, default=0.1, help="object mass, kg (default 0.1)")
    sim.add_argument("--friction", type=float, default=0.8, help="sliding friction (default 0.8)")
    sim.add_argument("--release", type=float, default=None, metavar="S",
                     help="when the support lets go, s after the EMG starts (default: 1 s after V first reaches "
                          "0.05)")
    sim.add_argument("--emg-stops", type=float, default=None, metavar="S",
                     help="test: the EMG stream stops at S s (the grip holds, then relaxes)")
    sim.add_argument("--camera-stops", type=float, default=None, metavar="S",
                     help="test: the camera stream stops at S s (the posture holds, then the hand opens)")
    sim.add_argument("--render", default=None, metavar="PATH",
                     help="a PNG of the grip at the end, or an MP4 of the whole grasp (with --curve: a PNG of the "
                          "grip at no EMG beside the strongest level, paper 003 Fig. 10)")
    sim.add_argument("--curve", default=None, metavar="V,V,...",
                     help="instead of an EMG file: the steady grip at these constant activations (e.g. "
                          "0,0.1,0.25,0.5,1): force on the support and held, slip, penetration, one row each")
    live = g.add_argument_group("live EMG over LSL (instead of FILE)")
    live.add_argument("--lsl-name", default=None, help="stream name to match (implies --sim)")
    live.add_argument("--lsl-type", default="EMG", help="stream type to match (default EMG)")
    live.add_argument("--lsl-source-id", default=None, help="stream source id to match")
    live.add_argument("--timeout", type=float, default=10.0, help="how long to look for the stream, s")
    live.add_argument("--seconds", type=float, default=10.0, help="how long to run live, s (default 10)")
    g.add_argument("-o", "--output", required=True,
                   help="output CSV: time_s, activation, <joint>... (rad); with --sim also force_n, "
                        "penetration_mm, slip_mm, contacts, state")
    g.set_defaults(func=_grasp)

    lv = cmds.add_parser("live", help="recognise gestures live from an LSL EMG stream",
                         description="Read an EMG stream from Lab Streaming Layer and recognise every window as it "
                                     "completes; one CSV row per window: time_s (LSL time of its last sample), "
                                     "start (sample index since the stream opened), predicted, score. With "
                                     "--adapt, the stream's first seconds adapt the model to this session "
                                     "(unlabelled) before any window is recognised.")
    lv.add_argument("model", help="model file from 'handsyn emg train' (its rate and channels must match)")
    lv.add_argument("--lsl-name", default=None, help="stream name to match")
    lv.add_argument("--lsl-type", default="EMG", help="stream type to match (default EMG)")
    lv.add_argument("--lsl-source-id", default=None, help="stream source id to match")
    lv.add_argument("--timeout", type=float, default=10.0, help="how long to look for the stream, s (default 10)")
    lv.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    lv.add_argument("--stop-when-stale", type=float, default=None, metavar="S",
                    help="stop when no sample arrived for S seconds (after the first)")
    lv.add_argument("--adapt", type=float, default=None, metavar="SECONDS",
                    help="adapt to this session first: the first SECONDS of the stream (unlabelled; e.g. a few "
                         "seconds of each gesture and of rest) align, re-centre and adapt the model as 'emg predict "
                         "--adapt' does with a file; no gesture is recognised until then")
    lv.add_argument("-o", "--output", default=None, help="output CSV (default: print each decision)")
    lv.set_defaults(func=_live)

    rp = cmds.add_parser("replay", help="publish an EMG file as an LSL stream, at its own rate",
                         description="Stream a recorded EMG file over Lab Streaming Layer in real time (to test a "
                                     "live pipeline without an amplifier).")
    rp.add_argument("file", help="EMG file")
    add_input_opts(rp)
    rp.add_argument("--name", default="handsyn-emg", help="stream name (default handsyn-emg)")
    rp.add_argument("--source-id", default=None, help="stream source id (default: random)")
    rp.add_argument("--wait", type=float, default=10.0, help="wait this long for a receiver first, s (default 10)")
    rp.add_argument("--fast", action="store_true", help="push as fast as possible instead of in real time (a "
                                                         "long file overflows a receiver's buffer: use --speed)")
    rp.add_argument("--speed", type=float, default=1.0, metavar="X",
                    help="replay X times faster than real time, still paced (default 1)")
    rp.set_defaults(func=_replay)


def _help(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Print warnings as one ``handsyn: warning: ...`` line each."""
    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"handsyn: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


def _write_csv(df: pd.DataFrame, output: str) -> None:
    """Write ``df`` with 6 significant digits, atomically.

    A table of finite floats (an envelope, grasp commands) is formatted one row per ``%`` operation: pandas'
    per-cell formatter took most of the time of a long recording (10 of 17 s for 600,000 samples).
    """
    import numpy as np
    import pandas as pd
    if not output.lower().endswith(".csv"):
        raise InputError(f"{output}: output must end in .csv")
    floats = len(df.columns) > 0 and all(pd.api.types.is_float_dtype(t) for t in df.dtypes)
    values = df.to_numpy(dtype=float) if floats else None
    with atomic_path(output) as tmp:
        if values is None or not np.isfinite(values).all():
            df.to_csv(tmp, index=False, float_format="%.6g")
            return
        row = ",".join(["%.6g"] * values.shape[1]) + "\n"
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerow([str(c) for c in df.columns])
            for i in range(0, len(values), 20_000):
                fh.write("".join(row % tuple(r) for r in values[i:i + 20_000].tolist()))


def _rest_threshold(path: str, fmt: str | None, rate: float | None, spec: EnvelopeSpec, k: float,
                    n_channels: int) -> RestThreshold:
    from handsyn.emg.envelope import RestThreshold, linear_envelope
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    rest = read_emg_file(path, fmt, rate)
    check_channels(rest)
    if rest.n_channels != n_channels:
        raise InputError(f"{path}: rest recording has {rest.n_channels} channels, the EMG file {n_channels}")
    return RestThreshold(k=k).fit(linear_envelope(rest, spec=spec))


def _check_k(k: float) -> None:
    import numpy as np
    if not (np.isfinite(k) and k >= 0):
        raise InputError(f"--k must be a finite number >= 0 (threshold = rest mean + k * rest std), got {k:g}")


def _envelope(args: argparse.Namespace) -> int:
    import pandas as pd
    from handsyn.emg.envelope import EnvelopeSpec, linear_envelope
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    spec = EnvelopeSpec(args.highpass, args.lowpass, args.order)   # options first: no file read for a bad one
    _check_k(args.k)
    with _warnings_as_lines():
        rec = read_emg_file(args.file, args.format, args.rate)
        check_channels(rec)
        env = linear_envelope(rec, spec=spec)
        out = pd.DataFrame(env, columns=[f"env_{c}" for c in rec.channel_names])
        out.insert(0, "time_s", rec.times())
        if args.rest:
            thr = _rest_threshold(args.rest, args.format, args.rate, spec, args.k, rec.n_channels)
            out["activation"] = thr.activation(env)
        _write_csv(out, args.output)
    print(f"{rec.source}: {rec.n_samples} samples, {rec.n_channels} channels at {rec.rate_hz:g} Hz; envelope "
          f"({spec.highpass_hz:g} Hz high-pass, {spec.lowpass_hz:g} Hz low-pass) -> {args.output}")
    return 0


def _load_folder(data: str, fmt: str) -> list:
    """``(name, recording)`` of one file or every file of a folder; names are file names, or paths relative to
    the folder when two files share a name."""
    from handsyn.emg.readers import list_emg_files, read_emg_file
    root = Path(data)
    if root.is_file():
        return [(root.name, read_emg_file(root, fmt))]
    paths = [info.path for info in list_emg_files(root, fmt)]
    unique = len({p.name for p in paths}) == len(paths)
    return [(p.name if unique else p.relative_to(root).as_posix(), read_emg_file(p, fmt)) for p in paths]


#: Longest recogniser window, ms: gestures are held for seconds, a window longer than this sees several.
MAX_WINDOW_MS = MAX_MODEL_WINDOW_MS


def _train(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.emg.recognizer import EmgGestureClassifier
    if not (np.isfinite(args.window_ms) and 0 < args.window_ms <= MAX_WINDOW_MS):
        raise InputError(f"--window-ms must be a number of ms in (0, {MAX_WINDOW_MS:g}], got {args.window_ms:g}")
    if not (np.isfinite(args.step_ms) and 0 < args.step_ms <= args.window_ms):
        raise InputError(f"--step-ms must be a number of ms in (0, --window-ms = {args.window_ms:g}], got "
                         f"{args.step_ms:g} (the step between windows; 0 would give one window per sample)")
    delay: float | str = args.label_delay
    if delay != "auto":
        from handsyn.emg.labelling import MAX_LABEL_DELAY_MS
        try:
            delay = float(delay)
        except ValueError:
            raise InputError(f"--label-delay must be a number of ms or 'auto', got {excerpt(args.label_delay)}") \
                from None
        if not 0 <= delay <= MAX_LABEL_DELAY_MS:
            raise InputError(f"--label-delay must be in [0, {MAX_LABEL_DELAY_MS:g}] ms, got {delay:g}")
    with _warnings_as_lines():
        recs = [r for _, r in _load_folder(args.data, args.format)]
        rates = {r.rate_hz for r in recs}
        chans = {r.n_channels for r in recs}
        if len(rates) > 1 or len(chans) > 1:
            raise InputError(f"{args.data}: files differ in rate {sorted(rates)} or channels {sorted(chans)}")
        clf = EmgGestureClassifier(window_ms=args.window_ms, step_ms=args.step_ms, feature_set=args.features,
                                   model=args.model, label_delay_ms=delay, recenter=args.recenter).fit(recs)
        clf.save(args.output, metadata={"data": str(args.data), "format": args.format, "n_files": len(recs)})
    cued = any(r.sample_labels is not None for r in recs)
    print(f"trained {clf.model_} on {args.features} features of {len(recs)} files ({len(clf.classes_)} classes, "
          f"{clf.window_ms:g} ms windows every {clf.step_ms:g} ms"
          + (f", label delay {clf.label_delay_:.0f} ms" if cued else "") + f") -> {args.output}")
    return 0


def _require_recentring(clf: Any, model: str, what: str, fix: str) -> None:
    """Adapting to a session re-centres the features: one error for a model trained without it."""
    if not clf.recenter:
        raise InputError(f"{model}: trained without re-centring (or before model version 3); {what} needs a model "
                         f"trained with it ({fix})")


def _adapt_model(clf: Any, model: str, data: str, fmt: str) -> None:
    """:meth:`EmgGestureClassifier.adapt_session` on the files of ``data``, saying what it did."""
    _require_recentring(clf, model, "adapting", "retrain it, or use --align")
    clf.adapt_session([r for _, r in _load_folder(data, fmt)])
    print(f"session adapted from {data} (unlabelled): the armband reads rotated by {clf.channel_shift} "
          f"electrode(s); features re-centred" + ("; class means adapted" if clf.class_means_ is not None else ""))


def _adapt(args: argparse.Namespace) -> int:
    from handsyn.emg.recognizer import EmgGestureClassifier
    clf = EmgGestureClassifier.load(args.model)
    with _warnings_as_lines():
        _adapt_model(clf, args.model, args.data, args.format)
    meta = dict(getattr(clf, "metadata", {}) or {})
    meta["adapted_from"] = str(args.data)
    clf.save(args.output, metadata=meta)
    print(f"adapted model -> {args.output}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    import pandas as pd
    from handsyn.emg.quality import check_channels
    from handsyn.emg.recognizer import EmgGestureClassifier
    if args.align is not None and args.adapt is not None:
        raise InputError("give --align or --adapt, not both (--adapt aligns the channels too)")
    clf = EmgGestureClassifier.load(args.model)
    frames = []
    hits = total = 0
    with _warnings_as_lines():
        if args.adapt is not None:
            _adapt_model(clf, args.model, args.adapt, args.format)
        if args.align is not None:
            shift = clf.align_channels([r for _, r in _load_folder(args.align, args.format)])
            print(f"channels aligned from {args.align}: the armband reads rotated by {shift} electrode(s)")
        for name, rec in _load_folder(args.data, args.format):
            check_channels(rec)
            starts, pred, score = clf.predict_recording(rec)
            frames.append(pd.DataFrame({"file": name, "start": starts, "predicted": pred, "score": score}))
            if rec.sample_labels is not None:          # Myo: each window's last sample carries its label
                hits += int((pred == rec.sample_labels[starts + clf.window_ - 1]).sum())
                total += len(pred)
            elif rec.label is not None:
                hits += int((pred == rec.label).sum())
                total += len(pred)
        _write_csv(pd.concat(frames, ignore_index=True), args.output)
    n = sum(len(f) for f in frames)
    acc = f"; accuracy against the file labels {hits / total:.3f}" if total else ""
    print(f"predicted {n} windows of {len(frames)} files{acc} -> {args.output}")
    return 0


def _sim_module(name: str) -> Any:
    """``handsyn.sim.grasp_run`` or ``grasp_scene`` (MuJoCo), loaded when a --sim grasp runs: the other emg
    commands load no MuJoCo (tests/test_light_imports.py)."""
    return importlib.import_module(f"handsyn.sim.{name}")


def _calibrate(args: argparse.Namespace) -> int:
    import numpy as np
    from handsyn.emg.grasp import EmgCalibration
    from handsyn.emg.grasp import default_calibration_path
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    _check_k(args.k)
    with _warnings_as_lines():
        rest = read_emg_file(args.rest, args.format, args.rate)
        check_channels(rest)
        mvcs = [read_emg_file(m, args.format, args.rate) for m in args.maximum]
        for m in mvcs:
            check_channels(m)
        cal = EmgCalibration.from_recordings(rest, mvcs, k=args.k)
        out = cal.save(args.output or default_calibration_path())
    used = np.isfinite(cal.scale)
    print(f"calibrated {cal.n_channels} channels at {cal.rate_hz:g} Hz ({int(used.sum())} rise above rest in the "
          f"MVC): threshold {cal.threshold.min():.3g}-{cal.threshold.max():.3g}, V = 1 at "
          f"{cal.scale[used].min():.3g}-{cal.scale[used].max():.3g} above it (envelope units) -> {out}")
    return 0


def _activation_threshold(args: argparse.Namespace, n_channels: int, rate_hz: float, source: str,
                          envelope: np.ndarray | None) -> tuple[RestThreshold, str]:
    """The normalisation of V(t) and a description of it: --calibration, --rest + --max, the stored calibration,
    else (with a warning) this recording's own strongest contraction. Raw envelope units never come out."""
    from handsyn.emg.envelope import linear_envelope
    from handsyn.emg.grasp import EmgCalibration
    from handsyn.emg.grasp import default_calibration_path
    from handsyn.emg.grasp import self_normalised_threshold
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    if args.raw_activation:
        raise InputError("--raw-activation is gone: V(t) in raw envelope units (ADC counts) drove the joints to "
                         "their limits. Record a maximal contraction once with 'handsyn emg calibrate --rest REST "
                         "--max MVC' (or give --rest REST --max MVC)")
    if args.calibration and (args.rest or args.maximum):
        raise InputError("give --calibration, or --rest with --max, not both")
    if args.maximum and not args.rest:
        raise InputError("--max needs --rest (the rest recording sets the threshold V is measured above)")
    if args.calibration or (not args.rest and default_calibration_path().is_file()):
        path = Path(args.calibration) if args.calibration else default_calibration_path()
        cal = EmgCalibration.load(path)
        cal.check(n_channels, rate_hz, source)
        return cal.rest_threshold(), f"x the MVC of {path}"
    if args.rest is None:
        raise InputError(f"emg grasp needs V(t) normalised (Eqs. 9-10) and no calibration is stored at "
                         f"{default_calibration_path()}: run 'handsyn emg calibrate --rest REST --max MVC' once, "
                         f"or give --calibration FILE, or --rest REST [--max MVC]")
    rest = read_emg_file(args.rest, args.format, args.rate)
    check_channels(rest)
    if rest.n_channels != n_channels:
        raise InputError(f"{args.rest}: rest recording has {rest.n_channels} channels, the EMG {n_channels}")
    if args.maximum:
        mvcs = [read_emg_file(m, args.format, args.rate) for m in args.maximum]
        for m in mvcs:
            check_channels(m)
        return (EmgCalibration.from_recordings(rest, mvcs).rest_threshold(),
                "x the --max contraction")
    if envelope is None:
        raise InputError("a live stream needs a calibration (--calibration, the stored one, or --rest with --max): "
                         "there is no recording to normalise by")
    warnings.warn(f"no MVC calibration (none at {default_calibration_path()}, no --max): V(t) is normalised to "
                  f"this recording's own strongest contraction (95th percentile = 1), so the grip force follows "
                  f"how hard this one recording was gripped; run 'handsyn emg calibrate --rest REST --max MVC'")
    return self_normalised_threshold(linear_envelope(rest), envelope), "x this recording's own 95th percentile"


def _posture(args: argparse.Namespace) -> tuple[np.ndarray, str]:
    """The held human posture (11 deg): the camera's (a landmark table row) or the recorded --grasp."""
    from handsyn.datasets.landmark_table import read_landmark_table
    from handsyn.emg.grasp import GRASP_POSTURES as POSTURES_DEG   # name -> posture; options has the names only
    from handsyn.hand.angles import paper_joint_angles
    if args.posture_landmarks is None:
        return POSTURES_DEG[args.grasp], args.grasp
    df = read_landmark_table(args.posture_landmarks)
    if not 0 <= args.row < len(df):
        raise InputError(f"{args.posture_landmarks}: --row {args.row} is outside its {len(df)} rows")
    world = [f"w{a}{i}" for i in range(21) for a in "xyz"]
    cols = world if all(c in df.columns for c in world) else [f"{a}{i}" for i in range(21) for a in "xyz"]
    lm = df.iloc[args.row][cols].to_numpy(dtype=float).reshape(21, 3)
    return paper_joint_angles(lm), f"{Path(args.posture_landmarks).name} row {args.row}"


def _grasp(args: argparse.Namespace) -> int:
    from handsyn.emg.grasp import EmgGraspController
    import numpy as np
    import pandas as pd
    from handsyn.emg.envelope import linear_envelope
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    from handsyn.robots import SynergyMapping
    from handsyn.robots import load_robot
    if not (np.isfinite(args.gain) and 0 <= args.gain <= MAX_GAIN):
        raise InputError(f"--gain must be a number from 0 to {MAX_GAIN:g} (K of Eq. 9, deg along the synergies per "
                         f"unit V), got {args.gain:g}")
    live = args.lsl_name is not None or args.lsl_source_id is not None
    if args.curve is not None:
        return _grasp_curve(args)
    if (args.file is None) == (not live):
        raise InputError("give an EMG file, or --lsl-name NAME / --lsl-source-id ID for a live stream (one of them)")
    spec = load_robot(args.robot)
    posture, posture_name = _posture(args)
    with _warnings_as_lines():
        if live:
            return _grasp_live(args, spec, posture, posture_name)
        rec = read_emg_file(args.file, args.format, args.rate)
        check_channels(rec)
        env = linear_envelope(rec)
        thr, unit = _activation_threshold(args, rec.n_channels, rec.rate_hz, rec.source, env)
        v = thr.activation(env)
        ctrl = EmgGraspController(SynergyMapping.from_gestures(spec), gain=args.gain)
        clamped = _clamped_share(ctrl, posture, v)
        peak = float(np.max(v))
        if clamped > 0.1:
            warnings.warn(f"V(t) peaks at {peak:.3g} ({unit}) and {100 * clamped:.0f} % of the commands asked "
                          f"beyond the joint limits (clamped); record a stronger maximal contraction or lower "
                          f"--gain")
        if args.sim or args.render:
            out, summary = _grasp_sim(args, spec, ctrl, posture, rec, thr)
        else:
            q = ctrl.run(posture, v, rec.rate_hz)
            out = pd.DataFrame(q, columns=list(spec.joints))
            out.insert(0, "activation", v)
            out.insert(0, "time_s", rec.times())
            summary = ""
        _write_csv(out, args.output)
    print(f"{rec.source}: V(t) peak {peak:.3g} ({unit}); {len(out)} {spec.name} commands ({posture_name}, "
          f"K={args.gain:g}, {100 * clamped:.0f} % at a joint limit) -> {args.output}{summary}")
    return 0


def _scene(args: argparse.Namespace, spec, ctrl: EmgGraspController, posture: np.ndarray):  # noqa: ANN001
    import numpy as np
    if not (np.isfinite(args.mass) and args.mass > 0) or not (np.isfinite(args.friction) and args.friction > 0):
        raise InputError(f"--mass and --friction must be positive numbers, got {args.mass:g}, {args.friction:g}")
    gs = _sim_module("grasp_scene")
    shape = args.object if args.object != "auto" else gs.GRASP_SHAPES.get(args.grasp if args.posture_landmarks is None
                                                                       else "power_grip", "sphere")
    contact = gs.ContactParams(friction=(args.friction, 0.01, 0.001), mass=args.mass)
    return gs.GraspScene(spec, ctrl.targets(posture, 0.0), shape, contact)


def _trace_table(trace, spec) -> pd.DataFrame:  # noqa: ANN001
    import pandas as pd
    out = pd.DataFrame(trace.commands, columns=list(spec.joints))
    for i, (name, col) in enumerate((("time_s", trace.time_s), ("activation", trace.activation),
                                     ("force_n", trace.force_n), ("penetration_mm", trace.penetration_mm),
                                     ("slip_mm", trace.slip_mm), ("contacts", trace.contacts))):
        out.insert(i, name, col)
    out["state"] = trace.state
    return out


def _grasp_sim(args: argparse.Namespace, spec, ctrl: EmgGraspController, posture: np.ndarray,  # noqa: ANN001
               rec, thr: RestThreshold) -> tuple[pd.DataFrame, str]:  # noqa: ANN001
    import numpy as np
    run = _sim_module("grasp_run")
    scene = _scene(args, spec, ctrl, posture)
    v = run.causal_activation(rec, thr)                  # as a live loop sees it: the onset is not anticipated
    on = np.flatnonzero(v >= 0.05)
    release = args.release if args.release is not None else (on[0] / rec.rate_hz + 1.0 if len(on) else 1.0)
    with contextlib.ExitStack() as stack:
        stack.callback(scene.close)
        frames, writer = _render_sink(args, scene)
        if writer is not None:
            stack.enter_context(writer)
        trace = run.simulate_recording(scene, ctrl, posture, v, rec.rate_hz, release_s=release,
                                   emg_stops_s=np.inf if args.emg_stops is None else args.emg_stops,
                                   camera_stops_s=np.inf if args.camera_stops is None else args.camera_stops,
                                   on_tick=frames)
        _finish_render(args, scene, writer)
    s = run.summarise(trace)
    o = scene.object
    return _trace_table(trace, spec), (f"\n{o.shape} {2000 * o.radius:.1f} mm across, {args.mass:g} kg, fitted to "
                                       f"{', '.join(o.digits)} ({o.fit_rms_mm:.1f} mm RMS); support released at "
                                       f"{release:.2f} s; {s.line()}")


def _render_sink(args: argparse.Namespace, scene):  # noqa: ANN001
    """(on_tick callback, video writer) for --render: an MP4 gets a frame every 1/30 s; a PNG the last."""
    from handsyn.viz import VideoWriter
    if not args.render:
        return None, None
    suffix = Path(args.render).suffix.lower()
    if suffix not in (".png", ".mp4"):
        raise InputError(f"{args.render}: --render must end in .png or .mp4")
    if suffix == ".png":
        return None, None
    writer = VideoWriter(args.render, fps=30.0)
    every = max(int(round(1 / 30 / scene.control_dt)), 1)
    count = [0]

    def frame(sc, t: float) -> None:  # noqa: ANN001
        if count[0] % every == 0:
            writer.write(sc.render(480, 480))
        count[0] += 1

    return frame, writer


def _finish_render(args: argparse.Namespace, scene, writer) -> None:  # noqa: ANN001
    if args.render and writer is None:
        import imageio.v3 as iio
        with atomic_path(args.render) as tmp:
            iio.imwrite(tmp, scene.render(640, 640), extension=".png")


def _grasp_curve(args: argparse.Namespace) -> int:
    from handsyn.emg.grasp import EmgGraspController
    import numpy as np
    import pandas as pd
    from handsyn.robots import SynergyMapping
    from handsyn.robots import load_robot
    try:
        levels = np.array([float(x) for x in args.curve.split(",") if x.strip()])
    except ValueError:
        raise InputError(f"--curve must be activations separated by commas (e.g. 0,0.5,1), got {args.curve!r}") \
            from None
    if not len(levels) or not np.all(np.isfinite(levels)) or np.any(levels < 0) or np.any(levels > 10):
        raise InputError(f"--curve activations must be numbers from 0 to 10 (1 = the MVC), got {args.curve!r}")
    if args.file is not None or args.lsl_name or args.lsl_source_id:
        raise InputError("--curve runs constant activations: give no EMG file or stream with it")
    if args.render and Path(args.render).suffix.lower() != ".png":
        raise InputError(f"{args.render}: with --curve, --render must end in .png")
    spec = load_robot(args.robot)
    posture, posture_name = _posture(args)
    ctrl = EmgGraspController(SynergyMapping.from_gestures(spec), gain=args.gain)
    scene = _scene(args, spec, ctrl, posture)
    try:
        curve = _sim_module("grasp_scene").force_activation_curve
        rows = curve(scene, ctrl, posture, levels, render=(480, 480) if args.render else None)
    finally:
        scene.close()
    if args.render:
        import imageio.v3 as iio
        pair = np.concatenate([rows[int(np.argmin(levels))]["frame"], rows[int(np.argmax(levels))]["frame"]], axis=1)
        with atomic_path(args.render) as tmp:
            iio.imwrite(tmp, pair, extension=".png")
    table = pd.DataFrame([{k: v for k, v in r.items() if k != "frame"} for r in rows])
    _write_csv(table.astype(float), args.output)
    o = scene.object
    print(f"{spec.name} {posture_name}, K={args.gain:g}: {o.shape} {2000 * o.radius:.1f} mm across, {args.mass:g} kg, "
          f"friction {args.friction:g}; 1 s on the support, then 1 s held -> {args.output}")
    print("   V  force supported (N)  force held (N)  slip (mm)  penetration (mm)  contacts")
    for r in rows:
        slip = f"{r['slip_mm']:9.2f}" if r["slip_mm"] < 100 else "  dropped"
        print(f"{r['v']:5.2f}  {r['force_n']:19.2f}  {r['force_held_n']:14.2f}  {slip}  {r['penetration_mm']:16.2f}  "
              f"{r['contacts']:8d}")
    return 0


def _grasp_live(args: argparse.Namespace, spec, posture: np.ndarray, posture_name: str) -> int:  # noqa: ANN001
    from handsyn.emg.grasp import EmgGraspController
    from handsyn.emg.live import LslEmgSource
    from handsyn.robots import SynergyMapping
    from handsyn.robots import SafetyFilter
    require("lsl", what="handsyn emg grasp --lsl-name")
    src = LslEmgSource(name=args.lsl_name, stream_type=args.lsl_type or None, source_id=args.lsl_source_id,
                       timeout_s=args.timeout)
    # what compiles or builds the scene comes before the stream opens: samples flow from the moment the inlet
    # opens, and a fresh install's first compile (the synergy map and the safety filter, ~5 s) put the live clock
    # seconds behind them
    ctrl = EmgGraspController(SynergyMapping.from_gestures(spec), gain=args.gain)
    SafetyFilter(spec)   # compiles (or loads) the safety kernels the grip supervisor's filter runs
    run = _sim_module("grasp_run")
    scene = _scene(args, spec, ctrl, posture)
    try:
        with src:
            thr, unit = _activation_threshold(args, src.n_channels, src.rate_hz, src.description, None)
            trace = run.simulate_live(scene, ctrl, posture, src, thr, args.seconds,
                                      release_s=1.0 if args.release is None else args.release)
            _finish_render(args, scene, None)
    finally:
        scene.close()
    _write_csv(_trace_table(trace, spec), args.output)
    summary = run.summarise(trace).line()
    print(f"{src.description}: {src.samples_received} samples live, V ({unit}); {len(trace.time_s)} {spec.name} "
          f"commands ({posture_name}) -> {args.output}\n{summary}")
    return 0


def _clamped_share(ctrl: EmgGraspController, posture: np.ndarray, v: np.ndarray) -> float:
    """Share of samples whose Eq. 10 target leaves a joint limit (the safety filter clamps those)."""
    import numpy as np
    if not len(v):
        return 0.0
    q = ctrl.targets(posture, np.where(np.isfinite(v), v, 0.0))
    s = ctrl.mapping.spec
    return float(np.mean(np.any((q < s.lower - 1e-9) | (q > s.upper + 1e-9), axis=1)))


#: the longest ``emg live --adapt`` (s): an hour of EMG held in memory, far beyond a calibration's few seconds a gesture
MAX_ADAPT_S = 3600.0


def _check_live_adapt(args: argparse.Namespace) -> None:
    """The live times: ``--seconds``, ``--stop-when-stale``, ``--timeout`` positive; ``--adapt SECONDS`` a positive
    finite time of at most :data:`MAX_ADAPT_S`, shorter than ``--seconds`` (else nothing is recognised)."""
    import numpy as np
    for flag, value in (("--seconds", args.seconds), ("--stop-when-stale", args.stop_when_stale),
                        ("--timeout", args.timeout)):
        if value is not None and not value > 0:   # NaN too: a NaN --seconds would end the run before it began
            raise InputError(f"{flag} must be a positive number of seconds, got {value:g}")
    if args.adapt is None:
        return
    if not (np.isfinite(args.adapt) and args.adapt > 0):
        raise InputError(f"--adapt must be a positive number of seconds of the stream to adapt on, got "
                         f"{args.adapt:g}")
    if args.adapt > MAX_ADAPT_S:   # the adaptation's samples are held in memory until it is done
        raise InputError(f"--adapt {args.adapt:g} s is longer than the {MAX_ADAPT_S:g} s a session's adaptation may "
                         f"take (a few seconds of each gesture and of rest are enough)")
    if args.seconds is not None and args.adapt >= args.seconds:
        raise InputError(f"--adapt {args.adapt:g} s is not shorter than --seconds {args.seconds:g}: the run would "
                         f"end before the adaptation does, and recognise nothing")


def _adapt_samples(args: argparse.Namespace, clf: Any) -> int | None:
    """Samples of ``--adapt`` at the model's rate (None without it): at least one window, a re-centring model."""
    if args.adapt is None:
        return None
    _require_recentring(clf, args.model, "--adapt", "retrain it")
    n = int(round(args.adapt * clf.rate_hz_))
    if n < clf.window_:
        raise InputError(f"--adapt {args.adapt:g} s is shorter than one {clf.window_ms:g} ms window of the model")
    return n


def _live(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd
    from handsyn.emg.live import LslEmgSource
    from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream, SessionAdaptingStream
    require("lsl", what="handsyn emg live")
    _check_live_adapt(args)
    clf = EmgGestureClassifier.load(args.model)
    n_adapt = _adapt_samples(args, clf)
    src = LslEmgSource(name=args.lsl_name, stream_type=args.lsl_type or None, source_id=args.lsl_source_id,
                       timeout_s=args.timeout)
    rows: list[tuple[float, int, int, float]] = []
    bad_chunks = 0
    adapting = args.adapt is not None
    ended = "--seconds ran out"
    with src, _warnings_as_lines():
        if src.rate_hz != clf.rate_hz_ or src.n_channels != clf.n_channels_:
            raise InputError(f"{src.description} streams {src.n_channels} channels at {src.rate_hz:g} Hz but the "
                             f"model was trained on {clf.n_channels_} at {clf.rate_hz_:g} Hz")
        stream = (EmgWindowStream(clf) if n_adapt is None
                  else SessionAdaptingStream(clf, n_adapt, source=src.description))
        if adapting:
            print(f"adapting to this session on the first {args.adapt:g} s of {src.description} "
                  f"({stream.adapt_samples} samples, unlabelled): no gesture is recognised until then",
                  file=sys.stderr, flush=True)
        stamps = np.zeros(0)
        t0 = time.monotonic()
        try:
            while args.seconds is None or time.monotonic() - t0 < args.seconds:
                chunk = src.read(timeout_s=0.05)
                if (args.stop_when_stale is not None and src.samples_received
                        and src.seconds_since_data() > args.stop_when_stale):
                    ended = f"no sample came for {args.stop_when_stale:g} s"
                    break
                if not len(chunk):
                    continue
                try:
                    decisions = stream.push(chunk.samples)
                except InputError:
                    bad_chunks += 1            # a NaN chunk is skipped; the stream goes on
                    continue
                if adapting and stream.adapted:
                    adapting = False
                    _say_adapted(stream, args.adapt)
                stamps = np.concatenate([stamps, chunk.timestamps])[-(clf.window_ + len(chunk)):]
                first = stream.samples_seen - len(stamps)   # sample index of stamps[0]
                for start, pred, score in decisions:
                    t_end = float(stamps[start + clf.window_ - 1 - first])
                    rows.append((t_end, start, pred, score))
                    if args.output is None:
                        print(f"{t_end:.3f} {start} {pred} {score:.3f}", flush=True)
        except KeyboardInterrupt:
            ended = "it was interrupted"
    if adapting:
        raise InputError(f"{src.description}: the stream gave {stream.samples_seen / clf.rate_hz_:.2f} s of EMG "
                         f"before {ended}, --adapt needs {args.adapt:g} s: the session was not adapted and no "
                         f"gesture was recognised")
    if args.output:
        _write_csv(pd.DataFrame(rows, columns=["time_s", "start", "predicted", "score"]), args.output)
    note = f", {bad_chunks} bad chunks skipped" if bad_chunks else ""
    adapted = (f"; adapted to the session from its first {stream.adapt_windows} windows ({args.adapt:g} s, "
               f"unlabelled)" if args.adapt is not None else "")
    print(f"{src.description}: {src.samples_received} samples, {len(rows)} windows recognised{note}{adapted}"
          + (f" -> {args.output}" if args.output else ""), file=sys.stderr if args.output is None else sys.stdout)
    return 0


def _say_adapted(stream: Any, seconds: float) -> None:
    m = stream.model
    print(f"session adapted from {stream.adapt_windows} windows ({seconds:g} s, unlabelled): the armband reads "
          f"rotated by {m.channel_shift} electrode(s); features re-centred"
          + ("; class means adapted" if m.class_means_ is not None else "") + "; recognising", file=sys.stderr,
          flush=True)


def _replay(args: argparse.Namespace) -> int:
    from handsyn.emg.live import LslEmgOutlet, replay_recording
    from handsyn.emg.readers import read_emg_file
    require("lsl", what="handsyn emg replay")
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise InputError(f"--speed must be a positive number (1: real time), got {args.speed:g}")
    if args.fast and args.speed != 1.0:
        raise InputError("give --fast (as fast as possible) or --speed X (paced), not both")
    rec = read_emg_file(args.file, args.format, args.rate)
    outlet = LslEmgOutlet(args.name, rec.rate_hz, rec.channel_names, source_id=args.source_id)
    print(f"streaming {rec.source} as LSL {args.name!r} (source_id {outlet.source_id}), {rec.n_channels} channels "
          f"at {rec.rate_hz:g} Hz, {rec.duration_s:.1f} s", flush=True)
    if args.wait > 0:
        if outlet.wait_for_consumers(args.wait):
            time.sleep(REPLAY_SETTLE_S)
        else:
            print(f"no receiver connected within {args.wait:g} s; streaming anyway", file=sys.stderr)
    n = replay_recording(rec, outlet, realtime=not args.fast, speed=args.speed)
    time.sleep(0.5)       # let the last chunk leave before the outlet closes
    print(f"sent {n} samples")
    return 0
