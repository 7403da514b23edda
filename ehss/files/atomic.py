"""Atomic file replacement: write beside the target, then rename onto it; the one text and JSON
writer of the host side."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """A temporary path beside ``target``; renamed onto it (with the permissions a new file
    gets) when the block completes, removed when it raises. ``target`` is therefore always
    either its old content or the complete new one, never a partly written file."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(text: str, target: Path) -> Path:
    """``text`` into ``target`` (UTF-8, ``\\n`` line ends), atomically and synced to disk."""
    target = Path(target)
    with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    return target


def write_json(doc: Any, target: Path) -> Path:
    """``doc`` as indented JSON with a final newline, atomically (``write_text``)."""
    return write_text(json.dumps(doc, indent=2) + "\n", target)
