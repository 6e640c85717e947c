"""Data flows one way through handsyn: no module imports from a later stage, and no two modules import each other.

Every ``.py`` file under ``src/handsyn`` is parsed with :mod:`ast` (nothing is imported, so the test is fast and
sees imports the interpreter would only run later): module-level imports, imports inside functions and
``if TYPE_CHECKING`` blocks, relative imports (resolved against the file's package) and
``importlib.import_module("handsyn....")`` with a literal name (an f-string counts by its literal prefix).

The layers, lowest first. A module may import its own stage and any stage of a lower rank; a stage of the same
rank that is not its own is a sibling and off limits (gestures and synergies are independent, so are link and
sim, and the support layers).

===== ==================================== ===============================================================
rank  stage(s)                             why there
===== ==================================== ===============================================================
0     ``handsyn`` (root), ``errors``,      the error types, atomic writes, the version and the 21-landmark
      ``atomic``, ``mujoco_gl``,           vocabulary (``hand_topology``: names, chains, connections) every
      ``hand_topology``, ``tasks``,        stage speaks, and its one input check (``landmark_checks``);
      ``lazy``, ``estimators``,            ``tasks``, the robot task names that both the gesture state
      ``landmark_checks``                  machine and the command link speak; ``mujoco_gl`` picks
                                           MuJoCo's GL backend before ``robots`` or ``sim`` loads ``mujoco``;
                                           ``lazy``, the packages' load-on-first-use exports; ``estimators``,
                                           the estimators' shaped-input tags and checks
1     ``persist``, ``datasets``, ``viz``,  support layers: model files, table/file formats and readers,
      ``evaluation``                       drawing, splits and the confusion table; usable from every stage,
                                           they import no stage
2     ``capture``                          frames -> MediaPipe landmarks -> the landmark table
3     ``hand``                             landmarks -> angles, finger states, :class:`HandState`
3     ``emg.filters``, ``.envelope``,      surface EMG signal processing (the EMG file readers ``emg.readers``
      ``.quality``, ``.features``          and the live LSL source ``emg.live`` are capture, rank 2)
4     ``gestures``, ``synergies``          what the hand does (gestures, and ``emg.recognizer``) and how it moves
                                           (synergies, and the PLS law ``pls.law``)
5     ``robots``                           robot specs, mappings from a HandState, the safety filter; EMG grasp
                                           control (``emg.grasp``); PLS paired postures and mapping
                                           (``pls.pairing``, ``pls.mapping``)
6     ``link``, ``sim``, ``emg_package``,  the robot side: the command link, the MuJoCo simulation; the ``emg``
      ``pls_package``                      and ``pls`` packages' lazy exports, which name every module there
7     ``runtime``, ``social``              the live loops that run all of the above; the social robot's
                                           behaviour (reactions, speech and lip-sync, arm motions and the
                                           perception/behaviour processes on a message bus), siblings
8     ``demo``, ``live``                   the demo, one scripted run of the stages; the live outputs (browser
                                           view, Foxglove / ROS 2) fed by ``runtime.sinks``, siblings
9     ``cli``, ``__main__``                the command line that wires everything
===== ==================================== ===============================================================

A subject's one home may hold modules of several stages, since the longest matching prefix of ``LAYERS`` wins:
in ``handsyn.body`` the skeleton readers (``body.skeletons``, ``body.recording``) are datasets (rank 1), the camera
path (``body.pose``) is capture (rank 2), and the features, recognisers and the package's lazy exports are gestures
(rank 4). A module keeps the stage of what it does, wherever its subject lives; the check for cycles between
stages counts it there too (``handsyn.pls.mapping`` is a robots module, so ``robots.commander`` building it is no
robots <-> pls cycle; see :func:`_stage_key`).

A private module (a ``_``-prefixed name such as ``hand/_kernels.py``) belongs to the package that holds it: only
modules inside that package (and its subpackages) may import it; every other stage goes through the package's
public objects (``test_no_private_module_is_imported_from_another_package``).

The root package's lazy ``__getattr__`` (``importlib.import_module(f"handsyn.{name}")``) names no stage and is
not counted; subpackages' lazy ``__getattr__`` with a literal prefix are. A package that exports lazily through
:func:`handsyn.lazy.lazy_exports` (``robots``, ``link``, ``sim``) writes its re-exports as imports under ``if
TYPE_CHECKING:``; those are its edges here, and they must name exactly what its run-time table ``_EXPORTS`` and
``__all__`` name (``test_lazy_packages_spell_each_export_the_same_way_twice``).
"""
from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PKG = SRC / "handsyn"
sys.path.insert(0, str(ROOT / "scripts"))
import import_scan  # noqa: E402  (the scanner scripts/import_graph.py shares; handsyn-free)
from import_scan import Import  # noqa: E402

