"""Every ``handsyn ... --help`` builds its parser without the stages behind it: no scikit-learn, SciPy, pandas,
numba, MediaPipe, OpenCV, MuJoCo (not even NumPy) is imported, and the choices and defaults the help shows
(:mod:`handsyn.cli.options`) are the stages' own values. Behaviour, not timing: each command module's helps run
in a fresh interpreter that then reads ``sys.modules``; the seconds are in ``benchmarks/bench_startup.py help``."""
from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

from handsyn.cli import options
from handsyn.cli.main import COMMANDS, build_parser, command_module

HEAVY = ("numpy", "sklearn", "scipy", "pandas", "pyarrow", "numba", "mediapipe", "cv2", "mujoco", "matplotlib",
         "hmmlearn", "zmq", "yaml", "asyncio")

PROBE = """
import contextlib, io, json, sys
from handsyn.cli.main import main
codes = []
for argv in json.loads(sys.argv[1]):
    with contextlib.redirect_stdout(io.StringIO()) as out:
        try:
            codes.append(main([*argv, "--help"]))
        except SystemExit as exc:
            codes.append(exc.code)
    codes[-1] = [codes[-1], "usage: handsyn" in out.getvalue()]
print(json.dumps({"codes": codes, "heavy": sorted(m for m in HEAVY if m in sys.modules)}))
"""


def _commands() -> list[list[str]]:
    """Every command path the full parser knows (``[]`` is ``handsyn`` itself, then ``run``, ``emg live``, ...)."""
    def walk(p: argparse.ArgumentParser, words: list[str]) -> list[list[str]]:
        out = [words]
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    out += walk(sp, [*words, name])
        return out
    return walk(build_parser(), [])


def _by_module() -> dict[str, list[list[str]]]:
    groups: dict[str, list[list[str]]] = {}
    for words in _commands():
        groups.setdefault(command_module(words) or "main", []).append(words)
    return groups


def test_every_command_module_has_its_helps_probed():
    groups = _by_module()
    assert set(groups) == {"main", *COMMANDS}
    assert [] in groups["main"] and ["train"] in groups["main"]
    assert ["emg", "live"] in groups["emg"] and ["train", "body"] in groups["body"]


@pytest.mark.parametrize("module", ["main", *COMMANDS])
def test_help_imports_no_heavy_library(module):
    argvs = _by_module()[module]
    src = PROBE.replace("HEAVY", repr(HEAVY))
    out = subprocess.run([sys.executable, "-c", src, json.dumps(argvs)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["codes"] == [[0, True]] * len(argvs), list(zip(argvs, got["codes"]))   # each printed its help
    assert got["heavy"] == [], f"the --help of {[' '.join(a) for a in argvs]} imported {got['heavy']}"


@pytest.mark.parametrize("name", sorted(options.SOURCES))
def test_each_option_value_is_its_stages_own(name):
    module, attr, as_tuple = options.SOURCES[name]
    value = getattr(importlib.import_module(module), attr)
    assert getattr(options, name) == (tuple(value) if as_tuple else value)


def test_every_copied_value_names_its_source():
    copies = {n for n in options.__all__ if n.isupper() and n != "SOURCES"}
    assert copies == set(options.SOURCES)


def test_default_workers_is_the_capture_stages():
    from handsyn.capture.batch import default_workers

    assert options.default_workers() == default_workers()
