r"""Stick-slip simulation of the ball balancer with Coulomb friction (paper 001, Eqs. 2-5).

The differential inclusion

.. math:: M(q) q'' = f(q, q', t) + L F_T, \qquad F_{T,i} \in -\mu_i |N_i| \mathrm{Sign}(\beta_i')

is integrated with the Moreau-Jean scheme of :mod:`autobalancer.numerics.moreau_jean`: a ball that
sticks has exactly zero relative velocity, a slipping ball feels exactly
:math:`\mu_i|N_i|`. The normal force :math:`N_i` depends on the table acceleration; the
stepper uses the acceleration of the previous step (an O(h) consistent explicit choice).

Many runs advance together as one batch; a run is retired when it has settled (all balls
sticking for ``hold`` seconds and the table within ``rtol`` of the whirl those ball angles
produce). Runs are split over worker processes when asked to.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import Cancelled, ParameterError
from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    in_equilibrium_set,
    whirl,
)
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.params import FrictionParams
from autobalancer.numerics.moreau_jean import moreau_jean_step
from autobalancer.profiles import SpeedProfile
from autobalancer.results import Result, Table

__all__ = [
    "SECTION5_RANGES",
    "StickSlipResult",
    "Trajectory",
    "random_initial_conditions",
    "random_runs",
    "simulate",
]

#: Half-widths of the uniform initial-condition box of paper 001, Sec. 5 (SI units);
#: ball angles are drawn from [0, 2π).
SECTION5_RANGES = {"position": 5.75e-4, "velocity": 0.0209, "ball_speed": 182.0}


class _FrictionSystem:
    """The balancer as a :class:`~autobalancer.numerics.moreau_jean.FrictionalSystem`."""

    def __init__(self, model: BalancerModel, profile: SpeedProfile, viscous: bool) -> None:
        self.model = model
        self.profile = profile
        self.viscous = viscous
        self.ndof = model.ndof
        self.frictional = np.arange(2, model.ndof)
        self._bound_factor = model.params.race_radius * np.asarray(model.params.mu)

    def implicit_update(self, q, v, t, h, theta):
        w, dw = self.profile.omega(t), self.profile.domega(t)
        return self.model.implicit_update(q, v, w, dw, h, theta, viscous=self.viscous)

    def friction_bound(self, q, v, a, t):
        w, dw = self.profile.omega(t), self.profile.domega(t)
        return self._bound_factor * np.abs(self.model.normal_forces(q, v, a, w, dw))


@dataclass(frozen=True)
class Trajectory(Result):
    """Recorded time response of one run: ``t`` (s), ``q``, ``v`` (SI), ``omega`` (rad/s),
    ``stick`` (bool per ball)."""

    FIELDS: ClassVar[dict[str, str]] = {
        "t": "times, s",
        "x": "table centre x, m",
        "y": "table centre y, m",
        "beta": "ball angles per time, rad (continuous)",
        "stick": "whether each ball sticks, per time",
        "omega": "drive speed, rad/s",
    }

    t: NDArray
    q: NDArray
    v: NDArray
    omega: NDArray
    stick: NDArray

    @property
    def amplitude(self) -> NDArray:
        """Whirl radius |ρ| of the balancer centre, m."""
        return np.hypot(self.q[:, 0], self.q[:, 1])

    def _dict(self) -> dict:
        return {
            "t": self.t,
            "x": self.q[:, 0],
            "y": self.q[:, 1],
            "beta": self.q[:, 2:],
            "stick": self.stick,
            "omega": self.omega,
        }

    def columns(self) -> Table:
        """t (s), x, y (m), ball angles beta1.. (rad, continuous), stick1.. (0/1), omega
        (rad/s)."""
        table: Table = {"t": self.t, "x": self.q[:, 0], "y": self.q[:, 1]}
        balls = self.q.shape[1] - 2
        table.update({f"beta{i + 1}": self.q[:, 2 + i] for i in range(balls)})
        table.update({f"stick{i + 1}": self.stick[:, i].astype(int) for i in range(balls)})
        table["omega"] = self.omega
        return table


@dataclass(frozen=True)
class StickSlipResult(Result):
    """Where the balls of every run came to rest.

    ``beta`` (runs, n) final ball angles wrapped to [0, 2π); ``amplitude`` (runs,) the whirl
    amplitude of the equilibrium at those angles (m); ``settled`` (runs,) bool;
    ``settle_time`` (runs,) s (NaN when not settled); ``in_set`` (runs,) whether the final
    angles lie in the equilibrium set (Eq. 7) at the final speed; ``q``, ``v`` final
    states; ``omega`` (rad/s) the final drive speed, ``mu`` the friction coefficients,
    ``seed`` of the random initial states (None when they were given).
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed at the end, rad/s",
        "mu": "friction coefficient of each ball",
        "t_end": "longest simulated time, s",
        "dt": "time step, s",
        "seed": "seed of the random initial states (null: given initial states)",
        "amplitude_without_abb": "whirl amplitude with the balls removed, m",
        "fraction_settled": "fraction of the runs whose balls came to rest",
        "fraction_settled_in_set": (
            "of the settled runs, the fraction resting inside the equilibrium set (or null)"
        ),
        "fraction_settled_worse_than_without": (
            "of the settled runs, the fraction whirling more than without balancer (or null)"
        ),
        "runs": "each: beta1.. (rad, in [0, 2π)), amplitude (m), settled, settle_time (s)",
    }

    beta: NDArray
    amplitude: NDArray
    settled: NDArray
    settle_time: NDArray
    q: NDArray
    v: NDArray
    amplitude_without_abb: float
    t_end: float
    dt: float
    trajectory: Trajectory | None = field(default=None)
    in_set: NDArray | None = None
    omega: float = math.nan
    mu: tuple[float, ...] = ()
    seed: int | None = None

    def _dict(self) -> dict:
        settled = self.settled
        inside = self.in_set[settled] if self.in_set is not None else np.zeros(0, bool)
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "t_end": self.t_end,
            "dt": self.dt,
            "seed": self.seed,
            "amplitude_without_abb": self.amplitude_without_abb,
            "fraction_settled": np.mean(settled),
            "fraction_settled_in_set": np.mean(inside) if inside.size else None,
            "fraction_settled_worse_than_without": (
                np.mean(self.amplitude[settled] > self.amplitude_without_abb)
                if settled.any()
                else None
            ),
            "runs": self.runs(),
        }

    def runs(self) -> list[dict]:
        """One object per run: the columns of :meth:`columns` (settled as a bool)."""
        table = self.columns()
        return [
            {k: bool(v[i]) if k == "settled" else v[i] for k, v in table.items()}
            for i in range(self.beta.shape[0])
        ]

    def columns(self) -> Table:
        """One row per run: beta1.. (rad, in [0, 2π)), amplitude (m), settled (0/1),
        settle_time (s, NaN if not settled)."""
        table: Table = {f"beta{i + 1}": self.beta[:, i] for i in range(self.beta.shape[1])}
        table["amplitude"] = self.amplitude
        table["settled"] = self.settled.astype(int)
        table["settle_time"] = self.settle_time
        return table


