"""The dashboard's results, cached on the (hashable) parameter sets and shared by every
session of the process: a second session, or going back to earlier values, is immediate.

Quick results (maps, viscous equilibria, natural frequencies) are kept by
``functools.lru_cache``; long computations in a :class:`Finished` once complete, so that a
cancelled one (a newer input superseded it) is not kept.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError
from autobalancer.friction.basins import BasinMap, basin_map
from autobalancer.friction.equilibrium_set import EquilibriumSetMap, equilibrium_set_map
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import (
    StickSlipResult,
    random_initial_conditions,
    random_runs,
    simulate,
)
from autobalancer.friction.startup import StartupComparison, compare_startup
from autobalancer.friction.viscous import ViscousEquilibrium, viscous_equilibria
from autobalancer.presets import shaft_drags, shaft_speeds, views
from autobalancer.results import Table
from autobalancer.shaft.branch import (
    LinearisedBranch,
    StabilityMap,
    StabilitySweep,
    branch_stability_map,
    linearised_branch,
)
from autobalancer.shaft.campbell_diagram import CampbellDiagram, campbell
from autobalancer.shaft.equilibria import (
    EquilibriumSet,
    ShaftEquilibrium,
    balanced_equilibrium,
    find_equilibria,
)
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import concat_tables, stream_pair

from .background import Emit

__all__ = [
    "BALANCED",
    "BASINS",
    "BASIN_T_MAX",
    "BRANCHES",
    "CAMPBELLS",
    "EMIT_INTERVAL",
    "RESPONSES",
    "RESTS",
    "REST_T_MAX",
    "SHAFT_MAP_STEP",
    "STABILITY_MAPS",
    "STARTUPS",
    "STICK_SLIPS",
    "SWEEPS",
    "Finished",
    "balanced_state",
    "branch_key",
    "cached_basins",
    "cached_branch",
    "cached_campbell",
    "cached_equilibria",
    "cached_map",
    "cached_responses",
    "cached_rests",
    "cached_stability_map",
    "cached_startup",
    "cached_stick_slip",
    "cached_sweep",
    "first_natural_frequency",
    "shaft_grid",
]


class Finished:
    """Results of long computations by key, kept once complete (a cancelled computation
    raises or returns None and is not kept); beyond ``size`` the oldest goes. Shared by
    every session of the process, thread-safe."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._results: OrderedDict[Any, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any:
        """The result for ``key`` if complete, else None."""
        with self._lock:
            if key in self._results:
                self._results.move_to_end(key)
                return self._results[key]
        return None

    def put(self, key: Any, value: Any) -> Any:
        with self._lock:
            self._results[key] = value
            while len(self._results) > self.size:
                self._results.popitem(last=False)
        return value

    def compute(self, key: Any, work: Callable[[], Any]) -> Any:
        """The kept result for ``key``, or ``work()`` (kept when it returns)."""
        found = self.get(key)
        return found if found is not None else self.put(key, work())


# -- dry friction (paper 001) ----------------------------------------------------------------


def cached_map(params: FrictionParams, grid: int) -> EquilibriumSetMap:
    """:func:`equilibrium_set_map` on ``grid`` points per angle, cached on the parameters
    it depends on: a new ball damping c (the viscous variant's) gives the same map (the
    same object, so the page does not send its image again)."""
    return _cached_map(params.replace(ball_damping=0.0), grid)


@lru_cache(maxsize=32)
def _cached_map(key: FrictionParams, grid: int) -> EquilibriumSetMap:
    return equilibrium_set_map(key, grid=grid)


def cached_equilibria(params: FrictionParams) -> tuple[ViscousEquilibrium, ...]:
    """:func:`viscous_equilibria`, cached on the parameters they depend on: not on the
    Coulomb coefficients μ (no dry friction in the viscous variant), so that a new μ
    reuses them."""
    return _cached_equilibria(params.replace(mu=0.0))


@lru_cache(maxsize=128)
def _cached_equilibria(key: FrictionParams) -> tuple[ViscousEquilibrium, ...]:
    return tuple(viscous_equilibria(key))


#: Finished stick-slip runs by (parameters, seed, t_max) and start-up comparisons by
#: (parameters, runs).
STICK_SLIPS, STARTUPS = Finished(16), Finished(8)

#: Cap on the simulated time of the runs of a scatter of resting positions, s (each run
#: stops once its balls rest; the command line's cap is 120 s).
REST_T_MAX = 6.0

