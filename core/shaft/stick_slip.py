r"""Stick-slip time responses of the flexible shaft with Coulomb friction on its balls.

Every ball of balancer j rubs on its race with the coefficient :math:`\mu_j` (the argument
``mu``, one value or one per balancer; not a parameter of the rotor, as in
:mod:`autobalancer.shaft.friction_set`): the friction torque on its angle φ is

.. math:: \tau \in -\mu_j\rho_j|N|\,\mathrm{Sign}(\dot\varphi),

with N the race's normal force from the ball's own equation of motion
(:func:`~autobalancer.shaft.friction_stepping.normal_forces`: minus the ball's mass times
its absolute acceleration along the race's in-plane radius, of the model's exact
kinematics on the tilting, whirling race). The fluid drag D of the parameters stays beside
it (``drag=False`` removes it). The time stepping is the nonsmooth generalized-α scheme of
:mod:`autobalancer.shaft.friction_stepping` (docs/shaft-friction.md says which and why).

:func:`simulate_stick_slip` runs one start until the balls rest; :func:`stick_slip_runs`
runs many random starts (in parallel: :func:`autobalancer.parallel.map_pieces`).

At rest
-------
With the step h, the sample stride, the window W and the whirl floor of
:func:`~autobalancer.shaft.response.rest_scales` (the rotor's own time scales), a run is at
rest at a sample t when

1. every ball with friction has been held at every step since a time :math:`t_s` with
   :math:`t - t_s \ge` ``hold`` (default: W): stuck (exactly φ' = 0 in the integrator),
   or pressed against its friction limit and creeping at most
   :data:`~autobalancer.shaft.friction_stepping.CREEP_RATE` ω (1e-6), which a ball that
   comes to rest on the boundary of the equilibrium set does for ever, ever more slowly
   (its rate decays to round-off, 1e-14 ω, and it never sticks in finite time), and
2. the rest measure (:func:`~autobalancer.shaft.response.rest_measure`: the shaft's rates
   relative to ω times its whirl, the rates of the balls without friction relative to ω)
   has stayed at most ``tol`` over the last window W: the whirl is steady. The default
   ``tol`` is :data:`STICK_TOL` (1e-3) with friction: every ball is then held exactly
   (the integrator's φ' = 0) and its angle final, the whirl within about 1e-3 of its
   steady value; a remaining transient that small can break loose only a ball within
   about as much of its friction limit (``friction_ratio`` says how close the held balls
   are). Without friction it is :data:`~autobalancer.shaft.response.REST_TOL`.

With μ = 0 everywhere no ball sticks, condition 1 is void, and the rule is
:func:`~autobalancer.shaft.response.simulate_to_rest`'s (with its check that the
equilibrium beside the still state is not unstable): the run is the fluid-drag model's to
the last bit. The **settle time** is :math:`t_s` (with μ = 0: the start of the still
window). A run still moving at the cap ``t_max`` (default below) says how: ``rolling``
(some ball turned a full turn or more relative to the rotor over the last window),
``slipping`` (balls moving, less than that), ``settling`` (every ball stuck, the whirl not
yet steady) or ``failed`` (Newton's method or the impulse problem failed).

**Maximum time.** :math:`T_\max = \mathrm{clip}(300/\sigma,\ 100\cdot2\pi/\omega,\
2\cdot10^4\cdot2\pi/\omega)` as in :func:`~autobalancer.shaft.response.rest_scales`, with
the slowest rate :math:`\sigma = \min(\sigma_s, \min_j\max(\sigma_{D,j}, \mu_j\omega))`:
the shaft's decay :math:`\sigma_s`, and per balancer the faster of the drag's rate and the
friction's (a ball slipping at a speed of order ω relative to the rotor is braked by
:math:`\mu_j\omega^2` and stops within :math:`1/(\mu_j\omega)`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError, ParameterError
from autobalancer.naming import ball_column, target_function_mm2
from autobalancer.numerics.generalized_alpha import GeneralizedAlpha
from autobalancer.parallel import check_workers, map_pieces
from autobalancer.parameters import check_integer
from autobalancer.results import Result, Table
from autobalancer.shaft import compiled, friction_stepping
from autobalancer.shaft.equilibria import ball_angle_rows, station_whirl
from autobalancer.shaft.friction_set import _mu, _target_without, holds
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import mass_centre_offset
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import (
    MAX_SAMPLES,
    MAX_STEPS,
    REST_TOL,
    RHO_INF,
    _beside,
    _shaft_decay,
    initial_state,
    rest_measure,
    rest_scales,
)

__all__ = [
    "FRICTION_RHO_INF",
    "MAX_RUNS",
    "STICK_TOL",
    "ShaftStickSlip",
    "ShaftStickSlipRuns",
    "random_starts",
    "simulate_stick_slip",
    "stick_slip_runs",
]

#: Most runs of one Monte Carlo call.
MAX_RUNS = 100_000
#: Pieces per worker process of a Monte Carlo call (a worker that finishes takes the next).
PIECES_PER_WORKER = 8
#: Default tolerance of the rest measure with friction (without: REST_TOL, as
#: simulate_to_rest): every ball is then held exactly, and the whirl within about this
#: fraction of its steady value (module docstring).
STICK_TOL = 1e-3
#: Default spectral radius at infinity of the generalized-α steps with friction (without:
#: RHO_INF, as simulate_to_rest). The friction impulse reaches the smooth step one step
#: late (friction_stepping), and with the weak damping of ρ∞ = 0.9 that lag made the
#: lightly damped modes above the resolved ones grow under held balls at some steps, until
#: the balls chattered (stuck and slipping by turns) and ratcheted away from where they
#: rested (docs/shaft-friction.md, "Chatter"); ρ∞ = 0.8 damps them, at a small cost in
#: accuracy at the stick-slip events (first order there either way).
FRICTION_RHO_INF = 0.8
#: Default whirl of the random starts, relative to the rotor's mass-centre offset e.
WHIRL = 1e-2
#: Most Newton iterations per step (as generalized_alpha.stream).
_MAX_ITER = 12
#: Newton's tolerance relative to the change of the acceleration over a step (as stream).
_NEWTON_TOL = 1e-2
#: Halvings of the step before a run with friction that the step does not resolve gives
#: up (:func:`_resolved_run`; as simulate_to_rest's restarts).
_RETRIES = 3
#: Largest friction ratio (full statics) of a resting state that counts as held: beyond
#: it, friction could not hold the balls where the run stopped, a blow-up of an unresolved
#: step that came to a stop (a resting whirl of 1e100 m was seen).
_HELD_RATIO = 1.01
#: Bounds of the default maximum time, revolutions; decay times in it (as rest_scales).
_REVOLUTIONS, _DECAYS = (100.0, 2e4), 300.0


def _fingerprint() -> str:
    """A hash of the sources the compiled loop inlines (numba's cache does not see them)."""
    from autobalancer.friction import compiled as planar
    from autobalancer.numerics import complex_step

    modules = (friction_stepping, compiled, planar, complex_step)
    return hashlib.sha256("".join(inspect.getsource(m) for m in modules).encode()).hexdigest()


def _compiled_advance(fingerprint: str):
    import numba

    @numba.njit(cache=True, nogil=True)
    def advance(
        data, fric, state, inverse, minv, scalars, anchor, held, first, steps, stride, h, co
    ):
        assert fingerprint
        return friction_stepping.advance_steps(
            data, fric, state, inverse, minv, scalars, anchor, held, first, steps, stride, h, co,
            _NEWTON_TOL, _MAX_ITER,
        )  # fmt: skip

    return advance


_advance = _compiled_advance(_fingerprint())


@dataclass(frozen=True)
class ShaftStickSlip(Result):
    """The end of one stick-slip run of :func:`simulate_stick_slip` (module docstring).

    ``settled``; ``state`` (``rest``, ``rolling``, ``slipping``, ``settling`` or
    ``failed``) and ``reason`` (None at rest); ``settle_time`` (s, NaN when not at rest);
    ``t`` (s) where the run ended with the state ``q``, ``v`` (SI); ``stuck`` per ball;
    ``ball_angles`` (rad per balancer, from the first unbalance) and the station whirl
    radii ``amplitudes`` (m) there; ``target_without_mm2`` the rotor's without balls;
    ``in_set``: :func:`~autobalancer.shaft.friction_set.holds` at the resting angles;
    ``friction_ratio``: the largest ratio, over the balls with friction, of the torque
    that holds a ball at the end state (the full static equations) to its friction bound
    μρ|N| (≤ 1: held exactly; NaN without friction); ``series`` (t, q, v, stuck) when
    recorded.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "settled": "whether every ball came to rest and the whirl became steady",
        "state": "rest, rolling, slipping, settling (balls stuck, whirl not steady) or failed",
        "reason": "why the run is not at rest (null at rest)",
        "mu": "friction coefficient of the balls of each balancer",
        "drag": "whether the fluid drag D acts beside the friction",
        "settle_time": "time since when every ball has been at rest, s (null: not at rest)",
        "t": "time the run ended, s",
        "stuck": "whether each ball sticks at the end",
        "ball_angles": "ball angles at the end, rad per balancer, from the first unbalance",
        "amplitudes": "station whirl radii at the end, m",
        "target_function_mm2": "rs1² + rb1² + rim1² at the end, mm²",
        "target_without_mm2": "the target function of the rotor without balls, mm²",
        "in_set": "whether the angles at the end lie in the equilibrium set with friction",
        "friction_ratio": (
            "largest holding torque over friction bound of the balls with friction at the "
            "end (at most 1 when held; null without friction)"
        ),
        "measure": "the rest measure at the end",
        "h": "integration step, s",
        "window": "window of the rest test, s",
        "hold": "how long every ball must have stuck, s",
        "tol": "tolerance of the rest measure",
        "t_max": "cap on the simulated time, s",
    }
    MISSING: ClassVar[frozenset[str]] = frozenset({"settle_time", "friction_ratio"})

    settled: bool
    state: str
    reason: str | None
    mu: tuple[float, ...]
    drag: bool
    settle_time: float
    t: float
    q: NDArray
    v: NDArray
    stuck: NDArray
    ball_angles: list[list[float]]
    amplitudes: dict[str, float]
    target_without_mm2: float
    in_set: bool
    friction_ratio: float
    measure: float
    h: float
    window: float
    hold: float
    tol: float
    t_max: float
    series: Table | None = None

    @property
    def target_function_mm2(self) -> float:
        """rs1² + rb1² + rim1² at the end, mm² (paper 000)."""
        return target_function_mm2(self.amplitudes)

    def _dict(self) -> dict:
        keys = [k for k in self.FIELDS if k != "target_function_mm2"]
        out = {k: getattr(self, k) for k in keys}
        out["target_function_mm2"] = self.target_function_mm2
        out["mu"] = list(self.mu)
        return out

    def columns(self) -> Table:
        """The recorded time series (``record=True``): t (s), the station whirl radii
        (m), the ball angles phi11.. (rad from the first unbalance, continuous) and
        stuck11.. (0/1); without a record, one row of the end state."""
        if self.series is None:
            table: Table = {"settled": [int(self.settled)], "t": [self.t]}
            table["settle_time"] = [self.settle_time]
            table.update({k: [a] for k, a in self.amplitudes.items()})
            for j, balls in enumerate(self.ball_angles):
                table.update({ball_column(j, k): [phi] for k, phi in enumerate(balls)})
            return table
        return dict(self.series)


def _check_time(name: str, value) -> float:
    number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} must be a time > 0 s (got {value!r})")
    return float(value)


@dataclass(frozen=True)
class _Setup:
    """What every run of one rotor shares: the model, packed arrays, scales, options."""

    params: ShaftParams
    mus: tuple[float, ...]
    drag: bool
    h: float
    stride: int
    steps: int
    window: float
    hold: float
    tol: float
    t_max: float
    floor: float
    rho_inf: float

    @functools.cached_property
    def model(self) -> ShaftModel:
        return ShaftModel(self.params)

    @functools.cached_property
    def data(self):
        return compiled.pack(self.model)

    @functools.cached_property
    def fric(self):
        return friction_stepping.pack_friction(self.model, list(self.mus))


def _setup(
    params: ShaftParams,
    mu,
    *,
    drag: bool,
    tol: float | None,
    h: float | None,
    window: float | None,
    hold: float | None,
    t_max: float | None,
    rho_inf: float | None,
) -> _Setup:
    if not isinstance(params, ShaftParams):
        raise ParameterError(f"params must be ShaftParams (got {type(params).__name__})")
    if params.balancers < 1 or params.balls_per_balancer < 1:
        raise ParameterError("a stick-slip run needs at least one balancer with balls")
    mus = tuple(_mu(params, mu))
    if not isinstance(drag, bool | np.bool_):
        raise ParameterError(f"drag must be True or False (got {drag!r})")
    if tol is None:
        tol = STICK_TOL if any(m > 0 for m in mus) else REST_TOL
    number = isinstance(tol, numbers.Real) and not isinstance(tol, bool)
    if not (number and math.isfinite(tol) and 0 < tol < 1):
        raise ParameterError(f"tol must be a number between 0 and 1 (got {tol!r})")
    if rho_inf is None:
        rho_inf = FRICTION_RHO_INF if any(m > 0 for m in mus) else RHO_INF
    GeneralizedAlpha(rho_inf)  # checks rho_inf
    used = params if drag else params.replace(ball_damping=0.0)
    scales = rest_scales(used)
    h = scales.h if h is None else _check_time("h", h)
    window = scales.window if window is None else _check_time("window", window)
    hold = window if hold is None else _check_time("hold", hold)
    if t_max is None:
        omega = params.omega
        sigma = _shaft_decay(params, scales.resolved)
        total = float(sum(pt.mass for pt in ShaftModel(used).points))
        for m, rho, D, mu_j in zip(
            used.ball_mass, used.race_radius, used.ball_damping, mus, strict=True
        ):
            tau = m * rho**2 / D if D > 0 else math.inf
            drag_rate = min(1 / (2 * tau), m / total * omega**2 * tau) if D > 0 else 0.0
            sigma = min(sigma, max(drag_rate, mu_j * omega))
        revolution = 2 * math.pi / omega
        lo, hi = (n * revolution for n in _REVOLUTIONS)
        t_max = hi if sigma <= 0 else min(max(_DECAYS / sigma, lo), hi)
    else:
        t_max = _check_time("t_max", t_max)
    if not t_max > window:
        raise ParameterError(f"t_max must exceed the window of {window:.6g} s (got {t_max!r})")
    if t_max / h > MAX_STEPS:
        raise ParameterError(
            f"t_max / h = {t_max / h:.3g} steps: a run takes at most {MAX_STEPS:.0e} steps "
            "(a larger h or a shorter t_max)"
        )
    stride = scales.stride
    steps = stride * math.ceil(t_max / (h * stride) - 1e-9)
    return _Setup(
        used, mus, bool(drag), t_max / steps, stride, steps, window, hold, float(tol),
        t_max, scales.floor, float(rho_inf),
    )  # fmt: skip


def _start(setup: _Setup, initial) -> tuple[NDArray, NDArray]:
    model = setup.model
    q0, v0 = initial if initial is not None else initial_state(model)
    try:
        q0, v0 = np.array(q0, dtype=float), np.array(v0, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("initial must be two arrays (q, v) of numbers") from None
    if q0.shape != (model.ndof,) or v0.shape != (model.ndof,):
        raise ParameterError(f"initial state needs {model.ndof} coordinates (got {q0.shape})")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(v0))):
        raise ParameterError("initial state must be finite")
    return q0, v0


def _first(data, q0: NDArray, v0: NDArray, h: float, af: float, am: float, b: float):
    """The start's acceleration and inverse iteration matrix, as generalized_alpha.stream
    makes them, and the inverse mass matrix."""
    zero = np.zeros_like(q0)
    acc = np.linalg.solve(
        compiled.iteration_matrix(q0, v0, zero, 0.0, data, 0.0, 0.0),
        -compiled.residual(q0, v0, zero, 0.0, data),
    )
    kx = b * h * h * (1 - af) / (1 - am)
    inverse = np.linalg.inv(compiled.iteration_matrix(q0, v0, acc, 0.0, data, kx, 0.0))
    mass = np.linalg.inv(compiled.iteration_matrix(q0, v0, acc, 0.0, data, 0.0, 0.0))
    return acc, inverse, mass


def _run(setup: _Setup, q0: NDArray, v0: NDArray, record: bool = False) -> dict:
    """One run to rest or the cap (module docstring); a dict of its end."""
    model, data, fric = setup.model, setup.data, setup.fric
    method = GeneralizedAlpha(setup.rho_inf)
    am, af, g, b = method.alpha_m, method.alpha_f, method.gamma, method.beta
    co = (am, af, g, b)
    h, stride = setup.h, setup.stride
    zero = np.zeros_like(q0)
    # the start as generalized_alpha.stream makes it
    try:
        acc, inverse, minv = _first(data, q0, v0, h, af, am, b)
    except np.linalg.LinAlgError:
        raise ConvergenceError(
            "the mass matrix or the first iteration matrix is singular at the start "
            "(parameters beyond what the model computes)"
        ) from None
    state = np.stack([q0, v0, acc, acc, zero])
    scalars = np.array([0.9, 0.0, math.nan, 0.0])
    anchor = q0[fric.column].copy()
    held = np.zeros(fric.column.size, dtype=bool)
    chunk = stride * max(64, math.ceil(setup.window / (stride * h)))
    balls = fric.column
    frictional = fric.lever > 0
    since_run: float | None = None  # since when the rest measure has held (None: not now)
    refused: float | None = None
    t_last, x_last, v_last, since_last = 0.0, q0, v0, math.nan
    stuck_last = np.zeros(balls.size, dtype=bool)
    history = [(np.zeros(1), q0[None, balls])]  # ball angles over the last window
    kept: list[tuple] = []
    if record and setup.steps // stride > MAX_SAMPLES:
        raise ParameterError(
            f"a recorded run keeps at most {MAX_SAMPLES:.0e} samples "
            f"(got {setup.steps // stride}; a shorter t_max)"
        )
    done, failure = 0, None
    first = True
    end: dict | None = None
    while done < setup.steps:
        n = min(chunk, setup.steps - done)
        try:
            X, V, SINCE, STUCK, ok, impulse_failed = _advance(
                data, fric, state, inverse, minv, scalars, anchor, held, done, n, stride, h, co
            )
        except (ZeroDivisionError, np.linalg.LinAlgError):  # extreme inputs: an exact 0
            raise ConvergenceError(
                f"a stick-slip step met a singular matrix by t = {(done + n) * h:.6g} s: the "
                "parameters are beyond what the step resolves (values nearer their typical "
                "ranges, or a smaller h)"
            ) from None
        t = (done + stride * (1 + np.arange(ok // stride))) * h
        if first:
            t = np.concatenate([[0.0], t])
            X, V = np.vstack([q0, X]), np.vstack([v0, V])
            SINCE = np.concatenate([[math.nan], SINCE])
            STUCK = np.vstack([np.zeros((1, balls.size), dtype=bool), STUCK])
            first = False
        if record:
            kept.append((t, X, V, STUCK))
        if t.size:
            history.append((t, X[:, balls]))
            end = _rest(setup, model, t, X, V, SINCE, since_run, refused)
            since_run, refused = end.pop("since_run"), end.pop("refused")
            if end["settled"]:
                break
            t_last, x_last, v_last, stuck_last = float(t[-1]), X[-1], V[-1], STUCK[-1]
            since_last = float(SINCE[-1])
            cut = t_last - setup.window
            history = [(tt[tt >= cut], aa[tt >= cut]) for tt, aa in history if tt[-1] >= cut]
        if ok < n:
            what = "the friction impulse problem" if impulse_failed else "Newton's method"
            failure = f"{what} failed at t = {(done + ok + 1) * h:.6g} s"
            break
        done += n
    result: dict = {}
    if end is not None and end["settled"]:
        result = end
    else:
        measure = float(rest_measure(model, x_last[None], v_last[None], setup.floor)[0])
        moving = ~stuck_last & frictional
        if failure is not None:
            state_name, reason = "failed", failure
        else:
            th = np.concatenate([a for _, a in history])
            turned = np.abs(th[-1] - th[0]) if th.shape[0] > 1 else np.zeros(balls.size)
            if np.any(turned >= 2 * np.pi):
                state_name = "rolling"
            elif fric.active and (np.any(moving) or not t_last - since_last >= setup.window):
                state_name = "slipping"  # now, or within the last window
            else:
                state_name = "settling"
            revolutions = setup.t_max * setup.params.omega / (2 * math.pi)
            reason = (
                f"not at rest by t_max = {setup.t_max:.6g} s ({revolutions:.6g} revolutions): "
                f"{state_name}, {int(moving.sum())} of {int(frictional.sum())} balls with "
                f"friction slipping, rest measure {measure:.3g} (tol {setup.tol:.3g})"
            )
            if refused is not None:
                reason += f"; still at t = {refused:.6g} s beside an unstable equilibrium"
        result = {
            "settled": False,
            "state": state_name,
            "reason": reason,
            "settle_time": math.nan,
            "t": t_last,
            "q": x_last.copy(),
            "v": v_last.copy(),
            "stuck": stuck_last.copy(),
            "measure": measure,
        }
    if record:
        result["series"] = tuple(np.concatenate(c) for c in zip(*kept, strict=True))
    return result


def _rest(setup, model, t, X, V, SINCE, since_run, refused) -> dict:
    """The rest test (module docstring) on one chunk of samples, carrying since when the
    rest measure has held (``since_run``) and the time of the last refusal beside an
    unstable equilibrium (``refused``, only without friction)."""
    fric = setup.fric
    measure = rest_measure(model, X, V, setup.floor)
    still = measure <= setup.tol
    moving = np.maximum.accumulate(np.where(still, -1, np.arange(t.size)))
    carried = t[0] if since_run is None else since_run
    start = np.where(moving >= 0, t[np.minimum(moving + 1, t.size - 1)], carried)
    if fric.active:
        held = ~np.isnan(SINCE) & (t - np.nan_to_num(SINCE, nan=np.inf) >= setup.hold * (1 - 1e-12))
    else:
        held = np.ones(t.size, dtype=bool)
    while True:
        if refused is not None:
            start = np.maximum(start, refused)
        done = still & held & (t - start >= setup.window * (1 - 1e-12))
        if not done.any():
            break
        i = int(np.argmax(done))
        stable = True
        if not fric.active:
            _, stable = _beside(model, X[i])
        if stable:
            settle = float(SINCE[i]) if fric.active else float(start[i])
            stuck = np.zeros(fric.column.size, dtype=bool)
            stuck[fric.lever > 0] = True
            return {
                "settled": True,
                "state": "rest",
                "reason": None,
                "settle_time": settle,
                "t": float(t[i]),
                "q": X[i].copy(),
                "v": V[i].copy(),
                "stuck": stuck,
                "measure": float(measure[i]),
                "since_run": None,
                "refused": refused,
            }
        refused = float(t[i])
    return {
        "settled": False,
        "since_run": float(start[-1]) if still[-1] else None,
        "refused": refused,
    }


def _friction_ratio(setup: _Setup, q: NDArray) -> float:
    """The largest |τ_i| / (μρ|N_i|) over the balls with friction at the state q at rest:
    τ the static ball torque of the full equations (what friction must supply)."""
    fric, data = setup.fric, setup.data
    if not fric.active:
        return math.nan
    zero = np.zeros_like(q)
    torque = compiled.residual_at(q, zero, zero, setup.params.omega, 0.0, data)[fric.column]
    N = np.empty(fric.column.size)
    friction_stepping.normal_forces(q, zero, zero, setup.params.omega, 0.0, data, N)
    active = fric.lever > 0
    return float(np.max(np.abs(torque[active]) / (fric.lever[active] * np.abs(N[active]))))


def _summary(setup: _Setup, end: dict, without: float | None = None) -> ShaftStickSlip:
    model = setup.model
    q = end["q"]
    amplitudes = {k: float(r[0]) for k, r in station_whirl(model, q[None]).items()}
    angles = ball_angle_rows(model, q[None])[0]
    return ShaftStickSlip(
        settled=bool(end["settled"]),
        state=end["state"],
        reason=end["reason"],
        mu=setup.mus,
        drag=setup.drag,
        settle_time=float(end["settle_time"]),
        t=float(end["t"]),
        q=q,
        v=end["v"],
        stuck=np.asarray(end["stuck"]),
        ball_angles=angles.tolist(),
        amplitudes=amplitudes,
        target_without_mm2=_target_without(setup.params) if without is None else without,
        in_set=bool(holds(setup.params, list(setup.mus), angles.reshape(1, -1))[0]),
        friction_ratio=_friction_ratio(setup, q),
        measure=float(end["measure"]),
        h=setup.h,
        window=setup.window,
        hold=setup.hold,
        tol=setup.tol,
        t_max=setup.t_max,
        series=None if "series" not in end else _series_table(setup, *end["series"]),
    )


def _resolved_run(
    setup: _Setup, q0: NDArray, v0: NDArray, record: bool = False, without: float | None = None
) -> ShaftStickSlip:
    """One run (:func:`_run`, :func:`_summary`); with friction, run again from the start
    with the step halved, up to :data:`_RETRIES` times, while the step does not resolve
    it: Newton's method or the impulse problem failed, a matrix was singular, or the
    balls stopped where friction cannot hold them by the full statics (``friction_ratio``
    above :data:`_HELD_RATIO`), which is then reported as ``failed``. (An unbalance 1.7 cm
    from a balancer of the preset, a short stiff beam element, needs h/2.) Without
    friction the one run, ``simulate_to_rest``'s to the last bit."""
    for attempt in range(_RETRIES + 1):
        last = attempt == _RETRIES or not setup.fric.active or 2 * setup.steps > MAX_STEPS
        try:
            result = _summary(setup, _run(setup, q0, v0, record=record), without)
        except ConvergenceError:
            if last:
                raise
        else:
            active = setup.fric.active and result.settled
            held = not active or result.friction_ratio <= _HELD_RATIO
            if held and (result.state != "failed" or last):
                return result
            if last:
                return dataclasses.replace(
                    result,
                    settled=False,
                    state="failed",
                    reason=(
                        f"the balls stopped where friction cannot hold them (holding torque "
                        f"{result.friction_ratio:.3g} times its bound in the full statics) "
                        f"with steps down to h = {setup.h:.3g} s: the step does not resolve "
                        "this run"
                    ),
                    settle_time=math.nan,
                )
        setup = dataclasses.replace(setup, h=setup.h / 2, steps=2 * setup.steps)
    raise AssertionError("unreachable")  # the last attempt returns or raises


def simulate_stick_slip(
    params: ShaftParams,
    mu: float | Sequence[float],
    *,
    initial: tuple[NDArray, NDArray] | None = None,
    drag: bool = True,
    tol: float | None = None,
    h: float | None = None,
    window: float | None = None,
    hold: float | None = None,
    t_max: float | None = None,
    rho_inf: float | None = None,
    record: bool = False,
) -> ShaftStickSlip:
    """Integrate the shaft with Coulomb friction ``mu`` on its balls (one value, or one
    per balancer) from ``initial`` = (q, v) (default: Table 2,
    :func:`~autobalancer.shaft.response.initial_state`) until the balls rest, at most
    ``t_max`` s (module docstring; defaults of ``h``, ``window`` (s) from
    :func:`~autobalancer.shaft.response.rest_scales`, ``hold`` = the window). ``drag``:
    the fluid drag D of the parameters acts beside the friction. ``rho_inf``: the
    generalized-α spectral radius at infinity (default :data:`FRICTION_RHO_INF` with
    friction, :data:`~autobalancer.shaft.response.RHO_INF` without). ``record`` keeps the
    samples (every stride steps) for :meth:`ShaftStickSlip.columns`."""
    setup = _setup(
        params, mu, drag=drag, tol=tol, h=h, window=window, hold=hold, t_max=t_max,
        rho_inf=rho_inf,
    )  # fmt: skip
    q0, v0 = _start(setup, initial)
    return _resolved_run(setup, q0, v0, record=bool(record))


def _series_table(setup: _Setup, t: NDArray, q: NDArray, v: NDArray, stuck: NDArray) -> Table:
    """The recorded samples as columns: t, station whirl radii, ball angles, stuck flags."""
    model = setup.model
    per = setup.params.balls_per_balancer
    table: Table = {"t": t, **station_whirl(model, q)}
    angles = np.unwrap(ball_angle_rows(model, q).reshape(q.shape[0], -1), axis=0)
    for i in range(angles.shape[1]):
        table[ball_column(i // per, i % per)] = angles[:, i]
    for i in range(stuck.shape[1]):
        table["stuck" + ball_column(i // per, i % per)[3:]] = stuck[:, i].astype(int)
    return table


# ------------------------------------------------------------------ Monte Carlo


def random_starts(
    params: ShaftParams, runs: int, seed: int, whirl: float = WHIRL
) -> tuple[NDArray, NDArray]:
    """``runs`` random starts (runs, ndof) with ``seed``: every ball angle uniform in
    [0, 2π), every master deflection (x and y) uniform within ± ``whirl`` times the
    rotor's mass-centre offset e (m), slopes zero, everything at rest in the rotating
    frame."""
    runs = check_integer("runs", runs, 1, MAX_RUNS)
    seed = check_integer("seed", seed, 0, 2**32 - 1)
    number = isinstance(whirl, numbers.Real) and not isinstance(whirl, bool)
    if not (number and math.isfinite(whirl) and 0 <= whirl <= 1):
        raise ParameterError(f"whirl must be from 0 to 1 (got {whirl!r})")
    model = ShaftModel(params)
    rng = np.random.default_rng(seed)
    m = model.plane
    q = np.zeros((runs, model.ndof))
    masters = model.layout.beam.masters
    deflections = [i for i, (kind, _) in enumerate(masters) if kind == "w"]
    scale = whirl * mass_centre_offset(model)
    for plane in (0, 1):
        cols = [plane * m + i for i in deflections]
        q[:, cols] = rng.uniform(-scale, scale, (runs, len(cols)))
    q[:, model.ball_slice()] = rng.uniform(0.0, 2 * np.pi, (runs, model.n_balls))
    return q, np.zeros_like(q)


@dataclass(frozen=True)
class ShaftStickSlipRuns(Result):
    """Stick-slip runs of the shaft from random starts (:func:`stick_slip_runs`): per run
    the resting ball angles ``angles`` (runs, balls; rad from the first unbalance), the
    target function ``target`` (mm²), ``settled``, ``state``, ``settle_time`` (s, NaN
    when not at rest), ``in_set``, ``friction_ratio`` (as :class:`ShaftStickSlip`'s);
    ``target_without`` (mm²) the rotor's without balls."""

    FIELDS: ClassVar[dict[str, str]] = {
        "runs": "number of runs",
        "seed": "seed of the random starts",
        "mu": "friction coefficient of the balls of each balancer",
        "drag": "whether the fluid drag D acts beside the friction",
        "omega": "drive speed, rad/s",
        "target_without": "target function rs1² + rb1² + rim1² without the balls, mm²",
        "fraction_settled": "fraction of the runs whose balls came to rest",
        "fraction_settled_error": "its standard error",
        "fraction_worse_than_without": (
            "fraction of the runs at rest with a target function above the one without balls"
        ),
        "fraction_worse_than_without_error": "its standard error",
        "fraction_in_set": "fraction of the runs at rest inside the equilibrium set",
        "target_median": "median target function of the runs at rest, mm² (null: none)",
        "states": "number of runs in each state (rest, rolling, slipping, settling, failed)",
        "settle_time_median": "median settle time of the runs at rest, s (null: none)",
        "friction_ratio_max": (
            "largest holding torque over friction bound of a ball at rest, full statics "
            "(at most 1; null: no run at rest, or no friction)"
        ),
        "h": "integration step, s",
        "t_max": "cap on the simulated time of each run, s",
    }
    MISSING: ClassVar[frozenset[str]] = frozenset(
        {"target_median", "settle_time_median", "friction_ratio_max"}
    )

    seed: int
    mu: tuple[float, ...]
    drag: bool
    omega: float
    angles: NDArray
    target: NDArray
    settled: NDArray
    state: tuple[str, ...]
    settle_time: NDArray
    in_set: NDArray
    friction_ratio: NDArray
    target_without: float
    h: float
    t_max: float
    per: int = 2

    @property
    def runs(self) -> int:
        return int(self.settled.size)

    def error(self, fraction: float) -> float:
        """Standard error of a fraction estimated from the runs: sqrt(f (1 - f) / runs)."""
        return math.sqrt(fraction * (1 - fraction) / self.runs)

    @property
    def fraction_settled(self) -> float:
        return float(np.mean(self.settled))

    @property
    def fraction_worse_than_without(self) -> float:
        return float(np.mean(self.settled & (self.target > self.target_without)))

    def _dict(self) -> dict:
        rest = self.settled
        settled, worse = self.fraction_settled, self.fraction_worse_than_without
        names = ("rest", "rolling", "slipping", "settling", "failed")
        return {
            "runs": self.runs,
            "seed": self.seed,
            "mu": list(self.mu),
            "drag": self.drag,
            "omega": self.omega,
            "target_without": self.target_without,
            "fraction_settled": settled,
            "fraction_settled_error": self.error(settled),
            "fraction_worse_than_without": worse,
            "fraction_worse_than_without_error": self.error(worse),
            "fraction_in_set": float(np.mean(self.in_set[rest])) if rest.any() else 0.0,
            "target_median": float(np.median(self.target[rest])) if rest.any() else None,
            "states": {k: self.state.count(k) for k in names},
            "settle_time_median": float(np.median(self.settle_time[rest])) if rest.any() else None,
            "friction_ratio_max": float(np.max(self.friction_ratio[rest])) if rest.any() else None,
            "h": self.h,
            "t_max": self.t_max,
        }

    def columns(self) -> Table:
        """One row per run: run, settled (0/1), state, settle_time (s), target (mm²),
        in_set (0/1), friction_ratio and the resting ball angles phi11.. (rad from the
        first unbalance)."""
        table: Table = {
            "run": np.arange(self.runs),
            "settled": self.settled.astype(int),
            "state": list(self.state),
            "settle_time": self.settle_time,
            "target": self.target,
            "in_set": self.in_set.astype(int),
            "friction_ratio": self.friction_ratio,
        }
        for i in range(self.angles.shape[1]):
            table[ball_column(i // self.per, i % self.per)] = self.angles[:, i]
        return table


def _piece(setup: _Setup, without: float, piece: tuple[NDArray, NDArray]) -> list[tuple]:
    """The runs of one piece of starts (a worker's task): per run (angles, J, settled,
    state, settle time, in set)."""
    out = []
    for q0, v0 in zip(*piece, strict=True):
        r = _resolved_run(setup, q0, v0, without=without)
        angles = np.asarray(r.ball_angles, dtype=float).ravel()
        J, ratio = r.target_function_mm2, r.friction_ratio
        out.append((angles, J, r.settled, r.state, r.settle_time, r.in_set, ratio))
    return out


def stick_slip_runs(
    params: ShaftParams,
    mu: float | Sequence[float],
    runs: int,
    seed: int,
    workers: int = 1,
    scheduler: str | None = None,
    *,
    whirl: float = WHIRL,
    drag: bool = True,
    tol: float | None = None,
    h: float | None = None,
    window: float | None = None,
    hold: float | None = None,
    t_max: float | None = None,
    rho_inf: float | None = None,
) -> ShaftStickSlipRuns:
    """:func:`simulate_stick_slip` from ``runs`` random starts (:func:`random_starts` with
    ``seed`` and ``whirl``), each to rest or its cap, split into pieces over ``workers``
    local processes or the Dask cluster of ``scheduler``
    (:func:`autobalancer.parallel.map_pieces`, joined in order: the same numbers bit for
    bit however they are split)."""
    check_workers(workers, scheduler)
    if not isinstance(params, ShaftParams):
        raise ParameterError(f"params must be ShaftParams (got {type(params).__name__})")
    q0, v0 = random_starts(params, runs, seed, whirl)
    setup = _setup(
        params, mu, drag=drag, tol=tol, h=h, window=window, hold=hold, t_max=t_max,
        rho_inf=rho_inf,
    )  # fmt: skip
    without = _target_without(setup.params)
    elsewhere = scheduler is not None or workers > 1
    count = PIECES_PER_WORKER * (workers if scheduler is None else max(workers, 2))
    chunks = np.array_split(np.arange(q0.shape[0]), min(q0.shape[0], count if elsewhere else 1))
    if elsewhere:  # compile (or load) here once, so that the workers load what this compiled
        _warm(setup)
    parts = map_pieces(
        functools.partial(_piece, setup, without),
        [(q0[c], v0[c]) for c in chunks],
        workers=workers,
        scheduler=scheduler,
    )
    rows = [row for part in parts for row in part]
    angles, target, settled, state, settle_time, in_set, ratio = zip(*rows, strict=True)
    return ShaftStickSlipRuns(
        seed=int(seed),
        mu=setup.mus,
        drag=setup.drag,
        omega=params.omega,
        angles=np.array(angles),
        target=np.array(target),
        settled=np.array(settled, dtype=bool),
        state=tuple(state),
        settle_time=np.array(settle_time),
        in_set=np.array(in_set, dtype=bool),
        friction_ratio=np.array(ratio, dtype=float),
        target_without=without,
        h=setup.h,
        t_max=setup.t_max,
        per=params.balls_per_balancer,
    )


def _warm(setup: _Setup) -> None:
    """Compile (or load from the cache) the stepping loop with zero steps."""
    model = setup.model
    q = model.spread_state()
    method = GeneralizedAlpha(setup.rho_inf)
    co = (method.alpha_m, method.alpha_f, method.gamma, method.beta)
    state = np.zeros((5, model.ndof))
    state[0] = q
    nf = setup.fric.column.size
    eye = np.eye(model.ndof)
    _advance(
        setup.data, setup.fric, state, eye, eye.copy(), np.array([0.9, 0.0, math.nan, 1.0]),
        q[setup.fric.column].copy(), np.zeros(nf, dtype=bool), 0, 0, setup.stride, setup.h, co,
    )  # fmt: skip
