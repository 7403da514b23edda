"""One catalogue (ehss.components.catalogue): every list of FMUs, controllers and labels is derived
from it. A throwaway fifth controller, declared by its core, its slave and one catalogue entry,
is built, packaged, simulated and found in every list; no other module names the controllers."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

from ehss.components import catalogue

ROOT = Path(__file__).resolve().parents[1]
# the paper's printed figures and ranking of its four controllers (Tables 3-4, section 5.2):
# facts about the paper, not a list that a new controller joins
PAPER_DATA = {"ehss/studies/report.py"}

CORE = '''
"""A proportional controller: the PID law of controller_fmu.pid with Ki = Kd = 0."""

from controller_fmu.pid import PID_PARAMETERS, PidController
from fmu_support.params import with_defaults

P_PARAMETERS = with_defaults(PID_PARAMETERS, {"Ki": 0.0, "Kd": 0.0})


class PController(PidController):
    def __init__(self, **overrides: float) -> None:
        super().__init__(**({"Ki": 0.0, "Kd": 0.0} | overrides))
'''
SLAVE = '''
"""The proportional controller's slave."""

from controller_fmu.slaves import E1, OMEGA_EST, THETA_REF, ControllerSlave

from .core import P_PARAMETERS, PController


class PControllerSlave(ControllerSlave):
    MODEL_IDENTIFIER = "PController"
    description = "Proportional controller"
    CORE = PController
    PARAMETERS = P_PARAMETERS
    DIAGNOSTICS = (THETA_REF, E1, OMEGA_EST)
'''
# the catalogue entry, then every consumer of the catalogue, in a fresh interpreter
PROBE = """
import json, sys
from pathlib import Path

folder = Path(sys.argv[1])
sys.path.insert(0, str(folder))
from ehss.components import catalogue

P = catalogue.Model(
    name="p",
    model_identifier="PController",
    slave="p_fmu.slave:PControllerSlave",
    core="p_fmu.core:PController",
    packages=(*catalogue.CONTROLLER_PACKAGES, folder / "p_fmu"),
    label="P (proportional)",
    short="P",
    reference_loop="p_slow",
    in_paper=False,
)
catalogue.CONTROLLERS = (*catalogue.CONTROLLERS, P)

from ehss.components import build, docgen, packages, reference
from ehss.cosim.master import simulate_ssp
from ehss.studies import bench, report, reproduce, sweep_report
from ehss.studies.sweep_spec import parse_spec
from tests import slaves

out = folder / "fmus"
shim = build.compile_shim(folder / "shim.so")
for spec in build.FMUS:
    if spec.model_identifier in ("EhssPlant", "PController"):
        build.build_fmu(spec, out, shim)
made = packages.build_packages(out)
table = packages.load_table()
run = simulate_ssp(out / "p_slow.ssp", stop=0.5, quiet=True)
doc = {"name": "p", "loops": ["p"], "scenarios": ["slow"], "samples": 1, "seed": 1, "stop": 0.1}
spec = parse_spec(doc, table["controllers"], table["scenarios"])
print(json.dumps({
    "fmus": [s.model_identifier for s in build.FMUS],
    "doc": "## PController" in docgen.render(),
    "reference": reference.LOOPS.get("PController", [None])[0],
    "packages": sorted(p.name for p in made.built),
    "controllers": table["controllers"].get("p"),
    "theta_end": float(run["plant.theta"][-1]),
    "u_peak": float(abs(run["ctrl.u"]).max()),
    "reproduce": list(reproduce.CONTROLLERS),
    "report": report.LABELS.get("p"),
    "sweep_label": sweep_report.LABELS.get("p"),
    "sweep_loops": list(spec.loops),
    "bench": "p" in bench.LOOPS,
    "bench_core": type(bench._controller_core("p")).__name__,
    "slaves": [s.__name__ for s in slaves.SLAVES],
}))
"""


def test_a_fifth_controller_is_its_core_its_slave_and_one_entry(tmp_path: Path) -> None:
    package = tmp_path / "p_fmu"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "core.py").write_text(textwrap.dedent(CORE))
    (package / "slave.py").write_text(textwrap.dedent(SLAVE))
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["fmus"][-1] == "PController" and len(got["fmus"]) == 6
    assert got["doc"] and got["reference"] == "p_slow"
    assert got["packages"] == ["p_fast.ssp", "p_slow.ssp"]  # the others' FMUs are not built here
    assert got["controllers"] == "PController"
    assert got["u_peak"] > 0.0 and abs(got["theta_end"]) < 1.0  # it drives the plant, stably
    assert got["reproduce"] == list(catalogue.names(paper_only=True))  # not one of the paper's
    assert (got["report"], got["sweep_label"], got["sweep_loops"]) == (
        "P (proportional)",
        "P",
        ["p"],
    )
    assert got["bench"] and got["bench_core"] == "PController"
    assert got["slaves"][-1] == "PControllerSlave"


def _strings(path: Path) -> set[str]:
    if path.suffix == ".py":
        tree = ast.parse(path.read_text(encoding="utf-8"))
        return {
            n.value
            for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str)
        }
    return set(path.read_text(encoding="utf-8").replace('"', " ").replace("=", " ").split())


def test_no_other_module_lists_the_controllers() -> None:
    """A list of every controller (by loop name or model identifier) anywhere but the catalogue
    is a list a new controller would have to be added to."""
    names = set(catalogue.names())
    models = {c.model_identifier for c in catalogue.CONTROLLERS}
    files = [
        *(ROOT / "ehss").rglob("*.py"),
        ROOT / "ssp" / "packages.toml",
        ROOT / "tests" / "slaves.py",
    ]
    listing = {
        p.relative_to(ROOT).as_posix()
        for p in files
        if p.name != "catalogue.py" and (names <= _strings(p) or models <= _strings(p))
    }
    assert listing == PAPER_DATA
    assert names <= _strings(ROOT / "ehss" / "components" / "catalogue.py")  # the check sees them
