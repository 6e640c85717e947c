"""Fuzz targets of the social robot (issue 18): its bus, reaction tables, labels, UTKinect files and ``say``.

* ``social-bus``: one mutated ZeroMQ frame (seeds: the hello, frame, gesture and end messages perception sends)
  pushed by a fake perception peer over a real socket on 127.0.0.1 into a real behaviour-side
  :class:`~handsyn.social.bus.BusEndpoint` with a token; accepted messages go through
  :class:`~handsyn.social.bus.BehaviourSession` (the behaviour engine), which then settles and writes its outputs.
  Clean: the frame was dropped and counted (or cut by ZeroMQ's size limit); either way the endpoint must accept a
  valid frame afterwards, else the case fails;
* ``reactions``: a mutated reaction table (one with its own arm motions among the seeds) through
  :func:`~handsyn.social.reactions.load_reactions`, and every motion it names through
  :func:`~handsyn.social.motions.motion_targets`;
* ``social-labels``: a mutated labels CSV ``frame,gesture`` through :func:`~handsyn.social.bus.read_labels`;
* ``utkinect``: a mutated UTKinect ``joints_sSS_eEE.txt`` through :func:`~handsyn.body.recording.read_recording`
  and the placement in front of the robot (what ``social perceive`` does first);
* ``utkinect-labels``: a mutated ``actionLabel.txt`` beside real joints files through
  :func:`~handsyn.body.skeletons.read_utkinect` and :func:`~handsyn.body.skeletons.read_utkinect_idle`;
* ``say``: ``handsyn say`` with a mutated text, ``--fps``, ``--wpm`` and ``--voice`` (the case file holds them one
  a line, decoded as the OS decodes ``argv``).
"""
from __future__ import annotations

import json
import os
import random
import shutil
import time
from pathlib import Path
from typing import Any

TOKEN = "fuzz-bus-token"
_ENGINE: Any = None          # the behaviour engine, built once in the harness process (each case gets a copy)
_FRAME_IDS: Any = None       # UTKinect s01_e01's frame ids (labels are read against them)
_UTK = ("s01_e01", "s01_e02")


# --------------------------------------------------------------------------------------------------- social-bus
def _bus_seeds(work: Path, harness: Any) -> list[str]:
    import numpy as np
    out = work / "bus"
    out.mkdir(exist_ok=True)
    joints: Any = None
    src = harness.SHARED / "kinect_skeletons" / "UTKinect" / "joints" / "joints_s01_e01.txt"
    if src.is_file():
        from handsyn.body.recording import read_recording, skeleton_in_robot_frame
        rec = read_recording(src)
        joints = np.round(skeleton_in_robot_frame(rec.in_kinect_order())[40], 4).tolist()
    else:
        joints = (np.zeros((20, 3)) + [1.0, 0.0, 1.0]).round(4).tolist()
    hand = joints[11]
    msgs = {
        "hello": {"type": "hello", "reply_port": 45678},
        "frame": {"type": "frame", "t": 1.2, "frame": 68, "hand": hand, "joints": joints},
        "lost": {"type": "frame", "t": 2.5, "frame": 107, "hand": None, "joints": None},
        "gesture": {"type": "gesture", "t": 1.2, "label": "shake_hand", "score": 0.93, "source": "labels",
                    "hand": hand},
        "alias": {"type": "gesture", "t": 3.0, "label": "wave_hands", "score": 1.0, "source": "model",
                  "hand": None},
        "end": {"type": "end", "t": 4.0, "perception": {"frames": 120, "bad_frames": 0, "decisions": 22}},
        "stop": {"type": "end", "t": 0.5, "reason": "perception stopped"},
    }
    paths = []
    for name, m in msgs.items():
        p = out / f"{name}.json"
        p.write_text(json.dumps({**m, "token": TOKEN}))
        paths.append(str(p))
    return paths


_BUS_VALUES = (None, "x", [], {}, True, -1, 0, 1e12, 1e308, -1e308, 3601.0, 61.0, 65536, 2 ** 64, "Infinity",
               [1, 2], [1e300, 0, 0], ["x", 0, 0], [[0, 0, 0]] * 21, "A" * 300, "\u202e", "\x00", 0.5)


