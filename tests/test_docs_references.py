"""No dangling references: every ``*.md`` document that src/ or the README names exists.

A name resolves when it is a path from the repository root that exists (``docs/robots.md``,
``benchmarks/README.md``), the README or the changelog, or a file pathfollow itself writes
that the results page documents (``report.md``, ``knot-spikes.md``). A bare page name
such as ``robots.md`` does not: written as ``docs/robots.md``, a reader of the source
finds the page from the repository root.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROOT_DOCUMENTS = {"README.md", "CHANGELOG.md"}
# A file name ending in .md, with any folders before it (``out/report.md``).
MD_NAME = re.compile(r"(?<![\w./<>-])((?:[\w.<>-]+/)*[\w.-]+\.md)\b")


def _sources() -> list[Path]:
    return [*sorted((ROOT / "src").rglob("*.py")), ROOT / "README.md"]


def _resolves(name: str, outputs_page: str) -> bool:
    if name in ROOT_DOCUMENTS or (ROOT / name).is_file():
        return True
    # A result file pathfollow writes, bare or in an output folder (``out/report.md``),
    # documented on the results page.
    base = name.rsplit("/", 1)[-1]
    return f"`{base}`" in outputs_page


def dangling_references() -> list[str]:
    """``path:line: name`` for every ``*.md`` name that does not resolve."""
    outputs_page = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    found = []
    for source in _sources():
        text = source.read_text(encoding="utf-8")
        for number, line in enumerate(text.splitlines(), 1):
            for name in MD_NAME.findall(line):
                if not _resolves(name, outputs_page):
                    found.append(f"{source.relative_to(ROOT)}:{number}: {name}")
    return found


def test_every_named_document_exists():
    dangling = dangling_references()
    assert not dangling, "documents named but missing (write docs/<page>.md):\n" + "\n".join(
        dangling
    )


def test_the_rule_itself():
    page = "`report.md` and `knot-spikes.md` are written by pathfollow paper"
    assert _resolves("docs/robots.md", page)
    assert _resolves("benchmarks/README.md", page)
    assert _resolves("README.md", page)
    assert _resolves("out/report.md", page)
    assert _resolves("knot-spikes.md", page)
    assert not _resolves("robots.md", page)  # a docs page, named without its folder
    assert not _resolves("design.md", page)
    assert not _resolves("docs/nowhere.md", page)
    assert MD_NAME.findall("see method.md §2 and docs/robots.md.") == [
        "method.md",
        "docs/robots.md",
    ]
