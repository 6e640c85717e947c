"""Robot descriptions are data: the packaged YAMLs load, agree with their MJCF, and bad files fail clearly."""
from __future__ import annotations

import shutil
import textwrap

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.robots import MODELS_ENV, RobotKinematics, list_robots, load_robot, resolve_mjcf

PACKAGED = ("mitra", "sr_fingers", "allegro", "shadow", "leap_right")


def test_packaged_robots_load_with_postures_inside_limits():
    assert set(PACKAGED) <= set(list_robots())
    for name in PACKAGED:
        spec = load_robot(name)
        assert spec.n_joints == len(spec.lower) == len(spec.velocity)
        for p in ("neutral", "reference", "safe"):
            assert spec.within_limits(spec.posture(p)), (name, p)
        assert np.all(spec.velocity > 0)
    mitra = load_robot("mitra")
    assert mitra.n_joints == 5
    assert mitra.reference == pytest.approx((mitra.lower + mitra.upper) / 2)   # the paper's 50 % reference
    assert load_robot("sr_fingers").n_joints == 6
    assert load_robot("allegro").n_joints == 16


@pytest.mark.parametrize("name", ["allegro", "shadow", "leap_right"])
def test_menagerie_limits_match_their_mjcf(name, monkeypatch):
    monkeypatch.setenv(MODELS_ENV, str(shared_path("robot_hands")))
    spec = load_robot(name)
    kin = RobotKinematics(spec)
    m = kin.model
    rng = m.actuator_ctrlrange[kin.actuator_ids]
    assert np.all(spec.lower >= rng[:, 0] - 1e-4) and np.all(spec.upper <= rng[:, 1] + 1e-4)


def test_missing_mjcf_says_what_to_do(monkeypatch):
    monkeypatch.delenv(MODELS_ENV, raising=False)
    with pytest.raises(InputError, match=f"wonik_allegro/right_hand.xml.*--mjcf.*{MODELS_ENV}"):
        resolve_mjcf(load_robot("allegro"))


def _write(tmp_path, body: str, name: str = "myhand"):
    p = tmp_path / f"{name}.yaml"
    p.write_text(textwrap.dedent(body))
    return p


def test_a_robot_is_a_file_not_code(tmp_path, monkeypatch, capsys):
    """Adding a robot = dropping a YAML (and MJCF) into a folder on $HANDSYN_ROBOTS (docs/robots.md)."""
    shutil.copy(load_robot("mitra").source.replace("mitra.yaml", "mitra.xml"), tmp_path / "gripper.xml")
    _write(tmp_path, """
        name: gripper
        description: two-finger test gripper built from the Mitra MJCF
        mjcf: {path: gripper.xml}
        joints:
          - {name: index, lower: 0.0, upper: 1.0, velocity: 2.0}
          - {name: thumb, lower: 0.0, upper: 1.0, velocity: 2.0}
        reference: {"*": "50%"}
        joint_map:
          joints:
            index: {index_mcp: 1.0}
            thumb: {thumb_mcp: 1.0}
        """, "gripper")
    monkeypatch.setenv("HANDSYN_ROBOTS", str(tmp_path))
    assert "gripper" in list_robots()
    spec = load_robot("gripper")
    assert spec.reference == pytest.approx([0.5, 0.5])
    assert RobotKinematics(spec).transmission.shape[1] == 2
    assert main(["robots", "show", "gripper"]) == 0
    assert "index" in capsys.readouterr().out


_A = "name: x\njoints:\n  - {name: a, lower: 0, upper: 1, velocity: 1}\n"


