"""Parameters of the flexible (Stodola-Green) shaft with n ball balancers (paper 000, Table 1).

Where Table 1 is silent or ambiguous the defaults are documented choices
(docs/shaft-model.md): C = 30 N s/m ("0.03 N m s" read as 0.03 N s/mm), race radius = R,
c_t = c_r = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from autobalancer.errors import ParameterError
from autobalancer.parameters import ParameterSet, param

__all__ = ["ShaftParams"]


@dataclass(frozen=True)
class ShaftParams(ParameterSet):
    """Euler-Bernoulli shaft on two elastic supports with balancers and unbalances: massless
    (paper 000) or, with a density, of beam elements with consistent translational and
    rotary inertia (docs/shaft-model.md).

    Defaults: paper 000, Table 1 (massless). Per-support parameters take one value or two;
    per-balancer ones one value or ``balancers``; per-unbalance ones one value or
    ``unbalances``.
    """

    model: ClassVar[str] = "flexible-shaft"

    omega: float = param(
        300.0, "rad/s", "shaft speed ω", symbol="ω", label="shaft speed", soft=(10.0, 330.0), gt=0
    )
    youngs_modulus: float = param(
        207e9, "Pa", "E: Young's modulus of the shaft", symbol="E", label="Young's modulus", gt=0
    )
    shaft_radius: float = param(
        0.02, "m", "radius of the shaft cross-section", label="shaft radius", gt=0
    )
    shaft_length: float = param(
        2.0, "m", "L: distance between the supports", symbol="L", label="shaft length", gt=0
    )
    shaft_density: float = param(
        0.0,
        "kg/m³",
        "ρ: density of the shaft (0: the massless shaft of paper 000)",
        symbol="ρ",
        label="shaft density",
        ge=0,
    )
    shaft_elements: int = param(
        4,
        "",
        "beam elements between neighbouring stations (of a shaft with mass)",
        label="elements per span",
        ge=1,
        le=32,
        integer=True,
    )
    support_mass: tuple[float, ...] = param(
        1.0, "kg", "Ms_i: mass of each support", symbol="Ms", label="support mass", gt=0, per=2
    )
    support_stiffness: tuple[float, ...] = param(
        5.0e4,
        "N/m",
        "K_i: stiffness of each support",
        symbol="K",
        label="support stiffness",
        gt=0,
        per=2,
    )
    support_damping: tuple[float, ...] = param(
        30.0,
        "N s/m",
        "C_i: damping of each support",
        symbol="C",
        label="support damping",
        ge=0,
        per=2,
    )
    balancers: int = param(
        2,
        "",
        "n: number of ball balancers",
        symbol="n",
        label="number of balancers",
        ge=0,
        le=16,
        integer=True,
    )
    balancer_z: tuple[float, ...] = param(
        (0.5, 1.5),
        "m",
        "axial position of each balancer from support 1",
        symbol="z_b",
        label="axial position",
        ge=0,
        per="balancers",
    )
    balancer_mass: tuple[float, ...] = param(
        12.0,
        "kg",
        "Mb_j: mass of each balancer disk",
        symbol="Mb",
        label="disk mass",
        gt=0,
        per="balancers",
    )
    balancer_radius: tuple[float, ...] = param(
        0.12,
        "m",
        "R_j: disk radius (inertias by Eq. 50)",
        symbol="R",
        label="disk radius",
        gt=0,
        per="balancers",
    )
    balancer_eccentricity: tuple[float, ...] = param(
        1e-6,
        "m",
        "eps_b_j: eccentricity of each disk",
        symbol="ε_b",
        label="disk eccentricity",
        ge=0,
        per="balancers",
    )
    race_radius: tuple[float, ...] = param(
        0.12,
        "m",
        "radius of the ball race of each balancer",
        label="race radius",
        gt=0,
        per="balancers",
    )
    balls_per_balancer: int = param(
        2,
        "",
        "p: balls in each balancer",
        symbol="p",
        label="balls per balancer",
        ge=1,
        le=32,
        integer=True,
    )
    ball_mass: tuple[float, ...] = param(
        0.51, "kg", "m: mass of each ball", symbol="m", label="ball mass", gt=0, per="balancers"
    )
    ball_damping: tuple[float, ...] = param(
        3.6,
        "N m s",
        "D_j: fluid drag coefficient per ball",
        symbol="D",
        label="fluid drag per ball",
        soft=(0.0, 10.0),
        ge=0,
        per="balancers",
    )
    balancer_translational_damping: tuple[float, ...] = param(
        0.0,
        "N s/m",
        "ct_j: translational damping of each disk",
        symbol="c_t",
        label="translational disk damping",
        ge=0,
        per="balancers",
    )
    balancer_rotational_damping: tuple[float, ...] = param(
        0.0,
        "N m s",
        "cr_j: rotational (tilt) damping of each disk",
        symbol="c_r",
        label="rotational disk damping",
        ge=0,
        per="balancers",
    )
    unbalances: int = param(
        1,
        "",
        "q: number of point unbalances",
        symbol="q",
        label="number of unbalances",
        ge=0,
        le=16,
        integer=True,
    )
    unbalance_z: tuple[float, ...] = param(
        1.0,
        "m",
        "axial position of each unbalance from support 1",
        label="axial position",
        ge=0,
        per="unbalances",
    )
    unbalance_mass: tuple[float, ...] = param(
        1.9,
        "kg",
        "m_im: mass of each unbalance",
        symbol="m_im",
        label="unbalance mass",
        gt=0,
        per="unbalances",
    )
    unbalance_eccentricity: tuple[float, ...] = param(
        0.1,
        "m",
        "l: distance of each unbalance from the shaft axis",
        symbol="l",
        label="unbalance eccentricity",
        ge=0,
        per="unbalances",
    )
    unbalance_angle: tuple[float, ...] = param(
        0.0, "rad", "angular position of each unbalance", label="unbalance angle", per="unbalances"
    )

    def check(self) -> None:
        for name in ("balancer_z", "unbalance_z"):
            for z in getattr(self, name):
                if z > self.shaft_length:
                    raise ParameterError(
                        f"parameter '{name}' must lie on the shaft, between 0 and "
                        f"shaft_length = {self.shaft_length:g} m (got {z:g} m)"
                    )
        for R, race in zip(self.balancer_radius, self.race_radius, strict=True):
            if race > R:
                raise ParameterError(
                    f"parameter 'race_radius' ({race:g} m) must not exceed "
                    f"balancer_radius ({R:g} m)"
                )
