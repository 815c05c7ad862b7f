"""Time responses of the flexible shaft (paper 000, Sec. 5) by generalized-α integration.

:func:`simulate` integrates the equations of :class:`~autobalancer.shaft.model.ShaftModel`
from the initial state of Table 2 (or a given one), at the constant ω or under a drive-speed
profile ω(t), and reports every station's whirl radius (with its extremes between samples)
and the ball angles over time, the converged values at the end, the target function and
whether the response has settled; :func:`stream_response` hands the same out in
:class:`Samples` while it is computed. :func:`simulate_to_rest` integrates at the constant ω
until the state is at rest in the rotating frame (or a maximum time), with a step, a
window and a maximum time taken from the rotor's own time scales (:func:`rest_scales`).
The equations and the stepping loop run compiled (:mod:`autobalancer.shaft.compiled`);
method, accuracy and speed: docs/shaft-response.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import math
import numbers
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError, ParameterError
from autobalancer.naming import ball_column, target_function_mm2
from autobalancer.numerics import complex_step, generalized_alpha
from autobalancer.numerics.complex_step import jacobian
from autobalancer.numerics.generalized_alpha import (
    Compiled,
    GeneralizedAlpha,
    compiled_steps,
    stream,
)
from autobalancer.numerics.stability import growth_and_stability
from autobalancer.profiles import SpeedProfile
from autobalancer.results import Result, Table
from autobalancer.shaft import compiled
from autobalancer.shaft.equilibria import ball_angle_rows, station_whirl
from autobalancer.shaft.linearisation import eigenvalues, linearise
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import mass_centre_offset, newton
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "REST_TOL",
    "RHO_INF",
    "SAMPLE",
    "H",
    "RestResponse",
    "RestScales",
    "Samples",
    "ShaftResponse",
    "initial_state",
    "rest_measure",
    "rest_scales",
    "simulate",
    "simulate_to_rest",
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
        "".join(inspect.getsource(m) for m in (generalized_alpha, complex_step, compiled)).encode()
    ).hexdigest()
)


def system(model: ShaftModel, times=(0.0,), speeds: tuple[float, ...] | None = None) -> Compiled:
    """The compiled equations of ``model`` for
    :func:`~autobalancer.numerics.generalized_alpha.stream`, with the drive speed ``speeds``
    (rad/s) at ``times`` (s), linear in between (default: the constant ω of the parameters)."""
    return Compiled(
        compiled.residual, compiled.iteration_matrix, _advance, compiled.pack(model, times, speeds)
    )


def initial_state(model: ShaftModel, deflection: float = 1e-8) -> tuple[NDArray, NDArray]:
    """Table 2: every station displaced by ``deflection`` (m) along x, no tilt, at rest;
    the balls of each balancer at 0 and π (p balls: evenly spread)."""
    q = model.spread_state()
    masters = model.layout.beam.masters
    for k in range(model.layout.nodes):  # a free end without mass is condensed out
        if ("w", k) in masters:
            q[masters.index(("w", k))] = deflection
    return q, np.zeros(model.ndof)


@dataclass(frozen=True)
class ShaftResponse(Result):
    """A time response, sampled at times ``t`` (s): states ``q``, ``v``; station whirl
    radii (m) and ball angles (rad, from the first unbalance); the converged values.

    ``extremes[name]`` (samples, 2) holds the smallest and the largest whirl radius of
    every integration step since the previous sample (at t = 0: the initial one), so a
    plot of the samples can draw everything the steps passed through (a whirl radius
    oscillates faster than any sensible sample interval; see docs/shaft-response.md).
    ``omega`` (rad/s), ``profile``, ``h`` (s), ``rho_inf``, ``balls``: how it was run.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed of the parameters, rad/s",
        "profile": "the drive-speed profile: times (s) and speeds (rad/s); null: constant",
        "t_end": "time the run ended, s",
        "h": "largest integration step, s",
        "rho_inf": "spectral radius at infinity of the generalized-alpha method",
        "balls": "whether the balls are in the model",
        "converged": (
            "the values at the end: amplitudes (station whirl radii, m) and ball_angles "
            "(rad per balancer, from the first unbalance)"
        ),
        "target_function_mm2": "rs1² + rb1² + rim1² at the end, mm²",
        "settled": (
            "over the last tenth of the run every whirl radius changed by less than 1e-3 of "
            "the largest and no ball moved faster than 1e-3 rad/s"
        ),
    }
    #: Missing where: a response built without them (their defaults, NaN).
    MISSING: ClassVar[frozenset[str]] = frozenset({"omega", "h", "rho_inf"})

    t: NDArray
    q: NDArray
    v: NDArray
    amplitudes: dict[str, NDArray]
    extremes: dict[str, NDArray]
    ball_angles: NDArray
    settled: bool
    omega: float = math.nan
    profile: SpeedProfile | None = None
    h: float = math.nan
    rho_inf: float = math.nan
    balls: bool = True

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
        return target_function_mm2({k: a[-1] for k, a in self.amplitudes.items()})

    def _dict(self) -> dict:
        profile = self.profile
        return {
            "omega": self.omega,
            "profile": None
            if profile is None
            else {"times": profile.times, "speeds": profile.speeds},
            "t_end": float(self.t[-1]),
            "h": self.h,
            "rho_inf": self.rho_inf,
            "balls": self.balls,
            "converged": self.converged,
            "target_function_mm2": self.target_function_mm2,
            "settled": self.settled,
        }

    def columns(self) -> Table:
        """:func:`response_table` of this run: t (s); every station's whirl radius (m);
        the ball angles phi11.. (rad, from the first unbalance, continuous over time from
        (-π, π] at the start); each station's extremes since the previous sample,
        ``rs1_min``, ``rs1_max``, .. (m)."""
        angles = np.unwrap(self.ball_angles.reshape(self.t.size, -1), axis=0)
        per = self.ball_angles.shape[2] if self.ball_angles.ndim == 3 else 1
        return response_table(self.t, [("", self.amplitudes, self.extremes)], angles, per)


