"""SSP reading and writing: round trip, the minimal-ssp form every host loads, our packages."""

from __future__ import annotations

import math
import shutil
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ehss.components.packages import build_packages, load_table
from ehss.cosim.master import simulate_ssp
from ehss.cosim.ssp import NS, SspError, open_ssp, parse_xml, read_ssd
from ehss.cosim.ssp_write import pack_ssp, ssd_text
from tests.cosim.conftest import NOMINAL_CTRL, NOMINAL_PLANT, tiny_system

DATA = Path(__file__).resolve().parent / "data"


def test_write_pack_read_round_trip_keeps_everything(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    system = tiny_system(
        {"nominal": NOMINAL_PLANT, "other": {"k": 1.0 / 3.0, "tau": 1e-300}},
        {"nominal": {**NOMINAL_CTRL, "multiplier": 4}},
        stop=1.25,
        step=2.5e-4,
    )
    with open_ssp(pack_ssp(system, tiny_fmus, tmp_path / "loop.ssp")) as read:
        assert read.root is not None
        assert replace(read, root=None) == system
        assert read.fmu_path("plant").read_bytes() == tiny_fmus["plant"].read_bytes()


def test_a_package_has_the_minimal_ssp_form(tiny_ssp: Path) -> None:
    with zipfile.ZipFile(tiny_ssp) as zf:
        names = zf.namelist()
        ssd = zf.read("SystemStructure.ssd").decode()
        ssv = zf.read("parameters/plant_nominal.ssv").decode()
    assert names[0] == "SystemStructure.ssd"
    assert {"resources/TinyPlant.fmu", "resources/TinyController.fmu"} <= set(names)
    for prefix in ("ssd", "ssc", "ssv", "osp"):  # bound literally, as libcosim and ecos read them
        assert f'xmlns:{prefix}="{NS[prefix]}"' in ssd
    assert 'version="1.0"' in ssd
    assert ssd.count("<ssd:Connector ") == ssd.count("<ssc:Real/></ssd:Connector>") == 5
    assert '<ssd:ParameterBinding source="parameters/plant_nominal.ssv"/>' in ssd
    assert '<osp:FixedStepAlgorithm baseStepSize="0.001"/>' in ssd
    assert '<ssv:ParameterSet xmlns:ssv="' in ssv and 'name="nominal"' in ssv
    root = parse_xml(ssd.encode(), "ssd")
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert experiment is not None and experiment.get("stopTime") == "0.2"


def test_the_written_ssd_reads_like_the_shared_minimal_example() -> None:
    example = read_ssd(DATA / "minimal-ssp")
    assert [c.name for c in example.components] == ["plant", "ctrl"]
    assert example.component("ctrl").parameter_sets["nominal"][0].value == 3.0  # inline set
    assert example.step_size == 0.001 and example.stop_time == 1.0
    rewritten = ssd_text(example)
    expected = (DATA / "minimal-ssp" / "SystemStructure.ssd").read_text()
    head = expected.split("<ssd:System ")[0]
    assert rewritten.startswith(head)  # same declaration, prefixes, version


def test_the_shared_minimal_example_runs_to_its_documented_result(
    tmp_path: Path, tiny_fmus: dict[str, Path]
) -> None:
    folder = tmp_path / "minimal"
    shutil.copytree(DATA / "minimal-ssp", folder)
    (folder / "resources").mkdir()
    shutil.copyfile(tiny_fmus["plant"], folder / "resources" / "Plant.fmu")
    shutil.copyfile(tiny_fmus["ctrl"], folder / "resources" / "Ctrl.fmu")
    result = simulate_ssp(folder, quiet=True, stop=1.001)
    assert result["plant.y"][-1] == pytest.approx(0.9375, abs=1e-9)  # README: y(1 s) = 0.9375


def test_package_table_holds_the_papers_scenarios_and_disturbances() -> None:
    from controller_fmu.trajectories import SCENARIOS
    from plant_fmu.parameters import PLANT_PARAMETERS

    table = load_table()
    assert set(table["controllers"]) == {"arc", "rbf_smc", "eso_bc", "pid"}
    plant_defaults = {p.name: p.default for p in PLANT_PARAMETERS}
    for name, scenario in table["scenarios"].items():
        assert scenario["ctrl"] == SCENARIOS[name]
        assert scenario["plant"]["c_f"] == 0.0
        for key in ("d1_amplitude", "d2_amplitude", "d_frequency"):
            assert scenario["plant"][key] == plant_defaults[key]
    assert table["scenarios"]["slow"]["ctrl"]["ref_amplitude"] == math.pi / 8


def test_build_packages_skips_a_controller_whose_fmu_is_not_built(tmp_path: Path) -> None:
    (tmp_path / "EhssPlant.fmu").write_bytes(b"")
    report = build_packages(tmp_path)
    assert report.built == []
    assert len(report.skipped) == 4
    assert "arc: skipped, ArcController.fmu not built in" in report.skipped[0]


def test_build_packages_makes_one_checked_package_per_controller_and_scenario(
    fmu_dir: Path, tmp_path: Path
) -> None:
    from controller_fmu.trajectories import SCENARIOS

    report = build_packages(fmu_dir, tmp_path)
    assert report.skipped == []
    assert sorted(p.name for p in report.built) == sorted(
        f"{c}_{s}.ssp" for c in ("arc", "rbf_smc", "eso_bc", "pid") for s in ("slow", "fast")
    )
    with open_ssp(tmp_path / "pid_fast.ssp") as system:
        assert system.parameter_set_names() == ["fast"]
        ctrl = {p.name: p.value for p in system.component("ctrl").parameter_sets["fast"]}
        assert ctrl == SCENARIOS["fast"]
        assert [c.name for c in system.components] == ["ctrl", "plant"]
        assert {str(c) for c in system.connections} == {
            "plant.theta -> ctrl.theta",
            "plant.p_L -> ctrl.p_L",
            "ctrl.u -> plant.u",
            "plant.u_applied -> ctrl.u_applied",
        }


@pytest.mark.parametrize("order", ["gs", "jacobi"])
def test_the_master_equals_the_monolithic_loop_bit_for_bit(
    fmu_dir: Path, tmp_path: Path, order: str
) -> None:
    from controller_fmu.pid import PidController
    from controller_fmu.readback import ReadbackLoop
    from controller_fmu.trajectories import SCENARIOS
    from ehss.components.monolithic import run_closed_loop
    from plant_fmu.model import EhssPlant

    build_packages(fmu_dir, tmp_path)
    result = simulate_ssp(tmp_path / "pid_slow.ssp", stop=0.5, order=order, quiet=True)
    pid = ReadbackLoop(PidController(**SCENARIOS["slow"]), "arx")  # what the FMU runs
    core = run_closed_loop(EhssPlant(c_f=0.0), pid, 0.5, 1e-3, order, readback=True)
    for column, name in (("plant.theta", "theta"), ("plant.p_L", "p_L"), ("ctrl.u", "u")):
        assert np.array_equal(result[column], core[name]), column
    assert np.array_equal(result["ctrl.e1"], core["e1"])


def test_an_unreadable_package_is_one_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"not a zip")
    with pytest.raises(SspError, match="bad.ssp: not a readable zip file"), open_ssp(bad):
        pass


def test_a_package_validates_against_the_ssp_1_0_schemas(tiny_ssp: Path, tmp_path: Path) -> None:
    from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd
    from fmpy.ssp.ssd import read_ssv as fmpy_read_ssv

    fmpy_read_ssd(str(tiny_ssp), validate=True)  # raises on a schema violation
    with zipfile.ZipFile(tiny_ssp) as zf:
        zf.extract("parameters/plant_nominal.ssv", tmp_path)
    fmpy_read_ssv(str(tmp_path / "parameters" / "plant_nominal.ssv"), validate=True)


def test_build_outputs_have_the_usual_permissions(fmu_dir: Path, tmp_path: Path) -> None:
    """FMUs, packages and the reference copies beside them are written 0644 (under umask 022),
    like any new file, not 0600 as the temporary files they are made from."""
    import os
    import stat

    from ehss.components.packages import build_packages

    built = build_packages(fmu_dir, tmp_path).built
    mask = os.umask(0o022)
    os.umask(mask)
    expected = 0o666 & ~mask
    for path in [*fmu_dir.iterdir(), *built]:
        assert stat.S_IMODE(path.stat().st_mode) == expected, path.name
