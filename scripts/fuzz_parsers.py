"""Fuzz every handsyn file parser through the command line: "a clean error or a valid result, never anything else".

For each parser a few valid inputs are built (tiny models trained here, small tables and folders copied from
``tests/fixtures`` and ``../shared/data``), then mutated (byte flips, truncation, non-UTF-8 bytes, huge numbers,
deep nesting, YAML alias bombs, ZIP members encrypted / oddly compressed / renamed / extra / missing, wrong JSON
types, npz arrays of wrong shape / dtype / NaN, huge cells) and run through ``handsyn.cli.main.main(argv)`` in a
forked child with a time and memory limit. Outcomes:

``ok``         exit 0
``clean``      exit 2 with one ``handsyn: error:`` line of at most 1,000 characters
``long``       a clean error whose message is longer than that
``exception``  an exception escaped ``main`` (a traceback for the user); the type and innermost handsyn frame
               are tallied
``hang``       the case ran past ``--timeout`` seconds
``crash``      the child died (signal) or exited otherwise

Usage::

    python scripts/fuzz_parsers.py --cases 2000 --seed 0 [--targets robot,model-static,...] [--work DIR]

Prints one table row per target and, with ``--json``, writes every non-clean case (target, mutation, outcome).
"""
from __future__ import annotations

import argparse
import gzip
import io
import json
import os
import random
import resource
import select
import shutil
import signal
import socket
import struct
import sys
import time
import traceback
import zipfile
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HANDSYN_SHARED_DATA", ROOT.parent / "shared" / "data"))
FIX = ROOT / "tests" / "fixtures"
MAX_MESSAGE = 1000

# --------------------------------------------------------------------------------------------------- corpus


def _train_static(out: Path, model: str, table: Path, fmt: str) -> None:
    from handsyn.cli.main import main
    assert main(["train", "static", "--data", str(table), "--format", fmt, "--model", model, "-o", str(out)]) == 0


