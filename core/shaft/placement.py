r"""Where to put two ball balancers: the placement that minimises the target function over
an unknown unbalance, subject to a stable balanced state over the operating speeds.

**The design problem.** A rotor (:class:`~autobalancer.shaft.params.ShaftParams` with
n = 2 balancers, p ≥ 2 balls each) carries one point unbalance that is not known exactly:
its axial position :math:`z_u` (m), mass :math:`m_u` (kg, at the eccentricity :math:`l` of
the parameters' first unbalance) and angle :math:`\gamma` (rad) lie in an
:class:`UnbalanceRange`, sampled into K cases :math:`k = 1..K` (the corners of the range
always among them). For balancer positions :math:`(z_{b1}, z_{b2})` on a grid and every
case,

.. math::

    J_k(z_{b1}, z_{b2}) = 10^6\,\bigl(r_{s1}^2 + r_{b(1)}^2 + r_{im1}^2\bigr)\quad
    [\mathrm{mm}^2]

is paper 000's target function (Sec. 5, Tables 3 and 4): the squared whirl radii (m) of
the first support, of the balancer nearer z = 0 (:math:`r_{b(1)}`, so that the
labels follow the axial order as in the paper, :math:`z_{b1} < z_{b2}`) and of the
unbalance plane, of the **balanced equilibrium** (both balancers still, their balls spread)
of the full nonlinear model at the operating speed :math:`\omega_0` (``params.omega``,
rad/s). The objective is the worst or the expected value over the cases,

.. math::

    W(z_{b1}, z_{b2}) = \max_k J_k, \qquad
    E(z_{b1}, z_{b2}) = \frac1K \sum_k J_k \quad [\mathrm{mm}^2],

(equal weights: the samples are uniform over the range, the corners included), and a
placement is **feasible** only if, for every case, the balanced state exists at every speed
:math:`\omega \in \{\omega_0\} \cup S` (the operating speeds ``speeds``, rad/s) and is
asymptotically stable there (every eigenvalue of the linearisation about it in the
left half-plane, by :mod:`autobalancer.numerics.stability`). Elsewhere the objective is
NaN with a status code: :data:`NO_BALANCE` (no balanced state for some case at some
speed), :data:`UNSTABLE` (it exists for every case and speed but is unstable at one).
The design is the feasible grid point of least objective.

**How each point is computed.** For each (placement, case): the model
(:class:`~autobalancer.shaft.model.ShaftModel`) with the balancers at
:math:`(z_{b1}, z_{b2})` and the case's unbalance; the linear balancing solution
(:func:`~autobalancer.shaft.balancing.linear_balancing`) at every speed of
:math:`\{\omega_0\}\cup S` at once; Newton's method (:func:`~autobalancer.shaft.newton.newton`,
scaled, so independent of units) from it at every speed at once, accepted where it
converges to the balanced state (:func:`accepted`: balanced by the rule of
:mod:`.equilibria`, or continued from the still state where a balancer is asked for
almost nothing and its balls sit nearly opposite, which that rule calls collinear);
its exact linearisation and eigenvalues at every speed
(:func:`~autobalancer.shaft.linearisation.linearise`). So the target function and the
stability both come from the nonlinear balanced state; the linear solution is the start,
and its own target function is kept, to report how far the linear model is from the
nonlinear one (:attr:`PlacementDesign.linear_difference`). The balanced states that
Newton's method does not reach from the linear solution (beyond the balls' linear
capacity, found only by continuation in the unbalance) count as missing: the design is
conservative there. The optimum is then checked with the full search
(:func:`reference_placement`: :func:`~autobalancer.shaft.equilibria.balanced_equilibrium`
with its continuation, else every equilibrium of
:func:`~autobalancer.shaft.equilibria.find_equilibria`, at every speed) for every case
(:attr:`PlacementDesign.verified`). The linear model alone is not the fast route: its
target function is 1 % to 4 % off the nonlinear one (docs/placement.md), more than the
differences between neighbouring placements, and it says nothing about stability.

A placement is infeasible as soon as one case is, so its remaining cases are not computed
(the cases are taken corners first). With identical balancers (every per-balancer
parameter equal) swapping them gives the same rotor and, with :math:`r_{b(1)}` in axial
order, the same target: only the triangle :math:`z_{b1} \le z_{b2}` is computed and the
map is mirrored (:attr:`PlacementDesign.symmetric`). Positions and target scale with the
units only: the status map and the optimum's grid point do not depend on them.

**What paper 000 does.** Sec. 5 and Table 4 compare three layouts for its one unbalance at
mid-span (z = 1 m): (0.2, 1.8), (0.7, 1.3) and (1, 1) m, with target functions 1492.5,
33.5 and 0 mm² from its time responses: the nearer the balancers are to the unbalance,
the better, and both in its plane balance it perfectly. It does not optimise and does not
consider an unknown unbalance position. docs/placement.md compares.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.naming import MM2_PER_M2
from autobalancer.numerics.stability import growth_and_stability
from autobalancer.parallel import check_workers, map_pieces
from autobalancer.parameters import MAGNITUDE
from autobalancer.results import Result, Table
from autobalancer.shaft import compiled
from autobalancer.shaft.balancing import LinearBalancing, linear_balancing
from autobalancer.shaft.ball_groups import grouped_starts
from autobalancer.shaft.equilibria import (
    ShaftEquilibrium,
    _equilibria_at,
    kinds_of,
    station_whirl,
    still,
)
from autobalancer.shaft.linearisation import eigenvalues, linearise
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import TOL, Scales, newton
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "FEASIBLE",
    "NOT_COMPUTED",
    "NO_BALANCE",
    "STATUS",
    "UNSTABLE",
    "PlacementDesign",
    "UnbalanceRange",
    "accepted",
    "design_placement",
    "evaluate_placement",
    "reference_placement",
]

#: Status codes of a (placement, case) and of a placement (its worst case).
FEASIBLE, NO_BALANCE, UNSTABLE, NOT_COMPUTED = 0, 1, 2, 3
STATUS = {
    FEASIBLE: "feasible: a stable balanced state for every case at every speed",
    NO_BALANCE: "no balanced state for some case at some speed",
    UNSTABLE: "the balanced state is unstable for some case at some speed",
    NOT_COMPUTED: "not computed (the placement failed on an earlier case)",
}
#: Most grid positions per balancer, unbalance cases and operating speeds.
MAX_GRID, MAX_CASES, MAX_SPEEDS = 400, 10_000, 1_000
#: Most (placement, case, speed) evaluations of one design, each a Newton solve and an
#: eigenvalue problem (about 1 ms each).
MAX_WORK = 200_000
#: Most placements of a piece when the progress is reported (about a second of computing).
PROGRESS_PIECE = 16
#: A balancer whose balls the kind rule calls collinear still counts as holding its station
#: still where the linear solution asks of it less than this fraction of its capacity p m ρ
#: and its balls lie within NEAR_ANGLE (rad) of the linear solution's (:func:`accepted`).
NEAR_ZERO, NEAR_ANGLE = 0.05, 0.05
#: Most plain Newton steps from the linear balancing solution before the damped Newton's
#: method of :mod:`.newton` takes over (:func:`_newton`).
LEAN_STEPS = 8
#: Default number of grid positions per balancer.
DEFAULT_GRID = 40
#: The per-balancer parameters that must agree for the two balancers to be identical.
_PER_BALANCER = (
    "balancer_mass",
    "balancer_radius",
    "balancer_eccentricity",
    "race_radius",
    "ball_mass",
    "ball_damping",
    "balancer_translational_damping",
    "balancer_rotational_damping",
)


def _interval(name: str, value, unit: str, *, positive: bool = False) -> tuple[float, float]:
    """A number or a (low, high) pair as a checked interval."""
    try:
        pair = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"unbalance {name} must be a number or a (low, high) pair") from None
    if pair.ndim != 1 or pair.size not in (1, 2):
        raise ParameterError(
            f"unbalance {name} must be a number or a (low, high) pair (got {pair.size} values)"
        )
    lo, hi = float(pair[0]), float(pair[-1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or max(abs(lo), abs(hi)) > MAGNITUDE:
        raise ParameterError(f"unbalance {name} must be finite, at most 1e50 {unit} in size")
    if lo > hi:
        raise ParameterError(f"unbalance {name} range is empty ({lo:g} > {hi:g} {unit})")
    if positive and lo <= 0:
        raise ParameterError(f"unbalance {name} must be > 0 {unit} (got {lo:g})")
    return lo, hi


@dataclass(frozen=True)
class UnbalanceRange:
    """The unknown unbalance: one point unbalance of position ``z`` (m), mass ``mass`` (kg)
    and angle ``angle`` (rad), each a number (known) or a (low, high) range; sampled into
    ``cases`` cases with ``seed``: the corners of the box of the ranges first (the
    extremes, for the worst case), then uniform samples. ``explicit``: the cases
    themselves, rows (z m, mass kg, angle rad), instead. ``mass`` None: the parameters'
    first unbalance mass; ``z`` None: its position. The eccentricity l is the parameters'
    first unbalance's."""

    z: float | tuple[float, float] | None = None
    mass: float | tuple[float, float] | None = None
    angle: float | tuple[float, float] = 0.0
    cases: int = 20
    seed: int = 0
    explicit: tuple[tuple[float, float, float], ...] | None = field(default=None)

    def sample(self, params: ShaftParams) -> NDArray:
        """The cases (K, 3): z (m), mass (kg), angle (rad), checked against ``params``."""
        if params.unbalances < 1:
            raise ParameterError("placement design needs an unbalance (unbalances >= 1)")
        L = params.shaft_length
        if self.explicit is not None:
            try:
                rows = np.asarray(self.explicit, dtype=float).reshape(-1, 3)
            except (TypeError, ValueError):
                raise ParameterError(
                    "explicit unbalance cases must be rows (z m, mass kg, angle rad)"
                ) from None
            if rows.shape[0] == 0:
                raise ParameterError("the explicit unbalance cases are empty")
            boxes = [(float(r[0]), float(r[0])) for r in rows]  # checked as positions below
        else:
            rows = None
        if not isinstance(self.cases, int) or isinstance(self.cases, bool):
            raise ParameterError(f"unbalance cases must be an integer (got {self.cases!r})")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ParameterError(f"unbalance seed must be an integer (got {self.seed!r})")
        if not 0 <= self.seed < 2**32:
            raise ParameterError(f"unbalance seed must be from 0 to 2^32 - 1 (got {self.seed})")
        if rows is None and not 1 <= self.cases <= MAX_CASES:
            raise ParameterError(
                f"unbalance cases must be from 1 to {MAX_CASES} (got {self.cases})"
            )
        if rows is not None and rows.shape[0] > MAX_CASES:
            raise ParameterError(f"at most {MAX_CASES} unbalance cases (got {rows.shape[0]})")
        if rows is None:
            z = _interval("z", params.unbalance_z[0] if self.z is None else self.z, "m")
            m = _interval(
                "mass",
                params.unbalance_mass[0] if self.mass is None else self.mass,
                "kg",
                positive=True,
            )
            g = _interval("angle", self.angle, "rad")
            boxes = [z]
            corners = np.array(list(itertools.product(*[sorted(set(b)) for b in (z, m, g)])))
            if corners.shape[0] > self.cases:
                raise ParameterError(
                    f"unbalance cases must be at least the {corners.shape[0]} corners of the "
                    f"range (got {self.cases})"
                )
            if corners.shape[0] == 1:  # nothing unknown: one case
                return corners
            rng = np.random.default_rng(self.seed)
            lo = np.array([z[0], m[0], g[0]])
            hi = np.array([z[1], m[1], g[1]])
            extra = lo + (hi - lo) * rng.random((self.cases - corners.shape[0], 3))
            rows = np.concatenate([corners, extra])
        for lo_z, hi_z in boxes:
            if lo_z < 0 or hi_z > L:
                raise ParameterError(
                    f"unbalance z must lie on the shaft, 0 to {L:g} m (got {lo_z:g} to {hi_z:g})"
                )
        bad = ~np.isfinite(rows).all(axis=1) | (rows[:, 1] <= 0) | (np.abs(rows) > MAGNITUDE).any(1)
        bad |= (rows[:, 0] < 0) | (rows[:, 0] > L)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ParameterError(
                f"unbalance case {k + 1} ({', '.join(f'{v:g}' for v in rows[k])}) must have "
                f"0 <= z <= {L:g} m, a mass > 0 kg and a finite angle"
            )
        return rows