def random_initial_conditions(
    params: FrictionParams, runs: int, seed: int, ranges: dict[str, float] | None = None
) -> tuple[NDArray, NDArray]:
    """Uniform random initial states ``(q0, v0)`` from the box of paper 001, Sec. 5.

    Reproducible: the same ``seed`` gives the same states.
    """
    if runs < 1:
        raise ParameterError(f"runs must be >= 1 (got {runs})")
    r = SECTION5_RANGES | (ranges or {})
    rng = np.random.default_rng(seed)
    n = params.balls
    q0 = np.empty((runs, 2 + n))
    v0 = np.empty((runs, 2 + n))
    q0[:, :2] = rng.uniform(-r["position"], r["position"], (runs, 2))
    q0[:, 2:] = rng.uniform(0.0, 2 * np.pi, (runs, n))
    v0[:, :2] = rng.uniform(-r["velocity"], r["velocity"], (runs, 2))
    v0[:, 2:] = rng.uniform(-r["ball_speed"], r["ball_speed"], (runs, n))
    return q0, v0


def simulate(
    params: FrictionParams,
    q0: NDArray,
    v0: NDArray,
    *,
    t_end: float = 10.0,
    dt: float = 5e-4,
    profile: SpeedProfile | None = None,
    viscous: bool = False,
    hold: float = 0.2,
    rtol: float = 0.02,
    record: int | None = None,
    record_every: int = 10,
    workers: int = 1,
    cancelled: Callable[[], bool] | None = None,
) -> StickSlipResult:
    """Integrate every run from ``(q0[k], v0[k])`` until it settles or ``t_end`` (s).

    ``profile`` gives Ω(t) (default: constant ``params.omega``); the settle test needs the
    profile to have ended. ``record`` is the index of a run whose time response is kept
    (every ``record_every`` steps). ``workers`` > 1 splits the runs over processes.
    ``cancelled()`` is polled every 10 ms of simulated time (in this process, so only
    with ``workers`` = 1); when it returns True, :class:`~autobalancer.errors.Cancelled`
    is raised.
    """
    q0 = np.atleast_2d(np.asarray(q0, dtype=float))
    v0 = np.atleast_2d(np.asarray(v0, dtype=float))
    if q0.shape != v0.shape or q0.shape[1] != 2 + params.balls:
        raise ParameterError(
            f"initial states must have shape (runs, {2 + params.balls}), "
            f"got {q0.shape} and {v0.shape}"
        )
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(v0))):
        raise ParameterError("initial states must be finite")
    for name, value in (("t_end", t_end), ("dt", dt), ("hold", hold), ("rtol", rtol)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be > 0 (got {value!r})")
    if dt > t_end:
        raise ParameterError(f"dt ({dt:g} s) must not exceed t_end ({t_end:g} s)")
    profile = profile or SpeedProfile.constant(params.omega)
    options = dict(t_end=t_end, dt=dt, profile=profile, viscous=viscous, hold=hold, rtol=rtol)
    runs = q0.shape[0]
    if workers > 1 and runs >= 2 * workers and record is None and cancelled is None:
        chunks = np.array_split(np.arange(runs), workers)
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_integrate, params, q0[c], v0[c], **options) for c in chunks]
            parts = [f.result() for f in futures]
        q, v, settled, settle_time = (
            np.concatenate(x) for x in zip(*[p[:4] for p in parts], strict=True)
        )
        trajectory = None
    else:
        q, v, settled, settle_time, trajectory = _integrate(
            params, q0, v0, record=record, record_every=record_every, cancelled=cancelled, **options
        )
    final = params.replace(omega=max(profile.omega(t_end), 1e-9))
    beta = np.mod(q[:, 2:], 2 * np.pi)
    return StickSlipResult(
        beta=beta,
        amplitude=np.abs(whirl(final, beta)),
        settled=settled,
        settle_time=settle_time,
        q=q,
        v=v,
        amplitude_without_abb=amplitude_without_balancer(final),
        t_end=t_end,
        dt=dt,
        trajectory=trajectory,
        in_set=in_equilibrium_set(final, beta),
        omega=final.omega,
        mu=params.mu,
    )


