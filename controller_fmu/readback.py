"""The valve-command readback: which of its commands the plant applied, and when.

The plant outputs ``u_applied``, the command it held over the last communication step after its
saturation (what a spool-position readback gives on a real valve). Read by the controller at t_k
it is the command held over [t_k-1, t_k]:

- Gauss-Seidel order (controller, then plant): its own previous output y_k-1, loop delay 0;
- Jacobi order (every FMU steps from the same values: libcosim, ecos, FMU containers): the
  output before that, y_k-2, one step of loop delay.

``DelayDetector`` tells the two apart; ``ReadbackLoop`` drives a controller core with what it
finds: at delay 0 no compensation, the core's observers advanced on the command really applied;
at delay 1 the one-step-ahead compensation of controller_fmu/delay.py. While the
readback explains none of the controller's outputs (unconnected: it stays at its start value),
the loop delay is unknown and the controller runs as its ``fallback`` says (the FMU parameter
``delay_compensation``).
"""

from __future__ import annotations

import math
from typing import Any

from controller_fmu.delay import command_ahead, make_predictor

UNKNOWN = None  # no delay found (yet): the fallback runs


class DelayDetector:
    """The loop delay (0 or 1 step) from the readback and the controller's last two outputs.

    At each step the readback r is compared with both candidates: y_k-1 (delay 0) and y_k-2
    (delay 1). A candidate explains r if r equals it within ``tolerance`` (relative, plus
    ``ABS_TOL``); if neither does, if r is the candidate saturated: the same sign, smaller in
    magnitude, and consistent with one valve limit (not below a value seen unsaturated, equal to
    the limit once one was seen; the plant's u_max may be below the controller's). One candidate
    explaining r is a vote for its delay; both (equal consecutive commands, or both beyond the
    limit) is no evidence, and the last decision stays; neither is a vote for "unknown". A
    decision changes after ``CONFIRM`` consecutive votes for it, ambiguous steps not counting
    either way.
    """

    CONFIRM = 2  # an unconnected readback (0) matches an output of 0 once at most, at the start
    ABS_TOL = 1e-12  # V: a readback of exactly 0 V against an output of 0 V

    def __init__(self, tolerance: float = 1e-9) -> None:
        self.tolerance = float(tolerance)
        self.delay: int | None = UNKNOWN
        self.limit = math.inf  # the plant's valve limit, once a saturated readback showed it
        self._unsaturated = 0.0  # the largest |r| seen equal to a command: the limit is above
        self._vote: int | None = UNKNOWN
        self._votes = 0

    def _tol(self, y: float) -> float:
        return self.ABS_TOL + self.tolerance * abs(y)

    def _saturated(self, r: float, y: float) -> bool:
        """r is y clipped by a valve limit consistent with what was seen so far."""
        if r == 0.0 or (r > 0.0) != (y > 0.0) or abs(r) >= abs(y):
            return False
        level = abs(r)
        if math.isfinite(self.limit):
            return abs(level - self.limit) <= self._tol(self.limit)
        return level >= self._unsaturated - self._tol(level)

    def update(self, r: float, y_prev: float, y_before: float) -> int | None:
        """The decision after the readback r at t_k, with the outputs y_k-1 and y_k-2."""
        # r equal to each candidate within _tol (written out: this runs every step)
        abs_tol, tolerance = self.ABS_TOL, self.tolerance
        prev = abs(r - y_prev) <= abs_tol + tolerance * abs(y_prev)
        before = abs(r - y_before) <= abs_tol + tolerance * abs(y_before)
        saturated = not (prev or before)
        if saturated:
            prev, before = self._saturated(r, y_prev), self._saturated(r, y_before)
        if prev and before:
            return self.delay  # no evidence either way
        vote = 0 if prev else 1 if before else UNKNOWN
        if vote is not UNKNOWN:
            if not saturated:
                self._unsaturated = max(self._unsaturated, abs(r))
            elif not math.isfinite(self.limit):
                self.limit = abs(r)
        self._votes = self._votes + 1 if vote == self._vote else 1
        self._vote = vote
        if self._votes >= self.CONFIRM:
            self.delay = vote
        return self.delay

    def saturate(self, u: float) -> float:
        """u clipped at the plant's valve limit as far as it is known."""
        limit = self.limit
        return limit if u > limit else -limit if u < -limit else u


class ReadbackLoop:
    """A controller core run from its readback ``u_applied``: the module docstring.

    ``predictor`` (``controller_fmu.delay.PREDICTORS``) is the compensation at a detected delay
    of one step; ``fallback`` the one while no delay is known (None: none). Every core keeps the
    command it assumes held over the last interval in its attribute ``u`` (it advances its
    observers on it). At delay 0 that is set to the readback before the core's step: the command
    really applied (its own last output, clipped where the plant's valve limit is lower). At
    delay 1 the core keeps its own command for the sample, as ``OneStepAhead`` does: the
    observers then take up what the prediction missed. Advancing them on the command really held
    instead (the readback before the step, the predicted interval's command for the look-ahead)
    was measured 2-4 times worse for the ARC (docs/hosts.md).
    """

    def __init__(
        self, core: Any, predictor: str, fallback: str | None = None, forgetting: float = 0.999
    ) -> None:
        self.core = core
        self.detector = DelayDetector()
        self.predictor, self.fallback = predictor, fallback
        # the learned predictor of each ("arx") or None ("model"), by name: one object each, and
        # no reference to the core but self.core (an FMU state keeps no shared references)
        self.arx = {
            name: make_predictor(core, name, forgetting)
            for name in dict.fromkeys((predictor, fallback))
            if name is not None
        }
        self.y_prev = 0.0  # the output of the previous step (the FMU's initial output: 0)
        self.y_before = 0.0  # the one before
        self.compensating = False  # the command is computed one step ahead (delay 1, fallback)

    @property
    def delay(self) -> int | None:
        """The loop delay found: 0, 1 or None (unknown)."""
        return self.detector.delay

    def step(self, t: float, theta: float, p_L: float, u_applied: float, h: float) -> float:
        """The command output at t from the samples at t and the readback at t."""
        core = self.core
        delay = self.detector.update(u_applied, self.y_prev, self.y_before)
        compensating = delay == 1 or (delay is UNKNOWN and self.fallback is not None)
        if compensating != self.compensating and hasattr(core, "use_delay_margin"):
            core.use_delay_margin(compensating)  # the ARC's law at one step of loop delay
        self.compensating = compensating
        if delay is UNKNOWN:
            u = core.step(t, theta, p_L)
            if self.fallback is not None:  # as without a readback: the own outputs as held
                arx = self.arx[self.fallback]
                u = command_ahead(core, arx, t, theta, p_L, h, self.y_prev, self.y_before)
        elif delay == 0:
            core.u = u_applied  # the observers advance on the command really held
            u = core.step(t, theta, p_L)
        else:  # the core advances on its own command for t (see the class docstring)
            if hasattr(core, "u_interval"):  # the ARC's gain estimate: the command really held
                core.u_interval = u_applied
            u = core.step(t, theta, p_L)
            held = self.detector.saturate(self.y_prev)  # held over [t, t + h]
            arx = self.arx[self.predictor]
            u = command_ahead(core, arx, t, theta, p_L, h, held, u_applied)
        self.y_before, self.y_prev = self.y_prev, u
        return u

    def diagnostics(self) -> dict[str, float]:
        return self.core.diagnostics()
