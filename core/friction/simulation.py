r"""Stick-slip simulation of the ball balancer with Coulomb friction (paper 001, Eqs. 2-5).

The differential inclusion

.. math:: M(q) q'' = f(q, q', t) + L F_T, \qquad F_{T,i} \in -\mu_i |N_i| \mathrm{Sign}(\beta_i')

is integrated with the Moreau-Jean scheme of :mod:`autobalancer.numerics.moreau_jean`: a ball that
sticks has exactly zero relative velocity, a slipping ball feels exactly
:math:`\mu_i|N_i|`. The normal force :math:`N_i` depends on the table acceleration; the
stepper uses the acceleration of the previous step (an O(h) consistent explicit choice).

Runs to rest
------------
Every run is integrated until its balls rest, at most until the cap ``t_max`` (s), by itself
in the compiled stepper of :mod:`autobalancer.friction.compiled` (the runs split over worker
processes when asked to), so that a run costs what its own settle time needs. The numpy
integrator :func:`_integrate_reference` advances all runs as one batch of
:func:`~autobalancer.numerics.moreau_jean.moreau_jean_step` until the last one rests; the
compiled step repeats its operations in its order, and a test compares both. The settle
test is made every 10 ms of simulated time (at the preset: every default time here is an
angle over the rotor's rate, :func:`default_times`) once the speed profile has ended
(:math:`t \ge t_p`, ``profile.end``); run k has settled at such a time t when both

1. **the balls are stuck**: every ball has stuck at every step since a time :math:`t_s`
   (stuck: the friction impulse lies inside its bound, so the integrator holds
   :math:`\beta_i' = 0` exactly), and :math:`t - t_s \ge t_h` (``hold``, 0.2 s at the preset);
2. **the whirl is steady**: the table performs the whirl of those ball angles,

   .. math::

       |\rho - z(\beta)| + |\rho'| / \Omega \le r\,(|z(\beta)| + a_0),

   with ρ (m) and ρ' (m/s) the table's position and velocity in the rotating frame,
   :math:`z(\beta) = H(\Omega) U(\beta)` the whirl of Eq. 7 (m) at the final drive speed Ω
   (rad/s), :math:`a_0` the whirl amplitude without balancer at the profile's highest
   speed (m; the scale where the balls balance, :math:`z \approx 0`) and
   :math:`r` = ``rtol`` (0.02).

The run's **settle time** is :math:`t_s` (s): from then on its balls did not move relative
to the rotor. With the balls stuck the table is a damped Jeffcott rotor whose free whirl
decays as :math:`e^{-bt/2M}` (2.0 s⁻¹ for the preset), so condition 2 holds within seconds
after :math:`t_s` unless the table's transient breaks a ball loose again, which restarts
condition 1.

Runs still moving at the cap
----------------------------
A run still moving at ``t_max`` is classified from the mean speed of each ball over the
last two windows of :data:`WINDOW_ANGLE` / r (1 s at the preset) before the cap. Over a window
:math:`[t_a, t_b]` ball i turns by :math:`\Delta\beta_i` relative to the rotor and has the
mean absolute angular speed

.. math::

    \bar\omega_i = \Delta\beta_i / (t_b - t_a) + (\Omega(t_a) + \Omega(t_b)) / 2
    \quad \text{(rad/s)},

the frequency of the rotating unbalance :math:`m_i L` it puts on the table, hence of the
non-synchronous table whirl it drives. The run is in the **rolling mode** when, in both
windows, some ball turns at least once relative to the rotor (:math:`|\Delta\beta_i| \ge 2\pi`)
with :math:`|\bar\omega_i - \omega_d| \le 0.1\,\omega_d` (:data:`ROLLING_BAND`), ω_d the
damped eigenfrequency of the table (balls included): the ball is captured near the table's
resonance, where the drive it gets from the rotor through friction is spent in the
resonant whirl it excites and dissipated by the suspension damping (a Sommerfeld-type
capture; at 216.4 rad/s it rolls at :math:`\beta' \approx -39` rad/s,
:math:`\bar\omega \approx 0.975\,\omega_d`). Friction alone changes the speed of a ball
braking from its initial speed at the rate :math:`\mu\bar\omega^2 / (1 + \kappa)` (κ the
rolling inertia factor; about 65 rad/s per second near ω_d at the preset's μ), so such a
ball cannot stay in the band for two consecutive windows. Every other run still moving at
the cap is **slow**: balls braking, creeping, or the table still settling. With ``t_max``
shorter than two windows no run is classified as rolling.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import Cancelled, ConvergenceError, ParameterError
from autobalancer.friction import compiled
from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    damped_eigenfrequency,
    in_equilibrium_set,
    whirl,
)
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.params import FrictionParams
from autobalancer.numerics.moreau_jean import moreau_jean_step
from autobalancer.parallel import check_workers, map_pieces
from autobalancer.parameters import check_integer
from autobalancer.profiles import SpeedProfile
from autobalancer.results import Result, Table

__all__ = [
    "CAP_ANGLE",
    "HOLD_ANGLE",
    "MAX_RUNS",
    "MAX_STEPS",
    "ROLLING_BAND",
    "SECTION5_RANGES",
    "STEP_ANGLE",
    "WINDOW_ANGLE",
    "StickSlipResult",
    "Trajectory",
    "check_steps",
    "default_times",
    "initial_ranges",
    "random_initial_conditions",
    "random_runs",
    "rotor_rate",
    "simulate",
]

#: Half-widths of the uniform initial-condition box of paper 001, Sec. 5, for its rig (SI
#: units); ball angles are drawn from [0, 2π). For another balancer the box is scaled
#: (:func:`initial_ranges`): positions and velocities with its race radius L, velocities
#: and ball speeds with its drive speed Ω.
SECTION5_RANGES = {"position": 5.75e-4, "velocity": 0.0209, "ball_speed": 182.0}
#: Race radius (m) and drive speed (rad/s) of paper 001's rig, the scales of
#: :data:`SECTION5_RANGES`: its balls start at up to 0.84 Ω relative to the rotor, its
#: table at up to 0.05 L off centre.
SECTION5_RACE_RADIUS, SECTION5_SPEED = 1.15e-2, 216.4

#: The rotor's rate r = max(Ω, ω_n) (rad/s, :func:`rotor_rate`; Ω its fastest drive speed,
#: ω_n = sqrt(k/M) its table's) sets every default time of the integrator and of the
#: stopping rule: each is an angle (rad) over r, the preset's seconds at its r = Ω =
#: 216.4 rad/s. A rotor in other units of time, or a faster or slower rotor of the same
#: dimensionless groups, is so integrated alike (docs/friction-model.md).
PRESET_RATE = 216.4
#: Time step: 5e-4 s at the preset, 58 steps per revolution at the rate r.
STEP_ANGLE = 5e-4 * PRESET_RATE
#: Cap on a run to rest: 120 s at the preset.
CAP_ANGLE = 120.0 * PRESET_RATE
#: The stopping rule's hold time: 0.2 s at the preset.
HOLD_ANGLE = 0.2 * PRESET_RATE
#: Each of the two rolling-mode windows before the cap: 1 s at the preset.
WINDOW_ANGLE = 1.0 * PRESET_RATE
#: Interval of the settle test (and of the polling of a cancel callback): 10 ms at the preset.
CHECK_ANGLE = 0.01 * PRESET_RATE

#: Most steps of one run (36 s of computing at 0.36 µs a step) and most runs of one call.
MAX_STEPS, MAX_RUNS = 10**8, 10**6
#: Largest seed of the random initial states (NumPy's generator takes 0 to 2³² − 1 here).
MAX_SEED = 2**32 - 1

#: Relative half-width of the band around ω_d in which a rolling ball's mean absolute speed
#: must lie.
ROLLING_BAND = 0.1
#: Simulated time between two returns of the compiled integrator when nothing is polled, s:
#: KeyboardInterrupt is handled between returns, within about a second of wall time for a
#: thousand runs.
CHUNK = 1.0
#: Pieces per worker process that the runs are split into: a worker that finishes its piece
#: takes the next, so that the workers finish together whatever the runs' settle times.
PIECES_PER_WORKER = 8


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
    """Where the balls of every run came to rest, when, and how the others still move.

    Attributes
    ----------
    beta : (runs, n) array, rad
        Final ball angles wrapped to [0, 2π).
    amplitude : (runs,) array, m
        Whirl amplitude of the equilibrium at those angles.
    settled : (runs,) bool array
        The run came to rest before ``t_max`` (the stopping rule of the module docstring).
    settle_time : (runs,) array, s
        Since when its balls rest (NaN when not settled).
    rolling : (runs,) bool array
        Still moving at ``t_max`` in the rolling mode near ω_d (module docstring); a run
        neither settled nor rolling is slow.
    ball_speed : (runs, n) array, rad/s
        Mean speed β' of each ball relative to the rotor over the last
        :data:`WINDOW_ANGLE` / r before the cap, for the runs still moving there (NaN for
        settled runs and when ``t_max`` is shorter than two windows).
    q, v : (runs, 2 + n) arrays
        Final states (SI).
    amplitude_without_abb : float, m
        Whirl amplitude with the balls removed, at the final speed.
    t_max, dt, hold, rtol : float
        Cap on the simulated time (s), time step (s), and the stopping rule's hold time (s)
        and tolerance.
    trajectory : Trajectory or None
        The recorded run, where asked for.
    in_set : (runs,) bool array
        The final angles lie in the equilibrium set (Eq. 7) at the final speed.
    omega : float, rad/s
        Final drive speed.
    mu : tuple of float
        Friction coefficient of each ball.
    seed : int or None
        Seed of the random initial states (None when they were given).
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed at the end, rad/s",
        "mu": "friction coefficient of each ball",
        "t_max": "cap on the simulated time of each run, s (a run stops once it has settled)",
        "dt": "time step, s",
        "hold": "stopping rule: time all balls must have stuck, s",
        "rtol": "stopping rule: tolerance of the table on the whirl of the ball angles",
        "seed": "seed of the random initial states (null: given initial states)",
        "amplitude_without_abb": "whirl amplitude with the balls removed, m",
        "fraction_settled": "fraction of the runs whose balls came to rest",
        "settle_time_median": "median settle time of the settled runs, s (or null)",
        "settle_time_p90": "90th percentile of the settle times of the settled runs, s (or null)",
        "settle_time_max": "longest settle time of the settled runs, s (or null)",
        "fraction_rolling": "fraction of the runs still moving at t_max in the rolling mode",
        "fraction_slow": "fraction of the runs still moving at t_max, not in the rolling mode",
        "fraction_settled_in_set": (
            "of the settled runs, the fraction resting inside the equilibrium set (or null)"
        ),
        "fraction_settled_worse_than_without": (
            "of the settled runs, the fraction whirling more than without balancer (or null)"
        ),
        "runs": (
            "each: beta1.. (rad, in [0, 2π)), amplitude (m), settled, settle_time (s), "
            "rolling, speed1.. (rad/s, relative to the rotor, over the last second)"
        ),
    }
    #: Missing where: not settled, or settled before the last window.
    MISSING: ClassVar[frozenset[str]] = frozenset({"runs.settle_time", "runs.speed*"})

    beta: NDArray
    amplitude: NDArray
    settled: NDArray
    settle_time: NDArray
    rolling: NDArray
    ball_speed: NDArray
    q: NDArray
    v: NDArray
    amplitude_without_abb: float
    t_max: float
    dt: float
    hold: float = 0.2
    rtol: float = 0.02
    trajectory: Trajectory | None = field(default=None)
    in_set: NDArray | None = None
    omega: float = math.nan
    mu: tuple[float, ...] = ()
    seed: int | None = None

    def _dict(self) -> dict:
        settled = self.settled
        inside = self.in_set[settled] if self.in_set is not None else np.zeros(0, bool)
        times = self.settle_time[settled]
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "t_max": self.t_max,
            "dt": self.dt,
            "hold": self.hold,
            "rtol": self.rtol,
            "seed": self.seed,
            "amplitude_without_abb": self.amplitude_without_abb,
            "fraction_settled": np.mean(settled),
            "settle_time_median": np.median(times) if times.size else None,
            "settle_time_p90": np.percentile(times, 90) if times.size else None,
            "settle_time_max": np.max(times) if times.size else None,
            "fraction_rolling": np.mean(self.rolling),
            "fraction_slow": np.mean(~settled & ~self.rolling),
            "fraction_settled_in_set": np.mean(inside) if inside.size else None,
            "fraction_settled_worse_than_without": (
                np.mean(self.amplitude[settled] > self.amplitude_without_abb)
                if settled.any()
                else None
            ),
            "runs": self.runs(),
        }

    def runs(self) -> list[dict]:
        """One object per run: the columns of :meth:`columns` (settled, rolling as bools)."""
        table = self.columns()
        flags = ("settled", "rolling")
        return [
            {k: bool(v[i]) if k in flags else v[i] for k, v in table.items()}
            for i in range(self.beta.shape[0])
        ]

    def columns(self) -> Table:
        """One row per run: beta1.. (rad, in [0, 2π)), amplitude (m), settled (0/1),
        settle_time (s, NaN if not settled), rolling (0/1), speed1.. (rad/s, NaN if
        settled)."""
        balls = self.beta.shape[1]
        table: Table = {f"beta{i + 1}": self.beta[:, i] for i in range(balls)}
        table["amplitude"] = self.amplitude
        table["settled"] = self.settled.astype(int)
        table["settle_time"] = self.settle_time
        table["rolling"] = self.rolling.astype(int)
        table.update({f"speed{i + 1}": self.ball_speed[:, i] for i in range(balls)})
        return table


