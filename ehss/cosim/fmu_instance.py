"""One FMU driven through fmpy's FMU2Slave with its log messages captured (tests, benchmarks,
scripts; the master keeps its own hot-path loop)."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from ctypes import byref
from pathlib import Path
from typing import Any

from fmpy import calloc, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from ehss.cosim.fmu_cache import extracted

_DESCRIPTIONS: dict[str, Any] = {}  # extraction folder -> model description


def unpacked(path: Path | str) -> tuple[Any, str]:
    """The model description and extraction folder of an FMU, extracted once per process for
    its content (``ehss.cosim.fmu_cache``), as a host does: pythonfmu's binary cannot be unloaded,
    so a fresh folder per instance would map a new copy of it each time."""
    folder = str(extracted(Path(path)))
    if folder not in _DESCRIPTIONS:
        _DESCRIPTIONS[folder] = read_model_description(folder)
    return _DESCRIPTIONS[folder], folder


_SINKS: dict[int, Callable[[int, str], None]] = {}  # componentEnvironment key -> its sink
_KEYS = itertools.count(1)


def _dispatch(
    environment: int | None, instance: Any, status: int, category: Any, message: bytes
) -> None:
    sink = _SINKS.get(environment or 0)
    if sink is not None:
        sink(status, (message or b"").decode("utf-8", "replace"))


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)  # one C callback for every instance, never freed


def logging_callbacks(sink: Callable[[int, str], None]) -> fmi2CallbackFunctions:
    """fmi2CallbackFunctions whose logger hands each message (status, text) to ``sink``.

    fmpy's logger proxy (``addLoggerProxy``, which formats the variadic message) keeps a single
    Python logger for the whole process, the last one registered: with one logger per instance,
    every FMU's messages went to the instance created last (a failing controller's error
    reached the plant's log). So every instance registers the same dispatcher, and its
    componentEnvironment, which the FMU hands back with each message, is the key of its sink.
    Keep the returned object alive as long as the FMU instance; ``release_logging`` after
    freeing it."""
    key = next(_KEYS)
    _SINKS[key] = sink
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _DISPATCH
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    callbacks.componentEnvironment = key
    addLoggerProxy(byref(callbacks))
    return callbacks


def release_logging(callbacks: fmi2CallbackFunctions) -> None:
    """Forget the sink of ``logging_callbacks`` (after fmi2FreeInstance)."""
    _SINKS.pop(int(callbacks.componentEnvironment or 0), None)


class Instance:
    """An instantiated FMU, its value references by name, and the messages it logged."""

    def __init__(self, path: Path | str, name: str = "instance") -> None:
        self.md, self._unzip = unpacked(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self._callbacks = logging_callbacks(
            lambda status, text: self.messages.append((status, text))
        )
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)

    def initialize(self, **params: float) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in params.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self) -> None:
        try:
            with suppress(FMICallException):  # terminated already (a second one is an error)
                self.fmu.terminate()
        finally:
            self.fmu.freeInstance()
            release_logging(self._callbacks)


@contextmanager
def instance(path: Path, name: str = "instance") -> Iterator[Instance]:
    inst = Instance(path, name)
    try:
        yield inst
    finally:
        inst.close()
