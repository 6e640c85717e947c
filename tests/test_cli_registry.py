"""The CLI's command registry: ``handsyn COMMAND`` imports COMMAND's module only, ``handsyn --help`` none, and
the registry matches what each module registers (names, order and help), so the help is the same either way."""
from __future__ import annotations

import argparse
import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from handsyn.cli.main import COMMANDS, build_parser, command_module

CLI = Path(__file__).resolve().parents[1] / "src" / "handsyn" / "cli"


def _registered(module: str) -> list[tuple[str, str]]:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    groups = {"train": sub.add_parser("train").add_subparsers()}
    importlib.import_module(f"handsyn.cli.{module}").register(sub, groups)
    return ([(f"train {a.dest}", a.help) for a in groups["train"]._choices_actions]
            + [(a.dest, a.help) for a in sub._choices_actions if a.dest != "train"])


@pytest.mark.parametrize("module", list(COMMANDS))
def test_the_registry_lists_what_each_module_registers(module):
    assert _registered(module) == list(COMMANDS[module])


def test_every_command_module_is_in_the_registry():
    """A module under handsyn/cli with a register() function that the registry misses would never run."""
    with_register = {p.stem for p in CLI.glob("*.py")
                     if any(isinstance(n, ast.FunctionDef) and n.name == "register"
                            for n in ast.parse(p.read_text(encoding="utf-8")).body)}
    assert with_register == set(COMMANDS)


def test_the_help_is_the_same_with_no_module_loaded():
    full, bare = build_parser(), build_parser(())
    assert bare.format_help() == full.format_help()

    def train(p):
        return next(a for a in p._actions if isinstance(a, argparse._SubParsersAction)).choices["train"]
    assert train(bare).format_help() == train(full).format_help()
    assert bare.parse_args(["robots", "list"])._unloaded == "robots"   # main() re-parses such a run in full


@pytest.mark.parametrize("argv, module", [
    (["landmarks", "x.jpg", "-o", "x.csv"], "landmarks"), (["-v", "robots", "list"], "robots"),
    (["train", "static", "t.csv"], "static"), (["train", "startstop"], "dynamic"), (["train", "body"], "body"),
    (["say", "hi"], "say"), (["arms", "handshake"], "social"), (["command-loop"], "command_loop"),
    (["--help"], None), ([], None), (["train"], None), (["nope"], None),
])
def test_command_module(argv, module):
    assert command_module(argv) == module


PROBE = """
import json, sys
from handsyn.cli.main import main
try:
    rc = main(sys.argv[1:])
except SystemExit as exc:
    rc = exc.code
mods = sorted(m for m in sys.modules if m.startswith("handsyn.cli."))
print(json.dumps({"rc": rc, "cli": mods, "heavy": sorted({"sklearn", "mujoco", "scipy", "mediapipe"}
                                                          & set(sys.modules))}))
"""


def _probe(*argv: str) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_imports_no_command_module_and_a_command_only_its_own():
    help_ = _probe("--help")
    assert help_["rc"] == 0 and help_["cli"] == ["handsyn.cli.main"] and help_["heavy"] == []
    robots = _probe("robots", "list")
    assert robots["rc"] == 0 and robots["cli"] == ["handsyn.cli.main", "handsyn.cli.robots"]
    bad = _probe("nope")
    assert bad["rc"] == 2 and bad["cli"] == ["handsyn.cli.main"]
