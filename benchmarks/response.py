"""Time responses of the flexible shaft: generalized-alpha against scipy on the same equations.

    python benchmarks/response.py [--t-end 20] [--scipy-window 0.5]

Target (issue 4): 20 s simulated for the preset at 300 rad/s, to the paper's plotting
accuracy, under 2 s wall and faster than scipy's best method.

Plotting accuracy. A plot of a 20 s response cannot show single oscillations (the shaft
rings at 250-3200 rad/s in the rotating frame, 2-25 ms periods): what it draws in each
pixel column is the band between the curve's smallest and largest value there. The
measure is therefore the error of that band: the run is cut into 1000 columns (a wide
figure), and for each of rs1, rb1 and rim1 the largest deviation of the column minima and
maxima from the reference, relative to the curve's peak. Target: 1 %. Also printed: the
error of the converged values at the end and the pointwise error on a 1 ms grid (which
also counts phase drift of the oscillations, so it is larger).

Ours: the default step and sample interval (a sample every 0.2 ms with the extremes of
every step in between, as users get them) and neighbours. Reference: our integrator at
h = 12.5 us with every step kept (its own error, from the next halving, is printed),
checked pointwise against DOP853 at rtol 1e-10 over the first ``--scipy-window`` seconds.
scipy's methods run on the same compiled equations (acceleration = -M(q)^-1 R(q, q', 0)),
over that window only (they are slow); their wall time is extrapolated to 20 s and their
accuracy measured on the window (a lower bound of their error over 20 s).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from autobalancer.presets import load
from autobalancer.shaft import compiled
from autobalancer.shaft.equilibria import station_whirl
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.response import RHO_INF, SAMPLE, H, initial_state, simulate

CURVES = ("rs1", "rb1", "rim1")
COLUMNS = 1000


def envelope(t, lo, hi, t_end, columns):
    """Column minima and maxima over ``columns`` columns of [0, t_end] of curves given by
    their extremes ``lo``, ``hi`` (n, k) over the intervals that end at the times t."""
    mid = np.concatenate([t[:1], 0.5 * (t[1:] + t[:-1])])
    column = np.minimum((mid / t_end * columns).astype(int), columns - 1)
    low = np.full((columns, lo.shape[1]), np.inf)
    high = np.full((columns, hi.shape[1]), -np.inf)
    np.minimum.at(low, column, lo)
    np.maximum.at(high, column, hi)
    return low, high


class Reference:
    """The reference curves: their envelope and their values on a 1 ms grid."""

    def __init__(self, t, y, t_end, columns=COLUMNS):
        self.t_end, self.columns = t_end, columns
        self.lo, self.hi = envelope(t, y, y, t_end, columns)
        self.grid = np.linspace(0.0, t_end, round(t_end * 1000) + 1)
        self.on_grid = _resample(t, y, self.grid)
        self.end = y[-1]
        self.peak = y.max(axis=0)

    def errors(self, t, y, lo=None, hi=None):
        """(envelope, pointwise on the 1 ms grid, converged) errors relative to the peaks, of
        curves y at times t with extremes lo, hi since the previous time (default: y)."""
        lo, hi = envelope(
            t, y if lo is None else lo, y if hi is None else hi, self.t_end, self.columns
        )
        band = max(
            np.max(np.abs(lo - self.lo) / self.peak), np.max(np.abs(hi - self.hi) / self.peak)
        )
        pointwise = np.max(np.abs(_resample(t, y, self.grid) - self.on_grid) / self.peak)
        return float(band), float(pointwise), float(np.max(np.abs(y[-1] - self.end) / self.peak))


def _resample(t, y, grid):
    return np.stack([np.interp(grid, t, y[:, j]) for j in range(y.shape[1])], -1)


def curves(model, q):
    whirl = station_whirl(model, q)
    return np.stack([whirl[k] for k in CURVES], -1)


def ours(params, t_end, h, rho_inf, sample=SAMPLE):
    """Wall time, sample times, whirl radii and their extremes between samples."""
    start = time.perf_counter()
    r = simulate(params, t_end, h=h, rho_inf=rho_inf, sample=sample)
    wall = time.perf_counter() - start
    y = np.stack([r.amplitudes[k] for k in CURVES], -1)
    lo = np.stack([r.extremes[k][:, 0] for k in CURVES], -1)
    hi = np.stack([r.extremes[k][:, 1] for k in CURVES], -1)
    return wall, r.t, y, lo, hi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=20.0, help="simulated time, s")
    parser.add_argument("--scipy-window", type=float, default=0.5, help="scipy's run, s")
    args = parser.parse_args()
    T, W = args.t_end, args.scipy_window
    params = load("flexible-shaft").params
    model = ShaftModel(params)
    simulate(params, 0.01)  # compile (or load) the kernels outside the timings

    wall, t, y, _, _ = ours(params, T, 1.25e-5, 1.0, sample=1.25e-5)
    ref = Reference(t, y, T)
    print(f"reference: generalized-alpha h = 12.5 us, rho_inf = 1: {wall:.1f} s", flush=True)
    _, t2, y2, _, _ = ours(params, T, 2.5e-5, 1.0, sample=2.5e-5)
    print(
        "  its error, from h = 25 us (h^2: a quarter of it): envelope {:.2e}, "
        "pointwise {:.2e}, converged {:.2e}".format(*ref.errors(t2, y2)),
        flush=True,
    )
    # the window keeps the 20 s figure's column width
    window = Reference(t[t <= W], y[t <= W], W, max(1, round(COLUMNS * W / T)))

    d = model.ndof
    data = compiled.pack(model)
    q0, v0 = initial_state(model)
    zero = np.zeros(d)

    def rhs(t, s):
        q, v = s[:d], s[d:]
        M = compiled.iteration_matrix(q, v, zero, t, data, 0.0, 0.0)
        return np.concatenate([v, -np.linalg.solve(M, compiled.residual(q, v, zero, t, data))])

    start = time.perf_counter()
    tight = solve_ivp(
        rhs,
        (0, W),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-10,
        atol=1e-14,
        t_eval=window.grid,
    )
    print(
        f"  against DOP853 rtol 1e-10 over {W:g} s ({time.perf_counter() - start:.0f} s):"
        f" pointwise {window.errors(tight.t, curves(model, tight.y[:d].T))[1]:.2e}",
        flush=True,
    )

    rows = []
    for h, rho in ((1e-4, RHO_INF), (H, 1.0), (H, RHO_INF), (2.5e-5, RHO_INF)):
        wall, t, y, lo, hi = ours(params, T, h, rho)
        default = " (default)" if (h, rho) == (H, RHO_INF) else ""
        name = f"generalized-alpha h = {h * 1e6:g} us, rho_inf {rho:g}{default}"
        rows.append((name, wall, T, *ref.errors(t, y, lo, hi)))
        print(_row(*rows[-1]), flush=True)
    for method, rtol in (("DOP853", 1e-3), ("DOP853", 1e-5), ("LSODA", 1e-5), ("Radau", 1e-3)):
        start = time.perf_counter()
        sol = solve_ivp(
            rhs,
            (0, W),
            np.concatenate([q0, v0]),
            method=method,
            rtol=rtol,
            atol=rtol * 1e-4,
            dense_output=True,
        )
        wall = time.perf_counter() - start
        fine = np.linspace(0, W, int(W / 1e-5) + 1)  # the envelope needs every oscillation
        rows.append(
            (
                f"scipy {method} rtol {rtol:g} ({W:g} s run)",
                wall,
                W,
                *window.errors(fine, curves(model, sol.sol(fine)[:d].T)),
            )
        )
        print(_row(*rows[-1]), flush=True)

    def fastest(prefix):
        ok = [(w * 20 / t, n) for n, w, t, e, *_ in rows if n.startswith(prefix) and e <= 0.01]
        return min(ok) if ok else None

    best, best_scipy = fastest("generalized"), fastest("scipy")
    if best is None:
        print("target: MISSED (no step size reached 1 % plotting accuracy)")
        return
    verdict = "met" if best[0] < 2 else "MISSED"
    print(
        f"target: 20 s simulated under 2 s at 1 % plotting accuracy: {verdict}"
        f" ({best[0]:.2f} s, {best[1]})"
    )
    if best_scipy:
        print(
            f"fastest scipy at 1 %: {best_scipy[0]:.0f} s for 20 s ({best_scipy[1]});"
            f" ratio scipy / ours = {best_scipy[0] / best[0]:.0f}"
        )
    else:
        print("no scipy method tried reached 1 % plotting accuracy")


def _row(name, wall, span, band, pointwise, end):
    return (
        f"{name:<48} {wall:7.2f} s -> {wall * 20 / span:8.2f} s for 20 s;"
        f" envelope {band:.2e}, pointwise {pointwise:.2e}, converged {end:.2e}"
    )


if __name__ == "__main__":
    main()
