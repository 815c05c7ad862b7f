r"""Where friction leaves the balls of a placement: the expected resting target function.

With Coulomb friction (coefficient μ) the balls of a balancer need not reach the balanced
state: they stop wherever friction can hold them (:mod:`.friction_set`), and where they
stop depends on how they start. For a placement :math:`(z_{b1}, z_{b2})` (m) and every
unbalance case k of an :class:`~autobalancer.shaft.placement.UnbalanceRange`,
:func:`resting_targets` runs R stick-slip responses from random starts to rest
(:func:`~autobalancer.shaft.stick_slip.stick_slip_runs`, the same seed for every case:
common random numbers, so that the cases differ by the unbalance and not by the starts)
and reports, over the runs that came to rest, the mean resting target function

.. math:: \bar J_k = \frac1{R_k}\sum_{r\ \mathrm{at\ rest}} J_{k,r}\quad[\mathrm{mm}^2],
    \qquad s_k = \frac{\mathrm{sd}(J_{k,r})}{\sqrt{R_k}},

its standard error :math:`s_k`, the fraction of the runs at rest and the fraction worse
than without balls (each with its binomial standard error), and over the cases the
**expected resting target function** :math:`\bar J = \frac1K\sum_k \bar J_k` (standard
error :math:`\sqrt{\sum_k s_k^2}/K`) and the worst :math:`\max_k \bar J_k`. Beside each
case the balanced state's target function (:func:`~autobalancer.shaft.placement.
evaluate_placement`, NaN without one) shows what friction costs.

The design itself (:func:`~autobalancer.shaft.placement.design_placement`) ranks the
placements by the balanced state; this is the check of a chosen placement (the command
line runs it at the design's best placement with ``--mu``). A run costs about 0.5 s (the
preset, 11-19 s simulated to rest), so 20 cases of 8 runs take about a minute on two
workers: a Monte Carlo at every point of a 40 x 40 grid would take a day.

**Balls at the set's boundary.** With the fluid drag D beside the friction a ball driven
towards the boundary of the equilibrium set slows as the torque driving it, less the
friction bound, vanishes there: it creeps towards the boundary and never sticks in finite
time; it counts as held once it creeps at most 1e-6 ω
(:data:`~autobalancer.shaft.friction_stepping.CREEP_RATE`). Runs that still do not rest
by their cap are reported by their states per case and left out of the means (NaN where no
run rests).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.parameters import check_integer
from autobalancer.results import Result, Table
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.placement import (
    PlacementDesign,
    UnbalanceRange,
    _case_params,
    _check,
    _speed_set,
    evaluate_placement,
)

__all__ = [
    "MAX_CANDIDATES",
    "MAX_RUNS",
    "FrictionRanking",
    "RestingTargets",
    "best_placements",
    "rank_with_friction",
    "resting_targets",
]

#: Most runs per case (and of all cases together).
MAX_RUNS, MAX_TOTAL = 10_000, 100_000


@dataclass(frozen=True)
class RestingTargets(Result):
    """The resting target functions of the placement ``z`` (m) with friction ``mu``, per
    case of ``cases`` (K, 3: z m, mass kg, angle rad): ``mean_target`` and its standard
    error ``mean_error`` (mm², NaN where no run came to rest), ``fraction_settled``,
    ``fraction_worse`` (runs at rest above the target function without balls),
    ``target_without`` and ``balanced_target`` (mm², the balanced state's; NaN: none)."""

    z: tuple[float, float]
    mu: tuple[float, ...]
    runs: int
    seed: int
    cases: NDArray
    mean_target: NDArray
    mean_error: NDArray
    fraction_settled: NDArray
    fraction_worse: NDArray
    target_without: NDArray
    balanced_target: NDArray
    states: tuple[dict[str, int], ...]

    FIELDS: ClassVar[dict[str, str]] = {
        "z": "the placement (z_b1, z_b2), m",
        "mu": "friction coefficient of the balls of each balancer",
        "runs": "stick-slip runs from random starts per case",
        "seed": "seed of the random starts (the same for every case)",
        "expected_resting_target": (
            "mean over the cases of the mean resting target function rs1² + rb1² + rim1², "
            "mm² (null: some case had no run at rest)"
        ),
        "expected_resting_target_error": "its standard error, mm²",
        "worst_resting_target": "the largest mean resting target function of a case, mm²",
        "fraction_settled": "fraction of all runs whose balls came to rest",
        "fraction_worse_than_without": (
            "fraction of all runs at rest with a target function above the one without balls"
        ),
        "cases": "per case: z, mass, angle, mean and error of the resting target function, "
        "fractions settled and worse, target without balls and of the balanced state (mm²), "
        "and how many runs ended in each state (rest, rolling, slipping, settling, failed)",
    }
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {"expected_resting_target", "expected_resting_target_error", "worst_resting_target"}
    )

    @property
    def expected_resting_target(self) -> float:
        """The mean over the cases of their mean resting target function, mm²."""
        return float(np.mean(self.mean_target))

    def _dict(self) -> dict:
        known = bool(np.all(np.isfinite(self.mean_target)))
        error = math.sqrt(float(np.sum(self.mean_error**2))) / self.cases.shape[0]
        return {
            "z": list(self.z),
            "mu": list(self.mu),
            "runs": self.runs,
            "seed": self.seed,
            "expected_resting_target": self.expected_resting_target if known else None,
            "expected_resting_target_error": error if known else None,
            "worst_resting_target": float(np.max(self.mean_target)) if known else None,
            "fraction_settled": float(np.mean(self.fraction_settled)),
            "fraction_worse_than_without": float(np.mean(self.fraction_worse)),
            "cases": [
                {
                    "z": float(c[0]),
                    "mass": float(c[1]),
                    "angle": float(c[2]),
                    "mean_target": _number(m),
                    "mean_error": _number(e),
                    "fraction_settled": float(s),
                    "fraction_worse": float(w),
                    "target_without": float(t),
                    "balanced_target": _number(b),
                    "states": dict(n),
                }
                for c, m, e, s, w, t, b, n in zip(
                    self.cases,
                    self.mean_target,
                    self.mean_error,
                    self.fraction_settled,
                    self.fraction_worse,
                    self.target_without,
                    self.balanced_target,
                    self.states,
                    strict=True,
                )
            ],
        }

    def columns(self) -> Table:
        """One row per case: z (m), mass (kg), angle (rad), the mean resting target
        function and its error, the target functions without balls and of the balanced
        state (mm²), the fractions settled and worse."""
        return {
            "z": self.cases[:, 0],
            "mass": self.cases[:, 1],
            "angle": self.cases[:, 2],
            "mean_target": self.mean_target,
            "mean_error": self.mean_error,
            "target_without": self.target_without,
            "balanced_target": self.balanced_target,
            "fraction_settled": self.fraction_settled,
            "fraction_worse": self.fraction_worse,
        }


