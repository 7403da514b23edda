"""The docs hold together: the generated parameter reference is up to date with the parameter
tables, and every relative link and anchor in docs/*.md and README.md resolves."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ehss.components.docgen import DOC, render

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
EXPLICIT_ANCHOR = re.compile(r"<a\s+(?:id|name)=\"([^\"]+)\"")


def test_parameters_doc_matches_the_tables() -> None:
    assert DOC.read_text() == render(), (
        "run `python -m ehss.components.docgen` and commit docs/parameters.md"
    )


def _prose(text: str) -> list[str]:
    """The lines of a Markdown page outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (word characters, hyphens
    and spaces kept), spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a page defines: its headings' (repeats numbered -1, -2, ... as GitHub
    does) and explicit ``<a id="...">``."""
    found: set[str] = set()
    seen: dict[str, int] = {}
    for line in _prose(text):
        found.update(EXPLICIT_ANCHOR.findall(line))
        match = HEADING.match(line)
        if match:
            base = slug(match.group(2))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f"{base}-{count}")
    return found


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` whose file or anchor does not exist."""
    broken = []
    for line in _prose(page.read_text(encoding="utf-8")):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            path_part, _, anchor = target.partition("#")
            dest = (page.parent / path_part).resolve() if path_part else page
            if not dest.exists():
                broken.append(f"{target}: no file {path_part}")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest.read_text("utf-8")):
                broken.append(f"{target}: no heading with anchor #{anchor} in {dest.name}")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_and_anchor_resolves(page: Path) -> None:
    assert broken_links(page) == []


def test_the_link_check_finds_a_missing_file_and_a_missing_anchor(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text(
        "# Title\n\n## A heading: with `code`\n\n## Twice\n## Twice\n"
    )
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](other.md#a-heading-with-code) [ok](other.md#twice-1) [ok](#here)\n"
        "# Here\n"
        "[file](missing.md) [anchor](other.md#no-such-heading) [web](https://example.org/x)\n"
        "```\n[in code](ignored.md)\n```\n"
    )
    broken = broken_links(page)
    assert len(broken) == 2, broken
    assert broken[0].startswith("missing.md: no file")
    assert broken[1].startswith("other.md#no-such-heading: no heading")
