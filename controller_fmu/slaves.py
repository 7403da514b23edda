"""The controller co-simulation slaves: one thin slave per controller core, one base for all.

Sampled-data semantics (docs/master.md): in doStep(t, h) a controller samples theta and p_L at t,
advances its internal states to t and outputs u(t), which the plant holds over [t, t + h].
"""

from __future__ import annotations

import operator
from typing import Any, ClassVar

from controller_fmu.arc import NETWORKS, STEP_DIAGNOSTICS, ArcController, RbfSmcController
from controller_fmu.arc_parameters import ARC_PARAMETERS, RBF_SMC
from controller_fmu.delay import OneStepAhead
from controller_fmu.eso_bc import ESO_BC_PARAMETERS, EsoBcController
from controller_fmu.pid import PID_PARAMETERS, PidController
from controller_fmu.readback import ReadbackLoop
from fmu_support.params import Param, with_defaults
from fmu_support.slave import Signal, TableSlave

RBF_SMC_PARAMETERS = with_defaults(ARC_PARAMETERS, RBF_SMC)

# A measurement outside these ranges is a broken sensor or wiring, not a state of this
# actuator: refused with fmi2Error rather than turned into a command.
MEASUREMENTS = (
    Signal("theta", "rad", "measured angular position of the load", min=-1e3, max=1e3),
    Signal("p_L", "Pa", "measured load pressure P_1 - P_2", min=-1e9, max=1e9),
)
# The plant's readback (plant.u_applied -> ctrl.u_applied): the loop delay and the command applied
U_APPLIED = Signal(
    "u_applied",
    "V",
    "the valve command the plant held over the last communication step, after its saturation "
    "(its output u_applied): shows the loop delay (0 or 1 step) and the command really applied; "
    "unconnected, delay_compensation decides",
    min=-1e3,
    max=1e3,
)
CONTROL = Signal("u", "V", "servo-valve command u(t), held by the plant over [t, t + h]")
THETA_REF = Signal("theta_ref", "rad", "reference x1d(t), eqs. (65)-(66)")
E1 = Signal("e1", "rad", "tracking error e1 = theta - x1d, eq. (13)")
OMEGA_EST = Signal("omega_est", "rad/s", "estimated angular velocity")
SIGMA = Signal("sigma", "rad/s2", "auxiliary sliding variable sigma = s' + k s, eqs. (15), (44)")
D1_HAT = Signal("d1_hat", "rad/s2", "estimate of the mismatched disturbance d1")
D2_HAT = Signal("d2_hat", "rad/s3", "estimate of the matched disturbance d2")
WEIGHT_NORMS = tuple(
    Signal(f"W_{name}_norm", "1", f"Euclidean norm of the {name} network's weights, Fig. 6")
    for name in NETWORKS
)


def _weight_norm_output(index: int) -> property:
    """Output W_<network>_norm: computed from the core when read (its start value is 0)."""

    def get(slave: ControllerSlave) -> float:
        return slave._weight_norm(index)

    def ignore(slave: ControllerSlave, value: float) -> None:
        pass  # the slave's set-up writes every output's start value

    return property(get, ignore)


DELAY_COMPENSATION = Param(
    "delay_compensation",
    "-",
    "1",
    0,
    "while the readback u_applied is unconnected (the loop delay unknown): compensate one "
    "communication step of loop delay (Jacobi hosts such as libcosim and ecos) by running the "
    "law one step ahead on predicted measurements: 1 predicted by a one-step model of the loop "
    "learned online (recursive least squares, any controller), 2 by the controller's own model "
    "(ARC, RBF-SMC); 0: off (docs/hosts.md)",
    lower=0,
    upper=2,
    integer=True,
)


def delay_predictor(default: int) -> Param:
    """The predictor of the compensation at a loop delay the readback shows (per controller)."""
    return Param(
        "delay_predictor",
        "-",
        "1",
        default,
        "the one-step-ahead compensation used when the readback u_applied shows one step of "
        "loop delay (Jacobi hosts): 1 predicted by the learned one-step model, 2 by the "
        "controller's own model (ARC, RBF-SMC); as delay_compensation's (docs/hosts.md)",
        lower=1,
        upper=2,
        integer=True,
    )


DELAY_FORGETTING = Param(
    "delay_forgetting",
    "lambda",
    "1",
    0.999,
    "forgetting factor of the least squares of delay_compensation = 1: a memory of about "
    "1 / (1 - lambda) steps (measured from 0.98 to 1; at 0.99 and below the ESO-BC chatters "
    "about three times more, docs/hosts.md)",
    lower=0.98,
    upper=1.0,
)


