r"""A seeded random family of flexible-shaft rotors with ball balancers, for property tests.

:func:`random_rotor` draws a rotor from nondimensional groups at a unit scale (shaft length
1 m, disks of about 1 kg, supports of about 10⁴ N/m) and then scales all masses, lengths
and times (:func:`scaled`), so that the family spans gram-and-centimetre laboratory rigs
and tonne-and-metre machines with the same dimensionless physics (seeds 0 to 49: total
masses 4 g to 2.9 t, shaft lengths 2.5 cm to 9.4 m, E up to 1.2e16 Pa, ω from 7 to
19 000 rad/s). Every draw comes from the generator passed in, so a seed gives the same
rotor on every machine.

The groups (dimensionless; "log" means log-uniform):

* **layout**: n = 1, 2, 3 balancers (probabilities 0.65, 0.2, 0.15) with p = 2, 3, 4
  balls each (0.5, 0.25, 0.25; the same p for all), q = 1 to 3 point unbalances, every
  station anywhere on the shaft; with probability 0.2 the first balancer sits in the
  plane of an unbalance (perfect balancing is possible). Disks of 0.5 to 2 kg, radius
  R 0.05 to 0.2 L, race radius 0.6 to 1 R, eccentricity 1e-5 to 1e-3 of the race (log);
  supports of 3 % to 30 % of the disks' mass (log); unbalances of 1 % to 10 % of it (log,
  shared among them) at 0.3 to 1 times the mean disk radius, at random angles;
* **capacity** :math:`c = \sum_j p\,m_j\rho_j / |U|` of the balls over the static
  unbalance :math:`U = \sum_t m_t l_t e^{i\gamma_t}`, log in [0.7, 12], the same
  :math:`m_j\rho_j` in every balancer: about 13 % of the members cannot be balanced at
  all (c < 1);
* **stiffness ratio** :math:`\kappa = \bar K / (48 EI/L^3)` of the supports
  (:math:`K_i` about 10⁴ N/m) over the shaft's midspan stiffness, log in [1e-3, 10] with one
  balancer and in [1e-3, 1] with more (several balancers on a very flexible shaft mostly
  end in limit cycles, and a limit cycle costs a run its whole time): from a nearly rigid
  shaft on soft supports to a flexible shaft on stiff ones; the shaft radius is 0.005 to
  0.03 L and E follows;
* **damping**: the supports :math:`C_i = 2\zeta\sqrt{K_i M/2}`, :math:`\zeta` log in
  [0.05, 0.25] (M the total mass: the damping ratio of the bounce on the supports); with
  probability 0.7 the disks :math:`c_{t,j} = 2\zeta_t M_{b,j}\,\omega_1`, :math:`\zeta_t`
  log in [0.01, 0.1], which damps bending modes that stiff supports cannot (otherwise
  :math:`c_t = 0`, as in the paper);
* **speed**, from the natural frequencies with the balls' mass
  (:func:`natural_frequencies`), :math:`\omega_{(k)}` the lower one of the k-th pair:
  15 % subcritical, :math:`\omega/\omega_{(1)}` log in [0.3, 0.7], the others between the
  second and the third pair, :math:`\omega` log in :math:`[1.3\,\omega_{(2)},
  \omega_{(3)}/1.25]`, where a ball balancer can work; never within 15 % of any natural
  frequency (there the whirl leaves the small-deflection model);
* **ball drag** through :math:`\omega\tau_j`, :math:`\tau_j = m_j\rho_j^2/D_j`: the decay
  of the balls' modes is fastest at about :math:`\omega\tau_j = 1/\sqrt{2\mu_j}`,
  :math:`\mu_j = m_j/M` (:func:`~autobalancer.shaft.response.rest_scales`), and
  :math:`\omega\tau_j\sqrt{2\mu_j}` is log in [0.15, 1.5] (the heavier side: light drag
  lets balls lag the shaft in limit cycles);
* **scales**: masses × :math:`10^k`, :math:`k` uniform in [-3, 3]; lengths ×
  :math:`10^m`, :math:`m = k/3 + [-1, 0]`; times × :math:`10^n`, :math:`n \in [-1, 1]`.

* **shaft mass** (``massive=True`` only; the other draws are then those of the massless
  family but for this one): the shaft's own mass :data:`SHAFT_SHARE` (log, 5 % to 50 %)
  of the disks', in two beam elements per span (seeds 0 to 9 of the stream 15: total
  masses 2.7 g to 1.7 t, shaft lengths 1.7 cm to 4.9 m);

A draw is made again where a supercritical speed has no such window
(:math:`\omega_{(3)} \le 1.7\,\omega_{(2)}`), falls within 15 % of a natural frequency, or
where the slowest motion is estimated to decay slower than :data:`SLOWEST` ω
(:func:`random_rotor`).
"""

