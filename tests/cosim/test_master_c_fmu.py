"""The master runs an FMU that is not ours: a plain C FMI 2.0 co-simulation FMU (no pythonfmu,
no status shim, tests/cosim/c_fmu/TinyCPlant.c) in the tiny loop's place of the plant, in both
orders, through the step loop's calls without fmpy's argtypes. The FMU checks its component
and counts, so a wrongly typed argument would be fmi2Error, not a lucky pass."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from ehss.cosim.master import simulate_ssp
from ehss.cosim.ssp import Connector
from ehss.cosim.ssp_write import pack_ssp
from tests.cosim.conftest import NOMINAL_CTRL, H, recurrence, tiny_system

N = 200
SOURCE = Path(__file__).resolve().parent / "c_fmu" / "TinyCPlant.c"
MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TinyCPlant"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="TinyCPlant" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"
      initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="t_last" valueReference="2" causality="output"
      variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2"/><Unknown index="3"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


@pytest.fixture(scope="module")
def c_loop(tmp_path_factory: pytest.TempPathFactory, tiny_fmus: dict[str, Path]) -> Path:
    """The tiny loop's SSP with the C plant."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("c_fmu")
    library = folder / f"TinyCPlant{fmpy.sharedLibraryExtension}"
    include = Path(fmpy.__file__).parent / "c-code"
    cmd = [compiler, "-shared", "-fPIC", "-O2", f"-I{include}", "-o", str(library), str(SOURCE)]
    subprocess.run([*cmd, "-lm"], check=True, capture_output=True)
    fmu = folder / "TinyCPlant.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        z.write(library, f"binaries/{fmpy.platform}/{library.name}")
    system = tiny_system(ctrl_sets={"nominal": NOMINAL_CTRL}, stop=N * H)
    ctrl, plant = system.components
    plant = dataclasses.replace(
        plant,
        source="resources/TinyCPlant.fmu",
        connectors=(*plant.connectors, Connector("t_last", "output", "Real")),
    )
    system = dataclasses.replace(system, components=(ctrl, plant))
    return pack_ssp(system, {"ctrl": tiny_fmus["ctrl"], "plant": fmu}, folder / "c_loop.ssp")


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_the_master_runs_a_plain_c_fmu(c_loop: Path, order: str) -> None:
    result = simulate_ssp(c_loop, quiet=True, order=order)
    y, u = recurrence(N, order)
    np.testing.assert_allclose(result["plant.y"], y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["ctrl.u"], u, rtol=0, atol=1e-12)
    # each step's currentCommunicationPoint reached the FMU as the double t0 + k h
    assert list(result["plant.t_last"][1:]) == [k * H for k in range(N - 1)]
