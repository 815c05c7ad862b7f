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

from autobalancer.numerics.complex_step import STEP
from autobalancer.shaft.model import ShaftModel

__all__ = [
    "ShaftData",
    "iteration_matrix",
    "pack",
    "residual",
    "residual_at",
    "speed",
    "static_jacobians",
    "static_residuals",
]


class ShaftData(NamedTuple):
    """The model's constant arrays (SI units). N nodes, P point masses, m masters per plane.

    ``deflection``/``slope`` (N, m) map one plane's masters to a node's deflection and
    slope; every point has its ``node``, ``mass``, offset ``radius`` and the cosine and
    sine of its fixed ``angle``; ``ball`` is a point's ball coordinate or -1; disks have a
    ``disk_node``, ``inertia`` (n, 3) = (J_d, J_d, J_p) and ``rotational_damping``;
    ``dampers`` are the nodes of the translational dampers with coefficients ``damping``;
    ``drag`` the ball drag D; ``translational_mass`` and ``rotary_mass`` (m, m) the
    shaft's own inertia over one plane's masters (zero, and ``massive`` False, for the
    massless shaft); the drive speed is ``speeds`` (rad/s) at ``times`` (s), linear in
    between and constant outside.

    The loops of :func:`residual_at` visit only the nonzero entries (a shaft of many
    elements has banded matrices and node maps that pick one master each): node k's
    masters are ``map_index[map_start[k]:map_start[k + 1]]`` with the entries ``map_d``
    of ``deflection`` and ``map_s`` of ``slope``; row k of the stiffness and of the two
    mass matrices (one pattern) is ``band_index[band_start[k]:band_start[k + 1]]`` with
    ``band_k``, ``band_t``, ``band_r``. ``tilted`` marks the nodes whose tilt matters
    (a disk or a point off the axis): only theirs are evaluated.
    """

    plane: int
    deflection: NDArray
    slope: NDArray
    node: NDArray
    mass: NDArray
    radius: NDArray
    cos_angle: NDArray
    sin_angle: NDArray
    ball: NDArray
    disk_node: NDArray
    inertia: NDArray
    rotational_damping: NDArray
    stiffness: NDArray
    dampers: NDArray
    damping: NDArray
    drag: NDArray
    massive: bool
    translational_mass: NDArray
    rotary_mass: NDArray
    map_start: NDArray
    map_index: NDArray
    map_d: NDArray
    map_s: NDArray
    band_start: NDArray
    band_index: NDArray
    band_k: NDArray
    band_t: NDArray
    band_r: NDArray
    tilted: NDArray
    times: NDArray
    speeds: NDArray


def _rows(*matrices: NDArray) -> tuple[NDArray, NDArray, list[NDArray]]:
    """The nonzero pattern of ``matrices`` (the same shape), row by row: row starts,
    column indices, and each matrix's entries there."""
    nonzero = np.any([a != 0.0 for a in matrices], axis=0)
    start = np.concatenate([[0], np.cumsum(nonzero.sum(axis=1))]).astype(np.int64)
    rows, cols = np.nonzero(nonzero)
    return start, cols.astype(np.int64), [np.ascontiguousarray(a[rows, cols]) for a in matrices]


def _tilted(model: ShaftModel) -> NDArray:
    """Nodes (bool, N) with a disk or a point mass off the axis."""
    out = np.zeros(model.layout.nodes, dtype=np.bool_)
    out[[pt.node for pt in model.points if pt.radius != 0.0]] = True
    out[[d.node for d in model.disks]] = True
    return out


