"""FMI plumbing shared by every slave of this project, written once (as the Reference-FMUs'
``src/``): variables registered from a parameter table with units and descriptions, call-sequence
checks, error reporting with a logged sentence naming the variable, snapped communication times,
and FMU state that includes the core's hidden numpy state.

A slave subclasses ``TableSlave``, sets PARAMETERS / INPUTS / OUTPUTS, and implements
``make_core(params)``, ``advance(t, h)`` and ``publish()``. It never raises into pythonfmu: a
Python exception there is fmi2Fatal and frees the instance, so every entry point catches, logs
the error with fmi2Error, which the status shim (fmu_support/status_shim.c) returns.
"""

from __future__ import annotations

import math
import operator
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from pythonfmu import Fmi2Slave, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

from fmu_support import state as state_codec
from fmu_support.model_description import complete_model_description
from fmu_support.params import Param
from fmu_support.timegrid import snap

_NS = 1_000_000_000

# The log category of the message that tells the status shim to raise a KeyboardInterrupt that
# the slave caught again in the host, once the call has returned (fmu_support/status_shim.c).
INTERRUPT_CATEGORY = "ehssKeyboardInterrupt"
# The log category of the message in which a new slave names itself (its id(), CPython's address
# of the object) to the status shim, which then calls set_real, get_real and do_step itself
# instead of through pythonfmu's generic call path (fmu_support/direct_path.c). The shim keeps
# the message from the host.
DIRECT_PATH_CATEGORY = "ehssDirectPath"


@dataclass(frozen=True)
class Signal:
    """An input or output variable."""

    name: str
    unit: str
    description: str
    start: float = 0.0
    min: float = -math.inf  # an input outside [min, max] is refused (fmi2Error)
    max: float = math.inf


class FmuError(Exception):
    """A condition that makes the current FMI call return fmi2Error, with its message."""


def _drop_repeated_path(folder: str | None) -> None:
    """pythonfmu's binary puts the resources folder at the front of ``sys.path`` at every
    instantiation: keep one entry per folder, so the list does not grow by one per instance."""
    if folder and sys.path.count(folder) > 1:
        sys.path.remove(folder)  # the first occurrence: the one just put in front