#: Finished scatters of resting positions by (parameters, runs).
RESTS = Finished(16)


def cached_rests(
    params: FrictionParams, runs: int, cancelled: Callable[[], bool] | None = None
) -> StickSlipResult:
    """Where ``runs`` stick-slip runs from random initial states (seed 0, paper 001, Sec. 5)
    come to rest within :data:`REST_T_MAX` s, kept once finished (``cancelled``: see
    :func:`~autobalancer.friction.simulation.simulate`)."""

    def work() -> StickSlipResult:
        q0, v0 = random_initial_conditions(params, runs, 0)
        return simulate(params, q0, v0, t_max=REST_T_MAX, cancelled=cancelled)

    return RESTS.compute((params, runs), work)


def cached_stick_slip(
    params: FrictionParams, seed: int, t_max: float, cancelled: Callable[[], bool] | None = None
) -> StickSlipResult:
    """One stick-slip run from the random initial state ``seed`` (paper 001, Sec. 5), its
    trajectory recorded, until its balls rest or ``t_max`` s; kept once finished;
    ``cancelled`` stops it (it raises :class:`~autobalancer.errors.Cancelled`)."""
    return STICK_SLIPS.compute(
        (params, seed, t_max),
        lambda: random_runs(
            params, 1, seed, t_max=t_max, record=0, record_every=10, cancelled=cancelled
        ),
    )


def cached_startup(
    params: FrictionParams, runs: int, cancelled: Callable[[], bool] | None = None
) -> StartupComparison:
    """:func:`compare_startup` with ``runs`` runs per strategy (seed 0), kept once
    finished; ``cancelled`` stops it (it raises :class:`~autobalancer.errors.Cancelled`)."""
    return STARTUPS.compute(
        (params, runs), lambda: compare_startup(params, runs=runs, cancelled=cancelled)
    )


#: Cap on the simulated time of each run of a basin map on the page, s (from its starts the
#: preset's runs rest within 3 s; the command line's cap is 120 s).
BASIN_T_MAX = 20.0

#: Finished basin maps by (parameters, grid).
BASINS = Finished(8)


