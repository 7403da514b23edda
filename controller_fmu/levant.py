"""Levant's robust exact differentiators, eqs. (27) and (28), in a discrete form for sampled inputs.

Eq. (27) (read with its typos resolved, docs/deviations.md) is Levant's recursive third-order
differentiator of the position f = theta; eq. (28) the second-order one of f = x3:

    z0' = v0,  v0 = -s1 |z0 - f|^(n/(n+1)) sgn(z0 - f) + z1
    z1' = v1,  v1 = -s2 |z1 - v0|^((n-1)/n) sgn(z1 - v0) + z2
    ...
    zn' = vn,  vn = -s_{n+1} sgn(zn - v_{n-1})

so that z_i estimates f^(i): for (27) z1 is the velocity and z2 the acceleration estimate; for
(28) z1 is the rate of x3. Levant's tuning (Levant 2003, "Higher-order sliding modes,
differentiation and output-feedback control", Int. J. Control 76) gives the gains from one
Lipschitz constant L >= |f^(n+1)|: s_{i+1} = lam_{n-i} L^(1/(n+1-i)) with lam = (1.1, 1.5, 2, 3)
(``levant_gains``).

Discretisation: the homogeneous discrete differentiator of Livne and Levant (2014, "Proper
discretization of homogeneous differentiators", Automatica 50), which adds the Taylor terms
tau^s/s! z_{i+s} to each explicit step, so the discrete error keeps the continuous accuracy
order |z_i - f^(i)| <= mu_i L tau^(n+1-i). Each sampling interval [t_prev, t] is covered by
``substeps`` such steps, the input being the first-order hold of the two latest samples
(the straight line from f(t_prev) to f(t)), so that z(t) has used the sample f(t).

Known input (``known_line`` = m): when part of a derivative is known, f^(m+1) = k(t) + phi(t)
with k measured or computed, Levant's differentiator estimates the unknown part only: line m
becomes z_m' = v_m + k, so that z_i still estimates f^(i) for i <= m while z_{m+1} estimates
phi and z_{m+2} its rate (Levant 2003, section 6; the HOSM observer of a system with a known
input, Fridman, Levant, Davila 2007, "Observation of linear systems with unknown inputs via
high-order sliding-modes", Int. J. Syst. Sci. 38). The Taylor terms of the lines i <= m then
carry k and its rate (the first-order hold of k between the two samples, like f).
"""

from __future__ import annotations

import math

# Levant's recursive-form coefficients lam_0 .. lam_5 (lam_0 multiplies L in the last line)
LEVANT_LAMBDAS = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)


def levant_gains(order: int, lipschitz: float) -> tuple[float, ...]:
    """Gains (s_1, ..., s_{n+1}) of eqs. (27)/(28) for order n from one Lipschitz constant L.

    s_{i+1} = lam_{n-i} L^(1/(n+1-i)), Levant (2003): for (27), n = 3, this is
    (3 L^(1/4), 2 L^(1/3), 1.5 L^(1/2), 1.1 L); for (28), n = 2, (2 L^(1/3), 1.5 L^(1/2), 1.1 L).
    """
    if not 1 <= order <= 5:
        raise ValueError(f"differentiator order {order} is outside 1..5")
    if not lipschitz > 0.0:
        raise ValueError(f"Lipschitz constant {lipschitz!r} must be positive")
    return tuple(
        LEVANT_LAMBDAS[order - i] * lipschitz ** (1.0 / (order + 1 - i)) for i in range(order + 1)
    )


