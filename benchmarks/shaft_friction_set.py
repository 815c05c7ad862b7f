"""The friction equilibrium set of the shaft's first balancer against its target and a
point-by-point evaluation, in the same run.

    python benchmarks/shaft_friction_set.py [--grid 256] [--repeats 9]

Target (issue 18): a 256 x 256 friction set of one balancer of the preset
``flexible-shaft`` (``autobalancer.shaft.friction_set.friction_set_map``, μ = 0.05) under
0.2 s. The map sums a row term and a column term of the affine station whirls; the
baseline evaluates the same inequalities at every point through ``holds`` (the whirls of
every point's corrections, one batch), and the planar model's map of the same size
(``equilibrium_set_map`` of ``cd-drive``) shows the scale. Medians of ``--repeats`` runs
after one warm-up (the first call builds the model and loads the compiled residual).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from autobalancer.friction.equilibrium_set import equilibrium_set_map
from autobalancer.presets import load
from autobalancer.shaft.friction_set import friction_set_map, holds

#: Wall-clock target of the 256 x 256 map, s (issue 18).
TARGET = 0.2
#: Friction coefficient of the map (a set that covers about 44 % of the plane).
MU = 0.05


def _median(run, repeats: int) -> float:
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    shaft = load("flexible-shaft").params
    grid = args.grid
    result = friction_set_map(shaft, MU, grid=grid)
    beta = result.beta1
    i, j = np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij")
    angles = np.column_stack(
        [beta[i.ravel()], beta[j.ravel()], np.zeros(grid * grid), np.full(grid * grid, np.pi)]
    )
    same = np.array_equal(holds(shaft, MU, angles).reshape(grid, grid), result.in_set)
    mapped = _median(lambda: friction_set_map(shaft, MU, grid=grid), args.repeats)
    pointwise = _median(lambda: holds(shaft, MU, angles), max(1, args.repeats // 3))
    planar = _median(lambda: equilibrium_set_map(load("cd-drive").params, grid), args.repeats)
    print(f"{grid} x {grid} shaft friction set (mu = {MU}): {mapped * 1e3:.1f} ms")
    print(f"  target {TARGET * 1e3:.0f} ms: ratio {mapped / TARGET:.3f} (met: {mapped < TARGET})")
    print(
        f"  point by point (holds): {pointwise * 1e3:.1f} ms, "
        f"{pointwise / mapped:.1f} times the map; same set: {same}"
    )
    print(f"  planar map of the same size: {planar * 1e3:.1f} ms ({mapped / planar:.1f} times)")
    print(f"  fraction in the set {result.fraction_in_set:.4f}")


if __name__ == "__main__":
    main()
