"""Names that become file or folder names inside an output folder: one plain path component."""

from __future__ import annotations

_FORBIDDEN = ("/", "\\", "\0")


def plain_name_problem(name: str) -> str | None:
    """Why ``name`` is not a plain file name (empty, ``.`` or ``..``, a path separator or a NUL
    in it, which would let it name a place outside its folder), or None when it is one."""
    if not name.strip():
        return "is empty"
    if name in (".", ".."):
        return f"is '{name}', a folder, not a name"
    bad = next((c for c in _FORBIDDEN if c in name), None)
    if bad is not None:
        shown = "NUL" if bad == "\0" else f"'{bad}'"
        return f"holds {shown}: a plain name has no path in it"
    return None


def check_plain_name(name: str, what: str) -> str:
    """``name`` when it is a plain file name, else ValueError with one line naming ``what``."""
    problem = plain_name_problem(name)
    if problem is not None:
        raise ValueError(f"{what} {name!r} {problem}")
    return name
