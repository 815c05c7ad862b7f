r"""Equilibrium sets of the ball balancer with Coulomb friction (paper 001, Eq. 7).

At rest in the rotating frame (:math:`q' = q'' = 0`, constant :math:`\Omega`) the table
equations give the whirl of B for any ball angles, in complex form :math:`z = x + iy`:

.. math::

    z = H(\Omega)\,U(\beta), \qquad
    H = \frac{\Omega^2}{k - M\Omega^2 + i b\Omega}, \qquad
    U = m_I e + L\sum_i m_i e^{i\beta_i},

and the whirl amplitude is :math:`a = |z|`. Ball i is held by friction when the tangential
force it needs, :math:`F_{T,i} = m_i\Omega^2(x\sin\beta_i - y\cos\beta_i)`, does not exceed
:math:`\mu_i N_i` with :math:`N_i = m_i\Omega^2(L + x\cos\beta_i + y\sin\beta_i)`:

.. math:: |x\sin\beta_i - y\cos\beta_i| \le \mu_i (x\cos\beta_i + y\sin\beta_i + L).

The ball angles where this holds for every ball form the equilibrium set.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.friction.params import FrictionParams
from autobalancer.parallel import map_pieces
from autobalancer.results import Result, Table, grid_table

__all__ = [
    "EquilibriumSetMap",
    "SetFractionSweep",
    "amplitude_without_balancer",
    "covering_friction",
    "damped_eigenfrequency",
    "equilibrium_set_map",
    "in_equilibrium_set",
    "receptance",
    "set_fraction_sweep",
    "whirl",
]


def receptance(params: FrictionParams, omega: float | None = None) -> complex:
    """H(Ω) = Ω² / (k - MΩ² + i bΩ), whirl of B per unit unbalance (m per kg m)."""
    w = params.omega if omega is None else omega
    p = params
    den = p.support_stiffness - p.total_mass * w**2 + 1j * p.support_damping * w
    if den == 0:  # undamped (b = 0) at the natural frequency: no bounded whirl
        return complex(math.inf, 0.0)
    return w**2 / den


def whirl(params: FrictionParams, beta: NDArray, omega: float | None = None) -> NDArray:
    """Whirl z = x + iy of the balancer centre (m) with the balls resting at ``beta``.

    ``beta`` has shape ``(..., n)`` (rad); the result has shape ``(...)``.
    """
    p = params
    m = np.asarray(p.ball_mass)
    U = p.unbalance_mass * p.unbalance_eccentricity + p.race_radius * np.sum(
        m * np.exp(1j * np.asarray(beta)), axis=-1
    )
    return receptance(p, omega) * U


def in_equilibrium_set(params: FrictionParams, beta: NDArray) -> NDArray:
    """True where every ball can rest at ``beta`` (shape ``(..., n)``) under Coulomb friction."""
    beta = np.asarray(beta, dtype=float)
    z = whirl(params, beta)[..., None] * np.exp(-1j * beta)  # z in each ball's radial frame
    mu = np.asarray(params.mu)
    return np.all(np.abs(z.imag) <= mu * (z.real + params.race_radius), axis=-1)


def amplitude_without_balancer(params: FrictionParams, omega: float | None = None) -> float:
    """Whirl amplitude (m) of the same rotor with the balls removed (M = M_T + m_I)."""
    p = params
    w = p.omega if omega is None else omega
    mass = p.table_mass + p.unbalance_mass
    den = abs(p.support_stiffness - mass * w**2 + 1j * p.support_damping * w)
    return w**2 * p.unbalance_mass * p.unbalance_eccentricity / den


def damped_eigenfrequency(params: FrictionParams) -> float:
    """ω_d = ω_n sqrt(1 - ζ²), rad/s, with ω_n = sqrt(k/M), ζ = b / (2 sqrt(kM)), balls included."""
    p = params
    wn = math.sqrt(p.support_stiffness / p.total_mass)
    zeta = p.support_damping / (2 * math.sqrt(p.support_stiffness * p.total_mass))
    return wn * math.sqrt(max(0.0, 1 - zeta**2))


@dataclass(frozen=True)
class EquilibriumSetMap(Result):
    """The equilibrium set on a regular (β1, β2) grid and the whirl amplitude on it.

    Attributes
    ----------
    beta1, beta2 : (N,) arrays, rad
        Grid angles 2πj/N, j = 0 .. N-1; ``in_set[i, j]`` belongs to ``(beta1[i], beta2[j])``.
    in_set : (N, N) bool array
        Both balls can rest there.
    amplitude : (N, N) array, m
        Whirl amplitude a = |z| the balancer centre would perform with the balls there.
    amplitude_without_abb : float, m
        Whirl amplitude with the balls removed.
    omega_d : float, rad/s
        Damped eigenfrequency of the table, balls included.
    covering_mu : float or None
        The smallest common μ for which the set covers the plane
        (:func:`covering_friction`), where asked for.
    """

    omega: float
    mu: tuple[float, ...]
    beta1: NDArray
    beta2: NDArray
    in_set: NDArray
    amplitude: NDArray
    amplitude_without_abb: float
    omega_d: float
    covering_mu: float | None = None

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "mu": "friction coefficient of each ball",
        "grid": "grid points per angle",
        "omega_d": "damped eigenfrequency of the table with the balls, rad/s",
        "amplitude_without_abb": "whirl amplitude with the balls removed, m",
        "fraction_in_set": "fraction of the (β1, β2) plane where both balls can rest",
        "fraction_worse_than_without": (
            "fraction of the plane in the set with a whirl larger than without balancer"
        ),
        "amplitude_min_in_set": "smallest whirl amplitude in the set, m (null: empty set)",
        "amplitude_max_in_set": "largest whirl amplitude in the set, m (null: empty set)",
        "covering_mu": (
            "smallest common μ for which the set covers the whole plane (null: not computed)"
        ),
    }

    @property
    def worse(self) -> NDArray:
        """Points of the set where the balancer makes the whirl larger than without it."""
        return self.in_set & (self.amplitude > self.amplitude_without_abb)

    @property
    def fraction_in_set(self) -> float:
        """Fraction of the (β1, β2) plane that belongs to the equilibrium set."""
        return float(np.mean(self.in_set))

    @property
    def fraction_worse_than_without(self) -> float:
        """Fraction of the (β1, β2) plane that is in the set with a > a_without."""
        return float(np.mean(self.worse))

    def _dict(self) -> dict:
        in_set = self.amplitude[self.in_set]
        return {
            "omega": self.omega,
            "mu": list(self.mu),
            "grid": int(self.beta1.size),
            "omega_d": self.omega_d,
            "amplitude_without_abb": self.amplitude_without_abb,
            "fraction_in_set": self.fraction_in_set,
            "fraction_worse_than_without": self.fraction_worse_than_without,
            "amplitude_min_in_set": in_set.min() if in_set.size else None,
            "amplitude_max_in_set": in_set.max() if in_set.size else None,
            "covering_mu": self.covering_mu,
        }

    def columns(self) -> Table:
        """One row per grid point: beta1, beta2 (rad), in_set (0/1), amplitude (m)."""
        return grid_table(self.beta1, self.beta2, self.in_set, amplitude=self.amplitude)


def equilibrium_set_map(
    params: FrictionParams, grid: int = 256, omega: float | None = None, *, covering: bool = False
) -> EquilibriumSetMap:
    """Evaluate Eq. 7 on an N x N grid of ball angles (two balls), vectorised; at the
    speed ``omega`` (rad/s) instead of the parameters' if given; with ``covering`` also
    :func:`covering_friction` (on at most 512 points)."""
    _check_map(params, grid)
    p = params if omega is None else params.replace(omega=omega)
    beta = 2 * np.pi * np.arange(grid) / grid
    in_set, amplitude = _map_two_balls(p, beta)
    return EquilibriumSetMap(
        omega=p.omega,
        mu=p.mu,
        beta1=beta,
        beta2=beta.copy(),
        in_set=in_set,
        amplitude=amplitude,
        amplitude_without_abb=amplitude_without_balancer(p),
        omega_d=damped_eigenfrequency(p),
        covering_mu=covering_friction(p, min(grid, 512)) if covering else None,
    )


def _check_map(params: FrictionParams, grid: int) -> None:
    """Refuse a map of other than two balls, or of a grid outside 2..8192 points."""
    if params.balls != 2:
        raise ParameterError(
            f"the (beta1, beta2) map needs exactly 2 balls (got balls = {params.balls})"
        )
    integer = isinstance(grid, int | np.integer) and not isinstance(grid, bool)
    if not (integer and 2 <= grid <= 8192):
        raise ParameterError(f"grid must be between 2 and 8192 points, an integer (got {grid!r})")


def _map_two_balls(p: FrictionParams, beta: NDArray, block: int = 32) -> tuple[NDArray, NDArray]:
    """Eq. 7 and a = |z| on the grid beta x beta, in row blocks that stay in cache.

    z[i, j] = A_i + B_j with A = H (m_I e + L m_1 e^{iβ1}) and B = H L m_2 e^{iβ2}; ball k
    rests when |x sin β_k - y cos β_k| <= μ_k (x cos β_k + y sin β_k + L).
    """
    n = beta.size
    c, s = np.cos(beta), np.sin(beta)
    H = receptance(p)
    L = p.race_radius
    (m1, m2), (mu1, mu2) = p.ball_mass, p.mu
    A = H * (p.unbalance_mass * p.unbalance_eccentricity + L * m1 * (c + 1j * s))
    B = H * L * m2 * (c + 1j * s)
    ax, ay, bx, by = A.real.copy(), A.imag.copy(), B.real.copy(), B.imag.copy()
    amplitude = np.empty((n, n))
    in_set = np.empty((n, n), dtype=bool)
    x, y, radial, tangential = (np.empty((block, n)) for _ in range(4))
    ok = np.empty((block, n), dtype=bool)

    def rests(X, Y, cos, sin, mu, out):
        R, T = radial[: X.shape[0]], tangential[: X.shape[0]]
        np.multiply(X, cos, out=R)
        R += Y * sin
        R += L
        R *= mu
        np.multiply(X, sin, out=T)
        T -= Y * cos
        np.abs(T, out=T)
        np.less_equal(T, R, out=out)

    for i0 in range(0, n, block):
        rows = slice(i0, min(i0 + block, n))
        k = rows.stop - i0
        X, Y = x[:k], y[:k]
        np.add(ax[rows, None], bx, out=X)
        np.add(ay[rows, None], by, out=Y)
        np.hypot(X, Y, out=amplitude[rows])
        rests(X, Y, c[rows, None], s[rows, None], mu1, in_set[rows])
        rests(X, Y, c, s, mu2, ok[:k])
        in_set[rows] &= ok[:k]
    return in_set, amplitude


def covering_friction(params: FrictionParams, grid: int = 512) -> float:
    """Smallest common μ for which the equilibrium set covers the whole (β1, β2) plane.

    It is the largest ratio :math:`|x\\sin\\beta_i - y\\cos\\beta_i| / (x\\cos\\beta_i +
    y\\sin\\beta_i + L)` over the plane and the balls, evaluated on the grid.
    """
    beta = 2 * np.pi * np.arange(grid) / grid
    b1, b2 = np.meshgrid(beta, beta, indexing="ij")
    angles = np.stack([b1, b2], axis=-1)
    w = whirl(params, angles)[..., None] * np.exp(-1j * angles)
    return float(np.max(np.abs(w.imag) / (w.real + params.race_radius)))


@dataclass(frozen=True)
class SetFractionSweep(Result):
    """The fractions of the (β1, β2) plane in the equilibrium set, and in it with a whirl
    larger than without balancer, over the swept quantity ``name`` ("omega", rad/s, or
    "mu", a common friction coefficient) at the values ``value``."""

    name: str
    value: NDArray
    fraction_in_set: NDArray
    fraction_worse_than_without: NDArray

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "the swept drive speeds, rad/s (when the speed is swept)",
        "mu": "the swept common friction coefficients (when μ is swept)",
        "fraction_in_set": "fraction of the plane where both balls can rest, per value",
        "fraction_worse_than_without": (
            "fraction of the plane in the set with a whirl larger than without, per value"
        ),
    }

    OPTIONAL: ClassVar[frozenset[str]] = frozenset({"omega", "mu"})

    def _dict(self) -> dict:
        return self.columns()

    def columns(self) -> Table:
        """The swept quantity (``omega`` or ``mu``) and both fractions, one row per value."""
        return {
            self.name: self.value,
            "fraction_in_set": self.fraction_in_set,
            "fraction_worse_than_without": self.fraction_worse_than_without,
        }


def set_fraction_sweep(
    params: FrictionParams,
    *,
    mu: NDArray | None = None,
    omega: NDArray | None = None,
    grid: int = 256,
    workers: int = 1,
    scheduler: str | None = None,
) -> SetFractionSweep:
    """Fractions of the plane in the set, and worse than without balancer, over μ or Ω.

    Give exactly one of ``mu`` (a common friction coefficient) or ``omega`` (rad/s). Each
    value is one piece of :func:`autobalancer.parallel.map_pieces`: here, on ``workers``
    local processes, or on the Dask cluster at ``scheduler`` (the same numbers wherever).
    """
    if (mu is None) == (omega is None):
        raise ParameterError("give exactly one of mu or omega to sweep")
    name = "mu" if mu is not None else "omega"
    try:
        values = np.asarray(mu if mu is not None else omega, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a list of numbers") from None
    if values.ndim != 1 or values.size == 0:
        raise ParameterError(f"{name} must be a list of at least one value")
    _check_map(params, grid)
    fractions = map_pieces(
        functools.partial(_fractions, params, name, grid),
        [float(v) for v in values],
        workers=workers,
        scheduler=scheduler,
    )
    fin, fworse = (np.array(x) for x in zip(*fractions, strict=True))
    return SetFractionSweep(name, values, fin, fworse)


def _fractions(params: FrictionParams, name: str, grid: int, value: float) -> tuple[float, float]:
    """(in the set, worse than without) fractions of the plane with ``name`` = ``value``."""
    result = equilibrium_set_map(params.replace(**{name: value}), grid)
    return result.fraction_in_set, result.fraction_worse_than_without