def build_corpus(work: Path) -> dict[str, Any]:
    """Valid inputs for every target (built once per work folder)."""
    import pandas as pd

    from handsyn.datasets.point_history import read_point_history
    from handsyn.gestures.dynamic.dynamic_model import DynamicGestureModel
    from handsyn.gestures.dynamic.startstop import StartStopSVM

    seeds = work / "seeds"
    done = seeds / "DONE"
    if done.is_file():
        return json.loads(done.read_text())
    shutil.rmtree(seeds, ignore_errors=True)
    seeds.mkdir(parents=True)
    c: dict[str, Any] = {}
    # robots
    rdir = ROOT / "src" / "handsyn" / "robots" / "data"
    c["robot"] = []
    for y in sorted(rdir.glob("*.yaml")):
        shutil.copy(y, seeds / y.name)
        c["robot"].append(str(seeds / y.name))
    # tables
    shutil.copy(FIX / "hand_media_landmarks.csv", seeds / "table.csv")
    pd.read_csv(FIX / "hand_media_landmarks.csv").to_parquet(seeds / "table.parquet", index=False)
    asl = pd.read_csv(FIX / "static" / "asl_letters_sample.csv")
    asl.to_csv(seeds / "asl.csv", index=False)
    asl.to_parquet(seeds / "asl.parquet", index=False)
    c["table-csv"] = [str(seeds / "table.csv"), str(seeds / "asl.csv")]
    c["table-parquet"] = [str(seeds / "table.parquet"), str(seeds / "asl.parquet")]
    shutil.copy(FIX / "static" / "keypoint_sample.csv", seeds / "keypoint.csv")
    c["kazuhito"] = [str(seeds / "keypoint.csv")]
    c["asl-letters"] = [str(seeds / "asl.csv")]
    hist_lines = (SHARED / "mediapipe_keypoints" / "point_history.csv").read_text().splitlines()
    rng = random.Random(0)
    by_class: dict[str, list[str]] = {}
    for ln in hist_lines:
        by_class.setdefault(ln.split(",")[0], []).append(ln)
    hist = [ln for v in by_class.values() for ln in rng.sample(v, min(15, len(v)))]
    (seeds / "history").mkdir()
    (seeds / "history" / "point_history.csv").write_text("\n".join(hist) + "\n")
    c["history"] = [str(seeds / "history" / "point_history.csv")]
    # static models: 2-D (Kazuhito) and 3-D (asl letters)
    c["model-static"] = []
    for model, table, fmt in (("mlp", seeds / "keypoint.csv", "kazuhito"), ("logreg", seeds / "asl.csv", "table"),
                              ("knn", seeds / "keypoint.csv", "kazuhito"), ("lda", seeds / "asl.csv", "table")):
        out = seeds / f"static_{model}.hsm"
        _train_static(out, model, table, fmt)
        c["model-static"].append(str(out))
    c["static-2d"] = str(seeds / "static_knn.hsm")
    # dynamic models on point-history trajectories, one per method
    ph = read_point_history(seeds / "history" / "point_history.csv")
    c["model-dynamic"] = []
    small = {"temporal-ensemble": {"hidden_layer_sizes": (16,), "max_iter": 50}}
    for method in ("hmm", "hmm-global", "temporal", "temporal-logreg", "temporal-ensemble"):
        m = DynamicGestureModel(method, input_kind="trajectory", classifier_params=small.get(method))
        m.fit(list(ph.points), ph.labels)
        out = seeds / f"dyn_{method}.hsm"
        m.save(out)
        c["model-dynamic"].append(str(out))
    # SHREC'17: a tiny folder (3 gestures x 2 subjects x 2 trials), and a landmark model trained on it
    src = SHARED / "shrec17"
    sroot = seeds / "shrec"
    sroot.mkdir()
    keep = []
    for line in (src / "train_gestures.txt").read_text().splitlines():
        g, f, s, e = (int(v) for v in line.split()[:4])
        if g in (1, 5, 8) and f == 1 and s in (2, 3) and e in (1, 2):
            keep.append(line)
            rel = f"gesture_{g}/finger_{f}/subject_{s}/essai_{e}"
            (sroot / rel).mkdir(parents=True)
            shutil.copy(src / rel / "skeletons_world.txt.gz", sroot / rel / "skeletons_world.txt.gz")
    (sroot / "train_gestures.txt").write_text("\n".join(keep) + "\n")
    c["shrec"] = [str(sroot)]
    from handsyn.gestures.dynamic.sequences import load_sequences
    data = load_sequences(sroot, "shrec17")
    dl = DynamicGestureModel("temporal").fit(data.sequences, data.labels)
    dl.save(seeds / "dyn_landmarks.hsm")
    c["dyn-landmarks"] = str(seeds / "dyn_landmarks.hsm")
    c["model-dynamic"].append(c["dyn-landmarks"])
    # the same model calibrated to one person (calibrate-seq: rejection.person and its keys; the class means
    # adapted, openset.base_means.*), and with the threshold alone
    from handsyn.gestures.dynamic import calibrate_to_person
    calibrate_to_person(dl, data.sequences[:6], data.labels[:6], person="p").save(seeds / "dyn_landmarks_person.hsm")
    calibrate_to_person(dl, data.sequences[:6], data.labels[:6], adapt_means=False).save(
        seeds / "dyn_landmarks_person_t.hsm")
    c["dyn-person"] = [str(seeds / "dyn_landmarks_person.hsm"), str(seeds / "dyn_landmarks_person_t.hsm"),
                       c["dyn-landmarks"]]
    c["model-dynamic"] += c["dyn-person"][:2]
    # the landmark default (net-ensemble: a network, a temporal member and the open-set arrays), briefly trained
    net = DynamicGestureModel("net-ensemble", classifier_params={
        "net_params": {"epochs": 2}, "temporal_params": {"hidden_layer_sizes": (16,), "max_iter": 50}})
    net.fit(data.sequences, data.labels)
    net.save(seeds / "dyn_net_ensemble.hsm")
    c["model-dynamic"].append(str(seeds / "dyn_net_ensemble.hsm"))
    # start/stop SVM on 3-D asl letters ("A" = start)
    from handsyn.datasets.landmark_table import landmarks_array
    lm = landmarks_array(asl)
    ss = StartStopSVM().fit(np.stack([StartStopSVM.features(x) for x in lm]),
                            np.where(asl["label"].to_numpy() == "A", "start", "stop"))
    ss.save(seeds / "startstop.hsm")
    c["model-startstop"] = [str(seeds / "startstop.hsm")]
    # synergy model (packaged gesture table) and one with a library entry
    from handsyn.cli.main import main
    assert main(["synergies", "fit", "-o", str(seeds / "syn.hsyn")]) == 0
    assert main(["synergies", "encode", str(seeds / "syn.hsyn"), str(FIX / "synergies" / "asl_B_to_A.csv"),
                 "--name", "BA", "--add", "--output-model", str(seeds / "syn_lib.hsyn")]) == 0
    c["model-synergy"] = [str(seeds / "syn.hsyn"), str(seeds / "syn_lib.hsyn")]
    done.write_text(json.dumps(c))
    return c