def _bus_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    r = rng.random()
    if r < 0.35:
        return harness.text_mutate(rng, data)
    msg = json.loads(data)
    if r < 0.55:
        return "tree", json.dumps(harness.tree_mutate(rng, msg), allow_nan=True).encode()
    if r < 0.85:
        key = rng.choice(sorted(set(msg) | {"t", "label", "hand", "joints", "score", "reply_port", "perception",
                                            "type", "token"}))
        if rng.random() < 0.25:
            msg.pop(key, None)
            return f"drop-{key}", json.dumps(msg).encode()
        v = rng.choice(_BUS_VALUES + (float("inf"), float("nan"), -float("inf")))
        msg[key] = v
        return f"set-{key}", json.dumps(msg, allow_nan=True).encode()
    if r < 0.9:
        return "no-token", json.dumps({k: v for k, v in msg.items() if k != "token"}).encode()
    if r < 0.95:
        return "literal", rng.choice((b"[]", b"null", b"1", b'"x"', b"", b"\xff" * 10, b"[" * 50_000,
                                      b'{"type": "frame", "t": Infinity, "token": "%s"}' % TOKEN.encode(),
                                      b'{"type": "frame", "t": 1e12, "token": "%s"}' % TOKEN.encode()))
    return "big", data + b" " * rng.choice((70_000, 2_000_000))


def _bus_call(case: Path) -> Any:
    import zmq

    from handsyn.errors import InputError
    from handsyn.social.bus import BehaviourSession, BusEndpoint, _write_outputs

    raw = case.read_bytes()
    bus = BusEndpoint(TOKEN)
    session = BehaviourSession(_ENGINE)
    ctx = zmq.Context()
    peer = ctx.socket(zmq.PUSH)   # the fake perception process
    peer.setsockopt(zmq.LINGER, 0)
    try:
        peer.connect(f"tcp://127.0.0.1:{bus.port}")

        def pump(until: Any, seconds: float) -> bool:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                msg = bus.receive(50)
                if msg is not None:
                    session.handle(msg)
                if until():
                    return True
            return False

        peer.send(raw)
        arrived = pump(lambda: bus.accepted + bus.dropped_total > 0, 3.0 if len(raw) <= 2 ** 20 else 0.5)
        accepted = bus.accepted
        probe = {"type": "frame", "t": bus.clock.t, "hand": None, "joints": None, "token": TOKEN}
        peer.send(json.dumps(probe).encode())
        if not pump(lambda: bus.accepted > accepted, 5.0):
            raise RuntimeError("the behaviour endpoint accepted no valid frame after the mutated one")
        _ENGINE.settle()
        _write_outputs(_ENGINE, case.parent, session.skeleton_track, False, "completed", session.perception,
                       bus.summary())
        if not arrived:
            if len(raw) > 16 * 64 * 1024:
                raise InputError(f"a frame of {len(raw):,} bytes: cut off by ZeroMQ's size limit")
            raise RuntimeError("the mutated frame neither arrived nor was counted")
        if bus.dropped_total:
            raise InputError(f"dropped and counted: {dict(bus.dropped)}")
        return bus.summary()
    finally:
        peer.close()
        bus.close()
        ctx.term()


# ----------------------------------------------------------------------------------------------- other targets
def _reactions_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    r = rng.random()
    if r < 0.05:
        n = rng.choice((500, 2000, 100_000))
        return f"aliases-{n}", data + b"".join(b"  label_%d: praise\n" % i for i in range(n))
    if r < 0.1:
        return "key-types", data.replace(b"praise:", rng.choice((b"1:", b"yes:", b"null:", b"[a]:", b"? [a, b]\n :")),
                                         1)
    return harness.yaml_mutate(rng, data)


def _reactions_call(case: Path) -> Any:
    import numpy as np

    from handsyn.social.motions import motion_targets
    from handsyn.social.reactions import load_reactions
    t = load_reactions(case)
    rest = np.array([[0.3, 0.3, 0.9], [0.3, -0.3, 0.9]])
    for m in t.motions.values():   # every motion the table names must give finite targets ending at rest
        tg = motion_targets(m, rest, rest, 0.02)
        assert np.all(np.isfinite(tg)) and np.allclose(tg[-1], rest), m.name
    return t.coverage(["wave_hands", "praise", "walk", "x" * 300])