def _number(x: float) -> float | None:
    """A finite number, or None (a case without any run at rest, or without a balanced
    state: inside the case rows, which say so by their fractions)."""
    return float(x) if math.isfinite(x) else None


def resting_targets(
    params: ShaftParams,
    z: Sequence[float],
    unbalances: UnbalanceRange,
    mu: float | Sequence[float],
    *,
    runs: int = 8,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
) -> RestingTargets:
    """The resting target functions of the two balancers of ``params`` at ``z`` (m) with
    friction ``mu`` over the cases of ``unbalances`` (module docstring): ``runs`` stick-
    slip runs per case from the random starts of ``seed``, on ``workers`` local processes
    or the Dask cluster of ``scheduler``."""
    from autobalancer.shaft.stick_slip import stick_slip_runs

    _check(params)
    runs = check_integer("runs", runs, 1, MAX_RUNS)
    if not isinstance(unbalances, UnbalanceRange):
        raise ParameterError("unbalances must be an UnbalanceRange")
    try:
        z1, z2 = (float(v) for v in z)
    except (TypeError, ValueError):
        raise ParameterError(f"z must be two positions (z_b1, z_b2) in m (got {z!r})") from None
    cases = unbalances.sample(params)
    if runs * cases.shape[0] > MAX_TOTAL:
        raise ParameterError(
            f"{runs} runs x {cases.shape[0]} cases = {runs * cases.shape[0]} stick-slip runs: "
            f"at most {MAX_TOTAL} (fewer runs or cases)"
        )
    rows = []
    for case in cases:
        rotor = _case_params(params, z1, z2, case)
        found = stick_slip_runs(rotor, mu, runs, seed, workers=workers, scheduler=scheduler)
        rest = found.target[found.settled]
        mean = float(np.mean(rest)) if rest.size else math.nan
        error = float(np.std(rest, ddof=1) / math.sqrt(rest.size)) if rest.size > 1 else math.nan
        if rest.size == 1:
            error = 0.0
        balanced = evaluate_placement(rotor, _speed_set(rotor, None))[0]
        rows.append(
            (
                mean,
                error,
                found.fraction_settled,
                found.fraction_worse_than_without,
                found.target_without,
                balanced,
                found.mu,
                found.to_dict()["states"],
            )
        )
    mean, error, settled, worse, without, balanced, mus, states = zip(*rows, strict=True)
    return RestingTargets(
        z=(z1, z2),
        mu=mus[0],
        runs=runs,
        seed=int(seed),
        cases=cases,
        mean_target=np.array(mean),
        mean_error=np.array(error),
        fraction_settled=np.array(settled),
        fraction_worse=np.array(worse),
        target_without=np.array(without),
        balanced_target=np.array(balanced),
        states=states,
    )