class TableSlave(Fmi2Slave):
    """A co-simulation slave over a numerical core, its variables declared by tables."""

    PARAMETERS: ClassVar[tuple[Param, ...]] = ()
    INPUTS: ClassVar[tuple[Signal, ...]] = ()
    OUTPUTS: ClassVar[tuple[Signal, ...]] = ()
    MODEL_IDENTIFIER: ClassVar[str] = ""
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        _drop_repeated_path(self.resources)
        self.modelName = self.MODEL_IDENTIFIER or type(self).__name__
        self.author = "ehss-cosim"
        self.license = "MIT"
        self.version = "0.1.0"
        self._units: dict[str, str] = {}
        self._ranges: dict[str, tuple[float, float]] = {}
        self._parameter_names = {p.name for p in self.PARAMETERS}
        for p in self.PARAMETERS:
            kind = Integer if p.integer else Real
            setattr(self, p.name, int(p.default) if p.integer else float(p.default))
            self._register(
                kind(
                    p.name,
                    causality=Fmi2Causality.parameter,
                    variability=Fmi2Variability.fixed,
                    initial=Fmi2Initial.exact,
                    description=f"{p.description} [{p.symbol}]",
                ),
                p.unit,
            )
        for s in self.INPUTS:
            setattr(self, s.name, float(s.start))
            self._ranges[s.name] = (s.min, s.max)
            self._register(
                Real(
                    s.name,
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous,
                    description=s.description,
                ),
                s.unit,
            )
        for s in self.OUTPUTS:
            setattr(self, s.name, float(s.start))
            self._register(
                Real(
                    s.name,
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    initial=Fmi2Initial.calculated,
                    description=s.description,
                ),
                s.unit,
            )
        big = sys.float_info.max  # finite bounds: an infinity fails the fast path's test too
        self._input_by_vr = {
            v.value_reference: (
                v.name,
                max(self._ranges[v.name][0], -big),
                min(self._ranges[v.name][1], big),
            )
            for v in self.vars.values()
            if v.name in self._ranges
        }
        self._real_names: dict[int, str] = {
            v.value_reference: v.name for v in self.vars.values() if isinstance(v, Real)
        }
        self._fast_tables = (self._input_by_vr, self._real_names)
        # the fast paths' plans for the last value references set and read (from the tables)
        self._set_plan: tuple[list[int], tuple[tuple[str, float, float], ...]] | None = None
        self._get_plan: tuple[list[int], Callable[[Any], tuple]] | None = None
        names = [s.name for s in self.OUTPUTS] * (2 if len(self.OUTPUTS) == 1 else 1)
        self._outputs = operator.attrgetter(*names)  # a tuple of every output's value
        self._failure: str | None = None  # why the state was lost, once a step failed
        self._phase = "instantiated"
        self._rejected: dict[str, str] = {}  # parameter -> why its last setting was refused
        self._next_ns: int | None = None
        self._stop_ns: int | None = None  # a defined stopTime: no step may end after it
        self.core: Any = None
        self.log(str(id(self)), Fmi2Status.ok, DIRECT_PATH_CATEGORY)

    @property
    def current_time(self) -> float:
        """The snapped time the core has reached (the start time before the first step)."""
        return (self._next_ns or 0) / _NS

    def _register(self, var: Any, unit: str) -> None:
        self.register_variable(var)
        self._units[var.name] = unit

    # -- what a slave implements ---------------------------------------------------------

    def make_core(self, params: dict[str, float]) -> Any:
        """Build the numerical core from the parameter values (raise ValueError if invalid)."""
        raise NotImplementedError

    def advance(self, t: float, h: float) -> None:
        """Advance the core over the snapped step [t, t + h] from the current inputs."""
        raise NotImplementedError

    def publish(self) -> None:
        """Copy the core's outputs into the output attributes."""
        raise NotImplementedError

    # -- model description ---------------------------------------------------------------

    def to_xml(self, model_options: dict[str, str] | None = None) -> Any:
        root = super().to_xml(model_options or {})
        return complete_model_description(root, self._units, self._ranges)

    # -- errors ----------------------------------------------------------------------------

    def _fail(
        self, message: str, status: Fmi2Status = Fmi2Status.error, category: str | None = None
    ) -> None:
        # the status shim returns the worst status logged during a call
        self.log(message, status, category)

    def _guarded(self, what: str, action: Callable[[], Any], default: Any = None) -> Any:
        if self._failure is not None and what != "fmi2SetFMUstate":
            self._fail(f"{what}: {self._failure}")
            return default
        try:
            return action()
        except FmuError as err:
            self._fail(f"{what}: {err}")
        except KeyboardInterrupt:
            self._interrupted(what)
        except BaseException as err:  # nothing may reach pythonfmu: it would be fmi2Fatal and
            # pythonfmu frees the Python instance
            self._fail(f"{what}: unexpected {type(err).__name__}: {err}")
        return default

    def _interrupted(self, what: str) -> None:
        """A KeyboardInterrupt inside this call: fmi2Error, and the interrupt is passed on to
        the host (the status shim raises it again once the call has returned)."""
        self._fail(f"{what}: interrupted (KeyboardInterrupt)", category=INTERRUPT_CATEGORY)

    def _lose_state(self, err: BaseException, t0: float) -> bool:
        """A step that raised part-way: the core's state is no longer the one before the step,
        so the instance refuses every call but fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance
        (FMI 2.0, section 2.1.3: after fmi2Error only a stored FMU state or a reset continue)."""
        if isinstance(err, KeyboardInterrupt):
            reason = "interrupted (KeyboardInterrupt)"
        elif isinstance(err, (FmuError, ArithmeticError, ValueError)):
            reason = str(err)
        else:
            reason = f"unexpected {type(err).__name__}: {err}"
        self._phase = "failed"
        self._input_by_vr, self._real_names = {}, {}  # the fast paths now take the checked ones
        self._set_plan = self._get_plan = None
        self._failure = (
            f"{self.modelName} failed in the step from t = {t0!r} s: {reason}; its state is "
            "lost (set a stored FMU state, reset or free the instance)"
        )
        interrupted = isinstance(err, KeyboardInterrupt)
        self._fail(
            f"fmi2DoStep: {self._failure}", category=INTERRUPT_CATEGORY if interrupted else None
        )
        return False

    def _non_finite_output(self) -> str | None:
        """A sentence naming the first output that is not finite, or None."""
        for s in self.OUTPUTS:
            value = getattr(self, s.name)
            if not math.isfinite(value):
                return f"output {s.name} = {value!r} {s.unit} is not finite"
        return None

    # -- FMI entry points -------------------------------------------------------------------

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: Any) -> None:
        def run() -> None:
            if self._phase != "instantiated":
                raise FmuError("fmi2SetupExperiment is only allowed before initialization")
            if not math.isfinite(start_time):
                raise FmuError(f"startTime = {start_time!r} is not finite")
            if stop_time is not None and not stop_time >= start_time:
                raise FmuError(f"stopTime = {stop_time!r} s is before startTime = {start_time!r} s")
            self._next_ns = round(start_time * _NS)
            finite_stop = stop_time is not None and stop_time < math.inf
            self._stop_ns = round(stop_time * _NS) if finite_stop else None

        self._guarded("fmi2SetupExperiment", run)

    def enter_initialization_mode(self) -> None:
        def run() -> None:
            if self._phase != "instantiated":
                raise FmuError("fmi2EnterInitializationMode called twice (Illegal call sequence)")
            self._phase = "initialization"

        self._guarded("fmi2EnterInitializationMode", run)

    def exit_initialization_mode(self) -> None:
        def run() -> None:
            if self._phase != "initialization":
                raise FmuError(
                    "fmi2ExitInitializationMode without fmi2EnterInitializationMode "
                    "(Illegal call sequence)"
                )
            if self._rejected:
                raise FmuError("; ".join(self._rejected.values()))
            params = {p.name: getattr(self, p.name) for p in self.PARAMETERS}
            try:
                self.core = self.make_core(params)
            except ValueError as err:
                raise FmuError(str(err)) from err
            self._check_inputs()
            self.publish()
            message = self._non_finite_output()
            if message:
                raise FmuError(f"{message} at initialization")
            self._phase = "initialized"

        self._guarded("fmi2ExitInitializationMode", run)

    def do_step(self, current_time: float, step_size: float) -> bool:
        # The hot path: a few comparisons, then the core. Inputs were checked when set.
        try:
            start_ns = round(current_time * _NS)
            fast = (
                self._phase == "initialized"
                and start_ns == self._next_ns
                and 0.0 < step_size < math.inf
                and (self._stop_ns is None or current_time + step_size <= self._stop_ns / _NS)
            )
            if fast:
                end_ns = round((current_time + step_size) * _NS)
                t0 = start_ns / _NS
        except KeyboardInterrupt:
            self._interrupted("fmi2DoStep")
            return False
        except BaseException:
            fast = False  # the checked path below says what is wrong
        if not fast:
            interval = self._guarded(
                "fmi2DoStep", lambda: self._step_interval(current_time, step_size)
            )
            if interval is None:
                return False
            t0, end_ns = interval
        return self._step(t0, end_ns)

    def _step(self, t0: float, end_ns: int) -> bool:
        """Advance the core to end_ns and publish; any exception on the way loses the state."""
        try:
            self.advance(t0, end_ns / _NS - t0)
            self._next_ns = end_ns
            self.publish()
            if math.isfinite(sum(self._outputs(self))):
                return True
            message = self._non_finite_output()
            if message is None:  # finite outputs whose sum overflows
                return True
            raise FmuError(message)
        except BaseException as err:
            return self._lose_state(err, t0)

    def _step_interval(self, current_time: float, step_size: float) -> tuple[float, int]:
        """doStep with every check spelled out: the snapped start and the end of a valid step,
        or FmuError explaining what is wrong (nothing is changed before the step starts)."""
        if self._phase != "initialized":
            raise FmuError(
                f"fmi2DoStep in phase '{self._phase}': initialize first (Illegal call sequence)"
            )
        if not (math.isfinite(step_size) and step_size > 0.0):
            raise FmuError(f"communicationStepSize = {step_size!r} must be > 0 and finite")
        if not math.isfinite(current_time):
            raise FmuError(f"currentCommunicationPoint = {current_time!r} is not finite")
        start_ns = round(current_time * _NS)
        if self._next_ns is not None and start_ns != self._next_ns:
            raise FmuError(
                f"currentCommunicationPoint = {current_time!r} s is not the end of the "
                f"last step ({self._next_ns / _NS!r} s)"
            )
        end_ns = round((current_time + step_size) * _NS)
        if self._stop_ns is not None and end_ns > self._stop_ns:
            raise FmuError(
                f"the step to {current_time + step_size!r} s ends after the stopTime "
                f"{self._stop_ns / _NS!r} s given to fmi2SetupExperiment"
            )
        self._check_inputs()
        return snap(current_time), end_ns

    def terminate(self) -> None:
        if self._phase == "terminated":  # (a failed instance may still be terminated)
            self._fail("fmi2Terminate: called twice (Illegal call sequence)")
            return
        self._phase = "terminated"

    def _check_inputs(self) -> None:
        for s in self.INPUTS:
            self._check_input(s.name, getattr(self, s.name))

    def _check_input(self, name: str, value: float) -> None:
        lo, hi = self._ranges[name]
        if not math.isfinite(value):
            raise FmuError(f"input {name} = {value!r} {self._units[name]} is not finite")
        if not lo <= value <= hi:
            unit = self._units[name]
            raise FmuError(f"input {name} = {value!r} {unit} is outside its range [{lo:g}, {hi:g}]")

    # -- variable access ----------------------------------------------------------------------

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        # The hot path: inputs within their range (a NaN fails the comparison), by a plan of
        # the last list of value references (a host sets the same inputs every step); one
        # input without a loop (building a zip costs more than the rest of the call).
        try:
            plan = self._set_plan
            if plan is None or vrs != plan[0]:
                plan = self._set_plan = self._input_plan(vrs)
            entries = plan[1]
            n = len(entries)
            if self._phase != "terminated" and len(values) == n:
                if n == 1:
                    name, lo, hi = entries[0]
                    value = values[0]
                    if lo <= value <= hi:
                        setattr(self, name, value)
                        return
                else:  # set while checked: on a refusal the checked path below sets the
                    # inputs before it again, to the same values, and refuses the same one
                    for (name, lo, hi), value in zip(entries, values, strict=False):
                        if not lo <= value <= hi:
                            break
                        setattr(self, name, value)
                    else:
                        return
        except KeyboardInterrupt:
            self._interrupted("fmi2SetReal")
            return
        except BaseException:  # noqa: S110 - the checked path below reports it
            pass
        self._guarded("fmi2SetReal", lambda: self._set(vrs, values, Real))

    def _input_plan(self, vrs: list[int]) -> tuple[list[int], tuple[tuple[str, float, float], ...]]:
        """Each input's name and bounds for these value references (KeyError unless every
        one is an input of an instance whose state is not lost)."""
        return list(vrs), tuple(self._input_by_vr[vr] for vr in vrs)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._guarded("fmi2SetInteger", lambda: self._set(vrs, values, Integer))

    def _set(self, vrs: list[int], values: list[Any], kind: type) -> None:
        if self._phase == "terminated":
            raise FmuError("a variable set after fmi2Terminate (Illegal call sequence)")
        for vr, value in zip(vrs, values, strict=True):
            var = self.vars.get(vr)
            if not isinstance(var, kind):
                raise FmuError(f"no {kind.__name__} variable has valueReference {vr}")
            if var.name in self._parameter_names:
                if self._phase not in ("instantiated", "initialization"):
                    raise FmuError(
                        f"parameter {var.name} is fixed: it cannot be set after initialization"
                    )
                param = next(p for p in self.PARAMETERS if p.name == var.name)
                message = param.domain_error(value)
                if message:
                    self._rejected[var.name] = message
                    raise FmuError(message)
                self._rejected.pop(var.name, None)
            elif var.name in self._ranges:
                self._check_input(var.name, value)
            else:
                raise FmuError(f"{var.name} is an output: it cannot be set")
            var.setter(value)

    def get_real(self, vrs: list[int]) -> list[float]:
        try:  # the hot path, by a plan of the last list of value references
            plan = self._get_plan
            if plan is None or vrs != plan[0]:
                plan = self._get_plan = self._output_plan(vrs)
            return list(map(float, plan[1](self)))
        except KeyboardInterrupt:
            self._interrupted("fmi2GetReal")
            return [math.nan] * len(vrs)
        except BaseException:  # noqa: S110 - the checked path below reports it
            pass

        def run() -> list[float]:
            out = []
            for vr in vrs:
                var = self.vars.get(vr)
                if not isinstance(var, Real):
                    raise FmuError(f"no Real variable has valueReference {vr}")
                out.append(float(var.getter()))
            return out

        return self._guarded("fmi2GetReal", run, default=[math.nan] * len(vrs))

    def _output_plan(self, vrs: list[int]) -> tuple[list[int], Callable[[Any], tuple]]:
        """A function of the slave giving the values of these value references as a tuple
        (KeyError unless every one is a Real variable of an instance whose state is not lost;
        TypeError for none)."""
        names = [self._real_names[vr] for vr in vrs]
        if len(names) == 1:
            one = operator.attrgetter(names[0])
            return list(vrs), lambda slave: (one(slave),)
        return list(vrs), operator.attrgetter(*names)

    def get_integer(self, vrs: list[int]) -> list[int]:
        def run() -> list[int]:
            out = []
            for vr in vrs:
                var = self.vars.get(vr)
                if not isinstance(var, Integer):
                    raise FmuError(f"no Integer variable has valueReference {vr}")
                out.append(int(var.getter()))
            return out

        return self._guarded("fmi2GetInteger", run, default=[0] * len(vrs))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        self._guarded("fmi2GetBoolean", lambda: self._no_such("Boolean", vrs))
        return [False] * len(vrs)

    def get_string(self, vrs: list[int]) -> list[str]:
        self._guarded("fmi2GetString", lambda: self._no_such("String", vrs))
        return [""] * len(vrs)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._guarded("fmi2SetBoolean", lambda: self._no_such("Boolean", vrs))

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._guarded("fmi2SetString", lambda: self._no_such("String", vrs))

    @staticmethod
    def _no_such(kind: str, vrs: list[int]) -> None:
        if vrs:
            raise FmuError(f"this FMU has no {kind} variables (valueReference {vrs[0]})")

    # -- FMU state: the registered variables and everything hidden in the core ----------------

    def _get_fmu_state(self) -> dict[str, Any]:
        def run() -> dict[str, Any]:
            return {
                "variables": {v.name: v.getter() for v in self.vars.values()},
                "phase": self._phase,
                "next_ns": self._next_ns,
                "core": state_codec.capture(self.core),
            }

        return self._guarded("fmi2GetFMUstate", run, default={"error": "fmi2GetFMUstate failed"})

    def _set_fmu_state(self, saved: dict[str, Any]) -> None:
        def run() -> None:
            if not isinstance(saved, dict) or "error" in saved:
                reason = saved.get("error") if isinstance(saved, dict) else "not a state"
                raise FmuError(f"invalid FMU state: {reason}")
            if saved.get("serialized"):
                stale = self._stale_core(saved)
                if stale:
                    shown = ", ".join(stale[:3]) + (", ..." if len(stale) > 3 else "")
                    raise FmuError(
                        f"invalid FMU state: it was serialized by another version of "
                        f"{self.modelName}, whose core lacks {shown}; serialize it again with "
                        "this FMU"
                    )
                del saved["serialized"]  # checked once: this build's state from then on
            by_name = {v.name: v for v in self.vars.values()}
            for name, value in saved["variables"].items():
                by_name[name].setter(value)
            self.core = state_codec.restore(saved["core"])
            self._phase = saved["phase"]
            self._next_ns = saved["next_ns"]
            self._input_by_vr, self._real_names = self._fast_tables
            self._set_plan = self._get_plan = None
            self._failure = None

        self._guarded("fmi2SetFMUstate", run)

    def _stale_core(self, saved: dict[str, Any]) -> list[str]:
        """What the core of a deserialized state lacks against a core this code builds with
        the state's own parameter values (``state_codec.missing_attributes``); nothing when
        no such core can be built (the state then fails as it would anyway)."""
        try:
            params = {p.name: saved["variables"][p.name] for p in self.PARAMETERS}
            reference = self.make_core(params)
        except Exception:
            return []
        return state_codec.missing_attributes(saved.get("core"), reference)

    @staticmethod
    def _fmu_state_to_bytes(saved: dict[str, Any]) -> bytes:
        try:
            return state_codec.to_bytes(saved)
        except BaseException as err:  # static: no logger here; setting it back reports it
            return state_codec.to_bytes({"error": f"serialization failed: {err}"})

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        try:
            saved = state_codec.from_bytes(data)
        except BaseException as err:
            return {"error": str(err)}
        if isinstance(saved, dict):
            saved["serialized"] = True  # from bytes: possibly written by another version
        return saved