def _labels_call(case: Path) -> Any:
    from handsyn.social.bus import read_labels
    return read_labels(case, _FRAME_IDS)


def _labels_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    if rng.random() < 0.1:
        return "long-label", data + b"2200," + b"w" * rng.choice((150, 100_000, 200_000)) + b"\n"
    return harness.text_mutate(rng, data)


def _utk_call(case: Path) -> Any:
    from handsyn.body.recording import read_recording, skeleton_in_robot_frame
    rec = read_recording(case)
    return skeleton_in_robot_frame(rec.in_kinect_order()).shape


def _utk_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    if rng.random() < 0.3:   # a frame id (the first number of a line)
        lines = data.split(b"\n")
        i = rng.randrange(len(lines) - 1)
        parts = lines[i].split(b" ", 1)
        parts[0] = rng.choice((b"1e9", b"1e20", b"-1", b"nan", b"12.5", b"0", b"99999", b"1" * 400, b"x",
                               b"1000001"))
        lines[i] = b" ".join(parts)
        return "frame-id", b"\n".join(lines)
    return harness.text_mutate(rng, data)


def _utk_labels_call(case: Path) -> Any:
    from handsyn.body.skeletons import read_utkinect, read_utkinect_idle
    folder = case.parent
    if case.name != "actionLabel.txt":
        case.rename(folder / "actionLabel.txt")
    for name in _UTK:   # the real joints files beside it
        link = folder / f"joints_{name}.txt"
        if not link.exists():
            os.symlink(_UTK_DIR / f"joints_{name}.txt", link)
    s = read_utkinect(folder)
    try:
        read_utkinect_idle(folder)
    except Exception as exc:   # noqa: BLE001 - "no idle run" is a clean answer; anything else propagates
        from handsyn.errors import HandsynError
        if not isinstance(exc, HandsynError):
            raise
    return len(s)


def _utk_labels_mutate(rng: random.Random, data: bytes, path: Path, harness: Any) -> tuple[str, bytes]:
    r = rng.random()
    if r < 0.2:
        lines = data.split(b"\n")
        i = rng.randrange(1, len(lines) - 1)
        lines[i] = rng.choice((b"walk: 3250: 3448", b"carry: caf\xe9 1", b"walk: 1e400 5", b"walk: 400 300",
                               b"walk: NaN 3", b"walk 1 2", b"jump: 1 2", b"walk: -5 3", b"walk: 1e9 2e9"))
        return "segment-line", b"\n".join(lines)
    return harness.text_mutate(rng, data)


_UTK_DIR = Path()


def _say_argv(case: Path, seed: Path, out: Path) -> list[str]:
    parts = case.read_bytes().split(b"\n", 4)
    parts += [b""] * (5 - len(parts))
    fps, wpm, voice, figure, text = (os.fsdecode(p.replace(b"\0", b"")) for p in parts)
    argv = ["say", "-o", str(out), f"--voice={voice or 'en'}"]   # NAME=VALUE: a value may start with "-"
    try:
        float(fps)
        argv.append(f"--fps={fps}")
    except ValueError:
        pass
    try:
        int(wpm)
        argv.append(f"--wpm={wpm}")
    except ValueError:
        pass
    if figure.strip() != "figure":
        argv.append("--no-figure")
    return argv + ["--", text]


_SAY_SEEDS = (b"100\n160\nen\nno-figure\nNice to meet you.",
              b"25\n200\nen-us\nno-figure\nWhy do you stop me?",
              b"100\n160\nen\nfigure\nI am Nadine.",
              b"1000\n450\nfr\nno-figure\nBonjour, je suis Nadine.",
              b"nan\n80\nen\nno-figure\nIf you need time for taking notes, I can slow my presentation.")