#: Most placements that :func:`rank_with_friction` runs stick-slip responses for.
MAX_CANDIDATES = 20


@dataclass(frozen=True)
class FrictionRanking(Result):
    """The best placements of a design (:func:`rank_with_friction`), ranked again by their
    expected resting target function with friction: ``candidates`` (K, 2) the placements
    (z_b1, z_b2, m) in the design's order, ``design_target`` the design's objective at
    each (mm², ``objective``: worst or expected over the cases of the balanced state),
    ``resting`` the :class:`RestingTargets` of each, ``best`` the index of the least
    expected resting target function (None if no candidate has one for every case)."""

    objective: str
    candidates: NDArray
    design_target: NDArray
    resting: tuple[RestingTargets, ...]
    best: int | None

    FIELDS: ClassVar[dict[str, str]] = {
        "objective": "the design's objective: 'worst' or 'expected' balanced target function",
        "candidates": (
            "per placement, best by the design first: z (z_b1, z_b2, m), design_target (the "
            "design's objective, mm²), expected_resting_target and its error, "
            "worst_resting_target (mm²), fraction_settled, fraction_worse_than_without"
        ),
        "best_z": "the placement of least expected resting target function, m",
        "best_expected_resting_target": "its expected resting target function, mm²",
        "best_expected_resting_target_error": "its standard error, mm²",
        "same_as_design": "whether friction leaves the design's best placement the best",
        "significant": (
            "whether the best differs from the design's best by more than twice their "
            "combined standard error (false where they are the same placement)"
        ),
        "with_friction": "the resting target functions of the best placement, per case",
    }
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {
            "best_z",
            "best_expected_resting_target",
            "best_expected_resting_target_error",
            "with_friction",
        }
    )

    def _dict(self) -> dict:
        rows = []
        for z, design, resting in zip(
            self.candidates, self.design_target, self.resting, strict=True
        ):
            out = resting._dict()
            rows.append(
                {
                    "z": [float(v) for v in z],
                    "design_target": float(design),
                    **{k: out[k] for k in _RANKED},
                }
            )
        best = None if self.best is None else rows[self.best]
        first = rows[0]
        significant = False
        if best is not None and self.best != 0 and first["expected_resting_target"] is not None:
            gap = first["expected_resting_target"] - best["expected_resting_target"]
            spread = math.hypot(
                first["expected_resting_target_error"], best["expected_resting_target_error"]
            )
            significant = bool(gap > 2 * spread)
        return {
            "objective": self.objective,
            "candidates": rows,
            "best_z": None if best is None else best["z"],
            "best_expected_resting_target": (
                None if best is None else best["expected_resting_target"]
            ),
            "best_expected_resting_target_error": (
                None if best is None else best["expected_resting_target_error"]
            ),
            "same_as_design": self.best == 0,
            "significant": significant,
            "with_friction": None if self.best is None else self.resting[self.best]._dict(),
        }

    def columns(self) -> Table:
        """One row per candidate: z_b1, z_b2 (m), the design's objective and the expected
        and worst resting target functions with the error (mm²), the fractions settled and
        worse."""
        rows = self._dict()["candidates"]

        def column(key: str) -> NDArray:
            return np.array([math.nan if r[key] is None else r[key] for r in rows], dtype=float)

        return {
            "z_b1": self.candidates[:, 0],
            "z_b2": self.candidates[:, 1],
            "design_target": self.design_target,
            **{key: column(key) for key in _RANKED},
        }


