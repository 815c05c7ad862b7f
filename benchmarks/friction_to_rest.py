"""Stick-slip runs to rest, the compiled integrator against the numpy reference, in the same run.

    python benchmarks/friction_to_rest.py [--runs 1000] [--t-max 120]

Target (issue 16): 1000 runs of the preset (Ω = 216.4 rad/s, μ = 2.75e-3) from the random
starts of paper 001, Sec. 5 (seed 1), each until its balls rest, at most 120 s, under 30 s
on 2 cores. ``simulate`` steps each run by itself in compiled code
(``autobalancer.friction.compiled``), so that a run costs what its own settle time needs.
The baseline is the numpy batch integrator (``simulation._integrate_reference``, what
``simulate`` ran before) on the same runs and workers, split as it was: it pays a fixed
cost per step whatever the number of runs in the batch, and a worker steps until its last
run rests. Both must give the same runs; the script counts those that differ.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from autobalancer.friction.model import BalancerModel
from autobalancer.friction.simulation import (
    _FrictionSystem,
    _integrate,
    _integrate_reference,
    random_initial_conditions,
    simulate,
)
from autobalancer.numerics.moreau_jean import moreau_jean_step
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile

#: Wall-clock target for the runs to rest, s (issue 16).
TARGET = 30.0
#: Time step, s.
DT = 5e-4


def options(params, t_max: float) -> dict:
    """The keyword arguments of both integrators for the runs of ``simulate``'s defaults."""
    profile = SpeedProfile.constant(params.omega)
    return dict(t_max=t_max, dt=DT, profile=profile, viscous=False, hold=0.2, rtol=0.02)


def compiled_runs(params, q0, v0, t_max: float, workers: int):
    """``simulate`` (compiled) from ``(q0, v0)``: (q, v, settled, settle_time) and wall time, s."""
    start = time.perf_counter()
    r = simulate(params, q0, v0, t_max=t_max, dt=DT, workers=workers)
    return (r.q, r.v, r.settled, r.settle_time), time.perf_counter() - start


def reference_runs(params, q0, v0, t_max: float, workers: int):
    """The numpy batch integrator on the same runs, split into ``workers`` batches as
    ``simulate`` did before: (q, v, settled, settle_time) and wall time, s."""
    start = time.perf_counter()
    chunks = np.array_split(np.arange(q0.shape[0]), workers)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [
            pool.submit(_integrate_reference, params, q0[c], v0[c], **options(params, t_max))
            for c in chunks
        ]
        parts = [f.result()[:4] for f in futures]
    out = tuple(np.concatenate(x) for x in zip(*parts, strict=True))
    return out, time.perf_counter() - start


def numpy_step_cost(params, q0, v0, count: int = 2000) -> float:
    """Wall time of one numpy batch step of the runs ``(q0, v0)``, s (mean of ``count``)."""
    system = _FrictionSystem(BalancerModel(params), SpeedProfile.constant(params.omega), False)
    q, v, a = q0.copy(), v0.copy(), np.zeros_like(q0)
    start = time.perf_counter()
    for k in range(count):
        s = moreau_jean_step(system, q, v, a, k * DT, DT)
        q, v, a = s.q, s.v, s.a
    return (time.perf_counter() - start) / count


def compiled_step_cost(params, t_max: float = 10.0) -> float:
    """Wall time of one compiled step of one run, s: start 7 of seed 7, which rolls from
    about 4 s to 59 s (so it makes every step to ``t_max``); best of three."""
    q0, v0 = random_initial_conditions(params, 8, seed=7)
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        _integrate(params, q0[7:8], v0[7:8], **options(params, t_max))
        best = min(best, time.perf_counter() - start)
    return best / round(t_max / DT)


def summary(settled, settle_time) -> str:
    times = settle_time[settled]
    if not times.size:
        return "none settled"
    return (
        f"settled {settled.mean():.1%}; settle time median {np.median(times):.2f} s, "
        f"90 % {np.percentile(times, 90):.2f} s, max {times.max():.2f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs (1000)")
    parser.add_argument("--t-max", type=float, default=120.0, help="cap per run, s (120)")
    args = parser.parse_args()
    params = load("cd-drive").params
    workers = min(2, os.cpu_count() or 1)
    q0, v0 = random_initial_conditions(params, args.runs, seed=1)
    print(f"machine: {os.cpu_count()} cores, {workers} workers; {args.runs} runs, dt = {DT:g} s")

    start = time.perf_counter()
    simulate(params, q0[:1], v0[:1], t_max=2 * DT, dt=DT)  # load (or compile) the kernels
    print(
        f"first call (the kernels loaded from numba's cache, or compiled): "
        f"{time.perf_counter() - start:.1f} s"
    )
    one = numpy_step_cost(params, q0[:1], v0[:1])
    print(
        f"one step of one run: numpy batch {one * 1e6:.0f} µs, compiled "
        f"{compiled_step_cost(params) * 1e6:.2f} µs",
        flush=True,
    )

    ours, wall = compiled_runs(params, q0, v0, args.t_max, workers)
    print(
        f"compiled, to rest, at most {args.t_max:g} s: {wall:.1f} s "
        f"(target < {TARGET:g} s: {'met' if wall < TARGET else 'MISSED'}); {summary(*ours[2:])}",
        flush=True,
    )
    base, base_wall = reference_runs(params, q0, v0, args.t_max, workers)
    print(f"numpy reference, the same runs: {base_wall:.1f} s; {summary(*base[2:])}")
    differ = ~np.all(ours[0] == base[0], axis=1) | (ours[2] != base[2])
    differ |= ~((ours[3] == base[3]) | (np.isnan(ours[3]) & np.isnan(base[3])))
    print(
        f"ratio {base_wall / wall:.1f}x; runs whose final state, flag or settle time differ "
        f"from the reference: {int(differ.sum())} of {args.runs} (largest difference of a "
        f"final angle {np.abs(ours[0][:, 2:] - base[0][:, 2:]).max():.3g} rad)"
    )


if __name__ == "__main__":
    main()
