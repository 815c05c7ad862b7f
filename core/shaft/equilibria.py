r"""Equilibria of the flexible shaft in the rotating frame, and their stability (over
drive speeds: :mod:`.branch`).

An equilibrium is a state at rest in the frame turning with the shaft:
:math:`R(q^*, 0, 0) = 0` (:meth:`ShaftModel.static_residual`). They are found without
random starts (docs/shaft-model.md, Sec. 3):

1. every balancer is either *still* (its station does not whirl and its spread balls
   supply the correction that holds it so) or *collinear* (all its balls on the line of
   its station's whirl); :mod:`.balancing` solves the linear balancing problem for each
   such assignment and gives one Newton start per solution; with three balls or more, the
   still balancers' balls gather in groups (:mod:`.ball_groups`), one start per
   combination;
2. Newton's method, scaled so that it does not depend on units or scale
   (:mod:`.newton`), refines every start; solutions equal up to the order of identical
   balls in a balancer are merged;
3. each is linearised exactly (:mod:`.linearisation`) and its stability decided by the
   rule of :mod:`autobalancer.numerics.stability`, with a warning where the verdict is
   within round-off.

*Kinds.* An equilibrium is **balanced** when every balancer is still: its balls are not
all on one line (:math:`1 - |\frac1p\sum_l e^{2i\varphi_{jl}}| > 10^{-3}`, i.e. they are
more than about 1.3° off a common line), or when the whirl vanishes altogether (perfect
balancing). This is the family that the balanced state of the Jeffcott balancer becomes;
the others, with the balls of some balancer collinear with its whirl, are **unbalanced**.
Where a plane's balls cannot supply the correction that would hold it still, there is no
balanced state and :func:`find_equilibria` says why.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError
from autobalancer.naming import ball_column, target_function_mm2
from autobalancer.numerics.stability import verdict
from autobalancer.results import Result, Table
from autobalancer.shaft.balancing import collinear_starts, linear_balancing
from autobalancer.shaft.ball_groups import ball_torques, grouped_starts, own_station
from autobalancer.shaft.linearisation import eigenvalues, linearise
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import mass_centre_offset, newton
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "EquilibriumSet",
    "ShaftEquilibrium",
    "balanced_equilibrium",
    "by_unbalance_continuation",
    "capacity_exceeded",
    "equilibria",
    "equilibrium_kind",
    "find_equilibria",
    "kinds_of",
    "slopes",
    "still",
]

#: 1 − |mean of e^{2iφ}| of a balancer's balls above which they are spread (not collinear).
SPREAD = 1e-3
#: Shaft slope (rad) beyond which the linear balancing starts are supplemented by a grid
#: of ball angles (the tilt kinematics, nonlinear, then shapes the equilibria).
LARGE_SLOPE = 0.15


@dataclass(frozen=True)
class ShaftEquilibrium:
    """One equilibrium: state ``q`` (SI), eigenvalues (1/s), ``residual`` (Newton's last
    scaled correction: the state is known to that fraction of its scales), kind, station
    whirl radii (m), ball angles (rad, from the first unbalance), the stability verdict
    and its ``warning`` (None when the verdict is clear)."""

    kind: str
    q: NDArray
    eigenvalues: NDArray
    residual: float
    amplitudes: dict[str, float]
    ball_angles: list[list[float]]
    stable: bool
    max_real_eigenvalue: float
    warning: str | None

    @property
    def target_function_mm2(self) -> float:
        """rs1² + rb1² + rim1² in mm² (paper 000's target function; missing terms are 0)."""
        return target_function_mm2(self.amplitudes)

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "stable": self.stable,
            "max_real_eigenvalue": self.max_real_eigenvalue,
            "warning": self.warning,
            "amplitudes": self.amplitudes,
            "ball_angles": self.ball_angles,
            "target_function_mm2": self.target_function_mm2,
            "residual": self.residual,
        }