#: The columns of a candidate in :class:`FrictionRanking` (of :meth:`RestingTargets._dict`).
_RANKED = (
    "expected_resting_target",
    "expected_resting_target_error",
    "worst_resting_target",
    "fraction_settled",
    "fraction_worse_than_without",
)


def best_placements(design: PlacementDesign, count: int) -> tuple[NDArray, NDArray]:
    """The ``count`` feasible placements of least objective of ``design`` (fewer if fewer
    are feasible): its best placement first, then by the objective, ties by the other
    statistic (as the design breaks them); (K, 2) positions (z_b1, z_b2, m; z_b1 <= z_b2
    where the design is symmetric, its map mirrored) and their objective (K, mm²)."""
    values = design.objective_map.copy()
    other = design.expected if design.objective == "worst" else design.worst
    values[design.status != 0] = np.nan
    if design.symmetric:
        values[np.tril_indices_from(values, -1)] = np.nan
    i, j = np.nonzero(np.isfinite(values))
    best = (design.z_grid[i] == design.best_z[0]) & (design.z_grid[j] == design.best_z[1])
    order = np.lexsort((j, i, other[i, j], values[i, j], ~best))[:count]
    i, j = i[order], j[order]
    return np.column_stack([design.z_grid[i], design.z_grid[j]]), values[i, j]


def rank_with_friction(
    params: ShaftParams,
    design: PlacementDesign,
    unbalances: UnbalanceRange,
    mu: float | Sequence[float],
    *,
    candidates: int = 3,
    runs: int = 8,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
) -> FrictionRanking:
    """The ``candidates`` best placements of ``design`` (by its objective, over the cases
    of ``unbalances``; :func:`best_placements`), each with its resting target functions
    with friction ``mu`` (:func:`resting_targets`: ``runs`` stick-slip runs per case from
    the random starts of ``seed``, the same starts at every placement), and the one of
    least expected resting target function. A Monte Carlo at every grid point would cost
    hours; the balanced state's objective is the screen, friction the final say among the
    placements it ranks best."""
    if not isinstance(design, PlacementDesign):
        raise ParameterError("design must be a PlacementDesign (design_placement's result)")
    count = check_integer("candidates", candidates, 1, MAX_CANDIDATES)
    cases = unbalances.sample(params).shape[0] if isinstance(unbalances, UnbalanceRange) else 1
    total = count * check_integer("runs", runs, 1, MAX_RUNS) * cases
    if total > MAX_TOTAL:
        raise ParameterError(
            f"{count} placements x {runs} runs x {cases} cases = {total} stick-slip runs: "
            f"at most {MAX_TOTAL} (fewer placements, runs or cases)"
        )
    z, values = best_placements(design, count)
    if z.shape[0] == 0:
        raise ParameterError("the design has no feasible placement to rank with friction")
    where = {"workers": workers, "scheduler": scheduler}
    resting = tuple(
        resting_targets(params, pair, unbalances, mu, runs=runs, seed=seed, **where) for pair in z
    )
    expected = np.array([r.expected_resting_target for r in resting])
    best = int(np.nanargmin(expected)) if np.isfinite(expected).any() else None
    return FrictionRanking(design.objective, z, values, resting, best)