from __future__ import annotations

import math

import numpy as np

from autobalancer.presets import load
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import rest_scales

__all__ = ["SHAFT_SHARE", "SLOWEST", "random_rotor", "scaled"]

#: Smallest estimated decay rate of a member's slowest motion, relative to ω.
SLOWEST = 2e-3

#: Mass of a massive member's shaft over its disks' (log-uniform between).
SHAFT_SHARE = (0.05, 0.5)

_BASE_UNITS = {
    "": (0, 0, 0),
    "rad": (0, 0, 0),
    "kg": (1, 0, 0),
    "m": (0, 1, 0),
    "m²": (0, 2, 0),
    "m³": (0, 3, 0),
    "s": (0, 0, 1),
    "N": (1, 1, -2),
    "Pa": (1, -1, -2),
}


def _dimension(unit: str) -> tuple[int, int, int]:
    """Exponents of (mass, length, time) of a unit such as "N s/m" or "rad/s"."""
    numerator, _, denominator = unit.partition("/")
    total = np.zeros(3, dtype=int)
    for sign, part in ((1, numerator), (-1, denominator)):
        for token in part.split():
            total += sign * np.asarray(_BASE_UNITS[token])
    return int(total[0]), int(total[1]), int(total[2])


def scaled(
    params: ShaftParams, *, mass: float = 1.0, length: float = 1.0, time: float = 1.0
) -> ShaftParams:
    """The same rotor in other units: every mass × ``mass``, length × ``length`` and time ×
    ``time``, so each parameter of unit kg^a m^b s^c is multiplied by mass^a length^b time^c
    (read from its declared unit). Its motion is the same in nondimensional time ωt."""
    values = {}
    for name, spec in ShaftParams.specs().items():
        if spec.integer:
            continue
        a, b, c = _dimension(spec.unit)
        factor = mass**a * length**b * time**c
        value = getattr(params, name)
        values[name] = [v * factor for v in value] if isinstance(value, tuple) else value * factor
    return params.replace(**values)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, size=None):
    return np.exp(rng.uniform(math.log(lo), math.log(hi), size))


def random_rotor(rng: np.random.Generator, *, massive: bool = False) -> ShaftParams:
    """A rotor of the family (module docstring), drawn with ``rng``; SI units. ``massive``:
    the shaft has its own mass (:data:`SHAFT_SHARE` of the disks', log-uniform; two beam
    elements per span); without it the draws are those of the massless family.

    Draws whose slowest motion is estimated to decay slower than :data:`SLOWEST` ω
    (:func:`~autobalancer.shaft.response.rest_scales`) are drawn again: the model has no
    material damping, and a bending mode that barely moves the dampers would ring for
    tens of thousands of revolutions.
    """
    for _ in range(100):
        rotor = _draw(rng, massive)
        if rotor is not None and rest_scales(rotor).decay >= SLOWEST * rotor.omega:
            k = rng.uniform(-3.0, 3.0)
            return scaled(
                rotor,
                mass=10.0**k,
                length=10.0 ** (k / 3 + rng.uniform(-1.0, 0.0)),
                time=10.0 ** rng.uniform(-1.0, 1.0),
            )
    raise RuntimeError("no rotor of the family decays fast enough in 100 draws")


