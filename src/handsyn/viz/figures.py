"""Matplotlib figures written headless (Agg) and atomically, for reports and benchmark outputs."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from handsyn.atomic import atomic_path

__all__ = ["pyplot", "save_figure"]


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG to ``path`` (temporary file, then rename) and close it."""
    dest = Path(path)
    try:
        with atomic_path(dest) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        pyplot().close(fig)
    return dest