class LevantDifferentiator:
    """Eq. (27) (order 3) or eq. (28) (order 2): z[i] estimates the i-th derivative of f."""

    def __init__(
        self,
        gains: tuple[float, ...] | list[float],
        substeps: int = 1,
        known_line: int | None = None,
    ) -> None:
        self.order = len(gains) - 1
        if self.order < 1:
            raise ValueError("a differentiator needs at least two gains")
        if substeps < 1:
            raise ValueError(f"substeps = {substeps!r} must be at least 1")
        if known_line is not None and not 0 <= known_line < self.order:
            raise ValueError(f"known_line = {known_line!r} is outside 0..{self.order - 1}")
        self.known_line = known_line
        self.gains = [float(g) for g in gains]
        n = self.order
        # exponents (n-i)/(n+1-i) of the injection terms, i = 0..n-1
        self.powers = [(n - i) / (n + 1 - i) for i in range(n)]
        self.substeps = int(substeps)
        self.z = [0.0] * (n + 1)
        self._f_prev = 0.0
        self.initialised = False

    def reset(self, f0: float, derivatives: tuple[float, ...] = ()) -> None:
        """Start at z0 = f0 and z_i = the given derivatives (zero if not given)."""
        self.z = [float(f0)] + [0.0] * self.order
        for i, d in enumerate(derivatives[: self.order]):
            self.z[i + 1] = float(d)
        self._f_prev = float(f0)
        self.initialised = True

    def _injections(self, f: float) -> list[float]:
        """The right-hand sides v_0 .. v_n of eq. (27)/(28) at input value f."""
        z, g, p = self.z, self.gains, self.powers
        n = self.order
        v = [0.0] * (n + 1)
        target = f
        for i in range(n):
            e = z[i] - target
            if e > 0.0:
                vi = z[i + 1] - g[i] * e ** p[i]
            elif e < 0.0:
                vi = z[i + 1] + g[i] * (-e) ** p[i]
            else:
                vi = z[i + 1]
            v[i] = vi
            target = vi
        e = z[n] - target
        v[n] = -g[n] if e > 0.0 else g[n] if e < 0.0 else 0.0
        return v

    def _run(
        self, f0: float, df: float, tau: float, m: int, k0: float = 0.0, dk: float = 0.0
    ) -> None:
        """Generic order: ``m`` Livne-Levant sub-steps with the input f0 + df j and, on line
        ``known_line``, the known input k0 + dk j (rate dk / tau)."""
        n = self.order
        line = -1 if self.known_line is None else self.known_line
        taylor = [tau**s / math.factorial(s) for s in range(n + 1)]
        k_rate = dk / tau
        for j in range(m):
            v = self._injections(f0 + df * j)
            known = k0 + dk * j
            z = self.z
            new = [0.0] * (n + 1)
            for i in range(n + 1):
                acc = z[i] + tau * (v[i] + known if i == line else v[i])
                for s in range(2, n + 1 - i):
                    acc += taylor[s] * z[i + s]
                if i < line:  # the s-th derivative of z_i carries k from s = line + 1 - i on
                    acc += taylor[line + 1 - i] * known
                if i <= line and line + 2 <= n:  # and its rate one order higher
                    acc += taylor[line + 2 - i] * k_rate
                new[i] = acc
            self.z = new

    def _run3(
        self, f0: float, df: float, tau: float, m: int, k0: float = 0.0, dk: float = 0.0
    ) -> None:
        """Eq. (27), n = 3, unrolled: the same arithmetic as ``_run`` on local floats; the known
        input k0 + dk j, if any, on line 1 (theta'' = k + phi: z2 estimates phi).

        The lines are advanced in the order z0, z1, z2, z3 (each reads only the older z of the
        lines below it), so no tuple is built; z3 + k_rate, the same sum in z0's and z1's
        Taylor terms, is formed once; tau v3 = -+(tau s4) exactly."""
        g0, g1, g2, g3 = self.gains
        p0, p1, p2 = self.powers
        t2, t3 = tau * tau / 2.0, tau**3 / 6.0
        tg3 = tau * g3
        k_rate = dk / tau
        z0, z1, z2, z3 = self.z
        for j in range(m):
            k = k0 + dk * j
            e = z0 - (f0 + df * j)
            v0 = z1 - g0 * e**p0 if e > 0.0 else z1 + g0 * (-e) ** p0 if e < 0.0 else z1
            e = z1 - v0
            v1 = z2 - g1 * e**p1 if e > 0.0 else z2 + g1 * (-e) ** p1 if e < 0.0 else z2
            e = z2 - v1
            v2 = z3 - g2 * e**p2 if e > 0.0 else z3 + g2 * (-e) ** p2 if e < 0.0 else z3
            e = z3 - v2
            z3k = z3 + k_rate
            z0 = z0 + tau * v0 + t2 * (z2 + k) + t3 * z3k
            z1 = z1 + tau * (v1 + k) + t2 * z3k
            z2 = z2 + tau * v2
            z3 = z3 - tg3 if e > 0.0 else z3 + tg3 if e < 0.0 else z3 + 0.0
        self.z = [z0, z1, z2, z3]

    def _run2(
        self, f0: float, df: float, tau: float, m: int, k0: float = 0.0, dk: float = 0.0
    ) -> None:
        """Eq. (28), n = 2, unrolled: the same arithmetic as ``_run`` on local floats; the known
        input k0 + dk j, if any, on line 0 (x3' = k + phi: z1 estimates phi). Lines advanced in
        order as in ``_run3``."""
        if self.known_line is None:
            self._run2_plain(f0, df, tau, m)
            return
        g0, g1, g2 = self.gains
        p0, p1 = self.powers
        t2 = tau * tau / 2.0
        tg2 = tau * g2
        k_rate = dk / tau
        z0, z1, z2 = self.z
        for j in range(m):
            k = k0 + dk * j
            e = z0 - (f0 + df * j)
            v0 = z1 - g0 * e**p0 if e > 0.0 else z1 + g0 * (-e) ** p0 if e < 0.0 else z1
            e = z1 - v0
            v1 = z2 - g1 * e**p1 if e > 0.0 else z2 + g1 * (-e) ** p1 if e < 0.0 else z2
            e = z2 - v1
            z0 = z0 + tau * (v0 + k) + t2 * (z2 + k_rate)
            z1 = z1 + tau * v1
            z2 = z2 - tg2 if e > 0.0 else z2 + tg2 if e < 0.0 else z2 + 0.0
        self.z = [z0, z1, z2]

    def _run2_plain(self, f0: float, df: float, tau: float, m: int) -> None:
        """Eq. (28) without a known input: ``_run2`` with k = 0, whose additions of +0.0
        change no value but a -0.0 sum (to +0.0), left out."""
        g0, g1, g2 = self.gains
        p0, p1 = self.powers
        t2 = tau * tau / 2.0
        tg2 = tau * g2
        z0, z1, z2 = self.z
        for j in range(m):
            e = z0 - (f0 + df * j)
            v0 = z1 - g0 * e**p0 if e > 0.0 else z1 + g0 * (-e) ** p0 if e < 0.0 else z1
            e = z1 - v0
            v1 = z2 - g1 * e**p1 if e > 0.0 else z2 + g1 * (-e) ** p1 if e < 0.0 else z2
            e = z2 - v1
            z0 = z0 + tau * v0 + t2 * z2
            z1 = z1 + tau * v1
            z2 = z2 - tg2 if e > 0.0 else z2 + tg2 if e < 0.0 else z2 + 0.0
        self.z = [z0, z1, z2]

    def update(
        self, f: float, dt: float, known_prev: float = 0.0, known: float = 0.0
    ) -> list[float]:
        """Advance over a sampling interval of length dt ending at the sample f; return z.

        Livne-Levant step per sub-step of length tau = dt / substeps:
        z_i <- z_i + tau v_i + sum_{s>=2} tau^s / s! z_{i+s}, with the input on the straight line
        between the previous and this sample (first-order hold). With ``known_line`` set, the
        known input goes from ``known_prev`` to ``known`` over the interval (ignored otherwise).
        The first call only initialises (z0 = f).
        """
        if not self.initialised:
            self.reset(f)
            return self.z
        if dt <= 0.0:
            return self.z
        m = self.substeps
        tau = dt / m
        f0 = self._f_prev
        df = (f - f0) / m
        line = self.known_line
        if line is None:
            k0 = dk = 0.0
        else:
            k0, dk = float(known_prev), (known - known_prev) / m
        if self.order == 3 and line in (None, 1):
            self._run3(f0, df, tau, m, k0, dk)
        elif self.order == 2 and line in (None, 0):
            self._run2(f0, df, tau, m, k0, dk)
        else:
            self._run(f0, df, tau, m, k0, dk)
        self._f_prev = float(f)
        return self.z
