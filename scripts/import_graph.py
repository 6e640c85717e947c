"""Draw which stage of handsyn imports which, as a Mermaid flowchart, from the source itself.

    python scripts/import_graph.py            # rewrite the drawing in docs/architecture.md
    python scripts/import_graph.py --check    # exit 1 (and say so) when the committed drawing is out of date
    python scripts/import_graph.py --print    # print the drawing, write nothing

Every ``.py`` file under ``src/handsyn`` is parsed with :mod:`ast` (``scripts/import_scan.py``, the scanner the
import-flow test uses too); nothing is imported, so the drawing needs no dependency and sees every import: at
module level, inside functions, under ``if TYPE_CHECKING``, relative ones (resolved against the file's package)
and ``importlib.import_module("handsyn....")`` with a literal name (an f-string by its literal prefix). The stages
and their ranks are read from ``LAYERS`` in ``tests/test_import_flow.py``, the one table of them (the longest
matching module prefix names a module's stage).

The drawing has one node per stage, labelled ``rank · stage``, and an arrow ``A --> B`` when some module of A
imports a module of B. The rank-0 foundation is not drawn (every stage may import it); the text under the drawing
names its modules. A dashed red arrow labelled with a module's name is a private (``_``-prefixed) module imported from
outside its own package, which issue 20 removes. The test checks that the committed drawing
is what this script writes now (``tests/test_import_graph.py``).
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# the scanner the import-flow test uses
from import_scan import all_modules, find_imports, longest_prefix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PKG = SRC / "handsyn"
FLOW_TEST = ROOT / "tests" / "test_import_flow.py"
DOC = ROOT / "docs" / "architecture.md"
BEGIN = "<!-- import-graph: written by scripts/import_graph.py, do not edit by hand -->"
END = "<!-- import-graph end -->"


def read_layers(path: Path = FLOW_TEST) -> dict[str, tuple[int, str]]:
    """``LAYERS`` (module prefix -> (rank, stage)) as written in the import-flow test, read without running it."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in tree.body:
        target = node.target if isinstance(node, ast.AnnAssign) else (
            node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else None)
        if isinstance(target, ast.Name) and target.id == "LAYERS" and node.value is not None:
            return {k: tuple(v) for k, v in ast.literal_eval(node.value).items()}
    raise SystemExit(f"{path}: no literal `LAYERS = {{...}}` found")


def module_imports(pkg: Path = PKG) -> tuple[set[str], set[tuple[str, str]]]:
    """Every module under ``pkg`` and every (importer, imported) pair of handsyn modules among them.

    Returns
    -------
    modules : set of str
        Dotted names of the modules found.
    pairs : set of (str, str)
        Read by :func:`import_scan.find_imports`, the scanner ``tests/test_import_flow.py`` uses too.
    """
    modules = all_modules(pkg)
    return set(modules), {(i.importer, i.target) for i in find_imports(modules)}


def stage_of(module: str, layers: dict[str, tuple[int, str]]) -> tuple[int, str]:
    """(rank, stage) of a module: the longest prefix of it in ``layers``."""
    found = longest_prefix(module, layers)
    if found is None:
        raise SystemExit(f"{module} is in no layer of LAYERS ({FLOW_TEST.relative_to(ROOT)}): add its stage")
    return found


def is_private_from_outside(importer: str, target: str) -> bool:
    """Whether ``target`` is a ``_``-prefixed module imported from outside the package that holds it."""
    *package, last = target.split(".")
    return (last.startswith("_") and not last.startswith("__")
            and not (importer + ".").startswith(".".join(package) + "."))


