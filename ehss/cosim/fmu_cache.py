"""Each distinct FMU extracted once per process, by content hash, and reused by every run.

An FMU's binary (the status shim and pythonfmu's library behind it) is loaded from the folder it
was extracted to, and pythonfmu's library cannot be unloaded. Extracting anew for every run
mapped another copy of it each time: +0.66 MB and +26 memory mappings per run, which a
long-lived worker would run into the kernel's limit of mappings with (docs/performance.md,
"Memory over many runs"). Here one folder per distinct FMU content serves every run of the
process; the folders live under one temporary folder removed when the process exits. A forked
child starts a cache of its own (its parent removes the parent's at its exit).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import threading
from pathlib import Path

from ehss.cosim.ssp import safe_extract

_LOCK = threading.Lock()
_FOLDERS: dict[str, Path] = {}  # content hash -> extraction folder
_ROOT: tuple[int, Path] | None = None  # (the process that made it, the folder)


def content_hash(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _remove(pid: int, folder: Path) -> None:
    if os.getpid() == pid:
        shutil.rmtree(folder, ignore_errors=True)


def discard() -> None:
    """Remove this process's extractions now: for a process about to leave with ``os._exit``,
    which runs no exit handler (a pool worker whose sweep died)."""
    global _ROOT
    with _LOCK:
        if _ROOT is not None:
            _remove(*_ROOT)
        _ROOT = None
        _FOLDERS.clear()


def _root() -> Path:
    global _ROOT
    if _ROOT is None or _ROOT[0] != os.getpid():
        _FOLDERS.clear()
        folder = Path(tempfile.mkdtemp(prefix="ehss_fmus_"))
        _ROOT = (os.getpid(), folder)
        atexit.register(_remove, os.getpid(), folder)
    return _ROOT[1]


def extracted(fmu: Path) -> Path:
    """The folder ``fmu`` (a zip) is extracted to, the same one for every FMU of the same bytes
    in this process. Unpacked with ``ehss.cosim.ssp.safe_extract`` (raises ``SspError`` for an
    archive that could write elsewhere)."""
    fmu = Path(fmu)
    digest = content_hash(fmu)
    with _LOCK:
        root = _root()
        folder = _FOLDERS.get(digest)
        if folder is not None and folder.is_dir():
            return folder
        folder = root / f"{fmu.stem}_{digest[:16]}"
        partial = root / f".{folder.name}.part"
        shutil.rmtree(partial, ignore_errors=True)
        shutil.rmtree(folder, ignore_errors=True)
        try:
            partial.mkdir()
            safe_extract(fmu, partial)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise
        partial.rename(folder)
        _FOLDERS[digest] = folder
        return folder