def cached_basins(
    params: FrictionParams,
    grid: int,
    emit: Emit | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> BasinMap:
    """:func:`~autobalancer.friction.basins.basin_map` on ``grid`` points per angle, each run
    at most :data:`BASIN_T_MAX` s, in this thread (one worker), the fraction done emitted
    after each piece of runs (``emit(None, fraction)``); kept once finished; ``cancelled``
    stops it (it raises :class:`~autobalancer.errors.Cancelled`)."""

    def progress(fraction: float) -> None:
        if emit is not None:
            emit(None, fraction)

    return BASINS.compute(
        (params, grid),
        lambda: basin_map(params, grid, t_max=BASIN_T_MAX, progress=progress, cancelled=cancelled),
    )


# -- flexible shaft (paper 000) --------------------------------------------------------------

#: The (ω, D) stability map uses every SHAFT_MAP_STEP-th speed of the stability diagram
#: (:func:`shaft_grid`; the views of the default preset, :func:`autobalancer.presets.views`)
#: and the ball drags of :func:`autobalancer.presets.shaft_drags`.
SHAFT_MAP_STEP = views("flexible-shaft")["map_speed_step"]

#: Linearised balanced branches over their speeds (:func:`shaft_grid`) by parameters (with
#: the preset's ω and D: the branch starts at the preset's speed and does not depend on D,
#: :func:`branch_key`),
#: their (ω, D) maps by the same key, and stability diagrams by parameters with the
#: preset's ω.
BRANCHES, STABILITY_MAPS, SWEEPS = Finished(16), Finished(16), Finished(64)

#: Balanced states by parameters, each as a pair (the state or None, and where there is
#: none, all the equilibria found with the reason).
BALANCED = Finished(64)

#: Finished time responses by (parameters, t_end).
RESPONSES = Finished(16)

#: Wall-clock time between two updates of the streamed time responses, s.
EMIT_INTERVAL = 0.25


def branch_key(params: ShaftParams, base: ShaftParams) -> ShaftParams:
    """The key of the linearised branch of ``params``: with the preset's (``base``) ω and
    its first balancer's D for every balancer (the branch does not depend on D; ``params``
    may have another number of balancers than ``base``)."""
    return params.replace(omega=base.omega, ball_damping=base.ball_damping[0])


def shaft_grid(key: ShaftParams) -> NDArray:
    """The speeds of the stability diagram of the branch key ``key`` (:func:`branch_key`:
    the preset's ω), rad/s: :func:`~autobalancer.presets.shaft_speeds` of that ω."""
    return np.linspace(*shaft_speeds(key.omega))


def cached_branch(
    key: ShaftParams, cancelled: Callable[[], bool] | None = None
) -> LinearisedBranch:
    """:func:`linearised_branch` of ``key`` over :func:`shaft_grid`, kept (0.1 s to
    seconds); raises :class:`~autobalancer.errors.Cancelled` if ``cancelled()`` turns true
    (then nothing is kept)."""
    return BRANCHES.compute(
        key, lambda: linearised_branch(key, shaft_grid(key), cancelled=cancelled)
    )


def cached_stability_map(key: ShaftParams, branch: LinearisedBranch) -> StabilityMap:
    """The (ω, D) stability map of ``branch`` (of parameters ``key``), kept: every
    :data:`SHAFT_MAP_STEP`-th speed, the drags of
    :func:`~autobalancer.presets.shaft_drags` of ``key`` (N m s)."""
    return STABILITY_MAPS.compute(
        key,
        lambda: branch_stability_map(
            branch.thinned(SHAFT_MAP_STEP), np.linspace(*shaft_drags(key))
        ),
    )


def cached_sweep(
    params: ShaftParams, base: ShaftParams, branch: LinearisedBranch
) -> StabilitySweep:
    """The stability diagram's sweep of ``params`` on its (linearised) ``branch``, kept by
    ``params`` with the preset's (``base``) speed: it does not depend on ω."""
    key = params.replace(omega=base.omega)
    return SWEEPS.compute(key, lambda: branch.sweep(ShaftModel(params).ball_drag()))


CAMPBELLS = Finished(16)


def cached_campbell(key: ShaftParams) -> CampbellDiagram:
    """The Campbell diagram of the branch key ``key`` (:func:`branch_key`; the balls locked
    do not feel ω or D) at every :data:`SHAFT_MAP_STEP`-th speed of :func:`shaft_grid`
    (rad/s), its eight lowest modes, kept."""
    speeds = shaft_grid(key)[::SHAFT_MAP_STEP]
    return CAMPBELLS.compute(key, lambda: campbell(key, speeds, modes=8))


@lru_cache(maxsize=64)
def first_natural_frequency(params: ShaftParams) -> float:
    """ω₁ at rest, rad/s (independent of ω and D)."""
    return float(natural_frequencies(params)[0])


def balanced_state(
    params: ShaftParams, branch: LinearisedBranch, search: bool = True
) -> tuple[ShaftEquilibrium | None, EquilibriumSet | None] | None:
    """The balanced state at ``params.omega`` and, where there is none, every equilibrium
    :func:`find_equilibria` finds (with why none is balanced), kept: Newton's method from
    ``branch`` (the same branch the diagrams show; a few ms), else the search of
    :func:`balanced_equilibrium` and :func:`find_equilibria` (0.1 s to seconds) unless
    ``search`` is False (then None if Newton's method did not reach it)."""
    kept = BALANCED.get(params)
    if kept is not None:
        return kept
    found = balanced_equilibrium(params, branch.state_at(params.omega), search=search)
    if found is not None:
        return BALANCED.put(params, (found, None))
    if not search:
        return None
    try:
        others = find_equilibria(params)
    except ConvergenceError as exc:
        others = EquilibriumSet([], str(exc))
    return BALANCED.put(params, (None, others))


def cached_responses(
    params: ShaftParams, t_end: float, emit: Emit, cancelled: Callable[[], bool]
) -> Table | None:
    """The responses with and without balls up to ``t_end`` s
    (:func:`~autobalancer.shaft.response.stream_pair`),
    emitted in blocks at most every :data:`EMIT_INTERVAL` s, and kept once complete (None
    when cancelled); a kept one is returned at once."""
    cached = RESPONSES.get((params, t_end))
    if cached is not None:
        return cached
    blocks: list[Table] = []
    pending: list[Table] = []
    sent = time.monotonic()
    for block in stream_pair(params, t_end, cancelled=cancelled):
        blocks.append(block)
        pending.append(block)
        if time.monotonic() - sent >= EMIT_INTERVAL:
            emit(concat_tables(pending), float(block["t"][-1]) / t_end)
            pending, sent = [], time.monotonic()
    if cancelled() or not blocks:
        return None
    if pending:
        emit(concat_tables(pending), 1.0)
    return RESPONSES.put((params, t_end), concat_tables(blocks))
