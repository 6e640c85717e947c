"""Fuzz targets for the EMG commands (paper 003, issue 18):

* ``emg-file``: mutated real 3DC / Myo files (the slices in ``tests/fixtures/emg``, plus a 3DC and a Myo recording
  of ``../shared/data`` cut to 1,500 samples when it is there) through ``emg envelope``;
* ``emg-options``: filter, threshold, rate, window and grasp options through ``emg envelope`` / ``emg train`` /
  ``emg grasp``;
* ``emg-model``: a model of ``emg train`` (trained here on the fixture files), mutated like every model file, through
  ``emg predict``;
* ``emg-calibration``: a calibration of ``emg calibrate`` (rest + MVC of the fixture files), mutated like every
  model file, through ``emg grasp --calibration``.
"""
from __future__ import annotations

import json
import os
import random
import shutil
from pathlib import Path

EMG_BAD = ("1e308", "-1e308", "1e400", "inf", "-inf", "nan", "2147483649", "1e12", "0x10", "1_000", "", " ", "١",
           "-0", "1e-320", "9" * 400)


def _emg_mutate(harness, rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """EMG-specific damage (a bad value in a cell, glued or short lines, a very long file), else the generic ones."""
    lines = data.decode("utf-8", "replace").splitlines()
    r = rng.random()
    if r < 0.3 and lines:
        i = rng.randrange(len(lines))
        parts = lines[i].split(",")
        parts[rng.randrange(len(parts))] = rng.choice(EMG_BAD)
        lines[i] = ",".join(parts)
        return "cell", ("\n".join(lines) + "\n").encode()
    if r < 0.38 and len(lines) > 1:
        i = rng.randrange(len(lines) - 1)
        lines[i] = lines[i] + "," + lines[i + 1]              # two samples glued together (Myo files have them)
        return "glued", ("\n".join(lines) + "\n").encode()
    if r < 0.43 and lines:
        i = rng.randrange(len(lines))
        lines[i] = ",".join(lines[i].split(",")[:rng.randint(0, 12)])
        return "short-line", ("\n".join(lines) + "\n").encode()
    if r < 0.47:
        n = rng.choice((3, 30, 120))                          # up to 60,000 samples
        return f"long-x{n}", ("\n".join(lines * n) + "\n").encode()
    if r < 0.50:
        return "few-lines", ("\n".join(lines[:rng.randint(0, 20)]) + "\n").encode()
    return harness.text_mutate(rng, data)


#: seed names of the recordings taken from ../shared/data (cut to SHARED_SAMPLES samples)
THREEDC_SHARED, MYO_SHARED, SHARED_SAMPLES = "3dc_EMG_gesture_3_1.txt", "myo_12345-3_2.txt", 1500


def _shared_seeds(shared: Path, seeds: Path) -> None:
    """A 3DC and a Myo recording of ``shared`` (the full data sets), cut to :data:`SHARED_SAMPLES` lines; nothing
    when they are missing (the fixture slices stay the seeds)."""
    for src, name in ((shared / "emg_3dc" / "Participant1" / "train" / "EMG" / "3dc_EMG_gesture_3_1.txt",
                       THREEDC_SHARED),
                      (shared / "emg_myo" / "_readings_right_hand" / "12345-3" / "2.txt", MYO_SHARED)):
        if src.is_file():
            lines = src.read_text().splitlines()[:SHARED_SAMPLES]
            (seeds / name).write_text("\n".join(lines) + "\n")


# values argparse accepts (its own type and choice errors are argparse's, not ours)
OPTION_VALUES = {
    "--order": ("-5", "0", "1", "2", "12", "13", "100", "100000"),
    "--highpass": ("nan", "inf", "-1", "0", "1e-9", "30", "99.9", "100", "499.99", "500", "1e308"),
    "--lowpass": ("nan", "inf", "-1", "0", "1e-300", "1", "20", "99.9", "500", "1e308"),
    "--rate": ("0", "-1", "nan", "inf", "1e-300", "1e308", "60", "61", "200", "1000", "1e6"),
    "--k": ("nan", "inf", "-1", "0", "3", "1e308", "-inf"),
    "--gain": ("nan", "inf", "-inf", "-1e308", "0", "60", "1e308", "-60"),
    "--grasp": ("power_grip", "pinch_grip", "chuck_grip", "open_hand"),
    "--robot": ("mitra", "sr_fingers", "nonexistent", ""),
    "--format": ("3dc", "myo"),
    "--window-ms": ("nan", "inf", "-200", "0", "1e-300", "1", "50", "200", "10000", "10001", "1e308"),
    "--step-ms": ("nan", "inf", "-50", "0", "1e-300", "1", "50", "200", "201", "1e308"),
    "--features": ("td4log+ar", "td4"),
    "--model": ("lda", "logreg", "knn"),
    "--adapt": ("nan", "inf", "-inf", "-1", "0", "1e-300", "0.01", "0.3", "2", "10", "29.9", "30", "1e308"),
    "--seconds": ("nan", "inf", "-1", "0", "0.5", "3", "30", "1e308"),
    "--stop-when-stale": ("nan", "inf", "-1", "0", "0.1", "5"),
}
#: options per command (the others are not options of that command)
COMMAND_OPTIONS = {
    "envelope": ("--order", "--highpass", "--lowpass", "--rate", "--k", "--format"),
    "grasp": ("--rate", "--gain", "--grasp", "--robot", "--format"),
    "train": ("--window-ms", "--step-ms", "--features", "--model"),
    # no stream is published: every case ends at the --timeout lookup at the latest
    "live": ("--adapt", "--seconds", "--stop-when-stale"),
}


def targets(harness, work: Path) -> list:
    import handsyn.cli.emg  # noqa: F401 - imported before the harness forks its cases
    import scipy.signal  # noqa: F401

    fix = harness.FIX / "emg"
    seeds = work / "seeds-emg"
    if not (seeds / "DONE").is_file():
        shutil.rmtree(seeds, ignore_errors=True)
        seeds.mkdir(parents=True)
        for f in ("train/3dc_EMG_gesture_0_7.txt", "train/3dc_EMG_gesture_1_0.txt", "test/3dc_EMG_gesture_0_8.txt"):
            shutil.copy(fix / "3dc" / f, seeds / Path(f).name)
        shutil.copy(fix / "myo" / "7.txt", seeds / "7.txt")
        _shared_seeds(harness.SHARED, seeds)
        (seeds / "opts.json").write_text(json.dumps(["envelope"]))
        from handsyn.cli.main import main
        assert main(["emg", "train", "--data", str(fix / "3dc"), "--format", "3dc", "-o",
                     str(seeds / "emg_lda.hsm")]) == 0
        (seeds / "DONE").write_text("")
    if not (seeds / "emg_calibration.hsm").is_file():
        from handsyn.cli.main import main
        assert main(["emg", "calibrate", "--rest", str(fix / "3dc" / "train" / "3dc_EMG_gesture_0_0.txt"), "--max",
                     str(fix / "3dc" / "train" / "3dc_EMG_gesture_0_7.txt"), "-o",
                     str(seeds / "emg_calibration.hsm")]) == 0
    rest_3dc = str(fix / "3dc" / "train" / "3dc_EMG_gesture_0_0.txt")
    mvc_3dc = str(fix / "3dc" / "train" / "3dc_EMG_gesture_0_7.txt")
    myo = str(fix / "myo" / "7.txt")
    out = str(work / f"out-emg-{os.getpid()}.csv")
    model_out = str(work / f"out-emg-{os.getpid()}.hsm")
    test_3dc = str(fix / "3dc" / "test")
    files = [str(p) for p in sorted(seeds.glob("*.txt"))]

    def file_argv(p: Path, seed: Path) -> list[str]:
        if seed.name in ("7.txt", MYO_SHARED):   # Myo: a Myo rest recording (a 3dc one has other channels)
            return ["emg", "envelope", str(p), "--rest", myo, "-o", out]
        return ["emg", "envelope", str(p), "--rest", rest_3dc, "-o", out]

    def options_mutate(rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
        cmd = rng.choice(("envelope", "envelope", "grasp", "grasp", "train", "live"))
        allowed = [o for o in COMMAND_OPTIONS[cmd] if o in OPTION_VALUES]
        picked = rng.sample(allowed, rng.randint(1, min(4, len(allowed))))
        if cmd == "train":
            argv = ["emg", "train", "--data", str(fix / "3dc"), "--format", "3dc"]
        elif cmd == "live":
            argv = ["emg", "live", str(seeds / "emg_lda.hsm"), "--lsl-name", f"fuzz-none-{os.getpid()}",
                    "--timeout", "0.3"]
        else:
            argv = ["emg", cmd, rng.choice((mvc_3dc, myo)) if rng.random() < 0.2 else mvc_3dc]
        for o in picked:
            argv.append(f"{o}={rng.choice(OPTION_VALUES[o])}")   # "--k=-1": not read as an option
        if cmd == "grasp":
            argv += ["--rest", rest_3dc]
            norm = rng.random()
            if norm < 0.45:
                argv += ["--max", rng.choice((mvc_3dc, rest_3dc, myo, "/nonexistent.txt"))]
            elif norm < 0.9:
                argv += ["--raw-activation"]
        elif cmd == "envelope" and rng.random() < 0.5:
            argv += ["--rest", rng.choice((rest_3dc, myo))]
        argv += ["-o", model_out if cmd == "train" else out]
        return cmd + ":" + "+".join(picked), json.dumps(argv).encode()

    def options_argv(p: Path, seed: Path) -> list[str]:
        return json.loads(p.read_text())

    return [
        harness.Target("emg-file", files, file_argv, lambda rng, data, path: _emg_mutate(harness, rng, data),
                       ".txt"),
        harness.Target("emg-options", [str(seeds / "opts.json")], options_argv, options_mutate, ".json"),
        harness.Target("emg-model", [str(seeds / "emg_lda.hsm")],
                       lambda p, s: ["emg", "predict", str(p), test_3dc, "--format", "3dc", "-o", out],
                       harness.model_mutate, ".hsm"),
        harness.Target("emg-calibration", [str(seeds / "emg_calibration.hsm")],
                       lambda p, s: ["emg", "grasp", mvc_3dc, "--calibration", str(p), "-o", out],
                       harness.model_mutate, ".hsm"),
    ]
