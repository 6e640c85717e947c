"""Package exports loaded on first use (PEP 562), so importing one light submodule does not load its siblings.

Python runs a package's ``__init__`` before any of its submodules: ``from handsyn.robots.spec import load_robot``
used to import every mapping (scikit-learn, numba, MuJoCo) because ``handsyn/robots/__init__.py`` re-exported
them all. A package that uses :func:`lazy_exports` keeps its public names (``from handsyn.robots import
RobotCommander`` still works, ``__all__`` and ``dir()`` list them) but loads the defining submodule only when a name
is first asked for.

The package spells each re-export twice, on purpose: a ``name -> submodule`` table for the run time, and the same
imports under ``if TYPE_CHECKING:`` for type checkers and for ``tests/test_import_flow.py``, which reads those
imports as the package's edges of the import graph (layering and cycles) and checks that the two spellings and
``__all__`` agree name for name.

Example (a package ``__init__``)::

    from typing import TYPE_CHECKING
    from handsyn.lazy import lazy_exports

    if TYPE_CHECKING:
        from handsyn.robots.spec import RobotSpec, load_robot

    _EXPORTS = {"RobotSpec": "spec", "load_robot": "spec"}
    __all__ = list(_EXPORTS)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose ``exports`` load on first access.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (``"handsyn.robots"``).
    exports : mapping of str to str
        Public name -> the submodule, relative to ``package``, that defines it (``"RobotCommander": "commander"``,
        ``"JointMapping": "mapping"``).

    Returns
    -------
    (__getattr__, __dir__)
        Assign both at the package's top level. ``__getattr__(name)`` imports the submodule, stores the value in
        the package (later lookups are plain attribute reads) and returns it; an unknown name raises
        :class:`AttributeError` as for any module. ``__dir__()`` lists the module's globals and every export.
    """
    table = dict(exports)

    def __getattr__(name: str) -> Any:
        sub = table.get(name)
        if sub is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{sub}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(table))

    return __getattr__, __dir__
