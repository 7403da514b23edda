"""Compensation of one communication step of loop delay (Jacobi hosts: libcosim, ecos).

In a Jacobi master every FMU steps from the same values, so the command a controller computes
from the samples at t_k reaches the plant one step later, over [t_k+1, t_k+2]. With
compensation on, the controller first takes the real samples at t_k (its estimators, observers
and networks advance exactly as without compensation), then one look-ahead step to t_k+1 on
measurements predicted for t_k+1, whose state it discards, and the look-ahead's command, the one
for t_k+1, is output: the plant holds it over [t_k+1, t_k+2], the interval it was computed for.
With the plant's own next sample as the prediction this is the Gauss-Seidel run (docs/hosts.md,
the oracle), so all that remains is how well the next sample is predicted. Two predictors, both
made with the command the plant really holds over [t_k, t_k+1] (the one output at the previous
step):

- ``"arx"`` (``delay_compensation = 1``, any controller): ``ArxPredictor``, a one-step model of
  the loop's samples identified online by recursive least squares;
- ``"model"`` (``delay_compensation = 2``, ARC and RBF-SMC): the core's own model,
  ``predict_measurements`` (the RBF-SMC runs its observers for it: ``enable_prediction``).

The look-ahead's state is discarded, so predictions never feed back into the estimators (feeding
them the predicted samples instead puts each estimator's own output into its input and makes it
chatter). A core with ``step_ahead`` (ARC, RBF-SMC, ESO-BC, PID) takes that step itself and puts
its state back (controller_fmu/look_ahead.py), the same doubles as a step of a deep copy, which
any other core's look-ahead is. Diagnostics are the real core's, at t_k. Cost: one extra step of
the core per step (the ARC's without its weight laws), and for ``"arx"`` one least-squares
update.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

# Typical sizes of a step's theta change, of p_L and of u: they scale the regressor so that the
# least squares is well conditioned (the estimate does not depend on them otherwise).
_THETA_STEP = 1e-3  # rad
_PRESSURE = 1e7  # Pa
_COMMAND = 10.0  # V


class ArxPredictor:
    """theta and p_L one sample ahead from a linear one-step model of the loop, learned online.

    The model (an ARX model of the sampled plant, Ljung, System Identification, 2nd ed. 1999,
    sec. 4.2): the next increments of theta and p_L are linear in

        phi_k = [dtheta_k, dtheta_k-1, p_L,k, p_L,k-1, u over [t_k, t_k+1], u over [t_k-1, t_k], 1],

    with dtheta_k = theta_k - theta_k-1 (two increments carry the velocity and acceleration, the
    pressure and the held commands the hydraulics; the constant absorbs the slow disturbances).
    The weights are estimated by recursive least squares with exponential forgetting (Astrom &
    Wittenmark, Adaptive Control, 2nd ed. 1995, sec. 2.2): forgetting factor ``forgetting``, a
    memory of about 1 / (1 - forgetting) steps. The covariance's trace is held at or below its
    initial value so that it cannot grow without bound while the loop is not excited (a load at
    rest for minutes). A change of the step size starts the learning again (the model is per
    step size).

    The model's prediction is used only where the weights are known along the regressor: while
    phi_k' P phi_k <= ``CONFIDENCE``. In recursive least squares the a-priori error of a
    prediction has the variance sigma^2 (1 + phi' P phi) (Astrom & Wittenmark, sec. 2.2), so
    phi' P phi is the weights' share of it in units of the one-step noise. It is large at the
    start (P = P0 I) and where the loop enters a regime it has not shown yet, as the first
    break-away from stiction after samples at rest; there theta is extrapolated at its last
    increment and p_L held (``fallback``). In steady tracking it is about 5e-3. A fixed warm-up
    of 20 samples in its place switched to weights learned at rest just as the load broke away:
    their theta errors (3e-4 rad, 40 times the rms) made the ARC's largest Jacobi error. The
    threshold 10 is the middle of the measured range that holds the ARC's Jacobi criterion
    (1-10; docs/hosts.md, "The ARC in a Jacobi host: the start").
    """

    N_REGRESSORS = 7
    P0 = 1e4  # initial covariance (times the identity): no prior knowledge of the weights
    CONFIDENCE = 10.0  # phi' P phi above it: the weights are not known along phi

    def __init__(self, forgetting: float) -> None:
        self.forgetting = float(forgetting)
        self._trace_max = self.P0 * self.N_REGRESSORS
        self.reset()

    def reset(self) -> None:
        """Forget everything learned."""
        self.weights = np.zeros((self.N_REGRESSORS, 2))
        self.covariance = np.eye(self.N_REGRESSORS) * self.P0
        self.learned = 0
        self.h = 0.0
        self.previous: tuple[float, float] | None = None  # theta, p_L at the previous sample
        self.dtheta = 0.0  # theta_k - theta_k-1 of the previous sample
        self.phi: np.ndarray | None = None  # the previous sample's regressor

    def predict(
        self, theta: float, p_L: float, u_held: float, u_before: float, h: float
    ) -> tuple[float, float]:
        """Learn from the sample (theta, p_L) at t_k, then predict the one at t_k + h, with
        ``u_held`` over [t_k, t_k + h] and ``u_before`` over [t_k - h, t_k]."""
        if abs(h - self.h) > 1e-9 * h:  # a new step size (not the last bit of a snapped one)
            self.reset()
            self.h = h
        if self.previous is None:
            self.previous = (theta, p_L)
            return theta, p_L
        theta_prev, p_prev = self.previous
        dtheta = theta - theta_prev
        if self.phi is not None:
            self._learn(self.phi, dtheta / _THETA_STEP, (p_L - p_prev) / _PRESSURE)
        self.phi = np.array(
            [
                dtheta / _THETA_STEP,
                self.dtheta / _THETA_STEP,
                p_L / _PRESSURE,
                p_prev / _PRESSURE,
                u_held / _COMMAND,
                u_before / _COMMAND,
                1.0,
            ]
        )
        self.dtheta = dtheta
        self.previous = (theta, p_L)
        phi = self.phi
        if phi @ self.covariance @ phi > self.CONFIDENCE:
            return self.fallback(theta, p_L)
        # as Python floats: numpy scalars would carry into the look-ahead step, its command and
        # so the plant's state, whose every operation then costs about three times a float's
        d_theta, d_p = (phi @ self.weights).tolist()
        return theta + d_theta * _THETA_STEP, p_L + d_p * _PRESSURE

    def fallback(self, theta: float, p_L: float) -> tuple[float, float]:
        """The prediction where the model is not known along the regressor: theta at its last
        increment (a load at rest stays at rest), p_L held."""
        return theta + self.dtheta, p_L

    def _learn(self, phi: np.ndarray, d_theta: float, d_p: float) -> None:
        """One recursive least-squares update with forgetting (both outputs share phi)."""
        P = self.covariance
        P_phi = P @ phi
        gain = P_phi / (self.forgetting + phi @ P_phi)
        self.weights += np.outer(gain, np.array([d_theta, d_p]) - phi @ self.weights)
        P = (P - np.outer(gain, P_phi)) / self.forgetting
        P = 0.5 * (P + P.T)  # symmetric against rounding
        trace = float(np.trace(P))
        if trace > self._trace_max:
            P *= self._trace_max / trace
        self.covariance = P
        self.learned += 1


PREDICTORS = ("arx", "model")


def make_predictor(core: Any, predictor: str, forgetting: float) -> ArxPredictor | None:
    """The learned predictor for ``"arx"``; None for ``"model"``, the core's own (enabled here:
    the RBF-SMC's observers start to run beside its law)."""
    if predictor not in PREDICTORS:
        raise ValueError(f"predictor must be one of {PREDICTORS}, not {predictor!r}")
    if predictor == "arx":
        return ArxPredictor(forgetting)
    if not hasattr(core, "predict_measurements"):
        raise ValueError(
            f"{type(core).__name__} has no model of its own to predict with "
            "(delay_compensation = 2 and delay_predictor = 2 are for the ARC and the "
            "RBF-SMC; use 1)"
        )
    core.enable_prediction()
    return None


def command_ahead(
    core: Any,
    arx: ArxPredictor | None,
    t: float,
    theta: float,
    p_L: float,
    h: float,
    u_held: float,
    u_before: float,
) -> float:
    """After ``core``'s step on the samples at t: the command for [t + h, t + 2h], from one
    look-ahead step of the core (its state left as it was) on the samples predicted for t + h
    (by ``arx``, or by the core's own model if None), with ``u_held`` held over [t, t + h] and
    ``u_before`` over [t - h, t]."""
    if arx is None:
        theta_ahead, p_ahead = core.predict_measurements(h, u_held)
    else:
        theta_ahead, p_ahead = arx.predict(theta, p_L, u_held, u_before, h)
    if hasattr(core, "step_ahead"):
        return core.step_ahead(t + h, theta_ahead, p_ahead)
    return copy.deepcopy(core).step(t + h, theta_ahead, p_ahead)


class OneStepAhead:
    """A controller core driven with measurements predicted one communication step ahead."""

    PREDICTORS = PREDICTORS

    def __init__(self, core: Any, predictor: str = "arx", forgetting: float = 0.999) -> None:
        self.core = core
        self.arx = make_predictor(core, predictor, forgetting)
        if hasattr(core, "use_delay_margin"):  # the ARC's law at one step of loop delay
            core.use_delay_margin(True)
        self.u_held = 0.0  # the command output at the previous step: held over [t, t + h]
        self.u_before = 0.0  # the one before: held over [t - h, t]

    def step(self, t: float, theta: float, p_L: float, h: float) -> float:
        """The command for [t + h, t + 2h] from the samples at t."""
        if hasattr(self.core, "u_interval"):  # the ARC's gain estimate: held over [t - h, t]
            self.core.u_interval = self.u_before
        self.core.step(t, theta, p_L)
        u = command_ahead(self.core, self.arx, t, theta, p_L, h, self.u_held, self.u_before)
        self.u_before, self.u_held = self.u_held, u
        return u

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()
