r"""Isolated equilibria of the viscous balancer and their stability.

With a viscous drag torque :math:`-c_i\beta_i'` instead of dry friction, a ball rests only
where the tangential force on it vanishes, :math:`x\sin\beta_i - y\cos\beta_i = 0`: the
whirl :math:`z = HU` is zero (the *balanced* equilibria) or every ball lies on the line of
the whirl, :math:`\beta_i = \varphi + \sigma_i\pi` with :math:`\varphi = \arg z` (the
*non-balancing* equilibria). Both families are found in closed form:

* balanced (n = 2): :math:`m_1 e^{i\beta_1} + m_2 e^{i\beta_2} = -m_I e / L`, a triangle
  closure with two mirror solutions when :math:`|m_1 - m_2| \le m_I e / L \le m_1 + m_2`;
* non-balancing: for each sign pattern, :math:`S = L\sum_i s_i m_i` (:math:`s_i = \pm 1`),
  :math:`H = |H|e^{i\gamma}` and :math:`\varrho = |z|/|H| > 0`,

  .. math:: \varrho^2 - 2\varrho S\cos\gamma + S^2 - (m_I e)^2 = 0, \qquad
            e^{-i\varphi} = (\varrho e^{-i\gamma} - S) / (m_I e).

Stability follows from the eigenvalues of the Jacobian of the first-order system at the
equilibrium, computed by complex-step differentiation (exact to round-off, no step-size
error).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from autobalancer.errors import ConvergenceError
from autobalancer.friction.equilibrium_set import damped_eigenfrequency, receptance, whirl
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.params import FrictionParams
from autobalancer.numerics.complex_step import STEP
from autobalancer.numerics.complex_step import jacobian as complex_step_jacobian
from autobalancer.numerics.stability import Verdict, verdict
from autobalancer.results import Result, Table

__all__ = [
    "ViscousAnalysis",
    "ViscousEquilibrium",
    "analyse_viscous",
    "critical_speed",
    "jacobian",
    "viscous_equilibria",
]


@dataclass(frozen=True)
class ViscousEquilibrium:
    """One isolated equilibrium of the viscous balancer.

    ``beta`` (rad, wrapped to [0, 2π)), ``amplitude`` (m), ``eigenvalues`` (1/s),
    ``kind`` is ``"balanced"`` or ``"unbalanced"``, ``residual`` the largest
    generalised force left at the state (N).
    """

    kind: str
    beta: tuple[float, ...]
    x: float
    y: float
    eigenvalues: NDArray
    residual: float

    @property
    def amplitude(self) -> float:
        return math.hypot(self.x, self.y)

    @cached_property
    def _verdict(self) -> Verdict:
        return verdict(self.eigenvalues)

    @property
    def max_real_eigenvalue(self) -> float:
        """The growth rate of :func:`~autobalancer.numerics.stability.verdict`, 1/s."""
        return self._verdict.growth

    @property
    def stable(self) -> bool:
        """The verdict of :func:`~autobalancer.numerics.stability.verdict`."""
        return self._verdict.stable

    def to_dict(self) -> dict:
        out = {"kind": self.kind}
        out.update({f"beta{i + 1}": b for i, b in enumerate(self.beta)})
        out.update(
            amplitude=self.amplitude,
            x=self.x,
            y=self.y,
            stable=self.stable,
            max_real_eigenvalue=self.max_real_eigenvalue,
            residual=self.residual,
        )
        return out


def jacobian(model: BalancerModel, state: NDArray, omega: float) -> NDArray:
    """Exact Jacobian of :meth:`BalancerModel.viscous_rhs` by complex-step differentiation."""
    return complex_step_jacobian(lambda s: model.viscous_rhs(s, omega), state)


def _balanced_angles(params: FrictionParams) -> list[tuple[float, ...]]:
    """Ball angles of the balanced equilibria (isolated only for two balls)."""
    if params.balls != 2:
        return []
    m1, m2 = params.ball_mass
    A = params.unbalance_mass * params.unbalance_eccentricity / params.race_radius
    if A == 0 or not abs(m1 - m2) <= A <= m1 + m2:
        return []
    cos_b2 = np.clip((m1**2 - A**2 - m2**2) / (2 * A * m2), -1.0, 1.0)
    out = []
    for sign in (1.0, -1.0):
        b2 = sign * math.acos(cos_b2)
        b1 = np.angle(-A - m2 * np.exp(1j * b2))
        out.append((float(b1), float(b2)))
    return out


def _unbalanced_angles(params: FrictionParams) -> list[tuple[float, ...]]:
    """Ball angles of the non-balancing equilibria: every ball on the line of the whirl."""
    mIe = params.unbalance_mass * params.unbalance_eccentricity
    if mIe == 0:
        return []
    H = receptance(params)
    gamma = np.angle(H)
    m = np.asarray(params.ball_mass)
    out = []
    for signs in itertools.product((0, 1), repeat=params.balls):
        S = params.race_radius * float(np.sum(m * (1 - 2 * np.asarray(signs))))
        disc = mIe**2 - (S * math.sin(gamma)) ** 2
        if disc < 0:
            continue
        for root in {S * math.cos(gamma) + math.sqrt(disc), S * math.cos(gamma) - math.sqrt(disc)}:
            if root <= 0:
                continue
            phi = -np.angle((root * np.exp(-1j * gamma) - S) / mIe)
            out.append(tuple(float(phi + np.pi * s) for s in signs))
    return out


def viscous_equilibria(params: FrictionParams) -> list[ViscousEquilibrium]:
    """Every isolated equilibrium of the viscous variant with its eigenvalues.

    For more than two balls the balanced equilibria form a continuum (not isolated) and
    are not listed; the non-balancing ones are.

    The residual forces, the complex steps of every Jacobian and the eigenvalues are
    evaluated for all the equilibria at once (one batch each; each row the same numbers
    as evaluated alone).
    """
    model = BalancerModel(params)
    kinds, states = [], []
    for kind, angle_sets in (
        ("balanced", _balanced_angles(params)),
        ("unbalanced", _unbalanced_angles(params)),
    ):
        for angles in angle_sets:
            beta = np.mod(np.asarray(angles), 2 * np.pi)
            z = complex(whirl(params, beta))
            if kind == "balanced":
                z = 0j  # exactly: U(beta) = 0 up to round-off
            elif not (np.all(np.isfinite(beta)) and np.isfinite(z)):
                continue  # undamped at the natural frequency: no bounded whirl
            kinds.append(kind)
            states.append(np.concatenate([[z.real, z.imag], beta, np.zeros(model.ndof)]))
    if not states:
        return []
    state = np.array(states)  # (E, 2 ndof)
    residuals = np.max(np.abs(_static_force(model, state)), axis=-1)
    size = state.shape[1]
    # One complex step per column of each Jacobian (complex_step.jacobian), all in one batch.
    steps = state.astype(complex)[:, None, :] + 1j * STEP * np.eye(size)
    rhs = model.viscous_rhs(steps.reshape(-1, size), params.omega).reshape(steps.shape)
    eigenvalues = np.linalg.eigvals(np.swapaxes(rhs.imag / STEP, -1, -2))
    return [
        ViscousEquilibrium(
            kind,
            tuple(float(b) for b in row[2 : model.ndof]),
            float(row[0]),
            float(row[1]),
            eig,
            float(residual),
        )
        for kind, row, eig, residual in zip(kinds, state, eigenvalues, residuals, strict=True)
    ]


def _static_force(model: BalancerModel, state: NDArray) -> NDArray:
    q, v = state[..., : model.ndof], state[..., model.ndof :]
    f, _ = model.forces(q, v, model.params.omega, 0.0, viscous=True)
    return f


def balanced_max_real_eigenvalue(params: FrictionParams) -> float | None:
    """Largest real part of the eigenvalues at the balanced equilibrium (None if none)."""
    balanced = [e for e in viscous_equilibria(params) if e.kind == "balanced"]
    return balanced[0].max_real_eigenvalue if balanced else None


def critical_speed(
    params: FrictionParams, omega_min: float | None = None, omega_max: float | None = None
) -> float:
    """Drive speed (rad/s) above which the balanced equilibrium is asymptotically stable.

    Scans ``[omega_min, omega_max]`` (default 0.2 to 5 times sqrt(k/M)) and refines the
    last change from unstable to stable with Brent's method.
    """
    wn = math.sqrt(params.support_stiffness / params.total_mass)
    lo = 0.2 * wn if omega_min is None else omega_min
    hi = 5.0 * wn if omega_max is None else omega_max

    def growth(w: float) -> float:
        value = balanced_max_real_eigenvalue(params.replace(omega=w))
        if value is None:
            raise ConvergenceError(
                "no balanced equilibrium: the balls cannot cancel the unbalance "
                "(m_I e > L * sum of ball masses)"
            )
        return value

    speeds = np.geomspace(lo, hi, 121)
    values = np.array([growth(w) for w in speeds])
    unstable = np.nonzero(values >= 0)[0]
    if unstable.size == 0:
        return float(lo)
    last = unstable[-1]
    if last == speeds.size - 1:
        raise ConvergenceError(f"the balanced equilibrium is unstable up to omega = {hi:g} rad/s")
    return float(brentq(growth, speeds[last], speeds[last + 1], xtol=1e-9, rtol=1e-12))


@dataclass(frozen=True)
class ViscousAnalysis(Result):
    """The viscous variant of the balancer at speed ``omega`` (rad/s): its isolated
    equilibria, the table's damped eigenfrequency ``omega_d`` and the ``critical_speed``
    above which the balanced state is stable (rad/s; None where it was not found)."""

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "omega_d": "damped eigenfrequency of the table with the balls, rad/s",
        "critical_speed": "speed above which the balanced state is stable, rad/s (or null)",
        "equilibria": (
            "each: kind ('balanced' or 'unbalanced'), beta1.. (rad, in [0, 2π)), amplitude, "
            "x, y (m), stable, max_real_eigenvalue (1/s), residual (N)"
        ),
    }

    omega: float
    omega_d: float
    critical_speed: float | None
    equilibria: list[ViscousEquilibrium]

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "omega_d": self.omega_d,
            "critical_speed": self.critical_speed,
            "equilibria": [e.to_dict() for e in self.equilibria],
        }

    def columns(self) -> Table:
        """One row per equilibrium, the keys of ``equilibria`` in :meth:`to_dict`."""
        rows = [e.to_dict() for e in self.equilibria]
        keys = rows[0] if rows else ["kind", "amplitude", "stable", "max_real_eigenvalue"]
        return {key: [row[key] for row in rows] for key in keys}


def analyse_viscous(params: FrictionParams) -> ViscousAnalysis:
    """:func:`viscous_equilibria`, the damped eigenfrequency and :func:`critical_speed`."""
    try:
        w_crit: float | None = critical_speed(params)
    except ConvergenceError:
        w_crit = None
    return ViscousAnalysis(
        params.omega, damped_eigenfrequency(params), w_crit, viscous_equilibria(params)
    )
