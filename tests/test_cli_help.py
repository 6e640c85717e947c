"""Every ``handsyn`` command and sub-command prints its own usage line with ``--help`` and exits 0 (a bare ``%`` in
a help string crashes argparse only when that help is formatted); a command missing a required argument is a usage
error on stderr naming the command, exit 2; every positional argument says what it is."""
from __future__ import annotations

import argparse

import pytest

from handsyn.cli.main import COMMANDS as REGISTRY
from handsyn.cli.main import build_parser, main


def _parsers(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
             ) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    out = [(prefix, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                out += _parsers(child, prefix + (name,))
    return out


PARSERS = _parsers(build_parser())
COMMANDS = [path for path, _ in PARSERS]


def _has_subcommands(parser: argparse.ArgumentParser) -> bool:
    return any(isinstance(a, argparse._SubParsersAction) for a in parser._actions)


# leaf commands with a required argument: run bare, each must be argparse's usage error
NEEDS_ARGUMENTS = [(path, p) for path, p in PARSERS
                   if path and not _has_subcommands(p) and any(a.required for a in p._actions)]


def test_the_walk_finds_every_registered_command():
    registered = {tuple(cmd.split()) for rows in REGISTRY.values() for cmd, _ in rows}
    assert registered <= set(COMMANDS), sorted(registered - set(COMMANDS))
    assert ("robots", "show") in COMMANDS and ("arms", "assembly") in COMMANDS
    assert len(NEEDS_ARGUMENTS) >= 10 and (("robots", "show") in [p for p, _ in NEEDS_ARGUMENTS])


@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "handsyn")
def test_help_prints_the_commands_own_usage_line_and_exits_zero(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*path, "--help"])
    assert exc.value.code == 0
    out, err = capsys.readouterr()
    first = out.splitlines()[0]
    usage = " ".join(("usage: handsyn", *path))
    assert first == usage or first.startswith(usage + " "), first
    assert err == "" and len(out.splitlines()) > 3


@pytest.mark.parametrize("path", [p for p, _ in NEEDS_ARGUMENTS], ids=" ".join)
def test_a_missing_required_argument_is_a_usage_error_naming_the_command(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(list(path))
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(" ".join(("usage: handsyn", *path)) + " ")
    assert f"handsyn {' '.join(path)}: error: the following arguments are required: " in err


def test_robots_show_says_what_its_argument_is(capsys):
    with pytest.raises(SystemExit):
        main(["robots", "show", "--help"])
    out = capsys.readouterr().out
    assert "  name        robot name (handsyn robots list) or a robot YAML file" in out


# Positional arguments still without help on this branch, in other files of issue 18's work (cli/dynamic.py,
# cli/social.py, cli/pls.py): once those have help this set must be empty.
OTHERS_PENDING = {"predict-seq model", "predict-seq path", "say text", "evaluate-seq model", "evaluate-seq path",
                  "pls report law"}


def test_every_positional_argument_has_help():
    missing = {" ".join((*path, a.dest)) for path, p in PARSERS for a in p._actions
               if not a.option_strings and not isinstance(a, argparse._SubParsersAction)
               and (a.help is None or a.help == "")}
    assert missing <= OTHERS_PENDING, sorted(missing - OTHERS_PENDING)
