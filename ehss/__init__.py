"""The host side of the EHSS co-simulation components: run SSP packages, validate FMUs, study.

The public API, imported lazily (``import ehss`` loads nothing heavy until a name is used):

- ``simulate_ssp(path, order="gs", stop=..., step=..., record=..., overrides=...) -> Result``:
  one SSP package in our fixed-step master on fmpy (``ehss.cosim.master``);
- ``Result``: the recorded run, ``result["plant.theta"]``, ``result.time`` (numpy arrays);
- ``SimulationError``: what a failing run raises, with a sentence naming the FMU and variable;
- ``open_ssp(path)``: a context manager that extracts a package and yields its ``System``
  (components, connections, parameter sets; ``ehss.cosim.ssp``);
- ``SspError``: a package that cannot be read;
- ``validate_fmu``: an FMU's outputs against its shipped reference results
  (``ehss.cosim.validate``).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "simulate_ssp": "ehss.cosim.master",
    "Result": "ehss.cosim.master",
    "SimulationError": "ehss.cosim.master",
    "open_ssp": "ehss.cosim.ssp",
    "SspError": "ehss.cosim.ssp",
    "validate_fmu": "ehss.cosim.validate",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """PEP 562: the public names, each from its module on first use."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ehss' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