# ------------------------------------------------------------------------------------------------ mutations
HUGE_NUMBERS = (b"1e400", b"-1e400", b"1" + b"0" * 400, b"-" + b"9" * 5000, b"nan", b".inf", b"inf", b"1e-400",
                b"18446744073709551616", b"0x" + b"f" * 300, b"")
NON_UTF8 = (b"\xff\xfe", b"\xc3\x28", b"\x80", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80", b"\x00")


def _pos(rng: random.Random, data: bytes) -> int:
    return rng.randrange(len(data) + 1)


def m_flip(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rng.choice((1, 1, 2, 4, 16))):
        if b:
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def m_byte(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    if b:
        b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def m_truncate(rng: random.Random, data: bytes) -> bytes:
    return data[:_pos(rng, data)]


def m_delete(rng: random.Random, data: bytes) -> bytes:
    i = _pos(rng, data)
    return data[:i] + data[i + rng.randint(1, 64):]


def m_duplicate(rng: random.Random, data: bytes) -> bytes:
    i = _pos(rng, data)
    j = min(len(data), i + rng.randint(1, 200))
    return data[:j] + data[i:j] * rng.randint(1, 5) + data[j:]


def m_non_utf8(rng: random.Random, data: bytes) -> bytes:
    i = _pos(rng, data)
    return data[:i] + rng.choice(NON_UTF8) + data[i:]


def _number_spans(data: bytes) -> list[tuple[int, int]]:
    import re
    return [m.span() for m in re.finditer(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?", data)]


def m_huge_number(rng: random.Random, data: bytes) -> bytes:
    spans = _number_spans(data)
    if not spans:
        return data + rng.choice(HUGE_NUMBERS)
    a, b = rng.choice(spans)
    return data[:a] + rng.choice(HUGE_NUMBERS) + data[b:]


def m_huge_cell(rng: random.Random, data: bytes) -> bytes:
    spans = _number_spans(data)
    a, b = rng.choice(spans) if spans else (len(data), len(data))
    return data[:a] + b"A" * rng.choice((1000, 100_000, 1_000_000)) + data[b:]


def m_token(rng: random.Random, data: bytes) -> bytes:
    toks = (b",", b"\n", b"\"", b"'", b"[", b"]", b"{", b"}", b":", b"&a", b"*a", b"!!python/object:os.system",
            b"\t", b"\r", b"#", b"-", b"%", b"\\", b"\n\n\n", b",,,,")
    i = _pos(rng, data)
    return data[:i] + rng.choice(toks) + data[i:]


def m_nesting(rng: random.Random, data: bytes) -> bytes:
    d = rng.choice((100, 1000, 10_000, 100_000))
    nest = b"[" * d + b"]" * d if rng.random() < 0.5 else b"{a: " * d + b"1" + b"}" * d
    i = _pos(rng, data)
    return data[:i] + nest + data[i:]


GENERIC = (m_flip, m_byte, m_truncate, m_delete, m_duplicate, m_non_utf8, m_huge_number, m_huge_cell, m_token,
           m_nesting)


def text_mutate(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    ops = rng.sample(GENERIC, rng.choice((1, 1, 1, 2, 3)))
    for op in ops:
        data = op(rng, data)
    return "+".join(o.__name__[2:] for o in ops), data


# -- structured: YAML / JSON trees
def _random_value(rng: random.Random, depth: int = 0) -> Any:
    choice = rng.randrange(14)
    if choice == 0:
        return None
    if choice == 1:
        return rng.choice((True, False))
    if choice == 2:
        return rng.choice((0, -1, 1, 2 ** 63, 10 ** 400, -(10 ** 30)))
    if choice == 3:
        return rng.choice((0.0, -0.0, 1e308, float("nan"), float("inf"), -float("inf"), 1e-320))
    if choice == 4:
        return rng.choice(("", "x", "50%", "abc%", "1e400%", "nan%", "\x00", "A" * 100_000, "Ω"))
    if choice == 5 and depth < 3:
        return [_random_value(rng, depth + 1) for _ in range(rng.randint(0, 4))]
    if choice == 6 and depth < 3:
        return {rng.choice(("name", "joints", "lower", "*", "x", 1, None)): _random_value(rng, depth + 1)
                for _ in range(rng.randint(0, 3))}
    if choice == 7:
        return [[[[[[]]]]]]
    if choice == 8:
        return list(range(rng.choice((0, 1, 5, 10_000))))
    return rng.choice((1.5, "mitra", [], {}, 3, "right"))


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:50]):
            out += _paths(v, prefix + (i,))
    return out


def tree_mutate(rng: random.Random, obj: Any) -> Any:
    """Replace, delete or retype one node of a JSON/YAML tree (in place where possible)."""
    import copy
    obj = copy.deepcopy(obj)
    for _ in range(rng.choice((1, 1, 2, 3))):
        paths = _paths(obj)
        path = rng.choice(paths)
        if not path:
            obj = _random_value(rng)
            continue
        parent = obj
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        r = rng.random()
        if r < 0.2 and isinstance(parent, dict):
            del parent[key]
        elif r < 0.3 and isinstance(parent, list):
            parent.pop(key)
        elif r < 0.4 and isinstance(parent, list):
            parent.extend(parent[:1] * rng.choice((1, 5, 200)))
        else:
            parent[key] = _random_value(rng)
    return obj


def alias_bomb(levels: int = 9, width: int = 10) -> bytes:
    lines = ['a0: &a0 ["lol"]']
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    lines += [f"name: *a{levels}", "joints: [{name: j, lower: 0, upper: 1, velocity: 1}]"]
    return ("\n".join(lines) + "\n").encode()


def yaml_mutate(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    import yaml
    r = rng.random()
    if r < 0.08:
        return "alias-bomb", alias_bomb(rng.choice((4, 6, 9)), rng.choice((5, 10)))
    if r < 0.12:
        n = rng.choice((1000, 20_000, 100_000))
        body = "name: big\njoints:\n" + "".join(f"  - {{name: j{i}, lower: 0, upper: 1, velocity: 1}}\n"
                                                for i in range(n))
        return f"joints-{n}", body.encode()
    if r < 0.55:
        tree = yaml.safe_load(data)
        tree = tree_mutate(rng, tree)
        try:
            return "tree", yaml.safe_dump(tree, allow_unicode=True, sort_keys=False).encode()
        except (yaml.YAMLError, RecursionError):
            return "tree", data
    return text_mutate(rng, data)


# -- model files
def _read_zip(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write_zip(members: dict[str, bytes], compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    return buf.getvalue()


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _array_mutate(rng: random.Random, a: np.ndarray) -> np.ndarray:
    r = rng.randrange(13)
    if r == 0:
        return a.reshape(-1)
    if r == 1:
        return np.zeros((0,) + a.shape[1:], dtype=a.dtype)
    if r == 2 and a.size:
        b = np.array(a, dtype=float)
        b.flat[rng.randrange(b.size)] = rng.choice((np.nan, np.inf, -np.inf, 1e308))
        return b
    if r == 3:
        return a.astype(str) if a.dtype.kind != "U" else np.zeros(a.shape)
    if r == 4:
        return a.astype(complex) if a.dtype.kind in "fiub" else a
    if r == 5:
        return np.concatenate([a.reshape(-1), a.reshape(-1)[:1]]) if a.size else np.ones(3)
    if r == 6:
        return a[None]
    if r == 7:
        return np.array(rng.choice((1.0, -1, 0, 10 ** 18)))
    if r == 8:
        return a.astype(bool) if a.dtype.kind != "U" else a
    if r == 9:
        return np.ones((rng.choice((1, 3, 500)), rng.choice((1, 7))))
    if r == 10:
        return (a.astype(np.float16) if a.dtype.kind == "f" else a)
    if r == 11:
        return np.full(a.shape, -5 if a.dtype.kind in "iu" else 1e300, dtype=a.dtype) if a.dtype.kind in "iuf" else a
    return a.T if a.ndim == 2 else np.array([["x"]])


def _bomb_member() -> bytes:
    return b"\0" * (300 * 1024 * 1024)


def model_mutate(rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
    members = _read_zip(path)
    r = rng.random()
    if r < 0.25:
        man = json.loads(members["manifest.json"])
        sub = rng.random()
        if sub < 0.15:
            d = rng.choice((1000, 100_000))
            members["manifest.json"] = b'{"format": "handsyn-model", "x": ' + b"[" * d + b"]" * d + b"}"
            return "manifest-deep", _write_zip(members)
        man = tree_mutate(rng, man)
        members["manifest.json"] = json.dumps(man).encode()
        return "manifest-tree", _write_zip(members)
    if r < 0.55:
        with np.load(io.BytesIO(members["arrays.npz"]), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        k = rng.choice(sorted(arrays))
        sub = rng.random()
        if sub < 0.1:
            del arrays[k]
            what = "npz-missing"
        elif sub < 0.15:
            arrays[k] = np.array([{"a": 1}], dtype=object)
            what = "npz-object"
        else:
            arrays[k] = _array_mutate(rng, arrays[k])
            what = "npz-array"
        try:
            members["arrays.npz"] = _npz_bytes(arrays)
        except (ValueError, TypeError):
            return "npz-unsaveable", data
        return what, _write_zip(members)
    if r < 0.62:
        return "encrypted", _set_flag(_write_zip(members), 0x1)
    if r < 0.68:
        method = rng.choice((zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA))
        return f"compression-{method}", _write_zip(members, method)
    if r < 0.71:
        return "compression-99", _set_method(_write_zip(members, zipfile.ZIP_STORED), 99)
    if r < 0.75:
        name = rng.choice(sorted(members))
        members[rng.choice(("../evil", "/abs", "manifest.JSON", "x" * 300, "arrays.npz/", name + ".bak"))] = \
            members.pop(name)
        return "renamed", _write_zip(members)
    if r < 0.78:
        members[rng.choice(("extra.bin", "../../etc/passwd", "arrays.npz2"))] = b"x" * 10
        return "extra-member", _write_zip(members)
    if r < 0.80:
        members[rng.choice(("manifest.json", "arrays.npz"))] = _bomb_member()
        return "zip-bomb", _write_zip(members)
    if r < 0.82:
        with np.load(io.BytesIO(members["arrays.npz"]), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        arrays["bomb"] = np.zeros(200_000_000 // 8)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        members["arrays.npz"] = buf.getvalue()
        return "npz-bomb", _write_zip(members)
    return text_mutate(rng, data)


def _set_flag(data: bytes, flag: int) -> bytes:
    b = bytearray(data)
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = b.find(sig)
        while i >= 0:
            v = struct.unpack_from("<H", b, i + off)[0] | flag
            struct.pack_into("<H", b, i + off, v)
            i = b.find(sig, i + 4)
    return bytes(b)


def _set_method(data: bytes, method: int) -> bytes:
    b = bytearray(data)
    for sig, off in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        i = b.find(sig)
        while i >= 0:
            struct.pack_into("<H", b, i + off, method)
            i = b.find(sig, i + 4)
    return bytes(b)


# -- parquet
def parquet_mutate(rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
    import pyarrow as pa
    import pyarrow.parquet as pq
    r = rng.random()
    if r < 0.5:
        t = pq.read_table(path)
        meta = dict(t.schema.metadata or {})
        pm = json.loads(meta[b"pandas"])
        sub = rng.random()
        if sub < 0.1:
            meta[b"pandas"] = rng.choice((b"{", b"[]", b"null", b"\xff", b'{"columns": 5}', b"1e400"))
        else:
            meta[b"pandas"] = json.dumps(tree_mutate(rng, pm)).encode()
        buf = io.BytesIO()
        pq.write_table(t.replace_schema_metadata(meta), buf)
        return "pandas-metadata", buf.getvalue()
    if r < 0.7:
        t = pq.read_table(path)
        i = rng.randrange(t.num_columns)
        col = t.column(i)
        new = rng.choice((pa.array(["x"] * len(col)), pa.array([None] * len(col), pa.float64()),
                          pa.array([1e308] * len(col)), pa.array([[1.0]] * len(col)),
                          pa.array(["A" * 1_000_000] + [""] * (len(col) - 1))))
        t = t.set_column(i, t.field(i).name if rng.random() < 0.8 else "x0", new)
        buf = io.BytesIO()
        pq.write_table(t, buf)
        return "parquet-column", buf.getvalue()
    return text_mutate(rng, data)


# -- SHREC folder
def shrec_mutate(rng: random.Random, root: Path) -> str:
    index = root / "train_gestures.txt"
    skel = sorted(root.rglob("skeletons_world.txt.gz"))
    r = rng.random()
    if r < 0.35:
        what, b = text_mutate(rng, index.read_bytes())
        index.write_bytes(b)
        return "index-" + what
    if r < 0.45:
        lines = index.read_text().splitlines()
        i = rng.randrange(len(lines))
        parts = lines[i].split()
        j = rng.randrange(6)
        parts[j] = rng.choice(("9" * 300, "-1", "0", "99", "1e3", "../..", "1" * 5000))
        lines[i] = " ".join(parts)
        index.write_text("\n".join(lines) + "\n")
        return "index-field"
    p = rng.choice(skel)
    if r < 0.6:
        what, b = text_mutate(rng, p.read_bytes())
        p.write_bytes(b)
        return "gz-bytes-" + what
    if r < 0.9:
        what, b = text_mutate(rng, gzip.decompress(p.read_bytes()))
        p.write_bytes(gzip.compress(b))
        return "gz-text-" + what
    if r < 0.95:
        p.write_bytes(gzip.compress(b"0 " * 66 * 10 + b"\n" + b"1" * 50_000_000))
        return "gz-bomb"
    p.unlink()
    return "gz-missing"


def send_as_peer(port: int, data: bytes) -> None:
    """A fake peer on a listener at 127.0.0.1:``port`` (a plugin's ``call`` target): send ``data``, half-close and
    read until the listener hangs up; it may hang up on a bad line, which is its answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=3.0) as s:
        try:
            s.sendall(data)
            s.shutdown(socket.SHUT_WR)
            while s.recv(65536):
                pass
        except OSError:
            pass


# --------------------------------------------------------------------------------------------------- runner
class Target:
    def __init__(self, name: str, seeds: list[str], argv: Callable[[Path, Path], list[str]],
                 mutate: Callable[[random.Random, bytes, Path], tuple[str, bytes]] | None = None,
                 suffix: str = "", folder: bool = False, call: Callable[[Path], Any] | None = None):
        self.name, self.seeds, self.argv, self.mutate = name, seeds, argv, mutate
        self.suffix, self.folder, self.call = suffix, folder, call


def targets(c: dict[str, Any], work: Path) -> list[Target]:
    out = str(work / f"out-{os.getpid()}.csv")
    table = c["table-csv"][0]

    def static_argv(p: Path, seed: Path) -> list[str]:
        return ["predict", str(p), table, "-o", out]

    def dyn_argv(p: Path, seed: Path) -> list[str]:
        if seed.name in ("dyn_landmarks.hsm", "dyn_landmarks_person.hsm", "dyn_landmarks_person_t.hsm"):
            return ["predict-seq", str(p), c["shrec"][0], "--format", "shrec17", "-o", out]
        return ["predict-seq", str(p), c["history"][0], "--format", "history", "-o", out]

    def read_asl(p: Path) -> Any:
        from handsyn.datasets.public import read_asl_letters
        return read_asl_letters(p)

    gen = lambda rng, data, path: text_mutate(rng, data)  # noqa: E731
    return [
        Target("robot", c["robot"], lambda p, s: ["robots", "show", str(p)],
               lambda rng, data, path: yaml_mutate(rng, data), ".yaml"),
        Target("model-static", c["model-static"], static_argv, model_mutate, ".hsm"),
        Target("model-dynamic", c["model-dynamic"], dyn_argv, model_mutate, ".hsm"),
        Target("calibrate-seq", c["dyn-person"],
               lambda p, s: ["calibrate-seq", str(p), c["shrec"][0], "--format", "shrec17", "-o",
                             str(work / f"cal-{os.getpid()}.hsm")], model_mutate, ".hsm"),
        Target("model-startstop", c["model-startstop"],
               lambda p, s: ["command-loop", "--startstop", str(p), "--model", c["dyn-landmarks"],
                             "--table", table], model_mutate, ".hsm"),
        Target("model-synergy", c["model-synergy"],
               lambda p, s: ["synergies", "encode", str(p), str(FIX / "synergies" / "asl_B_to_A.csv")],
               model_mutate, ".hsyn"),
        Target("shrec", c["shrec"], lambda p, s: ["predict-seq", c["dyn-landmarks"], str(p), "--format", "shrec17",
                                                  "-o", out], folder=True),
        Target("table-csv", c["table-csv"], lambda p, s: ["predict", c["model-static"][1], str(p), "-o", out], gen,
               ".csv"),
        Target("table-parquet", c["table-parquet"],
               lambda p, s: ["predict", c["model-static"][1], str(p), "-o", out], parquet_mutate, ".parquet"),
        Target("kazuhito", c["kazuhito"],
               lambda p, s: ["predict", c["static-2d"], str(p), "--format", "kazuhito", "-o", out], gen, ".csv"),
        Target("history", c["history"], lambda p, s: ["predict-seq", c["model-dynamic"][2], str(p), "--format",
                                                      "history", "-o", out], gen, ".csv"),
        Target("asl-letters", c["asl-letters"], lambda p, s: [], gen, ".csv", call=read_asl),
    ]


PLUGINS = Path(__file__).resolve().parent / "fuzz_targets"


def plugin_targets(work: Path) -> list[Target]:
    """Targets of ``scripts/fuzz_targets/*.py``: one module per subject, each ``targets(harness, work)``.

    A plugin gets this module as ``harness`` (for :class:`Target`, the mutations and ``SHARED`` / ``FIX``) and builds
    its own seeds under ``work``; a plugin whose seeds need data that is missing returns no targets.
    """
    import importlib.util
    out: list[Target] = []
    for f in sorted(PLUGINS.glob("*.py")):
        if f.name.startswith("_"):
            continue
        spec = importlib.util.spec_from_file_location(f"fuzz_targets_{f.stem}", f)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        out.extend(mod.targets(sys.modules[__name__], work))
    return out


def _innermost(tb: Any) -> str:
    frames = traceback.extract_tb(tb)
    ours = [f for f in frames if "handsyn" in f.filename]
    f = (ours or frames)[-1]
    return f"{Path(f.filename).name}:{f.name}"


def _address_space() -> int:
    """Bytes of address space this process has mapped (0 where /proc is missing).

    A fork inherits its parent's mappings: once pyarrow has run here (a Parquet mutation) they reach about 2.5 GB,
    so an absolute limit would leave a case no room to grow its stack (a segfault on deep recursion, counted as a
    crash of the parser)."""
    try:
        return int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def run_child(target: Target, case: Path, seed: Path, work: Path, mem_gb: float, timeout: float) -> dict[str, Any]:
    """Run one case in a forked child; the outcome as a dict."""
    err_path = work / f"stderr-{os.getpid()}.txt"  # per harness process: several may share a work folder
    res_path = work / f"result-{os.getpid()}.json"
    for p in (err_path, res_path):
        p.unlink(missing_ok=True)
    t0 = time.monotonic()
    rfd, wfd = os.pipe()  # the child holds the write end: it closes when the child exits, waking select()
    pid = os.fork()
    if pid == 0:  # child
        os.close(rfd)
        try:
            limit = _address_space() + int(mem_gb * 2 ** 30)   # on top of what the fork inherited
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            fd = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            sys.stdout = open(1, "w", closefd=False)
            sys.stderr = open(2, "w", closefd=False)
            res: dict[str, Any]
            try:
                if target.call is not None:
                    from handsyn.errors import HandsynError
                    try:
                        target.call(case)
                        rc = 0
                    except HandsynError as exc:
                        print(f"handsyn: error: {exc}", file=sys.stderr)
                        rc = 2
                else:
                    import importlib
                    rc = importlib.import_module("handsyn.cli.main").main(target.argv(case, seed))
                res = {"rc": rc}
            except SystemExit as exc:
                res = {"rc": exc.code if isinstance(exc.code, int) else 1}
            except BaseException as exc:  # noqa: BLE001 - the harness tallies whatever escapes
                res = {"exception": type(exc).__name__, "where": _innermost(exc.__traceback__),
                       "message": str(exc)[:200]}
            sys.stderr.flush()
            Path(res_path).write_text(json.dumps(res))
        except BaseException:  # noqa: BLE001
            os._exit(3)
        os._exit(0)
    os.close(wfd)
    ready, _, _ = select.select([rfd], [], [], timeout)
    os.close(rfd)
    if not ready:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        return {"outcome": "hang", "seconds": timeout}
    _, status = os.waitpid(pid, 0)
    secs = time.monotonic() - t0
    if not res_path.is_file():
        return {"outcome": "crash", "status": status, "seconds": secs}
    res = json.loads(res_path.read_text())
    err = err_path.read_bytes() if err_path.is_file() else b""
    res["seconds"] = secs
    res["stderr_bytes"] = len(err)
    if "exception" in res:
        res["outcome"] = "exception"
    elif res["rc"] == 0:
        res["outcome"] = "ok"
    elif res["rc"] == 2 and b"handsyn: error:" in err:
        line = next(ln for ln in err.splitlines() if ln.startswith(b"handsyn: error:"))
        res["outcome"] = "clean" if len(line) <= MAX_MESSAGE else "long"
        res["message"] = line[:300].decode("utf-8", "replace")
    else:
        res["outcome"] = "crash"
        res["stderr"] = err[-300:].decode("utf-8", "replace")
    return res


def make_case(target: Target, rng: random.Random, seed: Path, work: Path) -> tuple[str, Path]:
    case_dir = work / f"case-{os.getpid()}"
    shutil.rmtree(case_dir, ignore_errors=True)
    case_dir.mkdir(parents=True)
    if target.folder:
        dest = case_dir / "shrec"
        shutil.copytree(seed, dest)
        return shrec_mutate(rng, dest), dest
    data = seed.read_bytes()
    assert target.mutate is not None
    what, b = target.mutate(rng, data, seed)
    dest = case_dir / (seed.stem + target.suffix)
    if target.name == "history" and rng.random() < 0.2:  # a broken label file beside it
        _, lab = text_mutate(rng, b"Stop\nClockwise\nCounter Clockwise\nMove\n")
        (case_dir / "point_history_classifier_label.csv").write_bytes(lab)
        what += "+labels"
    dest.write_bytes(b)
    return what, dest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="cases per target")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--targets", default="all")
    ap.add_argument("--work", type=Path, default=Path("/tmp/handsyn_fuzz"))
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds per case")
    ap.add_argument("--mem-gb", type=float, default=2.0, help="address space a case may add to what it inherits, GiB")
    ap.add_argument("--json", type=Path, help="write the non-clean cases here")
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args.work.mkdir(parents=True, exist_ok=True)
    import warnings
    warnings.filterwarnings("ignore")
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    import importlib
    importlib.import_module("handsyn.cli.main").build_parser()  # import every command module before forking
    import handsyn.datasets.public, handsyn.runtime.command_loop, handsyn.gestures.dynamic.dynamic_model  # noqa: E401,F401
    import handsyn.gestures.dynamic.startstop, handsyn.synergies.library, pyarrow.parquet  # noqa: E401,F401
    corpus = build_corpus(args.work)
    chosen = targets(corpus, args.work) + plugin_targets(args.work)
    if args.targets != "all":
        want = set(args.targets.split(","))
        chosen = [t for t in chosen if t.name in want]
    bad_cases: list[dict[str, Any]] = []
    print(f"{'target':<16} {'cases':>6} {'ok':>6} {'clean':>6} {'long':>5} {'exc':>5} {'hang':>5} {'crash':>5}"
          f" {'s/case':>7}  top failures")
    total = Counter()
    for t in chosen:
        rng = random.Random(f"{args.seed}:{t.name}")
        counts: Counter[str] = Counter()
        kinds: Counter[str] = Counter()
        t0 = time.monotonic()
        for i in range(args.cases):
            seed = Path(rng.choice(t.seeds))
            try:
                what, case = make_case(t, rng, seed, args.work)
            except Exception:  # noqa: BLE001 - a mutation that cannot be built is skipped
                counts["skipped"] += 1
                continue
            res = run_child(t, case, seed, args.work, args.mem_gb, args.timeout)
            if (i + 1) % 100 == 0:
                print(f"  {t.name}: {i + 1} cases, {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
            counts[res["outcome"]] += 1
            if res["outcome"] not in ("ok", "clean"):
                key = res["outcome"] + (f":{res['exception']}@{res['where']}" if "exception" in res else "")
                kinds[key] += 1
                bad_cases.append({"target": t.name, "case": i, "mutation": what, "seed": seed.name, **res})
        dt = (time.monotonic() - t0) / max(1, args.cases)
        top = "; ".join(f"{k} x{v}" for k, v in kinds.most_common(4))
        print(f"{t.name:<16} {args.cases:>6} {counts['ok']:>6} {counts['clean']:>6} {counts['long']:>5} "
              f"{counts['exception']:>5} {counts['hang']:>5} {counts['crash']:>5} {dt:>7.3f}  {top}", flush=True)
        total.update(counts)
    bad = sum(v for k, v in total.items() if k not in ("ok", "clean", "skipped"))
    print(f"{'total':<16} {sum(total.values()):>6} {total['ok']:>6} {total['clean']:>6} {total['long']:>5} "
          f"{total['exception']:>5} {total['hang']:>5} {total['crash']:>5}   not clean: {bad}")
    if args.json:
        args.json.write_text(json.dumps(bad_cases, indent=1, default=str))
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
