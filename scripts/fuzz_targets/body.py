"""Fuzz targets for the body-gesture commands (Kinect skeletons, issue 18):

* ``skeleton-npz``: skeleton-npz files (the MSRAction3D slice ``tests/fixtures/skeletons/msr3d_small.npz``, the
  MediaPipe Pose + Hands clips ``gesture_hands.npz`` with their ``handsNNN`` arrays and a fused model, and one
  written here from the UTKinect recordings of ``../shared/data`` when they are there) with their arrays damaged
  (shapes, dtypes, NaN / 1e308, a 2-D ``label``, float subjects, unknown or missing keys, pickled objects, a member
  header declaring a huge array, .npy versions) or their ZIP container damaged (encrypted, other compressions,
  renamed members, a bomb), through ``predict-seq MODEL FILE --format skeleton-npz`` and ``train body`` (some as
  its ``--reject-data``);
* ``body-model``: body models trained here (one with ``--reject-data``: the class ``unknown``), mutated like every
  model file, through ``predict-seq``;
* ``social-npz``: the Pose + Hands clips damaged as above, through what ``social run --skeleton FILE.npz --model
  FUSED`` reads: the recording and its hands, the person placed before the robot, every frame through perception's
  recogniser (a call target; the processes themselves are fuzzed by ``social-bus``);
* ``msr3d``: MSRAction3D ``aAA_sSS_eEE_skeleton3D.txt`` files of ``../shared/data`` (skipped when missing) damaged
  as text, through ``predict-seq MODEL FILE --format msr3d``.
"""
from __future__ import annotations

import io
import os
import random
import shutil
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

MSR_FILES = ("a01_s01_e01_skeleton3D.txt", "a10_s03_e02_skeleton3D.txt", "a13_s07_e01_skeleton3D.txt")


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=True)
    return buf.getvalue()


