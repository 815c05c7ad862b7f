"""Start-up strategies (paper 001, Sec. 7): a direct run-up against a staged one.

Paper 001 proposes to run up to a speed just above resonance, where the equilibrium set
is small and lies around the balancing positions, let the balls settle there, and then
run up slowly to the operating speed so that dry friction holds the balls where they
settled. :func:`compare_startup` simulates both strategies from the same random ball
positions (table and balls at rest, rotor at rest) and reports where the balls end up.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from autobalancer.errors import ParameterError
from autobalancer.friction.equilibrium_set import damped_eigenfrequency
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import (
    MAX_RUNS,
    MAX_SEED,
    StickSlipResult,
    default_times,
    simulate,
)
from autobalancer.parameters import check_integer, check_number
from autobalancer.profiles import SpeedProfile
from autobalancer.results import Result, Table

__all__ = ["StartupComparison", "compare_startup"]


@dataclass(frozen=True)
class StartupComparison(Result):
    """Outcome of both strategies; ``direct`` and ``staged`` hold every run.

    The summary's amplitude statistics cover the settled runs only: a run whose balls still
    roll has no resting whirl.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "direct": (
            "the direct start-up: fraction_settled, median_amplitude and max_amplitude of "
            "the settled runs (m, or null), fraction_settled_worse_than_without (or null)"
        ),
        "staged": "the staged start-up, the same statistics",
        "amplitude_without_abb": "whirl amplitude at the final speed with the balls removed, m",
        "omega_final": "final drive speed, rad/s",
        "omega_settle": "speed at which the staged start-up dwells, rad/s",
    }

    direct_profile: SpeedProfile
    staged_profile: SpeedProfile
    direct: StickSlipResult
    staged: StickSlipResult

    def _dict(self) -> dict:
        out = {}
        for name, result in (("direct", self.direct), ("staged", self.staged)):
            a = result.amplitude[result.settled]  # a ball still rolling has no resting whirl
            worse = a > result.amplitude_without_abb
            out[name] = {
                "fraction_settled": np.mean(result.settled),
                "median_amplitude": np.median(a) if a.size else None,
                "max_amplitude": np.max(a) if a.size else None,
                "fraction_settled_worse_than_without": np.mean(worse) if a.size else None,
            }
        out["amplitude_without_abb"] = self.direct.amplitude_without_abb
        out["omega_final"] = self.direct_profile.speeds[-1]
        out["omega_settle"] = self.staged_profile.speeds[1]
        return out

    def columns(self) -> Table:
        """One row per run of both strategies: strategy, run (1..), the final ball angles
        beta1.. (rad), amplitude (m), settled (0/1)."""
        results = (("direct", self.direct), ("staged", self.staged))
        balls = self.direct.beta.shape[1]
        table: Table = {
            "strategy": [name for name, r in results for _ in range(r.settled.size)],
            "run": np.concatenate([np.arange(1, r.settled.size + 1) for _, r in results]),
        }
        for i in range(balls):
            table[f"beta{i + 1}"] = np.concatenate([r.beta[:, i] for _, r in results])
        table["amplitude"] = np.concatenate([r.amplitude for _, r in results])
        table["settled"] = np.concatenate([r.settled for _, r in results]).astype(int)
        return table


def compare_startup(
    params: FrictionParams,
    *,
    runs: int = 16,
    seed: int = 0,
    omega_final: float | None = None,
    omega_settle: float | None = None,
    spin_up: float = 1.0,
    dwell: float = 4.0,
    final_ramp: float = 5.0,
    settle_after: float = 3.0,
    dt: float | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> StartupComparison:
    """Simulate a direct and a staged start-up from the same random ball angles.

    Direct: 0 to ``omega_final`` (default ``params.omega``) in ``spin_up`` s. Staged: 0 to
    ``omega_settle`` (default 1.1 ω_d) in ``spin_up`` s, held ``dwell`` s, then to
    ``omega_final`` in ``final_ramp`` s. Both then run at the final speed until their balls
    rest (the stopping rule of :mod:`~autobalancer.friction.simulation`), at most
    ``settle_after`` s: a cap far shorter than the 120 s of
    :func:`~autobalancer.friction.simulation.simulate`, so that a comparison takes seconds;
    runs still moving then are reported as not settled. ``dt`` (s): the time step of both,
    by default half of :func:`~autobalancer.friction.simulation.default_times`' at the
    faster of the two profiles (2.5e-4 s at the preset). ``workers``, ``scheduler`` and
    ``cancelled`` are passed to :func:`~autobalancer.friction.simulation.simulate`.
    """
    runs = check_integer("runs", runs, 1, MAX_RUNS)
    seed = check_integer("seed", seed, 0, MAX_SEED)
    for name, value in (("omega_final", omega_final), ("omega_settle", omega_settle)):
        if value is not None:
            check_number(name, value, "rad/s", gt=0)
    for name, value in (("spin_up", spin_up), ("final_ramp", final_ramp)):
        check_number(name, value, "s", gt=0)
    if dt is not None:
        check_number("dt", dt, "s", gt=0)
    for name, value in (("dwell", dwell), ("settle_after", settle_after)):
        check_number(name, value, "s", ge=0)
    w_final = params.omega if omega_final is None else float(omega_final)
    w_settle = 1.1 * damped_eigenfrequency(params) if omega_settle is None else float(omega_settle)
    if not w_final > 0 or not w_settle > 0:
        raise ParameterError("start-up speeds must be > 0 rad/s")
    direct = SpeedProfile.ramp(0.0, w_final, spin_up)
    staged = SpeedProfile.staged(
        w_settle, w_final, spin_up=spin_up, dwell=dwell, final_ramp=final_ramp
    )
    if dt is None:
        dt = 0.5 * min(default_times(params, p)["dt"] for p in (direct, staged))
    rng = np.random.default_rng(seed)
    q0 = np.zeros((runs, 2 + params.balls))
    q0[:, 2:] = rng.uniform(0.0, 2 * np.pi, (runs, params.balls))
    v0 = np.zeros_like(q0)
    results = [
        simulate(
            params,
            q0,
            v0,
            t_max=profile.end + settle_after,
            dt=dt,
            profile=profile,
            workers=workers,
            scheduler=scheduler,
            cancelled=cancelled,
        )
        for profile in (direct, staged)
    ]
    return StartupComparison(direct, staged, *results)
