"""The drawing of the imports in docs/architecture.md is what ``scripts/import_graph.py`` draws from today's source,
it agrees with ``tests/test_import_flow.py`` (both read imports through ``scripts/import_scan.py``), and it changes
when the imports do."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import test_import_flow as flow

ROOT = Path(__file__).resolve().parents[1]


def _import_graph():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "scripts" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_import_drawing_in_architecture_md_is_current():
    """docs/architecture.md holds exactly what ``python scripts/import_graph.py`` writes from today's source."""
    graph = _import_graph()
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    committed, now = graph.committed_block(doc), graph.mermaid()
    assert committed, "docs/architecture.md has no import drawing between the markers"
    assert committed == now, "the import drawing in docs/architecture.md is out of date: run " \
        "`python scripts/import_graph.py` (the stage imports changed)"
    assert graph.main(["--check"]) == 0


def test_the_import_drawing_sees_what_the_import_flow_test_sees():
    """The drawing's parser and ``tests/test_import_flow.py``'s agree on every stage-to-stage import."""
    graph = _import_graph()
    layers = graph.read_layers()
    assert layers == flow.LAYERS
    modules, pairs = graph.module_imports()
    assert modules == set(flow.MODULES)
    edges, private = graph.stage_edges(modules, pairs, layers)
    theirs = {(flow.layer_of(i.importer)[1], flow.layer_of(i.target)[1]) for i in flow.IMPORTS}
    ours = edges | set(private)
    assert {e for e in theirs if e[0] != e[1]} <= ours <= theirs
    assert ("cli", "runtime") in edges and ("robots", "hand") in edges
    assert not {(a, b) for a, b in edges if _rank(layers, a) < _rank(layers, b)}


def _rank(layers: dict[str, tuple[int, str]], stage: str) -> int:
    return next(r for r, s in layers.values() if s == stage)


def test_the_import_drawing_changes_when_an_import_does(tmp_path):
    """A new import against nothing drawn before appears as an arrow; a private module imported from outside its
    package appears dashed."""
    graph = _import_graph()
    layers = {"handsyn": (0, "foundation"), "handsyn.hand": (3, "hand"), "handsyn.robots": (5, "robots"),
              "handsyn.runtime": (7, "runtime")}
    pkg = tmp_path / "handsyn"
    for sub in ("hand", "robots", "runtime"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "errors.py").write_text("", encoding="utf-8")
    (pkg / "hand" / "_kernels.py").write_text("from handsyn.errors import x\n", encoding="utf-8")
    (pkg / "robots" / "map.py").write_text("from ..hand import angles\n", encoding="utf-8")
    before = graph.mermaid(pkg, layers)
    assert "s_robots --> s_hand" in before and "runtime" not in before.split("```")[1]
    (pkg / "runtime" / "loop.py").write_text("def f():\n    from handsyn.hand._kernels import k\n",
                                             encoding="utf-8")
    after = graph.mermaid(pkg, layers)
    assert "s_runtime -.->|hand._kernels| s_hand" in after and "linkStyle 1 " in after
    assert "1 private module imported from outside its package" in after and "`errors`" in after
