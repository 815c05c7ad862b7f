"""Speed targets of the flexible-shaft analyses, against a plain baseline in the same run.

    python benchmarks/shaft.py [--quick]

Targets (issue 3): a 200-speed stability sweep of the preset under 0.5 s; a 100 x 100
(omega, D) stability map under 20 s on 2 cores. Baseline: the full equilibrium search
(every start) at each speed, without continuation.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from autobalancer.presets import load
from autobalancer.shaft.branch import stability_map, stability_sweep
from autobalancer.shaft.equilibria import balanced_equilibrium


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller map")
    args = parser.parse_args()
    params = load("flexible-shaft").params
    # Fig. 5a: from 0.2 to about 6 times the first natural frequency (52.5 rad/s)
    omegas = np.linspace(10.0, 330.0, 200)

    sweep = np.inf
    for _ in range(3):  # best of three
        start = time.perf_counter()
        stability_sweep(params, omegas)
        sweep = min(sweep, time.perf_counter() - start)
    start = time.perf_counter()
    probe = omegas[::40]
    for w in probe:
        balanced_equilibrium(params.replace(omega=float(w)))
    baseline = (time.perf_counter() - start) / probe.size * omegas.size
    print(
        f"200-speed stability sweep: {sweep:.2f} s; baseline (search at every speed, "
        f"extrapolated from {probe.size}): {baseline:.2f} s; ratio {baseline / sweep:.1f}x; "
        f"target < 0.5 s: {'met' if sweep < 0.5 else 'MISSED'}",
        flush=True,
    )

    wide = np.linspace(120.0, 600.0, 200)
    start = time.perf_counter()
    stability_sweep(params, wide)
    print(
        f"(the same over 120-600 rad/s, past the third critical speed: "
        f"{time.perf_counter() - start:.2f} s)",
        flush=True,
    )

    n = 20 if args.quick else 100
    start = time.perf_counter()
    stability_map(params, np.linspace(60.0, 600.0, n), np.linspace(0.0, 10.0, n))
    wall = time.perf_counter() - start
    serial = sweep / omegas.size * n * n
    print(
        f"{n} x {n} (omega, D) stability map (1 core): {wall:.1f} s; serial estimate "
        f"from the sweep: {serial:.1f} s; target < 20 s for 100 x 100: "
        f"{'met' if (n == 100 and wall < 20) else ('MISSED' if n == 100 else 'n/a (quick)')}",
        flush=True,
    )


if __name__ == "__main__":
    main()
