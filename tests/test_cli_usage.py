"""Help goes to stdout with exit 0; a usage error (a command group without its sub-command, a missing argument,
a bad task list) goes to stderr with exit 2, nothing on stdout: the same for every command, ``social`` and
``arms`` included."""
from __future__ import annotations

import argparse

import pytest

from handsyn.cli.main import build_parser, main
from handsyn.gestures.dynamic import TASKS
from handsyn.link import TASK_NAMES


def _groups(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Command paths whose parser has sub-commands (``train``, ``robots``, ``social``, ``arms``, ...)."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            if prefix:
                out.append(prefix)
            for name, child in action.choices.items():
                out += _groups(child, prefix + (name,))
    return out


GROUPS = _groups(build_parser())


def test_the_walk_finds_the_groups():
    assert {("train",), ("social",), ("arms",), ("robots",)} <= set(GROUPS)


@pytest.mark.parametrize("path", GROUPS, ids=" ".join)
def test_a_group_without_its_sub_command_is_a_usage_error_on_stderr(path, capsys):
    assert main(list(path)) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith(f"usage: handsyn {' '.join(path)}")


@pytest.mark.parametrize("path", [("social",), ("social", "run"), ("arms",), ("arms", "assembly")], ids=" ".join)
def test_social_help_is_on_stdout_with_exit_zero(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*path, "--help"])
    out, err = capsys.readouterr()
    assert exc.value.code == 0 and out.startswith(f"usage: handsyn {' '.join(path)}") and err == ""


def test_a_missing_social_argument_is_argparses_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["social", "run", "--labels", "x.csv"])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == "" and "the following arguments are required: --skeleton" in err


@pytest.mark.parametrize("tasks, message", [
    ("next,dance", "unknown task 'dance' in --tasks; tasks: " + ", ".join(TASKS)),
    (" , ", "names no task; tasks: "),
])
def test_a_bad_task_list_is_refused_on_stderr_naming_the_state_machines_tasks(tasks, message, capsys):
    assert TASK_NAMES is TASKS                          # one vocabulary: the gesture state machine's
    assert main(["arms", "assembly", "--tasks", tasks]) == 2
    out, err = capsys.readouterr()
    assert out == "" and message in err and err.startswith("handsyn: error:")
