"""Robot YAML files: every mutated file gives a clean error or a valid robot; the limits that keep it that way."""
from __future__ import annotations

import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml
from _fuzz import FUZZ, clean_or_valid, mutated
from hypothesis import given
from hypothesis import strategies as st

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.robots import load_robot
from handsyn.robots.spec import MAX_ROBOT_FILE_BYTES, MAX_ROBOT_JOINTS, RobotSpec

DATA = Path(str(resources.files("handsyn.robots") / "data"))
SEEDS = {p.name: p.read_bytes() for p in sorted(DATA.glob("*.yaml"))}
JOINT = "joints: [{name: a, lower: 0, upper: 1, velocity: 1}]\n"


def _load(tmp_path: Path, data: bytes) -> RobotSpec | InputError:
    p = tmp_path / "robot.yaml"
    p.write_bytes(data)
    out = clean_or_valid(lambda: load_robot(p))
    if isinstance(out, RobotSpec):  # a valid result is a usable robot
        assert out.n_joints >= 1 and np.all(out.lower < out.upper) and np.all(out.velocity > 0)
        for name in ("neutral", "reference", "safe"):
            assert out.within_limits(out.posture(name))
        out.to_dict()
    return out


@FUZZ
@given(st.sampled_from(sorted(SEEDS)).flatmap(lambda name: mutated(SEEDS[name])))
def test_mutated_robot_files_load_or_fail_cleanly(tmp_path_factory, data):
    _load(tmp_path_factory.mktemp("r"), data)


_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-(10 ** 400), 10 ** 400) | st.floats()
                       | st.text(max_size=20) | st.sampled_from(["50%", "nan%", "1e400%", "*"]),
                       lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner,
                                                                                    max_size=4),
                       max_leaves=6)


@FUZZ.__class__(FUZZ, max_examples=30)
@given(st.sampled_from(sorted(SEEDS)), st.data())
def test_retyped_fields_load_or_fail_cleanly(tmp_path_factory, name, data):
    """Any field of a real robot file replaced by a value of another type (numbers beyond float range too)."""
    tree = yaml.safe_load(SEEDS[name])
    joint = data.draw(st.integers(0, len(tree["joints"]) - 1))
    if data.draw(st.booleans()):
        key = data.draw(st.sampled_from(["name", "lower", "upper", "velocity", "actuator"]))
        tree["joints"][joint][key] = data.draw(_VALUES)
    else:
        key = data.draw(st.sampled_from(sorted(tree)))
        tree[key] = data.draw(_VALUES)
    try:
        text = yaml.safe_dump(tree).encode()
    except (yaml.YAMLError, OverflowError):
        return
    _load(tmp_path_factory.mktemp("r"), text)


def test_alias_bomb_is_refused_fast(tmp_path):
    lines = ['a0: &a0 ["lol"]'] + [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\nname: *a9\n" + JOINT)
    assert p.stat().st_size < 3000
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="expands to more than"):
        load_robot(p)
    assert time.perf_counter() - t0 < 5.0  # unguarded: minutes and gigabytes


def test_a_few_aliases_still_load(tmp_path):
    p = tmp_path / "alias.yaml"
    p.write_text("name: x\nlim: &lim {lower: 0, upper: 1, velocity: 2}\n"
                 "joints: [{name: a, <<: *lim}, {name: b, <<: *lim}]\n")
    assert load_robot(p).velocity.tolist() == [2.0, 2.0]


@pytest.mark.parametrize("nest", ["[" * 5000 + "]" * 5000, "{a: " * 2000 + "1" + "}" * 2000, "[" * 40 + "]" * 40,
                                  "\n" + "".join("  " * i + "- \n" for i in range(1, 60))])
def test_deep_nesting_is_refused(tmp_path, nest):
    p = tmp_path / "deep.yaml"
    p.write_text(f"name: x\n{JOINT}extra: {nest}\n")
    with pytest.raises(InputError, match="nested deeper than 32 levels|exceeded maximum nesting depth"):
        load_robot(p)


def test_non_utf8_names_file_and_byte(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes("name: Mão\n".encode("latin-1") + JOINT.encode())
    with pytest.raises(InputError, match=r"latin1.yaml: line 1: robot description is not UTF-8 text \(byte 0x[0-9a-f]{2} at offset 7\)"):
        load_robot(p)


@pytest.mark.parametrize("value", ["1" + "0" * 400, "9" * 5000, "-1e400", ".nan", "true", "'0.5'"])
def test_limits_beyond_float_range_or_of_the_wrong_type(tmp_path, value):
    p = tmp_path / "big.yaml"
    p.write_text(f"name: x\njoints: [{{name: a, lower: 0, upper: {value}, velocity: 1}}]\n")
    with pytest.raises(InputError, match=r"joint 'a': 'upper' must be a finite number|big.yaml: unreadable value"):
        load_robot(p)


def test_joint_count_and_file_size_limits(tmp_path):
    p = tmp_path / "many.yaml"
    p.write_text("name: x\njoints:\n" + "".join(f"  - {{name: j{i}, lower: 0, upper: 1, velocity: 1}}\n"
                                               for i in range(MAX_ROBOT_JOINTS + 1)))
    with pytest.raises(InputError, match=f"{MAX_ROBOT_JOINTS + 1} joints; handsyn drives at most"):
        load_robot(p)
    p.write_text("name: x\n" + JOINT + "# " + "x" * MAX_ROBOT_FILE_BYTES + "\n")
    with pytest.raises(InputError, match=f"larger than {MAX_ROBOT_FILE_BYTES // 1024} KB"):
        load_robot(p)


def test_names_must_be_strings(tmp_path):
    p = tmp_path / "names.yaml"
    p.write_text("name: [1, 2]\n" + JOINT)
    with pytest.raises(InputError, match="'name' must be a string, got \\[1, 2\\]"):
        load_robot(p)
    p.write_text("name: x\njoints: [{name: {a: 1}, lower: 0, upper: 1, velocity: 1}]\n")
    with pytest.raises(InputError, match=r"joints\[0\].name must be a non-empty string"):
        load_robot(p)


def test_a_long_value_is_quoted_as_a_short_excerpt(tmp_path, capsys):
    p = tmp_path / "cell.yaml"
    p.write_text("name: x\njoints: [{name: a, lower: 0, upper: '" + "A" * 100_000 + "', velocity: 1}]\n")
    assert main(["robots", "show", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ") and "'upper' must be a finite number, got 'AAAA" in err
    assert len(err) < 400 and "…" in err


def test_a_robot_file_giving_a_key_twice_names_the_line(tmp_path):
    """YAML keeps the last of two equal keys silently: a joint limit given twice was replaced unseen."""
    from handsyn.robots.spec import load_robot

    f = tmp_path / "twice.yaml"
    f.write_text("name: twice\nname: again\n")
    with pytest.raises(InputError, match=r"twice.yaml: line 2: key 'name' is given twice in the same mapping"):
        load_robot(f)