@pytest.mark.parametrize("body, message", [
    ("name: x\n", "missing required field 'joints'"),
    ("name: x\njoints:\n  - {name: a, lower: 1.0, upper: 0.5, velocity: 1}\n", "lower 1.0 must be below upper"),
    ("name: x\njoints:\n  - {name: a, lower: 0, upper: 1, velocity: 0}\n", "velocity limit must be > 0"),
    ("name: x\njoints:\n  - {name: a, lower: 0, upper: 1}\n", "'velocity' must be a finite number"),
    ("name: x\njoints:\n  - {name: a, lower: 0, upper: 1, velocity: 1}\nsafe: {a: 2.0}\n",
     "posture 'safe' is outside the joint limits at a"),
    ("name: x\njoints:\n  - {name: a, lower: 0, upper: 1, velocity: 1}\nsafe: {b: 0.0}\n", "unknown joints: b"),
    ("name: x\njoints:\n  - {name: a, lower: 0, upper: 1, velocity: 1}\njoint_map: {joints: {z: {index_mcp: 1}}}\n",
     "joint_map names unknown joints: z"),
    ("name: x\njoints: [\n", "not valid YAML"),
    # review fixes: these used to escape as ValueError / AttributeError / TypeError tracebacks
    (_A + "coupling:\n  - {joint: a_pip, follows: a, ratio: abc}\n", "coupling of 'a_pip': 'ratio' must be a finite"),
    (_A + "coupling:\n  - {joint: a_pip, follows: a, ratio: .nan}\n", "'ratio' must be a finite number"),
    (_A + "joint_map: [1, 2]\n", "'joint_map' must be a mapping"),
    (_A + "joint_map: {smoothing: x, joints: {a: {index_mcp: 1}}}\n", "joint_map.smoothing must be a whole number"),
    (_A + "joint_map: {joints: [a]}\n", "joint_map.joints must be a mapping"),
    (_A + "joint_map: {joints: {a: {elbow: 1}}}\n", "joint_map.joints.a: unknown human angle 'elbow'"),
    (_A + "joint_map: {joints: {a: {index_mcp: x}}}\n", "joint_map.joints.a.index_mcp: weight must be a finite"),
    (_A + "retarget: [1]\n", "'retarget' must be a mapping"),
    (_A + "view: {azimuth: left}\n", "view.azimuth must be a number"),
])
def test_bad_descriptions_name_file_and_field(tmp_path, body, message):
    p = tmp_path / "bad.yaml"
    p.write_text(body)
    with pytest.raises(InputError, match=message) as e:
        load_robot(p)
    assert "bad.yaml" in str(e.value)


def test_cli_list_and_unknown_robot(capsys):
    assert main(["robots", "list"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in PACKAGED)
    assert main(["robots", "show", "r2d2"]) == 2
    assert "handsyn: error: unknown robot 'r2d2'" in capsys.readouterr().err


_GRIPPER = """name: gripper
mjcf: {path: gripper.xml}
joints:
  - {name: index, lower: 0.0, upper: 1.0, velocity: 2.0}
coupling: []
"""


@pytest.mark.parametrize("old, new", [
    ("upper: 1.0", "upper: 3.0"),                                                    # past index_mcp's 1.57
    ("coupling: []", "coupling: [{joint: index_pip, follows: index, ratio: 3.0}]"),  # index_pip up to 3 rad
])
def test_yaml_limits_must_fit_inside_the_mjcf(tmp_path, old, new):
    """Limits wider than the model's (a typo in a new robot's YAML) would let commands leave the real joint
    range: loading the model refuses them, naming the YAML and the joint."""
    import shutil

    from handsyn.robots.spec import resolve_mjcf
    shutil.copy(resolve_mjcf(load_robot("mitra")), tmp_path / "gripper.xml")
    p = tmp_path / "gripper.yaml"
    p.write_text(_GRIPPER)
    assert RobotKinematics(load_robot(p)).transmission.shape[1] == 1          # as written, it fits
    p.write_text(_GRIPPER.replace(old, new))
    with pytest.raises(InputError, match="gripper.yaml") as e:
        RobotKinematics(load_robot(p))
    assert "index" in str(e.value) and "range" in str(e.value)