def check_steps(t_max: float, dt: float) -> None:
    """Refuse a cap ``t_max`` (s) shorter than two steps ``dt`` (s), or of more than
    :data:`MAX_STEPS` steps, with one line (both finite and > 0)."""
    if t_max < 2 * dt:
        raise ParameterError(
            f"t_max ({t_max:g} s) must be at least two time steps (2 dt = {2 * dt:g} s)"
        )
    if t_max / dt > MAX_STEPS:
        raise ParameterError(
            f"t_max / dt = {t_max / dt:.3g} steps: a run takes at most {MAX_STEPS:.0e} "
            "(a larger dt or a shorter t_max)"
        )


def rotor_rate(params: FrictionParams, profile: SpeedProfile | None = None) -> float:
    """r = max(Ω, ω_n), rad/s: the drive's fastest speed Ω (of ``profile``, default the
    constant ``params.omega``) or the table frequency ω_n = sqrt(k/M), whichever is faster."""
    top = params.omega if profile is None else max(profile.speeds)
    return max(top, math.sqrt(params.support_stiffness / params.total_mass))


def default_times(params: FrictionParams, profile: SpeedProfile | None = None) -> dict[str, float]:
    """The default ``dt``, ``t_max`` and ``hold`` (s) of :func:`simulate` for this rotor:
    :data:`STEP_ANGLE`, :data:`CAP_ANGLE` and :data:`HOLD_ANGLE` over :func:`rotor_rate`
    (5e-4, 120 and 0.2 s at the preset)."""
    rate = rotor_rate(params, profile)
    return {"dt": STEP_ANGLE / rate, "t_max": CAP_ANGLE / rate, "hold": HOLD_ANGLE / rate}