# module prefix -> (rank, stage); the longest matching prefix wins
LAYERS: dict[str, tuple[int, str]] = {
    "handsyn": (0, "foundation"),
    "handsyn.errors": (0, "foundation"),
    "handsyn.atomic": (0, "foundation"),
    "handsyn.mujoco_gl": (0, "foundation"),
    "handsyn.hand_topology": (0, "foundation"),
    "handsyn.landmark_checks": (0, "foundation"),
    "handsyn.robot_tasks": (0, "foundation"),
    "handsyn.lazy": (0, "foundation"),
    "handsyn.yaml_keys": (0, "foundation"),
    "handsyn.estimators": (0, "foundation"),
    "handsyn.persist": (1, "persist"),
    "handsyn.datasets": (1, "datasets"),
    "handsyn.evaluation": (1, "evaluation"),
    "handsyn.viz": (1, "viz"),
    "handsyn.capture": (2, "capture"),
    "handsyn.hand": (3, "hand"),
    # EMG has one home, handsyn/emg/, whose modules sit at the rank of what they need; its __init__ (lazy
    # exports of all of them, the grasp controller included) sits above robots, and so does any new module there
    # until it is given its own rank here
    "handsyn.emg": (6, "emg_package"),
    "handsyn.emg.readers": (2, "capture"),
    "handsyn.emg.live": (2, "capture"),
    "handsyn.emg.filters": (3, "emg"),
    "handsyn.emg.envelope": (3, "emg"),
    "handsyn.emg.quality": (3, "emg"),
    "handsyn.emg.features": (3, "emg"),
    "handsyn.emg.labelling": (3, "emg"),
    "handsyn.emg.recognizer": (4, "gestures"),
    "handsyn.emg.grasp": (5, "robots"),
    "handsyn.gestures": (4, "gestures"),
    # the body's one home holds modules of three stages: its readers are datasets, its camera path capture, the
    # rest (features, recognisers, the package's lazy exports) gestures
    "handsyn.body": (4, "gestures"),
    "handsyn.body.skeletons": (1, "datasets"),
    "handsyn.body.recording": (1, "datasets"),
    "handsyn.body.pose": (2, "capture"),
    "handsyn.synergies": (4, "synergies"),
    # PLS has one home too: the law is a synergies estimator, the paired postures and the robot mapping read a
    # RobotSpec (robots); the package's lazy exports name all three, so it sits above robots like emg's
    "handsyn.pls": (6, "pls_package"),
    "handsyn.pls.law": (4, "synergies"),
    "handsyn.pls.pairing": (5, "robots"),
    "handsyn.pls.mapping": (5, "robots"),
    "handsyn.pls.teaching": (5, "robots"),
    "handsyn.robots": (5, "robots"),
    "handsyn.link": (6, "link"),
    "handsyn.sim": (6, "sim"),
    "handsyn.runtime": (7, "runtime"),
    "handsyn.social": (7, "social"),
    "handsyn.demo": (8, "demo"),
    # live outputs the loop feeds through runtime.sinks (the browser view, Foxglove / ROS 2 publishers): they read
    # the loop's events and the robot's kinematics; the command line builds them
    "handsyn.live": (8, "live"),
    "handsyn.cli": (9, "cli"),
    "handsyn.__main__": (9, "cli"),
}


def module_name(path: Path) -> str:
    return import_scan.module_name(path, SRC)


def all_modules() -> dict[str, Path]:
    return import_scan.all_modules(PKG)


def layer_of(module: str) -> tuple[int, str]:
    found = import_scan.longest_prefix(module, LAYERS)
    if found is None:
        raise AssertionError(f"{module} is in no layer of LAYERS (tests/test_import_flow.py): add its stage")
    return found


_resolve_relative = import_scan.resolve_relative
find_imports = import_scan.find_imports


MODULES = all_modules()
IMPORTS = find_imports(MODULES)


def test_the_parser_sees_every_kind_of_import():
    """The scan is not vacuous: it finds top-level, relative, function-level and import_module imports."""
    assert len(MODULES) > 80
    by = {(i.importer, i.target) for i in IMPORTS}
    assert ("handsyn.cli.main", "handsyn.errors") in by                    # plain top-level
    assert ("handsyn.robots", "handsyn.robots.commander") in by            # package __init__ re-export
    assert ("handsyn.cli.main", "handsyn.cli") in {(i.importer, i.target) for i in IMPORTS if i.dynamic}
    assert any(i.in_function for i in IMPORTS)                             # imports inside functions
    # relative imports resolve against the file's package
    assert _resolve_relative("handsyn.gestures.dynamic.dynamic_model", False, 1, "hmm") == "handsyn.gestures.dynamic.hmm"
    assert _resolve_relative("handsyn.gestures.dynamic", True, 2, "evaluation") == "handsyn.gestures.evaluation"
    assert _resolve_relative("handsyn.robots.mapping.joint", False, 2, None) == "handsyn.robots"


