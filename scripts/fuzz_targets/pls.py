"""Fuzz targets for the PLS control laws (``handsyn pls``, issue 18):

* ``pls-table``: the paired human / robot tables (``pls pair`` on the real landmark slice
  ``tests/fixtures/hand_media_landmarks.csv``: human joint angles in deg, the sr_fingers joints in rad), one of them
  mutated (a bad cell, a huge value, a short or glued row, the generic text damage) through ``pls fit``;
* ``pls-parquet``: the same tables as Parquet, mutated like every Parquet table, through ``pls fit``;
* ``pls-options``: ``-k``, ``--threshold``, ``--groups``, ``--split-col``, column patterns and units through
  ``pls fit``;
* ``pls-law``: a law file written by ``pls fit``, mutated like every model file, through ``pls report``;
* ``pls-pair``: the landmark table through ``pls pair``;
* ``pls-teach``: a teaching script (``pls teach --script``) on 3 s of the bundled video's recorded landmarks, mutated
  like text, and ``pls-teach-table``: that landmark table, mutated like a table, under the shipped script's moves.
"""
from __future__ import annotations

import json
import os
import random
from pathlib import Path
from typing import Any

BAD_CELLS = ("1e308", "-1e308", "1e400", "inf", "-inf", "nan", "", " ", "x", "1e7", "-1e7", "0x10", "1_0", "١",
             "9" * 400, '"', "1,2")

OPTION_VALUES: dict[str, tuple[str, ...]] = {
    "-k": ("-3", "0", "1", "2", "3", "5", "17", "1000", "99999999999"),
    "--threshold": ("nan", "inf", "-inf", "-1", "0", "1e-300", "10", "1e308"),
    "--split-col": ("source", "frame", "nope", "", "thumb_mcp"),
    "--human-cols": ("*", "thumb_*", "nope*", ",", "source", "*,*", "[", "frame"),
    "--robot-cols": ("*", "r*_j1", "nope", ",", "["),
    "--human-unit": ("deg", "rad"),
    "--robot-unit": ("deg", "rad"),
    "--groups": ("thumb:thumb_*=rt_*|fingers:index_*,middle_*=rf_*", "*=*", "a=b", "=", ":=", "x:thumb_*=nope*",
                 "thumb_*=rt_*:extra", "thumb:thumb_*=rt_*", "t:thumb_*=rt_*|u:thumb_*=rt_*|v:*=rf_*",
                 "thumb:thumb_*=rt_*|thumb:index_*=rf_*"),
}


