"""The generated parameter reference is up to date with the parameter tables."""

from __future__ import annotations

from ehss.components.docgen import DOC, render


def test_parameters_doc_matches_the_tables() -> None:
    assert DOC.read_text() == render(), (
        "run `python -m ehss.components.docgen` and commit docs/parameters.md"
    )