def test_every_module_has_a_layer():
    for mod in MODULES:
        layer_of(mod)


def test_no_import_runs_against_the_flow():
    bad = []
    for imp in IMPORTS:
        (ra, sa), (rb, sb) = layer_of(imp.importer), layer_of(imp.target)
        if sa == sb or rb < ra:
            continue
        why = "a later stage" if rb > ra else "a sibling stage of the same rank"
        bad.append(f"{imp.where(ROOT)}: {sa} (rank {ra}) imports {sb} (rank {rb}), {why}")
    assert not bad, "imports against the data flow (see the layer table in tests/test_import_flow.py):\n" + \
        "\n".join(bad)


def _private_home(module: str) -> str | None:
    """The package a private module belongs to (``handsyn.hand`` for ``handsyn.hand._kernels``), or None when no
    part of the name is private (``__init__`` / ``__main__`` are not private)."""
    parts = module.split(".")
    for k, part in enumerate(parts[1:], start=1):
        if part.startswith("_") and not (part.startswith("__") and part.endswith("__")):
            return ".".join(parts[:k])
    return None


def test_the_private_rule_knows_what_is_private():
    assert _private_home("handsyn.hand._kernels") == "handsyn.hand"
    assert _private_home("handsyn.gestures.dynamic._kernels") == "handsyn.gestures.dynamic"
    assert _private_home("handsyn.hand.state") is None and _private_home("handsyn.__main__") is None
    # the scan sees the private imports that are allowed (the rule below is not vacuous)
    assert any(_private_home(i.target) == "handsyn.robots" and i.importer.startswith("handsyn.robots.mapping.")
               for i in IMPORTS)


def test_no_private_module_is_imported_from_another_package():
    """A ``_``-prefixed module is its package's own: the runtime (and every other stage) calls public objects,
    which pick their compiled or reference code themselves."""
    bad = []
    for imp in IMPORTS:
        home = _private_home(imp.target)
        if home is not None and imp.importer != home and not imp.importer.startswith(home + "."):
            bad.append(f"{imp.where(ROOT)}: {imp.importer} imports {imp.target}, private to {home}")
    assert not bad, "private modules imported from another package:\n" + "\n".join(bad)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _graph(key, dynamic: bool) -> tuple[dict[str, set[str]], dict[tuple[str, str], Import]]:
    edges: dict[str, set[str]] = defaultdict(set)
    first: dict[tuple[str, str], Import] = {}
    for imp in IMPORTS:
        if imp.dynamic and not dynamic:
            continue
        a, b = key(imp.importer), key(imp.target)
        if a != b and imp.target in MODULES:   # a module of ours (keys may name a stage, not a module)
            edges[a].add(b)
            edges.setdefault(b, set())
            first.setdefault((a, b), imp)
    return edges, first


def _describe(comp: list[str], edges: dict[str, set[str]], first: dict[tuple[str, str], Import]) -> str:
    members = set(comp)
    lines = [f"  {first[(a, b)].where(ROOT)}" for a in comp for b in sorted(edges[a] & members)]
    return " <-> ".join(comp) + "\n" + "\n".join(lines)


def test_the_cycle_finder_finds_a_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_between_modules():
    # a package's __init__ importing its own submodules is not a cycle with them unless a submodule imports the
    # package back, which is exactly what this catches
    # an f-string import_module names an unknown submodule, not the package itself: left out here
    edges, first = _graph(lambda m: m, dynamic=False)
    cycles = _cycles(edges)
    assert not cycles, "import cycles between modules:\n" + "\n".join(_describe(c, edges, first) for c in cycles)


def _stage_key(module: str) -> str:
    """The stage a module counts in for the cycle check. A module keeps the stage of what it does wherever its
    subject lives: one whose stage has a package of its own counts in that package (``handsyn.pls.mapping``, a
    robots mapping, counts as ``handsyn.robots``; ``handsyn.pls.law`` as ``handsyn.synergies``;
    ``handsyn.emg.readers`` as ``handsyn.capture``); any other counts as its package and stage
    (``handsyn.emg:emg`` for the EMG signal modules, ``handsyn.emg:emg_package`` for that package's exports)."""
    rank, name = layer_of(module)
    home = f"handsyn.{name}"
    return home if LAYERS.get(home) == (rank, name) else ".".join(module.split(".")[:2]) + f":{name}"


