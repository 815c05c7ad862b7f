r"""The balanced branch over drive speeds, its linearisation and its stability.

:func:`balanced_branch` follows the balanced equilibrium of :mod:`.equilibria` over speeds
(Newton's method from the linear balancing solution at every speed at once, then
continuation along the speeds and in the unbalance where that fails);
:func:`linearised_branch` linearises it at every speed (:class:`LinearisedBranch`, which
gives the stability for any ball drag without solving again); :func:`stability_sweep` and
:func:`stability_map` are paper 000's Figs. 5a and 5b, judged by the stability rule of
:mod:`autobalancer.numerics.stability`.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import Cancelled, ParameterError
from autobalancer.numerics.stability import growth_and_stability
from autobalancer.parallel import check_workers, map_pieces
from autobalancer.parameters import MAGNITUDE
from autobalancer.results import Result, Table
from autobalancer.shaft.balancing import linear_balancing
from autobalancer.shaft.ball_groups import grouped_starts
from autobalancer.shaft.equilibria import (
    LARGE_SLOPE,
    balanced_equilibrium,
    by_unbalance_continuation,
    kinds_of,
    slopes,
    station_whirl,
    still,
)
from autobalancer.shaft.linearisation import eigenvalues, linearise
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import newton
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "LinearisedBranch",
    "StabilityMap",
    "StabilitySweep",
    "balanced_branch",
    "branch_stability_map",
    "linearised_branch",
    "stability_map",
    "stability_sweep",
]


#: Speeds of a branch, as a number of equal parts of its grid, where the balanced state is
#: sought by continuation in the unbalance even though no neighbour has one.
PROBES = 20


def balanced_branch(
    params: ShaftParams,
    omegas: NDArray,
    *,
    search: bool = True,
    cancelled: Callable[[], bool] | None = None,
    start: NDArray | None = None,
) -> NDArray:
    """States (len(ω), ndof) of the balanced equilibrium at the speeds ``omegas`` (rad/s);
    NaN rows where it does not exist or was not found.

    At every speed at once, Newton's method from the linear balancing solution (with
    three balls or more per balancer, from its groups: :func:`_grouped_branch`); then,
    with ``search``, at the speeds where that failed, Newton's method from the states
    found at the neighbouring speeds, and :func:`balanced_equilibrium`'s continuation in
    the unbalance where the linear solution says the balls can balance, next to the
    speeds found, and at :data:`PROBES` speeds spread over the grid (a run of speeds
    without a balanced state costs a continuation at each end and at each probe in it).
    ``start`` (a state near the balanced one at the speed nearest ``params.omega``, e.g.
    of a branch of nearby parameters) is tried there when the linear start fails.
    ``cancelled()``, if given, is polled before each stage and each speed searched
    again; True raises :class:`~autobalancer.errors.Cancelled`.
    """

    def check() -> None:
        if cancelled is not None and cancelled():
            raise Cancelled("balanced branch cancelled")

    omegas = np.asarray(omegas, dtype=float)
    model = ShaftModel(params)
    out = np.full((omegas.size, model.ndof), np.nan)
    if omegas.size == 0 or not model.n_balls or params.balls_per_balancer < 2:
        return out
    check()
    lin = linear_balancing(model, omegas)
    if params.balls_per_balancer >= 3:
        out = _grouped_branch(model, omegas, lin.state)
        good = ~np.isnan(out[:, 0])
    else:
        solved = newton(model, lin.state, omega=omegas)
        good = solved.converged & (kinds_of(model, solved.q) == "balanced")
        out[good] = solved.q[good]
    k0 = int(np.argmin(np.abs(omegas - params.omega)))
    if not good[k0] and start is not None and np.shape(start) == (model.ndof,):
        again = newton(model, np.asarray(start, float)[None], omega=omegas[k0 : k0 + 1])
        if again.converged[0] and kinds_of(model, again.q)[0] == "balanced":
            out[k0] = again.q[0]
    if not search:
        return out
    # large slopes: several balanced states; the least-whirl one of the full search
    for k in np.flatnonzero(good & (slopes(model, np.nan_to_num(out)) > LARGE_SLOPE)):
        check()
        found = balanced_equilibrium(params.replace(omega=float(omegas[k])))
        out[k] = np.nan if found is None else found.q
    _along_speeds(model, omegas, out, check)
    # last, by continuation in the size of the unbalance: where the linear solution says
    # the balls can balance, next to the speeds found, and at every PROBES-th part of the
    # speeds (the balanced state can outlast the linear solution's capacity, tilted disks
    # and large deflections balance too, and it can come back at higher speeds); each
    # state found is followed along the speeds again, until no new speed is found
    tried = np.zeros(omegas.size, dtype=bool)
    feasible = lin.feasible.all(axis=1)
    probe = np.zeros(omegas.size, dtype=bool)
    probe[:: max(1, omegas.size // PROBES)] = True
    while True:
        missing = np.isnan(out[:, 0]) & ~tried
        found_here = ~np.isnan(out[:, 0])
        beside = np.zeros(omegas.size, dtype=bool)
        beside[:-1] |= found_here[1:]
        beside[1:] |= found_here[:-1]
        todo = np.flatnonzero(missing & (feasible | beside | probe))
        if todo.size == 0:
            return out
        for k in todo:
            check()
            tried[k] = True
            found = by_unbalance_continuation(params.replace(omega=float(omegas[k])))
            if found is not None:
                out[k] = found.q
        _along_speeds(model, omegas, out, check)


def _along_speeds(
    model: ShaftModel, omegas: NDArray, out: NDArray, check: Callable[[], None]
) -> None:
    """Fill NaN rows of ``out`` (speeds, ndof) by following the states found along the
    speeds, outwards in both directions, halving the steps where Newton fails."""
    for order in (np.arange(omegas.size), np.arange(omegas.size)[::-1]):
        for i, k in itertools.pairwise(order):
            if np.isnan(out[k, 0]) and not np.isnan(out[i, 0]):
                check()
                q = _continued(model, out[i], omegas[i], omegas[k])
                if q is not None and kinds_of(model, q[None])[0] == "balanced":
                    out[k] = q


def _grouped_branch(model: ShaftModel, omegas: NDArray, linear: NDArray) -> NDArray:
    """With three balls or more per balancer, states (len(ω), ndof) at the speeds
    ``omegas`` of the balanced state among the groups of balls (:mod:`.ball_groups`) from
    the linear balancing solutions ``linear`` (len(ω), ndof): the stable one that whirls
    least, else the one that whirls least; NaN rows where none converged."""
    out = np.full(linear.shape, np.nan)
    starts, origin = grouped_starts(model, linear, still(model, linear), omegas)
    solved = newton(model, starts, omega=omegas[origin])
    idx = np.flatnonzero(solved.converged & (kinds_of(model, solved.q) == "balanced"))
    if idx.size == 0:
        return out
    q, w = solved.q[idx], omegas[origin[idx]]
    _, stable = growth_and_stability(eigenvalues(*linearise(model, q, w)))
    whirl = np.stack(list(station_whirl(model, q).values()), -1).max(axis=1)
    for k in np.unique(origin[idx]):
        here = np.flatnonzero(origin[idx] == k)
        best = min(here, key=lambda i: (not stable[i], whirl[i]))
        out[k] = q[best]
    return out


def _continued(model: ShaftModel, q: NDArray, w_from: float, w_to: float, depth: int = 0):
    """Newton at ``w_to`` from the solution ``q`` at ``w_from``, halving the step on failure."""
    solved = newton(model, q[None], iters=12, omega=np.array([w_to]))
    if solved.converged[0]:
        return solved.q[0]
    if depth >= 4:
        return None
    w_mid = 0.5 * (w_from + w_to)
    q_mid = _continued(model, q, w_from, w_mid, depth + 1)
    return None if q_mid is None else _continued(model, q_mid, w_mid, w_to, depth + 1)


@dataclass(frozen=True)
class LinearisedBranch:
    r"""The balanced branch over drive speeds, linearised at every speed where it was found.

    :math:`M\,\Delta\ddot q + C\,\Delta\dot q + K\,\Delta q = 0` with ``stiffness`` K,
    ``damping`` C (with the ball drag ``drag`` of the parameters it was computed for) and
    ``mass`` M, each (found speeds, ndof, ndof). The equilibria do not depend on the ball
    drag D (it acts on velocities only), and C is linear in it (the term :math:`D\dot\varphi`),
    so :meth:`growth` gives the stability for any other D without solving again.

    Attributes
    ----------
    omega : NDArray
        Drive speeds (S,), rad/s.
    states : NDArray
        Balanced states (S, ndof); NaN rows where the branch was not found.
    stiffness, damping, mass : NDArray
        K, C, M at the speeds where it was found, (F, ndof, ndof).
    balls : slice
        The ball coordinates among the ndof.
    drag : NDArray
        Fluid drag D of every ball coordinate in ``damping``, N m s.
    natural_frequency : float
        The rotor's first natural frequency at rest (balls removed), rad/s.
    """

    omega: NDArray
    states: NDArray
    stiffness: NDArray
    damping: NDArray
    mass: NDArray
    balls: slice
    drag: NDArray
    natural_frequency: float

    @property
    def found(self) -> NDArray:
        """Where the balanced state was found (S,) bool."""
        return ~np.isnan(self.states[:, 0])

    def state_at(self, omega: float) -> NDArray | None:
        """A start for Newton's method at speed ``omega`` (rad/s; the speeds ascending): the
        branch interpolated linearly between the two speeds around it, or None outside the
        speeds or where it was not found at either."""
        w = self.omega
        if w.size < 2 or not w[0] <= omega <= w[-1]:
            return None
        hi = int(np.clip(np.searchsorted(w, omega), 1, w.size - 1))
        lo = hi - 1
        if not (self.found[lo] and self.found[hi]):
            return None
        t = (omega - w[lo]) / (w[hi] - w[lo])
        return (1.0 - t) * self.states[lo] + t * self.states[hi]

    def thinned(self, step: int) -> LinearisedBranch:
        """The branch at every ``step``-th speed (the first and every step-th after it)."""
        chosen = np.arange(self.omega.size)[::step]
        rows = np.searchsorted(np.flatnonzero(self.found), chosen[self.found[chosen]])
        return LinearisedBranch(
            self.omega[::step],
            self.states[::step],
            self.stiffness[rows],
            self.damping[rows],
            self.mass[rows],
            self.balls,
            self.drag,
            self.natural_frequency,
        )

    def growth(self, ball_damping: float | NDArray | None = None) -> tuple[NDArray, NDArray]:
        """max Re(λ) (S,), 1/s, NaN where no balanced state, and stability (S,) bool, with
        the ball drag ``ball_damping`` (N m s: one value for every ball, or one per ball
        coordinate; None: the drag it was computed with)."""
        growth = np.full(self.omega.size, np.nan)
        stable = np.zeros(self.omega.size, dtype=bool)
        if not self.found.any():
            return growth, stable
        C = self.damping
        if ball_damping is not None:
            C = C.copy()
            idx = np.arange(self.balls.start, self.balls.stop)
            C[:, idx, idx] += (
                np.broadcast_to(np.asarray(ball_damping, float), idx.shape) - self.drag
            )
        growth[self.found], stable[self.found] = growth_and_stability(
            eigenvalues(self.stiffness, C, self.mass)
        )
        return growth, stable

    def sweep(
        self, ball_damping: float | NDArray | None = None, speed: float = math.nan
    ) -> StabilitySweep:
        """:meth:`growth` as a :class:`StabilitySweep` (``speed``: the operating speed to
        mark, rad/s)."""
        growth, stable = self.growth(ball_damping)
        return StabilitySweep(self.omega, growth, stable, self.natural_frequency, speed)


@dataclass(frozen=True)
class StabilitySweep(Result):
    """Stability of the balanced state over drive speeds (paper 000, Fig. 5a).

    ``max_real_eigenvalue`` (S,) 1/s, NaN where the balanced state does not exist or could
    not be followed; ``stable`` (S,) bool; at the speeds ``omega`` (S,) rad/s. Also the
    rotor's first ``natural_frequency`` at rest and the ``operating_speed`` (rad/s), which
    the figure marks.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speeds, rad/s",
        "max_real_eigenvalue": (
            "largest real part of the balanced state's eigenvalues at each speed, 1/s "
            "(null where there is no balanced state); negative: stable"
        ),
        "stable": "whether the balanced state is stable at each speed",
        "natural_frequency": "the rotor's first natural frequency at rest without balls, rad/s",
        "operating_speed": "the drive speed of the parameters, rad/s (null if none)",
    }
    #: Missing where: no balanced state at a speed; no operating speed.
    MISSING: ClassVar[frozenset[str]] = frozenset({"max_real_eigenvalue", "operating_speed"})

    omega: NDArray
    max_real_eigenvalue: NDArray
    stable: NDArray
    natural_frequency: float
    operating_speed: float = math.nan

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "max_real_eigenvalue": self.max_real_eigenvalue,
            "stable": self.stable,
            "natural_frequency": self.natural_frequency,
            "operating_speed": self.operating_speed,
        }

    def columns(self) -> Table:
        """omega (rad/s), max_real_eigenvalue (1/s, NaN where none), stable (0/1)."""
        return {
            "omega": self.omega,
            "max_real_eigenvalue": self.max_real_eigenvalue,
            "stable": self.stable.astype(int),
        }


