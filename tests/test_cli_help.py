"""Every ``handsyn`` command and sub-command prints its help and exits 0 (a bare ``%`` in a help string crashes
argparse only when that help is formatted)."""
from __future__ import annotations

import argparse

import pytest

from handsyn.cli.main import build_parser, main


def _command_paths(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    paths = [prefix]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                paths += _command_paths(child, prefix + (name,))
    return paths


COMMANDS = _command_paths(build_parser())


def test_the_walk_finds_nested_commands():
    assert ("train", "static") in COMMANDS and ("train", "dynamic") in COMMANDS
    assert len(COMMANDS) > 15


@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "handsyn")
def test_help_exits_zero_with_text(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*path, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: handsyn") and len(out.splitlines()) > 3
