"""Time responses of the flexible shaft: generalized-alpha against scipy on the same equations.

    python benchmarks/response.py [--t-end T]

Target (issue 4): 20 s simulated for the preset at 300 rad/s, to the paper's plotting
accuracy, under 2 s wall and faster than scipy's best method. Accuracy: the largest error
of any station whirl radius over the run, relative to the largest whirl radius, against a
tight DOP853 reference; "plotting accuracy" is taken as 1 %. Times for T are extrapolated
linearly to 20 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from autobalancer.presets import load
from autobalancer.shaft.equilibria import station_whirl
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.response import initial_state, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=0.2, help="simulated time, s")
    args = parser.parse_args()
    T = args.t_end
    params = load("flexible-shaft").params
    model = ShaftModel(params)
    q0, v0 = initial_state(model)
    d = model.ndof
    grid = np.linspace(0.0, T, 201)

    def rhs(t, s):
        return np.concatenate([s[d:], model.acceleration(s[None, :d], s[None, d:])[0]])

    def whirl(q):
        return np.stack(list(station_whirl(model, q).values()), -1)

    start = time.perf_counter()
    ref = solve_ivp(
        rhs, (0, T), np.concatenate([q0, v0]), method="DOP853", rtol=1e-10, atol=1e-13, t_eval=grid
    )
    print(f"reference DOP853 rtol 1e-10: {time.perf_counter() - start:.1f} s", flush=True)
    target = whirl(ref.y[:d].T)
    scale = np.max(target)

    def error(q_on_grid):
        return float(np.max(np.abs(whirl(q_on_grid) - target)) / scale)

    rows = []
    for h in (2e-3, 1e-3):
        start = time.perf_counter()
        r = simulate(params, T, h=h)
        wall = time.perf_counter() - start
        q = np.stack([np.interp(grid, r.t, r.q[:, j]) for j in range(d)], -1)
        rows.append((f"generalized-alpha h = {h:g}", wall, error(q)))
    for method, rtol in (("DOP853", 1e-5), ("BDF", 1e-5)):
        start = time.perf_counter()
        sol = solve_ivp(
            rhs, (0, T), np.concatenate([q0, v0]), method=method, rtol=rtol, atol=1e-10, t_eval=grid
        )
        rows.append(
            (f"scipy {method} rtol {rtol:g}", time.perf_counter() - start, error(sol.y[:d].T))
        )
    for name, wall, err in rows:
        print(
            f"{name:<36} {wall:7.2f} s for {T:g} s -> {wall * 20 / T:7.1f} s for 20 s;"
            f" error {err:.2e}",
            flush=True,
        )
    accurate = [w * 20 / T for n, w, e in rows if n.startswith("generalized") and e < 0.01]
    if accurate:
        verdict = "met" if min(accurate) < 2 else "MISSED"
        print(
            f"target: 20 s simulated under 2 s at 1 % accuracy: {verdict} ({min(accurate):.1f} s)"
        )
    else:
        print("target: 20 s simulated under 2 s at 1 % accuracy: MISSED (no step size reached 1 %)")


if __name__ == "__main__":
    main()
