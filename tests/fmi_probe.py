"""Low-level FMI calls on one of our FMUs in a child process, so that a crash of the FMU is a
failed test rather than a dead test run.

``probe(script, *args)`` runs ``script`` after a prelude that gives it ``load(folder)`` (an
extracted FMU: its model description and an fmpy FMU2Slave with the library loaded),
``instantiate(fmu, uri, guid=None, kind=CS)`` (fmi2Instantiate with a hand-made resource URI,
the messages logged into ``MESSAGES``), ``call(fmu, name, *args)`` (an FMI function's status as
an int, never an exception) and ``done(**values)`` (what the child hands back, as JSON).
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PRELUDE = """
import json, sys
from ctypes import byref, c_char_p, c_double, c_size_t, c_uint, c_void_p, create_string_buffer
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CoSimulation as CS, fmi2ModelExchange as ME
from ehss.cosim.fmu_instance import logging_callbacks

MESSAGES = []

def load(folder):
    md = read_model_description(folder)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    return md, fmu

def instantiate(fmu, uri, guid=None, kind=CS):
    fmu.callbacks = logging_callbacks(lambda status, text: MESSAGES.append([int(status), text]))
    fmu.component = fmu.dll.fmi2Instantiate(
        b"probe", kind, (guid or fmu.guid).encode(),
        uri.encode() if isinstance(uri, str) else uri, byref(fmu.callbacks), 0, 0)
    return fmu.component

def call(fmu, name, *args):
    return int(getattr(fmu.dll, name)(fmu.component, *args))

def vrs(md, *names):
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    return (c_uint * len(names))(*[by_name[n] for n in names])

def reals(*values):
    return (c_double * len(values))(*values)

def done(**values):
    print("PROBE " + json.dumps(dict(values, messages=MESSAGES)))
    sys.stdout.flush()
"""


@dataclass
class Probe:
    """What the child process did: its exit code and what it handed back with ``done``."""

    returncode: int
    values: dict[str, Any]
    stderr: str

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def messages(self) -> str:
        return " | ".join(text for _, text in self.values.get("messages", []))


def probe(script: str, *args: str | Path) -> Probe:
    """Run ``script`` (with the prelude) in a fresh interpreter; ``sys.argv[1:]`` are ``args``."""
    run = subprocess.run(
        [sys.executable, "-c", PRELUDE + script, *map(str, args)],
        capture_output=True,
        text=True,
    )
    lines = [line for line in run.stdout.splitlines() if line.startswith("PROBE ")]
    values = json.loads(lines[-1][len("PROBE ") :]) if lines else {}
    return Probe(run.returncode, values, run.stderr)


def extract(fmu: Path, folder: Path) -> Path:
    """``fmu`` unpacked into ``folder`` (created); returns the folder."""
    folder.mkdir(parents=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder
