r"""Basins of attraction of the two-ball dry-friction balancer (paper 001, planar model).

Where do the balls come to rest when they start at the ball angles
:math:`(\beta_1(0), \beta_2(0))`? :func:`basin_map` runs the stick-slip simulation of
:mod:`autobalancer.friction.simulation` (Moreau-Jean, each run until its balls rest, at
most ``t_max``) from every point of an N x N grid of initial ball angles

.. math:: \beta_1(0) = 2\pi i / N, \quad \beta_2(0) = 2\pi j / N, \qquad i, j = 0 \dots N-1

(rad; the mirror :math:`\beta_1 \leftrightarrow \beta_2` maps the grid onto itself), all
other initial values fixed:

* **table** (``table="origin"``, the default): the balancer centre at the fixed point,
  :math:`\rho(0) = 0` m, at rest in the rotating frame, :math:`\rho'(0) = 0` m/s;
  ``table="whirl"``: on the whirl of the initial ball angles (Eq. 7),
  :math:`\rho(0) = z(\beta(0)) = H(\Omega)\,U(\beta(0))` m, :math:`\rho'(0) = 0` m/s, so
  that a start inside the equilibrium set is an equilibrium and stays put;
* **balls**: at rest relative to the rotor, :math:`\beta_i'(0)` = ``ball_speed`` = 0 rad/s
  (a common speed relative to the rotor may be given).

The drive turns at the constant speed Ω = ``params.omega`` (rad/s). Every point gets its
resting ball angles :math:`\beta_i` (rad, in [0, 2π)), the whirl amplitude of the
equilibrium there, :math:`a = |H(\Omega)\,U(\beta)|` (m,
:math:`H = \Omega^2 / (k - M\Omega^2 + i b\Omega)`,
:math:`U = m_I e + L\sum_i m_i e^{i\beta_i}`), whether it settled (the stopping rule of
:mod:`~autobalancer.friction.simulation`), since when its balls rest (s), the rolling
flag of a run still moving at the cap, whether the resting angles lie in the equilibrium
set (:func:`~autobalancer.friction.equilibrium_set.in_equilibrium_set`), and a class
(:data:`CLASSES`):

* ``better``: at rest with :math:`a \le a_0`, the balancer does not make the whirl worse
  than the amplitude :math:`a_0` of the same rotor without balls
  (:func:`~autobalancer.friction.equilibrium_set.amplitude_without_balancer`);
* ``worse``: at rest with :math:`a > a_0` (as ``fraction_worse_than_without`` of the
  equilibrium-set map counts it);
* ``moving``: not at rest at the cap ``t_max`` (rolling or slow).

**The mirror.** With identical balls (equal mass, diameter, rolling inertia and μ) the
equations are unchanged when the balls swap, and so is the start (the table's start does
not depend on which ball is which): the run from :math:`(b, a)` is the run from
:math:`(a, b)` with the balls swapped. ``mirror=None`` (the default) then integrates only
the points with :math:`i \le j` and fills the others by the swap (half the work);
``mirror=False`` integrates every point. Integrated in full, the two halves agree to
round-off (the impulse solver treats the balls in order, so the sums of a step are not
bit-for-bit symmetric); a test checks the symmetry on a map computed in full.

**Cost.** From these starts the balls stick within about 3 s of simulated time (preset:
90 % within 0.7 s) and the run stops once the table's free whirl has decayed onto the
whirl of the resting balls (about 1.8 s in all, 3 600 steps, 2-3 ms of computing), against
10-106 s for the 45 % of the random starts of paper 001, Sec. 5, that pass through the
rolling mode. A 128 x 128 map (8256 runs) is about 9 s of computing on each of two cores,
measured at 18-35 s on two cores busy with other jobs (docs/friction-results.md,
``benchmarks/basins.py``). The pieces of :data:`PIECE` runs go through
:func:`autobalancer.parallel.map_pieces`; the result does not depend on the number of
workers: every run is integrated by itself, and the amplitudes, set and classes are
evaluated once on the whole map.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import Cancelled, ParameterError
from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    in_equilibrium_set,
    whirl,
)
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import (
    _integrate,
    _integrate_piece,
    check_steps,
    default_times,
)
from autobalancer.parallel import check_workers, map_pieces
from autobalancer.profiles import SpeedProfile
from autobalancer.results import Result, Table

__all__ = [
    "BETTER",
    "CLASSES",
    "MAX_BASIN_STEPS",
    "MAX_GRID",
    "MIN_GRID",
    "MOVING",
    "PIECE",
    "TABLE_STARTS",
    "WORSE",
    "BasinMap",
    "basin_map",
    "basin_starts",
]

#: The resting classes, by their code in :attr:`BasinMap.rest_class`.
CLASSES = ("better", "worse", "moving")
BETTER, WORSE, MOVING = range(3)
#: Bounds of the grid points per angle.
MIN_GRID, MAX_GRID = 2, 1024
#: Most steps one map may take at its cap: grid² t_max / dt (a 1024² map of 120 s at
#: 0.5 ms; the runs stop once they rest, so a map costs far less than its bound).
MAX_BASIN_STEPS = 2.6e11
#: Runs per piece of work (a worker process takes the next piece when done, and the
#: progress is reported per piece); the split does not change the result.
PIECE = 64
#: The table's initial states that :func:`basin_map` knows.
TABLE_STARTS = ("origin", "whirl")


@dataclass(frozen=True)
class BasinMap(Result):
    """Where the balls come to rest from every initial ball angle (β1(0), β2(0)).

    Attributes
    ----------
    beta1_start, beta2_start : (N,) arrays, rad
        The grid of initial angles 2πk/N; point ``[i, j]`` starts at
        ``(beta1_start[i], beta2_start[j])``.
    beta : (N, N, 2) array, rad
        Resting (final) ball angles in [0, 2π).
    amplitude : (N, N) array, m
        Whirl amplitude of the equilibrium at the resting angles.
    settled, rolling, in_set : (N, N) bool arrays
        At rest before ``t_max``; still moving at ``t_max`` in the rolling mode; resting
        angles in the equilibrium set.
    start_in_set : (N, N) bool array
        The initial angles lie in the equilibrium set (with ``table="whirl"`` such a start
        is an equilibrium).
    settle_time : (N, N) array, s
        Since when the balls rest (NaN where not settled).
    rest_class : (N, N) int array
        Index into :data:`CLASSES`: ``better`` (a ≤ a₀), ``worse`` (a > a₀), ``moving``.
    amplitude_without_abb : float, m
        a₀, the whirl amplitude with the balls removed.
    omega : float, rad/s
    mu : tuple of float
    t_max, dt : float, s
        Cap on the simulated time of each run, time step.
    table : str
        The table's start (:data:`TABLE_STARTS`), ``ball_speed`` (rad/s) the balls' speed
        relative to the rotor at the start.
    mirrored : bool
        Only the points with i ≤ j were integrated, the others filled by the swap.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "mu": "friction coefficient of each ball",
        "grid": "grid points per initial angle (initial angles 2πk/grid, rad)",
        "t_max": "cap on the simulated time of each run, s (a run stops once it has settled)",
        "dt": "time step, s",
        "table": "the table's start: 'origin' (at rest at the fixed point) or 'whirl'",
        "ball_speed": "initial speed of the balls relative to the rotor, rad/s",
        "mirrored": "only points with beta1(0) <= beta2(0) integrated, the others by the swap",
        "runs": "runs integrated",
        "amplitude_without_abb": "whirl amplitude with the balls removed, m",
        "fraction_settled": "fraction of the initial points whose balls came to rest",
        "fraction_better": "fraction at rest with a whirl no larger than without balancer",
        "fraction_worse": "fraction at rest with a whirl larger than without balancer",
        "fraction_moving": "fraction not at rest at t_max",
        "fraction_rolling": "fraction still moving at t_max in the rolling mode",
        "fraction_settled_in_set": (
            "of the settled points, the fraction resting inside the equilibrium set (or null)"
        ),
        "settle_time_median": "median settle time of the settled points, s (or null)",
        "settle_time_p90": "90th percentile of the settle times of the settled points, s (or null)",
        "settle_time_max": "longest settle time of the settled points, s (or null)",
    }

    beta1_start: NDArray
    beta2_start: NDArray
    beta: NDArray
    amplitude: NDArray
    settled: NDArray
    settle_time: NDArray
    rolling: NDArray
    in_set: NDArray
    rest_class: NDArray
    start_in_set: NDArray
    amplitude_without_abb: float
    omega: float
    mu: tuple[float, ...]
    t_max: float
    dt: float
    table: str = "origin"
    ball_speed: float = 0.0
    mirrored: bool = False
    runs: int = 0

    @property
    def grid(self) -> int:
        """Grid points per initial angle."""
        return int(self.beta1_start.size)

    def fraction(self, name: str) -> float:
        """Fraction of the initial points in the class ``name`` (:data:`CLASSES`)."""
        return float(np.mean(self.rest_class == CLASSES.index(name)))

    def _dict(self) -> dict:
        times = self.settle_time[self.settled]
        inside = self.in_set[self.settled]
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "grid": self.grid,
            "t_max": self.t_max,
            "dt": self.dt,
            "table": self.table,
            "ball_speed": self.ball_speed,
            "mirrored": self.mirrored,
            "runs": self.runs,
            "amplitude_without_abb": self.amplitude_without_abb,
            "fraction_settled": np.mean(self.settled),
            "fraction_better": self.fraction("better"),
            "fraction_worse": self.fraction("worse"),
            "fraction_moving": self.fraction("moving"),
            "fraction_rolling": np.mean(self.rolling),
            "fraction_settled_in_set": np.mean(inside) if inside.size else None,
            "settle_time_median": np.median(times) if times.size else None,
            "settle_time_p90": np.percentile(times, 90) if times.size else None,
            "settle_time_max": np.max(times) if times.size else None,
        }

    def columns(self) -> Table:
        """One row per initial point (β1(0) slowest): beta1_start, beta2_start, beta1,
        beta2 (rad), amplitude (m), settled (0/1), settle_time (s, NaN if not settled),
        rolling (0/1), in_set (0/1), start_in_set (0/1), class (text, :data:`CLASSES`)."""
        b1, b2 = np.meshgrid(self.beta1_start, self.beta2_start, indexing="ij")
        return {
            "beta1_start": b1.ravel(),
            "beta2_start": b2.ravel(),
            "beta1": self.beta[..., 0].ravel(),
            "beta2": self.beta[..., 1].ravel(),
            "amplitude": self.amplitude.ravel(),
            "settled": self.settled.ravel().astype(int),
            "settle_time": self.settle_time.ravel(),
            "rolling": self.rolling.ravel().astype(int),
            "in_set": self.in_set.ravel().astype(int),
            "start_in_set": self.start_in_set.ravel().astype(int),
            "class": [CLASSES[c] for c in self.rest_class.ravel()],
        }


def _identical_balls(params: FrictionParams) -> bool:
    """Whether swapping the two balls leaves the equations unchanged."""
    return all(
        len(set(values)) == 1
        for values in (
            params.ball_mass,
            params.ball_diameter,
            params.ball_inertia_factor,
            params.mu,
        )
    )


def basin_starts(
    params: FrictionParams, grid: int, *, table: str = "origin", ball_speed: float = 0.0
) -> tuple[NDArray, NDArray]:
    """The initial states ``(q0, v0)`` (grid², 4) of :func:`basin_map`, point ``[i, j]`` in
    row ``i * grid + j`` (module docstring: the table at the origin or on the whirl of the
    initial angles, at rest in the rotating frame; the balls at ``ball_speed`` rad/s
    relative to the rotor)."""
    beta = 2 * np.pi * np.arange(grid) / grid
    b1, b2 = np.meshgrid(beta, beta, indexing="ij")
    angles = np.column_stack([b1.ravel(), b2.ravel()])
    q0 = np.zeros((grid * grid, 4))
    v0 = np.zeros_like(q0)
    q0[:, 2:] = angles
    v0[:, 2:] = ball_speed
    if table == "whirl":
        z = whirl(params, angles)
        q0[:, 0], q0[:, 1] = z.real, z.imag
    return q0, v0


def _check(
    params: FrictionParams,
    grid: int,
    t_max: float,
    dt: float,
    table: str,
    ball_speed: float,
    workers: int,
    scheduler: str | None,
) -> None:
    """One-line ParameterErrors for what :func:`basin_map` cannot do."""
    if params.balls != 2:
        raise ParameterError(
            f"a basin map over (beta1, beta2) needs exactly 2 balls (got balls = {params.balls})"
        )
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer):
        raise ParameterError(f"grid must be an integer (got {grid!r})")
    if not MIN_GRID <= grid <= MAX_GRID:
        raise ParameterError(f"grid must be from {MIN_GRID} to {MAX_GRID} points (got {grid})")
    for name, value in (("t_max", t_max), ("dt", dt)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a finite number > 0 (got {value!r})")
    check_steps(t_max, dt)
    work = grid * grid * t_max / dt
    if work > MAX_BASIN_STEPS:
        raise ParameterError(
            f"grid² t_max / dt = {work:.3g} steps: a basin map takes at most "
            f"{MAX_BASIN_STEPS:.2g} (a smaller grid, a larger dt or a shorter t_max)"
        )
    if table not in TABLE_STARTS:
        raise ParameterError(f"table must be one of {', '.join(TABLE_STARTS)} (got {table!r})")
    if not (isinstance(ball_speed, int | float) and math.isfinite(ball_speed)):
        raise ParameterError(f"ball_speed must be a finite number, rad/s (got {ball_speed!r})")
    check_workers(workers, scheduler)


def basin_map(
    params: FrictionParams,
    grid: int = 32,
    *,
    t_max: float | None = None,
    dt: float | None = None,
    table: str = "origin",
    ball_speed: float = 0.0,
    mirror: bool | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> BasinMap:
    """Where the balls rest from every point of an N x N grid of initial ball angles.

    Parameters
    ----------
    params : FrictionParams
        The balancer (two balls; constant drive speed ``params.omega``, rad/s).
    grid : int
        N, points per initial angle (2 to :data:`MAX_GRID`): β(0) = 2πk/N, k = 0 .. N-1.
    t_max, dt : float, optional
        Cap on the simulated time of each run and time step, s (as
        :func:`~autobalancer.friction.simulation.simulate`; by default from the rotor's
        rate, :func:`~autobalancer.friction.simulation.default_times`: 120 s and 5e-4 s
        at the preset). At most :data:`MAX_BASIN_STEPS` steps in all.
    table : str
        The table's start: ``"origin"`` (ρ = 0, ρ' = 0 in the rotating frame) or
        ``"whirl"`` (ρ = z(β(0)), ρ' = 0); module docstring.
    ball_speed : float
        Initial speed of both balls relative to the rotor, rad/s (0: at rest on it).
    mirror : bool or None
        Integrate only the points with β1(0) ≤ β2(0) and fill the others by swapping the
        balls: None (default) where the balls are identical, False never (True where the
        balls are identical, else a ParameterError).
    workers : int
        Local processes that share the pieces of :data:`PIECE` runs
        (:func:`autobalancer.parallel.map_pieces`); the result is the same for any number.
    scheduler : str, optional
        Address of a running Dask scheduler to run the pieces on instead.
    progress : callable, optional
        ``progress(fraction)`` after each piece (the fraction of the pieces done, 0..1).
    cancelled : callable, optional
        Polled before the runs and after each piece (with ``workers`` = 1 also every
        10 ms of simulated time); when it returns True,
        :class:`~autobalancer.errors.Cancelled` is raised.
    """
    defaults = default_times(params)
    t_max = defaults["t_max"] if t_max is None else t_max
    dt = defaults["dt"] if dt is None else dt
    _check(params, grid, t_max, dt, table, ball_speed, workers, scheduler)
    identical = _identical_balls(params)
    if mirror and not identical:
        raise ParameterError(
            "mirror needs identical balls (ball_mass, ball_diameter, ball_inertia_factor, mu)"
        )
    mirrored = identical if mirror is None else bool(mirror)
    q0, v0 = basin_starts(params, grid, table=table, ball_speed=float(ball_speed))
    i, j = np.divmod(np.arange(grid * grid), grid)
    todo = np.flatnonzero(i <= j) if mirrored else np.arange(grid * grid)
    options = dict(
        t_max=float(t_max),
        dt=float(dt),
        profile=SpeedProfile.constant(params.omega),
        viscous=False,
        hold=defaults["hold"],
        rtol=0.02,
    )
    pieces = [todo[k : k + PIECE] for k in range(0, todo.size, PIECE)]
    q = np.empty_like(q0)
    settled = np.zeros(grid * grid, dtype=bool)
    settle_time = np.full(grid * grid, np.nan)
    rolling = np.zeros(grid * grid, dtype=bool)

    def keep(rows: NDArray, part: tuple) -> None:
        q[rows], settled[rows], settle_time[rows], rolling[rows] = (
            part[0],
            part[2],
            part[3],
            part[4],
        )

    if cancelled is not None and cancelled():
        raise Cancelled(f"basin map cancelled before its {todo.size} runs")
    local = scheduler is None and (workers == 1 or len(pieces) <= 1)
    if not local:
        # No runs: compiles (or loads) the kernel here once, before the workers start.
        _integrate(params, q0[:0], v0[:0], **options)

    def report(done: int, total: int) -> None:
        if progress is not None:
            progress(done / total)

    parts = map_pieces(
        # In this process the runs also poll ``cancelled`` every 10 ms of simulated time.
        functools.partial(_integrate_piece, params, {**options, "cancelled": cancelled})
        if local
        else functools.partial(_integrate_piece, params, options),
        [(q0[rows], v0[rows]) for rows in pieces],
        workers=workers,
        scheduler=scheduler,
        progress=report,
        cancelled=cancelled,
    )
    for rows, part in zip(pieces, parts, strict=True):
        keep(rows, part)
    if mirrored:
        # Point [j, i] is point [i, j] with the balls swapped.
        lower = np.flatnonzero(i > j)
        source = j[lower] * grid + i[lower]
        q[lower] = q[source][:, [0, 1, 3, 2]]
        settled[lower], settle_time[lower], rolling[lower] = (
            settled[source],
            settle_time[source],
            rolling[source],
        )
    beta = np.mod(q[:, 2:], 2 * np.pi)
    amplitude = np.abs(whirl(params, beta))
    a0 = amplitude_without_balancer(params)
    rest_class = np.where(settled, np.where(amplitude > a0, WORSE, BETTER), MOVING)
    shape = (grid, grid)
    start = 2 * np.pi * np.arange(grid) / grid
    return BasinMap(
        beta1_start=start,
        beta2_start=start.copy(),
        beta=beta.reshape(grid, grid, 2),
        amplitude=amplitude.reshape(shape),
        settled=settled.reshape(shape),
        settle_time=settle_time.reshape(shape),
        rolling=rolling.reshape(shape),
        in_set=in_equilibrium_set(params, beta).reshape(shape),
        rest_class=rest_class.astype(np.int8).reshape(shape),
        start_in_set=in_equilibrium_set(params, q0[:, 2:]).reshape(shape),
        amplitude_without_abb=a0,
        omega=params.omega,
        mu=params.mu,
        t_max=float(t_max),
        dt=float(dt),
        table=table,
        ball_speed=float(ball_speed),
        mirrored=mirrored,
        runs=int(todo.size),
    )