def stage_edges(modules: set[str], pairs: set[tuple[str, str]], layers: dict[str, tuple[int, str]]
                ) -> tuple[set[tuple[str, str]], dict[tuple[str, str], set[str]]]:
    """Stage-to-stage imports, and the private modules imported across packages (per stage pair)."""
    edges: set[tuple[str, str]] = set()
    private: dict[tuple[str, str], set[str]] = {}
    for importer, target in pairs:
        a, b = stage_of(importer, layers)[1], stage_of(target, layers)[1]
        if is_private_from_outside(importer, target):
            private.setdefault((a, b), set()).add(target.removeprefix("handsyn."))
        elif a != b:
            edges.add((a, b))
    return edges, private


def mermaid(pkg: Path = PKG, layers: dict[str, tuple[int, str]] | None = None) -> str:
    """The Markdown block (between the markers) that draws the stage imports of the source under ``pkg``."""
    layers = read_layers() if layers is None else layers
    modules, pairs = module_imports(pkg)
    edges, private = stage_edges(modules, pairs, layers)
    rank = {stage: r for r, stage in layers.values()}
    foundation = {s for s, r in rank.items() if r == 0}
    drawn = sorted({s for e in edges | set(private) for s in e} - foundation, key=lambda s: (-rank[s], s))
    lines = [BEGIN, "", "```mermaid", "flowchart TD"]
    lines += [f'    s_{s}["{rank[s]} · {s}"]' for s in drawn]     # s_: no stage name can be a Mermaid keyword
    solid = sorted(((a, b) for a, b in edges if b not in foundation), key=lambda e: (-rank[e[0]], e))
    lines += [f"    s_{a} --> s_{b}" for a, b in solid]
    dashed = sorted(private.items(), key=lambda kv: (-rank[kv[0][0]], kv[0]))
    lines += [f"    s_{a} -.->|{', '.join(sorted(mods))}| s_{b}" for (a, b), mods in dashed]
    if dashed:
        first = len(solid)
        ids = ",".join(str(i) for i in range(first, first + len(dashed)))
        lines.append(f"    linkStyle {ids} stroke:#c62828,color:#c62828")
    lines.append("```")
    found_mods = sorted(m.removeprefix("handsyn.") or "handsyn" for m in modules
                        if stage_of(m, layers)[1] in foundation)
    n_private = sum(len(m) for m in private.values())
    lines += ["", f"{len(solid)} arrows between {len(drawn)} stages, "
              + (f"{n_private} private module{'s' * (n_private != 1)} imported from outside "
                 f"{'their' if n_private != 1 else 'its'} package (dashed)" if private
                 else "no private module imported from outside its package")
              + ". Not drawn: the rank-0 foundation, which every stage may import: "
              + ", ".join(f"`{m}`" for m in found_mods) + ".", "", END]
    return "\n".join(lines) + "\n"


def splice(doc: str, block: str) -> str:
    """``doc`` with the text from BEGIN to END (inclusive) replaced by ``block``."""
    start, end = doc.find(BEGIN), doc.find(END)
    if start < 0 or end < start:
        raise SystemExit(f"{DOC.relative_to(ROOT)}: the markers {BEGIN!r} ... {END!r} are missing")
    return doc[:start] + block + doc[end + len(END):].removeprefix("\n")


def committed_block(doc: str) -> str:
    """The drawing as committed in ``doc`` (from BEGIN to END, with END's newline)."""
    start, end = doc.find(BEGIN), doc.find(END)
    return doc[start:end + len(END)] + "\n" if 0 <= start < end else ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="exit 1 when docs/architecture.md is out of date")
    mode.add_argument("--print", action="store_true", help="print the drawing and write nothing")
    args = ap.parse_args(argv)
    block = mermaid()
    if args.print:
        sys.stdout.write(block)
        return 0
    doc = DOC.read_text(encoding="utf-8")
    if args.check:
        if committed_block(doc) != block:
            print(f"{DOC.relative_to(ROOT)}: the import drawing is out of date; run python scripts/import_graph.py",
                  file=sys.stderr)
            return 1
        return 0
    new = splice(doc, block)
    if new != doc:
        DOC.write_text(new, encoding="utf-8")
        print(f"wrote {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
