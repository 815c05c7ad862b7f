"""Stick-slip runs to rest against the former fixed 10 s horizon, in the same run.

    python benchmarks/friction_to_rest.py [--runs 1000] [--t-max 120] [--profile]

Target (issue 16): 1000 runs of the preset (Ω = 216.4 rad/s, μ = 2.75e-3) from the random
starts of paper 001, Sec. 5 (seed 1), each until its balls rest, at most 120 s, under 30 s
on 2 cores. The baseline is the same runs cut at 10 s (what ``friction-sim`` did before
issue 16): it is also the first 10 s of the runs to rest, so the difference of the two
times is what the runs that outlast 10 s cost. Where that time goes: the batch pays a fixed
cost per step whatever the number of runs in it (numbers below), and a worker steps until
its last run rests or reaches the cap; ``--profile`` shows the functions of a step.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

import numpy as np

from autobalancer.friction.model import BalancerModel
from autobalancer.friction.simulation import _FrictionSystem, random_initial_conditions, simulate
from autobalancer.numerics.moreau_jean import moreau_jean_step
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile

#: Wall-clock target for the runs to rest, s (issue 16).
TARGET = 30.0
#: The former fixed horizon, s, and the time step, s.
HORIZON = 10.0
DT = 5e-4


def timed(params, q0, v0, t_max: float, workers: int):
    """The runs from ``(q0, v0)`` to rest, at most ``t_max`` s, and their wall time in s."""
    start = time.perf_counter()
    result = simulate(params, q0, v0, t_max=t_max, dt=DT, workers=workers)
    return result, time.perf_counter() - start


def step_cost(params, q0, v0, count: int = 2000) -> float:
    """Wall time of one batch step of the runs ``(q0, v0)``, s (mean of ``count`` steps)."""
    system = _FrictionSystem(BalancerModel(params), SpeedProfile.constant(params.omega), False)
    q, v, a = q0.copy(), v0.copy(), np.zeros_like(q0)
    start = time.perf_counter()
    for k in range(count):
        s = moreau_jean_step(system, q, v, a, k * DT, DT)
        q, v, a = s.q, s.v, s.a
    return (time.perf_counter() - start) / count


def summary(result) -> str:
    d = result.to_dict()
    times = (
        "none settled"
        if d["settle_time_median"] is None
        else f"settle time median {d['settle_time_median']:.2f} s, 90 % "
        f"{d['settle_time_p90']:.2f} s, max {d['settle_time_max']:.2f} s"
    )
    return (
        f"settled {d['fraction_settled']:.1%} ({times}); at the cap rolling "
        f"{d['fraction_rolling']:.1%}, slow {d['fraction_slow']:.1%}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs (1000)")
    parser.add_argument("--t-max", type=float, default=120.0, help="cap per run, s (120)")
    parser.add_argument("--profile", action="store_true", help="profile the steps of 10 runs")
    args = parser.parse_args()
    params = load("cd-drive").params
    workers = min(2, os.cpu_count() or 1)
    q0, v0 = random_initial_conditions(params, args.runs, seed=1)
    print(f"machine: {os.cpu_count()} cores, {workers} workers; {args.runs} runs, dt = {DT:g} s")

    half = args.runs // workers
    one, many = step_cost(params, q0[:1], v0[:1]), step_cost(params, q0[:half], v0[:half])
    print(
        f"one batch step: {one * 1e6:.0f} µs with 1 run, {many * 1e6:.0f} µs with {half} runs "
        f"({(many - one) / (half - 1) * 1e6:.2f} µs per further run)"
    )

    cut, base = timed(params, q0, v0, HORIZON, workers)
    print(f"fixed {HORIZON:g} s horizon (the baseline): {base:.1f} s; {summary(cut)}", flush=True)
    rest, wall = timed(params, q0, v0, args.t_max, workers)
    moving = int(np.sum(~cut.settled))
    floor = one * round(args.t_max / DT)
    print(
        f"to rest, at most {args.t_max:g} s: {wall:.1f} s, {wall / base:.2f} x the baseline "
        f"(target < {TARGET:g} s: {'met' if wall < TARGET else 'MISSED'}); {summary(rest)}\n"
        f"the {moving} runs still moving at {HORIZON:g} s cost {wall - base:.1f} s; a worker "
        f"whose last run reaches the cap steps {round(args.t_max / DT)} times, at least "
        f"{floor:.1f} s at the one-run step cost",
        flush=True,
    )

    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(step_cost, params, q0[:10], v0[:10])
        pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
