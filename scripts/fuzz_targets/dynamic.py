"""Fuzz targets of the dynamic gestures (issue 18): trajectory tables, SHREC'17, point history, model files, options.

The harness's own ``shrec``, ``history`` and ``model-dynamic`` targets run ``predict-seq`` on mutated inputs; these
add the training side and the parts they leave out:

* ``traj-csv``: a mutated trajectory table (``sequence, label, [subject], [t], x, y, [z]``) through
  ``train dynamic --format trajectory`` (cells, headers, bytes);
* ``traj-parquet``: the same tables as Parquet (pandas metadata, column types, bytes) through ``predict-seq
  --format trajectory`` with a model trained on the seed;
* ``shrec-train``: a mutated copy of the bundled SHREC'17 excerpt (index fields, gzip bytes and text, bombs,
  missing files) through ``train dynamic --format shrec17``;
* ``history-train``: a mutated ``point_history.csv`` (rows, fields, class ids), sometimes with a mutated
  ``point_history_classifier_label.csv`` beside it, through ``train dynamic --format history``;
* ``dyn-model``: the JSON manifest of a ``train dynamic`` model file mutated (known keys set to wrong values or
  dropped, the tree mutated, the text broken), read by ``predict-seq``;
* ``dyn-options``: ``train dynamic --method M --states N --margin M`` then ``predict-seq --margin M`` on a tiny point
  history; the case file holds method, states, train margin and predict margin one a line (as argv holds them).

Seeds come from the bundled fixtures (``tests/fixtures/shrec17``) and, where present, ``../shared/data``'s
``point_history.csv``; without it a synthetic point history stands in.
"""
from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import zipfile
from pathlib import Path
from typing import Any

_OUT: Path = Path()          # per-harness-process output folder (set by targets())
_HISTORY_TINY: Path = Path()  # the point history dyn-options trains on
_METHODS = ("hmm", "hmm", "hmm-global", "trajectory", "trajectory", "temporal", "temporal-logreg")


def _main(argv: list[str]) -> None:
    """Run the CLI; a non-zero exit becomes ``SystemExit`` so the harness reads its code and stderr."""
    from handsyn.cli.main import main
    rc = main(argv)
    if rc:
        raise SystemExit(rc)


# --------------------------------------------------------------------------------------------------- seeds
def _history_rows(harness: Any, per_class: int, rng: random.Random) -> list[str]:
    """``per_class`` rows of each class of the shared point_history.csv, else synthetic ones (circles, lines)."""
    src = harness.SHARED / "mediapipe_keypoints" / "point_history.csv"
    if src.is_file():
        by: dict[str, list[str]] = {}
        for ln in src.read_text().splitlines():
            by.setdefault(ln.split(",")[0], []).append(ln)
        return [ln for k in sorted(by) for ln in rng.sample(by[k], min(per_class, len(by[k])))]
    import numpy as np
    rows = []
    for cls in range(4):
        for _ in range(per_class):
            s = np.linspace(0, 1, 16)
            if cls == 0:
                xy = np.zeros((16, 2)) + rng.gauss(0, 0.002)
            elif cls in (1, 2):
                a = 2 * np.pi * s * (1 if cls == 1 else -1)
                xy = 0.05 * np.c_[np.cos(a) - 1, np.sin(a)]
            else:
                xy = np.c_[0.1 * s, 0.02 * s]
            xy = xy - xy[0]
            rows.append(",".join([str(cls)] + [f"{v:.6f}" for v in xy.ravel()]))
    return rows


def _trajectory_tables(harness: Any, out: Path) -> list[Path]:
    """Two trajectory tables: 3-D palm paths of the bundled SHREC'17 excerpt (t, subject) and 2-D point-history
    paths (no t, no subject)."""
    import numpy as np
    import pandas as pd

    from handsyn.datasets.point_history import read_point_history
    from handsyn.datasets.shrec17 import read_shrec17

    rows = []
    for s in read_shrec17(harness.FIX / "shrec17"):
        palm = s.landmarks[:, 0, :]   # wrist: one 3-D point per frame
        for i, p in enumerate(palm[::2]):
            rows.append(dict(sequence=s.id, label=f"g{s.label14}", subject=f"p{s.subject}", t=round(i / 15, 4),
                             x=round(float(p[0]), 5), y=round(float(p[1]), 5), z=round(float(p[2]), 5)))
    shrec = out / "traj_shrec.csv"
    pd.DataFrame(rows).to_csv(shrec, index=False)
    ph = read_point_history(out / "history" / "point_history.csv")
    rows = [dict(sequence=f"h{i}", label=lab, x=round(float(x), 6), y=round(float(y), 6))
            for i, (pts, lab) in enumerate(zip(ph.points, ph.labels)) for x, y in np.asarray(pts)]
    hist = out / "traj_history.csv"
    pd.DataFrame(rows).to_csv(hist, index=False)
    return [shrec, hist]


