"""Adaptive Dormand-Prince 5(4) integration with located mode switches (event detection).

The plant's right-hand side is smooth within each friction mode (plant_fmu/model.py); a mode ends
where its switching function crosses zero. The integrator takes error-controlled steps with the
embedded 5(4) pair of Dormand & Prince (1980), and when an accepted step carries the switching
function below zero it finds the switching time by the Illinois variant of regula falsi on the
step length, restarts from there in the next mode, and goes on. The result is a fifth-order
method whose accuracy is set by one tolerance even through stick-slip transitions (the check is
tests/test_plant_integrator.py).
"""

from __future__ import annotations

import math
from typing import Protocol

State = tuple[float, float, float]

# Dormand-Prince 5(4) tableau
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# error coefficients: fifth-order weights minus the embedded fourth-order ones
E1, E3, E4, E5, E6, E7 = (
    71 / 57600,
    -71 / 16695,
    71 / 1920,
    -17253 / 339200,
    22 / 525,
    -1 / 40,
)
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9

MAX_SWITCHES_PER_CALL = 1000
ROOT_TIME_TOL = 1e-13  # [s] switching times are located to this
MIN_STEP = 1e-14  # [s] a step rejected below this length ends the call (step size underflow)
# Work limit of one call: trial steps allowed over [t0, t1], TRIALS_BASE + TRIALS_PER_SECOND
# (t1 - t0), 15,000 over a 1 ms step (about a second of computing). Table 1 takes 1.4 trial
# steps per 1 ms step on average, 19 at worst; a model at the stiffness limit of
# plant_fmu/stiffness.py about 3,000 (scripts/plant_cost.py --stiffness).
TRIALS_BASE = 10_000
TRIALS_PER_SECOND = 5e6


class SwitchedSystem(Protocol):
    """State (theta, omega, p_L). The derivative does not depend on the first component (the
    plant's position enters none of eqs. (1)-(10)), so it is not an argument and the stages'
    first components are never formed: only their derivatives enter the result."""

    def derivative(self, t: float, omega: float, p_L: float, u: float, mode: int) -> State: ...

    def switching_function(self, t: float, state: State, mode: int) -> float: ...

    def next_mode(self, t: float, state: State, mode: int, held: bool) -> tuple[State, int]: ...