def targets(harness: Any, work: Path) -> list:
    global _ENGINE, _FRAME_IDS, _UTK_DIR
    import numpy as np

    from handsyn.social.behaviour import BehaviourEngine
    from handsyn.social.reactions import load_reactions

    root = work / "social"
    if root.is_dir():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    _ENGINE = BehaviourEngine(load_reactions())
    shipped = Path(load_reactions().source)
    (root / "reactions").mkdir()
    react = [str(shutil.copy(shipped, root / "reactions" / "reactions.yaml"))]
    small = root / "reactions" / "small.yaml"
    small.write_text("gestures: [praise, stop]\nreactions:\n  praise: {utterance: Thanks., expression: happy}\n"
                     "  stop: {motion: none}\naliases:\n  clap_hands: praise\n  push: stop\n"
                     "idle: {amplitude_m: 0.01, period_s: 4}\n")
    react.append(str(small))
    own = root / "reactions" / "own_motions.yaml"   # a table with its own arm motions (handsyn.social.motions)
    own.write_text("gestures: [hello, bravo]\nreactions:\n  hello: {motion: salute}\n  bravo: {motion: wave}\n"
                   "motions:\n  salute:\n    - {hands: [rest, [0.25, -0.2, 1.35]], seconds: 1.0}\n"
                   "    - {hands: [rest, [0.25, -0.2, 1.35]], seconds: 0.6, oscillate: {hand: right, axis: z, "
                   "amplitude_m: 0.03, hz: 1.5}}\n    - {hands: rest, seconds: 1.2}\n")
    react.append(str(own))
    (root / "labels").mkdir()
    labels = [str(shutil.copy(harness.FIX / "social" / "labels_s01_e01.csv", root / "labels" / "labels.csv"))]
    say_dir = root / "say"
    say_dir.mkdir()
    say_seeds = []
    for i, b in enumerate(_SAY_SEEDS):
        p = say_dir / f"say{i}.txt"
        p.write_bytes(b)
        say_seeds.append(str(p))
    say_out = work / f"say-out-{os.getpid()}"
    out = [
        harness.Target("social-bus", _bus_seeds(root, harness), lambda p, s: [],
                       lambda rng, data, path: _bus_mutate(rng, data, path, harness), ".json", call=_bus_call),
        harness.Target("reactions", react, lambda p, s: [],
                       lambda rng, data, path: _reactions_mutate(rng, data, path, harness), ".yaml",
                       call=_reactions_call),
        harness.Target("say", say_seeds, lambda p, s: _say_argv(p, s, say_out),
                       lambda rng, data, path: harness.text_mutate(rng, data), ".txt"),
    ]
    utk = harness.SHARED / "kinect_skeletons" / "UTKinect" / "joints"
    if not utk.is_dir():   # labels are read against a real recording's frame ids; the rest needs the data too
        _FRAME_IDS = np.arange(0, 2400, 2)
        out.append(harness.Target("social-labels", labels, lambda p, s: [],
                                  lambda rng, data, path: _labels_mutate(rng, data, path, harness), ".csv",
                                  call=_labels_call))
        return out
    from handsyn.body.recording import read_recording
    _UTK_DIR = root / "utk"
    _UTK_DIR.mkdir()
    for name in _UTK:
        shutil.copy(utk / f"joints_{name}.txt", _UTK_DIR / f"joints_{name}.txt")
    _FRAME_IDS = read_recording(_UTK_DIR / "joints_s01_e01.txt").frame_ids
    # a short joints file (the first 150 distinct frames) keeps the utkinect cases fast
    short = root / "utk_short"
    short.mkdir()
    rows = (_UTK_DIR / "joints_s01_e01.txt").read_text().splitlines()[:150]
    (short / "joints_s01_e01.txt").write_text("\n".join(rows) + "\n")
    text = (utk / "actionLabel.txt").read_text().splitlines()
    keep, on = [], False
    for line in text:
        if ":" not in line.strip() and line.strip():
            on = line.strip() in _UTK
        if on:
            keep.append(line)
    lab = root / "utk_labels"
    lab.mkdir()
    (lab / "actionLabel.txt").write_text("\n".join(keep) + "\n")
    out += [
        harness.Target("social-labels", labels, lambda p, s: [],
                       lambda rng, data, path: _labels_mutate(rng, data, path, harness), ".csv", call=_labels_call),
        harness.Target("utkinect", [str(short / "joints_s01_e01.txt")], lambda p, s: [],
                       lambda rng, data, path: _utk_mutate(rng, data, path, harness), ".txt", call=_utk_call),
        harness.Target("utkinect-labels", [str(lab / "actionLabel.txt")], lambda p, s: [],
                       lambda rng, data, path: _utk_labels_mutate(rng, data, path, harness), ".txt",
                       call=_utk_labels_call),
    ]
    return out
