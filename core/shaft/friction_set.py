r"""Equilibrium sets of ball balancers with Coulomb friction on the flexible shaft.

With dry friction a ball need not sit where the torque on it vanishes: it stays at rest on
its race wherever friction can hold it (paper 001, Eq. 7, for the planar balancer). On the
shaft, with every ball held at its angle :math:`\varphi` (rad, in the rotating frame) and
the speed ω (rad/s) constant, the rotating-frame statics of the deflections are, to first
order in the deflections (the linear problem of :mod:`autobalancer.shaft.balancing`),

.. math:: J\,u + F_0 + \sum_j G_j\,c_j = 0, \qquad
    c_j = m_j\rho_j \sum_l e^{i\varphi_{jl}}\ \mathrm{(kg\,m)},

so that every station's whirl :math:`w` (complex, m, rotating frame) is affine in the
corrections :math:`c_j`. Ball l of balancer j, of mass :math:`m_j` on a race of radius
:math:`\rho_j` about its station's whirl :math:`w_j`, moves on the circle
:math:`w_j + \rho_j e^{i\varphi}` about the bearing axis; its acceleration is
:math:`-\omega^2 (w_j + \rho_j e^{i\varphi})`. The race must supply it: along the race's
radius the normal force (N)

.. math:: N = m_j\omega^2\big(\rho_j + \mathrm{Re}(w_j e^{-i\varphi})\big),

and along the race the tangential force :math:`F_T = -m_j\omega^2\,\mathrm{Im}(w_j
e^{-i\varphi})`, which friction (coefficient :math:`\mu_j`) can supply while

.. math:: |\mathrm{Im}(w_j e^{-i\varphi})|
    \le \mu_j\big(\rho_j + \mathrm{Re}(w_j e^{-i\varphi})\big).

The ball angles where every ball of every balancer satisfies it form the **equilibrium
set**. For a rigid, short shaft with one balancer beside its unbalance this is paper 001's
Eq. 7 with :math:`z = w`, and a test maps the planar preset onto the shaft and finds its set
(:func:`autobalancer.friction.equilibrium_set.in_equilibrium_set`). The tilt of the races
enters the torques at second order in the slopes (:mod:`autobalancer.shaft.ball_groups`)
and is left out here, as in the linear balancing problem; a test compares the first-order
whirls with Newton's method on the full static equations (balls held).

:func:`friction_set_map` maps the set over the two ball angles :math:`(\beta_1, \beta_2)`
(rad, from the first unbalance, as the shaft's results give ball angles) of one balancer,
the other balancers' balls held at given angles, with the target function
:math:`J = r_{s1}^2 + r_{b1}^2 + r_{im1}^2` (mm²) at every point and the same rotor's
without balls, whose fraction of the plane in the set and worse than without it are the
shaft's counterparts of paper 001's Figs. 11 and 12. :func:`friction_set_fractions`
estimates the same two fractions of the whole space of ball angles (every ball of every
balancer free), by uniform sampling with its standard error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.naming import MM2_PER_M2, TARGET_STATIONS, target_function_mm2
from autobalancer.results import Result, Table, grid_table
from autobalancer.shaft.balancing import problem
from autobalancer.shaft.forced_response import unbalance_response
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "MAX_GRID",
    "MAX_SAMPLES",
    "FrictionSetFractions",
    "ShaftFrictionSet",
    "friction_set_fractions",
    "friction_set_map",
    "holds",
    "station_whirls",
]

#: Most grid points per angle of a map (a 1024² map holds about 50 MB of whirls).
MAX_GRID = 1024


@dataclass(frozen=True)
class ShaftFrictionSet(Result):
    """The equilibrium set of the shaft's balancer ``balancer`` (1-based) over its two
    ball angles, the other balls held at ``others`` (rad per balancer, from the first
    unbalance; None for the mapped balancer).

    ``beta1``, ``beta2`` (N,) rad from the first unbalance: ``in_set[i, j]`` and
    ``target[i, j]`` (mm²) belong to ``(beta1[i], beta2[j])``; ``target_without`` (mm²):
    the rotor without its balls (housings kept); ``mu`` per balancer; ``omega`` rad/s.
    """

    omega: float
    mu: tuple[float, ...]
    balancer: int
    others: tuple[tuple[float, ...] | None, ...]
    beta1: NDArray
    beta2: NDArray
    in_set: NDArray
    target: NDArray
    target_without: float

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "mu": "friction coefficient of the balls of each balancer",
        "balancer": "the balancer whose two ball angles are mapped (1-based)",
        "others": "ball angles of the other balancers, rad from the first unbalance",
        "grid": "grid points per angle",
        "target_without": "target function rs1² + rb1² + rim1² without the balls, mm²",
        "fraction_in_set": "fraction of the (β1, β2) plane where every ball can rest",
        "fraction_worse_than_without": (
            "fraction of the plane in the set with a target function above the one without balls"
        ),
        "target_min_in_set": "smallest target function in the set, mm² (null: empty set)",
        "target_max_in_set": "largest target function in the set, mm² (null: empty set)",
    }
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {"others", "target_min_in_set", "target_max_in_set"}
    )

    @property
    def fraction_in_set(self) -> float:
        """Fraction of the (β1, β2) plane in the equilibrium set."""
        return float(np.mean(self.in_set))

    @property
    def fraction_worse_than_without(self) -> float:
        """Fraction of the plane in the set where the balls make J larger than without."""
        return float(np.mean(self.in_set & (self.target > self.target_without)))

    def _dict(self) -> dict:
        held = self.target[self.in_set]
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "balancer": self.balancer,
            "others": [None if a is None else list(a) for a in self.others],
            "grid": int(self.beta1.size),
            "target_without": self.target_without,
            "fraction_in_set": self.fraction_in_set,
            "fraction_worse_than_without": self.fraction_worse_than_without,
            "target_min_in_set": held.min() if held.size else None,
            "target_max_in_set": held.max() if held.size else None,
        }

    def columns(self) -> Table:
        """One row per grid point: beta1, beta2 (rad), in_set (0/1), target (mm²)."""
        return grid_table(self.beta1, self.beta2, self.in_set, target=self.target)


def station_whirls(params: ShaftParams, angles: NDArray) -> tuple[NDArray, list[str]]:
    """The first-order whirl (complex, m, rotating frame) of every station with every ball
    held at ``angles`` (B, balls) rad in the rotating frame (module docstring), shape
    (B, stations), and the station names (:meth:`ShaftParams.stations`)."""
    model = ShaftModel(params)
    base, unit, names = _affine(model)
    c = _corrections(model, np.atleast_2d(np.asarray(angles, dtype=float)))
    return base + _apply(c, unit), names


def holds(params: ShaftParams, mu: float | Sequence[float], angles: NDArray) -> NDArray:
    """Whether friction ``mu`` (one value, or one per balancer) holds every ball at the
    angles ``angles`` (B, balls), rad from the first unbalance (module docstring), (B,)."""
    return _verdicts(params, _mu(params, mu), angles)[0]


def _verdicts(
    params: ShaftParams, mus: list[float], angles: NDArray
) -> tuple[NDArray, NDArray, list[str]]:
    """(held (B,), station whirls (B, stations) complex m, station names) of balls at
    ``angles`` (B, balls), rad from the first unbalance."""
    p = params
    ref = p.unbalance_angle[0] if p.unbalances else 0.0
    phi = np.atleast_2d(np.asarray(angles, dtype=float)) + ref
    whirls, names = station_whirls(p, phi)
    per = p.balls_per_balancer
    ok = np.ones(phi.shape[0], dtype=bool)
    for j in range(p.balancers):
        w = whirls[:, names.index(f"rb{j + 1}")]
        for a in phi[:, j * per : (j + 1) * per].T:
            ok &= _held(w, a, p.race_radius[j], mus[j])
    return ok, whirls, names


@dataclass(frozen=True)
class FrictionSetFractions(Result):
    """Fractions of the whole space of ball angles (every ball of every balancer) in the
    equilibrium set, and in it with a target function above the rotor's without balls,
    from ``samples`` uniform random points (``seed``), each with its standard error
    sqrt(f (1 - f) / samples)."""

    omega: float
    mu: tuple[float, ...]
    samples: int
    seed: int
    fraction_in_set: float
    fraction_worse_than_without: float
    target_without: float

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "mu": "friction coefficient of the balls of each balancer",
        "samples": "uniform random points of the space of ball angles",
        "seed": "seed of the points",
        "fraction_in_set": "fraction of the points where friction holds every ball",
        "fraction_in_set_error": "its standard error",
        "fraction_worse_than_without": (
            "fraction of the points in the set with a target function above the one without balls"
        ),
        "fraction_worse_than_without_error": "its standard error",
        "target_without": "target function rs1² + rb1² + rim1² without the balls, mm²",
    }

    def error(self, fraction: float) -> float:
        """Standard error of a fraction estimated from :attr:`samples` points."""
        return math.sqrt(fraction * (1 - fraction) / self.samples)

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "samples": self.samples,
            "seed": self.seed,
            "fraction_in_set": self.fraction_in_set,
            "fraction_in_set_error": self.error(self.fraction_in_set),
            "fraction_worse_than_without": self.fraction_worse_than_without,
            "fraction_worse_than_without_error": self.error(self.fraction_worse_than_without),
            "target_without": self.target_without,
        }

    def columns(self) -> Table:
        """One row: the fractions and their standard errors."""
        return {k: [v] for k, v in self._dict().items() if k != "mu"}


#: Most sampled points of :func:`friction_set_fractions` (about 1 s per million).
MAX_SAMPLES = 10_000_000
#: Points evaluated at once.
_BATCH = 200_000


def friction_set_fractions(
    params: ShaftParams, mu: float | Sequence[float], *, samples: int = 100_000, seed: int = 0
) -> FrictionSetFractions:
    """The fractions of the 2n-dimensional space of ball angles (n balls in all) in the
    equilibrium set with friction ``mu``, and there worse than without balls, by sampling
    ``samples`` uniform random points with ``seed`` (module docstring); any number of
    balancers and balls."""
    mus = _mu(params, mu)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer):
        raise ParameterError(f"samples must be an integer (got {samples!r})")
    if not 1 <= samples <= MAX_SAMPLES:
        raise ParameterError(f"samples must be from 1 to {MAX_SAMPLES:.0e} (got {samples})")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**32:
        raise ParameterError(f"seed must be an integer from 0 to 2^32 - 1 (got {seed!r})")
    n = ShaftModel(params).n_balls
    rng = np.random.default_rng(seed)
    without = _target_without(params)
    held = worse = 0
    for start in range(0, samples, _BATCH):
        angles = rng.uniform(0.0, 2 * np.pi, (min(_BATCH, samples - start), n))
        ok, whirls, names = _verdicts(params, mus, angles)
        targets = [names.index(k) for k in TARGET_STATIONS if k in names]
        target = MM2_PER_M2 * (np.abs(whirls[:, targets]) ** 2).sum(axis=1)
        held += int(ok.sum())
        worse += int((ok & (target > without)).sum())
    return FrictionSetFractions(
        params.omega, tuple(mus), int(samples), int(seed), held / samples, worse / samples, without
    )


def _target_without(params: ShaftParams) -> float:
    """The target function (mm²) of the rotor without its balls (housings kept) at ω."""
    free = unbalance_response(params, np.array([params.omega]))
    return target_function_mm2(dict(zip(free.stations, free.amplitude[0], strict=True)))


def _affine(model: ShaftModel) -> tuple[NDArray, NDArray, list[str]]:
    """The station whirls (complex, m) without corrections, (stations,), and per unit
    correction (1 kg m along x, along y) at each balancer node, (2, nodes, stations)."""
    p = model.params
    prob = problem(model, np.array([p.omega]))
    n_nodes = len(prob.nodes)
    forces = np.zeros((1 + 2 * n_nodes, n_nodes), complex)
    for k in range(n_nodes):
        forces[1 + 2 * k, k] = 1.0
        forces[2 + 2 * k, k] = 1.0j
    u, _ = prob.solve((False,) * n_nodes, forces)
    if not np.all(np.isfinite(u)):
        raise ParameterError(
            f"the rotor has no static whirl at omega = {p.omega:g} rad/s with the balls held "
            "(a speed at an undamped natural frequency)"
        )
    lay = model.layout
    m = model.plane
    D = lay.beam.deflection_map[list(lay.station_nodes)].T  # (m, stations)
    w = u[:, :m] @ D + 1j * (u[:, m:] @ D)  # (1 + 2 nodes, stations)
    unit = np.stack([w[1::2] - w[0], w[2::2] - w[0]])  # (2, nodes, stations)
    return w[0], unit, list(p.stations())


def _corrections(model: ShaftModel, phi: NDArray) -> NDArray:
    """Corrections (B, nodes) complex kg m of balls held at ``phi`` (B, balls), rad in the
    rotating frame: c_j = m_j ρ_j Σ_l e^{iφ_jl}, summed over the balancers at each node."""
    p = model.params
    prob_nodes = sorted(set(model.layout.balancer_node))
    per = p.balls_per_balancer
    c = np.zeros((phi.shape[0], len(prob_nodes)), complex)
    for j, node in enumerate(model.layout.balancer_node):
        ring = np.exp(1j * phi[:, j * per : (j + 1) * per]).sum(axis=1)
        c[:, prob_nodes.index(node)] += p.ball_mass[j] * p.race_radius[j] * ring
    return c


def _apply(c: NDArray, unit: NDArray) -> NDArray:
    """Σ_k Re(c_k) unit_x,k + Im(c_k) unit_y,k: the whirls (B, stations) of corrections c."""
    return np.einsum("bk,ks->bs", c.real, unit[0]) + np.einsum("bk,ks->bs", c.imag, unit[1])


def friction_set_map(
    params: ShaftParams,
    mu: float | Sequence[float],
    *,
    balancer: int = 1,
    grid: int = 256,
    others: Sequence[Sequence[float]] | None = None,
) -> ShaftFrictionSet:
    """The equilibrium set over the two ball angles of ``balancer`` (1-based, two balls per
    balancer) on an N x N grid 2πk/N (rad, from the first unbalance), the balls of the
    other balancers held at ``others`` (rad from the first unbalance, one row per
    balancer, the mapped one's ignored; default: spread evenly, no correction), with the
    friction coefficient ``mu`` (one value, or one per balancer). Module docstring."""
    model, mus, j, rows = _checked(params, mu, balancer, grid, others)
    p = params
    ref = p.unbalance_angle[0] if p.unbalances else 0.0
    base, unit, names = _affine(model)
    nodes = sorted(set(model.layout.balancer_node))
    node_of = [nodes.index(k) for k in model.layout.balancer_node]
    station_of = [names.index(f"rb{k + 1}") for k in range(p.balancers)]
    beta = 2 * np.pi * np.arange(grid) / grid
    # the held balls of the other balancers, and the two of balancer j over the grid
    phi = np.array([a for i, row in enumerate(rows) if i != j for a in row]) + ref
    fixed = np.zeros(len(nodes), complex)
    held = [i for i in range(p.balancers) if i != j]
    for i, k in zip(held, range(len(held)), strict=True):
        ring = np.exp(1j * phi[2 * k : 2 * k + 2]).sum()
        fixed[node_of[i]] += p.ball_mass[i] * p.race_radius[i] * ring
    one = p.ball_mass[j] * p.race_radius[j] * np.exp(1j * (beta + ref))
    cx, cy = unit[0][node_of[j]], unit[1][node_of[j]]  # (stations,)
    start = base + fixed.real @ unit[0] + fixed.imag @ unit[1]
    a = start + one.real[:, None] * cx + one.imag[:, None] * cy  # ball 1: (N, stations)
    b = one.real[:, None] * cx + one.imag[:, None] * cy  # ball 2
    w = a[:, None, :] + b[None, :, :]  # (N, N, stations)
    in_set = np.ones((grid, grid), dtype=bool)
    for i in range(p.balancers):
        wi = w[..., station_of[i]]
        if i == j:
            angles = (beta[:, None] + ref, beta[None, :] + ref)
        else:
            k = held.index(i)
            angles = tuple(phi[2 * k : 2 * k + 2])
        for angle in angles:
            in_set &= _held(wi, angle, p.race_radius[i], mus[i])
    targets = [names.index(k) for k in TARGET_STATIONS if k in names]
    target = MM2_PER_M2 * (np.abs(w[..., targets]) ** 2).sum(axis=-1)
    without = _target_without(p)
    return ShaftFrictionSet(
        omega=p.omega,
        mu=tuple(mus),
        balancer=j + 1,
        others=tuple(None if i == j else tuple(rows[i]) for i in range(p.balancers)),
        beta1=beta,
        beta2=beta.copy(),
        in_set=in_set,
        target=target,
        target_without=without,
    )


def _held(w: NDArray, angle: NDArray | float, radius: float, mu: float) -> NDArray:
    """Whether friction μ holds a ball at ``angle`` (rad, rotating frame) on a race of
    ``radius`` (m) about the station whirl ``w`` (complex, m): the module's inequality."""
    z = w * np.exp(-1j * angle)
    return np.abs(z.imag) <= mu * (radius + z.real)


def _mu(params: ShaftParams, mu: float | Sequence[float]) -> list[float]:
    """μ per balancer from one value or one per balancer, checked (finite, 0 to 1e3)."""
    values = [mu] * params.balancers if np.ndim(mu) == 0 else list(mu)
    if len(values) != params.balancers:
        raise ParameterError(f"mu needs one value or {params.balancers} (got {len(values)})")
    try:
        mus = [float(v) for v in values]
    except (TypeError, ValueError):
        raise ParameterError(f"mu must be numbers (got {mu!r})") from None
    if not all(math.isfinite(v) and 0 <= v <= 1e3 for v in mus):
        raise ParameterError(f"mu must be finite and from 0 to 1e3 (got {mus})")
    return mus


def _checked(
    params: ShaftParams,
    mu: float | Sequence[float],
    balancer: int,
    grid: int,
    others: Sequence[Sequence[float]] | None,
) -> tuple[ShaftModel, list[float], int, list[list[float]]]:
    """The model, μ per balancer, the 0-based balancer and the held angles per balancer
    (rad from the first unbalance), each checked with a one-line ParameterError."""
    p = params
    if p.balancers < 1 or p.balls_per_balancer != 2:
        raise ParameterError(
            "the (beta1, beta2) map needs balancers with exactly 2 balls each "
            f"(got balancers = {p.balancers}, balls_per_balancer = {p.balls_per_balancer})"
        )
    if isinstance(balancer, bool) or not isinstance(balancer, int | np.integer):
        raise ParameterError(f"balancer must be an integer (got {balancer!r})")
    if not 1 <= balancer <= p.balancers:
        raise ParameterError(f"balancer must be from 1 to {p.balancers} (got {balancer})")
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer):
        raise ParameterError(f"grid must be an integer (got {grid!r})")
    if not 2 <= grid <= MAX_GRID:
        raise ParameterError(f"grid must be from 2 to {MAX_GRID} points (got {grid})")
    mus = _mu(p, mu)
    rows = [[0.0, math.pi] for _ in range(p.balancers)] if others is None else others
    try:
        rows = [[float(a) for a in row] for row in rows]
    except (TypeError, ValueError):
        raise ParameterError("others must be ball angles, rad, one row per balancer") from None
    if len(rows) != p.balancers or any(len(row) != 2 for row in rows):
        raise ParameterError(
            f"others needs {p.balancers} rows of 2 ball angles, rad (got {len(rows)} rows)"
        )
    if not all(math.isfinite(a) for row in rows for a in row):
        raise ParameterError("others must be finite ball angles, rad")
    return ShaftModel(p), mus, int(balancer) - 1, rows
