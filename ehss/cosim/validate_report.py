"""Reports of ``ehss validate`` for CI systems: JUnit XML (one test case per variable), JSON,
and a plot of reference, result and band for each failing variable."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from ehss.cosim.validate import VariableCheck
from ehss.files import atomic
from ehss.files.atomic import atomic_path


def summary(fmu: str, checks: Sequence[VariableCheck]) -> dict:
    """The report as plain data: the verdict and one entry per variable."""
    return {
        "fmu": fmu,
        "passed": all(c.passed for c in checks),
        "failures": sum(not c.passed for c in checks),
        "variables": [c.as_dict() for c in checks],
    }


def write_json(path: Path, fmu: str, checks: Sequence[VariableCheck]) -> Path:
    return atomic.write_json(summary(fmu, checks), Path(path))


def _message(c: VariableCheck) -> str:
    return (
        f"max |error| {c.max_error:.6g} at t = {c.time:.6g} s, band +-{c.band:.6g} there "
        f"(atol {c.atol:.6g}, rtol {c.rtol:.6g}, time tolerance {c.time_tolerance:.6g} s); "
        f"{100 * c.outside:.2f} % of {c.samples} samples outside"
    )


def write_junit(path: Path, fmu: str, checks: Sequence[VariableCheck]) -> Path:
    """JUnit XML: a test suite named after the FMU, one test case per variable with its max
    error, the time of it and the band there as properties (and in the failure message)."""
    model = Path(fmu).stem
    failures = sum(not c.passed for c in checks)
    suites = ET.Element("testsuites", tests=str(len(checks)), failures=str(failures))
    suite = ET.SubElement(
        suites,
        "testsuite",
        name=f"ehss validate {fmu}",
        tests=str(len(checks)),
        failures=str(failures),
        errors="0",
    )
    for c in checks:
        case = ET.SubElement(suite, "testcase", classname=model, name=c.name, time="0")
        props = ET.SubElement(case, "properties")
        keys = ("max_error", "time", "band", "atol", "rtol", "time_tolerance", "outside", "samples")
        for key in keys:
            ET.SubElement(props, "property", name=key, value=repr(float(getattr(c, key))))
        if not c.passed:
            ET.SubElement(case, "failure", message=_message(c), type="OutsideBand")
        ET.SubElement(case, "system-out").text = _message(c)
    ET.indent(suites)
    with atomic_path(path) as tmp:
        ET.ElementTree(suites).write(tmp, encoding="utf-8", xml_declaration=True)
    return Path(path)


def write_plots(folder: Path, model: str, checks: Sequence[VariableCheck]) -> list[Path]:
    """``<model>_<variable>.png`` for each failing variable: reference with its band and the
    result above, the error against the band below."""
    failing = [c for c in checks if not c.passed and c.series]
    if not failing:
        return []
    from ehss.files.plots import plt

    written = []
    folder.mkdir(parents=True, exist_ok=True)
    for c in failing:
        s = c.series
        fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
        top.fill_between(
            s["time"], s["reference"] - s["band"], s["reference"] + s["band"],
            color="tab:green", alpha=0.3, lw=0, label="band",
        )  # fmt: skip
        top.plot(s["time"], s["reference"], color="tab:green", lw=1.0, label="reference")
        top.plot(s["time"], s["result"], color="tab:red", lw=0.8, ls="--", label="result")
        top.set_ylabel(c.name)
        top.legend(loc="best", fontsize=8)
        top.set_title(f"{model}: {c.name} FAIL\n{_message(c)}", fontsize=8)
        bottom.plot(s["time"], abs(s["result"] - s["reference"]), lw=0.8, label="|error|")
        bottom.plot(s["time"], s["band"], color="tab:green", lw=1.0, label="band")
        bottom.set_yscale("symlog", linthresh=max(float(s["band"].max()), 1e-300))
        bottom.set_xlabel("time [s]")
        bottom.set_ylabel("|error|")
        bottom.legend(loc="best", fontsize=8)
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        png = folder / f"{model}_{c.name}.png"
        with atomic_path(png) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
        written.append(png)
    return written
