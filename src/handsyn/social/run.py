"""``handsyn social run``: start the perception and behaviour processes on one machine and wait for both.

Before anything starts, the inputs are checked: the skeleton file, exactly one of a body gesture model and a
labels file, the reaction table; with a model, its classes against the table (which of them get a reaction,
directly or through the table's ``aliases``; a model none of whose classes the table answers is an error).

Behaviour starts first and binds a free port on 127.0.0.1 (written to a file); perception connects to it. Ctrl-C
or SIGTERM is passed to both, which stop cleanly (arms to the safe posture, outputs complete). The exit code is
the first non-zero code of the two (3: a peer went silent).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from handsyn.errors import HandsynError, InputError
from handsyn.gestures.body.model import load_body_model
from handsyn.social.reactions import load_reactions

__all__ = ["run_social", "check_model_against_table"]


def check_model_against_table(model: str, reactions: str | None) -> tuple[dict[str, str], list[str]]:
    """The model's classes the table answers ({class: table gesture}) and those it does not; raises when none."""
    recogniser, _ = load_body_model(model)
    table = load_reactions(reactions)
    answered, silent = table.coverage(recogniser.classes_)
    if not answered:
        raise InputError(f"{table.source}: answers none of the classes of body model {model} "
                         f"({', '.join(silent)}); map them to the table's gestures in its 'aliases' section")
    return answered, silent


def run_social(skeleton: str, labels: str | None, out_dir: str, reactions: str | None = None, speed: float = 1.0,
               render: bool = True, distance: float = 1.0, timeout: float = 600.0, model: str | None = None,
               window: int = 20, hop: int = 5, min_score: float = 0.0, hold: int = 1) -> int:
    """Run perception (``model`` or ``labels``: exactly one) and behaviour; returns the exit code."""
    if (labels is None) == (model is None):
        raise InputError("give exactly one of --model (a body gesture model) and --labels (a CSV frame,gesture)")
    if not Path(skeleton).is_file():
        raise InputError(f"skeleton file {skeleton} does not exist")
    if hold < 1:
        raise InputError(f"--hold must be at least 1, got {hold}")
    if labels is not None and not Path(labels).is_file():
        raise InputError(f"labels file {labels} does not exist")
    if reactions is not None and not Path(reactions).is_file():
        raise InputError(f"reaction table {reactions} does not exist")
    gestures = ["--labels", str(labels)]
    if model is not None:
        answered, silent = check_model_against_table(model, reactions)
        print("handsyn social run: reactions to " + ", ".join(f"{k} ({v})" for k, v in answered.items())
              + (f"; no reaction to {', '.join(silent)}" if silent else ""), file=sys.stderr, flush=True)
        gestures = ["--model", model, "--window", str(window), "--hop", str(hop), "--min-score", str(min_score),
                    "--hold", str(hold)]
    py = [sys.executable, "-m", "handsyn", "social"]
    with tempfile.TemporaryDirectory(prefix="handsyn-social-") as tmp:
        port_file = Path(tmp) / "port"
        behave = py + ["behave", "-o", out_dir, "--port-file", str(port_file)]
        if reactions:
            behave += ["--reactions", reactions]
        if not render:
            behave.append("--no-render")
        procs = [subprocess.Popen(behave)]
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
                                                "--distance", str(distance)]))
            codes = [p.wait(timeout=timeout) for p in procs]
        except (KeyboardInterrupt, subprocess.TimeoutExpired):
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            codes = [p.wait(timeout=60) for p in procs]
            print("handsyn social run: stopped; both processes shut down", file=sys.stderr)
        return next((c for c in codes if c), 0)