@dataclass(frozen=True)
class EquilibriumSet(Result):
    """The equilibria found at speed ``omega`` (balanced first, then by whirl); where none
    is balanced, ``no_balance_reason``: why; ``warning`` where they lie outside the model's
    validity; ``capacity_exceeded``: all balls together cannot cancel the total static
    unbalance (:func:`capacity_exceeded`)."""

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "balls": "whether the balls are in the model (false: the rotor without balancers)",
        "capacity_exceeded": "all balls together cannot cancel the total static unbalance",
        "no_balance_reason": "why no balanced equilibrium was found (null when one was)",
        "warning": "why the equilibria may lie outside the model's validity (or null)",
        "equilibria": (
            "each: kind ('balanced' or 'unbalanced'), stable, max_real_eigenvalue (1/s), "
            "warning, amplitudes (station whirl radii rs1.., rb1.., rim1.., m), ball_angles "
            "(rad per balancer, from the first unbalance), target_function_mm2 "
            "(rs1² + rb1² + rim1², mm²), residual (Newton's last scaled correction)"
        ),
    }
    #: Missing where: a set built without a speed (its default, NaN).
    MISSING: ClassVar[frozenset[str]] = frozenset({"omega"})

    equilibria: list[ShaftEquilibrium]
    no_balance_reason: str | None
    warning: str | None = None
    omega: float = math.nan
    balls: bool = True
    capacity_exceeded: bool = False

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "balls": self.balls,
            "capacity_exceeded": self.capacity_exceeded,
            "no_balance_reason": self.no_balance_reason,
            "warning": self.warning,
            "equilibria": [e.to_dict() for e in self.equilibria],
        }

    def columns(self) -> Table:
        """One row per equilibrium: kind, stable (0/1), max_real_eigenvalue (1/s),
        target_function_mm2 (mm²), the station whirl radii (m) and the ball angles phi11..
        (rad; balancer, ball)."""
        rows = self.equilibria
        table: Table = {
            "kind": [e.kind for e in rows],
            "stable": [int(e.stable) for e in rows],
            "max_real_eigenvalue": [e.max_real_eigenvalue for e in rows],
            "target_function_mm2": [e.target_function_mm2 for e in rows],
        }
        for name in rows[0].amplitudes if rows else ():
            table[name] = [e.amplitudes[name] for e in rows]
        for j, balls in enumerate(rows[0].ball_angles if rows else ()):
            for k in range(len(balls)):
                table[ball_column(j, k)] = [e.ball_angles[j][k] for e in rows]
        return table


def station_whirl(model: ShaftModel, q: NDArray) -> dict[str, NDArray]:
    """Whirl radius (m) of every station (:meth:`ShaftParams.stations`) for states q
    (B, ndof)."""
    lay = model.layout
    names = list(model.params.stations())
    nodes = list(lay.station_nodes)
    m = model.plane
    D = lay.beam.deflection_map[nodes].T  # (m, stations)
    radius = np.hypot(q[:, :m] @ D, q[:, m : 2 * m] @ D)
    return {name: radius[:, i] for i, name in enumerate(names)}


def ball_angle_rows(model: ShaftModel, q: NDArray) -> NDArray:
    """Ball angles (B, balancers, balls), rad in (-π, π], from the first unbalance."""
    p = model.params
    if not model.n_balls:
        return np.zeros((q.shape[0], 0, 0))
    ref = p.unbalance_angle[0] if p.unbalances else 0.0
    phi = np.pi - np.mod(np.pi - (q[:, model.ball_slice()] - ref), 2 * np.pi)
    return phi.reshape(q.shape[0], p.balancers, p.balls_per_balancer)


def station_amplitudes(model: ShaftModel, q: NDArray) -> dict[str, float]:
    """Whirl radius (m) of every station for one state q (ndof,)."""
    return {k: float(v[0]) for k, v in station_whirl(model, q[None]).items()}