def random_runs(
    params: FrictionParams,
    runs: int,
    seed: int,
    *,
    t_end: float = 10.0,
    workers: int = 1,
    **options,
) -> StickSlipResult:
    """:func:`simulate` from ``runs`` random initial states of paper 001, Sec. 5
    (:func:`random_initial_conditions` with ``seed``); ``options`` as :func:`simulate`
    takes them."""
    q0, v0 = random_initial_conditions(params, runs, seed)
    result = simulate(params, q0, v0, t_end=t_end, workers=workers, **options)
    return dataclasses.replace(result, seed=seed)


def _integrate(
    params: FrictionParams,
    q0: NDArray,
    v0: NDArray,
    *,
    t_end: float,
    dt: float,
    profile: SpeedProfile,
    viscous: bool,
    hold: float,
    rtol: float,
    record: int | None = None,
    record_every: int = 10,
    cancelled: Callable[[], bool] | None = None,
):
    model = BalancerModel(params)
    system = _FrictionSystem(model, profile, viscous)
    runs = q0.shape[0]
    q_out, v_out = q0.copy(), v0.copy()
    settled = np.zeros(runs, dtype=bool)
    settle_time = np.full(runs, np.nan)
    # State of the runs still integrating, aligned with their original indices `active`.
    active = np.arange(runs)
    q, v = q0.copy(), v0.copy()
    a = np.zeros_like(q)
    since = np.full(runs, np.nan)  # time since when all balls of a run have stuck
    a_ref = amplitude_without_balancer(params.replace(omega=max(profile.speeds)))
    rows: list[tuple] = []

    def keep_row(t, j):
        rows.append((t, q[j].copy(), v[j].copy(), profile.omega(t), v[j, 2:] == 0.0))

    steps = math.ceil(t_end / dt - 1e-9)
    check_every = max(1, round(0.01 / dt))  # test for settling every 10 ms
    t = 0.0
    for k in range(steps):
        t = k * dt
        h = min(dt, t_end - t)
        j = _position(active, record)
        if j is not None and k % record_every == 0:
            keep_row(t, j)
        step = moreau_jean_step(system, q, v, a, t, h)
        q, v, a = step.q, step.v, step.a
        t = t + h
        all_stick = np.all(step.stick, axis=1)
        since = np.where(all_stick, np.where(np.isnan(since), t, since), np.nan)
        if k % check_every == 0 and cancelled is not None and cancelled():
            raise Cancelled(f"stick-slip simulation cancelled at t = {t:.3g} s")
        if t < profile.end or (k % check_every and k != steps - 1):
            continue
        w = max(profile.omega(t), 1e-9)
        z = whirl(params.replace(omega=w), q[:, 2:])
        offset = np.hypot(q[:, 0] - z.real, q[:, 1] - z.imag) + np.hypot(v[:, 0], v[:, 1]) / w
        done = (t - since >= hold - 1e-12) & (offset <= rtol * (np.abs(z) + a_ref))
        if np.any(done):
            j = _position(active, record)
            if j is not None and done[j]:
                keep_row(t, j)
            idx = active[done]
            settled[idx] = True
            settle_time[idx] = since[done]
            q_out[idx], v_out[idx] = q[done], v[done]
            keep = ~done
            active, q, v, a, since = active[keep], q[keep], v[keep], a[keep], since[keep]
            if active.size == 0:
                break
    q_out[active], v_out[active] = q, v
    j = _position(active, record)
    if j is not None:
        keep_row(t, j)
    trajectory = None
    if rows:
        t_arr, q_arr, v_arr, w_arr, s_arr = (np.asarray(x) for x in zip(*rows, strict=True))
        trajectory = Trajectory(t_arr, q_arr, v_arr, w_arr, s_arr)
    return q_out, v_out, settled, settle_time, trajectory


def _position(active: NDArray, run: int | None) -> int | None:
    """Position of original run index ``run`` among the active runs (None if retired)."""
    if run is None:
        return None
    hits = np.nonzero(active == run)[0]
    return int(hits[0]) if hits.size else None