class DormandPrince:
    """Error-controlled DOPRI5 steps over [t0, t1] for a system with located mode switches."""

    def __init__(self, rel_tol: float, abs_tol: State) -> None:
        self.rel_tol = rel_tol
        self.abs_tol = abs_tol

    def trial(
        self,
        sys: SwitchedSystem,
        t: float,
        y: State,
        h: float,
        u: float,
        mode: int,
        k1: State | None = None,
    ) -> tuple[State, float, State, State]:
        """One DOPRI5 step of length h from (t, y): the fifth-order result, its error norm, the
        first stage and the last (the derivative at the result).

        ``k1``, the derivative at (t, y) when the caller has it (the same start after a
        rejection, or the last stage of the step before: first same as last), saves one
        evaluation. Every stage is kept in local floats: the same arithmetic, in the same order,
        as the tableau written with tuples; the stages' first components, which the derivative
        does not read (``SwitchedSystem``), are not formed."""
        f = sys.derivative
        y0, y1, y2 = y
        if k1 is None:
            k1 = f(t, y1, y2, u, mode)
        a0, a1, a2 = k1
        ha = h * A21
        b0, b1, b2 = f(t + C2 * h, y1 + ha * a1, y2 + ha * a2, u, mode)
        c0, c1, c2 = f(
            t + C3 * h,
            y1 + h * (A31 * a1 + A32 * b1),
            y2 + h * (A31 * a2 + A32 * b2),
            u,
            mode,
        )
        d0, d1, d2 = f(
            t + C4 * h,
            y1 + h * (A41 * a1 + A42 * b1 + A43 * c1),
            y2 + h * (A41 * a2 + A42 * b2 + A43 * c2),
            u,
            mode,
        )
        e0, e1, e2 = f(
            t + C5 * h,
            y1 + h * (A51 * a1 + A52 * b1 + A53 * c1 + A54 * d1),
            y2 + h * (A51 * a2 + A52 * b2 + A53 * c2 + A54 * d2),
            u,
            mode,
        )
        t1 = t + h
        g0, g1, g2 = f(
            t1,
            y1 + h * (A61 * a1 + A62 * b1 + A63 * c1 + A64 * d1 + A65 * e1),
            y2 + h * (A61 * a2 + A62 * b2 + A63 * c2 + A64 * d2 + A65 * e2),
            u,
            mode,
        )
        n0 = y0 + h * (B1 * a0 + B3 * c0 + B4 * d0 + B5 * e0 + B6 * g0)
        n1 = y1 + h * (B1 * a1 + B3 * c1 + B4 * d1 + B5 * e1 + B6 * g1)
        n2 = y2 + h * (B1 * a2 + B3 * c2 + B4 * d2 + B5 * e2 + B6 * g2)
        k7 = f(t1, n1, n2, u, mode)
        l0, l1, l2 = k7
        rtol = self.rel_tol
        s0, s1, s2 = self.abs_tol
        # the error norm: max over the three states of |e_i| / (atol_i + rtol max(|y_i|, |n_i|)),
        # a NaN ratio taken as the error (a rejection)
        err = 0.0
        e = h * (E1 * a0 + E3 * c0 + E4 * d0 + E5 * e0 + E6 * g0 + E7 * l0)
        m, mn = abs(y0), abs(n0)
        ratio = abs(e) / (s0 + rtol * (mn if mn > m else m))
        if ratio > err or ratio != ratio:
            err = ratio
        e = h * (E1 * a1 + E3 * c1 + E4 * d1 + E5 * e1 + E6 * g1 + E7 * l1)
        m, mn = abs(y1), abs(n1)
        ratio = abs(e) / (s1 + rtol * (mn if mn > m else m))
        if ratio > err or ratio != ratio:
            err = ratio
        e = h * (E1 * a2 + E3 * c2 + E4 * d2 + E5 * e2 + E6 * g2 + E7 * l2)
        m, mn = abs(y2), abs(n2)
        ratio = abs(e) / (s2 + rtol * (mn if mn > m else m))
        if ratio > err or ratio != ratio:
            err = ratio
        return (n0, n1, n2), err, k1, k7

    def integrate(
        self,
        sys: SwitchedSystem,
        t0: float,
        t1: float,
        y: State,
        u: float,
        mode: int,
        h: float,
    ) -> tuple[State, int, float]:
        """Integrate from t0 to t1; returns the state, the mode and the next step size to try.

        Raises FloatingPointError with a sentence when it gives up: a step rejected down to
        MIN_STEP (a non-finite or unbounded derivative), or more trial steps than the work
        limit of the call (a model too stiff for an explicit method, see TRIALS_BASE)."""
        t = t0
        switches = 0
        h_next = h
        trials = 0  # the work limit, budget below, is at least TRIALS_BASE: formed past that
        k_start = None  # the derivative at (t, y) when known: after a rejection, or FSAL
        if not math.isfinite(t1 - t0):  # the work limit below would have no value
            raise FloatingPointError(
                f"plant integrator: the interval from t = {t0!r} s to {t1!r} s is not finite"
            )
        # min, max written out as comparisons below: the same value (both operands finite)
        while t1 - t > ROOT_TIME_TOL:
            rest = t1 - t
            h = rest if rest < h_next else h_next  # min(h_next, t1 - t)
            trials += 1
            if trials > TRIALS_BASE and trials > (
                budget := TRIALS_BASE + round(TRIALS_PER_SECOND * (t1 - t0))
            ):
                raise FloatingPointError(
                    f"plant integrator: gave up at t = {t!r} s after "
                    f"{budget} internal steps in one "
                    f"call (the last {h!r} s long): the model is too stiff for its explicit "
                    "integrator"
                )
            y_new, err, k_start, k_end = self.trial(sys, t, y, h, u, mode, k_start)
            if err > 1.0 or err != err:  # reject (also on NaN), shrink; the same start next
                factor = 0.2 if err != err else max(0.2, 0.9 * err**-0.2)
                h_next = h * factor
                if h_next < MIN_STEP:
                    raise FloatingPointError(
                        f"plant integrator: step size underflow at t = {t!r} s (a step of "
                        f"{h!r} s was rejected{' with a non-finite error' if err != err else ''})"
                    )
                continue
            # accepted: grow the next step by the standard controller
            if err < 1e-10:
                grow = 5.0
            else:
                grow = 0.9 * err**-0.2
                grow = grow if grow < 5.0 else 5.0  # min(5.0, 0.9 err^-0.2)
            if sys.switching_function(t + h, y_new, mode) < 0.0:
                switches += 1
                if switches > MAX_SWITCHES_PER_CALL:
                    raise FloatingPointError(
                        f"plant integrator: more than {MAX_SWITCHES_PER_CALL} friction mode "
                        f"switches in one step at t = {t!r}"
                    )
                tau, y_new = self._locate_switch(sys, t, y, h, u, mode, k_start)
                t = t + tau
                y, mode = sys.next_mode(t, y_new, mode, tau > 0.0)
                h_next = max(h, 1e-8)
                k_start = None
                continue
            t += h
            y = y_new
            k_start = k_end  # first same as last: the derivative at the new (t, y)
            # the last step of a call is often cut short by t1: don't let it shrink the memory
            h_grown = h * grow
            h_next = (h_grown if h_grown > h_next else h_next) if h < h_next else h_grown
        return y, mode, h_next

    def _locate_switch(
        self, sys: SwitchedSystem, t: float, y: State, h: float, u: float, mode: int, k1: State
    ) -> tuple[float, State]:
        """The step length in (0, h] at which the switching function reaches zero (Illinois).

        Every trial starts from (t, y) in ``mode``: ``k1`` is the derivative there."""
        lo, g_lo = 0.0, sys.switching_function(t, y, mode)
        hi = h
        y_hi = self.trial(sys, t, y, hi, u, mode, k1)[0]
        g_hi = sys.switching_function(t + hi, y_hi, mode)
        if g_lo <= 0.0:
            # Starting on the boundary (omega = 0 just after a switch): the mode may hold for a
            # while (the root is inside) or not at all. Look for a point where it holds.
            probe = hi
            while g_lo <= 0.0 and probe > ROOT_TIME_TOL:
                probe *= 0.25
                y_probe = self.trial(sys, t, y, probe, u, mode, k1)[0]
                g_probe = sys.switching_function(t + probe, y_probe, mode)
                if g_probe > 0.0:
                    lo, g_lo = probe, g_probe
            if g_lo <= 0.0:  # the mode does not hold at all from here
                return 0.0, y
        side = 0
        for _ in range(60):
            if hi - lo <= ROOT_TIME_TOL:
                break
            mid = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
            if not lo < mid < hi:
                mid = 0.5 * (lo + hi)
            y_mid = self.trial(sys, t, y, mid, u, mode, k1)[0]
            g_mid = sys.switching_function(t + mid, y_mid, mode)
            if g_mid == 0.0:
                return mid, y_mid
            if g_mid < 0.0:
                hi, g_hi, y_hi = mid, g_mid, y_mid
                if side == -1:
                    g_lo *= 0.5
                side = -1
            else:
                lo, g_lo = mid, g_mid
                if side == 1:
                    g_hi *= 0.5
                side = 1
            if abs(g_mid) < 1e-12:
                return mid, y_mid
        return hi, y_hi