def ball_angles(model: ShaftModel, q: NDArray) -> list[list[float]]:
    """Ball angles per balancer for one state, rad, from the first unbalance direction."""
    return ball_angle_rows(model, q[None])[0].tolist()


def capacity_exceeded(params: ShaftParams) -> bool:
    """True when all balls together cannot cancel the total static unbalance
    :math:`|\\sum_t m_t l_t e^{i\\gamma_t}| > \\sum_j p\\,m_j\\rho_j`."""
    total = abs(
        sum(
            m * ecc * np.exp(1j * g)
            for m, ecc, g in zip(
                params.unbalance_mass,
                params.unbalance_eccentricity,
                params.unbalance_angle,
                strict=True,
            )
        )
    )
    capacity = sum(
        params.balls_per_balancer * params.ball_mass[j] * params.race_radius[j]
        for j in range(params.balancers)
    )
    return total > capacity * (1 + 1e-12)


def still(model: ShaftModel, q: NDArray) -> NDArray:
    """Whether each balancer's balls are spread (B, balancers), for states q (B, ndof)."""
    p = model.params
    phi = q[:, model.ball_slice()].reshape(q.shape[0], p.balancers, p.balls_per_balancer)
    return 1.0 - np.abs(np.exp(2j * phi).mean(axis=2)) > SPREAD


def kinds_of(model: ShaftModel, q: NDArray) -> NDArray:
    """ "balanced" or "unbalanced" (B,) for states at rest q (B, ndof): the module rule."""
    if not model.n_balls:
        return np.full(q.shape[0], "unbalanced")
    whirl = np.stack(list(station_whirl(model, q).values()), -1).max(axis=1)
    perfect = whirl <= 1e-9 * mass_centre_offset(model)
    spread = still(model, q).all(axis=1) if model.params.balls_per_balancer > 1 else False
    return np.where(perfect | spread, "balanced", "unbalanced")


def equilibrium_kind(params: ShaftParams, q: NDArray, *, balls: bool = True) -> str:
    """The kind (module docstring) of a state at rest ``q`` (ndof,)."""
    return str(kinds_of(ShaftModel(params, balls=balls), np.asarray(q, float)[None])[0])


def _unbroken(model: ShaftModel, q: NDArray) -> NDArray:
    """Whether each balancer's balls lie on an unbroken continuum of equilibria at states q
    (B, ndof): still, with three balls or more, and either sharing a station or tilted too
    little to break the continuum (:mod:`.ball_groups`); (B, balancers) bool."""
    p = model.params
    out = np.zeros((q.shape[0], p.balancers), dtype=bool)
    if not model.n_balls or p.balls_per_balancer < 3:
        return out
    out[:] = still(model, q)
    pairs = [(b, j) for b, j in np.argwhere(out & own_station(model))]
    torques = ball_torques(model, q[[b for b, _ in pairs]], [int(j) for _, j in pairs])
    for (b, j), torque in zip(pairs, torques, strict=True):
        out[b, j] = torque.exact_continuum
    return out


def _signatures(model: ShaftModel, q: NDArray) -> NDArray:
    r"""The balls of states q (B, ndof) up to their order within a balancer: the power sums
    :math:`\sum_l e^{ik\varphi_{jl}}`, k = 1 to p, which determine the set of angles, with
    only the resultant (k = 1) kept where the balls lie on an unbroken continuum
    (:func:`_unbroken`), so that its members look alike; (B, balancers, p) complex."""
    p = model.params
    if not model.n_balls:
        return np.zeros((q.shape[0], 0, 0), complex)
    per = p.balls_per_balancer
    phi = q[:, model.ball_slice()].reshape(q.shape[0], p.balancers, per)
    k = np.arange(1, per + 1)
    sums = np.exp(1j * phi[..., None] * k).sum(axis=2)
    sums[..., 1:] *= ~_unbroken(model, q)[..., None]
    return sums