@dataclass(frozen=True)
class StabilityMap(Result):
    """Stability of the balanced state over drive speeds and ball drags (Fig. 5b).

    ``max_real_eigenvalue`` and ``stable`` are (len(ball_damping), len(omega)): rows the
    ball drags D (N m s, applied to every balancer), columns the speeds (rad/s); NaN where
    there is no balanced state. ``operating_speed`` and ``operating_damping``: the point of
    the parameters (the figure's star).
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speeds, rad/s",
        "ball_damping": "ball drags D applied to every balancer, N m s",
        "max_real_eigenvalue": (
            "rows per ball drag, columns per speed: largest real part of the balanced "
            "state's eigenvalues, 1/s (null where there is no balanced state)"
        ),
        "stable": "rows per ball drag, columns per speed: whether the balanced state is stable",
        "operating_speed": "the drive speed of the parameters, rad/s",
        "operating_damping": "the ball drag of the parameters' first balancer, N m s",
    }
    #: Missing where: no balanced state at a point; no operating point.
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {"max_real_eigenvalue", "operating_speed", "operating_damping"}
    )

    omega: NDArray
    ball_damping: NDArray
    max_real_eigenvalue: NDArray
    stable: NDArray
    operating_speed: float = math.nan
    operating_damping: float = math.nan

    def _dict(self) -> dict:
        return {name: getattr(self, name) for name in self.FIELDS}

    def columns(self) -> Table:
        """One row per (ω, D) cell: omega (rad/s), ball_damping (N m s),
        max_real_eigenvalue (1/s, NaN where no balanced state), stable (0/1)."""
        w, d = np.meshgrid(self.omega, self.ball_damping)  # shape (len(D), len(ω))
        return {
            "omega": w.ravel(),
            "ball_damping": d.ravel(),
            "max_real_eigenvalue": self.max_real_eigenvalue.ravel(),
            "stable": self.stable.ravel().astype(int),
        }


def linearised_branch(
    params: ShaftParams,
    omegas: NDArray,
    *,
    search: bool = True,
    cancelled: Callable[[], bool] | None = None,
    start: NDArray | None = None,
) -> LinearisedBranch:
    """:func:`balanced_branch` over ``omegas`` (rad/s), linearised where it was found
    (``search``, ``cancelled`` and ``start`` as there)."""
    omegas = np.asarray(omegas, dtype=float)
    model = ShaftModel(params)
    states = balanced_branch(params, omegas, search=search, cancelled=cancelled, start=start)
    found = ~np.isnan(states[:, 0])
    if cancelled is not None and cancelled():
        raise Cancelled("balanced branch cancelled")
    if found.any():
        K, C, M = linearise(model, states[found], omegas[found])
    else:
        K = C = M = np.zeros((0, model.ndof, model.ndof))
    first = float(natural_frequencies(params)[0])
    return LinearisedBranch(omegas, states, K, C, M, model.ball_slice(), model.ball_drag(), first)


def stability_sweep(params: ShaftParams, omegas: NDArray) -> StabilitySweep:
    """Stability of the balanced equilibrium over drive speeds ``omegas`` (rad/s, > 0):
    paper 000, Fig. 5a.

    The balanced branch is followed by :func:`balanced_branch` and linearised at all
    speeds at once (:func:`linearised_branch`).
    """
    omegas = _speeds(omegas)
    return linearised_branch(params, omegas).sweep(speed=params.omega)


#: Most (drag, speed) points of a stability map, each an eigenvalue problem.
MAX_MAP_POINTS = 1_000_000


def stability_map(
    params: ShaftParams,
    omegas: NDArray,
    dampings: NDArray,
    *,
    workers: int = 1,
    scheduler: str | None = None,
) -> StabilityMap:
    """Stability of the balanced state over speeds ``omegas`` (rad/s, > 0) and ball drags
    ``dampings`` (N m s, >= 0, applied to every balancer): paper 000, Fig. 5b.

    The balanced branch is followed over the speeds here, once; its eigenvalues at the
    drags are pieces of :func:`autobalancer.parallel.map_pieces` (here, on ``workers``
    local processes, or on the Dask cluster at ``scheduler``; the same numbers wherever).
    """
    check_workers(workers, scheduler)
    branch = linearised_branch(params, _speeds(omegas))
    return branch_stability_map(branch, dampings, params, workers=workers, scheduler=scheduler)


def branch_stability_map(
    branch: LinearisedBranch,
    dampings: NDArray,
    params: ShaftParams | None = None,
    *,
    workers: int = 1,
    scheduler: str | None = None,
) -> StabilityMap:
    """:func:`stability_map` of an already linearised branch over ball drags ``dampings``
    (N m s; ``params``: the operating point to mark)."""
    try:
        dampings = np.asarray(dampings, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"ball drags must be numbers (got {dampings!r})") from None
    inside = np.isfinite(dampings) & (dampings >= 0) & (dampings <= MAGNITUDE)
    if dampings.ndim != 1 or not np.all(inside):
        raise ParameterError(
            f"ball drags must be >= 0 and at most 1e50 N m s (got {_shorten(dampings)})"
        )
    if dampings.size * branch.omega.size > MAX_MAP_POINTS:
        raise ParameterError(
            f"{dampings.size} drags x {branch.omega.size} speeds: a stability map has at most "
            f"{MAX_MAP_POINTS:.0e} points (fewer drags or speeds)"
        )
    pieces = workers if scheduler is None else max(workers, 2)
    parts = map_pieces(
        functools.partial(_growth_rows, branch),
        [d for d in np.array_split(dampings, max(1, min(dampings.size, pieces))) if d.size],
        workers=workers,
        scheduler=scheduler,
    )
    rows = [row for part in parts for row in part]
    shape = (dampings.size, branch.omega.size)
    return StabilityMap(
        branch.omega,
        dampings,
        np.array([g for g, _ in rows]).reshape(shape),
        np.array([s for _, s in rows]).reshape(shape),
        math.nan if params is None else params.omega,
        math.nan if params is None else float(params.ball_damping[0]),
    )


def _growth_rows(branch: LinearisedBranch, dampings: NDArray) -> list[tuple[NDArray, NDArray]]:
    """:meth:`LinearisedBranch.growth` at each of the drags ``dampings`` (N m s)."""
    return [branch.growth(d) for d in dampings]


def _speeds(omegas: NDArray) -> NDArray:
    """Drive speeds as a 1-D array, checked: finite, > 0 rad/s and from 1/MAGNITUDE to
    MAGNITUDE (:data:`~autobalancer.parameters.MAGNITUDE`; ω² of a speed 5e-324 is 0)."""
    try:
        omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"drive speeds must be numbers (got {omegas!r})") from None
    inside = np.isfinite(omegas) & (omegas >= 1 / MAGNITUDE) & (omegas <= MAGNITUDE)
    if omegas.ndim != 1 or not omegas.size or not np.all(inside):
        raise ParameterError(
            f"drive speeds must be > 0 rad/s, from 1e-50 to 1e50 (got {_shorten(omegas)})"
        )
    return omegas


def _shorten(values: NDArray) -> str:
    """``values`` as text, at most a few of them."""
    return np.array2string(np.asarray(values), threshold=6, edgeitems=2)
