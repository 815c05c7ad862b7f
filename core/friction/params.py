"""Parameters of the planar ball balancer with dry friction (paper 001, Table 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from autobalancer.errors import ParameterError
from autobalancer.parameters import ParameterSet, param

__all__ = ["FrictionParams"]


@dataclass(frozen=True)
class FrictionParams(ParameterSet):
    """A rigid rotor with a ball balancer on an isotropically suspended table.

    The defaults are the CD-ROM test rig of paper 001, Table 1. Per-ball
    parameters take one value (applied to every ball) or one value per ball.
    """

    model: ClassVar[str] = "friction"

    omega: float = param(
        216.4,
        "rad/s",
        "drive speed Ω of rotor and balancer",
        symbol="Ω",
        label="drive speed",
        soft=(100.0, 800.0),
        gt=0,
    )
    table_mass: float = param(
        0.324,
        "kg",
        "M_T: table, motor, balancer and disc without balls and unbalance",
        symbol="M_T",
        label="table mass",
        gt=0,
    )
    support_stiffness: float = param(
        1.07e4,
        "N/m",
        "k: isotropic suspension stiffness",
        symbol="k",
        label="suspension stiffness",
        gt=0,
    )
    support_damping: float = param(
        1.28,
        "N s/m",
        "b: isotropic suspension damping",
        symbol="b",
        label="suspension damping",
        ge=0,
    )
    unbalance_mass: float = param(
        5.6e-4, "kg", "m_I: point unbalance mass", symbol="m_I", label="unbalance mass", ge=0
    )
    unbalance_eccentricity: float = param(
        3.7e-3,
        "m",
        "e: distance of the unbalance from the balancer centre",
        symbol="e",
        label="unbalance eccentricity",
        ge=0,
    )
    race_radius: float = param(
        1.15e-2,
        "m",
        "L: distance of a ball centre from the balancer centre",
        symbol="L",
        label="race radius",
        gt=0,
    )
    balls: int = param(
        2,
        "",
        "number of balls in the race",
        symbol="n",
        label="number of balls",
        ge=1,
        le=64,
        integer=True,
    )
    ball_mass: tuple[float, ...] = param(
        1.4e-4, "kg", "m_i: mass of each ball", symbol="m", label="ball mass", gt=0, per="balls"
    )
    ball_diameter: tuple[float, ...] = param(
        3.0e-3,
        "m",
        "d_i: diameter of each ball",
        symbol="d",
        label="ball diameter",
        gt=0,
        per="balls",
    )
    ball_inertia_factor: tuple[float, ...] = param(
        0.4,
        "",
        "κ_i in J_i = κ_i m_i (d_i/2)^2 (0.4: solid sphere; 0: no rolling inertia)",
        symbol="κ",
        label="rolling inertia factor",
        ge=0,
        le=1,
        per="balls",
    )
    mu: tuple[float, ...] = param(
        2.75e-3,
        "",
        "μ_i: Coulomb coefficient of the ball-race resistance",
        symbol="μ",
        label="Coulomb coefficient",
        soft=(0.0, 0.01),
        ge=0,
        le=1,
        per="balls",
    )
    ball_damping: tuple[float, ...] = param(
        1.0e-5,
        "N m s",
        "c_i: viscous drag torque -c_i dβ_i/dt of the viscous variant",
        symbol="c",
        label="viscous ball damping",
        soft=(0.0, 1e-4),
        ge=0,
        per="balls",
    )

    def check(self) -> None:
        d_max = max(self.ball_diameter)
        if d_max >= self.race_radius:
            raise ParameterError(
                f"balls do not fit the race: ball_diameter {d_max:g} m must be < "
                f"race_radius {self.race_radius:g} m"
            )
        if self.balls >= 2:
            # Neighbouring centres on a circle of radius L are at least 2 L sin(π/n) apart
            # when the balls are spread evenly: the race holds n balls only if that is >= d.
            need = d_max / (2.0 * math.sin(math.pi / self.balls))
            if self.race_radius < need:
                raise ParameterError(
                    f"balls do not fit the race: {self.balls} balls of diameter {d_max:g} m "
                    f"need race_radius >= {need:.4g} m (got {self.race_radius:g} m)"
                )

    @property
    def ball_inertia(self) -> tuple[float, ...]:
        """J_i = κ_i m_i (d_i/2)^2, kg m^2: inertia of each ball about its own centre."""
        return tuple(
            k * m * (d / 2.0) ** 2
            for k, m, d in zip(
                self.ball_inertia_factor, self.ball_mass, self.ball_diameter, strict=True
            )
        )

    @property
    def total_mass(self) -> float:
        """M = M_T + m_I + Σ m_i, kg."""
        return self.table_mass + self.unbalance_mass + sum(self.ball_mass)