def _case_params(params: ShaftParams, z1: float, z2: float, case: NDArray) -> ShaftParams:
    """The rotor with the balancers at (z1, z2) and the one unbalance of ``case``."""
    return params.replace(
        balancer_z=(float(z1), float(z2)),
        unbalances=1,
        unbalance_z=(float(case[0]),),
        unbalance_mass=(float(case[1]),),
        unbalance_eccentricity=(float(params.unbalance_eccentricity[0]),),
        unbalance_angle=(float(case[2]),),
    )


def _target(params: ShaftParams, amplitudes: dict[str, float]) -> float:
    """J = rs1² + rb(1)² + rim1² in mm² with rb(1) the balancer nearer z = 0."""
    first = "rb1" if params.balancer_z[0] <= params.balancer_z[1] else "rb2"
    return MM2_PER_M2 * sum(float(amplitudes[k]) ** 2 for k in ("rs1", first, "rim1"))


def accepted(model: ShaftModel, q: NDArray, linear: LinearBalancing) -> NDArray:
    """Whether states at rest q (B, ndof) are the balanced state (B,) of the linear
    balancing solution ``linear`` at the same speeds: balanced by the rule of
    :mod:`.equilibria`, or, where that rule calls a balancer's balls collinear, every such
    balancer needs less than :data:`NEAR_ZERO` of its capacity in the linear solution and
    its balls lie within :data:`NEAR_ANGLE` of the linear solution's. There the still and
    the collinear states meet (two balls nearly opposite, within about 3°), and the state
    continued from the still one is the balanced state whatever its label."""
    p = model.params
    per = p.balls_per_balancer
    shape = (q.shape[0], p.balancers, per)
    turn = q[:, model.ball_slice()].reshape(shape) - linear.state[:, model.ball_slice()].reshape(
        shape
    )
    near = (np.abs(np.angle(np.exp(1j * turn))) <= NEAR_ANGLE).all(axis=2)
    small = np.abs(linear.correction) <= NEAR_ZERO * linear.capacity
    ok = (still(model, q) | (small & near)).all(axis=1)
    if not ok.all():  # perfect balancing (no whirl) is balanced whatever the balls
        ok |= kinds_of(model, q) == "balanced"
    return ok


