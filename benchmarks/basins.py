"""The 128 x 128 basin map of the preset against its target and against the naive cost.

    python benchmarks/basins.py [--grid 128] [--random-runs 300] [--full]

Target (issue 16): a 128 x 128 basin map (``autobalancer.friction.basins.basin_map``) of
the preset ``cd-drive`` (Ω = 216.4 rad/s, μ = 2.75e-3), each run until its balls rest (at
most 120 s, dt = 5e-4 s), under 60 s on 2 cores (workers = 2). The naive cost is the
number of points times the per-run wall time of ``random_runs`` (the random starts of
paper 001, Sec. 5, to rest), measured here in the same run on the same workers. The
script also shows where the time of a basin run goes: its balls stick after a few tenths
of a second, and the run goes on until the table's free whirl has decayed onto the whirl
of the resting balls (the stopping rule, docs/friction-model.md, Sec. 4).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from autobalancer.friction import compiled
from autobalancer.friction.basins import basin_map, basin_starts
from autobalancer.friction.simulation import random_runs
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile

#: Wall-clock target of the 128 x 128 map on 2 cores, s (issue 16).
TARGET = 60.0
#: Time step, s (basin_map's and random_runs' default).
DT = 5e-4


def run_lengths(params, grid: int = 16) -> tuple[float, float, float]:
    """Mean settle time (s), mean simulated time until the run stopped (s) and wall time
    per step (s) of the basin runs from a ``grid`` x ``grid`` map, in one process."""
    q0, v0 = basin_starts(params, grid)
    runs = q0.shape[0]
    profile = SpeedProfile.constant(params.omega)
    data = compiled.pack(
        params, profile, False, t_max=120.0, dt=DT, hold=0.2, rtol=0.02, marks=(), record_every=10
    )
    state = (
        q0.copy(),
        v0.copy(),
        np.zeros_like(q0),
        np.full(runs, np.nan),
        np.zeros(runs, dtype=np.int64),
        np.zeros(runs, dtype=np.int8),
        np.full(runs, np.nan),
        np.full((runs, 2, 2), np.nan),
        -1,
        np.empty((0, 10)),
        np.zeros(1, dtype=np.int64),
    )
    start = time.perf_counter()
    compiled.advance(data, *state, data.steps)
    wall = time.perf_counter() - start
    steps = state[4]
    return float(np.nanmean(state[6])), float(steps.mean() * DT), wall / float(steps.sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=128, help="points per angle (128)")
    parser.add_argument(
        "--random-runs", type=int, default=300, help="random runs for the naive cost (300)"
    )
    parser.add_argument("--full", action="store_true", help="also time the map without mirror")
    args = parser.parse_args()
    params = load("cd-drive").params
    workers = min(2, os.cpu_count() or 1)
    points = args.grid**2
    print(f"machine: {os.cpu_count()} cores, {workers} workers; grid {args.grid}, dt = {DT:g} s")
    basin_map(params, 2, t_max=0.01)  # load (or compile) the kernel

    settle, length, per_step = run_lengths(params)
    print(
        f"a basin run (16² starts): balls stuck after {settle:.2f} s (mean), run stopped "
        f"after {length:.2f} s of simulated time (mean), {per_step * 1e6:.2f} µs per step: "
        f"{length / DT * per_step * 1e3:.2f} ms per run on one core",
        flush=True,
    )

    start = time.perf_counter()
    runs = random_runs(params, args.random_runs, seed=1, workers=workers)
    per_run = (time.perf_counter() - start) / args.random_runs
    naive = points * per_run
    times = runs.settle_time[runs.settled]
    print(
        f"random_runs, {args.random_runs} runs to rest: {per_run * 1e3:.1f} ms per run "
        f"(settle time median {np.median(times):.2f} s, 90 % {np.percentile(times, 90):.1f} s);"
        f" naive cost of {points} points: {naive:.0f} s",
        flush=True,
    )

    start = time.perf_counter()
    result = basin_map(params, args.grid, workers=workers)
    wall = time.perf_counter() - start
    data = result.to_dict()
    verdict = "met" if wall < TARGET else "MISSED"
    print(
        f"basin map {args.grid}x{args.grid} ({result.runs} runs, mirrored): {wall:.1f} s; "
        f"target {TARGET:g} s: {verdict}, {TARGET / wall:.1f}x under it; "
        f"{naive / wall:.0f}x faster than naive"
    )
    print(
        f"  settled {data['fraction_settled']:.1%}, better {data['fraction_better']:.1%}, "
        f"worse {data['fraction_worse']:.1%}, moving {data['fraction_moving']:.1%}; settle time "
        f"median {data['settle_time_median']:.3g} s, 90 % {data['settle_time_p90']:.3g} s, "
        f"max {data['settle_time_max']:.3g} s"
    )
    if args.full:
        start = time.perf_counter()
        full = basin_map(params, args.grid, workers=workers, mirror=False)
        wall_full = time.perf_counter() - start
        same = np.array_equal(full.rest_class, result.rest_class)
        gap = np.abs(np.angle(np.exp(1j * (full.beta - result.beta)))).max()
        print(
            f"without the mirror ({full.runs} runs): {wall_full:.1f} s; classes "
            f"{'identical' if same else 'DIFFER'}, resting angles within {gap:.2g} rad"
        )
    assert math.isfinite(wall)


if __name__ == "__main__":
    main()
