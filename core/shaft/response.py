"""Time responses of the flexible shaft (paper 000, Sec. 5) by generalized-α integration.

:func:`simulate` integrates the equations of :class:`~autobalancer.shaft.model.ShaftModel`
from the initial state of Table 2 (or a given one), at the constant ω or under a drive-speed
profile ω(t), and reports every station's whirl radius (with its extremes between samples)
and the ball angles over time, the converged values at the end, the target function and
whether the response has settled; :func:`stream_response` hands the same out in
:class:`Samples` while it is computed. The equations and the stepping loop run compiled
(:mod:`autobalancer.shaft.compiled`); method, accuracy and speed: docs/shaft-response.md.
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
from autobalancer.generalized_alpha import Compiled, GeneralizedAlpha, compiled_steps, stream
from autobalancer.profiles import SpeedProfile
from autobalancer.shaft import compiled
from autobalancer.shaft.equilibria import ball_angle_rows, station_whirl
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "RHO_INF",
    "SAMPLE",
    "H",
    "Samples",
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
#: Default sample interval (s): about ten samples per period of the fastest ringing mode
#: (3200 rad/s); the extremes of the whirl radii between samples are kept exactly anyway.
SAMPLE = 2e-4


def _compiled_advance(fingerprint: str):
    """The generalized-α stepping loop compiled for the shaft's residual, cached on disk.

    numba's cache is keyed on the file of the cached function and on its closure, not on
    the functions it inlines; ``fingerprint`` (a hash of their sources) sits in the
    closure, so that an edit of the loop or of the equations compiles afresh.
    """

    @numba.njit(cache=True, nogil=True)  # other threads (a server's sessions) run meanwhile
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


@dataclass(frozen=True)
class Samples:
    """Part of a response: sample times ``t`` (s), states ``x``, ``v``; whirl radii (m) of
    every station at the samples and their ``extremes`` (samples, 2) over the steps since
    the previous sample; ball angles (rad, from the first unbalance)."""

    t: NDArray
    x: NDArray
    v: NDArray
    amplitudes: dict[str, NDArray]
    extremes: dict[str, NDArray]
    ball_angles: NDArray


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
) -> Iterator[Samples]:
    """The response in :class:`Samples` of ``chunk`` samples as it is computed (see
    :func:`generalized_alpha.stream`; the first also holds t = 0): steps of at most ``h``
    (s), a sample every ``sample`` s, a whole number k of steps (the steps shrink a little
    so that k steps fit ``t_end`` exactly).

    ``profile`` drives the shaft at ω(t) instead of the constant ``params.omega``.
    ``cancelled()`` is polled between chunks.
    """
    if not (np.isfinite(sample) and sample > 0) or not (np.isfinite(h) and h > 0):
        raise ParameterError(f"step and sample must be > 0 s (got h = {h!r}, sample = {sample!r})")
    if not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end must be > 0 s (got {t_end!r})")
    model = ShaftModel(params, balls=balls)
    q0, v0 = initial if initial is not None else initial_state(model)
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")
    speeds = (profile.times, profile.speeds) if profile is not None else ((0.0,), None)
    k = max(1, round(sample / h))
    step = t_end / (k * int(np.ceil(t_end / (h * k) - 1e-9)))
    first = True
    for part in stream(
        system(model, *speeds),
        q0,
        v0,
        t_end,
        step,
        method=GeneralizedAlpha(rho_inf),
        chunk=chunk * k,
        cancelled=cancelled,
    ):
        whirl = station_whirl(model, part.x)
        radii = np.stack(list(whirl.values()), -1)
        start = 1 if first else 0  # the first chunk also holds t = 0, a sample of its own
        intervals = radii[start:].reshape(-1, k, radii.shape[1])
        bands = np.stack([intervals.min(axis=1), intervals.max(axis=1)], -1)
        if first:
            bands = np.concatenate([np.stack([radii[:1], radii[:1]], -1), bands])
        keep = slice(0 if first else k - 1, None, k)
        first = False
        yield Samples(
            part.t[keep],
            part.x[keep],
            part.v[keep],
            {name: r[keep] for name, r in whirl.items()},
            {name: bands[:, i] for i, name in enumerate(whirl)},
            ball_angle_rows(model, part.x[keep]),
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
    ``sample`` s with the extremes of the whirl radii in between (see
    :func:`stream_response`), and summarise the response (``profile``: a drive speed ω(t)
    instead of the constant ``params.omega``).

    Settled: over the last tenth of the run every station whirl radius changes by less
    than ``settle_rtol`` of the largest one, and no ball moves faster than 1e-3 rad/s.
    """
    model = ShaftModel(params, balls=balls)
    parts = list(
        stream_response(
            params,
            t_end,
            h=h,
            rho_inf=rho_inf,
            balls=balls,
            initial=initial,
            profile=profile,
            sample=sample,
        )
    )
    t = np.concatenate([p.t for p in parts])
    q = np.concatenate([p.x for p in parts])
    v = np.concatenate([p.v for p in parts])
    amplitudes = {k: np.concatenate([p.amplitudes[k] for p in parts]) for k in parts[0].amplitudes}
    extremes = {k: np.concatenate([p.extremes[k] for p in parts]) for k in amplitudes}
    angles = np.concatenate([p.ball_angles for p in parts])
    tail = t >= 0.9 * t[-1]
    scale = max(max(float(e.max()) for e in extremes.values()), 1e-300)
    steady = all(float(np.ptp(a[tail])) <= settle_rtol * scale for a in amplitudes.values())
    if model.n_balls:
        steady = steady and float(np.max(np.abs(v[tail][:, model.ball_slice()]))) < 1e-3
    return ShaftResponse(t, q, v, amplitudes, extremes, angles, bool(steady))
