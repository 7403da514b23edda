"""``import ehss`` gives the public API that README documents, lazily."""

from __future__ import annotations

import subprocess
import sys

import pytest

import ehss


def test_the_public_names_are_the_modules_objects() -> None:
    from ehss.cosim import master, ssp, validate

    assert ehss.simulate_ssp is master.simulate_ssp
    assert ehss.Result is master.Result
    assert ehss.SimulationError is master.SimulationError
    assert ehss.open_ssp is ssp.open_ssp
    assert ehss.SspError is ssp.SspError
    assert ehss.validate_fmu is validate.validate_fmu
    assert set(ehss.__all__) <= set(dir(ehss))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = ehss.nope


def test_import_ehss_loads_no_fmi_library() -> None:
    code = "import sys, ehss; print('fmpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
