r"""Nonlinear equations of motion of the flexible shaft with n ball balancers (paper 000).

Frame and coordinates
---------------------
The frame turns with the shaft at the constant speed ω about the bearing axis Z. Its x
axis points along the first unbalance (the unbalance angles are measured from it). The
coordinates (see :mod:`.layout`) are

* every node's deflection :math:`(x_k, y_k)` in rotating components, and at disk nodes the
  slopes :math:`(s_{x,k}, s_{y,k}) = (dx/dz, dy/dz)`; slopes at other nodes follow from the
  deflections by the static condensation of the shaft (:math:`s = S q`);
* the angle :math:`\varphi_{jl}` of ball l of balancer j in its disk's plane, from the disk's
  body x axis.

They are Cartesian in the rotating frame, hence regular at zero deflection (the paper's
polar coordinates are singular exactly at the balanced state), and the equations are
autonomous.

Kinematics (exact, not linearised)
----------------------------------
A station at node k is tilted by :math:`R_k = R_x(\alpha_k) R_y(\beta_k)` with
:math:`\beta_k = s_{x,k}`, :math:`\alpha_k = -s_{y,k}` (so its normal has the slopes to first
order; the shaft itself is linear Euler-Bernoulli in these slopes). A point mass at offset
:math:`c` in the station plane (a ball on the race :math:`\rho(\cos\varphi, \sin\varphi, 0)`,
an unbalance at :math:`l(\cos\gamma, \sin\gamma, 0)`, the disk's centre of mass at its
eccentricity) sits at :math:`r = u_k + R_k c`. Its absolute acceleration in rotating
components is :math:`a = \ddot r + 2\omega\hat z\times\dot r + \dot\omega\hat z\times r
- \omega^2 r_\perp` (:math:`\dot\omega \ne 0` only under a drive-speed profile). A disk
(inertia :math:`\mathrm{diag}(J_d, J_d, J_p)`, Eq. 50) turns with the body angular velocity

.. math::

    \Omega = \omega R_k^T\hat z + \dot\alpha (\cos\beta, 0, \sin\beta) + \dot\beta (0, 1, 0).

Equations (Kane's form of Lagrange's equations, Eq. 32)
-------------------------------------------------------

.. math::

    R(q, \dot q, \ddot q) = \sum_p m_p \Big(\frac{\partial r_p}{\partial q}\Big)^T a_p
    + \sum_{disks} \Big(\frac{\partial\Omega}{\partial\dot q}\Big)^T
      (J\dot\Omega + \Omega\times J\Omega)
    + K q + \frac{\partial F}{\partial\dot q} = 0,

with the shaft-and-support stiffness K in both planes and the Rayleigh function F of
Eq. 31: support damping :math:`C_i` and disk damping :math:`c_t` on the absolute velocity
of their node, disk damping :math:`c_r` on the absolute rate of its slopes, ball drag
:math:`D_j` on :math:`\dot\varphi`. All functions take a leading batch axis and complex
input (for complex-step derivatives).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.shaft.layout import Layout, layout
from autobalancer.shaft.params import ShaftParams

__all__ = ["ShaftModel"]


@dataclass(frozen=True)
class _Point:
    """A point mass: node, mass (kg), offset radius (m), fixed angle (rad) or ball index."""

    node: int
    mass: float
    radius: float
    angle: float = 0.0
    ball: int | None = None


@dataclass(frozen=True)
class _Disk:
    """A rigid disk: node, inertias (kg m²), tilt damping (N m s) and rim radius (m)."""

    node: int
    diametral: float
    polar: float
    rotational_damping: float
    radius: float


@dataclass(frozen=True)
class ShaftModel:
    """Equations of motion of one parameter set; ``balls=False`` removes the balls."""

    params: ShaftParams
    balls: bool = True
    layout: Layout = field(init=False)
    points: tuple[_Point, ...] = field(init=False)
    disks: tuple[_Disk, ...] = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.balls, bool | np.bool_):
            raise ParameterError(f"balls must be True or False (got {self.balls!r})")
        p = self.params
        lay = layout(p)
        points = [
            _Point(k, mass, 0.0) for k, mass in zip(lay.support_node, p.support_mass, strict=True)
        ]
        disks = []
        for d, k in enumerate(lay.disk_node):
            points.append(_Point(k, p.disk_mass[d], 0.0))
            mass, Ip = p.disk_mass[d], p.disk_polar_inertia[d]
            radius = (2 * Ip / mass) ** 0.5 if mass > 0 else 0.0  # of the thin disk, Ip = mR²/2
            disks.append(_Disk(k, p.disk_diametral_inertia[d], Ip, 0.0, radius))
        for j, k in enumerate(lay.balancer_node):
            mass, R = p.balancer_mass[j], p.balancer_radius[j]
            points.append(_Point(k, mass, p.balancer_eccentricity[j]))
            disks.append(
                _Disk(k, 0.25 * mass * R**2, 0.5 * mass * R**2, p.balancer_rotational_damping[j], R)
            )
            if self.balls:
                for b in range(p.balls_per_balancer):
                    index = j * p.balls_per_balancer + b
                    points.append(_Point(k, p.ball_mass[j], p.race_radius[j], ball=index))
        for t, k in enumerate(lay.unbalance_node):
            points.append(
                _Point(k, p.unbalance_mass[t], p.unbalance_eccentricity[t], p.unbalance_angle[t])
            )
        object.__setattr__(self, "layout", lay)
        object.__setattr__(self, "points", tuple(points))
        object.__setattr__(self, "disks", tuple(disks))

    # -- coordinate bookkeeping -------------------------------------------------------

    @property
    def plane(self) -> int:
        """Master coordinates per bending plane."""
        return self.layout.plane_size

    @property
    def n_balls(self) -> int:
        return self.params.balancers * self.params.balls_per_balancer if self.balls else 0

    @property
    def ndof(self) -> int:
        return 2 * self.plane + self.n_balls

    def deflection(self, q: NDArray, node: int) -> NDArray:
        """Deflection (x, y) of a node in rotating components, shape (..., 2)."""
        D = self.layout.beam.deflection_map[node]
        m = self.plane
        return np.stack([q[..., :m] @ D, q[..., m : 2 * m] @ D], axis=-1)

    def slopes(self, q: NDArray, node: int) -> NDArray:
        """Slopes (dx/dz, dy/dz) of a node, shape (..., 2)."""
        S = self.layout.beam.slope_map[node]
        m = self.plane
        return np.stack([q[..., :m] @ S, q[..., m : 2 * m] @ S], axis=-1)

    def ball_slice(self) -> slice:
        return slice(2 * self.plane, self.ndof)

    def spread_state(self) -> NDArray:
        """Zero deflection, the balls of every balancer evenly spread on their race (no net
        correction), shape (ndof,)."""
        q = np.zeros(self.ndof)
        if self.n_balls:
            p = self.params.balls_per_balancer
            q[self.ball_slice()] = np.tile(2 * np.pi * np.arange(p) / p, self.params.balancers)
        return q

    # -- equations of motion ----------------------------------------------------------

    def _arrays(self) -> dict:
        """Point and disk data as arrays (cached on first use)."""
        cached = self.__dict__.get("_cache")
        if cached is not None:
            return cached
        D_map, S_map = self.layout.beam.deflection_map, self.layout.beam.slope_map
        nodes = np.array([pt.node for pt in self.points])
        ball = np.array([-1 if pt.ball is None else pt.ball for pt in self.points])
        select = np.zeros((len(self.points), max(self.n_balls, 1)))
        for i, b in enumerate(ball):
            if b >= 0:
                select[i, b] = 1.0
        disk_nodes = np.array([d.node for d in self.disks], dtype=int)
        cache = {
            "D": D_map[nodes],
            "S": S_map[nodes],
            "z": self.layout.z[nodes],
            "mass": np.array([pt.mass for pt in self.points]),
            "radius": np.array([pt.radius for pt in self.points]),
            "angle": np.array([pt.angle for pt in self.points]),
            "ball": ball,
            "is_ball": ball >= 0,
            "ball_index": np.clip(ball, 0, None),
            "select": select[:, : self.n_balls],
            "disk_S": S_map[disk_nodes].reshape(len(self.disks), -1),
            "inertia": np.array([[d.diametral, d.diametral, d.polar] for d in self.disks]).reshape(
                len(self.disks), 3
            ),
            "cr": np.array([d.rotational_damping for d in self.disks]),
        }
        object.__setattr__(self, "_cache", cache)
        return cache

    def _point_angles(self, A: dict, q: NDArray, qd: NDArray, qdd: NDArray):
        """Tilt (α, β) and in-plane angle φ of every point, with first and second rates."""
        m = self.plane
        S = A["S"]
        beta = (q[:, :m] @ S.T, qd[:, :m] @ S.T, qdd[:, :m] @ S.T)
        alpha = tuple(-(x[:, m : 2 * m] @ S.T) for x in (q, qd, qdd))
        if self.n_balls:
            cols = A["ball_index"]
            is_ball = A["is_ball"]
            phi = np.where(is_ball, q[:, 2 * m :][:, cols], A["angle"])
            dphi = np.where(is_ball, qd[:, 2 * m :][:, cols], 0.0)
            ddphi = np.where(is_ball, qdd[:, 2 * m :][:, cols], 0.0)
        else:
            phi = np.broadcast_to(A["angle"], beta[0].shape).astype(beta[0].dtype)
            dphi = ddphi = np.zeros_like(beta[0])
        return alpha, beta, (phi, dphi, ddphi)

    def residual(
        self,
        q: NDArray,
        qd: NDArray,
        qdd: NDArray,
        omega: NDArray | None = None,
        omega_dot: NDArray | None = None,
    ) -> NDArray:
        """R(q, q', q''), generalised forces (N, N m), shape (B, ndof); zero on motions.

        ``omega`` (B,) overrides the shaft speed row by row (default: ``params.omega``);
        ``omega_dot`` (B,) is the drive's angular acceleration dω/dt (rad/s², default 0),
        for speed profiles: it adds the Euler term ω̇ ẑ × r to every point's acceleration
        and ω̇ Rᵀẑ to every disk's angular acceleration.
        """
        p = self.params
        if omega is None:
            w = wv = p.omega
        else:
            wv = np.asarray(omega, dtype=float)
            w = wv[:, None]
        wd = 0.0 if omega_dot is None else np.asarray(omega_dot, dtype=float)[:, None]
        m = self.plane
        A = self._arrays()
        D, S = A["D"], A["S"]
        dtype = np.result_type(q, qd, qdd, float)
        out = np.zeros(np.broadcast_shapes(q.shape, qd.shape, qdd.shape), dtype=dtype)
        qx, qy = q[:, :m], q[:, m : 2 * m]
        vx, vy = qd[:, :m], qd[:, m : 2 * m]

        # point masses, all at once: arrays (B, P) and (B, P, 3)
        (al, dal, ddal), (be, dbe, ddbe), (ph, dph, ddph) = self._point_angles(A, q, qd, qdd)
        at_rest = not (np.any(qd) or np.any(qdd))  # static residuals and their K
        g = _offset_derivatives(al, be, ph, A["radius"], second=not at_rest)
        u = [qx @ D.T, qy @ D.T]
        r_perp = [u[0] + g["0"][0], u[1] + g["0"][1]]
        if at_rest:
            acc = [-(w**2) * r_perp[0], -(w**2) * r_perp[1], 0.0]
        else:
            du = [vx @ D.T, vy @ D.T]
            ddu = [qdd[:, :m] @ D.T, qdd[:, m : 2 * m] @ D.T]
            rates = {"a": dal, "b": dbe, "p": dph}
            acc = [None, None, None]
            rd = [du[0], du[1], 0.0]
            for c in range(3):
                rd[c] = rd[c] + g["a"][c] * dal + g["b"][c] * dbe + g["p"][c] * dph
            for c in range(3):
                second = g["a"][c] * ddal + g["b"][c] * ddbe + g["p"][c] * ddph
                for key in ("aa", "bb", "pp"):
                    second = second + g[key][c] * rates[key[0]] ** 2
                for key in ("ab", "ap", "bp"):
                    second = second + 2 * g[key][c] * rates[key[0]] * rates[key[1]]
                acc[c] = second + (ddu[c] if c < 2 else 0.0)
            acc[0] = acc[0] - 2 * w * rd[1] - w**2 * r_perp[0]
            acc[1] = acc[1] + 2 * w * rd[0] - w**2 * r_perp[1]
        acc[0] = acc[0] - wd * r_perp[1]
        acc[1] = acc[1] + wd * r_perp[0]
        f = [A["mass"] * a for a in acc]
        f_a = f[0] * g["a"][0] + f[1] * g["a"][1] + f[2] * g["a"][2]
        f_b = f[0] * g["b"][0] + f[1] * g["b"][1] + f[2] * g["b"][2]
        out[:, :m] += f[0] @ D + f_b @ S
        out[:, m : 2 * m] += f[1] @ D - f_a @ S
        if self.n_balls:
            f_p = f[0] * g["p"][0] + f[1] * g["p"][1] + f[2] * g["p"][2]
            out[:, 2 * m :] += f_p @ A["select"]

        if self.disks:
            Sd = A["disk_S"]
            be, dbe, ddbe = qx @ Sd.T, vx @ Sd.T, qdd[:, :m] @ Sd.T
            al, dal, ddal = -(qy @ Sd.T), -(vy @ Sd.T), -(qdd[:, m : 2 * m] @ Sd.T)
            ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
            # body angular velocity and its body-frame rate (see the module docstring)
            Om = (w * -sb * ca + cb * dal, w * sa + dbe, w * cb * ca + sb * dal)
            Om_dot = (
                w * (sb * sa * dal - cb * ca * dbe) + cb * ddal - sb * dal * dbe - wd * sb * ca,
                w * ca * dal + ddbe + wd * sa,
                w * (-cb * sa * dal - sb * ca * dbe) + sb * ddal + cb * dal * dbe + wd * cb * ca,
            )
            J = A["inertia"]
            JOm = (J[:, 0] * Om[0], J[:, 1] * Om[1], J[:, 2] * Om[2])
            torque = (
                J[:, 0] * Om_dot[0] + Om[1] * JOm[2] - Om[2] * JOm[1],
                J[:, 1] * Om_dot[1] + Om[2] * JOm[0] - Om[0] * JOm[2],
                J[:, 2] * Om_dot[2] + Om[0] * JOm[1] - Om[1] * JOm[0],
            )
            t_alpha = torque[0] * cb + torque[2] * sb
            out[:, :m] += torque[1] @ Sd
            out[:, m : 2 * m] += -t_alpha @ Sd
            cr = A["cr"]
            if np.any(cr):
                sx, sy = qx @ Sd.T, qy @ Sd.T
                out[:, :m] += (cr * ((vx @ Sd.T) - w * sy)) @ Sd
                out[:, m : 2 * m] += (cr * ((vy @ Sd.T) + w * sx)) @ Sd

        K = self.layout.beam.stiffness
        out[:, :m] += qx @ K
        out[:, m : 2 * m] += qy @ K
        if self.layout.massive:
            out[:, : 2 * m] += self._shaft_inertia(q, qd, qdd, w, wd)
        D_map = self.layout.beam.deflection_map
        for node, c in self._translational_dampers():
            Dn = D_map[node]
            ux, uy = qx @ Dn, qy @ Dn
            out[:, :m] += (c * ((vx @ Dn) - wv * uy))[:, None] * Dn
            out[:, m : 2 * m] += (c * ((vy @ Dn) + wv * ux))[:, None] * Dn
        if self.n_balls:
            out[:, 2 * m :] += self.ball_drag() * qd[:, 2 * m :]
        return out

    def _shaft_inertia(self, q, qd, qdd, w, wd) -> NDArray:
        r"""The inertia forces of the shaft's own mass on both planes' masters, (B, 2m).

        Its translation (consistent mass :math:`M_T`, ρA) moves as the point masses on the
        axis do, and each cross-section (diametral :math:`M_R`, ρI; polar :math:`2M_R`)
        as a thin disk does, linearised in the slopes (the disk terms of the module
        docstring, small angles; the gyroscopic coupling :math:`(2J_d - J_p)\omega`
        vanishes for :math:`J_p = 2J_d` and leaves the stiffening
        :math:`(J_p - J_d)\omega^2`):

        .. math::

            x:\; M_T(\ddot x - 2\omega\dot y - \omega^2 x - \dot\omega y)
                + M_R(\ddot x + \omega^2 x - \dot\omega y),

            y:\; M_T(\ddot y + 2\omega\dot x - \omega^2 y + \dot\omega x)
                + M_R(\ddot y + \omega^2 y - \dot\omega x).
        """
        m = self.plane
        Mt, Mr = self.layout.translational_mass, self.layout.rotary_mass
        x, y = q[:, :m], q[:, m : 2 * m]
        vx, vy = qd[:, :m], qd[:, m : 2 * m]
        ax, ay = qdd[:, :m], qdd[:, m : 2 * m]
        w2 = w**2
        fx = (ax - 2 * w * vy - w2 * x - wd * y) @ Mt + (ax + w2 * x - wd * y) @ Mr
        fy = (ay + 2 * w * vx - w2 * y + wd * x) @ Mt + (ay + w2 * y - wd * x) @ Mr
        return np.concatenate([fx, fy], axis=1)

    def _translational_dampers(self) -> list[tuple[int, float]]:
        p = self.params
        dampers = list(zip(self.layout.support_node, p.support_damping, strict=True))
        for j, k in enumerate(self.layout.balancer_node):
            dampers.append((k, p.balancer_translational_damping[j]))
        return [(k, c) for k, c in dampers if c]

    def ball_drag(self) -> NDArray:
        """Fluid drag D of every ball coordinate (N m s), in ball order."""
        p = self.params
        return np.repeat(np.asarray(p.ball_damping), p.balls_per_balancer)

    def mass_matrix(self, q: NDArray) -> NDArray:
        """M(q) = dR/dq'', shape (B, ndof, ndof), symmetric positive definite."""
        B, d = q.shape
        unit = np.broadcast_to(np.eye(d), (B, d, d)).reshape(B * d, d)
        qq = np.repeat(q, d, axis=0)
        zero = np.zeros_like(qq)
        # R is linear in q'': M e_i = R(q, 0, e_i) - R(q, 0, 0)
        base = self.residual(q, np.zeros_like(q), np.zeros_like(q))
        cols = self.residual(qq, zero, unit).reshape(B, d, d) - base[:, None, :]
        return np.swapaxes(cols, 1, 2)

    def acceleration(self, q: NDArray, qd: NDArray) -> NDArray:
        """q'' from the equations of motion, shape (B, ndof)."""
        h = self.residual(q, qd, np.zeros_like(q))
        return -np.linalg.solve(self.mass_matrix(q), h[..., None])[..., 0]

    def static_residual(self, q: NDArray, omega: NDArray | None = None) -> NDArray:
        """R(q, 0, 0): zero exactly at equilibria in the rotating frame."""
        zero = np.zeros(q.shape)
        return self.residual(q, zero, zero, omega)

    # -- energy -----------------------------------------------------------------------

    def positions(self, q: NDArray) -> list[NDArray]:
        """Rotating-frame position (B, 3) of every point mass, in :attr:`points` order."""
        A = self._arrays()
        m = self.plane
        zero = np.zeros_like(q)
        (al, _, _), (be, _, _), (ph, _, _) = self._point_angles(A, q, zero, zero)
        g = _offset_derivatives(al, be, ph, A["radius"])["0"]
        x = q[:, :m] @ A["D"].T + g[0]
        y = q[:, m : 2 * m] @ A["D"].T + g[1]
        zz = A["z"] + g[2]
        return [np.stack([x[:, i], y[:, i], zz[:, i]], -1) for i in range(len(self.points))]

    def disk_rotations(self, q: NDArray) -> list[NDArray]:
        """Rotation matrix (B, 3, 3) of every disk relative to the rotating frame."""
        out = []
        for disk in self.disks:
            s = self.slopes(q, disk.node)
            out.append(_rot_x(-s[:, 1]) @ _rot_y(s[:, 0]))
        return out

    def potential_energy(self, q: NDArray) -> NDArray:
        """Strain energy of the shaft and the supports, J."""
        m = self.plane
        K = self.layout.beam.stiffness
        qx, qy = q[:, :m], q[:, m : 2 * m]
        return 0.5 * (np.einsum("bi,ij,bj->b", qx, K, qx) + np.einsum("bi,ij,bj->b", qy, K, qy))


def _rot_x(a: NDArray) -> NDArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def _rot_y(b: NDArray) -> NDArray:
    c, s = np.cos(b), np.sin(b)
    o, z = np.ones_like(b), np.zeros_like(b)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def _offset_derivatives(
    alpha: NDArray, beta: NDArray, phi: NDArray, radius: NDArray, second: bool = True
) -> dict:
    r"""g = R_x(α) R_y(β) ρ(cos φ, sin φ, 0) and its first and second partial derivatives.

    With :math:`c_x = ρ\cos φ`, :math:`c_y = ρ\sin φ`: :math:`g = c_x f_1(α, β) + c_y f_2(α)`,
    :math:`f_1 = (\cos β, \sin α \sin β, -\cos α \sin β)`, :math:`f_2 = (0, \cos α, \sin α)`.
    Keys: "0", "a", "b", "p", and with ``second`` "aa", "ab", "ap", "bb", "bp", "pp" (a: α,
    b: β, p: φ); each a tuple of the three components, arrays broadcast from the inputs.
    """
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    X, Y = radius * np.cos(phi), radius * np.sin(phi)
    f1 = (cb, sa * sb, -ca * sb)
    f1_a = (0.0, ca * sb, sa * sb)
    f1_b = (-sb, sa * cb, -ca * cb)
    f1_aa = (0.0, -sa * sb, ca * sb)
    f1_ab = (0.0, ca * cb, sa * cb)
    f1_bb = (-cb, -sa * sb, ca * sb)
    f2 = (0.0, ca, sa)
    f2_a = (0.0, -sa, ca)
    f2_aa = (0.0, -ca, -sa)

    def comb(a, fa, b, fb):
        return tuple(a * x + b * y for x, y in zip(fa, fb, strict=True))

    zero = (0.0, 0.0, 0.0)
    first = {
        "0": comb(X, f1, Y, f2),
        "a": comb(X, f1_a, Y, f2_a),
        "b": comb(X, f1_b, 0.0, zero),
        "p": comb(-Y, f1, X, f2),
    }
    if not second:
        return first
    return first | {
        "aa": comb(X, f1_aa, Y, f2_aa),
        "ab": comb(X, f1_ab, 0.0, zero),
        "ap": comb(-Y, f1_a, X, f2_a),
        "bb": comb(X, f1_bb, 0.0, zero),
        "bp": comb(-Y, f1_b, 0.0, zero),
        "pp": comb(-X, f1, -Y, f2),
    }