def test_the_stage_key_puts_home_modules_in_their_stage():
    assert _stage_key("handsyn.pls.mapping") == "handsyn.robots" == _stage_key("handsyn.robots.commander")
    assert _stage_key("handsyn.pls.law") == "handsyn.synergies"
    assert _stage_key("handsyn.pls") == "handsyn.pls:pls_package"
    assert _stage_key("handsyn.emg.filters") == "handsyn.emg:emg" != _stage_key("handsyn.emg")
    assert _stage_key("handsyn.body.skeletons") == "handsyn.datasets"
    assert _stage_key("handsyn.errors") == "handsyn.errors:foundation" != _stage_key("handsyn.atomic")


def test_no_import_cycle_between_stages():
    stage = _stage_key
    edges, first = _graph(stage, dynamic=True)
    cycles = _cycles(edges)
    assert not cycles, "import cycles between stages:\n" + "\n".join(_describe(c, edges, first) for c in cycles)


def test_our_modules_are_imported_at_the_top_of_the_file():
    """Imports of handsyn inside functions hide the dependency graph; only lazy ``__getattr__`` may do it, and a
    command module's handlers, which import their stage when the command runs (its parser is built without it:
    tests/test_cli_light.py)."""
    bad = [imp.where(ROOT) for imp in IMPORTS
           if imp.in_function and "import_module" not in imp.text and not imp.importer.startswith("handsyn.cli.")]
    assert not bad, "import handsyn modules at the top of the file:\n" + "\n".join(bad)


def _lazy_packages() -> dict[str, tuple[dict[str, str], dict[str, str], list[str]]]:
    """Packages whose ``__init__`` uses :func:`handsyn.lazy.lazy_exports`: (``_EXPORTS``, the ``if TYPE_CHECKING``
    imports as name -> submodule, ``__all__``), all read from the source."""
    out = {}
    for mod, path in MODULES.items():
        if path.name != "__init__.py" or "lazy_exports(" not in path.read_text(encoding="utf-8"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        namespace: dict[str, object] = {}
        checked: dict[str, str] = {}
        for node in tree.body:
            names = ([getattr(node.target, "id", None)] if isinstance(node, ast.AnnAssign) and node.value
                     else [getattr(t, "id", None) for t in node.targets] if isinstance(node, ast.Assign) else [])
            if names == ["_EXPORTS"]:
                namespace["_EXPORTS"] = eval(compile(ast.Expression(node.value), str(path), "eval"))  # literals
            elif names == ["__all__"]:
                namespace["__all__"] = eval(compile(ast.Expression(node.value), str(path), "eval"),
                                            {"_EXPORTS": namespace.get("_EXPORTS", {})})
            elif isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
                for imp in node.body:
                    assert isinstance(imp, ast.ImportFrom) and imp.module and imp.module.startswith(mod + "."), \
                        f"{path}: only `from {mod}.SUBMODULE import ...` belongs in the TYPE_CHECKING block"
                    checked.update({a.asname or a.name: imp.module[len(mod) + 1:] for a in imp.names})
        out[mod] = (dict(namespace.get("_EXPORTS", {})), checked, list(namespace.get("__all__", [])))
    return out


def test_lazy_packages_spell_each_export_the_same_way_twice():
    """A lazy package's run-time table, its TYPE_CHECKING imports (the graph edges above) and ``__all__`` agree."""
    lazy = _lazy_packages()
    assert {"handsyn.robots", "handsyn.link", "handsyn.sim"} <= set(lazy)
    for pkg, (exports, checked, all_) in lazy.items():
        assert exports, f"{pkg}: no literal `_EXPORTS: dict[str, str] = {{...}}` found"
        assert exports == checked, f"{pkg}: _EXPORTS and the TYPE_CHECKING imports differ: " \
            f"only in _EXPORTS {sorted(exports.items() - checked.items())}, " \
            f"only imported {sorted(checked.items() - exports.items())}"
        assert all_ == list(exports), f"{pkg}: __all__ is not list(_EXPORTS)"
        for sub in set(exports.values()):
            assert f"{pkg}.{sub}" in MODULES, f"{pkg}: _EXPORTS names {pkg}.{sub}, which is no module"


def test_no_private_name_is_imported_from_another_package():
    """Issue 20: a package's `_`-prefixed names are its own, as its `_`-prefixed modules are."""
    import ast
    bad = []
    for f in sorted((SRC / "handsyn").rglob("*.py")):
        own = f.relative_to(SRC / "handsyn").parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("handsyn."):
                if node.module.split(".")[1] != own:
                    bad += [f"{f.relative_to(SRC)}: from {node.module} import {a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, bad
