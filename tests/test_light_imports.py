"""Light paths stay light: listing or showing robots, speaking the link protocol or reading a robot description
loads none of the heavy libraries (scikit-learn, MuJoCo, numba, ...), and the lazy package exports
(:func:`handsyn.lazy.lazy_exports`) still give every public name. Behaviour, not timing: each case runs in a fresh
interpreter and reads ``sys.modules``; the seconds are in ``benchmarks/bench_cli_startup.py``."""
from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

import handsyn.body
import handsyn.emg
import handsyn.link
import handsyn.pls
import handsyn.robots
import handsyn.robots.mapping
import handsyn.sim
from handsyn.lazy import lazy_exports

HEAVY = ("sklearn", "scipy", "pandas", "numba", "mujoco", "hmmlearn", "cv2", "mediapipe", "matplotlib", "asyncio")

PROBE = """
import json, sys
CODE
print(json.dumps({"rc": RC, "loaded": sorted(m for m in HEAVY if m in sys.modules),
                  "handsyn": sorted(m for m in sys.modules if m.startswith("handsyn."))}))
"""

CLI = """
from handsyn.cli.main import main
try:
    RC = main(ARGV)
except SystemExit as exc:
    RC = exc.code
"""


def _probe(code: str) -> dict:
    src = PROBE.replace("CODE", code).replace("HEAVY", repr(HEAVY))
    out = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cli(*argv: str) -> dict:
    return _probe(CLI.replace("ARGV", repr(list(argv))))


@pytest.mark.parametrize("argv", [("robots", "list"), ("robots", "show", "mitra"), ("robots", "show", "mitra",
                                                                                     "--json"),
                                  ("robots", "serve", "--help"), ("--help",)])
def test_light_commands_load_no_heavy_library(argv):
    got = _cli(*argv)
    assert got["rc"] == 0
    assert got["loaded"] == [], f"handsyn {' '.join(argv)} loaded {got['loaded']}"
    if argv[:1] == ("robots",) and "--help" not in argv:  # what it loads: the robot descriptions, not the mappings
        assert "handsyn.robots.spec" in got["handsyn"]
        assert not {"handsyn.robots.commander", "handsyn.robots.mapping", "handsyn.link.server",
                    "handsyn.sim.robot_sim", "handsyn.synergies"} & set(got["handsyn"])


@pytest.mark.parametrize("module", ["handsyn.link.protocol", "handsyn.link.auth", "handsyn.robots.spec",
                                    "handsyn.robots.safety", "handsyn.robot_tasks", "handsyn.body.skeletons"])
def test_light_modules_load_no_heavy_library(module):
    got = _probe(f"import {module}\nRC = 0")
    assert got["loaded"] == [], f"import {module} loaded {got['loaded']}"
    assert not any(m.startswith(("handsyn.gestures", "handsyn.synergies")) for m in got["handsyn"])


@pytest.mark.parametrize(("code", "allowed"), [
    ("import handsyn.emg", set()),
    ("from handsyn.emg import read_3dc_file, list_emg_files", set()),
    ("from handsyn.emg import LslEmgSource", set()),
    ("from handsyn.emg import EmgGestureClassifier", {"sklearn", "scipy", "pandas", "asyncio"}),  # scikit-learn
])
def test_emg_loads_what_it_uses_and_no_camera_or_robot_code(code, allowed):
    """EMG has one home whose modules sit at different ranks: the package's lazy exports load only the module
    asked for, so reading EMG files loads no scikit-learn, and the recogniser no OpenCV (capture), MuJoCo or robot
    code (the grasp controller's)."""
    got = _probe(f"{code}\nRC = 0")
    assert set(got["loaded"]) <= allowed, f"{code} loaded {got['loaded']}"
    assert not any(m.startswith(("handsyn.capture", "handsyn.robots", "handsyn.gestures", "handsyn.emg.grasp"))
                   for m in got["handsyn"]), got["handsyn"]
    if code == "import handsyn.emg":
        assert not [m for m in got["handsyn"] if m.startswith("handsyn.emg.")], got["handsyn"]


