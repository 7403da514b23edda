"""Write a run's results: CSV (FMI cross-check style), metrics JSON, and a PNG of the loop.

Every file is written to a temporary file beside its target and renamed onto it, so a target
is either absent, an earlier complete file, or the new complete one; never a truncated file. A
run that stopped early (an FMU error, Ctrl-C) is written as ``<name>.incomplete.csv`` and
``<name>.incomplete.json`` with ``"complete": false``, the time reached and the error, so it
cannot be taken for a complete run.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ehss.cosim.master import Result
from ehss.files import atomic, crosscheck
from ehss.files.atomic import write_text
from ehss.files.crosscheck import csv_text
from ehss.files.names import check_plain_name
from ehss.studies.metrics import tracking_metrics


def write_csv(result: Result, target: Path) -> Path:
    """CSV in the FMI cross-check style: quoted header, ``time`` first, full precision."""
    data = np.column_stack([result.time, result.values])
    return write_text(csv_text(("time", *result.names), data), Path(target))


def read_csv(path: Path) -> tuple[tuple[str, ...], np.ndarray]:
    """(column names, values) of a CSV written by ``write_csv``."""
    table = np.atleast_1d(crosscheck.read_csv(path))
    names = tuple(table.dtype.names or ())
    return names, np.column_stack([table[n] for n in names])


def _component_with(result: Result, *variables: str) -> str | None:
    """The one component that has all ``variables`` recorded, or None."""
    comps = {n.partition(".")[0] for n in result.names}
    found = [c for c in comps if all(f"{c}.{v}" in result for v in variables)]
    return found[0] if len(found) == 1 else None


def loop_metrics(result: Result) -> dict[str, float] | None:
    """Eqs. (62)-(64) and the control-input figures (ehss.studies.metrics.tracking_metrics) from the
    recorded ``e1`` and ``u`` of the one component that has both (the controller), or None."""
    comp = _component_with(result, "e1", "u")
    if comp is None or len(result.time) == 0:
        return None
    return tracking_metrics(result[f"{comp}.e1"], result[f"{comp}.u"])


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def summary(result: Result) -> dict[str, Any]:
    """The JSON document of a run: completeness, metrics, wall time, settings."""
    return _jsonable(
        {
            "complete": result.complete,
            "time_reached": result.time_reached,
            "error": result.error,
            "rows": len(result.time),
            "metrics": loop_metrics(result),
            "wall_time_s": result.wall_time,
            "settings": result.settings,
        }
    )


def write_json(result: Result, target: Path) -> Path:
    """The ``summary`` of a run as JSON."""
    doc = summary(result)
    return atomic.write_json(doc, Path(target))


def plot_loop(result: Result, target: Path) -> Path | None:
    """PNG of tracking (theta vs theta_ref), error e1 and control input u, when recorded."""
    ctrl = _component_with(result, "theta_ref", "e1", "u")
    if ctrl is None:
        return None
    plant = _component_with(result, "theta")
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    t = result.time
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    try:
        axes[0].plot(t, result[f"{ctrl}.theta_ref"], label="theta_ref")
        if plant is not None:
            axes[0].plot(t, result[f"{plant}.theta"], "--", label="theta")
        axes[0].set_ylabel("position [rad]")
        axes[0].legend(loc="upper right")
        axes[1].plot(t, np.degrees(result[f"{ctrl}.e1"]))
        axes[1].set_ylabel("e1 [deg]")
        axes[2].plot(t, result[f"{ctrl}.u"])
        axes[2].set_ylabel("u [V]")
        axes[2].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
        fig.suptitle(str(result.settings.get("system", "")))
        fig.tight_layout()
        with atomic.atomic_path(Path(target)) as tmp:
            fig.savefig(tmp, format="png", dpi=100)
    finally:
        plt.close(fig)
    return Path(target)


def write_run(result: Result, out_dir: Path, name: str) -> list[Path]:
    """Write ``<name>.csv``, ``<name>.json`` and ``<name>.png`` of a complete run (removing an
    older ``<name>.incomplete.*``), or ``<name>.incomplete.csv``/``.json`` of one that stopped
    early (removing an older complete ``<name>.*`` first, so no earlier complete run ever stands
    beside the newer incomplete one); returns the files written. ``name`` must be a plain file
    name: nothing is written outside ``out_dir``."""
    check_plain_name(name, "run name")
    out_dir = Path(out_dir)
    if not result.complete:
        for suffix in (".json", ".csv", ".png"):  # the JSON first: it is what says complete
            (out_dir / f"{name}{suffix}").unlink(missing_ok=True)
        return [
            write_csv(result, out_dir / f"{name}.incomplete.csv"),
            write_json(result, out_dir / f"{name}.incomplete.json"),
        ]
    written = [
        write_csv(result, out_dir / f"{name}.csv"),
        write_json(result, out_dir / f"{name}.json"),
    ]
    png = plot_loop(result, out_dir / f"{name}.png")
    if png is not None:
        written.append(png)
    for suffix in (".csv", ".json"):
        (out_dir / f"{name}.incomplete{suffix}").unlink(missing_ok=True)
    return written