class ControllerSlave(TableSlave):
    """Maps theta, p_L, u_applied -> u and the diagnostic outputs onto a controller core, run
    from its readback (controller_fmu/readback.py)."""

    CORE: ClassVar[type]
    INPUTS = (*MEASUREMENTS, U_APPLIED)
    DIAGNOSTICS: ClassVar[tuple[Signal, ...]] = ()
    DELAY_PREDICTOR: ClassVar[int] = 1  # the default of delay_predictor (docs/hosts.md)
    # diagnostics computed only when a host reads them (fmi2GetReal calls the getter): the ARC's
    # weight norms; the rest are copied from the core after every step
    ON_READ: ClassVar[tuple[Signal, ...]] = ()
    _step_fields: ClassVar[tuple[tuple[str, int], ...]] = ()

    def __init__(self, **kwargs: Any) -> None:
        self._norms: tuple[Any, list[float]] | None = None  # this step's weight norms, once read
        super().__init__(**kwargs)
        if self.ON_READ:
            # the finiteness check after each step reads the other outputs and, for the weight
            # norms, the sum of all squared weights (finite iff every norm is); only when that
            # fails are the norms computed, and the check's message names the one at fault
            lazy = {s.name for s in self.ON_READ}
            eager = [s.name for s in self.OUTPUTS if s.name not in lazy]
            self._outputs = operator.attrgetter(*eager, "_squared_weights")

    @property
    def _squared_weights(self) -> float:
        controller = self.core.core if self._phase == "initialized" else None
        return 0.0 if controller is None else controller.networks.squared_weights()

    def _weight_norm(self, index: int) -> float:
        # (read by pythonfmu's registration too, before the slave has a phase: then 0)
        if getattr(self, "_phase", None) != "initialized":
            return 0.0
        cached = self._norms  # (the core they are of: fmi2SetFMUstate puts in another one)
        if cached is None or cached[0] is not self.core:
            cached = self._norms = (self.core, self.core.core.weight_norms())
        return cached[1][index]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.DIAGNOSTICS:
            cls.OUTPUTS = (CONTROL, *cls.DIAGNOSTICS)
        for index, signal in enumerate(cls.ON_READ):  # ON_READ is WEIGHT_NORMS or empty
            setattr(cls, signal.name, _weight_norm_output(index))
        if cls.ON_READ:  # the other diagnostics by their place in the core's step values
            cls._step_fields = tuple(
                (s.name, STEP_DIAGNOSTICS.index(s.name))
                for s in cls.DIAGNOSTICS
                if s not in cls.ON_READ
            )
        if cls.PARAMETERS and DELAY_COMPENSATION not in cls.PARAMETERS:
            predictor = delay_predictor(cls.DELAY_PREDICTOR)
            cls.PARAMETERS = (*cls.PARAMETERS, DELAY_COMPENSATION, predictor, DELAY_FORGETTING)

    def make_core(self, params: dict[str, float]) -> Any:
        names = OneStepAhead.PREDICTORS
        compensate = int(params.pop(DELAY_COMPENSATION.name, 0))
        predictor = int(params.pop("delay_predictor", self.DELAY_PREDICTOR))
        forgetting = params.pop(DELAY_FORGETTING.name, DELAY_FORGETTING.default)
        core = self.CORE(**params)
        fallback = names[compensate - 1] if compensate else None
        return ReadbackLoop(core, names[predictor - 1], fallback, forgetting)

    def advance(self, t: float, h: float) -> None:
        self.u = self.core.step(t, self.theta, self.p_L, self.u_applied, h)

    def publish(self) -> None:
        self._norms = None
        if self._phase == "initialized" and self.ON_READ:
            values = self.core.core.step_values
            for name, index in self._step_fields:
                setattr(self, name, values[index])
            return
        values = self.core.diagnostics() if self._phase == "initialized" else {}
        for s in self.DIAGNOSTICS:
            if s not in self.ON_READ:
                setattr(self, s.name, float(values.get(s.name, 0.0)))


class ArcControllerSlave(ControllerSlave):
    """The proposed adaptive robust controller, eqs. (13)-(47)."""

    MODEL_IDENTIFIER = "ArcController"
    description = (
        "Adaptive robust controller: Levant differentiators (27)-(28), RBF NN approximators "
        "(29)-(36), NN disturbance observers (37)-(40), sliding-mode law (43)"
    )
    CORE = ArcController
    PARAMETERS = ARC_PARAMETERS
    DIAGNOSTICS = (THETA_REF, E1, OMEGA_EST, SIGMA, D1_HAT, D2_HAT, *WEIGHT_NORMS)
    ON_READ = WEIGHT_NORMS


class RbfSmcControllerSlave(ControllerSlave):
    """Section 5.1 item 2: RBF NN sliding-mode control without the disturbance observers."""

    MODEL_IDENTIFIER = "RbfSmcController"
    description = "RBF NN sliding-mode controller without disturbance observers (section 5.1)"
    CORE = RbfSmcController
    PARAMETERS = RBF_SMC_PARAMETERS
    DELAY_PREDICTOR = 2
    DIAGNOSTICS = (THETA_REF, E1, OMEGA_EST, SIGMA, *WEIGHT_NORMS)
    ON_READ = WEIGHT_NORMS


class EsoBcControllerSlave(ControllerSlave):
    """Section 5.1 item 3: ESO-based backstepping, eqs. (59)-(60), Table 2 nominal model."""

    MODEL_IDENTIFIER = "EsoBcController"
    description = "Extended-state-observer-based backstepping controller, eqs. (59)-(60)"
    CORE = EsoBcController
    PARAMETERS = ESO_BC_PARAMETERS
    DIAGNOSTICS = (THETA_REF, E1, OMEGA_EST, D1_HAT, D2_HAT)


class PidControllerSlave(ControllerSlave):
    """Section 5.1 item 4: PID on e = x1d - theta with anti-windup."""

    MODEL_IDENTIFIER = "PidController"
    description = "PID controller Kp = 750, Ki = 500, Kd = 0.02 with anti-windup (section 5.1)"
    CORE = PidController
    PARAMETERS = PID_PARAMETERS
    DIAGNOSTICS = (THETA_REF, E1, OMEGA_EST)
