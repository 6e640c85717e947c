"""The README's Python example runs as written, on the photo the package bundles, and says what it promises: the
shipped ``common`` model reads a thumbs-up as ``thumb_up`` (the README used to show only the ASL rule recogniser,
on a ``clip.mp4`` nobody has)."""
from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", README.read_text(encoding="utf-8"), re.S | re.M)


def test_the_readme_has_one_python_example_and_it_uses_the_shipped_model():
    blocks = _python_blocks()
    assert len(blocks) == 1, f"{len(blocks)} python blocks in README.md"
    code = blocks[0]
    assert 'load_static_model("common")' in code
    assert "media_path(" in code          # runs on bundled data, not on a file the reader does not have


def test_the_readme_python_example_runs_and_reads_a_thumbs_up():
    code = _python_blocks()[0]
    ns: dict = {"__name__": "readme_example"}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, f"{README}:python-example", "exec"), ns)
    assert ns["gestures"].tolist() == ["thumb_up"]
    promised = re.search(r"print\(gestures\)\s+# (.+)", code).group(1)   # the output the README shows
    assert out.getvalue().strip() == promised == "['thumb_up']"
    assert 0.5 < float(ns["probability"][0]) <= 1.0
    assert ns["angles"].shape == (1, 15) and ns["states"].shape == (1, 5)
    assert np.isin(ns["states"], (0, 1, 2)).all()
    assert len(ns["letters"]) == 1
