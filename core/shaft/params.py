"""Parameters of the flexible (Stodola-Green) shaft with n ball balancers (paper 000, Table 1).

Where Table 1 is silent or ambiguous the defaults are documented choices
(docs/shaft-model.md): C = 30 N s/m ("0.03 N m s" read as 0.03 N s/mm), race radius = R,
c_t = c_r = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from autobalancer.errors import ParameterError
from autobalancer.naming import station_names
from autobalancer.parameters import ParameterSet, param

__all__ = ["MAX_DISKS", "MAX_SECTIONS", "MAX_SUPPORTS", "ShaftParams"]

#: Most shaft sections, supports and disks a rotor may have.
MAX_SECTIONS, MAX_SUPPORTS, MAX_DISKS = 256, 16, 64


@dataclass(frozen=True)
class ShaftParams(ParameterSet):
    """A rotor: a shaft of sections on elastic supports, with disks, ball balancers and
    unbalances (docs/rotor-files.md).

    The shaft runs from z = 0 to ``shaft_length``; every position is measured from its left
    end. Each section has its own cross-section (solid or hollow) and material; the shaft
    is massless (paper 000: density 0 everywhere) or of beam elements with consistent
    translational and rotary inertia, Euler-Bernoulli or Timoshenko (docs/shaft-model.md).
    Supports (any number from two, anywhere on the shaft) are isotropic springs and dampers
    to the ground with a mass on the shaft.

    Defaults: paper 000, Table 1 (massless, uniform, supported at its two ends). Per-item
    parameters take one value for every item or one value per item (``sections``,
    ``supports``, ``disks``, ``balancers``, ``unbalances``).
    """

    model: ClassVar[str] = "flexible-shaft"

    omega: float = param(
        300.0, "rad/s", "shaft speed ω", symbol="ω", label="shaft speed", soft=(10.0, 330.0), gt=0
    )
    sections: int = param(
        1,
        "",
        "number of shaft sections, each of one cross-section and material",
        label="shaft sections",
        ge=1,
        le=MAX_SECTIONS,
        integer=True,
    )
    section_z: tuple[float, ...] = param(
        0.0,
        "m",
        "where each shaft section starts (the first at 0; each ends where the next starts, "
        "the last at shaft_length)",
        label="section start",
        ge=0,
        per="sections",
    )
    youngs_modulus: tuple[float, ...] = param(
        207e9,
        "Pa",
        "E: Young's modulus of each shaft section",
        symbol="E",
        label="Young's modulus",
        gt=0,
        per="sections",
    )
    shear_modulus: tuple[float, ...] = param(
        79.6e9,
        "Pa",
        "G: shear modulus of each shaft section (used with shear deformation)",
        symbol="G",
        label="shear modulus",
        gt=0,
        per="sections",
    )
    shaft_radius: tuple[float, ...] = param(
        0.02,
        "m",
        "outer radius of each shaft section",
        label="shaft radius",
        gt=0,
        per="sections",
    )
    shaft_inner_radius: tuple[float, ...] = param(
        0.0,
        "m",
        "inner radius of each shaft section (0: solid)",
        label="shaft bore radius",
        ge=0,
        per="sections",
    )
    shaft_length: float = param(
        2.0,
        "m",
        "L: length of the shaft, from its left end (z = 0)",
        symbol="L",
        label="shaft length",
        gt=0,
    )
    shaft_density: tuple[float, ...] = param(
        0.0,
        "kg/m³",
        "ρ: density of each shaft section (0 everywhere: the massless shaft of paper 000)",
        symbol="ρ",
        label="shaft density",
        ge=0,
        per="sections",
    )
    shear_deformation: int = param(
        0,
        "",
        "1: Timoshenko beam elements (shear deformation, Cowper's coefficient); 0: Euler-Bernoulli",
        label="shear deformation",
        ge=0,
        le=1,
        integer=True,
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
    supports: int = param(
        2,
        "",
        "number of elastic supports (bearings)",
        label="number of supports",
        ge=2,
        le=MAX_SUPPORTS,
        integer=True,
    )
    support_z: tuple[float, ...] = param(
        (),
        "m",
        "axial position of each support from the shaft's left end (default: its two ends)",
        symbol="z_s",
        label="support position",
        ge=0,
        per="supports",
    )
    support_mass: tuple[float, ...] = param(
        1.0,
        "kg",
        "Ms_i: mass of each support (> 0 on a massless shaft)",
        symbol="Ms",
        label="support mass",
        ge=0,
        per="supports",
    )
    support_stiffness: tuple[float, ...] = param(
        5.0e4,
        "N/m",
        "K_i: stiffness of each support",
        symbol="K",
        label="support stiffness",
        gt=0,
        per="supports",
    )
    support_damping: tuple[float, ...] = param(
        30.0,
        "N s/m",
        "C_i: damping of each support",
        symbol="C",
        label="support damping",
        ge=0,
        per="supports",
    )
    disks: int = param(
        0,
        "",
        "number of rigid disks on the shaft (besides the balancers' own)",
        label="number of disks",
        ge=0,
        le=MAX_DISKS,
        integer=True,
    )
    disk_z: tuple[float, ...] = param(
        1.0,
        "m",
        "axial position of each disk from the shaft's left end",
        symbol="z_d",
        label="disk position",
        ge=0,
        per="disks",
    )
    disk_mass: tuple[float, ...] = param(
        1.0, "kg", "mass of each disk", symbol="m_d", label="disk mass", ge=0, per="disks"
    )
    disk_polar_inertia: tuple[float, ...] = param(
        0.0,
        "kg m²",
        "I_p: polar moment of inertia of each disk",
        symbol="I_p",
        label="disk polar inertia",
        ge=0,
        per="disks",
    )
    disk_diametral_inertia: tuple[float, ...] = param(
        0.0,
        "kg m²",
        "I_d: diametral moment of inertia of each disk",
        symbol="I_d",
        label="disk diametral inertia",
        ge=0,
        per="disks",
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
        "axial position of each balancer from the shaft's left end",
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
        "axial position of each unbalance from the shaft's left end",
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

    def __post_init__(self) -> None:
        if isinstance(self.support_z, tuple | list) and len(self.support_z) == 0:
            # the two ends; values that are not numbers are reported by the validation
            ends = (0.0, self.shaft_length)
            if str(self.supports).strip() not in ("2", "2.0"):
                raise ParameterError(
                    "parameter 'support_z' needs the position of every support (only two "
                    "supports default to the shaft's ends)"
                )
            object.__setattr__(self, "support_z", ends)
        super().__post_init__()

    def replace(self, **overrides):
        """A copy with some parameters changed; supports at the shaft's two ends stay at
        its ends when only its length changes."""
        if "shaft_length" in overrides and "support_z" not in overrides:
            if self.supports == 2 and self.support_z == (0.0, self.shaft_length):
                overrides = {**overrides, "support_z": []}
        return super().replace(**overrides)

    @property
    def massive(self) -> bool:
        """True when any shaft section has mass (density > 0)."""
        return any(rho > 0 for rho in self.shaft_density)

    def stations(self) -> dict[str, float]:
        """Every station's position, m, by name: rs1.. (supports), rb1.. (balancers),
        rim1.. (unbalance planes), rd1.. (disks)."""
        names = station_names(self.supports, self.balancers, self.unbalances, self.disks)
        z = (*self.support_z, *self.balancer_z, *self.unbalance_z, *self.disk_z)
        return dict(zip(names, map(float, z), strict=True))

    def section_ends(self) -> tuple[float, ...]:
        """Where each section ends, m: the next section's start, the last at shaft_length."""
        return (*self.section_z[1:], self.shaft_length)

    def check(self) -> None:
        starts, ends = self.section_z, self.section_ends()
        if starts[0] != 0.0 or any(b <= a for a, b in zip(starts, ends, strict=True)):
            raise ParameterError(
                "parameter 'section_z' must start at 0 and increase, each section ending "
                f"before the next (the last at shaft_length = {self.shaft_length:g} m); "
                f"got {', '.join(f'{z:g}' for z in starts)} m"
            )
        for ro, ri in zip(self.shaft_radius, self.shaft_inner_radius, strict=True):
            if ri >= ro:
                raise ParameterError(
                    f"parameter 'shaft_inner_radius' ({ri:g} m) must be smaller than "
                    f"shaft_radius ({ro:g} m)"
                )
        if len(set(self.support_z)) < 2:
            raise ParameterError("parameter 'support_z' must hold at least two distinct positions")
        if not self.massive and min(self.support_mass) <= 0:
            raise ParameterError(
                "parameter 'support_mass' must be > 0 at every support of a massless shaft "
                "(shaft_density = 0): a point without mass has no equation of motion"
            )
        for name in ("support_z", "disk_z", "balancer_z", "unbalance_z"):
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
