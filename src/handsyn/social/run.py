"""``handsyn social run``: start the perception and behaviour processes on one machine and wait for both.

Before anything starts, the inputs are checked: the skeleton file, exactly one of a body gesture model and a
labels file, the reaction table; with a model, its classes against the table (which of them get a reaction,
directly or through the table's ``aliases``; a model none of whose classes the table answers is an error).

The skeleton (and a labels file) are read once here too, so a malformed one fails at once, before any process
starts. Behaviour starts first and binds a free port on 127.0.0.1 (written to a file); perception connects to it;
the bus's token, fresh per run, reaches both through the environment. A perception process that fails stops
behaviour at once. Ctrl-C or SIGTERM is passed to both, which stop cleanly (arms to the safe posture, outputs
complete). The exit code is the first non-zero code of the two (perception's when it failed; 3: a peer went
silent).
"""
from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from handsyn.errors import HandsynError, InputError, finite_float
from handsyn.body.model_file import load_body_model
from handsyn.body.rejection import REJECT_LABEL
from handsyn.body.sequences import hands_required_message
from handsyn.social.bus import EXIT_PEER_LOST, TOKEN_ENV, read_labels
from handsyn.social.reactions import load_reactions
from handsyn.body.recording import read_recording, skeleton_in_robot_frame

__all__ = ["run_social", "check_model_against_table"]


def check_model_against_table(model: str, reactions: str | None,
                              has_hands: bool = False) -> tuple[dict[str, str], list[str]]:
    """The model's classes the table answers ({class: table gesture}) and those it does not; raises when none, or
    when the model reads hands and the recording (``has_hands``: a skeleton-npz with hand landmarks) has none."""
    recogniser, _ = load_body_model(model)
    if recogniser.needs_hands_ and not has_hands:   # a Kinect skeleton has no hand landmarks: refuse at once
        raise InputError(f"{model}: " + hands_required_message(
            "a replayed skeleton recording", "record it with `handsyn pose --with-hands` (a skeleton-npz with "
            "hands), or run it on a camera or video with `handsyn body-live`"))
    table = load_reactions(reactions)
    # the class of --reject-data is a refusal, never a reaction
    answered, silent = table.coverage([c for c in recogniser.classes_ if c != REJECT_LABEL])
    if not answered:
        raise InputError(f"{table.source}: answers none of the classes of body model {model} "
                         f"({', '.join(silent)}); map them to the table's gestures in its 'aliases' section")
    return answered, silent


def run_social(skeleton: str, labels: str | None, out_dir: str, reactions: str | None = None, speed: float = 1.0,
               render: bool = True, distance: float = 1.0, timeout: float = 600.0, model: str | None = None,
               window: int = 20, hop: int = 5, min_score: float = 0.0, hold: int = 1,
               reject_threshold: float | None = None) -> int:
    """Run perception (``model`` or ``labels``: exactly one) and behaviour; returns the exit code.

    The skeleton (and a labels file) are read here first, so a bad one fails at once with its own error; should
    perception still fail, behaviour is stopped at once and perception's code returned. The bus gets a fresh
    token, passed to both processes in the environment (:data:`~handsyn.social.bus.TOKEN_ENV`).
    """
    if (labels is None) == (model is None):
        raise InputError("give exactly one of --model (a body gesture model) and --labels (a CSV frame,gesture)")
    if not Path(skeleton).is_file():
        raise InputError(f"skeleton file {skeleton} does not exist")
    if hold < 1:
        raise InputError(f"--hold must be at least 1, got {hold}")
    if not (finite_float(speed) and 0 < speed <= 1000):
        raise InputError(f"--speed must be a number in (0, 1000] (1 = real time), got {speed}")
    if not (finite_float(distance) and 0.2 <= distance <= 5.0):
        raise InputError(f"--distance must be the person's distance in front of the robot, 0.2-5 m, got {distance}")
    if labels is not None and not Path(labels).is_file():
        raise InputError(f"labels file {labels} does not exist")
    if reactions is not None and not Path(reactions).is_file():
        raise InputError(f"reaction table {reactions} does not exist")
    rec = read_recording(skeleton)          # what perception reads first: its errors, here, at once
    skeleton_in_robot_frame(rec.in_kinect_order(), distance)
    gestures = ["--labels", str(labels)]
    if labels is not None:
        read_labels(labels, rec.frame_ids)
        load_reactions(reactions)
    if model is not None:
        answered, silent = check_model_against_table(model, reactions, has_hands=rec.hands is not None)
        print("handsyn social run: reactions to " + ", ".join(f"{k} ({v})" for k, v in answered.items())
              + (f"; no reaction to {', '.join(silent)}" if silent else ""), file=sys.stderr, flush=True)
        gestures = ["--model", model, "--window", str(window), "--hop", str(hop), "--min-score", str(min_score),
                    "--hold", str(hold)]
        if reject_threshold is not None:
            gestures += ["--reject-threshold", repr(float(reject_threshold))]
    py = [sys.executable, "-m", "handsyn", "social"]
    env = {**os.environ, TOKEN_ENV: secrets.token_urlsafe(24)}   # this run's bus token, never on a command line
    with tempfile.TemporaryDirectory(prefix="handsyn-social-") as tmp:
        port_file = Path(tmp) / "port"
        behave = py + ["behave", "-o", out_dir, "--port-file", str(port_file)]
        if reactions:
            behave += ["--reactions", reactions]
        if not render:
            behave.append("--no-render")
        procs = [subprocess.Popen(behave, env=env)]
        try:
            t0 = time.monotonic()
            while not port_file.exists():
                if procs[0].poll() is not None:
                    return procs[0].returncode or 2
                if time.monotonic() - t0 > 30:
                    raise HandsynError("the behaviour process did not start within 30 s")
                time.sleep(0.05)
            port = int(port_file.read_text().strip())
            procs.append(subprocess.Popen(py + ["perceive", "--skeleton", skeleton, *gestures,
                                                "--connect", f"tcp://127.0.0.1:{port}", "--speed", str(speed),
                                                "--distance", str(distance)], env=env))
            return _wait(procs, timeout)
        except (KeyboardInterrupt, subprocess.TimeoutExpired):
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            codes = [p.wait(timeout=60) for p in procs]
            print("handsyn social run: stopped; both processes shut down", file=sys.stderr)
            return next((c for c in codes if c), 0)


def _wait(procs: list[subprocess.Popen], timeout: float) -> int:
    """Wait for behaviour and perception; a perception failing (other than a lost peer) stops behaviour at once.

    Returns the first non-zero exit code (perception's when it failed), else 0.
    """
    behave, perceive = procs
    deadline = time.monotonic() + timeout
    while behave.poll() is None:
        code = perceive.poll()
        if code not in (None, 0, EXIT_PEER_LOST):   # it has said why on stderr; behaviour would wait for it
            behave.send_signal(signal.SIGTERM)
            behave.wait(timeout=60)
            return code
        if time.monotonic() > deadline:
            raise subprocess.TimeoutExpired(behave.args, timeout)
        time.sleep(0.05)
    codes = [behave.returncode, perceive.wait(timeout=max(1.0, deadline - time.monotonic()))]
    return next((c for c in codes if c), 0)