def _huge_header(shape: tuple[int, ...], dtype: str = "<f8") -> bytes:
    """A .npy member whose header declares ``shape`` but holds a few bytes only."""
    header = repr({"descr": dtype, "fortran_order": False, "shape": shape}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + b"\0" * 64


def npz_mutate(harness: Any, rng: random.Random, data: bytes, path: Path) -> tuple[str, bytes]:
    """Damage to one array of a skeleton-npz file or to its ZIP container; else the generic byte mutations."""
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    seqs = sorted(k for k in arrays if k.startswith("seq"))
    n = len(seqs)
    r = rng.random()
    if r < 0.35:
        k = rng.choice(sorted(arrays))
        members[k + ".npy"] = _npy(harness._array_mutate(rng, arrays[k]))
        return f"array:{k if not k.startswith('seq') else 'seq'}", harness._write_zip(members)
    if r < 0.55:
        sub = rng.randrange(14)
        what, a = {
            0: ("label-2d", lambda: np.asarray(arrays.get("label", np.array(["a"] * n))).reshape(n, 1)),
            1: ("label-long", lambda: np.array(["x" * 1_000_000] + ["a"] * (n - 1))),
            2: ("label-count", lambda: np.array(["a"] * (n + 1))),
            3: ("label-float", lambda: np.linspace(0, 1, n)),
            4: ("subject-float", lambda: np.linspace(0.5, 3.5, n)),
            5: ("subject-2d", lambda: np.ones((n, 2), dtype=np.int64)),
            6: ("joints-int", lambda: np.arange(20)),
            7: ("joints-bad-names", lambda: np.array(["Head!"] + [f"j{i}" for i in range(19)])),
            8: ("joints-duplicate", lambda: np.array(["head"] * 20)),
            9: ("joints-empty", lambda: np.array([], dtype=str)),
            10: ("seq-huge-value", lambda: np.full_like(arrays[seqs[0]], 1e308)),
            11: ("seq-one-frame", lambda: arrays[seqs[0]][:1]),
            12: ("seq-joints", lambda: arrays[seqs[0]][:, :5]),
            13: ("seq-int", lambda: arrays[seqs[0]].astype(np.int64)),
        }[sub]
        key = {0: "label", 1: "label", 2: "label", 3: "label", 4: "subject", 5: "subject"}.get(
            sub, "joints" if sub < 10 else rng.choice(seqs))
        members[key + ".npy"] = _npy(a())
        return what, harness._write_zip(members)
    if r < 0.62:
        sub = rng.randrange(5)
        if sub == 0:
            members.pop(rng.choice(sorted(members)))
            return "member-missing", harness._write_zip(members)
        if sub == 1:
            members[rng.choice(("extra.npy", "seq0001x.npy", "seq99999999999.npy", "label2.npy"))] = \
                members[seqs[0] + ".npy"]
            return "member-extra", harness._write_zip(members)
        if sub == 2:
            members[rng.choice(seqs) + ".npy"] = _npy(np.array([{"a": 1}], dtype=object))
            return "member-object", harness._write_zip(members)
        if sub == 3:
            members[rng.choice(seqs + ["label"]) + ".npy"] = b"\x93NUMPY\x03\x00" + b"\0" * 60
            return "npy-version", harness._write_zip(members)
        members[rng.choice(seqs) + ".npy"] = b"not an npy file at all"
        return "npy-garbage", harness._write_zip(members)
    if r < 0.68:
        shape = rng.choice(((10 ** 7, 20, 3), (2 ** 40, 20, 3), (10 ** 30, 20, 3), (-5, 20, 3), (8000, 20, 3)))
        members[rng.choice(seqs) + ".npy"] = _huge_header(shape)
        return "npy-huge-header", harness._write_zip(members)
    if r < 0.72:
        return "encrypted", harness._set_flag(harness._write_zip(members), 0x1)
    if r < 0.76:
        method = rng.choice((zipfile.ZIP_BZIP2, zipfile.ZIP_LZMA))
        return f"compression-{method}", harness._write_zip(members, method)
    if r < 0.78:
        return "compression-99", harness._set_method(harness._write_zip(members, zipfile.ZIP_STORED), 99)
    if r < 0.81:
        name = rng.choice(sorted(members))
        members[rng.choice(("../evil.npy", "/abs.npy", "dir/seq000.npy", "x" * 300, name + ".bak"))] = \
            members.pop(name)
        return "renamed", harness._write_zip(members)
    if r < 0.83:
        members[rng.choice(seqs) + ".npy"] = harness._bomb_member()
        return "zip-bomb", harness._write_zip(members)
    if r < 0.85:
        big = {f"seq{i:03d}.npy": members[seqs[0] + ".npy"] for i in range(rng.choice((500, 3000)))}
        big["joints.npy"] = members["joints.npy"]
        return "many-sequences", harness._write_zip(big)
    if r < 0.90:
        b = bytearray(data)
        for _ in range(rng.choice((1, 4, 32))):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
        return "byte-flip", bytes(b)
    return "truncate", data[:rng.randrange(len(data) + 1)]


def _utk_seed(shared: Path, dest: Path) -> bool:
    """A skeleton-npz of a few labelled UTKinect recordings of ``shared``; False when they are missing or unread."""
    utk = shared / "kinect_skeletons" / "UTKinect"
    if not utk.is_dir():
        return False
    from handsyn.body.skeletons import SkeletonSet, read_utkinect, write_skeleton_npz
    from handsyn.errors import HandsynError

    try:
        data = read_utkinect(utk)
    except HandsynError:
        return False
    keep = np.flatnonzero(np.isin(data.subjects, (1, 2)))[:20]
    sub = data.subset(keep)
    write_skeleton_npz(dest, SkeletonSet([s[::2] for s in sub.sequences], sub.joints, sub.labels, sub.subjects,
                                         sub.ids, sub.source))
    return True


def targets(harness: Any, work: Path) -> list:
    import handsyn.cli.body  # noqa: F401 - imported before the harness forks its cases
    import handsyn.body.model_file  # noqa: F401
    from handsyn.cli.main import main

    fixture = harness.FIX / "skeletons" / "msr3d_small.npz"
    if not fixture.is_file():
        return []
    seeds = work / "seeds-body"
    model, npz = seeds / "body_msr.hsm", seeds / "msr3d_small.npz"
    utk_npz, utk_model = seeds / "utk_small.npz", seeds / "body_utk.hsm"
    # a skeleton-npz with hands (MediaPipe Pose + Hands clips) and a fused hand + body model of it
    hands_npz, hands_model = seeds / "gesture_hands.npz", seeds / "body_hands.hsm"
    rej_npz, taught_npz, rej_model = seeds / "msr_reject.npz", seeds / "msr_taught.npz", seeds / "body_msr_reject.hsm"
    msr_dir = harness.SHARED / "kinect_skeletons" / "MSRAction3D" / "real_world_coordinates"
    if not (seeds / "DONE").is_file():
        shutil.rmtree(seeds, ignore_errors=True)
        seeds.mkdir(parents=True)
        shutil.copy(fixture, npz)
        shutil.copy(harness.FIX / "skeletons" / "gesture_hands.npz", hands_npz)
        assert main(["train", "body", "--data", str(hands_npz), "--format", "skeleton-npz", "--with-hands",
                     "--reject-threshold", "off", "-o", str(hands_model)]) == 0
        assert main(["train", "body", "--data", str(npz), "--format", "skeleton-npz", "--method", "temporal-lda",
                     "-o", str(model)]) == 0
        # a model with the user's non-gestures as the class 'unknown' (--reject-data: two actions of the slice)
        from handsyn.body.skeletons import read_skeleton_npz, write_skeleton_npz
        full = read_skeleton_npz(npz)
        odd = np.isin(full.labels, np.unique(full.labels)[:2])
        write_skeleton_npz(rej_npz, full.subset(odd))
        write_skeleton_npz(taught_npz, full.subset(~odd))
        assert main(["train", "body", "--data", str(taught_npz), "--format", "skeleton-npz", "--method",
                     "temporal-lda", "--reject-data", str(rej_npz), "-o", str(rej_model)]) == 0
        if _utk_seed(harness.SHARED, utk_npz):
            assert main(["train", "body", "--data", str(utk_npz), "--format", "skeleton-npz", "--method",
                         "temporal-lda", "-o", str(utk_model)]) == 0
        for name in MSR_FILES:
            if (msr_dir / name).is_file():
                shutil.copy(msr_dir / name, seeds / name)
        (seeds / "DONE").write_text("")
    out = str(work / f"out-body-{os.getpid()}.csv")
    out_model = str(work / f"out-body-{os.getpid()}.hsm")

    def npz_argv(p: Path, seed: Path) -> list[str]:
        hands = seed.name == hands_npz.name   # read by the fused model (its training, seconds a case, is not fuzzed)
        if p.stat().st_size % 3 == 0 and not hands:       # a third of the cases train on the damaged file
            return ["train", "body", "--data", str(p), "--format", "skeleton-npz", "--method", "temporal-lda",
                    "-o", out_model]
        if p.stat().st_size % 3 == 1 and seed.name == npz.name:   # some give it as the non-gestures
            return ["train", "body", "--data", str(taught_npz), "--format", "skeleton-npz", "--method",
                    "temporal-lda", "--reject-data", str(p), "-o", out_model]
        m = hands_model if hands else utk_model if seed.name == utk_npz.name else model
        return ["predict-seq", str(m), str(p), "--format", "skeleton-npz", "-o", out]

    npz_seeds = [str(npz), str(hands_npz)] + ([str(utk_npz)] if utk_npz.is_file() else [])
    msr_seeds = [str(seeds / n) for n in MSR_FILES if (seeds / n).is_file()]
    text_gen = lambda rng, data, path: harness.text_mutate(rng, data)  # noqa: E731
    out_targets = [
        harness.Target("skeleton-npz", npz_seeds, npz_argv,
                       lambda rng, data, path: npz_mutate(harness, rng, data, path), ".npz"),
        harness.Target("body-model", [str(model), str(hands_model), str(rej_model)],
                       lambda p, s: ["predict-seq", str(p), str(hands_npz if Path(s).name == hands_model.name else npz),
                                     "--format", "skeleton-npz", "-o", out],
                       harness.model_mutate, ".hsm"),
    ]
    def social_call(case: Path) -> Any:
        """What `social run --skeleton FILE.npz --model fused.hsm` reads before and while it replays: the recording
        (and its hands), the person placed before the robot, every frame through the perception's recogniser."""
        from handsyn.body.recording import read_recording, skeleton_in_robot_frame
        from handsyn.social.bus import _Recogniser
        rec = read_recording(case)
        skeleton_in_robot_frame(rec.in_kinect_order())
        r = _Recogniser(rec.frame_ids, rec.joint_names, case.name, None, str(hands_model), 5, 5, 0.0,
                        with_hands=rec.hands is not None)
        for i, t in enumerate(rec.times):
            r.push(i, rec.joints[i], float(t), None if rec.hands is None else rec.hands[i])
        return r.counters()

    out_targets.append(harness.Target("social-npz", [str(hands_npz)], lambda p, s: [],
                                      lambda rng, data, path: npz_mutate(harness, rng, data, path), ".npz",
                                      call=social_call))
    if msr_seeds:
        out_targets.append(harness.Target(
            "msr3d", msr_seeds, lambda p, s: ["predict-seq", str(model), str(p), "--format", "msr3d", "-o", out],
            text_gen, ".txt"))
    return out_targets
