"""A simulated slip experiment (paper 001, Sec. 6.1) to check Eq. 8 against a known μ.

:class:`SlipExperiment` simulates the experiment that
:func:`autobalancer.friction.identification.friction_from_slip` evaluates (clamped table, one
ball, growing drive acceleration) with the stick-slip integrator, so the formula can be
checked against the μ simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError
from autobalancer.numerics.moreau_jean import dense_implicit_update, moreau_jean_step

__all__ = ["SlipExperiment"]


@dataclass
class SlipExperiment:
    """One ball in a clamped race, driven by Ω(t) = Ω0 + ½ j t² (jerk j, rad/s^3).

    Coordinate β (rad), with :math:`I\\beta'' + (mL^2 - 2JL/d)\\dot\\Omega = L F_T`,
    :math:`I = mL^2 + J(2L/d)^2`, :math:`|F_T| \\le \\mu N`, :math:`N = mL(\\beta' + \\Omega)^2`.
    """

    mass: float
    race_radius: float
    diameter: float
    inertia: float
    mu: float
    omega0: float
    jerk: float
    ndof: int = 1

    def __post_init__(self) -> None:
        self.frictional = np.array([0])

    def omega(self, t: float) -> float:
        return self.omega0 + 0.5 * self.jerk * t**2

    def domega(self, t: float) -> float:
        return self.jerk * t

    def implicit_update(self, q, v, t, h, theta):
        L, m, J, d = self.race_radius, self.mass, self.inertia, self.diameter
        inertia = m * L**2 + J * (2 * L / d) ** 2
        f = np.full_like(q, -(m * L**2 - 2 * J * L / d) * self.domega(t))
        mass = np.full((q.shape[0], 1, 1), inertia)
        return dense_implicit_update(mass, f, np.zeros_like(mass), self.frictional, h, theta)

    def friction_bound(self, q, v, a, t):
        L = self.race_radius
        return L * self.mu * self.mass * L * (v + self.omega(t)) ** 2

    def run(self, dt: float, t_max: float) -> tuple[float, float, NDArray]:
        """Integrate from stick until the ball slips; returns (Ω', Ω) at slip and β'(t)."""
        q = np.zeros((1, 1))
        v = np.zeros((1, 1))
        a = np.zeros((1, 1))
        t = 0.0
        history = []
        while t < t_max:
            step = moreau_jean_step(self, q, v, a, t, dt)
            if not step.stick[0, 0]:
                return self.domega(t + 0.5 * dt), self.omega(t + 0.5 * dt), np.asarray(history)
            q, v, a = step.q, step.v, step.a
            history.append(v[0, 0])
            t += dt
        raise ConvergenceError(f"the ball did not slip within t_max = {t_max:g} s")