def _matches(
    model: ShaftModel, a: NDArray, sig_a: NDArray, others: NDArray, sig: NDArray, rtol: float
) -> NDArray:
    r"""(B,) whether the state a (ndof,) with signature ``sig_a`` is the same equilibrium
    as each of ``others`` (B, ndof) with signatures ``sig`` (:func:`_signatures`): equal
    deflections (to ``rtol`` of the larger, or of :math:`10^{-6} e` with e the mass-centre
    offset where both whirl less: perfect balancing) and, in every balancer, the same
    balls up to their order (the signatures to ``rtol`` per ball)."""
    s = model.ball_slice()
    ua, ub = a[: s.start], others[:, : s.start]
    scale = np.maximum(np.abs(ub).max(axis=1), np.abs(ua).max())
    scale = np.maximum(scale, 1e-6 * mass_centre_offset(model))
    same = np.abs(ub - ua).max(axis=1) <= rtol * scale
    if model.n_balls:
        per = model.params.balls_per_balancer
        same &= np.abs(sig - sig_a).reshape(others.shape[0], -1).max(axis=1) <= rtol * per
    return same


def _expected_zeros(model: ShaftModel, unbroken: NDArray) -> int:
    """Zero eigenvalues explained by continua: at every balancer node whose still balls lie
    on an unbroken continuum (``unbroken`` (balancers,), :func:`_unbroken`), its still
    balls less the two that holding it still takes."""
    if not model.n_balls:
        return 0
    per = model.params.balls_per_balancer
    balls: dict[int, int] = {}
    for j, node in enumerate(model.layout.balancer_node):
        if unbroken[j]:
            balls[node] = balls.get(node, 0) + per
    return sum(max(b - 2, 0) for b in balls.values())


def _equilibria_at(
    model: ShaftModel, q: NDArray, errors: NDArray, kinds: NDArray
) -> list[ShaftEquilibrium]:
    """Linearised, judged equilibria of states at rest q (B, ndof), all at once."""
    spectra = eigenvalues(*linearise(model, q))
    out = []
    unbroken = _unbroken(model, q)
    for state, lam, error, kind, free in zip(q, spectra, errors, kinds, unbroken, strict=True):
        v = verdict(lam, _expected_zeros(model, free))
        out.append(
            ShaftEquilibrium(
                str(kind),
                state,
                lam,
                float(error),
                station_amplitudes(model, state),
                ball_angles(model, state),
                v.stable,
                v.growth,
                v.warning,
            )
        )
    return out


def _no_balance_reason(model: ShaftModel, feasible: NDArray, correction: NDArray) -> str | None:
    """Why no plane assignment with every balancer still is possible, or None."""
    p = model.params
    if not model.n_balls:
        return "no balls"
    if p.balls_per_balancer < 2:
        return (
            "one ball per balancer holds its station still only where the correction it must "
            "supply is exactly m ρ"
        )
    bad = np.flatnonzero(~feasible)
    if bad.size:
        return "; ".join(
            f"balancer {j + 1}'s balls (p m ρ = "
            f"{p.balls_per_balancer * p.ball_mass[j] * p.race_radius[j]:.3g} kg m) cannot "
            f"supply the correction {abs(correction[j]):.3g} kg m that would hold its "
            "station still"
            for j in bad
        )
    return None


def _merge(model: ShaftModel, solved, found: list[tuple[NDArray, float]]) -> None:
    """Add the converged states of ``solved`` not yet in ``found`` (most accurate first),
    by the rule of :func:`_matches`."""
    order = [k for k in np.argsort(solved.error) if solved.converged[k]]
    if not order:
        return
    states = np.concatenate(
        [np.array([f for f, _ in found]).reshape(-1, model.ndof), solved.q[order]]
    )
    sig = _signatures(model, states)
    kept = list(range(len(found)))
    for i, k in enumerate(order, start=len(found)):
        if not kept or not _matches(model, states[i], sig[i], states[kept], sig[kept], 1e-5).any():
            kept.append(i)
            found.append((solved.q[k], float(solved.error[k])))