def initial_ranges(params: FrictionParams) -> dict[str, float]:
    """Half-widths of the random initial-state box for ``params``: paper 001's
    (:data:`SECTION5_RANGES`) scaled by L / L₀ (position), L Ω / (L₀ Ω₀) (velocity) and
    Ω / Ω₀ (ball speed), L₀ and Ω₀ its rig's race radius and drive speed: the paper's box
    at its rig. (A ball started faster than Ω backwards would hardly turn in the inertial
    frame, so that its race could press it, and friction drive it, only weakly.)"""
    length = params.race_radius / SECTION5_RACE_RADIUS
    rate = params.omega / SECTION5_SPEED
    r = SECTION5_RANGES
    return {
        "position": r["position"] * length,
        "velocity": r["velocity"] * (length * rate),
        "ball_speed": r["ball_speed"] * rate,
    }


def random_initial_conditions(
    params: FrictionParams, runs: int, seed: int, ranges: dict[str, float] | None = None
) -> tuple[NDArray, NDArray]:
    """Uniform random initial states ``(q0, v0)`` from the box of paper 001, Sec. 5, scaled
    to the balancer (:func:`initial_ranges`; ``ranges`` overrides its half-widths, SI).

    Reproducible: the same ``seed`` gives the same states.
    """
    if runs < 1:
        raise ParameterError(f"runs must be >= 1 (got {runs})")
    r = initial_ranges(params) | (ranges or {})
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
    t_max: float | None = None,
    dt: float | None = None,
    profile: SpeedProfile | None = None,
    viscous: bool = False,
    hold: float | None = None,
    rtol: float = 0.02,
    record: int | None = None,
    record_every: int = 10,
    workers: int = 1,
    scheduler: str | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> StickSlipResult:
    """Integrate every run from ``(q0[k], v0[k])`` until its balls rest, at most ``t_max`` s.

    Parameters
    ----------
    params : FrictionParams
        The balancer.
    q0, v0 : (runs, 2 + n) arrays
        Initial states (m, rad; m/s, rad/s).
    t_max : float, optional
        Cap on the simulated time of each run, s (> 0, at least two steps; default from
        the rotor's rate, :func:`default_times`: 120 s at the preset).
    dt : float, optional
        Time step, s (default :func:`default_times`: 5e-4 s at the preset).
    profile : SpeedProfile, optional
        Drive speed Ω(t) (default: constant ``params.omega``); the settle test waits for
        the profile to end.
    viscous : bool
        Add the viscous ball drag of the viscous variant.
    hold, rtol : float
        The stopping rule (module docstring): the balls stuck for ``hold`` s (default
        :func:`default_times`: 0.2 s at the preset) and the table within ``rtol`` of their
        whirl.
    record : int, optional
        Index of a run whose time response is kept (every ``record_every`` steps).
    workers : int
        Local processes (> 1 splits the runs into :data:`PIECES_PER_WORKER` pieces per
        process, run on a local Dask cluster: :func:`autobalancer.parallel.map_pieces`;
        not with ``record`` or ``cancelled``).
    scheduler : str, optional
        Address of a running Dask scheduler to run the pieces on instead (``workers`` then
        only sets the number of pieces, at least two per :data:`PIECES_PER_WORKER`). The
        results are the same bit for bit however the runs are split.
    cancelled : callable, optional
        Polled every :data:`CHECK_ANGLE` / r of simulated time (10 ms at the preset; in
        this process, so only with ``workers`` = 1); when it returns True,
        :class:`~autobalancer.errors.Cancelled` is raised.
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
    profile = profile or SpeedProfile.constant(params.omega)
    defaults = default_times(params, profile)
    t_max = defaults["t_max"] if t_max is None else t_max
    dt = defaults["dt"] if dt is None else dt
    hold = defaults["hold"] if hold is None else hold
    for name, value in (("t_max", t_max), ("dt", dt), ("hold", hold), ("rtol", rtol)):
        number = isinstance(value, numbers.Real) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a finite number > 0 (got {value!r})")
    check_steps(t_max, dt)
    options = dict(t_max=t_max, dt=dt, profile=profile, viscous=viscous, hold=hold, rtol=rtol)
    runs = q0.shape[0]
    check_workers(workers, scheduler)
    elsewhere = scheduler is not None or (workers > 1 and runs >= 2 * workers)
    if elsewhere and record is None and cancelled is None:
        pieces = PIECES_PER_WORKER * (workers if scheduler is None else max(workers, 2))
        chunks = np.array_split(np.arange(runs), min(runs, pieces))
        # No runs: compiles (or loads) the kernel here once, before the workers start, so
        # that they load what this process compiled instead of each compiling it.
        _integrate(params, q0[:0], v0[:0], **options)
        parts = map_pieces(
            functools.partial(_integrate_piece, params, options),
            [(q0[c], v0[c]) for c in chunks],
            workers=workers,
            scheduler=scheduler,
        )
        q, v, settled, settle_time, rolling, speed = (
            np.concatenate(x) for x in zip(*[p[:6] for p in parts], strict=True)
        )
        trajectory = None
    else:
        q, v, settled, settle_time, rolling, speed, trajectory = _integrate(
            params, q0, v0, record=record, record_every=record_every, cancelled=cancelled, **options
        )
    final = params.replace(omega=max(profile.omega(t_max), 1e-9))
    beta = np.mod(q[:, 2:], 2 * np.pi)
    return StickSlipResult(
        beta=beta,
        amplitude=np.abs(whirl(final, beta)),
        settled=settled,
        settle_time=settle_time,
        rolling=rolling,
        ball_speed=speed,
        q=q,
        v=v,
        amplitude_without_abb=amplitude_without_balancer(final),
        t_max=t_max,
        dt=dt,
        hold=hold,
        rtol=rtol,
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
    t_max: float | None = None,
    workers: int = 1,
    **options,
) -> StickSlipResult:
    """:func:`simulate` from ``runs`` random initial states of paper 001, Sec. 5
    (:func:`random_initial_conditions` with ``seed``), each until its balls rest, at most
    ``t_max`` s (default :func:`default_times`); ``options`` as :func:`simulate` takes
    them."""
    runs = check_integer("runs", runs, 1, MAX_RUNS)
    seed = check_integer("seed", seed, 0, MAX_SEED)
    q0, v0 = random_initial_conditions(params, runs, seed)
    result = simulate(params, q0, v0, t_max=t_max, workers=workers, **options)
    return dataclasses.replace(result, seed=seed)


def _mark_steps(steps: int, dt: float, rate: float) -> tuple[int, ...]:
    """The steps before which the ball angles bound the two rolling-mode windows of
    :data:`WINDOW_ANGLE` / ``rate`` (s) before the cap (none when the cap is shorter than
    two)."""
    window = round(WINDOW_ANGLE / rate / dt)
    return (steps - 2 * window, steps - window) if 1 <= window <= steps // 2 else ()


def _check_every(dt: float, rate: float) -> int:
    """Steps between two settle tests: :data:`CHECK_ANGLE` / ``rate`` (s), at least one."""
    return max(1, round(CHECK_ANGLE / rate / dt))


def _integrate(
    params: FrictionParams,
    q0: NDArray,
    v0: NDArray,
    *,
    t_max: float,
    dt: float,
    profile: SpeedProfile,
    viscous: bool,
    hold: float,
    rtol: float,
    record: int | None = None,
    record_every: int = 10,
    cancelled: Callable[[], bool] | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, Trajectory | None]:
    """Every run from ``(q0[k], v0[k])`` to rest or ``t_max``, each by itself in compiled
    code (:func:`autobalancer.friction.compiled.advance`).

    Returns the final states ``q``, ``v``, the ``settled`` flags, ``settle_time`` (s),
    ``rolling`` flags, mean ball speeds over the last window (rad/s) and the recorded
    :class:`Trajectory` of run ``record`` (or None), exactly as
    :func:`_integrate_reference`. The kernel returns every :data:`CHUNK` s of simulated
    time, or with ``cancelled`` after every step k with k mod (:data:`CHECK_ANGLE` / r / dt)
    = 0 (r :func:`rotor_rate`), where the
    reference polls it: ``cancelled()`` is called there if some run made that step.
    """
    runs, d = q0.shape
    steps = math.ceil(t_max / dt - 1e-9)
    rate = rotor_rate(params, profile)
    mark_steps = _mark_steps(steps, dt, rate)
    data = compiled.pack(
        params,
        profile,
        viscous,
        t_max=t_max,
        dt=dt,
        hold=hold,
        rtol=rtol,
        marks=mark_steps,
        record_every=record_every,
        check_every=_check_every(dt, rate),
    )
    q, v = np.array(q0, dtype=float, order="C"), np.array(v0, dtype=float, order="C")
    since, settle_time = np.full(runs, np.nan), np.full(runs, np.nan)
    step, status = np.zeros(runs, dtype=np.int64), np.zeros(runs, dtype=np.int8)
    marks = np.full((runs, 2, d - 2), np.nan)
    target = record if record is not None and 0 <= record < runs else -1
    rows = np.empty((steps // record_every + 2 if target >= 0 else 0, 2 + 2 * d))
    count = np.zeros(1, dtype=np.int64)
    state = (q, v, np.zeros_like(q), since, step, status, settle_time, marks, target, rows, count)
    every = data.check_every if cancelled is not None else max(1, round(CHUNK / dt))
    for stop in [*range(1, steps, every), steps]:
        try:
            compiled.advance(data, *state, stop)
        except ZeroDivisionError:  # a step of extreme inputs met an exact 0 (numba raises)
            t = compiled.step_end(int(step.max()), data.dt, data.t_max)
            raise ConvergenceError(
                f"a stick-slip step divided by zero by t = {t:.6g} s: the parameters are "
                "beyond what the time step dt resolves (a smaller dt, or values nearer "
                "their typical ranges)"
            ) from None
        failed = np.flatnonzero(status == compiled.FAILED)
        if failed.size:
            t = compiled.step_end(step[failed[0]], data.dt, data.t_max)
            raise ConvergenceError(
                f"friction impulse problem unsolved in run {failed[0]} at t = {t:.6g} s"
            )
        polled = cancelled is not None and (stop - 1) % every == 0 and np.any(step >= stop)
        if polled and cancelled():
            t = compiled.step_end(stop - 1, data.dt, data.t_max)
            raise Cancelled(f"stick-slip simulation cancelled at t = {t:.3g} s")
        if not np.any(status == compiled.MOVING):
            break
    settled, capped = status == compiled.SETTLED, status == compiled.CAPPED
    rolling = np.zeros(runs, dtype=bool)
    speed = np.full((runs, d - 2), np.nan)
    if capped.any() and mark_steps:
        times = [s * dt for s in mark_steps] + [t_max]
        angles = [marks[capped, 0], marks[capped, 1], q[capped, 2:]]
        rolling[capped], speed[capped] = _rolling_mode(params, profile, angles, times)
    trajectory = None
    if count[0]:
        kept = rows[: count[0]]
        t, q_rec, v_rec, w = kept[:, 0], kept[:, 1 : 1 + d], kept[:, 1 + d : 1 + 2 * d], kept[:, -1]
        columns = (t, q_rec, v_rec, w, v_rec[:, 2:] == 0.0)
        trajectory = Trajectory(*(np.ascontiguousarray(x) for x in columns))
    return q, v, settled, settle_time, rolling, speed, trajectory


def _integrate_piece(params: FrictionParams, options: dict, piece: tuple[NDArray, NDArray]):
    """:func:`_integrate` of one piece ``(q0, v0)`` of the runs (a worker's task)."""
    return _integrate(params, *piece, **options)


def _integrate_reference(
    params: FrictionParams,
    q0: NDArray,
    v0: NDArray,
    *,
    t_max: float,
    dt: float,
    profile: SpeedProfile,
    viscous: bool,
    hold: float,
    rtol: float,
    record: int | None = None,
    record_every: int = 10,
    cancelled: Callable[[], bool] | None = None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, Trajectory | None]:
    """:func:`_integrate` in numpy: all runs advance as one batch of
    :func:`~autobalancer.numerics.moreau_jean.moreau_jean_step`, a run leaving it when it
    has settled, until the last one rests (the reference of the compiled integrator)."""
    model = BalancerModel(params)
    system = _FrictionSystem(model, profile, viscous)
    runs, n = q0.shape[0], params.balls
    q_out, v_out = q0.copy(), v0.copy()
    settled = np.zeros(runs, dtype=bool)
    settle_time = np.full(runs, np.nan)
    rolling = np.zeros(runs, dtype=bool)
    speed = np.full((runs, n), np.nan)
    # State of the runs still integrating, aligned with their original indices `active`.
    active = np.arange(runs)
    q, v = q0.copy(), v0.copy()
    a = np.zeros_like(q)
    since = np.full(runs, np.nan)  # time since when all balls of a run have stuck
    a_ref = amplitude_without_balancer(params.replace(omega=max(profile.speeds)))
    rows: list[tuple] = []

    def keep_row(t, j):
        rows.append((t, q[j].copy(), v[j].copy(), profile.omega(t), v[j, 2:] == 0.0))

    steps = math.ceil(t_max / dt - 1e-9)
    rate = rotor_rate(params, profile)
    check_every = _check_every(dt, rate)
    # Ball angles of the active runs after these numbers of steps: the rolling-mode windows.
    mark_steps = _mark_steps(steps, dt, rate)
    marks: list[NDArray] = []
    t = 0.0
    for k in range(steps):
        if k in mark_steps:
            marks.append(q[:, 2:].copy())
        t = k * dt
        h = min(dt, t_max - t)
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
            marks = [m[keep] for m in marks]
            if active.size == 0:
                break
    q_out[active], v_out[active] = q, v
    if active.size and marks:
        times = [s * dt for s in mark_steps] + [t_max]
        rolling[active], speed[active] = _rolling_mode(params, profile, [*marks, q[:, 2:]], times)
    j = _position(active, record)
    if j is not None:
        keep_row(t, j)
    trajectory = None
    if rows:
        t_arr, q_arr, v_arr, w_arr, s_arr = (np.asarray(x) for x in zip(*rows, strict=True))
        trajectory = Trajectory(t_arr, q_arr, v_arr, w_arr, s_arr)
    return q_out, v_out, settled, settle_time, rolling, speed, trajectory


def _rolling_mode(
    params: FrictionParams, profile: SpeedProfile, angles: list[NDArray], times: list[float]
) -> tuple[NDArray, NDArray]:
    """Which runs are in the rolling mode (module docstring), and the balls' mean speeds
    relative to the rotor over the last window (rad/s).

    ``angles[w]`` (runs, n) are the continuous ball angles (rad) at ``times[w]`` (s), three
    instants bounding the two windows.
    """
    w_d = damped_eigenfrequency(params)
    locked = np.ones(angles[0].shape, dtype=bool)
    for w in range(len(times) - 1):
        turn = angles[w + 1] - angles[w]
        relative = turn / (times[w + 1] - times[w])
        absolute = relative + 0.5 * (profile.omega(times[w]) + profile.omega(times[w + 1]))
        locked &= (np.abs(turn) >= 2 * np.pi) & (np.abs(absolute - w_d) <= ROLLING_BAND * w_d)
    return np.any(locked, axis=1), relative


def _position(active: NDArray, run: int | None) -> int | None:
    """Position of original run index ``run`` among the active runs (None if retired)."""
    if run is None:
        return None
    hits = np.nonzero(active == run)[0]
    return int(hits[0]) if hits.size else None
