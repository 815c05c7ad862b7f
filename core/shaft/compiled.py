r"""The shaft's equations of motion compiled with numba, for time integration.

:meth:`ShaftModel.residual <autobalancer.shaft.model.ShaftModel.residual>` is written for
batches of states and pays numpy's per-call overhead (about 0.3 ms for one state); a time
response needs some 10⁵ evaluations. :func:`residual` computes the same
:math:`R(q, \dot q, \ddot q, t)` for one state in compiled scalar loops (a few µs), for a
drive speed :math:`\omega(t)` that is piecewise linear in t. The equations are those of
:mod:`autobalancer.shaft.model` (see there); a test checks that both agree to rounding at
random states. :func:`iteration_matrix` gives the Newton matrix of the generalized-α
method, each column one complex-step derivative of :func:`residual` (exact, no step-size
error).

Arrays are packed once per model by :func:`pack` into :class:`ShaftData`.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft.model import ShaftModel

__all__ = ["ShaftData", "iteration_matrix", "pack", "residual", "speed"]

_STEP = 1e-30  # complex step


class ShaftData(NamedTuple):
    """The model's constant arrays (SI units). P point masses, m masters per plane.

    ``deflection``/``slope`` (P, m) map one plane's masters to a point's deflection and
    slope; ``ball`` (P,) is the ball coordinate of a point or -1; ``disk_slope`` (n, m);
    ``inertia`` (n, 3) = (J_d, J_d, J_p); ``dampers`` (k, m) deflection maps of the
    translational dampers with coefficients ``damping`` (k,); ``drag`` the ball drag D;
    the drive speed is ``speeds`` (rad/s) at ``times`` (s), linear in between and constant
    outside.
    """

    plane: int
    deflection: NDArray
    slope: NDArray
    mass: NDArray
    radius: NDArray
    angle: NDArray
    ball: NDArray
    disk_slope: NDArray
    inertia: NDArray
    rotational_damping: NDArray
    stiffness: NDArray
    dampers: NDArray
    damping: NDArray
    drag: NDArray
    times: NDArray
    speeds: NDArray


def pack(model: ShaftModel, times=(0.0,), speeds: tuple[float, ...] | None = None) -> ShaftData:
    """:class:`ShaftData` of ``model``; the speed profile defaults to the constant ω."""
    A = model._arrays()
    dampers = model._translational_dampers()
    D_map = model.layout.beam.deflection_map
    m = model.plane
    speeds = (model.params.omega,) if speeds is None else speeds
    return ShaftData(
        plane=m,
        deflection=np.ascontiguousarray(A["D"], dtype=float),
        slope=np.ascontiguousarray(A["S"], dtype=float),
        mass=np.asarray(A["mass"], dtype=float),
        radius=np.asarray(A["radius"], dtype=float),
        angle=np.asarray(A["angle"], dtype=float),
        ball=np.asarray(A["ball"], dtype=np.int64),
        disk_slope=np.ascontiguousarray(A["disk_S"], dtype=float).reshape(-1, m),
        inertia=np.ascontiguousarray(A["inertia"], dtype=float).reshape(-1, 3),
        rotational_damping=np.asarray(A["cr"], dtype=float),
        stiffness=np.ascontiguousarray(model.layout.beam.stiffness, dtype=float),
        dampers=np.array([D_map[k] for k, _ in dampers], dtype=float).reshape(-1, m),
        damping=np.array([c for _, c in dampers], dtype=float),
        drag=np.asarray(model.ball_drag(), dtype=float).reshape(-1),
        times=np.asarray(times, dtype=float),
        speeds=np.asarray(speeds, dtype=float),
    )


@numba.njit(cache=True)
def speed(t: float, times: NDArray, speeds: NDArray) -> tuple[float, float]:
    """ω(t) (rad/s) and dω/dt (rad/s²) of the piecewise-linear profile."""
    if times.size == 1 or t <= times[0]:
        return speeds[0], 0.0
    if t >= times[-1]:
        return speeds[-1], 0.0
    k = np.searchsorted(times, t, side="right") - 1
    slope = (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
    return speeds[k] + slope * (t - times[k]), slope


@numba.njit(cache=True)
def _dot(row, x, start):
    s = 0.0 * x[start]
    for i in range(row.size):
        s += row[i] * x[start + i]
    return s


@numba.njit(cache=True)
def residual(q, v, a, t, data):
    r"""R(q, q', q'', t) of one state (N, N m), float or complex; see the module doc."""
    m = data.plane
    w, wd = speed(t, data.times, data.speeds)
    out = np.zeros(q.size, dtype=q.dtype)
    for p in range(data.mass.size):
        D, S = data.deflection[p], data.slope[p]
        be, dbe, ddbe = _dot(S, q, 0), _dot(S, v, 0), _dot(S, a, 0)
        al, dal, ddal = -_dot(S, q, m), -_dot(S, v, m), -_dot(S, a, m)
        b = data.ball[p]
        if b >= 0:
            ph, dph, ddph = q[2 * m + b], v[2 * m + b], a[2 * m + b]
        else:
            ph, dph, ddph = data.angle[p] + 0.0 * q[0], 0.0 * q[0], 0.0 * q[0]
        ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
        X, Y = data.radius[p] * np.cos(ph), data.radius[p] * np.sin(ph)
        # g = X f1(α, β) + Y f2(α) and its partial derivatives (model._offset_derivatives)
        g0 = (X * cb, X * sa * sb + Y * ca, -X * ca * sb + Y * sa)
        ga = (0.0 * X, X * ca * sb - Y * sa, X * sa * sb + Y * ca)
        gb = (-X * sb, X * sa * cb, -X * ca * cb)
        gp = (-Y * cb, -Y * sa * sb + X * ca, Y * ca * sb + X * sa)
        gaa = (0.0 * X, -X * sa * sb - Y * ca, X * ca * sb - Y * sa)
        gab = (0.0 * X, X * ca * cb, X * sa * cb)
        gap = (0.0 * X, -Y * ca * sb - X * sa, -Y * sa * sb + X * ca)
        gbb = (-X * cb, -X * sa * sb, X * ca * sb)
        gbp = (Y * sb, -Y * sa * cb, Y * ca * cb)
        gpp = (-X * cb, -X * sa * sb - Y * ca, X * ca * sb - Y * sa)
        ux, uy = _dot(D, q, 0) + g0[0], _dot(D, q, m) + g0[1]
        rd = (
            _dot(D, v, 0) + ga[0] * dal + gb[0] * dbe + gp[0] * dph,
            _dot(D, v, m) + ga[1] * dal + gb[1] * dbe + gp[1] * dph,
        )
        acc = [0.0 * X, 0.0 * X, 0.0 * X]
        for c in range(3):
            acc[c] = (
                ga[c] * ddal
                + gb[c] * ddbe
                + gp[c] * ddph
                + gaa[c] * dal * dal
                + gbb[c] * dbe * dbe
                + gpp[c] * dph * dph
                + 2.0 * (gab[c] * dal * dbe + gap[c] * dal * dph + gbp[c] * dbe * dph)
            )
        acc[0] += _dot(D, a, 0) - 2.0 * w * rd[1] - w * w * ux - wd * uy
        acc[1] += _dot(D, a, m) + 2.0 * w * rd[0] - w * w * uy + wd * ux
        f0, f1, f2 = data.mass[p] * acc[0], data.mass[p] * acc[1], data.mass[p] * acc[2]
        f_a = f0 * ga[0] + f1 * ga[1] + f2 * ga[2]
        f_b = f0 * gb[0] + f1 * gb[1] + f2 * gb[2]
        for i in range(m):
            out[i] += f0 * D[i] + f_b * S[i]
            out[m + i] += f1 * D[i] - f_a * S[i]
        if b >= 0:
            out[2 * m + b] += f0 * gp[0] + f1 * gp[1] + f2 * gp[2]
    for j in range(data.inertia.shape[0]):
        Sd, J = data.disk_slope[j], data.inertia[j]
        be, dbe, ddbe = _dot(Sd, q, 0), _dot(Sd, v, 0), _dot(Sd, a, 0)
        al, dal, ddal = -_dot(Sd, q, m), -_dot(Sd, v, m), -_dot(Sd, a, m)
        ca, sa, cb, sb = np.cos(al), np.sin(al), np.cos(be), np.sin(be)
        O0, O1, O2 = w * -sb * ca + cb * dal, w * sa + dbe, w * cb * ca + sb * dal
        D0 = w * (sb * sa * dal - cb * ca * dbe) + cb * ddal - sb * dal * dbe - wd * sb * ca
        D1 = w * ca * dal + ddbe + wd * sa
        D2 = w * (-cb * sa * dal - sb * ca * dbe) + sb * ddal + cb * dal * dbe + wd * cb * ca
        T0 = J[0] * D0 + O1 * J[2] * O2 - O2 * J[1] * O1
        T1 = J[1] * D1 + O2 * J[0] * O0 - O0 * J[2] * O2
        T2 = J[2] * D2 + O0 * J[1] * O1 - O1 * J[0] * O0
        t_alpha = T0 * cb + T2 * sb
        cr = data.rotational_damping[j]
        tx = T1 + cr * (dbe + w * al)  # cr (ṡx - ω sy) with sy = -α
        ty = -t_alpha + cr * (-dal + w * be)  # cr (ṡy + ω sx)
        for i in range(m):
            out[i] += tx * Sd[i]
            out[m + i] += ty * Sd[i]
    K = data.stiffness
    for i in range(m):
        sx = 0.0 * q[0]
        sy = 0.0 * q[0]
        for k in range(m):
            sx += q[k] * K[k, i]
            sy += q[m + k] * K[k, i]
        out[i] += sx
        out[m + i] += sy
    for k in range(data.damping.size):
        Dn, c = data.dampers[k], data.damping[k]
        fx = c * (_dot(Dn, v, 0) - w * _dot(Dn, q, m))
        fy = c * (_dot(Dn, v, m) + w * _dot(Dn, q, 0))
        for i in range(m):
            out[i] += fx * Dn[i]
            out[m + i] += fy * Dn[i]
    for b in range(data.drag.size):
        out[2 * m + b] += data.drag[b] * v[2 * m + b]
    return out


@numba.njit(cache=True)
def iteration_matrix(q, v, a, t, data, kq, kv):
    r""":math:`\partial R/\partial\ddot q + k_v\,\partial R/\partial\dot q
    + k_q\,\partial R/\partial q`, one complex step per column."""
    d = q.size
    out = np.empty((d, d))
    qc, vc, ac = q.astype(np.complex128), v.astype(np.complex128), a.astype(np.complex128)
    for j in range(d):
        qc[j] += 1j * _STEP * kq
        vc[j] += 1j * _STEP * kv
        ac[j] += 1j * _STEP
        out[:, j] = residual(qc, vc, ac, t, data).imag / _STEP
        qc[j], vc[j], ac[j] = q[j], v[j], a[j]
    return out
