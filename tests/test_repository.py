"""The repository stands alone: no tracked file refers to a file outside it or to a path of a
development machine, and none narrates how the project was developed (numbered sessions or
rounds of work, issue numbers, "the default until ...")."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()

# (what it is, pattern); a doc that needs the paper cites it by title, journal and DOI
FORBIDDEN = (
    ("a file outside the repository", re.compile(r"\.\./shared|\b(DESIGN|STYLE|paper)\.md\b")),
    ("a machine path", re.compile(r"(?<![\w.])/(work|home|Users)/")),
    ("a temporary path", re.compile(r"(?<![\w.])/tmp/")),
    ("development history", re.compile(r"\bsessions? \d|\bthe lead\b|\bdefault until\b", re.I)),
    (
        "development history",
        re.compile(
            r"\b(this|that|first|previous|earlier|next|last) round\b|\brounds? of work", re.I
        ),
    ),
    ("an issue number", re.compile(r"\bissues?[- ]#?\d+\b|\bthe issue's\b", re.I)),
)
# files that name such a path on purpose: tests that an absolute path is refused
ALLOWED = {
    ("tests/cosim/test_hostile_files.py", "a temporary path"),
    ("tests/test_sweep_safety.py", "a temporary path"),
}


def offences(text: str) -> list[tuple[int, str, str]]:
    """(line number, what, the line) of every forbidden reference in ``text``."""
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        for what, pattern in FORBIDDEN:
            if pattern.search(line):
                found.append((number, what, line.strip()))
    return found


def tracked_texts() -> list[tuple[str, str]]:
    """(path, text) of every tracked text file (binary files left out)."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    texts = []
    for name in listed.decode().split("\0"):
        path = ROOT / name
        if not name or name == SELF or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data:
            continue
        try:
            texts.append((name, data.decode("utf-8")))
        except UnicodeDecodeError:
            continue
    return texts


def test_no_tracked_file_refers_outside_the_repository_or_to_its_history() -> None:
    bad = [
        f"{name}:{number}: {what}: {line[:120]}"
        for name, text in tracked_texts()
        for number, what, line in offences(text)
        if (name, what) not in ALLOWED
    ]
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize(
    "line",
    [
        "Equation numbers are the paper's (`../shared/paper.md`).",
        "the Gauss-Seidel loop of DESIGN.md",
        "written to /work/main/fmus",
        "cache in /home/someone/.cache",
        "out = Path('/tmp/run.csv')",
        "measured in session 2",
        "tried this round and not adopted",
        "the lead's point 2",
        "the plain estimator (the default until May)",
        "issue 16's target",
        "the issue-8 JSON schema",
    ],
)
def test_the_check_flags_each_kind_of_reference(line: str) -> None:
    assert offences(f"fine line\n{line}\n")[0][0] == 2


@pytest.mark.parametrize(
    "line",
    [
        "Applied Sciences 12(2), 794, DOI 10.3390/app12020794",
        "see docs/deviations.md and docs/studies.md",
        "rel_tol rounds the step; round(x) is fine; a round trip",
        "pytest's scope='session' fixture",
        "numbers/work/ratio",
    ],
)
def test_the_check_passes_ordinary_lines(line: str) -> None:
    assert offences(line) == []