def slopes(model: ShaftModel, q: NDArray) -> NDArray:
    """The largest shaft slope (rad) at any node of each state q (B, ndof): (B,)."""
    S = model.layout.beam.slope_map
    m = model.plane
    return np.maximum(np.abs(q[:, :m] @ S.T).max(axis=1), np.abs(q[:, m : 2 * m] @ S.T).max(axis=1))


def _largest_slope(model: ShaftModel, q: NDArray) -> float:
    """The largest shaft slope (rad) at any node of states q (B, ndof)."""
    return float(slopes(model, q).max())


def _grid_starts(model: ShaftModel) -> NDArray:
    """Ball-angle grid starts (S, ndof) at zero deflection: every balancer's balls spread
    by 0, 1.2 or 2.6 rad about one of four directions (two for three balancers, one for
    more, so that S stays within a few hundred), all combinations."""
    p = model.params
    per = p.balls_per_balancer
    offsets = np.linspace(-1, 1, per) if per > 1 else np.zeros(1)
    directions = 4 if p.balancers <= 2 else (2 if p.balancers == 3 else 1)
    choices = [(2 * np.pi * k / directions, s) for k in range(directions) for s in (0.0, 1.2, 2.6)]
    rows = []
    for combo in itertools.product(choices, repeat=p.balancers):
        q = np.zeros(model.ndof)
        q[model.ball_slice()] = np.concatenate([t + s * offsets for t, s in combo])
        rows.append(q)
    return np.array(rows)


def find_equilibria(params: ShaftParams, *, balls: bool = True) -> EquilibriumSet:
    """All equilibria found from the starts of :mod:`.balancing` (module docstring), with
    stability; balanced first, then by whirl. Raises :class:`ConvergenceError` (with the
    reasons) if Newton's method converges from no start."""
    model = ShaftModel(params, balls=balls)
    reason = None
    if not model.n_balls:
        starts = np.zeros((1, model.ndof))
    elif params.balls_per_balancer < 2:
        starts = collinear_starts(model, params.omega)
        reason = _no_balance_reason(model, np.zeros(params.balancers, bool), np.zeros(1))
    else:
        lin = linear_balancing(model, np.array([params.omega]))
        starts = np.concatenate([lin.state, collinear_starts(model, params.omega)])
        starts, _ = grouped_starts(model, starts, still(model, starts))
        reason = _no_balance_reason(model, lin.feasible[0], lin.correction[0])
    solved = newton(model, starts)
    found: list[tuple[NDArray, float]] = []
    _merge(model, solved, found)
    slope = _largest_slope(model, np.array([q for q, _ in found])) if found else 0.0
    if model.n_balls and slope > LARGE_SLOPE:
        _merge(model, newton(model, _grid_starts(model)), found)
        slope = _largest_slope(model, np.array([q for q, _ in found]))
    if not found:
        why = sorted(set(solved.reason[~solved.converged]))
        raise ConvergenceError(
            f"no equilibrium found: Newton's method converged from none of {len(starts)} "
            f"starts ({'; '.join(why)})"
        )
    kinds = kinds_of(model, np.array([q for q, _ in found]))
    out = _equilibria_at(
        model, np.array([q for q, _ in found]), np.array([e for _, e in found]), kinds
    )
    out.sort(key=lambda e: (e.kind != "balanced", sum(a * a for a in e.amplitudes.values())))
    if model.n_balls and params.balls_per_balancer > 1 and out[0].kind != "balanced":
        continued = by_unbalance_continuation(params)
        if continued is not None:
            out = [continued, *out]
        else:
            reason = (reason + "; " if reason else "") + (
                "Newton's method reached no balanced state, neither from the linear "
                f"balancing solution ({solved.reason[0] or 'it reached collinear balls'}) "
                "nor by continuation from a tenth of the unbalance"
            )
    warning = None
    if slope > LARGE_SLOPE:
        warning = (
            f"the shaft's slopes reach {slope:.2f} rad: far beyond the small slopes of the "
            "Euler-Bernoulli shaft theory, so these equilibria are outside the model's "
            "validity (and the search may have missed some)"
        )
    return EquilibriumSet(
        out,
        None if out[0].kind == "balanced" else reason,
        warning,
        omega=params.omega,
        balls=balls,
        capacity_exceeded=balls and capacity_exceeded(params),
    )