def response_table(
    t: NDArray,
    runs: list[tuple[str, dict[str, NDArray], dict[str, NDArray]]],
    angles: NDArray,
    per: int,
) -> Table:
    """The table of one or more runs on the same times ``t`` (s): each run's station
    whirl radii (m) as columns named by the station and the run's suffix (``rs1``, or
    ``rs1_free`` for the run without balls), then the ball angles ``angles`` (samples,
    balls; rad) as phi11.. (``per`` balls per balancer), then each run's extremes
    ``rs1_min``, ``rs1_max`` (``rs1_free_min``, ..)."""
    table: Table = {"t": t}
    for suffix, amplitudes, _ in runs:
        table.update({k + suffix: a for k, a in amplitudes.items()})
    for j in range(angles.shape[1]):
        table[ball_column(j // per, j % per)] = angles[:, j]
    for suffix, amplitudes, extremes in runs:
        for k in amplitudes:
            table[f"{k}{suffix}_min"] = extremes[k][:, 0]
            table[f"{k}{suffix}_max"] = extremes[k][:, 1]
    return table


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


#: Most steps and most samples of one time response (100 s of computing at about 1 µs a
#: step; about 1 GB of samples for the largest rotors).
MAX_STEPS, MAX_SAMPLES = 10**8, 2 * 10**6


def _steps(t_end: float, h: float, sample: float) -> tuple[int, int]:
    """Steps per sample k and samples n of a response to ``t_end`` (s) with steps of at
    most ``h`` (s) and a sample every ``sample`` s (k steps of t_end / (k n) each), checked
    together: positive, sample at most t_end, at most :data:`MAX_STEPS` steps and
    :data:`MAX_SAMPLES` samples."""
    for name, value in (("t_end", t_end), ("h", h), ("sample", sample)):
        number = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a time > 0 s (got {value!r})")
    if sample > t_end:
        raise ParameterError(f"sample ({sample:g} s) must not exceed t_end ({t_end:g} s)")
    if t_end / h > MAX_STEPS or t_end / sample > MAX_SAMPLES:
        raise ParameterError(
            f"t_end / h = {t_end / h:.3g} steps and t_end / sample = {t_end / sample:.3g} "
            f"samples: a response takes at most {MAX_STEPS:.0e} steps and {MAX_SAMPLES:.0e} "
            "samples (a larger h or sample, or a shorter t_end)"
        )
    h = min(h, sample)  # a sample is a whole number of steps
    k = max(1, round(sample / h))
    return k, max(1, math.ceil(t_end / (h * k) - 1e-9))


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
    k, samples = _steps(t_end, h, sample)
    model = ShaftModel(params, balls=balls)
    q0, v0 = initial if initial is not None else initial_state(model)
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")
    speeds = (profile.times, profile.speeds) if profile is not None else ((0.0,), None)
    step = t_end / (k * samples)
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
    return ShaftResponse(
        t,
        q,
        v,
        amplitudes,
        extremes,
        angles,
        bool(steady),
        omega=params.omega,
        profile=profile,
        h=h,
        rho_inf=rho_inf,
        balls=balls,
    )


#: Suffix of the run without balls in the tables of :class:`ResponsePair`.
FREE = "_free"


def stream_pair(
    params: ShaftParams,
    t_end: float,
    *,
    sample: float | None = None,
    chunk: int = 100,
    cancelled: Callable[[], bool] | None = None,
) -> Iterator[Table]:
    """The responses with and without balls from Table 2, side by side on one time grid,
    in blocks of rows (:func:`response_table`; the run without balls suffixed
    :data:`FREE`) as they are computed: one row every ``sample`` s (default: 2000 rows over
    the run, at least one per :data:`SAMPLE`). The ball angles continue from block to
    block. Stops early when ``cancelled()`` returns True."""
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end must be > 0 s (got {t_end!r})")
    options = {
        "chunk": chunk,
        "cancelled": cancelled,
        "sample": sample if sample is not None else max(SAMPLE, t_end / 2000),
    }
    runs = zip(
        stream_response(params, t_end, balls=True, **options),
        stream_response(params, t_end, balls=False, **options),
        strict=False,  # a cancelled pair may stop one block apart
    )
    last = None  # the previous block's last angles, to continue them without jumps
    for part, free in runs:
        phi = part.ball_angles.reshape(part.t.size, -1)
        phi = np.unwrap(phi if last is None else np.vstack([last, phi]), axis=0)
        phi = phi if last is None else phi[1:]
        last = phi[-1]
        yield response_table(
            part.t,
            [("", part.amplitudes, part.extremes), (FREE, free.amplitudes, free.extremes)],
            phi,
            params.balls_per_balancer,
        )


def pair_columns(params: ShaftParams) -> list[str]:
    """The columns of :func:`stream_pair` for these parameters (before any row exists)."""
    stations = list(params.stations())
    empty = {k: np.zeros(0) for k in stations}
    bands = {k: np.zeros((0, 2)) for k in stations}
    angles = np.zeros((0, params.balancers * params.balls_per_balancer))
    runs = [("", empty, bands), (FREE, empty, bands)]
    return list(response_table(np.zeros(0), runs, angles, params.balls_per_balancer))


def concat_tables(tables: Iterator[Table] | list[Table]) -> Table:
    """Blocks of rows with the same columns, as one table."""
    tables = list(tables)
    return {key: np.concatenate([np.asarray(t[key]) for t in tables]) for key in tables[0]}


@dataclass(frozen=True)
class ResponsePair(Result):
    """The responses with and without balls, side by side (:func:`compare_responses`):
    ``table`` (:func:`response_table`; the run without balls suffixed :data:`FREE`) of the
    ``stations`` (rs1, rs2, rb1.., rim1..)."""

    FIELDS: ClassVar[dict[str, str]] = {
        "t_end": "time the runs ended, s",
        "amplitudes": "station whirl radii at the end with balls, m",
        "amplitudes_without_balls": "station whirl radii at the end without balls, m",
        "target_function_mm2": "rs1² + rb1² + rim1² at the end with balls, mm²",
        "target_function_without_balls_mm2": "the same without balls, mm²",
    }

    table: Table
    stations: tuple[str, ...]

    def _dict(self) -> dict:
        stations = {k: self.table[k][-1] for k in self.stations}
        free = {k: self.table[k + FREE][-1] for k in self.stations}
        return {
            "t_end": self.table["t"][-1],
            "amplitudes": stations,
            "amplitudes_without_balls": free,
            "target_function_mm2": target_function_mm2(stations),
            "target_function_without_balls_mm2": target_function_mm2(free),
        }

    def columns(self) -> Table:
        """The table, as :func:`response_table` describes it."""
        return self.table


def compare_responses(
    params: ShaftParams, t_end: float, *, sample: float | None = None
) -> ResponsePair:
    """:func:`stream_pair` to ``t_end`` (s), whole."""
    table = concat_tables(stream_pair(params, t_end, sample=sample, chunk=500))
    stations = list(params.stations())
    return ResponsePair(table, tuple(stations))


#: Default tolerance of the rest criterion of :func:`simulate_to_rest` (dimensionless).
REST_TOL = 1e-6
#: Steps per period 2π/Ω of the fastest resolved rotating-frame motion (:func:`rest_scales`).
_STEPS_PER_PERIOD = 24
#: Steps between two samples of the rest criterion: four samples per period 2π/Ω.
_STRIDE = 6
#: Decay times 1/σ of the slowest motion in the default maximum time.
_DECAYS = 300.0
#: Bounds of the default maximum time, in revolutions 2π/ω.
_REVOLUTIONS = (100.0, 2e4)
#: Floor of the whirl scale of the rest criterion, relative to the rotor's offset scale e.
_FLOOR = 1e-3
#: Halvings of the step at one sample before a run to rest gives up (:class:`_Segments`).
_RETRIES = 3


@dataclass(frozen=True)
class RestScales:
    """Step, sampling, window and time limit of :func:`simulate_to_rest` for one rotor.

    ``h`` (s) the step (in a run: the one it used, the largest not above the one asked
    for that fits a whole number of samples into ``max_time``; after a restart the steps
    fit the time left), ``stride`` the steps between two samples of the rest criterion,
    ``window`` (s) how long the criterion must hold, ``max_time`` (s) where the run stops
    if it does not come to rest; ``floor`` (m) the smallest whirl scale of the criterion;
    ``resolved`` (rad/s) the fastest rotating-frame frequency Ω that the step resolves;
    ``decay`` (1/s) the estimate σ of the slowest decay rate. Formulae: :func:`rest_scales`.
    """

    h: float
    stride: int
    window: float
    max_time: float
    floor: float
    resolved: float
    decay: float


@dataclass(frozen=True)
class RestResponse(Result):
    """The end of a run of :func:`simulate_to_rest`.

    ``settled``: the rest criterion held over the whole window, beside an equilibrium that
    is not unstable; then ``t_rest`` (s) is the sample where it began to hold and ``t`` the
    first sample a window or more after it; otherwise ``t_rest`` is None, ``t`` (s) where
    the run stopped and ``reason`` says why. ``growth`` (1/s): max Re λ of the equilibrium
    that Newton's method finds from the state at ``t`` (None when it finds none, or the
    run did not come to rest). ``q``, ``v``: the state at ``t`` (SI); ``measure``: the rest
    measure there (:func:`rest_measure`, ≤ ``tol`` when settled); ``restarts``: how often the
    integration started again after Newton's method had failed; ``amplitudes`` (m) the
    station whirl radii and ``ball_angles`` (rad, from the first unbalance, per balancer)
    at ``t``; ``scales`` as used; ``tol`` the criterion's tolerance.
    """

    settled: bool
    t_rest: float | None
    t: float
    q: NDArray
    v: NDArray
    measure: float
    reason: str | None
    restarts: int
    amplitudes: dict[str, float]
    ball_angles: list[list[float]]
    scales: RestScales
    tol: float
    growth: float | None = None

    FIELDS: ClassVar[dict[str, str]] = {
        "settled": "whether the state came to rest in the rotating frame",
        "t_rest": "time from which the rest criterion held, s (null: not at rest)",
        "t": "time the run ended, s",
        "measure": "the rest measure at the end (at most tol when settled)",
        "tol": "tolerance of the rest criterion",
        "reason": "why the run did not come to rest (null when it did)",
        "growth": (
            "max Re λ of the equilibrium beside the resting state, 1/s (null: none found, "
            "or not at rest)"
        ),
        "restarts": "how often the integration restarted after Newton's method failed",
        "amplitudes": "station whirl radii at the end, m",
        "ball_angles": "ball angles at the end, rad per balancer, from the first unbalance",
        "target_function_mm2": "rs1² + rb1² + rim1² at the end, mm²",
        "scales": (
            "step h (s), stride, window (s), max_time (s), floor (m), resolved (rad/s), decay (1/s)"
        ),
    }

    @property
    def target_function_mm2(self) -> float:
        """rs1² + rb1² + rim1² at the end, mm² (paper 000)."""
        return target_function_mm2(self.amplitudes)

    def _dict(self) -> dict:
        return {
            **{k: getattr(self, k) for k in ("settled", "t_rest", "t", "measure", "tol")},
            **{k: getattr(self, k) for k in ("reason", "growth", "restarts", "amplitudes")},
            "ball_angles": self.ball_angles,
            "target_function_mm2": self.target_function_mm2,
            "scales": dataclasses.asdict(self.scales),
        }

    def columns(self) -> Table:
        """One row: settled (0/1), t_rest and t (s), the station whirl radii (m) and the
        ball angles phi11.. (rad) at the end."""
        table: Table = {"settled": [int(self.settled)], "t_rest": [self.t_rest], "t": [self.t]}
        table.update({k: [a] for k, a in self.amplitudes.items()})
        for j, balls in enumerate(self.ball_angles):
            table.update({ball_column(j, k): [phi] for k, phi in enumerate(balls)})
        return table


def _total_mass(model: ShaftModel) -> float:
    """M: every point mass of the model (supports, disks, balls, unbalances), kg."""
    return float(sum(pt.mass for pt in model.points))


def _shaft_decay(params: ShaftParams, resolved: float) -> float:
    """σ_s (1/s): the slowest decay rate of the shaft without balls, -max Re λ of its
    linearisation about the straight shaft in the rotating frame over the modes whose
    frequency |Im λ| is at most ``resolved`` (rad/s); 0 if one of them does not decay."""
    model = ShaftModel(params, balls=False)
    d = model.ndof
    zero = np.zeros((d, d))
    K = jacobian(lambda q: model.residual(q, zero, zero), np.zeros(d))
    C = jacobian(lambda v: model.residual(zero, v, zero), np.zeros(d))
    M = model.mass_matrix(np.zeros((1, d)))[0]
    A = np.block([[zero, np.eye(d)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    return max(0.0, -float(np.max(lam.real[np.abs(lam.imag) <= resolved], initial=-np.inf)))


def rest_scales(params: ShaftParams, *, balls: bool = True) -> RestScales:
    r"""The default step, sampling, window and maximum time of :func:`simulate_to_rest`,
    all from the rotor's own time scales (never fixed seconds).

    With the speed ω (rad/s), the natural frequencies at rest :math:`\omega_k` (rad/s,
    :func:`~autobalancer.shaft.modal.natural_frequencies`, with the balls' mass when
    they are modelled), the lowest :math:`\omega_1`:

    * **Step.** A mode of natural frequency :math:`\omega_k` whirls at
      :math:`|\omega_k \mp \omega|` in the rotating frame, at most :math:`\omega_k + \omega`,
      and the balls turn on their races at up to ω. The step resolves ω and the first
      pair of modes always, and every mode up to twice the speed (higher ones respond
      nearly statically; generalized-α with ρ∞ < 1 damps their ringing):

      .. math:: \Omega = \omega + \max\big(\{\omega_1\} \cup \{\omega_k \le 2\omega\}\big),
          \qquad h = \frac{2\pi}{24\,\Omega}\ \mathrm{s} \quad (\Omega h = 0.26),

      so the phase error of these motions is below 1 % per period and their algorithmic
      damping negligible. The rest criterion is sampled every 6 steps (4 samples per
      period 2π/Ω).
    * **Decay rates.** :math:`\sigma_s` (1/s), the slowest decay rate of the shaft
      without balls: -max Re λ of its linearisation about the straight shaft in the
      rotating frame, over the modes that the step resolves (:math:`|\mathrm{Im}\,\lambda|
      \le \Omega`; the integrator damps the others, such as light masses ringing on a
      stiff shaft, which the model damps little or not at all). For the balls of
      balancer j (mass :math:`m_j`, race radius :math:`\rho_j`, drag :math:`D_j`), with
      the total mass M (kg) of all point masses:
      the drag time :math:`\tau_j = m_j\rho_j^2/D_j` (s) and the mass ratio
      :math:`\mu_j = m_j/M`. A ball displaced from rest feels the restoring torque of the
      whirl it causes, :math:`k_j \approx \mu_j m_j \rho_j^2 \omega^2` (N m; far above the
      critical speeds the rotor turns about its centre of mass); it oscillates at
      :math:`\omega\sqrt{\mu_j}` and decays at the drag rate :math:`1/(2\tau_j)` when the
      drag is light, and creeps at :math:`k_j/D_j = \mu_j\omega^2\tau_j` when it is heavy:

      .. math:: \sigma_j = \min\big(1/(2\tau_j),\ \mu_j\omega^2\tau_j\big), \qquad
          \sigma = \min(\sigma_s, \sigma_j) \quad (1/\mathrm{s};\ 0 \text{ when } D_j = 0).

    * **Maximum time.** 300 decay times of the slowest motion, between 100 and 20 000
      revolutions:
      :math:`T_\max = \mathrm{clip}(300/\sigma,\ 100\cdot2\pi/\omega,\
      2\cdot10^4\cdot2\pi/\omega)` (s). A start far from rest needs about
      :math:`\ln 10^6 \approx 14` decay times to reach the default tolerance, but σ is
      only an estimate: the runs of the rotor family of the tests (tests/rotor_family.py)
      came to rest at σt = 23 (median), 145 (90 %) and 242 at most (balls creeping along a
      near-continuum of equilibria, transients that pass an unstable one), while a run
      that cannot come to rest (a limit cycle) costs all of it.
    * **Window.** Four revolutions, two periods of the first mode and one period of the
      balls' oscillation about their rest angles:
      :math:`W = \max(4\cdot2\pi/\omega,\ 2\cdot2\pi/\omega_1,\ 2\pi/(\omega\sqrt{\min_j\mu_j}))`
      (s), at most half of :math:`T_\max`.
    * **Floor of the whirl scale** (m): :math:`r_0 = 10^{-3} e` with
      :math:`e = \sum_p m_p r_p / M` the mass-weighted offset of all point masses from the
      axis (unbalances, disk eccentricities, balls), the whirl of the free rotor far above
      its critical speeds (:math:`10^{-12} L` if nothing is off the axis).

    Every quantity is a pure number times a time (length) scale of the rotor, so a rotor
    with all masses, lengths and times scaled gets the same scales in units of 1/ω.
    """
    model = ShaftModel(params, balls=balls)
    omega = params.omega
    revolution = 2 * math.pi / omega
    freqs = natural_frequencies(params, balls=balls)
    w1 = float(freqs[0])
    resolved = omega + max(w1, float(np.max(freqs[freqs <= 2 * omega], initial=0.0)))
    h = 2 * math.pi / (_STEPS_PER_PERIOD * resolved)
    total = _total_mass(model)
    sigma = _shaft_decay(params, resolved)
    window = max(4 * revolution, 2 * 2 * math.pi / w1)
    if model.n_balls:
        for m, rho, D in zip(
            params.ball_mass, params.race_radius, params.ball_damping, strict=True
        ):
            mu = m / total
            tau = m * rho**2 / D if D > 0 else math.inf
            sigma = min(sigma, 1 / (2 * tau), mu * omega**2 * tau)
            window = max(window, revolution / math.sqrt(mu))
    lo, hi = (n * revolution for n in _REVOLUTIONS)
    max_time = hi if sigma <= 0 else min(max(_DECAYS / sigma, lo), hi)
    window = min(window, 0.5 * max_time)
    offset = mass_centre_offset(model)
    floor = _FLOOR * offset if offset > 0 else 1e-12 * params.shaft_length
    return RestScales(h, _STRIDE, window, max_time, floor, resolved, sigma)


def rest_measure(model: ShaftModel, x: NDArray, v: NDArray, floor: float) -> NDArray:
    r"""How far states (B, ndof) are from rest in the rotating frame, dimensionless (B,).

    The larger of the balls' rates relative to the speed ω and the shaft's rates relative
    to ω times its current whirl scale:

    .. math:: \max\Big(\frac{\max_l|\dot\varphi_l|}{\omega},\
        \frac{\max(\max_k|\dot u_k|,\ \max_j R_j|\dot s_j|)}
        {\omega\,\max(\max_k|u_k|,\ \max_j R_j|s_j|,\ r_0)}\Big),

    with :math:`u_k` (m) the deflection (x, y) of node k, :math:`s_j` the slopes of disk j
    and :math:`R_j` (m) its radius (:math:`R_j\dot s_j`: the axial speed of its rim), and
    the floor :math:`r_0` = ``floor`` (m) for a whirl that vanishes.
    """
    p = model.params
    m = model.plane
    beam = model.layout.beam
    nodes = beam.deflection_map
    disks = beam.slope_map[[d.node for d in model.disks]]
    radius = np.array([d.radius for d in model.disks])

    def radii(y: NDArray) -> tuple[NDArray, NDArray]:
        u = np.hypot(y[:, :m] @ nodes.T, y[:, m : 2 * m] @ nodes.T).max(axis=1)
        s = radius * np.hypot(y[:, :m] @ disks.T, y[:, m : 2 * m] @ disks.T)
        return u, s.max(axis=1, initial=0.0)

    u, s = radii(x)
    du, ds = radii(v)
    shaft = np.maximum(du, ds) / (p.omega * np.maximum(np.maximum(u, s), floor))
    if not model.n_balls:
        return shaft
    return np.maximum(shaft, np.abs(v[:, model.ball_slice()]).max(axis=1) / p.omega)


class _Segments:
    """The samples of a run to rest, in chunks ``(t, x, v)`` from ``(q, v)`` at t = 0 to
    ``max_time`` (one sample every ``stride`` steps of ``h``; the first chunk also holds
    t = 0).

    When Newton's method fails, the integration starts again from the last sample (its
    acceleration solved afresh): at the step ``h`` if the failing segment had got beyond
    that sample, else at half the step of the failed attempt (keeping the sample
    interval). ``restarts`` counts these. After :data:`_RETRIES` halvings at one sample
    the iteration raises the last :class:`ConvergenceError`.
    """

    def __init__(
        self, model: ShaftModel, q: NDArray, v: NDArray, scales: RestScales, rho_inf: float
    ) -> None:
        self.model, self.q, self.v, self.scales, self.rho_inf = model, q, v, scales, rho_inf
        self.restarts = 0

    def __iter__(self) -> Iterator[tuple[NDArray, NDArray, NDArray]]:
        scales = self.scales
        q, v, t0, level = self.q, self.v, 0.0, 0
        chunk = max(16, math.ceil(scales.window / (4 * scales.stride * scales.h)))
        while True:
            progress = False
            try:
                for part in stream(
                    system(self.model),
                    q,
                    v,
                    scales.max_time - t0,
                    scales.h / 2**level,
                    method=GeneralizedAlpha(self.rho_inf),
                    stride=scales.stride * 2**level,
                    chunk=chunk,
                ):
                    keep = slice(1 if t0 > 0 and not progress else 0, None)  # not the restart
                    t, x, w = t0 + part.t[keep], part.x[keep], part.v[keep]
                    progress = True
                    yield t, x, w
                    q, v, last = x[-1], w[-1], float(t[-1])
                return
            except ConvergenceError:
                self.restarts += 1
                level = 0 if progress else level + 1
                if level > _RETRIES:
                    raise
                if progress:
                    t0 = last


def simulate_to_rest(
    params: ShaftParams,
    *,
    initial: tuple[NDArray, NDArray] | None = None,
    balls: bool = True,
    tol: float = REST_TOL,
    h: float | None = None,
    window: float | None = None,
    max_time: float | None = None,
    rho_inf: float = RHO_INF,
) -> RestResponse:
    r"""Integrate at the constant ω from ``initial`` (default: Table 2, :func:`initial_state`)
    until the state is at rest in the rotating frame, or until ``max_time`` (s).

    At rest: the rest measure (:func:`rest_measure`: ball rates :math:`|\dot\varphi|`
    relative to ω, deflection and tilt rates relative to ω times the current whirl scale,
    with the floor :math:`r_0`) stays at most ``tol`` at every sample over ``window`` (s).
    The run stops at the end of that window; ``t_rest`` is its first sample. The state is
    then within about ``tol`` ω/σ (relative to its scales) of an equilibrium whose slowest
    decay rate is σ. An equilibrium reached so is exact whatever the step (at rest every
    step's residual is the static one, :math:`R(q, 0, 0) = 0`); the step decides which one
    the run reaches, so the default resolves the rotating-frame motions of ω and the first
    modes.

    Defaults of ``h`` (s), ``window`` (s) and ``max_time`` (s): :func:`rest_scales`; the
    steps shrink a little so that a whole number of samples fits ``max_time``. The
    integration is :func:`~autobalancer.numerics.generalized_alpha.stream` of the compiled
    equations in segments: one from the start, checked chunk by chunk as it comes, and,
    where Newton's method fails (as it can at rounding level for very stiff shafts), a
    new one from the last sample (``restarts`` counts them), with the step halved where
    it fails again there (three times at most). The state returned is the sample at the
    end of the window, whatever the chunks. A run that does not come to rest says why in
    ``reason`` (still moving at ``max_time``, with its rest measure, or Newton's method
    failed); ``q``, ``v`` are then the last sample.
    """
    if not (np.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be > 0 (got {tol!r})")
    model = ShaftModel(params, balls=balls)
    default = rest_scales(params, balls=balls)
    h = default.h if h is None else h
    window = default.window if window is None else window
    max_time = default.max_time if max_time is None else max_time
    for name, value in (("h", h), ("window", window)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be > 0 s (got {value!r})")
    if not (np.isfinite(max_time) and max_time > window):
        raise ParameterError(
            f"max_time must exceed the window of {window:.6g} s (got {max_time!r})"
        )
    samples = math.ceil(max_time / (h * default.stride) - 1e-9)  # as stream() fits the steps
    h = max_time / (samples * default.stride)
    scales = RestScales(
        h, default.stride, window, max_time, default.floor, default.resolved, default.decay
    )
    q0, v0 = initial if initial is not None else initial_state(model)
    q0, v0 = np.array(q0, dtype=float), np.array(v0, dtype=float)
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")

    def end(
        t: float,
        x: NDArray,
        v: NDArray,
        measure: float,
        t_rest: float | None,
        reason: str | None,
        growth: float | None = None,
    ) -> RestResponse:
        return RestResponse(
            settled=reason is None,
            t_rest=t_rest,
            t=float(t),
            q=x.copy(),
            v=v.copy(),
            measure=float(measure),
            reason=reason,
            restarts=segments.restarts,
            amplitudes={k: float(r[0]) for k, r in station_whirl(model, x[None]).items()},
            ball_angles=ball_angle_rows(model, x[None])[0].tolist(),
            scales=scales,
            tol=tol,
            growth=growth,
        )

    since: float | None = None  # since when the criterion has held; None: it does not
    # the last time a window of rest was refused because the equilibrium beside it is
    # unstable, and that equilibrium's growth rate (1/s)
    refused: tuple[float, float] | None = None
    segments = _Segments(model, q0, v0, scales, rho_inf)
    last = (0.0, q0, v0, float(rest_measure(model, q0[None], v0[None], scales.floor)[0]))
    try:
        for t, x, v in segments:
            measure = rest_measure(model, x, v, scales.floor)
            still = measure <= tol
            # the first sample of the run of still samples that each sample belongs to
            moving = np.maximum.accumulate(np.where(still, -1, np.arange(t.size)))
            carried = t[0] if since is None else since
            start = np.where(moving >= 0, t[np.minimum(moving + 1, t.size - 1)], carried)
            while True:
                if refused is not None:  # a new window from the refusal on
                    start = np.maximum(start, refused[0])
                done = still & (t - start >= scales.window * (1 - 1e-12))
                if not done.any():
                    break
                i = int(np.argmax(done))
                growth, stable = _beside(model, x[i])
                if stable:
                    return end(t[i], x[i], v[i], measure[i], float(start[i]), None, growth)
                refused = (float(t[i]), growth)
            since = float(start[-1]) if still[-1] else None
            last = (float(t[-1]), x[-1], v[-1], float(measure[-1]))
    except ConvergenceError as error:
        failed = f"integration failed (Newton's method failed {segments.restarts} times): {error}"
        return end(*last, None, failed)
    revolutions = scales.max_time * params.omega / (2 * math.pi)
    state = (
        f"rest measure {last[3]:.3g} > tol {tol:.3g}"
        if since is None
        else f"at rest only since t = {since:.6g} s, less than the window {scales.window:.6g} s"
    )
    if refused is not None:
        state += (
            f"; still at t = {refused[0]:.6g} s, but beside an unstable equilibrium "
            f"(max Re λ = {refused[1]:.3g} 1/s), so not at rest"
        )
    return end(
        *last,
        None,
        f"not at rest by max_time = {scales.max_time:.6g} s ({revolutions:.6g} revolutions): "
        + state,
    )


def _beside(model: ShaftModel, x: NDArray) -> tuple[float | None, bool]:
    """(growth, not unstable) of the equilibrium beside a still state ``x``: Newton's
    method from x, then max Re λ (1/s) of its linearisation and the stability rule of
    :mod:`autobalancer.numerics.stability`. A state still by the rest measure may only be
    creeping past a saddle whose slowest motions are far slower than the measure can see
    (a growth rate σ leaves the rates at about σ times the distance), so a window of rest
    counts only beside an equilibrium that is not unstable. Where Newton's method finds
    none (growth None), the rest measure decides alone."""
    solved = newton(model, x[None])
    if not solved.converged[0]:
        return None, True
    growth, stable = growth_and_stability(eigenvalues(*linearise(model, solved.q)))
    return float(growth[0]), bool(stable[0])