def test_the_probe_sees_a_heavy_import():
    """The check above can fail: asking the lazy package for a mapping loads scikit-learn (PLS), and a mapping that
    needs robot kinematics loads MuJoCo."""
    got = _probe("from handsyn.robots import RobotCommander\nRC = 0")
    assert "sklearn" in got["loaded"] and "handsyn.robots.commander" in got["handsyn"]
    got = _probe("from handsyn.robots import VectorRetargeting\nRC = 0")
    assert "mujoco" in got["loaded"] and "handsyn.robots.kinematics" in got["handsyn"]


@pytest.mark.parametrize("code", ["from handsyn.robots import RobotCommander, make_mapping",
                                  "from handsyn.emg import EmgGraspController",
                                  "from handsyn.pls import PLSMapping, postures_from_glove",
                                  "import handsyn.cli.pls, handsyn.cli.emg"])
def test_the_mapping_registry_and_the_pls_and_emg_commands_load_no_mujoco(code):
    """``handsyn.robots.mapping`` exports lazily: the registry (``make_mapping``), the EMG grasp controller (a
    synergy mapping) and the PLS and EMG commands load a MuJoCo mapping's module only when it is built."""
    got = _probe(f"{code}\nRC = 0")
    assert "mujoco" not in got["loaded"], f"{code} loaded {got['loaded']}"
    assert not {"handsyn.robots.kinematics", "handsyn.robots.mapping.vector",
                "handsyn.robots.mapping.direction"} & set(got["handsyn"]), got["handsyn"]
    if "EmgGraspController" in code:   # it is robot code all the same
        assert "handsyn.robots.safety" in got["handsyn"]


def test_pls_loads_what_it_uses():
    """PLS has one home; the law alone loads no robot code."""
    got = _probe("import handsyn.pls\nRC = 0")
    assert not [m for m in got["handsyn"] if m.startswith("handsyn.pls.")], got["handsyn"]
    got = _probe("from handsyn.pls import PLSControlLaw\nRC = 0")
    assert "handsyn.pls.law" in got["handsyn"] and "sklearn" in got["loaded"]
    assert not any(m.startswith("handsyn.robots") for m in got["handsyn"]), got["handsyn"]


def test_one_task_vocabulary():
    """The gesture state machine and the command link speak the same tuple, from the foundation."""
    from handsyn.gestures.dynamic.state_machine import TASKS as machine_tasks
    from handsyn.link.protocol import TASK_NAMES
    from handsyn.robot_tasks import TASKS
    assert TASKS == ("home", "hover", "next", "open", "previous", "stop")
    assert machine_tasks is TASKS and TASK_NAMES is TASKS and handsyn.link.TASK_NAMES is TASKS


@pytest.mark.parametrize("package", [handsyn.robots, handsyn.link, handsyn.sim, handsyn.emg, handsyn.body,
                                     handsyn.pls, handsyn.robots.mapping],
                         ids=lambda p: p.__name__)
def test_every_lazy_export_is_the_defining_modules_object(package):
    for name in package.__all__:
        sub = package._EXPORTS[name]
        assert getattr(package, name) is getattr(importlib.import_module(f"{package.__name__}.{sub}"), name)
    assert set(package.__all__) <= set(dir(package))
    namespace: dict = {}
    exec(f"from {package.__name__} import *", namespace)
    assert set(package.__all__) <= set(namespace)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="'handsyn.robots' has no attribute 'load_robots'"):
        handsyn.robots.load_robots  # noqa: B018
    with pytest.raises(ImportError, match="load_robots"):
        exec("from handsyn.robots import load_robots", {})
    getattr_, dir_ = lazy_exports("handsyn.sim", {"RobotSim": "robot_sim"})
    assert getattr_("RobotSim") is handsyn.sim.RobotSim
    assert "RobotSim" in dir_()
    with pytest.raises(AttributeError, match="SimBackend2"):
        getattr_("SimBackend2")
