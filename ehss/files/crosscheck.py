"""CSV files in the FMI cross-check style: a quoted header, ``time`` first, one row per sample.

The one reader and writer of the host side's result, reference and input files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ehss.files.atomic import write_text


def csv_text(names: Sequence[str], data: np.ndarray, digits: int | None = None) -> str:
    """The CSV of ``data`` (one column per name): ``digits`` significant digits, or None for
    the shortest text that reads back as the same double (``repr``)."""
    text = repr if digits is None else (lambda x: f"{x:.{digits}g}")
    lines = [",".join(f'"{n}"' for n in names)]
    lines += [",".join(text(float(x)) for x in row) for row in np.asarray(data, float).tolist()]
    return "\n".join(lines) + "\n"


def write_csv(target: Path, columns: Mapping[str, np.ndarray], digits: int | None = None) -> Path:
    """``columns`` (name -> samples, ``time`` first) as a cross-check CSV, atomically."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    return write_text(csv_text(names, data, digits), Path(target))


def read_csv(path: Path) -> np.ndarray:
    """A cross-check CSV as a structured array (fmpy's reader: one field per column)."""
    from fmpy.util import read_csv as fmpy_read_csv

    return fmpy_read_csv(str(path))