def _table_mutate(harness: Any, rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """Table damage (a bad cell, a glued or short row, a duplicated header), else the generic text mutations."""
    lines = data.decode("utf-8", "replace").splitlines()
    r = rng.random()
    if r < 0.35 and len(lines) > 1:
        i = rng.randrange(1, len(lines))
        parts = lines[i].split(",")
        parts[rng.randrange(len(parts))] = rng.choice(BAD_CELLS)
        lines[i] = ",".join(parts)
        return "cell", ("\n".join(lines) + "\n").encode()
    if r < 0.42 and len(lines) > 2:
        i = rng.randrange(1, len(lines) - 1)
        lines[i] = lines[i] + "," + lines.pop(i + 1)
        return "glued", ("\n".join(lines) + "\n").encode()
    if r < 0.48 and len(lines) > 1:
        i = rng.randrange(1, len(lines))
        lines[i] = ",".join(lines[i].split(",")[:rng.randint(0, 5)])
        return "short-row", ("\n".join(lines) + "\n").encode()
    if r < 0.52 and lines:
        return "rows-dropped", ("\n".join(lines[:rng.randint(0, 4)]) + "\n").encode()
    if r < 0.55 and lines:
        header = lines[0].split(",")
        header[rng.randrange(len(header))] = header[rng.randrange(len(header))]
        lines[0] = ",".join(header)
        return "header-duplicate", ("\n".join(lines) + "\n").encode()
    return harness.text_mutate(rng, data)


def targets(harness: Any, work: Path) -> list:
    import pandas as pd

    import handsyn.cli.pls  # noqa: F401 - imported before the harness forks its cases
    import handsyn.pls.law  # noqa: F401
    from handsyn.cli.main import main

    landmarks = harness.FIX / "hand_media_landmarks.csv"
    if not landmarks.is_file():
        return []
    seeds = work / "seeds-pls"
    h, r, law = seeds / "human.csv", seeds / "robot.csv", seeds / "law.hpls"
    hp, rp = seeds / "human.parquet", seeds / "robot.parquet"
    if not (seeds / "DONE").is_file():
        seeds.mkdir(parents=True, exist_ok=True)
        assert main(["pls", "pair", str(landmarks), "--robot", "sr_fingers", "--mapping", "joint",
                     "--human-out", str(h), "--robot-out", str(r)]) == 0
        pd.read_csv(h).to_parquet(hp, index=False)
        pd.read_csv(r).to_parquet(rp, index=False)
        assert main(["pls", "fit", "--human", str(h), "--robot", str(r), "--split-col", "source",
                     "-o", str(law)]) == 0
        (seeds / "opts.json").write_text(json.dumps([]))
        (seeds / "DONE").write_text("")
    out = str(work / f"out-pls-{os.getpid()}.hpls")
    teach_table, teach_script = _teach_seeds(harness, work)

    def table_argv(p: Path, seed: Path) -> list[str]:
        human, robot = (str(p), str(r)) if seed.name.startswith("human") else (str(h), str(p))
        if p.suffix == ".parquet":
            human, robot = (str(p), str(rp)) if seed.name.startswith("human") else (str(hp), str(p))
        extra = ["--split-col", "source"] if seed.name.startswith("human") and p.stat().st_size % 3 == 0 else []
        return ["pls", "fit", "--human", human, "--robot", robot, *extra, "-o", out]

    def options_mutate(rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
        picked = rng.sample(sorted(OPTION_VALUES), rng.randint(1, 4))
        argv = ["pls", "fit", "--human", str(h), "--robot", str(r)]
        for o in picked:
            value = rng.choice(OPTION_VALUES[o])
            if o == "--groups":
                argv += ["--groups", *value.split("|")]
            else:
                argv.append(f"{o}={value}")
        argv += ["-o", out]
        return "+".join(picked), json.dumps(argv).encode()

    def report_argv(p: Path, seed: Path) -> list[str]:
        return ["pls", "report", str(p)] + (["--json"] if p.stat().st_size % 2 else [])

    def pair_argv(p: Path, seed: Path) -> list[str]:
        return ["pls", "pair", str(p), "--robot", "sr_fingers", "--mapping", "joint",
                "--human-out", str(work / f"out-pls-h-{os.getpid()}.csv"),
                "--robot-out", str(work / f"out-pls-r-{os.getpid()}.csv")]

    def teach_argv(p: Path, seed: Path) -> list[str]:
        table, script = (str(teach_table), str(p)) if p.suffix == ".teach" else (str(p), str(teach_script))
        return ["pls", "teach", "--landmarks", table, "--robot", "sr_fingers", "--teacher", "fuzz", "--script",
                script, "--human-out", str(work / f"out-teach-h-{os.getpid()}.csv"),
                "--robot-out", str(work / f"out-teach-r-{os.getpid()}.csv")]

    table_gen = lambda rng, data, path: _table_mutate(harness, rng, data)  # noqa: E731
    text_gen = lambda rng, data, path: harness.text_mutate(rng, data)  # noqa: E731
    return [
        harness.Target("pls-teach", [str(teach_script)], teach_argv, text_gen, ".teach"),
        harness.Target("pls-teach-table", [str(teach_table)], teach_argv, table_gen, ".csv"),
        harness.Target("pls-table", [str(h), str(r)], table_argv, table_gen, ".csv"),
        harness.Target("pls-parquet", [str(hp), str(rp)], table_argv, harness.parquet_mutate, ".parquet"),
        harness.Target("pls-options", [str(seeds / "opts.json")], lambda p, s: json.loads(p.read_text()),
                       options_mutate, ".json"),
        harness.Target("pls-law", [str(law)], report_argv, harness.model_mutate, ".hpls"),
        harness.Target("pls-pair", [str(landmarks)], pair_argv, table_gen, ".csv"),
    ]


def _teach_seeds(harness: Any, work: Path) -> tuple[Path, Path]:
    """A landmark table of the bundled video's first 3 s (recorded landmarks) and a teaching script for it."""
    import numpy as np

    from handsyn.capture import HandObservation, observations_to_table
    from handsyn.datasets import write_landmark_table

    seeds = work / "seeds-teach"
    table, script = seeds / "video.csv", seeds / "session.teach"
    if not (seeds / "DONE").is_file():
        seeds.mkdir(parents=True, exist_ok=True)
        d = np.load(harness.FIX / "human_hand_video_landmarks.npz")
        obs = [HandObservation("human_hand_video.mp4", i, i * 1000.0 / 30, 0, str(d["handedness"][i]), 1.0,
                               d["image"][i].astype(float), d["world"][i].astype(float), 1280, 720)
               for i in range(90)]
        write_landmark_table(observations_to_table(obs), table)
        script.write_text("at 1.45\npose neutral\ncapture\nat 0.75\nset rt_j1 20 rt_j2 35 rf_j2 20\n"
                          "nudge rf_j3 15\ncapture\nshow\nat 2.3\nset rt_j2 40 rt_j3 25\ncapture\nundo\n"
                          "capture\npose safe\n")
        (seeds / "DONE").write_text("")
    return table, script
