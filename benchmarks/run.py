"""Speed targets of autobalancer, each measured against a plain baseline in the same run.

    python benchmarks/run.py [--quick]

Targets (issue 2): a 1024 x 1024 equilibrium-set grid under 50 ms; 1000 stick-slip runs
to rest under 30 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from autobalancer.friction.equilibrium_set import equilibrium_set_map, in_equilibrium_set, whirl
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.simulation import _FrictionSystem, random_initial_conditions, simulate
from autobalancer.numerics.moreau_jean import dense_implicit_update, moreau_jean_step
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile


def best_of(repeat, func):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def plain_map(params, grid):
    """Baseline: meshgrid, complex whirl and the pointwise Eq. 7 test on the whole grid."""
    beta = 2 * np.pi * np.arange(grid) / grid
    b1, b2 = np.meshgrid(beta, beta, indexing="ij")
    angles = np.stack([b1, b2], axis=-1)
    return in_equilibrium_set(params, angles), np.abs(whirl(params, angles))


class DenseSystem(_FrictionSystem):
    """Baseline: the same stepper with a dense solve of the full mass matrix."""

    def implicit_update(self, q, v, t, h, theta):
        w, dw = self.profile.omega(t), self.profile.domega(t)
        f, dfdv = self.model.forces(q, v, w, dw)
        return dense_implicit_update(self.model.mass_matrix(q), f, dfdv, self.frictional, h, theta)


def steps(system, q, v, count, dt):
    a = np.zeros_like(q)
    for k in range(count):
        s = moreau_jean_step(system, q, v, a, k * dt, dt)
        q, v, a = s.q, s.v, s.a


def report(name, ours, baseline, target=None):
    line = (
        f"{name:<44} {ours * 1e3:10.1f} ms   baseline {baseline * 1e3:10.1f} ms"
        f"   ratio {baseline / ours:6.1f}x"
    )
    if target is not None:
        line += f"   target < {target * 1e3:.0f} ms: {'met' if ours < target else 'MISSED'}"
    print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs, shorter times")
    args = parser.parse_args()
    params = load("cd-drive").params
    print(f"machine: {os.cpu_count()} cores")

    ours = best_of(7, lambda: equilibrium_set_map(params, 1024))
    base = best_of(3, lambda: plain_map(params, 1024))
    report("equilibrium set 1024 x 1024", ours, base, target=0.050)

    runs = 200 if args.quick else 1000
    dt = 5e-4
    q0, v0 = random_initial_conditions(params, runs, seed=1)
    model = BalancerModel(params)
    profile = SpeedProfile.constant(params.omega)
    n_steps = 200
    fast = _FrictionSystem(model, profile, False)
    dense = DenseSystem(model, profile, False)
    ours = best_of(3, lambda: steps(fast, q0, v0, n_steps, dt))
    base = best_of(3, lambda: steps(dense, q0, v0, n_steps, dt))
    report(f"{n_steps} stick-slip steps x {runs} runs (1 core)", ours, base)

    t_max = 4.0 if args.quick else 10.0
    workers = min(2, os.cpu_count() or 1)
    start = time.perf_counter()
    result = simulate(params, q0, v0, t_max=t_max, dt=dt, workers=workers)
    wall = time.perf_counter() - start
    per_step_base = base / n_steps
    baseline_estimate = per_step_base * t_max / dt
    print(
        f"{runs} stick-slip runs, at most t_max = {t_max:g} s, dt = {dt:g} s, {workers} workers: "
        f"{wall:.1f} s (settled {result.settled.mean():.0%}); dense single-core baseline "
        f"for the same steps: {baseline_estimate:.1f} s (ratio {baseline_estimate / wall:.1f}x); "
        f"target < 30 s: {'met' if wall < 30 else 'MISSED'}",
        flush=True,
    )


if __name__ == "__main__":
    main()
