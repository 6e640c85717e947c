"""Every relative link of README.md and docs/ points at something that exists.

A link is ``[text](target)`` or ``![alt](target)`` (an optional ``"title"`` after the target), a reference
definition ``[name]: target``, or an HTML ``src="..."`` / ``href="..."``; links inside fenced code blocks and
inline code are not links. A relative target must exist inside the repository (a file or a folder); a ``#anchor``
on a Markdown file (or alone, on the same file) must be one of that file's headings as GitHub spells them
(lower case, punctuation dropped, spaces as hyphens, ``-1``, ``-2`` … for repeats) or an explicit ``id`` /
``name``. Links with a scheme (``https:``, ``mailto:``) are not fetched.
"""
from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
_INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1")
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*(<[^>]*>|[^)\s]+)(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
_REFDEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)")
_HTML = re.compile(r"""\b(?:src|href)\s*=\s*["']([^"']+)["']""")
_HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
_HTML_ID = re.compile(r"""\b(?:id|name)\s*=\s*["']([^"']+)["']""")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:|^//")


def prose_lines(text: str) -> list[str]:
    """The lines of a Markdown text with fenced code blocks emptied and inline code blanked (line numbers kept)."""
    out: list[str] = []
    fence: str | None = None
    for line in text.splitlines():
        m = _FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)
            out.append("")
        elif fence is not None:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence) and not line.strip()[len(m.group(1)):]:
                fence = None
            out.append("")
        else:
            out.append(_INLINE_CODE.sub(lambda c: " " * len(c.group(0)), line))
    return out


def links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every link in a Markdown text."""
    found = []
    for n, line in enumerate(prose_lines(text), 1):
        for rx in (_LINK, _REFDEF, _HTML):
            found += [(n, m.group(1).strip("<>")) for m in rx.finditer(line)]
    return found


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: its text without Markdown marks, lower case, punctuation dropped, spaces
    as hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)     # a link in a heading: its text
    text = re.sub(r"<[^>]+>", "", text).replace("`", "").replace("*", "")
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a Markdown text defines: its headings' slugs (repeats numbered) and explicit ids / names."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    raw = text.splitlines()
    for n, line in enumerate(prose_lines(text)):
        m = _HEADING.match(line)
        if m:
            s = slug(_HEADING.match(raw[n]).group(2))               # the heading as written, code spans included
            out.add(s if s not in seen else f"{s}-{seen[s]}")
            seen[s] = seen.get(s, 0) + 1
        out.update(_HTML_ID.findall(line))
    return out


def broken_links(path: Path, root: Path = ROOT) -> list[str]:
    """``FILE:LINE: target (why)`` for each relative link in ``path`` that does not resolve."""
    bad = []
    for n, target in links(path.read_text(encoding="utf-8")):
        if _SCHEME.match(target):
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / unquote(file_part)).resolve() if file_part else path.resolve()
        where = f"{path.relative_to(root)}:{n}: {target}"
        if not dest.is_relative_to(root.resolve()):
            bad.append(f"{where} (outside the repository)")
        elif not dest.exists():
            bad.append(f"{where} (no such file)")
        elif anchor and dest.suffix == ".md" and unquote(anchor) not in anchors(dest.read_text(encoding="utf-8")):
            bad.append(f"{where} (no heading #{anchor} in {dest.relative_to(root.resolve())})")
    return bad


def test_every_relative_link_in_the_docs_resolves():
    assert ROOT / "README.md" in DOCS and ROOT / "docs" / "results.md" in DOCS
    assert ROOT / "docs" / "architecture.md" in DOCS
    n_links = sum(len(links(p.read_text(encoding="utf-8"))) for p in DOCS)
    assert n_links > 100, f"only {n_links} links found: the parser misses some"
    bad = [b for p in DOCS for b in broken_links(p)]
    assert not bad, "links that resolve to nothing:\n" + "\n".join(bad)


def test_the_readme_links_its_pictures_results_and_architecture():
    targets = {t for _, t in links((ROOT / "README.md").read_text(encoding="utf-8"))}
    for t in ("docs/images/side_by_side.png", "docs/images/robots_grid.png", "docs/results.md",
              "docs/architecture.md", "docs/formats.md"):
        assert t in targets, f"README.md does not link {t}"


def test_the_checker_finds_what_is_broken(tmp_path):
    """The checker is not vacuous: each kind of broken link is reported, and nothing else is."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "other.md").write_text("# Other page\n\n## The `common` model (v2)\n\n## Twice\n\n"
                                                "## Twice\n\n<a id=\"here\"></a>\n", encoding="utf-8")
    (tmp_path / "docs" / "pic.png").write_bytes(b"")
    page = tmp_path / "README.md"
    page.write_text(
        "# Top\n"
        "[ok](docs/other.md) ![ok](docs/pic.png) [ok](docs/other.md#the-common-model-v2) [ok](#top)\n"
        "[ok](docs/other.md#twice-1) [ok](docs/other.md#here) [ok](docs/) [web](https://example.com/x.md)\n"
        "[missing](docs/nothing.md)\n"
        "![missing picture](docs/images/gone.png \"a title\")\n"
        "[bad anchor](docs/other.md#no-such-heading) [bad local anchor](#nowhere) [escape](../../etc/passwd)\n"
        "`[in code](docs/nothing.md)`\n"
        "```\n[in a block](docs/nothing.md)\n```\n"
        "[ref]: docs/gone-too.md\n"
        "<img src=\"docs/gone.svg\">\n", encoding="utf-8")
    bad = broken_links(page, tmp_path)
    assert [b.split(": ", 1)[1] for b in bad] == [
        "docs/nothing.md (no such file)",
        "docs/images/gone.png (no such file)",
        "docs/other.md#no-such-heading (no heading #no-such-heading in docs/other.md)",
        "#nowhere (no heading #nowhere in README.md)",
        "../../etc/passwd (outside the repository)",
        "docs/gone-too.md (no such file)",
        "docs/gone.svg (no such file)",
    ], bad
    assert [b.split(":")[1] for b in bad] == ["4", "5", "6", "6", "6", "11", "12"]


@pytest.mark.parametrize("heading, anchor", [
    ("Table 2 analogue: accuracy vs training samples per class",
     "table-2-analogue-accuracy-vs-training-samples-per-class"),
    ("The social robot answers (paper 004, sections 5–6)", "the-social-robot-answers-paper-004-sections-56"),
    ("Mimicry: does the robot follow the person? (`handsyn.robots.mimicry`)",
     "mimicry-does-the-robot-follow-the-person-handsynrobotsmimicry"),
    ("Model files (`.hsm`)", "model-files-hsm"),
    ("Robot -> client", "robot---client"),
    ("snake_case stays", "snake_case-stays"),
])
def test_anchors_are_spelled_as_github_spells_them(heading, anchor):
    assert slug(heading) == anchor