def _newton(model: ShaftModel, q0: NDArray, speeds: NDArray) -> tuple[NDArray, NDArray]:
    """Newton's method for the states at rest from ``q0`` (B, ndof) at ``speeds`` (B,):
    where no balancer node carries three balls or more (the still states are isolated),
    plain Newton steps in the scaled unknowns and rows of :mod:`.newton` (the linear start
    is within its quadratic convergence), at most :data:`LEAN_STEPS`, until every scaled
    correction is below :data:`~autobalancer.shaft.newton.TOL`; where that does not
    converge, or on continua, :func:`~autobalancer.shaft.newton.newton` itself. Returns
    the states (B, ndof) and whether each converged (B,)."""
    nodes = model.layout.balancer_node
    per = model.params.balls_per_balancer
    if all(per * nodes.count(k) < 3 for k in set(nodes)):
        data = compiled.pack(model)
        scales = Scales.of(model)
        q = np.array(q0, dtype=float)
        with np.errstate(all="ignore"):
            for _ in range(LEAN_STEPS):
                r = compiled.static_residuals(q, speeds, data)
                s = scales.of_states(q)
                J = compiled.static_jacobians(q, speeds, data, 0) * s[:, None, :]
                rows = np.abs(J).max(axis=2)
                rows[rows == 0] = 1.0
                try:
                    step = np.linalg.solve(J / rows[:, :, None], (-r / rows)[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    break
                q = q + step * s
                size = np.abs(step).max(axis=1)
                if not np.isfinite(size).all():
                    break
                if (size <= TOL).all():
                    return q, np.ones(q.shape[0], dtype=bool)
    solved = newton(model, q0, omega=speeds)
    return solved.q, solved.converged


def _grouped_balanced(
    model: ShaftModel, lin: LinearBalancing, speeds: NDArray
) -> list[ShaftEquilibrium | None]:
    """Balancers of three balls or more: at each of ``speeds`` (rad/s) the balanced state
    by the rule of :func:`~autobalancer.shaft.equilibria.balanced_equilibrium` (the stable
    one that whirls least, else the one that whirls least) among the states Newton's
    method reaches from the linear balancing solution ``lin`` and its group variants
    (:func:`~autobalancer.shaft.ball_groups.grouped_starts`: the balls of a still balancer
    gather in groups, isolated equilibria of which some are stable and some not); None at
    a speed where none is balanced."""
    starts, origin = grouped_starts(model, lin.state, still(model, lin.state), speeds)
    solved = newton(model, starts, omega=speeds[origin])
    out: list[ShaftEquilibrium | None] = []
    for k, w in enumerate(speeds):
        at = ShaftModel(model.params.replace(omega=float(w)))
        rows = np.flatnonzero((origin == k) & solved.converged)
        rows = rows[kinds_of(at, solved.q[rows]) == "balanced"] if rows.size else rows
        if not rows.size:
            out.append(None)
            continue
        found = _equilibria_at(
            at, solved.q[rows], solved.error[rows], np.full(rows.size, "balanced")
        )
        found.sort(key=lambda e: sum(a * a for a in e.amplitudes.values()))
        out.append(next((e for e in found if e.stable), found[0]))
    return out


def evaluate_placement(params: ShaftParams, speeds: NDArray) -> tuple[float, int, float, float]:
    """One (placement, case): ``params`` with the balancers and the unbalance in place,
    ``speeds`` (rad/s) the operating speed first, then the others. Returns the target
    function (mm², at ``speeds[0]``; NaN without a balanced state), the status
    (:data:`STATUS`), the largest real part of the eigenvalues over the speeds (1/s) and
    the linear balancing solution's target function (mm², NaN where the balls cannot
    supply its corrections)."""
    model = ShaftModel(params)
    lin = linear_balancing(model, speeds)
    whirl = station_whirl(model, lin.state[:1])
    linear = _target(params, {k: v[0] for k, v in whirl.items()})
    if not lin.feasible[0].all():
        linear = math.nan
    if params.balls_per_balancer >= 3:
        states = _grouped_balanced(model, lin, speeds)
        if any(e is None for e in states):
            return math.nan, NO_BALANCE, math.nan, linear
        target = _target(params, states[0].amplitudes)
        growth = max(e.max_real_eigenvalue for e in states)
        status = FEASIBLE if all(e.stable for e in states) else UNSTABLE
        return target, status, float(growth), linear
    q, converged = _newton(model, lin.state, speeds)
    if not (converged & accepted(model, q, lin)).all():
        return math.nan, NO_BALANCE, math.nan, linear
    growth, stable = growth_and_stability(eigenvalues(*linearise(model, q, speeds)))
    whirl = station_whirl(model, q[:1])
    target = _target(params, {k: v[0] for k, v in whirl.items()})
    return target, FEASIBLE if stable.all() else UNSTABLE, float(growth.max()), linear


def _placement_piece(
    params: ShaftParams, speeds: NDArray, cases: NDArray, pairs: list[tuple[float, float]]
) -> NDArray:
    """(len(pairs), K, 4): :func:`evaluate_placement` of every case at every placement, the
    cases after the first infeasible one NaN with status :data:`NOT_COMPUTED`."""
    out = np.full((len(pairs), cases.shape[0], 4), np.nan)
    out[:, :, 1] = NOT_COMPUTED
    for i, (z1, z2) in enumerate(pairs):
        for k, case in enumerate(cases):
            out[i, k] = evaluate_placement(_case_params(params, z1, z2, case), speeds)
            if out[i, k, 1] != FEASIBLE:
                break
    return out


def _reference_state(params: ShaftParams, omega: float):
    """The balanced equilibrium at speed ``omega`` by the full search: that of
    :func:`~autobalancer.shaft.equilibria.balanced_equilibrium` (Newton from the linear
    solution, continuation in the unbalance), else the first of all the equilibria of
    :func:`~autobalancer.shaft.equilibria.find_equilibria` (every start) that
    :func:`accepted` takes; None if there is none."""
    from autobalancer.shaft.equilibria import balanced_equilibrium, find_equilibria

    p = params.replace(omega=float(omega))
    try:
        found = balanced_equilibrium(p)
        if found is not None:
            return found
        candidates = find_equilibria(p).equilibria
    except AutobalancerError:
        return None
    model = ShaftModel(p)
    lin = linear_balancing(model, np.array([float(omega)]))
    for e in candidates:
        if accepted(model, e.q[None], lin)[0]:
            return e
    return None


def reference_placement(params: ShaftParams, speeds: NDArray) -> tuple[float, int, float]:
    """The brute-force nonlinear reference for one (placement, case) (``params`` and
    ``speeds`` as :func:`evaluate_placement`): the balanced state found by the full search
    (:func:`_reference_state`) at every speed on its own, each judged by its own
    linearisation (:class:`~autobalancer.shaft.equilibria.ShaftEquilibrium`). Returns the
    target function (mm², at the operating speed), the status and the largest real part
    of the eigenvalues (1/s)."""
    states = []
    for w in speeds:
        found = _reference_state(params, float(w))
        if found is None:
            return math.nan, NO_BALANCE, math.nan
        states.append(found)
    target = _target(params, states[0].amplitudes)
    stable = all(e.stable for e in states)
    growth = max(e.max_real_eigenvalue for e in states)
    return target, FEASIBLE if stable else UNSTABLE, float(growth)


@dataclass(frozen=True)
class PlacementDesign(Result):
    r"""The placement of two balancers over an unknown unbalance (:mod:`.placement`).

    The maps are (N, N) over the grid ``z_grid`` (rows z_b1, columns z_b2, m): the
    ``worst`` and ``expected`` target function over the cases (mm², NaN where
    infeasible), ``status`` (:data:`STATUS`: 0 feasible, 1 no balanced state for some
    case at some speed, 2 unstable for some case at some speed) and ``max_growth`` (the
    largest real part of the eigenvalues over the cases and speeds, 1/s, NaN where a
    balanced state is missing). ``objective`` says which map is minimised. With
    ``symmetric`` only z_b1 <= z_b2 was computed and mirrored. The best placement
    ``best_z`` with its worst and expected target function, per case at it: the target
    function with balancers, without their balls (the disks kept), and the nonlinear
    reference's (``verified``: it agrees to 1e-6 and is stable at every speed).
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "z_grid": "positions tried for each balancer, m",
        "objective": "the objective minimised: 'worst' or 'expected' target function",
        "operating_speed": "the speed of the target function, rad/s",
        "speeds": "the speeds where the balanced state must be stable (the operating first), rad/s",
        "symmetric": "identical balancers: only z_b1 <= z_b2 computed, the map mirrored",
        "cases": "the unbalance cases: z (m), mass (kg), angle (rad)",
        "eccentricity": "the unbalance's eccentricity l, m",
        "worst": "rows z_b1, columns z_b2: worst target function over the cases, mm²",
        "expected": "rows z_b1, columns z_b2: mean target function over the cases, mm²",
        "status": "rows z_b1, columns z_b2: 0 feasible, 1 no balanced state, 2 unstable",
        "max_growth": (
            "rows z_b1, columns z_b2: largest real part of the eigenvalues over the cases "
            "and speeds, 1/s"
        ),
        "best_z": "the best placement (z_b1, z_b2), m (null where none is feasible)",
        "best_worst": "worst target function over the cases at the best placement, mm²",
        "best_expected": "mean target function over the cases at the best placement, mm²",
        "without_balls_worst": "the same without the balls (the disks kept), mm²",
        "without_balls_expected": "the mean without the balls (the disks kept), mm²",
        "case_target": "target function of each case at the best placement, mm²",
        "case_without_balls": "the same without the balls (the disks kept), mm²",
        "case_growth": (
            "largest real part of the eigenvalues of each case over the speeds at the best "
            "placement, 1/s"
        ),
        "case_reference": (
            "the full nonlinear search's target function of each case at the best placement, mm²"
        ),
        "verified": (
            "the full nonlinear search agrees (1e-6) at the best placement and finds it stable"
        ),
        "linear_difference": (
            "largest |J_linear - J| of the linear balancing solution over the computed "
            "feasible (placement, case) points, relative to the largest J there"
        ),
        "evaluations": "the (placement, case) points computed",
        "with_friction": (
            "with Coulomb friction (--mu): the best placements ranked again by their "
            "expected resting target function, where stick-slip runs from random starts "
            "leave their balls, per case (autobalancer.shaft.placement_friction."
            "rank_with_friction; null without friction)"
        ),
    }
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {
            "worst",
            "expected",
            "max_growth",
            "best_z",
            "best_worst",
            "best_expected",
            "without_balls_*",
            "case_*",
            "linear_difference",
            "with_friction",
        }
    )

    z_grid: NDArray
    objective: str
    operating_speed: float
    speeds: NDArray
    symmetric: bool
    cases: NDArray
    eccentricity: float
    worst: NDArray
    expected: NDArray
    status: NDArray
    max_growth: NDArray
    best_z: NDArray
    best_worst: float
    best_expected: float
    without_balls_worst: float
    without_balls_expected: float
    case_target: NDArray
    case_without_balls: NDArray
    case_growth: NDArray
    case_reference: NDArray
    verified: bool
    linear_difference: float
    evaluations: int
    #: With friction: the best placements ranked by their resting target functions
    #: (:func:`~autobalancer.shaft.placement_friction.rank_with_friction`), or None.
    with_friction: Result | None = None

    @property
    def objective_map(self) -> NDArray:
        """The map minimised (``worst`` or ``expected``), mm², NaN where infeasible."""
        return self.worst if self.objective == "worst" else self.expected

    def _dict(self) -> dict:
        out = {name: getattr(self, name) for name in self.FIELDS if name != "with_friction"}
        out["with_friction"] = None if self.with_friction is None else self.with_friction._dict()
        return out

    def columns(self) -> Table:
        """One row per grid cell: z_b1, z_b2 (m), worst, expected (mm², NaN where
        infeasible), status (0/1/2), max_growth (1/s)."""
        a, b = np.meshgrid(self.z_grid, self.z_grid, indexing="ij")
        return {
            "z_b1": a.ravel(),
            "z_b2": b.ravel(),
            "worst": self.worst.ravel(),
            "expected": self.expected.ravel(),
            "status": self.status.ravel().astype(int),
            "max_growth": self.max_growth.ravel(),
        }


def _grid(params: ShaftParams, z_grid) -> NDArray:
    if z_grid is None:
        lo, hi = min(params.support_z), max(params.support_z)
        return np.linspace(lo, hi, DEFAULT_GRID + 2)[1:-1]
    try:
        z = np.atleast_1d(np.asarray(z_grid, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError("z_grid must be positions in m") from None
    if z.ndim != 1 or np.unique(z).size < 2:
        raise ParameterError(f"z_grid needs at least 2 distinct positions (got {z.size})")
    if z.size > MAX_GRID:
        raise ParameterError(f"z_grid has at most {MAX_GRID} positions (got {z.size})")
    L = params.shaft_length
    if not np.isfinite(z).all() or z.min() < 0 or z.max() > L:
        raise ParameterError(
            f"z_grid must lie on the shaft, 0 to {L:g} m (got {np.nanmin(z):g} to {np.nanmax(z):g})"
        )
    if np.any(np.diff(z) <= 0):
        raise ParameterError("z_grid must increase")
    return z


def _speed_set(params: ShaftParams, speeds) -> NDArray:
    """The operating speed first, then the other speeds (distinct from it), rad/s."""
    if speeds is None:
        speeds = []
    try:
        w = np.atleast_1d(np.asarray(speeds, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ParameterError("speeds must be numbers, rad/s") from None
    inside = np.isfinite(w) & (w >= 1 / MAGNITUDE) & (w <= MAGNITUDE)
    if not inside.all():
        raise ParameterError("speeds must be > 0 rad/s, from 1e-50 to 1e50")
    if w.size > MAX_SPEEDS:
        raise ParameterError(f"at most {MAX_SPEEDS} speeds (got {w.size})")
    others = np.unique(w[w != params.omega])
    return np.concatenate([[params.omega], others])


def _check(params: ShaftParams) -> None:
    if not isinstance(params, ShaftParams):
        raise ParameterError("placement design needs flexible-shaft parameters")
    if params.balancers != 2:
        raise ParameterError(
            f"the placement map is for 2 balancers (got balancers = {params.balancers})"
        )
    if params.balls_per_balancer < 2:
        raise ParameterError(
            "placement design needs at least 2 balls per balancer (one ball cannot hold a "
            f"station still; got {params.balls_per_balancer})"
        )


def design_placement(
    params: ShaftParams,
    *,
    z_grid=None,
    unbalances: UnbalanceRange | None = None,
    speeds=None,
    objective: str = "worst",
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> PlacementDesign:
    """The placement of the two balancers of ``params`` that minimises the ``objective``
    ('worst' or 'expected' target function over the cases of ``unbalances``), subject to a
    stable balanced state at every speed of ``speeds`` (rad/s) and the operating speed
    ``params.omega``; module docstring. ``z_grid`` (m): the positions tried for each
    balancer (default :data:`DEFAULT_GRID` equal steps strictly inside the outer supports).
    The placements are pieces of :func:`~autobalancer.parallel.map_pieces` (``workers``,
    ``scheduler``; the same numbers however split). ``progress(fraction)`` is called after
    each piece (then, in this process, pieces of at most :data:`PROGRESS_PIECE`
    placements), ``cancelled()`` polled there: True raises
    :class:`~autobalancer.errors.Cancelled`."""
    _check(params)
    check_workers(workers, scheduler)
    if objective not in ("worst", "expected"):
        raise ParameterError(f"objective must be 'worst' or 'expected' (got {objective!r})")
    z = _grid(params, z_grid)
    rng = UnbalanceRange() if unbalances is None else unbalances
    if not isinstance(rng, UnbalanceRange):
        raise ParameterError("unbalances must be an UnbalanceRange")
    cases = rng.sample(params)
    w = _speed_set(params, speeds)
    symmetric = all(len(set(getattr(params, name))) == 1 for name in _PER_BALANCER)
    n = z.size
    pairs = [(i, j) for i in range(n) for j in range(n) if not symmetric or i <= j]
    work = len(pairs) * cases.shape[0] * w.size
    if work > MAX_WORK:
        raise ParameterError(
            f"{len(pairs)} placements x {cases.shape[0]} cases x {w.size} speeds = {work} "
            f"evaluations: at most {MAX_WORK:.0e} (a coarser grid, fewer cases or speeds)"
        )
    base = params.replace(
        unbalances=1,
        unbalance_z=(float(cases[0, 0]),),
        unbalance_mass=(float(cases[0, 1]),),
        unbalance_eccentricity=(float(params.unbalance_eccentricity[0]),),
        unbalance_angle=(float(cases[0, 2]),),
    )
    pieces = 1 if scheduler is None and workers == 1 else 8 * max(workers, 2)
    if progress is not None or cancelled is not None:
        pieces = max(pieces, math.ceil(len(pairs) / PROGRESS_PIECE))
    chunks = [c for c in np.array_split(np.arange(len(pairs)), min(pieces, len(pairs))) if c.size]
    parts = map_pieces(
        functools.partial(_placement_piece, base, w, cases),
        [[(float(z[pairs[k][0]]), float(z[pairs[k][1]])) for k in c] for c in chunks],
        workers=workers,
        scheduler=scheduler,
        progress=None if progress is None else (lambda done, total: progress(done / total)),
        cancelled=cancelled,
    )
    values = np.concatenate(parts)  # (pairs, K, 4)
    grid = np.full((n, n, cases.shape[0], 4), np.nan)
    for (i, j), v in zip(pairs, values, strict=True):
        grid[i, j] = v
        if symmetric:
            grid[j, i] = v
    done = int((values[..., 1] != NOT_COMPUTED).sum())
    return _assemble(params, z, cases, w, objective, symmetric, grid, done)


def _assemble(
    params: ShaftParams,
    z: NDArray,
    cases: NDArray,
    w: NDArray,
    objective: str,
    symmetric: bool,
    grid: NDArray,
    evaluations: int,
) -> PlacementDesign:
    """The result from the per-(placement, case) values ``grid`` (N, N, K, 4)."""
    codes = grid[..., 1]
    status = np.where(
        (codes == FEASIBLE).all(axis=2),
        FEASIBLE,
        np.where((codes == NO_BALANCE).any(axis=2), NO_BALANCE, UNSTABLE),
    ).astype(int)
    ok = status == FEASIBLE
    target = grid[..., 0]
    with np.errstate(all="ignore"):
        worst = np.where(ok, np.nanmax(np.where(ok[..., None], target, -np.inf), axis=2), np.nan)
        expected = np.where(ok, np.nanmean(np.where(ok[..., None], target, 0.0), axis=2), np.nan)
        growth = grid[..., 2]
        computed = ~np.isnan(growth).all(axis=2)
        max_growth = np.full(status.shape, np.nan)
        max_growth[computed] = np.nanmax(growth[computed], axis=1)
        max_growth[status == NO_BALANCE] = np.nan
    chosen = worst if objective == "worst" else expected
    K = cases.shape[0]
    nan_k = np.full(K, np.nan)
    best = np.array([np.nan, np.nan])
    best_worst = best_expected = wb_worst = wb_expected = math.nan
    case_target = case_wb = case_growth = case_ref = nan_k
    verified = False
    if ok.any():
        # least objective; ties (to 1e-12 of the largest) broken by the other statistic,
        # then the first in the triangle z_b1 <= z_b2
        flat = np.where(ok, chosen, np.inf)
        other = np.where(ok, expected if objective == "worst" else worst, np.inf)
        scale = np.nanmax(np.abs(np.where(ok, chosen, np.nan)))
        tied = flat <= flat.min() + 1e-12 * max(scale, 1e-300)
        if symmetric:
            tied &= np.triu(np.ones(tied.shape, dtype=bool))
        cand = np.argwhere(tied)
        i, j = min(cand, key=lambda ij: (other[ij[0], ij[1]], ij[0], ij[1]))
        best = np.array([z[i], z[j]])
        best_worst, best_expected = float(worst[i, j]), float(expected[i, j])
        case_target = grid[i, j, :, 0].copy()
        case_growth = grid[i, j, :, 2].copy()
        case_wb, case_ref, verified = _check_best(params, best, cases, w, case_target)
        wb_worst, wb_expected = float(np.max(case_wb)), float(np.mean(case_wb))
    linear = grid[..., 3][codes == FEASIBLE]
    exact = target[codes == FEASIBLE]
    lin_diff = math.nan
    if exact.size:
        scale = max(float(np.max(exact)), 1e-300)
        with np.errstate(invalid="ignore"):
            lin_diff = (
                float(np.nanmax(np.abs(linear - exact))) / scale
                if np.isfinite(linear).any()
                else math.nan
            )
    return PlacementDesign(
        z_grid=z,
        objective=objective,
        operating_speed=float(params.omega),
        speeds=w,
        symmetric=symmetric,
        cases=cases,
        eccentricity=float(params.unbalance_eccentricity[0]),
        worst=worst,
        expected=expected,
        status=status,
        max_growth=max_growth,
        best_z=best,
        best_worst=best_worst,
        best_expected=best_expected,
        without_balls_worst=wb_worst,
        without_balls_expected=wb_expected,
        case_target=case_target,
        case_without_balls=case_wb,
        case_growth=case_growth,
        case_reference=case_ref,
        verified=bool(verified),
        linear_difference=lin_diff,
        evaluations=evaluations,
    )


def _check_best(
    params: ShaftParams, best: NDArray, cases: NDArray, w: NDArray, targets: NDArray
) -> tuple[NDArray, NDArray, bool]:
    """At the best placement, per case: the target function without the balls (mm²),
    the full nonlinear reference's (mm²), and whether it agrees with ``targets`` to 1e-6
    (of the largest, 1e-9 of the rotor's scale where they vanish) and is stable."""
    from autobalancer.shaft.equilibria import find_equilibria

    without, reference, agree = [], [], True
    for case in cases:
        p = _case_params(params, best[0], best[1], case)
        free = find_equilibria(p, balls=False).equilibria[0]
        without.append(_target(p, free.amplitudes))
        t, status, _ = reference_placement(p, w)
        reference.append(t)
        agree &= status == FEASIBLE
    reference = np.array(reference)
    scale = max(float(np.nanmax(np.abs(targets))), float(np.max(without)) * 1e-9)
    agree &= bool(np.all(np.abs(reference - targets) <= 1e-6 * scale))
    return np.array(without), reference, agree
