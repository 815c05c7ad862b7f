r"""Equations of motion of the planar ball balancer, in the frame rotating with the drive.

Frame and coordinates
---------------------
The frame :math:`e^1` turns with the rotor, :math:`\theta' = \Omega(t)`. Its first axis
points from the balancer centre B to the unbalance C. The generalised coordinates are

* :math:`x, y` (m): position of B relative to the fixed point A, in rotating components;
* :math:`\beta_i` (rad): angle of ball i from the unbalance, positive with the drive.

Every ball stays on the race, :math:`l_i = L` (the constraint of paper 001, Eq. 3, is
eliminated). With :math:`\rho = (x, y)`, :math:`u_i = (\cos\beta_i, \sin\beta_i)`,
:math:`t_i = (-\sin\beta_i, \cos\beta_i)` and the quarter turn :math:`J(a, b) = (-b, a)`,
the absolute acceleration of B is
:math:`a_B = \rho'' + 2\Omega J\rho' + \Omega' J\rho - \Omega^2\rho`.

Equations (Newton-Euler, identical to Lagrange's equations of the paper's Eq. 2 on
:math:`l_i = L`):

.. math::

    M a_B + m_I e(\Omega' e_2 - \Omega^2 e_1)
        + \sum_i m_i L[(\beta_i'' + \Omega') t_i - (\beta_i' + \Omega)^2 u_i]
        = -k\rho - b(\rho' + \Omega J\rho)

    m_i L\, t_i\cdot a_B + I_i \beta_i'' + (m_i L^2 - 2 J_i L / d_i)\Omega' = L F_{T,i} + Q_i

with :math:`M = M_T + m_I + \sum m_i`, :math:`I_i = m_i L^2 + J_i (2L/d_i)^2` (the ball rolls
without slip, its spin is :math:`\Omega - 2L\beta_i'/d_i`), the tangential resistance
:math:`F_{T,i}` acting at the ball centre with lever arm L, and the viscous drag
:math:`Q_i = -c_i\beta_i'` of the viscous variant. The normal force of the race on ball i,
positive when it pushes the ball towards B, follows from Newton's law for the ball centre:

.. math:: N_i = m_i[L(\beta_i' + \Omega)^2 - a_B\cdot u_i].

All functions are vectorised over leading batch dimensions and accept complex input
(for complex-step derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.friction.params import FrictionParams

__all__ = ["BalancerModel"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BalancerModel:
    """The equations of motion for one parameter set.

    State layout: ``q = (x, y, beta_1 .. beta_n)`` and ``v = dq/dt``, arrays of shape
    ``(..., 2 + n)``. ``omega`` and ``domega`` are the drive speed and acceleration
    (rad/s, rad/s^2), scalars or arrays broadcasting against the batch shape.
    """

    params: FrictionParams

    @property
    def n(self) -> int:
        return self.params.balls

    @property
    def ndof(self) -> int:
        return 2 + self.params.balls

    def _arrays(self):
        p = self.params
        m = np.asarray(p.ball_mass)
        d = np.asarray(p.ball_diameter)
        J = np.asarray(p.ball_inertia)
        return p, m, d, J, p.race_radius

    def mass_matrix(self, q: Array) -> Array:
        """Generalised mass matrix, shape ``(..., 2+n, 2+n)``; symmetric positive definite."""
        p, m, d, J, L = self._arrays()
        beta = q[..., 2:]
        t = np.stack([-np.sin(beta), np.cos(beta)], axis=-2)  # (..., 2, n)
        out = np.zeros((*q.shape[:-1], self.ndof, self.ndof), dtype=np.result_type(q, float))
        out[..., 0, 0] = out[..., 1, 1] = p.total_mass
        out[..., :2, 2:] = m * L * t
        out[..., 2:, :2] = np.swapaxes(out[..., :2, 2:], -1, -2)
        idx = np.arange(2, self.ndof)
        out[..., idx, idx] = m * L**2 + J * (2 * L / d) ** 2
        return out

    def table_acceleration_rest(self, q: Array, v: Array, omega, domega) -> Array:
        """:math:`a_B - \\rho'' = 2\\Omega J\\rho' + \\Omega' J\\rho - \\Omega^2\\rho`, m/s^2."""
        omega = np.asarray(omega)[..., None]
        domega = np.asarray(domega)[..., None]
        rho, drho = q[..., :2], v[..., :2]
        return 2 * omega * _quarter_turn(drho) + domega * _quarter_turn(rho) - omega**2 * rho

    def forces(
        self, q: Array, v: Array, omega, domega, *, viscous: bool = False
    ) -> tuple[Array, Array]:
        """Generalised forces without the ball-race friction, and their velocity Jacobian.

        Returns ``f`` (``(..., 2+n)``, N and N m) with ``M(q) q'' = f + L F_T`` and
        ``df/dv`` (``(..., 2+n, 2+n)``). With ``viscous=True`` the drag ``-c_i beta_i'``
        is included.
        """
        p, m, d, J, L = self._arrays()
        rho, drho = q[..., :2], v[..., :2]
        beta, dbeta = q[..., 2:], v[..., 2:]
        w = np.asarray(omega)
        dw = np.asarray(domega)
        u = np.stack([np.cos(beta), np.sin(beta)], axis=-2)  # (..., 2, n)
        t = np.stack([-np.sin(beta), np.cos(beta)], axis=-2)
        a_rest = self.table_acceleration_rest(q, v, omega, domega)
        spin = dbeta + w[..., None]  # absolute angular speed of each ball centre about B

        f = np.zeros(np.broadcast_shapes(q.shape, v.shape), dtype=np.result_type(q, v, float))
        unbalance = p.unbalance_mass * p.unbalance_eccentricity
        f[..., 0] = -p.total_mass * a_rest[..., 0] + unbalance * w**2
        f[..., 1] = -p.total_mass * a_rest[..., 1] - unbalance * dw
        f[..., :2] -= np.sum(m * L * (dw[..., None, None] * t - spin[..., None, :] ** 2 * u), -1)
        f[..., :2] -= p.support_stiffness * rho + p.support_damping * (
            drho + w[..., None] * _quarter_turn(rho)
        )
        f[..., 2:] = (
            -m * L * np.einsum("...k,...kn->...n", a_rest, t)
            - (m * L**2 - 2 * J * L / d) * dw[..., None]
        )

        dfdv = np.zeros((*f.shape, f.shape[-1]), dtype=f.dtype)
        dfdv[..., 0, 0] = dfdv[..., 1, 1] = -p.support_damping
        dfdv[..., 0, 1] = 2 * p.total_mass * w
        dfdv[..., 1, 0] = -2 * p.total_mass * w
        dfdv[..., :2, 2:] = 2 * m * L * spin[..., None, :] * u
        dfdv[..., 2:, :2] = -2 * (m * L)[:, None] * w[..., None, None] * np.swapaxes(u, -1, -2)
        if viscous:
            c = np.asarray(p.ball_damping)
            f[..., 2:] -= c * dbeta
            idx = np.arange(2, self.ndof)
            dfdv[..., idx, idx] -= c
        return f, dfdv

    def implicit_update(
        self,
        q: Array,
        v: Array,
        omega: float,
        domega: float,
        h: float,
        theta: float,
        *,
        viscous: bool = False,
    ) -> tuple[Array, Array]:
        """Velocity change of one linearly implicit step, without and per unit ball impulse.

        Solves :math:`A\\,\\Delta v = h f + E P`, :math:`A = M - h\theta\\,\\partial f/\\partial v`,
        for a batch ``q, v`` of shape ``(B, 2+n)``. Written in complex form (:math:`z = x + iy`,
        :math:`e_j = e^{i\beta_j}`) it is

        .. math::

            \alpha\\,\\Delta z' + \\sum_j B_j \\Delta\beta_j' = h f_z, \\qquad
            \\mathrm{Re}(\bar C_j \\Delta z') + D_j \\Delta\beta_j' = h f_j + P_j,

        with :math:`\alpha = M + h\theta(b + 2iM\\Omega)`,
        :math:`B_j = m_j L e_j (i - 2h\theta(\beta_j' + \\Omega))`,
        :math:`C_j = m_j L e_j (i + 2h\theta\\Omega)`, :math:`D_j = I_j + h\theta c_j`.
        Eliminating the balls leaves :math:`P w + Q\bar w = g` for :math:`w = \\Delta z'`, solved
        as :math:`w = (\bar P g - Q\bar g) / (|P|^2 - |Q|^2)`. The same equations as
        :meth:`mass_matrix` and :meth:`forces` (a test checks they agree), at a fraction of
        the cost of a dense solve.

        Returns ``dv_free`` (``(B, 2+n)``: the solution for P = 0) and ``dv_per_impulse``
        (``(B, 2+n, n)``: the change per unit impulse on each ball coordinate, N m s).
        """
        p, m, d, J, L = self._arrays()
        z = q[:, 0] + 1j * q[:, 1]
        dz = v[:, 0] + 1j * v[:, 1]
        e = np.cos(q[:, 2:]) + 1j * np.sin(q[:, 2:])
        spin = v[:, 2:] + omega
        mL = m * L
        a_rest = (2j * omega) * dz + (1j * domega) * z - omega**2 * z
        mIe = p.unbalance_mass * p.unbalance_eccentricity
        f_z = (
            -p.total_mass * a_rest
            + mIe * (omega**2 - 1j * domega)
            - _ball_sum(mL * e * (1j * domega - spin**2))
            - p.support_stiffness * z
            - p.support_damping * (dz + 1j * omega * z)
        )
        f_b = -mL * (e.conj() * -1j * a_rest[:, None]).real - (m * L**2 - 2 * J * L / d) * domega
        D = m * L**2 + J * (2 * L / d) ** 2
        if viscous:
            c = np.asarray(p.ball_damping)
            f_b = f_b - c * v[:, 2:]
            D = D + h * theta * c
        D = np.broadcast_to(D, spin.shape)
        alpha = p.total_mass + h * theta * (p.support_damping + 2j * p.total_mass * omega)
        B = mL * e * (1j - 2 * h * theta * spin)
        C = mL * e * (1j + 2 * h * theta * omega)
        B_over_D = B / D
        P = alpha - 0.5 * _ball_sum(B_over_D * C.conj())
        Q = -0.5 * _ball_sum(B_over_D * C)
        det = (P * P.conj()).real - (Q * Q.conj()).real

        def table_solve(g):
            return (P.conj()[:, None] * g - Q[:, None] * g.conj()) / det[:, None]

        n = self.n
        # Column 0: the free step; column 1 + k: a unit impulse on ball k.
        g = np.empty((z.size, 1 + n), dtype=complex)
        g[:, 0] = h * (f_z - _ball_sum(B_over_D * f_b))
        g[:, 1:] = -B_over_D
        w = table_solve(g)
        rhs_b = np.zeros((z.size, n, 1 + n))
        rhs_b[:, :, 0] = h * f_b
        rhs_b[:, np.arange(n), 1 + np.arange(n)] = 1.0
        d_beta = (rhs_b - (C.conj()[:, :, None] * w[:, None, :]).real) / D[:, :, None]
        sol = np.concatenate([w.real[:, None, :], w.imag[:, None, :], d_beta], axis=1)
        return sol[..., 0], sol[..., 1:]

    def normal_forces(self, q: Array, v: Array, a: Array, omega: float, domega: float) -> Array:
        """Normal force N_i of the race on each ball (N, > 0 pushing towards B), ``(B, n)``.

        :math:`N_i = m_i[L(\beta_i' + \\Omega)^2 - a_B\\cdot u_i]`; ``a`` is the generalised
        acceleration, of which only the table part enters :math:`a_B`.
        """
        m, L = np.asarray(self.params.ball_mass), self.params.race_radius
        z = q[:, 0] + 1j * q[:, 1]
        dz = v[:, 0] + 1j * v[:, 1]
        a_b = (a[:, 0] + 1j * a[:, 1]) + (2j * omega) * dz + (1j * domega) * z - omega**2 * z
        radial = (np.exp(-1j * q[:, 2:]) * a_b[:, None]).real
        return m * (L * (v[:, 2:] + omega) ** 2 - radial)

    def viscous_rhs(self, state: Array, omega: float, domega: float = 0.0) -> Array:
        """First-order right-hand side of the viscous variant, ``state = (q, v)``."""
        q, v = state[..., : self.ndof], state[..., self.ndof :]
        f, _ = self.forces(q, v, omega, domega, viscous=True)
        a = np.linalg.solve(self.mass_matrix(q), f[..., None])[..., 0]
        return np.concatenate([v, a], axis=-1)

    def jacobi_integral(self, q: Array, v: Array, omega: float) -> Array:
        """Jacobi integral :math:`T_2 - T_0 + V`, J, computed from the kinematics alone.

        At constant drive speed and without dissipation (b = 0, c = 0, no friction) it is
        conserved. ``T`` is the kinetic energy of table, unbalance and balls (translation and
        rolling spin) in the inertial frame; ``V = k|rho|^2/2``.
        """
        return (
            0.5 * (self.kinetic_energy(q, v, omega) + self.kinetic_energy(q, -v, omega))
            - 2 * self.kinetic_energy(q, np.zeros_like(v), omega)
            + 0.5 * self.params.support_stiffness * np.sum(q[..., :2] ** 2, -1)
        )

    def kinetic_energy(self, q: Array, v: Array, omega: float) -> Array:
        """Inertial kinetic energy, J: every point's absolute velocity is ``r' + Ω J r``."""
        p, m, d, J, L = self._arrays()
        rho, drho = q[..., :2], v[..., :2]
        beta, dbeta = q[..., 2:], v[..., 2:]

        def speed2(r, dr):
            return np.sum((dr + omega * _quarter_turn(r)) ** 2, -1)

        e1 = np.array([p.unbalance_eccentricity, 0.0])
        T = 0.5 * p.table_mass * speed2(rho, drho)
        T = T + 0.5 * p.unbalance_mass * speed2(rho + e1, drho)
        u = np.stack([np.cos(beta), np.sin(beta)], axis=-1)  # (..., n, 2)
        du = np.stack([-np.sin(beta), np.cos(beta)], axis=-1) * dbeta[..., None]
        ball_r = rho[..., None, :] + L * u
        ball_dr = drho[..., None, :] + L * du
        T = T + 0.5 * np.sum(m * speed2(ball_r, ball_dr), -1)
        return T + 0.5 * np.sum(J * (omega - 2 * L * dbeta / d) ** 2, -1)


def _quarter_turn(r: Array) -> Array:
    """J r: the vector r turned by +90 degrees, (x, y) -> (-y, x)."""
    return np.stack([-r[..., 1], r[..., 0]], axis=-1)


def _ball_sum(x: Array) -> Array:
    """Sum over the last (ball) axis of a (B, n) array; faster than np.sum for small n."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        out += x[:, j]
    return out
