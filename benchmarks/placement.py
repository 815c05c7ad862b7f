"""Speed target of the balancer placement design, against brute force in the same run.

    python benchmarks/placement.py [--quick] [--workers N]

Target (issue 18): two balancers over a 40 x 40 position grid with an unbalance range of
20 cases under 30 s. The design (autobalancer.shaft.placement) computes one triangle of the
grid (identical balancers) and stops a placement at its first infeasible case; the
baselines compute every (placement, case) of the full square grid: with the same
evaluation (the linear balancing start, Newton's method and the eigenvalues at every
speed) and with the full nonlinear search (balanced_equilibrium and linearised_branch
with their continuations), both extrapolated from a random sample of points measured in
this run. Ratios, not absolute times, are what carry over to another (loaded) machine.
"""

from __future__ import annotations

import os

# single-threaded BLAS, here and in the worker processes (which inherit it): the pieces
# are small matrices, where OpenBLAS's threads only contend on a loaded machine
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time

import numpy as np

from autobalancer.presets import load
from autobalancer.shaft.placement import (
    UnbalanceRange,
    _case_params,
    _speed_set,
    design_placement,
    evaluate_placement,
    reference_placement,
)

TARGET = 30.0  # s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 12 x 12 grid, 8 cases")
    parser.add_argument(
        "--workers", type=int, default=2, help="local processes, besides 1 (default 2)"
    )
    parser.add_argument("--sample", type=int, default=40, help="baseline points measured")
    args = parser.parse_args()
    params = load("flexible-shaft").params
    n, cases = (12, 8) if args.quick else (40, 20)
    grid = np.linspace(0.0, 2.0, n + 2)[1:-1]  # the default: inside the supports
    unknown = UnbalanceRange(z=(0.5, 1.5), mass=(0.2, 0.5), cases=cases, seed=0)
    speeds = ()  # the target's case: stable at the operating speed (300 rad/s)
    design_placement(params, z_grid=grid[:2], unbalances=unknown)  # warm-up

    def run(workers: int, speeds: tuple[float, ...]) -> tuple[float, object]:
        start = time.perf_counter()
        design = design_placement(
            params, z_grid=grid, unbalances=unknown, speeds=speeds, workers=workers
        )
        wall = time.perf_counter() - start
        print(
            f"placement {n} x {n}, {cases} cases, stable at {design.speeds.tolist()} rad/s, "
            f"workers {workers}: {wall:.2f} s; {design.evaluations} (placement, case) points "
            f"computed of {n * n * cases} ({wall / design.evaluations * 1e3:.1f} ms each); "
            f"{int((design.status == 0).sum())} of {n * n} placements feasible; best "
            f"{design.best_z.round(4).tolist()} m, worst {design.best_worst:.4g} mm², "
            f"expected {design.best_expected:.4g} mm² (without balls "
            f"{design.without_balls_worst:.4g} / {design.without_balls_expected:.4g} mm²), "
            f"verified {design.verified}; linear model within {design.linear_difference:.2%}",
            flush=True,
        )
        return wall, design

    walls = {}
    for workers in sorted({1, args.workers}):
        walls[workers], design = run(workers, speeds)
    wall = min(walls.values())
    rng = np.random.default_rng(1)
    sampled = [
        (grid[rng.integers(n)], grid[rng.integers(n)], design.cases[rng.integers(cases)])
        for _ in range(args.sample)
    ]
    w = _speed_set(params, speeds)
    start = time.perf_counter()
    for a, b, case in sampled:
        evaluate_placement(_case_params(params, a, b, case), w)
    same = (time.perf_counter() - start) / len(sampled) * n * n * cases
    half = max(1, len(sampled) // 2)
    start = time.perf_counter()
    for a, b, case in sampled[:half]:
        reference_placement(_case_params(params, a, b, case), w)
    full = (time.perf_counter() - start) / half * n * n * cases
    print(
        f"baselines (every point of the square grid, extrapolated from {len(sampled)} and "
        f"{half} points): same evaluation {same:.1f} s (design {same / wall:.1f}x faster); "
        f"full nonlinear search {full:.1f} s ({full / wall:.1f}x); best design / target "
        f"{wall / TARGET:.2f} (< 30 s: {'met' if wall < TARGET else 'MISSED'})",
        flush=True,
    )
    # and with the stability required over a speed range (290 to 310 rad/s)
    run(max(walls), (290.0, 310.0))


if __name__ == "__main__":
    main()
