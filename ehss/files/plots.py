"""Plots of recorded results (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_csv_columns(csv: Path | str, png: Path | str) -> Path:
    """Every column of a result CSV (first column ``time``, quoted header) against time,
    one panel each."""
    data = np.genfromtxt(csv, delimiter=",", names=True, deletechars="")
    names = [n for n in data.dtype.names if n != "time"]
    if not names:
        raise ValueError(f"{csv}: no columns besides time")
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.8 * len(names) + 1))
    for ax, name in zip(np.atleast_1d(axes), names, strict=True):
        ax.plot(data["time"], data[name], lw=1.0)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return Path(png)
