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
# (t1 - t0), about 30,000 (a quarter of a second) over a 1 ms step. Nominal runs take 1 to 40
# trials per 1 ms step; a model at the stiffness limit of plant_fmu/stiffness.py about 1,500.
TRIALS_BASE = 20_000
TRIALS_PER_SECOND = 1e7


class SwitchedSystem(Protocol):
    def derivative(
        self, t: float, theta: float, omega: float, p_L: float, u: float, mode: int
    ) -> State: ...

    def switching_function(self, t: float, state: State, mode: int) -> float: ...

    def next_mode(self, t: float, state: State, mode: int, held: bool) -> tuple[State, int]: ...


class DormandPrince:
    """Error-controlled DOPRI5 steps over [t0, t1] for a system with located mode switches."""

    def __init__(self, rel_tol: float, abs_tol: State) -> None:
        self.rel_tol = rel_tol
        self.abs_tol = abs_tol

    def trial(
        self, sys: SwitchedSystem, t: float, y: State, h: float, u: float, mode: int
    ) -> tuple[State, float]:
        """One DOPRI5 step of length h from (t, y): the fifth-order result and its error norm."""
        f = sys.derivative
        y0, y1, y2 = y
        k1 = f(t, y0, y1, y2, u, mode)
        k2 = f(
            t + C2 * h,
            y0 + h * A21 * k1[0],
            y1 + h * A21 * k1[1],
            y2 + h * A21 * k1[2],
            u,
            mode,
        )
        k3 = f(
            t + C3 * h,
            y0 + h * (A31 * k1[0] + A32 * k2[0]),
            y1 + h * (A31 * k1[1] + A32 * k2[1]),
            y2 + h * (A31 * k1[2] + A32 * k2[2]),
            u,
            mode,
        )
        k4 = f(
            t + C4 * h,
            y0 + h * (A41 * k1[0] + A42 * k2[0] + A43 * k3[0]),
            y1 + h * (A41 * k1[1] + A42 * k2[1] + A43 * k3[1]),
            y2 + h * (A41 * k1[2] + A42 * k2[2] + A43 * k3[2]),
            u,
            mode,
        )
        k5 = f(
            t + C5 * h,
            y0 + h * (A51 * k1[0] + A52 * k2[0] + A53 * k3[0] + A54 * k4[0]),
            y1 + h * (A51 * k1[1] + A52 * k2[1] + A53 * k3[1] + A54 * k4[1]),
            y2 + h * (A51 * k1[2] + A52 * k2[2] + A53 * k3[2] + A54 * k4[2]),
            u,
            mode,
        )
        k6 = f(
            t + h,
            y0 + h * (A61 * k1[0] + A62 * k2[0] + A63 * k3[0] + A64 * k4[0] + A65 * k5[0]),
            y1 + h * (A61 * k1[1] + A62 * k2[1] + A63 * k3[1] + A64 * k4[1] + A65 * k5[1]),
            y2 + h * (A61 * k1[2] + A62 * k2[2] + A63 * k3[2] + A64 * k4[2] + A65 * k5[2]),
            u,
            mode,
        )
        n0 = y0 + h * (B1 * k1[0] + B3 * k3[0] + B4 * k4[0] + B5 * k5[0] + B6 * k6[0])
        n1 = y1 + h * (B1 * k1[1] + B3 * k3[1] + B4 * k4[1] + B5 * k5[1] + B6 * k6[1])
        n2 = y2 + h * (B1 * k1[2] + B3 * k3[2] + B4 * k4[2] + B5 * k5[2] + B6 * k6[2])
        k7 = f(t + h, n0, n1, n2, u, mode)
        rtol = self.rel_tol
        a0, a1, a2 = self.abs_tol
        err = 0.0
        for i, (yi, ni, ai) in enumerate(((y0, n0, a0), (y1, n1, a1), (y2, n2, a2))):
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
            scale = ai + rtol * max(abs(yi), abs(ni))
            ratio = abs(e) / scale
            if ratio > err or ratio != ratio:  # a NaN error fails the test (a rejection)
                err = ratio
        return (n0, n1, n2), err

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
        trials_left = TRIALS_BASE + int(TRIALS_PER_SECOND * (t1 - t0))
        while t1 - t > ROOT_TIME_TOL:
            h = min(h_next, t1 - t)
            trials_left -= 1
            if trials_left < 0:
                raise FloatingPointError(
                    f"plant integrator: gave up at t = {t!r} s after "
                    f"{TRIALS_BASE + int(TRIALS_PER_SECOND * (t1 - t0))} internal steps in one "
                    f"call (the last {h!r} s long): the model is too stiff for its explicit "
                    "integrator"
                )
            y_new, err = self.trial(sys, t, y, h, u, mode)
            if err > 1.0 or err != err:  # reject (also on NaN), shrink
                factor = 0.2 if err != err else max(0.2, 0.9 * err**-0.2)
                h_next = h * factor
                if h_next < MIN_STEP:
                    raise FloatingPointError(
                        f"plant integrator: step size underflow at t = {t!r} s (a step of "
                        f"{h!r} s was rejected{' with a non-finite error' if err != err else ''})"
                    )
                continue
            # accepted: grow the next step by the standard controller
            grow = 5.0 if err < 1e-10 else min(5.0, 0.9 * err**-0.2)
            if sys.switching_function(t + h, y_new, mode) < 0.0:
                switches += 1
                if switches > MAX_SWITCHES_PER_CALL:
                    raise FloatingPointError(
                        f"plant integrator: more than {MAX_SWITCHES_PER_CALL} friction mode "
                        f"switches in one step at t = {t!r}"
                    )
                tau, y_new = self._locate_switch(sys, t, y, h, u, mode)
                t = t + tau
                y, mode = sys.next_mode(t, y_new, mode, tau > 0.0)
                h_next = max(h, 1e-8)
                continue
            t += h
            y = y_new
            # the last step of a call is often cut short by t1: don't let it shrink the memory
            h_next = max(h_next, h * grow) if h < h_next else h * grow
        return y, mode, h_next

    def _locate_switch(
        self, sys: SwitchedSystem, t: float, y: State, h: float, u: float, mode: int
    ) -> tuple[float, State]:
        """The step length in (0, h] at which the switching function reaches zero (Illinois)."""
        lo, g_lo = 0.0, sys.switching_function(t, y, mode)
        hi = h
        y_hi, _ = self.trial(sys, t, y, hi, u, mode)
        g_hi = sys.switching_function(t + hi, y_hi, mode)
        if g_lo <= 0.0:
            # Starting on the boundary (omega = 0 just after a switch): the mode may hold for a
            # while (the root is inside) or not at all. Look for a point where it holds.
            probe = hi
            while g_lo <= 0.0 and probe > ROOT_TIME_TOL:
                probe *= 0.25
                y_probe, _ = self.trial(sys, t, y, probe, u, mode)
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
            y_mid, _ = self.trial(sys, t, y, mid, u, mode)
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
