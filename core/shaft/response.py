"""Time responses of the flexible shaft (paper 000, Sec. 5) by generalized-α integration.

:func:`simulate` integrates the equations of :class:`~autobalancer.shaft.model.ShaftModel`
from the initial state of Table 2 (or a given one) and reports every station's whirl
radius and the ball angles over time, the converged values at the end, the target
function and whether the response has settled.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.generalized_alpha import Chunk, Compiled, GeneralizedAlpha, compiled_steps, stream
from autobalancer.shaft import compiled
from autobalancer.shaft.equilibria import ball_angle_rows, station_whirl
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = ["ShaftResponse", "initial_state", "simulate", "stream_response"]


@numba.njit(cache=True)
def _advance(data, state, inverse, first, steps, h, coefficients, tol, max_iter):
    """The generalized-α stepping loop compiled for the shaft's residual."""
    return compiled_steps(
        compiled.residual,
        compiled.iteration_matrix,
        data,
        state,
        inverse,
        first,
        steps,
        h,
        coefficients,
        tol,
        max_iter,
    )


def system(model: ShaftModel, times=(0.0,), speeds: tuple[float, ...] | None = None) -> Compiled:
    """The compiled equations of ``model`` for :func:`~autobalancer.generalized_alpha.stream`,
    with the drive speed ``speeds`` (rad/s) at ``times`` (s), linear in between (default:
    the constant ω of the parameters)."""
    return Compiled(
        compiled.residual, compiled.iteration_matrix, _advance, compiled.pack(model, times, speeds)
    )


def initial_state(model: ShaftModel, deflection: float = 1e-8) -> tuple[NDArray, NDArray]:
    """Table 2: every station displaced by ``deflection`` (m) along x, no tilt, at rest;
    the balls of each balancer at 0 and π (p balls: evenly spread)."""
    q = np.zeros(model.ndof)
    masters = model.layout.beam.masters
    for k in range(model.layout.nodes):  # every deflection is a master coordinate
        q[masters.index(("w", k))] = deflection
    if model.n_balls:
        p = model.params.balls_per_balancer
        q[model.ball_slice()] = np.tile(2 * np.pi * np.arange(p) / p, model.params.balancers)
    return q, np.zeros(model.ndof)


@dataclass(frozen=True)
class ShaftResponse:
    """A time response: ``t`` (s), states ``q``, ``v``; station whirl radii (m) and ball
    angles (rad, from the first unbalance) over time, and the converged values."""

    t: NDArray
    q: NDArray
    v: NDArray
    amplitudes: dict[str, NDArray]
    ball_angles: NDArray
    settled: bool

    @property
    def converged(self) -> dict:
        """Station whirl radii (m) and ball angles (rad) at the end."""
        return {
            "amplitudes": {k: float(a[-1]) for k, a in self.amplitudes.items()},
            "ball_angles": self.ball_angles[-1].tolist(),
        }

    @property
    def target_function_mm2(self) -> float:
        """rs1² + rb1² + rim1² at the end, mm² (paper 000)."""
        return 1e6 * sum(
            float(self.amplitudes[k][-1]) ** 2
            for k in ("rs1", "rb1", "rim1")
            if k in self.amplitudes
        )


def stream_response(
    params: ShaftParams,
    t_end: float,
    *,
    h: float = 1e-3,
    rho_inf: float = 0.8,
    balls: bool = True,
    initial: tuple[NDArray, NDArray] | None = None,
    chunk: int = 500,
    cancelled: Callable[[], bool] | None = None,
) -> Iterator[Chunk]:
    """The response in chunks as it is computed (see :func:`generalized_alpha.stream`)."""
    model = ShaftModel(params, balls=balls)
    q0, v0 = initial if initial is not None else initial_state(model)
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")
    yield from stream(
        system(model),
        q0,
        v0,
        t_end,
        h,
        method=GeneralizedAlpha(rho_inf),
        chunk=chunk,
        cancelled=cancelled,
    )


def simulate(
    params: ShaftParams,
    t_end: float,
    *,
    h: float = 1e-3,
    rho_inf: float = 0.8,
    balls: bool = True,
    initial: tuple[NDArray, NDArray] | None = None,
    settle_rtol: float = 1e-3,
) -> ShaftResponse:
    """Integrate to ``t_end`` (s) with steps ``h`` (s) and summarise the response.

    Settled: over the last tenth of the run every station whirl radius changes by less
    than ``settle_rtol`` of the largest one, and no ball moves faster than 1e-3 rad/s.
    """
    model = ShaftModel(params, balls=balls)
    parts = list(stream_response(params, t_end, h=h, rho_inf=rho_inf, balls=balls, initial=initial))
    whole = Chunk(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.v for p in parts]),
    )
    amplitudes, angles = station_whirl(model, whole.x), ball_angle_rows(model, whole.x)
    tail = whole.t >= 0.9 * whole.t[-1]
    scale = max(max(float(np.max(a)) for a in amplitudes.values()), 1e-300)
    steady = all(float(np.ptp(a[tail])) <= settle_rtol * scale for a in amplitudes.values())
    if model.n_balls:
        steady = steady and float(np.max(np.abs(whole.v[tail][:, model.ball_slice()]))) < 1e-3
    return ShaftResponse(whole.t, whole.x, whole.v, amplitudes, angles, bool(steady))
