"""Benchmark: 200 stick-slip runs of the flexible-shaft preset to rest, on 2 workers.

Issue 18's target: under 60 s on 2 cores. Prints the wall time, its ratio to the target,
the processor time of this process, and a baseline measured in the same run: one
``simulate_to_rest`` of the same rotor (the fluid-drag model from Table 2) and one
stick-slip run by itself, so that a slower or busier machine shows in the baseline too.

    .venv/bin/python benchmarks/shaft_stick_slip.py [RUNS] [WORKERS] [MU]
"""

from __future__ import annotations

import sys
import time

TARGET = 60.0  # s, issue 18


def main() -> None:
    from autobalancer.presets import load
    from autobalancer.shaft.response import simulate_to_rest
    from autobalancer.shaft.stick_slip import random_starts, simulate_stick_slip, stick_slip_runs

    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    workers = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    mu = float(sys.argv[3]) if len(sys.argv) > 3 else 0.05
    params = load("flexible-shaft").params

    simulate_stick_slip(params, mu, t_max=1.0)  # compiles (or loads) the kernels
    start = time.perf_counter()
    rest = simulate_to_rest(params)
    baseline = time.perf_counter() - start
    q0, v0 = random_starts(params, 1, 12345)
    start = time.perf_counter()
    one = simulate_stick_slip(params, mu, initial=(q0[0], v0[0]))
    single = time.perf_counter() - start
    print(
        f"baseline: simulate_to_rest {baseline:.2f} s ({rest.t:.1f} s simulated); "
        f"one stick-slip run {single:.2f} s ({one.t:.1f} s simulated, {one.state})"
    )

    cpu = time.process_time()
    start = time.perf_counter()
    result = stick_slip_runs(params, mu, runs, seed=0, workers=workers)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    summary = result.to_dict()
    print(
        f"{runs} runs, mu = {mu:g}, {workers} workers: {wall:.1f} s wall "
        f"({wall / TARGET:.2f} of the {TARGET:g} s target; {wall / max(baseline, 1e-9):.0f} "
        f"baselines), {cpu:.1f} s processor time here"
    )
    print(
        f"states {summary['states']}, settled {summary['fraction_settled']:.3f}, in set "
        f"{summary['fraction_in_set']:.3f}, worse than without "
        f"{summary['fraction_worse_than_without']:.3f} "
        f"± {summary['fraction_worse_than_without_error']:.3f}, "
        f"median settle time {summary['settle_time_median']} s"
    )


if __name__ == "__main__":  # Dask's worker processes are spawned: keep the work here
    main()