def pack(model: ShaftModel, times=(0.0,), speeds: tuple[float, ...] | None = None) -> ShaftData:
    """:class:`ShaftData` of ``model``; the speed profile defaults to the constant ω."""
    beam = model.layout.beam
    points, disks = model.points, model.disks
    dampers = model._translational_dampers()
    speeds = (model.params.omega,) if speeds is None else speeds
    angle = np.array([pt.angle for pt in points], dtype=float)
    lay = model.layout
    map_start, map_index, (map_d, map_s) = _rows(beam.deflection_map, beam.slope_map)
    band_start, band_index, (band_k, band_t, band_r) = _rows(
        beam.stiffness, lay.translational_mass, lay.rotary_mass
    )
    return ShaftData(
        plane=model.plane,
        deflection=np.ascontiguousarray(beam.deflection_map, dtype=float),
        slope=np.ascontiguousarray(beam.slope_map, dtype=float),
        node=np.array([pt.node for pt in points], dtype=np.int64),
        mass=np.array([pt.mass for pt in points], dtype=float),
        radius=np.array([pt.radius for pt in points], dtype=float),
        cos_angle=np.cos(angle),
        sin_angle=np.sin(angle),
        ball=np.array([-1 if pt.ball is None else pt.ball for pt in points], dtype=np.int64),
        disk_node=np.array([d.node for d in disks], dtype=np.int64),
        inertia=np.array([[d.diametral, d.diametral, d.polar] for d in disks]).reshape(-1, 3),
        rotational_damping=np.array([d.rotational_damping for d in disks], dtype=float),
        stiffness=np.ascontiguousarray(beam.stiffness, dtype=float),
        dampers=np.array([k for k, _ in dampers], dtype=np.int64),
        damping=np.array([c for _, c in dampers], dtype=float),
        drag=np.asarray(model.ball_drag() if model.n_balls else (), dtype=float).reshape(-1),
        massive=model.layout.massive,
        translational_mass=np.ascontiguousarray(model.layout.translational_mass, dtype=float),
        rotary_mass=np.ascontiguousarray(model.layout.rotary_mass, dtype=float),
        map_start=map_start,
        map_index=map_index,
        map_d=map_d,
        map_s=map_s,
        band_start=band_start,
        band_index=band_index,
        band_k=band_k,
        band_t=band_t,
        band_r=band_r,
        tilted=_tilted(model),
        times=np.asarray(times, dtype=float),
        speeds=np.asarray(speeds, dtype=float),
    )


