"""Time responses of the flexible shaft (paper 000, Sec. 5) by generalized-α integration.

:func:`simulate` integrates the equations of :class:`~autobalancer.shaft.model.ShaftModel`
from the initial state of Table 2 (or a given one) and reports every station's whirl
radius and the ball angles over time, the converged values at the end, the target
function and whether the response has settled.
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer import generalized_alpha
from autobalancer.errors import ParameterError
from autobalancer.generalized_alpha import Chunk, Compiled, GeneralizedAlpha, compiled_steps, stream
from autobalancer.profiles import SpeedProfile
from autobalancer.shaft import compiled
from autobalancer.shaft.equilibria import ball_angle_rows, station_whirl
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "RHO_INF",
    "SAMPLE",
    "H",
    "ShaftResponse",
    "initial_state",
    "simulate",
    "stream_response",
    "system",
]

#: Default step (s): the paper's plotting accuracy (1 %, see docs/shaft-response.md) for
#: 20 s of the preset's response.
H = 5e-5
#: Default spectral radius at infinity: a little numerical damping of what a step cannot
#: resolve; none measurable on what it can.
RHO_INF = 0.9
#: Default sample interval (s): eight samples per period of the fastest ringing mode
#: (3200 rad/s) still show its peaks.
SAMPLE = 2e-4


def _compiled_advance(fingerprint: str):
    """The generalized-α stepping loop compiled for the shaft's residual, cached on disk.

    numba's cache is keyed on the file of the cached function and on its closure, not on
    the functions it inlines; ``fingerprint`` (a hash of their sources) sits in the
    closure, so that an edit of the loop or of the equations compiles afresh.
    """

    @numba.njit(cache=True)
    def advance(
        data, state, inverse, scalars, first, steps, stride, h, coefficients, tol, max_iter
    ):
        assert fingerprint
        return compiled_steps(
            compiled.residual,
            compiled.iteration_matrix,
            data,
            state,
            inverse,
            scalars,
            first,
            steps,
            stride,
            h,
            coefficients,
            tol,
            max_iter,
        )

    return advance


_advance = _compiled_advance(
    hashlib.sha256(
        "".join(inspect.getsource(m) for m in (generalized_alpha, compiled)).encode()
    ).hexdigest()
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
    """A time response, sampled at times ``t`` (s): states ``q``, ``v``; station whirl
    radii (m) and ball angles (rad, from the first unbalance); the converged values.

    ``extremes[name]`` (samples, 2) holds the smallest and the largest whirl radius of
    every integration step since the previous sample (at t = 0: the initial one), so a
    plot of the samples can draw everything the steps passed through (a whirl radius
    oscillates faster than any sensible sample interval; see docs/shaft-response.md).
    """

    t: NDArray
    q: NDArray
    v: NDArray
    amplitudes: dict[str, NDArray]
    extremes: dict[str, NDArray]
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
    h: float = H,
    rho_inf: float = RHO_INF,
    balls: bool = True,
    initial: tuple[NDArray, NDArray] | None = None,
    profile: SpeedProfile | None = None,
    sample: float = SAMPLE,
    chunk: int = 500,
    cancelled: Callable[[], bool] | None = None,
) -> Iterator[Chunk]:
    """The response in chunks of ``chunk`` samples as it is computed (see
    :func:`generalized_alpha.stream`): steps of at most ``h`` (s), a sample every
    ``sample`` s (rounded to a whole number of steps).

    ``profile`` drives the shaft at ω(t) instead of the constant ``params.omega``.
    """
    if not (np.isfinite(sample) and sample > 0):
        raise ParameterError(f"sample interval must be > 0 s (got {sample!r})")
    model = ShaftModel(params, balls=balls)
    q0, v0 = initial if initial is not None else initial_state(model)
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")
    speeds = (profile.times, profile.speeds) if profile is not None else ((0.0,), None)
    yield from stream(
        system(model, *speeds),
        q0,
        v0,
        t_end,
        h,
        method=GeneralizedAlpha(rho_inf),
        stride=max(1, round(sample / h)),
        chunk=chunk,
        cancelled=cancelled,
    )


def simulate(
    params: ShaftParams,
    t_end: float,
    *,
    h: float = H,
    rho_inf: float = RHO_INF,
    balls: bool = True,
    initial: tuple[NDArray, NDArray] | None = None,
    profile: SpeedProfile | None = None,
    sample: float = SAMPLE,
    settle_rtol: float = 1e-3,
) -> ShaftResponse:
    """Integrate to ``t_end`` (s) with steps of at most ``h`` (s), keep a sample every
    ``sample`` s (a whole number k of steps) with the extremes of the whirl radii in
    between, and summarise the response (``profile``: a drive speed ω(t) instead of the
    constant ``params.omega``).

    Settled: over the last tenth of the run every station whirl radius changes by less
    than ``settle_rtol`` of the largest one, and no ball moves faster than 1e-3 rad/s.
    """
    if not (np.isfinite(sample) and sample > 0) or not (np.isfinite(h) and h > 0):
        raise ParameterError(f"step and sample must be > 0 s (got h = {h!r}, sample = {sample!r})")
    if not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end must be > 0 s (got {t_end!r})")
    model = ShaftModel(params, balls=balls)
    k = max(1, round(sample / h))
    step = t_end / (k * int(np.ceil(t_end / (h * k) - 1e-9)))  # k steps per sample exactly
    ts, qs, vs, extremes = [], [], [], []
    for part in stream_response(
        params,
        t_end,
        h=step,
        rho_inf=rho_inf,
        balls=balls,
        initial=initial,
        profile=profile,
        sample=step,
        chunk=500 * k,
    ):
        t, x, v = part.t, part.x, part.v
        whirl = np.stack(list(station_whirl(model, x).values()), -1)
        if not ts:  # the first chunk also holds t = 0
            ts.append(t[:1]), qs.append(x[:1]), vs.append(v[:1])
            extremes.append(np.stack([whirl[:1], whirl[:1]], -1))
            t, x, v, whirl = t[1:], x[1:], v[1:], whirl[1:]
        intervals = whirl.reshape(-1, k, whirl.shape[1])
        extremes.append(np.stack([intervals.min(axis=1), intervals.max(axis=1)], -1))
        ts.append(t[k - 1 :: k]), qs.append(x[k - 1 :: k]), vs.append(v[k - 1 :: k])
    t, q, v = np.concatenate(ts), np.concatenate(qs), np.concatenate(vs)
    amplitudes, angles = station_whirl(model, q), ball_angle_rows(model, q)
    bands = np.concatenate(extremes)
    extreme = {name: bands[:, i] for i, name in enumerate(amplitudes)}
    tail = t >= 0.9 * t[-1]
    scale = max(float(bands.max()), 1e-300)
    steady = all(float(np.ptp(a[tail])) <= settle_rtol * scale for a in amplitudes.values())
    if model.n_balls:
        steady = steady and float(np.max(np.abs(v[tail][:, model.ball_slice()]))) < 1e-3
    return ShaftResponse(t, q, v, amplitudes, extreme, angles, bool(steady))