def equilibria(params: ShaftParams, *, balls: bool = True) -> list[ShaftEquilibrium]:
    """:func:`find_equilibria`'s equilibria."""
    return find_equilibria(params, balls=balls).equilibria


def balanced_equilibrium(
    params: ShaftParams, start: NDArray | None = None, *, search: bool = True
) -> ShaftEquilibrium | None:
    """The balanced equilibrium, or None if there is none. With three balls or more per
    balancer there are several (groups of balls, :mod:`.ball_groups`): the stable one that
    whirls least, else the one that whirls least.

    With ``start`` (a state near it, e.g. at a neighbouring speed, or
    :meth:`LinearisedBranch.state_at`) Newton's method is tried from there first; then
    (unless ``search`` is False) from the linear balancing solution, and where that fails
    by continuation in the size of the unbalance from a tenth of it (where the linear
    solution is all but exact).
    """
    model = ShaftModel(params)
    if not model.n_balls or params.balls_per_balancer < 2:
        return None
    if start is not None and np.shape(start) == (model.ndof,):
        found = _balanced_from(model, np.asarray(start, float)[None])
        if found is not None or not search:
            return found
    elif not search:
        return None
    if params.balls_per_balancer >= 3:  # groups of balls: several balanced states
        balanced = [e for e in equilibria(params) if e.kind == "balanced"]
        return next((e for e in balanced if e.stable), balanced[0] if balanced else None)
    lin = linear_balancing(model, np.array([params.omega]))
    found = _balanced_from(model, lin.state)
    if found is not None and _largest_slope(model, found.q[None]) <= LARGE_SLOPE:
        return found
    if found is not None:  # large slopes: several balanced states, the least whirl
        return next((e for e in equilibria(params) if e.kind == "balanced"), None)
    return by_unbalance_continuation(params)


def _balanced_from(model: ShaftModel, start: NDArray) -> ShaftEquilibrium | None:
    solved = newton(model, start)
    q = solved.q[0]
    if solved.converged[0] and kinds_of(model, q[None])[0] == "balanced":
        return _equilibria_at(model, q[None], solved.error[:1], np.array(["balanced"]))[0]
    return None


def by_unbalance_continuation(params: ShaftParams) -> ShaftEquilibrium | None:
    """The balanced state followed from the unbalances scaled by 0.1 up to 1 (halving the
    steps where Newton's method fails)."""

    def scaled(t: float) -> ShaftParams:
        return params.replace(
            unbalance_mass=tuple(t * m for m in params.unbalance_mass),
            balancer_eccentricity=tuple(t * e for e in params.balancer_eccentricity),
        )

    model = ShaftModel(scaled(0.1))
    lin = linear_balancing(model, np.array([params.omega]))
    here = _balanced_from(model, lin.state)
    t, step = 0.1, 0.3
    while here is not None and t < 1.0 and step > 1e-3:
        nxt = min(1.0, t + step)
        guess = here.q.copy()
        guess[: model.ball_slice().start] *= nxt / t  # deflections grow with the unbalance
        trial = _balanced_from(ShaftModel(scaled(nxt)), guess[None])
        if trial is None:
            step *= 0.5
            continue
        here, t = trial, nxt
    return here if t >= 1.0 else None
