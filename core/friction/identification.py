r"""Friction identification from a slip experiment (paper 001, Sec. 6.1, Eq. 8).

The table is clamped and one ball rides in the race. The drive speed is held until the
ball sticks, then changed with a growing acceleration until the ball starts to slip. With
the ball sticking (:math:`\beta' = \beta'' = 0`) its equation of motion gives the
friction force it needs and the normal force it feels:

.. math::

    F_T = \Big(mL - \frac{2J}{d}\Big)\dot\Omega, \qquad N = mL\Omega^2,

so at the moment of slip :math:`\mu = |F_T| / N`. (Paper 001 prints
:math:`F_T = -(mL - 2J/d)\dot\Omega_{slip}`; the sign depends only on the direction in which
F_T is counted and drops out of μ.)
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

from autobalancer.errors import ParameterError
from autobalancer.friction.params import FrictionParams
from autobalancer.results import Result, Table

__all__ = ["FrictionEstimate", "friction_from_slip", "identify_friction"]


def friction_from_slip(
    omega_dot_slip: float,
    omega_slip: float,
    *,
    mass: float,
    race_radius: float,
    diameter: float,
    inertia: float,
) -> float:
    """μ = |F_T| / F_N from the drive acceleration (rad/s^2) and speed (rad/s) at slip (Eq. 8)."""
    for name, value in (("omega_dot_slip", omega_dot_slip), ("omega_slip", omega_slip)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ParameterError(f"{name} must be a number (got {value!r})")
    if not omega_slip > 0 or omega_slip == math.inf:
        raise ParameterError(f"omega_slip must be a finite number > 0 rad/s (got {omega_slip!r})")
    if not math.isfinite(omega_dot_slip):
        raise ParameterError(f"omega_dot_slip must be a finite number (got {omega_dot_slip!r})")
    for name, value in (("mass", mass), ("race_radius", race_radius), ("diameter", diameter)):
        if not value > 0:
            raise ParameterError(f"{name} must be > 0 (got {value!r})")
    friction = (mass * race_radius - 2.0 * inertia / diameter) * omega_dot_slip
    normal = mass * race_radius * omega_slip * omega_slip  # inf, not OverflowError
    mu = abs(friction) / normal if normal > 0 else math.inf
    if not math.isfinite(mu):
        raise ParameterError(
            f"the slip at omega_slip = {omega_slip:g} rad/s with omega_dot_slip = "
            f"{omega_dot_slip:g} rad/s² gives no finite friction coefficient (the normal "
            f"force m L Ω² = {normal:g} N is too small for the friction force)"
        )
    return mu


@dataclass(frozen=True)
class FrictionEstimate(Result):
    """The friction coefficient ``mu`` of Eq. 8 from the drive acceleration
    ``omega_dot_slip`` (rad/s²) and speed ``omega_slip`` (rad/s) at which the ball slipped."""

    FIELDS: ClassVar[dict[str, str]] = {
        "mu": "friction coefficient between ball and race",
        "omega_dot_slip": "drive acceleration at slip, rad/s²",
        "omega_slip": "drive speed at slip, rad/s",
    }

    mu: float
    omega_dot_slip: float
    omega_slip: float

    def _dict(self) -> dict:
        return {"mu": self.mu, "omega_dot_slip": self.omega_dot_slip, "omega_slip": self.omega_slip}

    def columns(self) -> Table:
        """One row: the three values of :meth:`to_dict`."""
        return {key: [value] for key, value in self._dict().items()}


def identify_friction(
    params: FrictionParams, omega_dot_slip: float, omega_slip: float
) -> FrictionEstimate:
    """:func:`friction_from_slip` with the first ball of ``params`` (mass, diameter,
    inertia) in the race of radius ``params.race_radius``."""
    mu = friction_from_slip(
        omega_dot_slip,
        omega_slip,
        mass=params.ball_mass[0],
        race_radius=params.race_radius,
        diameter=params.ball_diameter[0],
        inertia=params.ball_inertia[0],
    )
    return FrictionEstimate(mu, omega_dot_slip, omega_slip)
