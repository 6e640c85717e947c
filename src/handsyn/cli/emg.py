"""``handsyn emg envelope|train|predict|grasp|live|replay``: EMG files and LSL streams -> envelope, gesture
recogniser, grasp commands."""
from __future__ import annotations

import argparse
import contextlib
import csv
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from handsyn.atomic import atomic_path
from handsyn.errors import InputError
from handsyn.extras import require
from handsyn.cli.options import (EMG_FEATURE_SETS as FEATURE_SETS, EMG_FORMATS, EMG_MODELS, GRASP_POSTURES,
                                 MAX_MODEL_WINDOW_MS)

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd
    from handsyn.emg.envelope import EnvelopeSpec, RestThreshold
    from handsyn.emg.grasp import EmgGraspController

__all__ = ["register"]

#: Largest K of Eq. 9 (deg per unit V): raw ADC-count activations can need a small K, never a larger one; beyond
#: this every command is at a joint limit (and near 1e308 K*V overflows).
MAX_GAIN = 1e6


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    """Add ``emg envelope``, ``emg train``, ``emg predict`` and ``emg grasp``."""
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
    p.set_defaults(func=_predict)

    g = cmds.add_parser("grasp", help="robot grasp commands from an EMG file and a held posture (Eqs. 9-10)",
                        description="V(t) above the rest threshold raises the held posture's synergy coefficients "
                                    "(Eq. 9) and the robot synergies turn them into joint targets (Eq. 10); every "
                                    "command passes the robot's joint and velocity limits.")
    g.add_argument("file", help="EMG file of the grasp")
    add_input_opts(g)
    g.add_argument("--rest", required=True, help="rest recording of the same person (threshold calibration)")
    norm = g.add_mutually_exclusive_group()   # one is needed: checked in _grasp, with why
    norm.add_argument("--max", dest="maximum", default=None, metavar="MVC",
                      help="a maximal voluntary contraction (MVC) of the same person: its envelope (95th "
                           "percentile, per channel) counts as V = 1, the normalised V(t) of Eqs. 9-10")
    norm.add_argument("--raw-activation", action="store_true",
                      help="no MVC recording: V(t) stays in raw envelope units (ADC counts above the rest "
                           "threshold), so --gain must be scaled to the amplifier; warns with the numbers")
    g.add_argument("--robot", default="mitra", help="robot name or YAML (default mitra)")
    g.add_argument("--grasp", choices=tuple(GRASP_POSTURES), default="power_grip", help="held posture")
    g.add_argument("--gain", type=float, default=60.0,
                   help="K of Eq. 9, deg along the synergies per unit V (default 60: at V = 1, the MVC, a power "
                        "grip closes about a third further)")
    g.add_argument("-o", "--output", required=True, help="output CSV: time_s, activation, <joint>... (rad)")
    g.set_defaults(func=_grasp)

    lv = cmds.add_parser("live", help="recognise gestures live from an LSL EMG stream",
                         description="Read an EMG stream from Lab Streaming Layer and recognise every window as it "
                                     "completes; one CSV row per window: time_s (LSL time of its last sample), "
                                     "start (sample index since the stream opened), predicted, score.")
    lv.add_argument("model", help="model file from 'handsyn emg train' (its rate and channels must match)")
    lv.add_argument("--lsl-name", default=None, help="stream name to match")
    lv.add_argument("--lsl-type", default="EMG", help="stream type to match (default EMG)")
    lv.add_argument("--lsl-source-id", default=None, help="stream source id to match")
    lv.add_argument("--timeout", type=float, default=10.0, help="how long to look for the stream, s (default 10)")
    lv.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    lv.add_argument("--stop-when-stale", type=float, default=None, metavar="S",
                    help="stop when no sample arrived for S seconds (after the first)")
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
    rp.add_argument("--fast", action="store_true", help="push as fast as possible instead of in real time")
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
    with _warnings_as_lines():
        recs = [r for _, r in _load_folder(args.data, args.format)]
        rates = {r.rate_hz for r in recs}
        chans = {r.n_channels for r in recs}
        if len(rates) > 1 or len(chans) > 1:
            raise InputError(f"{args.data}: files differ in rate {sorted(rates)} or channels {sorted(chans)}")
        clf = EmgGestureClassifier(window_ms=args.window_ms, step_ms=args.step_ms, feature_set=args.features,
                                   model=args.model).fit(recs)
        clf.save(args.output, metadata={"data": str(args.data), "format": args.format, "n_files": len(recs)})
    print(f"trained {clf.model_} on {args.features} features of {len(recs)} files ({len(clf.classes_)} classes, "
          f"{clf.window_ms:g} ms windows every {clf.step_ms:g} ms) -> {args.output}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    import pandas as pd
    from handsyn.emg.quality import check_channels
    from handsyn.emg.recognizer import EmgGestureClassifier
    clf = EmgGestureClassifier.load(args.model)
    frames = []
    hits = total = 0
    with _warnings_as_lines():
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


def _grasp(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd
    from handsyn.emg.envelope import EnvelopeSpec, linear_envelope
    from handsyn.emg.grasp import EmgGraspController, GRASP_POSTURES
    from handsyn.emg.quality import check_channels
    from handsyn.emg.readers import read_emg_file
    from handsyn.robots import SynergyMapping, load_robot
    if not args.maximum and not args.raw_activation:
        raise InputError("emg grasp needs V(t) normalised (Eqs. 9-10): give --max MVC_FILE, a maximal voluntary "
                         "contraction of the same person whose envelope counts as V = 1; or --raw-activation to "
                         "keep V in raw envelope units (ADC counts above the rest threshold, tens to hundreds) "
                         "with a --gain scaled to them. With the default --gain 60, raw V drives every joint to "
                         "its limit")
    if not (np.isfinite(args.gain) and 0 <= args.gain <= MAX_GAIN):
        raise InputError(f"--gain must be a number from 0 to {MAX_GAIN:g} (K of Eq. 9, deg along the synergies per "
                         f"unit V), got {args.gain:g}")
    spec = load_robot(args.robot)
    with _warnings_as_lines():
        rec = read_emg_file(args.file, args.format, args.rate)
        check_channels(rec)
        thr = _rest_threshold(args.rest, args.format, args.rate, EnvelopeSpec(), 3.0, rec.n_channels)
        if args.maximum:
            mx = read_emg_file(args.maximum, args.format, args.rate)
            check_channels(mx)
            if mx.n_channels != rec.n_channels:
                raise InputError(f"{args.maximum}: the --max contraction has {mx.n_channels} channels, the EMG "
                                 f"file {rec.n_channels}")
            try:
                thr.set_maximum(linear_envelope(mx))
            except InputError as exc:
                raise InputError(f"{args.maximum}: {exc}") from None
        v = thr.activation(linear_envelope(rec))
        ctrl = EmgGraspController(SynergyMapping.from_gestures(spec), gain=args.gain)
        posture = GRASP_POSTURES[args.grasp]
        clamped = _clamped_share(ctrl, posture, v)
        peak = float(np.max(v))
        if args.raw_activation:
            fix = (f"; or keep raw units with --gain about {args.gain / peak:.3g} (K / peak V) for V = 1 at this "
                   "peak" if peak > 0 else "")
            warnings.warn(f"V(t) is in raw envelope units (ADC counts above the rest threshold), not normalised as "
                          f"in Eqs. 9-10: it peaks at {peak:.3g}, so K*V reaches {args.gain * peak:.3g} deg along "
                          f"the synergies and {100 * clamped:.0f} % of the commands asked beyond the joint limits "
                          f"(clamped). Give --max MVC_FILE (a maximal contraction of the same person) to normalise "
                          f"V{fix}")
        elif clamped > 0.1:
            warnings.warn(f"V(t) peaks at {peak:.3g} times the --max contraction and {100 * clamped:.0f} % of the "
                          f"commands asked beyond the joint limits (clamped); record a stronger --max contraction "
                          f"or lower --gain")
        q = ctrl.run(posture, v, rec.rate_hz)
        out = pd.DataFrame(q, columns=list(spec.joints))
        out.insert(0, "activation", v)
        out.insert(0, "time_s", rec.times())
        _write_csv(out, args.output)
    unit = "raw envelope units" if args.raw_activation else "x the --max contraction"
    print(f"{rec.source}: V(t) peak {peak:.3g} ({unit}); {len(q)} {spec.name} commands ({args.grasp}, "
          f"K={args.gain:g}, {100 * clamped:.0f} % at a joint limit) -> {args.output}")
    return 0


def _clamped_share(ctrl: EmgGraspController, posture: np.ndarray, v: np.ndarray) -> float:
    """Share of samples whose Eq. 10 target leaves a joint limit (the safety filter clamps those)."""
    import numpy as np
    if not len(v):
        return 0.0
    q = ctrl.targets(posture, np.where(np.isfinite(v), v, 0.0))
    s = ctrl.mapping.spec
    return float(np.mean(np.any((q < s.lower - 1e-9) | (q > s.upper + 1e-9), axis=1)))


def _live(args: argparse.Namespace) -> int:
    import numpy as np
    import pandas as pd
    from handsyn.emg.live import LslEmgSource
    from handsyn.emg.recognizer import EmgGestureClassifier, EmgWindowStream
    require("lsl", what="handsyn emg live")
    clf = EmgGestureClassifier.load(args.model)
    src = LslEmgSource(name=args.lsl_name, stream_type=args.lsl_type or None, source_id=args.lsl_source_id,
                       timeout_s=args.timeout)
    rows: list[tuple[float, int, int, float]] = []
    bad_chunks = 0
    with src:
        if src.rate_hz != clf.rate_hz_ or src.n_channels != clf.n_channels_:
            raise InputError(f"{src.description} streams {src.n_channels} channels at {src.rate_hz:g} Hz but the "
                             f"model was trained on {clf.n_channels_} at {clf.rate_hz_:g} Hz")
        stream = EmgWindowStream(clf)
        stamps = np.zeros(0)
        t0 = time.monotonic()
        try:
            while args.seconds is None or time.monotonic() - t0 < args.seconds:
                chunk = src.read(timeout_s=0.05)
                if (args.stop_when_stale is not None and src.samples_received
                        and src.seconds_since_data() > args.stop_when_stale):
                    break
                if not len(chunk):
                    continue
                try:
                    decisions = stream.push(chunk.samples)
                except InputError:
                    bad_chunks += 1            # a NaN chunk is skipped; the stream goes on
                    continue
                stamps = np.concatenate([stamps, chunk.timestamps])[-(clf.window_ + len(chunk)):]
                first = stream.samples_seen - len(stamps)   # sample index of stamps[0]
                for start, pred, score in decisions:
                    t_end = float(stamps[start + clf.window_ - 1 - first])
                    rows.append((t_end, start, pred, score))
                    if args.output is None:
                        print(f"{t_end:.3f} {start} {pred} {score:.3f}", flush=True)
        except KeyboardInterrupt:
            pass
    if args.output:
        _write_csv(pd.DataFrame(rows, columns=["time_s", "start", "predicted", "score"]), args.output)
    note = f", {bad_chunks} bad chunks skipped" if bad_chunks else ""
    print(f"{src.description}: {src.samples_received} samples, {len(rows)} windows recognised{note}"
          + (f" -> {args.output}" if args.output else ""), file=sys.stderr if args.output is None else sys.stdout)
    return 0


def _replay(args: argparse.Namespace) -> int:
    from handsyn.emg.live import LslEmgOutlet, replay_recording
    from handsyn.emg.readers import read_emg_file
    require("lsl", what="handsyn emg replay")
    rec = read_emg_file(args.file, args.format, args.rate)
    outlet = LslEmgOutlet(args.name, rec.rate_hz, rec.channel_names, source_id=args.source_id)
    print(f"streaming {rec.source} as LSL {args.name!r} (source_id {outlet.source_id}), {rec.n_channels} channels "
          f"at {rec.rate_hz:g} Hz, {rec.duration_s:.1f} s", flush=True)
    if args.wait > 0 and not outlet.wait_for_consumers(args.wait):
        print(f"no receiver connected within {args.wait:g} s; streaming anyway", file=sys.stderr)
    n = replay_recording(rec, outlet, realtime=not args.fast)
    time.sleep(0.5)       # let the last chunk leave before the outlet closes
    print(f"sent {n} samples")
    return 0