def _train(data: Path, fmt: str, out: Path, *extra: str) -> Path:
    from handsyn.cli.main import main
    assert main(["train", "dynamic", "--data", str(data), "--format", fmt, "-o", str(out), *extra]) == 0, out
    return out


# ------------------------------------------------------------------------------------------------ mutations
_CELLS = (b"", b"nan", b"NaN", b"inf", b"-inf", b"1e400", b"-1e400", b"1e10", b"-1e300", b"1e13", b"x", b"\"",
          b"[1, 2]", b"{}", b"0x10", b"1_0", b"\xff\xfe", b"A" * 5000, b"\"a,b\"", b"-0", b"1e-400", b" ")


def _csv_cell(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    lines = data.split(b"\n")
    i = rng.randrange(len(lines) - 1) if len(lines) > 1 else 0
    cells = lines[i].split(b",")
    j = rng.randrange(len(cells))
    cells[j] = rng.choice(_CELLS)
    lines[i] = b",".join(cells)
    return ("header" if i == 0 else "cell"), b"\n".join(lines)


def _traj_csv_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    r = rng.random()
    if r < 0.35:
        return _csv_cell(rng, data)
    if r < 0.45:   # a header change: a column renamed, dropped, doubled
        head, _, body = data.partition(b"\n")
        cols = head.split(b",")
        j = rng.randrange(len(cols))
        op = rng.choice(("rename", "drop", "dup", "case"))
        if op == "rename":
            cols[j] = rng.choice((b"X", b"seq", b"", b"label", b"t", b"z", b"\xe9"))
        elif op == "drop":
            lines = [b",".join(c for k, c in enumerate(ln.split(b",")) if k != j) for ln in data.split(b"\n")]
            return "header-drop", b"\n".join(lines)
        elif op == "dup":
            cols.append(cols[j])
        else:
            cols[j] = cols[j].upper()
        return f"header-{op}", b",".join(cols) + b"\n" + body
    if r < 0.5:   # one sequence cut to a single sample, or all rows one sequence
        lines = data.split(b"\n")
        head, rows = lines[0], [ln for ln in lines[1:] if ln]
        if rng.random() < 0.5:
            return "one-row", head + b"\n" + rows[0] + b"\n"
        return "many-seqs", head + b"\n" + b"\n".join(b"q%d," % k + ln.split(b",", 1)[1] for k, ln in
                                                          enumerate(rows)) + b"\n"
    if r < 0.55:
        n = rng.choice((50_000, 400_000))
        lines = data.split(b"\n")
        return f"rows-{n}", lines[0] + b"\n" + b"\n".join(lines[1 + k % (len(lines) - 2)] for k in range(n))
    return harness.text_mutate(rng, data)


def _history_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    r = rng.random()
    if r < 0.3:
        what, b = _csv_cell(rng, b"\n" + data)   # no header: every line is a row
        return "field", b[1:]
    if r < 0.4:   # a class id
        lines = data.split(b"\n")
        i = rng.randrange(len(lines) - 1)
        cells = lines[i].split(b",")
        cells[0] = rng.choice((b"-1", b"4", b"9999", b"10000", b"1e9", b"2.5", b"nan", b"", b"x", b"9" * 400))
        lines[i] = b",".join(cells)
        return "class-id", b"\n".join(lines)
    if r < 0.45:   # a row with one value too many or too few
        lines = data.split(b"\n")
        i = rng.randrange(len(lines) - 1)
        lines[i] = lines[i] + b",0" if rng.random() < 0.5 else lines[i].rsplit(b",", 1)[0]
        return "width", b"\n".join(lines)
    return harness.text_mutate(rng, data)


def _history_argv(case: Path, harness: Any) -> list[str]:
    """train dynamic on the case; one case in five with a mutated class-name file beside it (written here, in the
    child, so the file and the case come from the same bytes)."""
    digest = hashlib.sha256(case.read_bytes()).digest()
    if digest[0] % 5 == 0:
        rng = random.Random(digest)
        _, lab = harness.text_mutate(rng, b"Stop\nClockwise\nCounter Clockwise\nMove\n")
        (case.parent / "point_history_classifier_label.csv").write_bytes(lab)
    return ["train", "dynamic", "--data", str(case), "--format", "history", "-o", str(_OUT / "history.zip")]


_MODEL_VALUES = (None, "", "x", "hmm", "temporal", "trajectory", "landmarks", "trajectory-discrete", -1, 0, 1, 2,
                 0.5, 1.5, 1e308, float("nan"), float("inf"), True, [], {}, [1, 2], {"a": 1}, "A" * 10_000,
                 2 ** 70, 51, 1000, ["a"], ["a", "a"], [None], [[1]], "../x", "shrec28", "history", "table")


def _leaves(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _leaves(v, prefix + (k,))
    elif isinstance(obj, list) and len(obj) <= 8:
        for i, v in enumerate(obj):
            out += _leaves(v, prefix + (i,))
    return out


def _model_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    man = json.loads(members["manifest.json"])
    r = rng.random()
    if r < 0.6:   # one known key under params (or the top) set to a wrong value, or dropped
        paths = [p for p in _leaves(man) if p[0] in ("params", "kind", "kind_version", "format", "arrays")]
        p = rng.choice(paths)
        parent = man
        for k in p[:-1]:
            parent = parent[k]
        if rng.random() < 0.2 and isinstance(parent, dict):
            del parent[p[-1]]
            what = "drop-" + ".".join(map(str, p))[-40:]
        else:
            parent[p[-1]] = rng.choice(_MODEL_VALUES)
            what = "set-" + ".".join(map(str, p))[-40:]
        members["manifest.json"] = json.dumps(man, allow_nan=True).encode()
    elif r < 0.85:
        members["manifest.json"] = json.dumps(harness.tree_mutate(rng, man), allow_nan=True).encode()
        what = "tree"
    else:
        what, members["manifest.json"] = harness.text_mutate(rng, members["manifest.json"])
        what = "text-" + what
    return what, harness._write_zip(members)


def _model_argv(case: Path, seed: Path, inputs: dict[str, tuple[str, str]]) -> list[str]:
    fmt, data = inputs[seed.name]
    return ["predict-seq", str(case), data, "--format", fmt, "-o", str(_OUT / "model.csv")]


_STATES = ("1", "3", "4", "50", "51", "0", "-1", "1e3", "nan", "4.5", " 3 ", "", "9" * 400, "0x10", "\u0663",
           "+2", "2 3", "inf", "\x00", "-0")
_MARGINS = ("0", "0.1", "1", "1.0", "1.0001", "-0", "-0.1", "nan", "inf", "-inf", "1e-400", "1e400", " .5 ", "1_0",
            "0.5%", "", "x", "5e-1", "0" * 500 + "1", "\u0660.\u0665")


def _options_seeds(out: Path) -> list[str]:
    paths = []
    for i, (m, s, tm, pm) in enumerate((("hmm", "3", "0.10", "0.2"), ("hmm-global", "2", "0", "1"),
                                        ("trajectory", "-", "0.5", "-"), ("temporal", "-", "1", "0"),
                                        ("hmm", "-", "-", "0.05"))):
        p = out / f"options{i}.txt"
        p.write_text(f"{m}\n{s}\n{tm}\n{pm}\n")
        paths.append(str(p))
    return paths


def _options_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    parts = data.decode().split("\n")[:4]
    r = rng.random()
    if r < 0.8:
        i = rng.randrange(4)
        parts[i] = (rng.choice(_METHODS) if i == 0 else rng.choice(_STATES + ("-",)) if i == 1
                    else rng.choice(_MARGINS + ("-",)))
        return f"set-{('method', 'states', 'margin', 'predict-margin')[i]}", "\n".join(parts).encode() + b"\n"
    return harness.text_mutate(rng, data)


def _options_call(case: Path) -> Any:
    parts = case.read_bytes().split(b"\n")
    parts += [b"-"] * (4 - len(parts))
    method, states, margin, pmargin = (os.fsdecode(p.replace(b"\0", b"")) for p in parts[:4])
    model = str(_OUT / "options.zip")
    argv = ["train", "dynamic", "--data", str(_HISTORY_TINY), "--format", "history", "-o", model]
    from handsyn.gestures.dynamic.dynamic_model import METHODS
    if method.strip() in METHODS and not method.strip().startswith("net"):
        argv.append(f"--method={method.strip()}")   # argparse choices; NAME=VALUE: a value may start with "-"
    if states != "-":
        argv.append(f"--states={states}")
    if margin != "-":
        argv.append(f"--margin={margin}")
    _main(argv)
    argv = ["predict-seq", model, str(_HISTORY_TINY), "--format", "history", "-o", str(_OUT / "options.csv")]
    if pmargin != "-":
        argv.append(f"--margin={pmargin}")
    _main(argv)
    return None


# --------------------------------------------------------------------------------------------------- targets
def targets(harness: Any, work: Path) -> list:
    """The dynamic-gesture targets; seeds are built once under ``work/dynamic``."""
    global _OUT, _HISTORY_TINY
    import pandas as pd

    root = work / "dynamic"
    _OUT = work / f"dynamic-out-{os.getpid()}"
    _OUT.mkdir(parents=True, exist_ok=True)
    done = root / "DONE"
    if not done.is_file():
        shutil.rmtree(root, ignore_errors=True)
        (root / "history").mkdir(parents=True)
        (root / "tiny").mkdir()
        rng = random.Random(0)
        (root / "history" / "point_history.csv").write_text("\n".join(_history_rows(harness, 10, rng)) + "\n")
        (root / "tiny" / "point_history.csv").write_text("\n".join(_history_rows(harness, 4, rng)) + "\n")
        tables = _trajectory_tables(harness, root)
        for t in tables:
            pd.read_csv(t).to_parquet(t.with_suffix(".parquet"), index=False)
            _train(t.with_suffix(".parquet"), "trajectory", t.with_name(t.stem + ".hsm"))
        shutil.copytree(harness.FIX / "shrec17", root / "shrec")
        _train(root / "shrec", "shrec17", root / "dyn_shrec_temporal.hsm", "--method", "temporal")
        hist = root / "history" / "point_history.csv"
        _train(hist, "history", root / "dyn_history_trajectory.hsm")
        _train(hist, "history", root / "dyn_history_hmm.hsm", "--method", "hmm", "--states", "3")
        _train(hist, "history", root / "dyn_history_temporal.hsm", "--method", "temporal-logreg")
        done.write_text("ok")
    _HISTORY_TINY = root / "tiny" / "point_history.csv"
    csvs = [str(root / "traj_shrec.csv"), str(root / "traj_history.csv")]
    parquets = [str(root / "traj_shrec.parquet"), str(root / "traj_history.parquet")]
    model_inputs = {"traj_shrec.hsm": ("trajectory", csvs[0]), "traj_history.hsm": ("trajectory", csvs[1]),
                    "dyn_shrec_temporal.hsm": ("shrec17", str(root / "shrec")),
                    **{f"dyn_history_{m}.hsm": ("history", str(root / "history" / "point_history.csv"))
                       for m in ("trajectory", "hmm", "temporal")}}
    hist_seeds = [str(root / "history" / "point_history.csv"), str(_HISTORY_TINY)]
    (root / "options").mkdir(exist_ok=True)
    return [
        harness.Target("traj-csv", csvs,
                       lambda p, s: ["train", "dynamic", "--data", str(p), "--format", "trajectory", "-o",
                                     str(_OUT / "traj.zip")],
                       lambda rng, data, path: _traj_csv_mutate(rng, data, path, harness), ".csv"),
        harness.Target("traj-parquet", parquets,
                       lambda p, s: ["predict-seq", str(s.with_suffix(".hsm")), str(p), "--format", "trajectory",
                                     "-o", str(_OUT / "traj.csv")],
                       harness.parquet_mutate, ".parquet"),
        harness.Target("shrec-train", [str(root / "shrec")],
                       lambda p, s: ["train", "dynamic", "--data", str(p), "--format", "shrec17", "--method",
                                     "temporal", "-o", str(_OUT / "shrec.zip")], folder=True),
        harness.Target("history-train", hist_seeds, lambda p, s: _history_argv(p, harness),
                       lambda rng, data, path: _history_mutate(rng, data, path, harness), ".csv"),
        harness.Target("dyn-model", [str(root / n) for n in model_inputs],
                       lambda p, s: _model_argv(p, s, model_inputs),
                       lambda rng, data, path: _model_mutate(rng, data, path, harness), ".hsm"),
        harness.Target("dyn-options", _options_seeds(root / "options"), lambda p, s: [],
                       lambda rng, data, path: _options_mutate(rng, data, path, harness), ".txt",
                       call=_options_call),
    ]
