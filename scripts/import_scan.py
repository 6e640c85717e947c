"""Find every import of a handsyn module in the source, by parsing it: the one scanner of the import checks.

``tests/test_import_flow.py`` (the one-way rule, the private-module rule, cycles) and ``scripts/import_graph.py``
(the drawing in docs/architecture.md) both read imports through :func:`find_imports`. Nothing is imported, so the
scan needs no dependency (not even handsyn) and sees every import: at module level, inside functions, under
``if TYPE_CHECKING``, relative ones (resolved against the file's package) and ``importlib.import_module("...")``
with a literal name (an f-string by its literal prefix; the root's lazy ``f"handsyn.{name}"`` names no module).
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Import", "module_name", "all_modules", "resolve_relative", "literal_import_module", "find_imports",
           "longest_prefix"]


@dataclass(frozen=True)
class Import:
    """One import of a handsyn module found in the source."""

    importer: str      # dotted module name of the file
    target: str        # dotted module name imported (a submodule when ``from pkg import submodule``)
    path: Path
    line: int
    text: str          # the statement as written
    in_function: bool
    dynamic: bool = False  # an f-string ``import_module``: some submodule of ``target``, known only at run time

    def where(self, root: Path | None = None) -> str:
        """``path:line: `statement```, the path relative to ``root`` when given."""
        path = self.path.relative_to(root) if root is not None else self.path
        return f"{path}:{self.line}: `{self.text}`"


def longest_prefix(module: str, table: dict[str, Any]) -> Any | None:
    """The value of the longest dotted prefix of ``module`` in ``table`` (``a.b.c``, ``a.b``, ``a``), else None."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in table:
            return table[key]
    return None


def module_name(path: Path, src: Path) -> str:
    """Dotted module name of a source file under ``src`` (a package's ``__init__.py`` names the package)."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def all_modules(pkg: Path) -> dict[str, Path]:
    """Every module of the package directory ``pkg`` (dotted name -> file), sorted by path."""
    return {module_name(p, pkg.parent): p for p in sorted(pkg.rglob("*.py"))}


def resolve_relative(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute name of ``from <level dots><module> import ...`` written in ``importer``."""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def literal_import_module(node: ast.Call) -> tuple[str, bool] | None:
    """The module named by ``importlib.import_module("...")`` and whether it is an f-string's prefix, else None."""
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
    if name != "import_module" or not node.args:
        return None
    arg = node.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value, False
    if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
        prefix = str(arg.values[0].value).rstrip(".")
        return (prefix, True) if prefix != "handsyn" else None  # the root's lazy subpackages name no stage
    return None


def find_imports(modules: dict[str, Path]) -> list[Import]:
    """Every import of ``handsyn`` or a ``handsyn.*`` module in the files of ``modules`` (from :func:`all_modules`).

    ``from pkg import sub`` counts as importing the submodule ``pkg.sub`` when there is one, else ``pkg``.
    """
    found: list[Import] = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        in_function: set[int] = set()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                in_function.update(id(n) for n in ast.walk(fn) if n is not fn)
        for node in ast.walk(tree):
            targets: list[str] = []
            dynamic = False
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = (resolve_relative(mod, is_package, node.level, node.module) if node.level
                        else node.module or "")
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
                targets = subs if len(subs) == len(node.names) else [base, *subs]
            elif isinstance(node, ast.Call):
                named = literal_import_module(node)
                if named:
                    targets, dynamic = [named[0]], named[1]
            for t in targets:
                if t == "handsyn" or t.startswith("handsyn."):
                    found.append(Import(mod, t, path, node.lineno, ast.unparse(node), id(node) in in_function,
                                        dynamic))
    return found
