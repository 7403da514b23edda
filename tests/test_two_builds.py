"""Two builds of one FMU whose code differs run each its own code in one process
(ehss/components/build.py, _entry_script): pythonfmu imports an FMU's entry module by name, and a
name shared by two builds made the second run the first's code."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ehss.components.build import FmuSpec, build_fmu, compile_shim
from tests.fmi_probe import extract, probe

TINY = Path(__file__).resolve().parent / "tiny_fmus"
K_DEFAULT = 'Param("k", "k", "rad/V", 5.0, "static gain")'

ONE_STEP_EACH = """
from pathlib import Path
fmus = []
for folder in sys.argv[1:]:  # both instances alive at once, the first stepped after the second
    md, fmu = load(folder)
    assert instantiate(fmu, (Path(folder) / "resources").as_uri()), MESSAGES
    for name, args in (("fmi2SetupExperiment", (0, 0.0, 0.0, 0, 0.0)),
                       ("fmi2EnterInitializationMode", ()), ("fmi2ExitInitializationMode", ())):
        assert call(fmu, name, *args) == 0, MESSAGES
    fmus.append((md, fmu))
y = []
for md, fmu in reversed(fmus):
    assert call(fmu, "fmi2SetReal", vrs(md, "u"), 1, reals(1.0)) == 0
    assert call(fmu, "fmi2DoStep", 0.0, 0.05, 1) == 0
    out = reals(0.0)
    assert call(fmu, "fmi2GetReal", vrs(md, "y"), 1, out) == 0
    y.insert(0, out[0])
done(y=y)
"""


def _tiny_plant(source: Path, dest: Path, shim: Path) -> Path:
    spec = FmuSpec("TinyPlant", "tiny_fmus.slaves:TinyPlantSlave", ("fmu_support", source))
    return build_fmu(spec, dest, shim)


def test_two_builds_that_differ_run_their_own_code_in_one_process(tmp_path: Path) -> None:
    shim = compile_shim(tmp_path / "shim.so")
    first, second = tmp_path / "first" / "tiny_fmus", tmp_path / "second" / "tiny_fmus"
    shutil.copytree(TINY, first, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(TINY, second, ignore=shutil.ignore_patterns("__pycache__"))
    slaves = second / "slaves.py"
    assert K_DEFAULT in slaves.read_text()
    slaves.write_text(slaves.read_text().replace(K_DEFAULT, K_DEFAULT.replace("5.0", "7.0")))
    folders = [
        extract(_tiny_plant(src, tmp_path / f"fmu_{name}", shim), tmp_path / f"unzip_{name}")
        for name, src in (("first", first), ("second", second))
    ]
    run = probe(ONE_STEP_EACH, *folders)
    assert run.returncode == 0, run.stderr[-2000:]
    y_first, y_second = run["y"]
    # one step of y' = (k u - y) / tau from y = 0, u = 1, h = tau: y = (1 - e^-1) k
    assert y_first == pytest.approx(5.0 * (1.0 - 0.36787944117144233), rel=1e-12)
    assert y_second == pytest.approx(7.0 * (1.0 - 0.36787944117144233), rel=1e-12)