def _draw(rng: np.random.Generator, massive: bool = False) -> ShaftParams | None:
    """A rotor of the family at the unit scale (shaft length 1 m), or None where a
    supercritical draw has no window between its second and third pair of natural
    frequencies or the speed falls within 15 % of a natural frequency."""
    n = int(rng.choice((1, 2, 3), p=(0.65, 0.2, 0.15)))
    p = int(rng.choice((2, 3, 4), p=(0.5, 0.25, 0.25)))
    q = int(rng.integers(1, 4))
    L = 1.0
    unbalance_z = rng.uniform(0.0, L, q)
    balancer_z = rng.uniform(0.0, L, n)
    if rng.random() < 0.2:
        balancer_z[0] = unbalance_z[rng.integers(q)]
    balancer_mass = rng.uniform(0.5, 2.0, n)
    disks = float(balancer_mass.sum())
    support_mass = _log_uniform(rng, 0.03, 0.3, 2) * disks
    unbalance_mass = _log_uniform(rng, 0.01, 0.1, q) * disks / q
    balancer_radius = rng.uniform(0.05, 0.2, n) * L
    race_radius = balancer_radius * rng.uniform(0.6, 1.0, n)
    unbalance_eccentricity = rng.uniform(0.3, 1.0, q) * float(balancer_radius.mean())
    unbalance_angle = rng.uniform(0.0, 2 * math.pi, q)
    static = abs(np.sum(unbalance_mass * unbalance_eccentricity * np.exp(1j * unbalance_angle)))
    capacity = _log_uniform(rng, 0.7, 12.0) * static  # Σ_j p m_j ρ_j, kg m
    ball_mass = capacity / (n * p * race_radius)  # the same m ρ in every balancer
    total = float(support_mass.sum() + disks + p * ball_mass.sum() + unbalance_mass.sum())
    support_stiffness = 1e4 * _log_uniform(rng, 0.6, 1.6, 2)
    kappa = _log_uniform(rng, 1e-3, 10.0 if n == 1 else 1.0)
    EI = float(support_stiffness.mean()) * L**3 / (48 * kappa)
    shaft_radius = rng.uniform(0.005, 0.03) * L
    shaft = float(_log_uniform(rng, *SHAFT_SHARE)) * disks if massive else 0.0  # kg
    total += shaft
    zeta = _log_uniform(rng, 0.05, 0.25)
    rotor = load("flexible-shaft").params.replace(
        youngs_modulus=4 * EI / (math.pi * shaft_radius**4),
        shaft_radius=shaft_radius,
        shaft_length=L,
        shaft_density=shaft / (math.pi * shaft_radius**2 * L),
        shaft_elements=2,
        support_mass=support_mass.tolist(),
        support_stiffness=support_stiffness.tolist(),
        support_damping=(2 * zeta * np.sqrt(support_stiffness * total / 2)).tolist(),
        balancers=n,
        balancer_z=balancer_z.tolist(),
        balancer_mass=balancer_mass.tolist(),
        balancer_radius=balancer_radius.tolist(),
        balancer_eccentricity=(race_radius * _log_uniform(rng, 1e-5, 1e-3, n)).tolist(),
        race_radius=race_radius.tolist(),
        balls_per_balancer=p,
        ball_mass=ball_mass.tolist(),
        balancer_translational_damping=0.0,
        balancer_rotational_damping=0.0,
        unbalances=q,
        unbalance_z=unbalance_z.tolist(),
        unbalance_mass=unbalance_mass.tolist(),
        unbalance_eccentricity=unbalance_eccentricity.tolist(),
        unbalance_angle=unbalance_angle.tolist(),
    )
    critical = natural_frequencies(rotor, balls=True)
    w1, w2, w3 = (float(critical[k]) for k in (0, 2, 4))  # the first three pairs
    if rng.random() < 0.15:
        lo, hi = 0.3 * w1, 0.7 * w1
    elif w3 > 1.7 * w2:
        lo, hi = 1.3 * w2, w3 / 1.25
    else:
        return None
    omega = float(_log_uniform(rng, lo, hi))
    if np.min(np.abs(omega / critical - 1)) < 0.15:
        return None
    zeta_t = _log_uniform(rng, 0.01, 0.1) if rng.random() < 0.7 else 0.0
    ct = 2 * zeta_t * balancer_mass * w1
    omega_tau = _log_uniform(rng, 0.15, 1.5, n) / np.sqrt(2 * ball_mass / total)
    return rotor.replace(
        omega=omega,
        balancer_translational_damping=ct.tolist(),
        ball_damping=(ball_mass * race_radius**2 * omega / omega_tau).tolist(),
    )