@numba.njit(cache=True)
def speed(t: float, times: NDArray, speeds: NDArray) -> tuple[float, float]:
    """ω(t) (rad/s) and dω/dt (rad/s², right-continuous at the knots) of the profile."""
    if times.size == 1 or t < times[0]:
        return speeds[0], 0.0
    if t >= times[-1]:
        return speeds[-1], 0.0
    k = np.searchsorted(times, t, side="right") - 1
    slope = (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
    return speeds[k] + slope * (t - times[k]), slope


@numba.njit(cache=True)
def _nodes(q, v, a, data):
    """Per node: deflection x, y (0, 1), slopes β = s_x, α = -s_y (2, 3), each with its first
    and second rates (+4, +8), and cos α, sin α, cos β, sin β (12-15; at ``tilted`` nodes
    only, else 0); shape (N, 16)."""
    N = data.deflection.shape[0]
    out = np.zeros((N, 16), dtype=q.dtype)
    for k in range(N):
        _node_row(k, q, v, a, data, out, -1, -1)
    return out


@numba.njit(cache=True, inline="always")
def _node_row(k, q, v, a, data, out, rate, plane):
    """Add node k's row of :func:`_nodes` to ``out[k]`` (zero on entry): only the entries of
    one ``rate`` (0 q, 1 v, 2 a; -1 all) in one ``plane`` (0 x and β, 1 y and α; -1 both),
    with the cosine and sine of that plane's slope where the rate is 0."""
    m = data.plane
    for c in range(data.map_start[k], data.map_start[k + 1]):
        i, d, s = data.map_index[c], data.map_d[c], data.map_s[c]
        for r, x in ((0, q[i]), (1, v[i]), (2, a[i])):
            if (rate < 0 or r == rate) and plane != 1:
                out[k, 4 * r] += d * x
                out[k, 4 * r + 2] += s * x
        for r, y in ((0, q[m + i]), (1, v[m + i]), (2, a[m + i])):
            if (rate < 0 or r == rate) and plane != 0:
                out[k, 4 * r + 1] += d * y
                out[k, 4 * r + 3] -= s * y
    if rate <= 0 and plane != 0 and data.tilted[k]:
        out[k, 12], out[k, 13] = np.cos(out[k, 3]), np.sin(out[k, 3])
    if rate <= 0 and plane != 1 and data.tilted[k]:
        out[k, 14], out[k, 15] = np.cos(out[k, 2]), np.sin(out[k, 2])


@numba.njit(cache=True, inline="always")
def _second(g, rates, c):
    """Component c of the offset's acceleration at fixed node motion: g_i r̈_i + g_ij ṙ_i ṙ_j."""
    ga, gb, gp, gaa, gbb, gpp, gab, gap, gbp = g
    dal, dbe, dph, ddal, ddbe, ddph = rates
    return (
        ga[c] * ddal
        + gb[c] * ddbe
        + gp[c] * ddph
        + gaa[c] * dal * dal
        + gbb[c] * dbe * dbe
        + gpp[c] * dph * dph
        + 2.0 * (gab[c] * dal * dbe + gap[c] * dal * dph + gbp[c] * dbe * dph)
    )


@numba.njit(cache=True)
def residual(q, v, a, t, data):
    r"""R(q, q', q'', t) of one state (N, N m), float or complex; see the module doc."""
    w, wd = speed(t, data.times, data.speeds)
    return residual_at(q, v, a, w, wd, data)


@numba.njit(cache=True)
def residual_at(q, v, a, w, wd, data):
    r"""R(q, q', q'') of one state at the drive speed ``w`` (rad/s) and its rate ``wd``
    (rad/s²)."""
    m = data.plane
    nodes = _nodes(q, v, a, data)
    # generalised forces per node: on the deflections (0, 1) and on the slopes s_x, s_y (2, 3)
    force = np.zeros((nodes.shape[0], 4), dtype=q.dtype)
    out = np.zeros(q.size, dtype=q.dtype)
    _add_node_forces(nodes, q, v, a, w, wd, data, -1, force, out)
    for k in range(nodes.shape[0]):
        for c in range(data.map_start[k], data.map_start[k + 1]):
            i, d, s = data.map_index[c], data.map_d[c], data.map_s[c]
            out[i] += force[k, 0] * d + force[k, 2] * s
            out[m + i] += force[k, 1] * d + force[k, 3] * s
    for k in range(m):
        for c in range(data.band_start[k], data.band_start[k + 1]):
            i, stiffness = data.band_index[c], data.band_k[c]
            out[i] += q[k] * stiffness
            out[m + i] += q[m + k] * stiffness
    if data.massive:
        _add_shaft_inertia(q, v, a, w, wd, data, out)
    for b in range(data.drag.size):
        out[2 * m + b] += data.drag[b] * v[2 * m + b]
    return out


@numba.njit(cache=True, inline="always")
def _add_shaft_inertia(q, v, a, w, wd, data, out):
    """Add the inertia forces of the shaft's own mass
    (:meth:`~autobalancer.shaft.model.ShaftModel._shaft_inertia`) to ``out``."""
    m = data.plane
    w2 = w * w
    for k in range(m):
        x, y, vx, vy, ax, ay = q[k], q[m + k], v[k], v[m + k], a[k], a[m + k]
        tx = ax - 2.0 * w * vy - w2 * x - wd * y
        ty = ay + 2.0 * w * vx - w2 * y + wd * x
        rx, ry = ax + w2 * x - wd * y, ay + w2 * y - wd * x
        for c in range(data.band_start[k], data.band_start[k + 1]):
            i, mt, mr = data.band_index[c], data.band_t[c], data.band_r[c]
            out[i] += tx * mt + rx * mr
            out[m + i] += ty * mt + ry * mr


@numba.njit(cache=True, inline="always")
def _add_node_forces(nodes, q, v, a, w, wd, data, only, force, out):
    r"""Add the forces of the point masses, disks and dampers at node ``only`` (every node
    for -1) to ``force`` (N, 4): the generalised forces on each node's deflections x, y
    (N) and slopes :math:`s_x, s_y` (N m), from its kinematics ``nodes`` (:func:`_nodes`);
    and the balls' torques (N m) to their rows of ``out``. Each depends on its own node's
    kinematics (and a ball on its own angle) only."""
    m = data.plane
    zero = 0.0 * q[0]
    for p in range(data.mass.size):
        k, mass, radius, b = data.node[p], data.mass[p], data.radius[p], data.ball[p]
        if only >= 0 and k != only:
            continue
        n = nodes[k]
        ux, uy = n[0], n[1]
        if radius == 0.0:  # a point on the axis: no offset, no tilt terms
            ax = n[8] - 2.0 * w * n[5] - w * w * ux - wd * uy
            ay = n[9] + 2.0 * w * n[4] - w * w * uy + wd * ux
            force[k, 0] += mass * ax
            force[k, 1] += mass * ay
            continue
        be, dbe, ddbe, al, dal, ddal = n[2], n[6], n[10], n[3], n[7], n[11]
        ca, sa, cb, sb = n[12], n[13], n[14], n[15]
        if b >= 0:
            ph, dph, ddph = q[2 * m + b], v[2 * m + b], a[2 * m + b]
            X, Y = radius * np.cos(ph), radius * np.sin(ph)
        else:
            dph, ddph = zero, zero
            X, Y = radius * data.cos_angle[p] + zero, radius * data.sin_angle[p] + zero
        # g = X f1(α, β) + Y f2(α) and its partial derivatives (model._offset_derivatives)
        g0 = (X * cb, X * sa * sb + Y * ca, -X * ca * sb + Y * sa)
        ga = (zero, X * ca * sb - Y * sa, X * sa * sb + Y * ca)
        gb = (-X * sb, X * sa * cb, -X * ca * cb)
        gp = (-Y * cb, -Y * sa * sb + X * ca, Y * ca * sb + X * sa)
        gaa = (zero, -X * sa * sb - Y * ca, X * ca * sb - Y * sa)
        gab = (zero, X * ca * cb, X * sa * cb)
        gap = (zero, -Y * ca * sb - X * sa, -Y * sa * sb + X * ca)
        gbb = (-X * cb, -X * sa * sb, X * ca * sb)
        gbp = (Y * sb, -Y * sa * cb, Y * ca * cb)
        gpp = (-X * cb, -X * sa * sb - Y * ca, X * ca * sb - Y * sa)
        rx, ry = ux + g0[0], uy + g0[1]
        vx = n[4] + ga[0] * dal + gb[0] * dbe + gp[0] * dph
        vy = n[5] + ga[1] * dal + gb[1] * dbe + gp[1] * dph
        rates = (dal, dbe, dph, ddal, ddbe, ddph)
        g = (ga, gb, gp, gaa, gbb, gpp, gab, gap, gbp)
        ax = _second(g, rates, 0) + n[8] - 2.0 * w * vy - w * w * rx - wd * ry
        ay = _second(g, rates, 1) + n[9] + 2.0 * w * vx - w * w * ry + wd * rx
        f0, f1, f2 = mass * ax, mass * ay, mass * _second(g, rates, 2)
        force[k, 0] += f0
        force[k, 1] += f1
        force[k, 2] += f0 * gb[0] + f1 * gb[1] + f2 * gb[2]  # on s_x = β
        force[k, 3] -= f0 * ga[0] + f1 * ga[1] + f2 * ga[2]  # on s_y = -α
        if b >= 0:
            out[2 * m + b] += f0 * gp[0] + f1 * gp[1] + f2 * gp[2]
    for j in range(data.disk_node.size):
        k, J = data.disk_node[j], data.inertia[j]
        if only >= 0 and k != only:
            continue
        n = nodes[k]
        be, dbe, ddbe, al, dal, ddal = n[2], n[6], n[10], n[3], n[7], n[11]
        ca, sa, cb, sb = n[12], n[13], n[14], n[15]
        O0, O1, O2 = w * -sb * ca + cb * dal, w * sa + dbe, w * cb * ca + sb * dal
        D0 = w * (sb * sa * dal - cb * ca * dbe) + cb * ddal - sb * dal * dbe - wd * sb * ca
        D1 = w * ca * dal + ddbe + wd * sa
        D2 = w * (-cb * sa * dal - sb * ca * dbe) + sb * ddal + cb * dal * dbe + wd * cb * ca
        T0 = J[0] * D0 + O1 * J[2] * O2 - O2 * J[1] * O1
        T1 = J[1] * D1 + O2 * J[0] * O0 - O0 * J[2] * O2
        T2 = J[2] * D2 + O0 * J[1] * O1 - O1 * J[0] * O0
        cr = data.rotational_damping[j]
        force[k, 2] += T1 + cr * (dbe + w * al)  # cr (ṡx - ω sy) with sy = -α
        force[k, 3] += -(T0 * cb + T2 * sb) + cr * (-dal + w * be)  # cr (ṡy + ω sx)
    for i in range(data.damping.size):
        k, c = data.dampers[i], data.damping[i]
        if only >= 0 and k != only:
            continue
        n = nodes[k]
        force[k, 0] += c * (n[4] - w * n[1])
        force[k, 1] += c * (n[5] + w * n[0])


@numba.njit(cache=True)
def iteration_matrix(q, v, a, t, data, kq, kv):
    r""":math:`\partial R/\partial\ddot q + k_v\,\partial R/\partial\dot q
    + k_q\,\partial R/\partial q`, one complex step per column."""
    d = q.size
    out = np.empty((d, d))
    qc, vc, ac = q.astype(np.complex128), v.astype(np.complex128), a.astype(np.complex128)
    for j in range(d):
        qc[j] += 1j * STEP * kq
        vc[j] += 1j * STEP * kv
        ac[j] += 1j * STEP
        out[:, j] = residual(qc, vc, ac, t, data).imag / STEP
        qc[j], vc[j], ac[j] = q[j], v[j], a[j]
    return out


@numba.njit(cache=True)
def static_residuals(Q, W, data):
    """R(q, 0, 0) at rest for states Q (B, ndof) at the speeds W (B,), rad/s."""
    B, d = Q.shape
    out = np.empty((B, d))
    zero = np.zeros(d)
    for b in range(B):
        out[b] = residual_at(Q[b], zero, zero, W[b], 0.0, data)
    return out


@numba.njit(cache=True, inline="always")
def _shaft_inertia_column(j, rates, w, data, res):
    """Add column j (a master of plane x for j < m, of y below 2m) of the derivative of
    :func:`_add_shaft_inertia` at rest (ω̇ = 0) by q (``rates`` 0), q' (1) or q'' (2),
    times the complex step, to ``res``."""
    m = data.plane
    Mt, Mr = data.translational_mass, data.rotary_mass
    plane, k = j // m, j % m
    same, other = plane * m, (1 - plane) * m
    for i in range(m):
        if rates == 0:
            res[same + i] += 1j * STEP * w * w * (Mr[k, i] - Mt[k, i])
        elif rates == 1:  # Coriolis: +2ω Mt ẋ on the y rows, -2ω Mt ẏ on the x rows
            res[other + i] += 1j * STEP * (2.0 * w if plane == 0 else -2.0 * w) * Mt[k, i]
        else:
            res[same + i] += 1j * STEP * (Mt[k, i] + Mr[k, i])


@numba.njit(cache=True)
def static_jacobians(Q, W, data, rates):
    r"""Exact derivatives of R at rest for states Q (B, ndof) at speeds W (B,), one complex
    step per column: :math:`K = \partial R/\partial q` (``rates`` 0), :math:`C = \partial
    R/\partial\dot q` (1) or :math:`M = \partial R/\partial\ddot q` (2); shape (B, d, d).

    A step in coordinate j moves only the nodes whose deflection or slope rows involve it
    (or, for a ball, its own node), and of their kinematics only the entries of its rate
    and plane: only those are evaluated again, and those nodes' forces, in the operations
    of :func:`residual_at`, so every column is the one that the complex step of the whole
    residual gives, to the last bit (the other nodes add exact zeros to its imaginary part).
    """
    B, d = Q.shape
    m = data.plane
    N = data.deflection.shape[0]
    # the nodes that coordinate j moves: moved[first[j]:first[j + 1]], ascending
    first = np.zeros(d + 1, dtype=np.int64)
    moved = np.empty(d * N, dtype=np.int64)
    for j in range(d):
        count = 0
        for k in range(N):
            if j < 2 * m:
                hit = data.deflection[k, j % m] != 0.0 or data.slope[k, j % m] != 0.0
            else:
                hit = False
                for p in range(data.ball.size):
                    hit = hit or (data.ball[p] == j - 2 * m and data.node[p] == k)
            if hit:
                moved[first[j] + count] = k
                count += 1
        first[j + 1] = first[j] + count
    out = np.zeros((B, d, d))
    nodes = np.zeros((N, 16), dtype=np.complex128)
    force = np.zeros((N, 4), dtype=np.complex128)
    res = np.zeros(d, dtype=np.complex128)
    K = data.stiffness
    for b in range(B):
        q = Q[b].astype(np.complex128)
        v, a = np.zeros(d, dtype=np.complex128), np.zeros(d, dtype=np.complex128)
        base = _nodes(q, v, a, data)
        for j in range(d):
            if rates == 0:
                q[j] += 1j * STEP
            elif rates == 1:
                v[j] = 1j * STEP
            else:
                a[j] = 1j * STEP
            plane = j // m  # 0 x, 1 y, 2 or more a ball (the nodes' kinematics stay)
            res[:] = 0.0
            for c in range(first[j], first[j + 1]):
                k = moved[c]
                nodes[k] = base[k]
                if plane < 2:
                    for e in (0, 2) if plane == 0 else (1, 3):
                        nodes[k, 4 * rates + e] = 0.0
                    _node_row(k, q, v, a, data, nodes, rates, plane)
                force[k] = 0.0
                _add_node_forces(nodes, q, v, a, W[b], 0.0, data, k, force, res)
            for c in range(first[j], first[j + 1]):
                k = moved[c]
                D, S = data.deflection[k], data.slope[k]
                for i in range(m):
                    res[i] += force[k, 0] * D[i] + force[k, 2] * S[i]
                    res[m + i] += force[k, 1] * D[i] + force[k, 3] * S[i]
            if rates == 0 and j < m:
                for i in range(m):
                    res[i] += q[j] * K[j, i]
            elif rates == 0 and j < 2 * m:
                for i in range(m):
                    res[m + i] += q[j] * K[j - m, i]
            elif rates == 1 and j >= 2 * m:
                res[j] += data.drag[j - 2 * m] * v[j]
            if data.massive and j < 2 * m:
                _shaft_inertia_column(j, rates, W[b], data, res)
            for i in range(d):
                out[b, i, j] = res[i].imag / STEP
            q[j], v[j], a[j] = Q[b, j], 0j, 0j
    return out
