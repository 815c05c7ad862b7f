r"""The stick-slip runs of :mod:`autobalancer.friction.simulation` compiled with numba.

The numpy integrator (:func:`~autobalancer.friction.simulation._integrate_reference`)
advances a batch of runs one Moreau-Jean step at a time and pays numpy's call overhead on
tiny arrays at every step (about 0.4 ms, whatever the batch size); a run to rest takes up
to 240 000 steps (120 s at 0.5 ms) and the batch steps until its last run rests.
:func:`advance` integrates every run by itself in compiled scalar loops, from its state to
rest or the cap: a run costs about 0.4 µs per step of its own time to rest.

The step is that of :func:`~autobalancer.numerics.moreau_jean.moreau_jean_step` with
θ = 1/2 on the model of :mod:`autobalancer.friction.model` (see there for the equations):

.. math::

    q_m = q_k + \tfrac{h}{2} v_k, \qquad
    A\,(v_{k+1} - v_k) = h f(q_m, v_k, t_m) + E P, \qquad
    q_{k+1} = q_m + \tfrac{h}{2} v_{k+1},

:math:`A = M - \tfrac{h}{2}\partial f/\partial v` solved in the complex form of
:meth:`~autobalancer.friction.model.BalancerModel.implicit_update`, the friction impulses
:math:`|P_i| \le h L\mu_i|N_i|` with the normal forces of
:meth:`~autobalancer.friction.model.BalancerModel.normal_forces` at the previous step's
acceleration, solved by projected Gauss-Seidel and then exactly on the active set; and the
stopping rule, recording and rolling-mode angles of :mod:`autobalancer.friction.simulation`.

**The same arithmetic.** Every operation is the numpy reference's, in its order: a complex
product is :func:`_cmul`, which fuses its multiply-adds as numpy's AVX2 complex loops do, a
complex quotient by a real D is a product with 1/D (numpy's Smith division), ``x**2`` of a
Python float is libm's ``pow`` (:func:`_pow`; not always the rounded product x·x). On
x86-64 with FMA (numpy's ``X86_V3`` dispatch) the compiled runs then equal the numpy ones
bit for bit for up to two balls (sums over more balls may be ordered differently); a test
compares both on seeded runs. Elsewhere they differ by rounding, which a run that rolls for
tens of seconds amplifies (docs/friction-model.md, Sec. 4).

One run at a time, not a compiled batch: a run's state stays in cache, a settled run costs
nothing more, and :func:`advance` can stop at any step and resume, so that the caller polls
a cancel callback every 10 ms of simulated time (and Python handles KeyboardInterrupt)
between calls. Arrays are packed once per call by :func:`pack` into :class:`RunData`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

from autobalancer.friction.equilibrium_set import amplitude_without_balancer, receptance
from autobalancer.friction.params import FrictionParams
from autobalancer.profiles import SpeedProfile

__all__ = ["CAPPED", "FAILED", "MOVING", "SETTLED", "RunData", "advance", "pack", "step_end"]

#: Status of a run (:func:`advance`): still integrating, at rest, at the cap, or stopped
#: because its friction impulse problem had no solution.
MOVING, SETTLED, CAPPED, FAILED = 0, 1, 2, 3

#: θ of the Moreau-Jean step (the default of
#: :func:`~autobalancer.numerics.moreau_jean.moreau_jean_step`).
THETA = 0.5
#: Sweeps of projected Gauss-Seidel at most (as in
#: :func:`~autobalancer.numerics.moreau_jean._solve_friction_impulse`).
SWEEPS = 50


class RunData(NamedTuple):
    """What one call of :func:`~autobalancer.friction.simulation.simulate` keeps constant
    (SI units; n balls).

    The model: ``total_mass`` M (kg), ``stiffness`` k (N/m), ``damping`` b (N s/m),
    ``unbalance`` :math:`m_I e` (kg m), ``race_radius`` L (m); per ball ``mass`` m (kg),
    ``lever`` mL (kg m), ``inertia`` :math:`I = mL^2 + J(2L/d)^2` (kg m²), ``drive_inertia``
    :math:`mL^2 - 2JL/d` (kg m², the factor of Ω' in the ball equation), ``friction_lever``
    Lμ (m) and ``drag`` c (N m s; zeros without the viscous drag: they add exact zeros).
    The drive: ``speeds`` (rad/s) at ``times`` (s), linear in between, constant outside.
    The stepping: step ``dt`` and cap ``t_max`` (s), ``steps`` = ⌈t_max/dt⌉, the settle test
    every ``check_every`` steps from ``end`` (s, the profile's end); the stopping rule's
    ``hold`` (s, less 1e-12 s), ``rtol``, final speed ``omega`` (rad/s), receptance
    ``receptance_re`` + i ``receptance_im`` (m per kg m) there and scale ``a_ref`` (m);
    ``marks`` the two steps before which the ball angles are kept for the rolling-mode
    windows (-1: none); ``record_every`` the steps between recorded rows.
    """

    total_mass: float
    stiffness: float
    damping: float
    unbalance: float
    race_radius: float
    mass: NDArray
    lever: NDArray
    inertia: NDArray
    drive_inertia: NDArray
    friction_lever: NDArray
    drag: NDArray
    times: NDArray
    speeds: NDArray
    dt: float
    t_max: float
    steps: int
    check_every: int
    end: float
    hold: float
    rtol: float
    omega: float
    receptance_re: float
    receptance_im: float
    a_ref: float
    marks: NDArray
    record_every: int


def pack(
    params: FrictionParams,
    profile: SpeedProfile,
    viscous: bool,
    *,
    t_max: float,
    dt: float,
    hold: float,
    rtol: float,
    marks: tuple[int, ...],
    record_every: int,
    check_every: int,
) -> RunData:
    """:class:`RunData` of one call of :func:`~autobalancer.friction.simulation.simulate`
    (its arguments of the same names; ``marks``: none or the two steps that bound the
    rolling-mode windows; ``check_every``: the steps between two settle tests). Every
    constant is computed by the numpy reference's own expressions
    (:class:`~autobalancer.friction.model.BalancerModel`), so that it has the same bits."""
    p = params
    m = np.asarray(p.ball_mass, dtype=float)
    d = np.asarray(p.ball_diameter, dtype=float)
    J = np.asarray(p.ball_inertia, dtype=float)
    L = p.race_radius
    omega = max(profile.omega(t_max), 1e-9)
    H = receptance(p.replace(omega=omega))
    drag = np.asarray(p.ball_damping, dtype=float) if viscous else np.zeros(p.balls)
    return RunData(
        total_mass=p.total_mass,
        stiffness=p.support_stiffness,
        damping=p.support_damping,
        unbalance=p.unbalance_mass * p.unbalance_eccentricity,
        race_radius=L,
        mass=m,
        lever=m * L,
        inertia=m * L**2 + J * (2 * L / d) ** 2,
        drive_inertia=m * L**2 - 2 * J * L / d,
        friction_lever=L * np.asarray(p.mu, dtype=float),
        drag=drag,
        times=np.asarray(profile.times, dtype=float),
        speeds=np.asarray(profile.speeds, dtype=float),
        dt=float(dt),
        t_max=float(t_max),
        steps=math.ceil(t_max / dt - 1e-9),
        check_every=check_every,
        end=float(profile.end),
        hold=float(hold) - 1e-12,
        rtol=float(rtol),
        omega=omega,
        receptance_re=H.real,
        receptance_im=H.imag,
        a_ref=amplitude_without_balancer(p.replace(omega=max(profile.speeds))),
        marks=np.array([*marks, -1, -1][:2], dtype=np.int64),
        record_every=record_every,
    )


@intrinsic
def _fma(typingctx, a, b, c):
    """a·b + c rounded once (LLVM's ``llvm.fma``: the FMA instruction where there is one)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def _pow(typingctx, x, y):
    """libm's pow(x, y), as Python's ``x ** y`` of floats computes it; marked ``nobuiltin``
    so that LLVM does not replace pow(x, 2) by the (differently rounded) x·x."""
    sig = types.float64(types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d]), "pow")
        fn.attributes.add("nobuiltin")
        return builder.call(fn, args)

    return sig, codegen


@numba.njit(cache=True, nogil=True, inline="always")
def _cmul(ar, ai, br, bi):
    """(a_r + i a_i)(b_r + i b_i) as numpy's AVX2 loops round it:
    (fma(a_r, b_r, -a_i b_i), fma(a_r, b_i, a_i b_r))."""
    return _fma(ar, br, -(ai * bi)), _fma(ar, bi, ai * br)


@numba.njit(cache=True, nogil=True, inline="always")
def _drive(t, times, speeds):
    """Ω(t) (rad/s) as :meth:`SpeedProfile.omega` (``np.interp``) and Ω'(t) (rad/s²) as
    :meth:`SpeedProfile.domega` (the segment's slope, right-continuous; 0 outside)."""
    last = times.size - 1
    if last == 0 or t < times[0]:
        return speeds[0], 0.0
    if t >= times[last]:
        return speeds[last], 0.0
    k = np.searchsorted(times, t, side="right") - 1
    slope = (speeds[k + 1] - speeds[k]) / (times[k + 1] - times[k])
    if times[k] == t:
        return speeds[k], slope
    return slope * (t - times[k]) + speeds[k], slope


@numba.njit(cache=True, nogil=True)
def step_end(k, dt, t_max):
    """Time at the end of step k, s: k dt + min(dt, t_max - k dt) (the last step ends at
    t_max)."""
    t = k * dt
    return t + min(dt, t_max - t)


# Rows of the per-ball scratch array of _implicit_update: cos β, sin β, B/D (re, im),
# C (re, im), f_β and D.
_ER, _EI, _BDR, _BDI, _CR, _CI, _FB, _D = range(8)


@numba.njit(cache=True, nogil=True, inline="always")
def _implicit_update(data, q, v, w, w2, dw, h, ball, table, sol):
    r"""Velocity change of the linearly implicit step at ``q`` (the midpoint), ``v``, drive
    speed ``w`` (rad/s, ``w2`` = ``w ** 2``) and rate ``dw`` (rad/s²), step ``h`` (s), into
    ``sol`` (2+n, 1+n):
    column 0 the change without impulses (m/s, rad/s), column 1 + j the change per unit
    impulse on ball j (per N m s).

    As :meth:`BalancerModel.implicit_update`: with :math:`z = x + iy` and the complex
    factors :math:`\alpha, B_j, C_j, D_j` documented there, the table's change :math:`w`
    solves :math:`Pw + Q\bar w = g` with :math:`P = \alpha - \tfrac12\sum_j B_j\bar C_j/D_j`,
    :math:`Q = -\tfrac12\sum_j B_j C_j/D_j`, then each ball's
    :math:`\Delta\beta_j' = (g_j - \mathrm{Re}(\bar C_j w)) / D_j`. ``ball`` (8, n) and
    ``table`` (2, 1+n) are scratch.
    """
    n = q.size - 2
    zr, zi = q[0], q[1]
    dzr, dzi = v[0], v[1]
    # a_B - ρ'' = 2iΩ z' + iΩ' z - Ω² z
    t1r, t1i = _cmul(0.0, 2.0 * w, dzr, dzi)
    t2r, t2i = _cmul(0.0, dw, zr, zi)
    t3r, t3i = _cmul(w2, 0.0, zr, zi)
    arr, ari = (t1r + t2r) - t3r, (t1i + t2i) - t3i
    # f_z = -M a_rest + m_I e (Ω² - iΩ') - Σ m L e (iΩ' - β'²) - k z - b (z' + iΩ z)
    sr, si = 0.0, 0.0
    for j in range(n):
        b = q[2 + j]
        ball[_ER, j], ball[_EI, j] = math.cos(b), math.sin(b)
        spin = v[2 + j] + w
        mer, mei = data.lever[j] * ball[_ER, j], data.lever[j] * ball[_EI, j]
        xr, xi = _cmul(mer, mei, -(spin * spin), dw)
        sr, si = (xr, xi) if j == 0 else (sr + xr, si + xi)
    ar, ai = _cmul(-data.total_mass, 0.0, arr, ari)
    wzr, wzi = _cmul(0.0, w, zr, zi)
    fzr = (((ar + data.unbalance * w2) - sr) - data.stiffness * zr) - data.damping * (dzr + wzr)
    fzi = (((ai + data.unbalance * -dw) - si) - data.stiffness * zi) - data.damping * (dzi + wzi)
    hth = h * THETA
    alpha_r = data.total_mass + hth * data.damping
    alpha_i = hth * (2.0 * data.total_mass * w)
    x2 = 2.0 * h * THETA
    y2 = x2 * w
    pr, pi, qr, qi, gr, gi = alpha_r, alpha_i, 0.0, 0.0, 0.0, 0.0
    for j in range(n):
        er, ei = ball[_ER, j], ball[_EI, j]
        ur, ui = _cmul(er, -ei, -0.0, -1.0)  # e^{-iβ} (-i)
        rot = _cmul(ur, ui, arr, ari)[0]
        fb = -data.lever[j] * rot - data.drive_inertia[j] * dw
        fb = fb - data.drag[j] * v[2 + j]
        D = data.inertia[j] + hth * data.drag[j]
        mer, mei = data.lever[j] * er, data.lever[j] * ei
        br, bi = _cmul(mer, mei, -(x2 * (v[2 + j] + w)), 1.0)
        cr, ci = _cmul(mer, mei, y2, 1.0)
        inv = 1.0 / D
        bdr, bdi = br * inv, bi * inv
        ball[_BDR, j], ball[_BDI, j], ball[_CR, j], ball[_CI, j] = bdr, bdi, cr, ci
        ball[_FB, j], ball[_D, j] = fb, D
        xr, xi = _cmul(bdr, bdi, cr, -ci)
        yr, yi = _cmul(bdr, bdi, cr, ci)
        fr, fi = _cmul(bdr, bdi, fb, 0.0)
        if j == 0:
            pr, pi, qr, qi, gr, gi = xr, xi, yr, yi, fr, fi
        else:
            pr, pi, qr, qi, gr, gi = pr + xr, pi + xi, qr + yr, qi + yi, gr + fr, gi + fi
    pr, pi = alpha_r - 0.5 * pr, alpha_i - 0.5 * pi
    qr, qi = -0.5 * qr, -0.5 * qi
    det = _cmul(pr, pi, pr, -pi)[0] - _cmul(qr, qi, qr, -qi)[0]
    table[0, 0], table[1, 0] = h * (fzr - gr), h * (fzi - gi)
    for j in range(n):
        table[0, 1 + j], table[1, 1 + j] = -ball[_BDR, j], -ball[_BDI, j]
    for c in range(1 + n):
        gr, gi = table[0, c], table[1, c]
        xr, xi = _cmul(pr, -pi, gr, gi)
        yr, yi = _cmul(qr, qi, gr, -gi)
        inv = 1.0 / det
        wr, wi = (xr - yr) * inv, (xi - yi) * inv
        sol[0, c], sol[1, c] = wr, wi
        for j in range(n):
            rhs = h * ball[_FB, j] if c == 0 else (1.0 if c == 1 + j else 0.0)
            sol[2 + j, c] = (rhs - _cmul(ball[_CR, j], -ball[_CI, j], wr, wi)[0]) / ball[_D, j]


@numba.njit(cache=True, nogil=True, inline="always")
def _friction_bound(data, q, v, a, w, w2, dw, h, ball, bound):
    r"""Impulse bound :math:`h L\mu_j |N_j|` of each ball (N m s) into ``bound``, with
    :math:`N_j = m_j[L(\beta_j' + \Omega)^2 - a_B\cdot u_j]` at the acceleration ``a``
    (:meth:`BalancerModel.normal_forces`); ``ball[_ER]``, ``ball[_EI]`` hold cos β, sin β."""
    zr, zi = q[0], q[1]
    t1r, t1i = _cmul(0.0, 2.0 * w, v[0], v[1])
    t2r, t2i = _cmul(0.0, dw, zr, zi)
    t3r, t3i = _cmul(w2, 0.0, zr, zi)
    abr, abi = ((a[0] + t1r) + t2r) - t3r, ((a[1] + t1i) + t2i) - t3i
    for j in range(bound.size):
        radial = _cmul(ball[_ER, j], -ball[_EI, j], abr, abi)[0]
        s = v[2 + j] + w
        N = data.mass[j] * (data.race_radius * (s * s) - radial)
        bound[j] = h * (data.friction_lever[j] * abs(N))


@numba.njit(cache=True, nogil=True, inline="always")
def _friction_impulse(W, v_free, bound, P, previous, stick, G, x):
    """Solve v = v_free + W P, |P_i| <= bound_i, P_i in -bound_i Sign(v_i) into ``P`` and
    ``stick``, as :func:`~autobalancer.numerics.moreau_jean._solve_friction_impulse`:
    projected Gauss-Seidel for the active set, then Gaussian elimination without pivoting
    on it. False when the result fails its check (the reference raises then)."""
    n = P.size
    for i in range(n):
        P[i] = 0.0
        if not W[i, i] > 0.0:  # 0 or NaN (extreme inputs): unsolved, not a division by 0
            return False
    for _ in range(SWEEPS):
        for i in range(n):
            previous[i] = P[i]
        for i in range(n):
            vi = v_free[i]
            for j in range(n):
                vi += W[i, j] * P[j]
            P[i] = min(max(P[i] - vi / W[i, i], -bound[i]), bound[i])
        converged = True
        for i in range(n):
            converged &= abs(P[i] - previous[i]) <= 1e-13 * (bound[i] + 1e-300)
        if converged:
            break
    for i in range(n):
        stick[i] = not abs(P[i]) >= bound[i] * (1 - 1e-10)
        for j in range(n):
            G[i, j] = W[i, j] if stick[i] else (1.0 if i == j else 0.0)
        x[i] = -v_free[i] if stick[i] else np.sign(P[i]) * bound[i]
    for k in range(n):
        if G[k, k] == 0.0:  # a singular active set: unsolved
            return False
        for i in range(k + 1, n):
            factor = G[i, k] / G[k, k]
            for c in range(k, n):
                G[i, c] -= factor * G[k, c]
            x[i] -= factor * x[k]
    for k in range(n - 1, -1, -1):
        s = 0.0
        for j in range(k + 1, n):
            s = G[k, j] * x[j] if j == k + 1 else s + G[k, j] * x[j]
        x[k] = (x[k] - s) / G[k, k]
    for i in range(n):
        P[i] = x[i]
    for i in range(n):
        vi = 0.0
        for j in range(n):
            vi = W[i, j] * P[j] if j == 0 else vi + W[i, j] * P[j]
        vi = v_free[i] + vi
        diag = abs(W[i, i])
        scale = abs(v_free[i]) + bound[i] * diag + 1e-300
        if stick[i] and abs(P[i]) > bound[i] * (1 + 1e-9) + 1e-12 * scale / diag:
            return False
        if not stick[i] and P[i] * vi > 0 and abs(vi) > 1e-10 * scale:
            return False
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _step(data, q, v, a, t, h, work):
    """One Moreau-Jean step of length h (s) from time t (s), in place on ``q``, ``v`` and
    ``a`` (the acceleration estimate dv/h); returns (every ball sticks, the impulse
    problem was solved)."""
    mid, ball, table, sol, W, G, v_free, bound, P, previous, x, stick = work
    n = q.size - 2
    for i in range(q.size):
        mid[i] = q[i] + 0.5 * h * v[i]
    w, dw = _drive(t + 0.5 * h, data.times, data.speeds)
    w2 = _pow(w, 2.0)
    _implicit_update(data, mid, v, w, w2, dw, h, ball, table, sol)
    for i in range(n):
        v_free[i] = v[2 + i] + sol[2 + i, 0]
        for j in range(n):
            W[i, j] = sol[2 + i, 1 + j]
    _friction_bound(data, mid, v, a, w, w2, dw, h, ball, bound)
    ok = _friction_impulse(W, v_free, bound, P, previous, stick, G, x)
    all_stick = True
    for i in range(q.size):
        s = 0.0
        for j in range(n):
            s = sol[i, 1 + j] * P[j] if j == 0 else s + sol[i, 1 + j] * P[j]
        dv = sol[i, 0] + s
        v[i] = v[i] + dv
        if i >= 2 and stick[i - 2]:
            v[i] = 0.0
        a[i] = dv / h
        q[i] = mid[i] + 0.5 * h * v[i]
    for j in range(n):
        all_stick &= stick[j]
    return all_stick, ok


@numba.njit(cache=True, nogil=True)
def _settled(data, q, v, t, since):
    r"""The stopping rule (module docstring of :mod:`~autobalancer.friction.simulation`):
    stuck since ``since`` for ``hold``, and
    :math:`|\rho - z(\beta)| + |\rho'|/\Omega \le r(|z(\beta)| + a_0)`."""
    if not t - since >= data.hold:
        return False
    ur, ui = 0.0, 0.0
    for j in range(q.size - 2):
        b = q[2 + j]
        ur, ui = ur + data.mass[j] * math.cos(b), ui + data.mass[j] * math.sin(b)
    ur, ui = data.unbalance + data.race_radius * ur, data.race_radius * ui
    zr, zi = _cmul(data.receptance_re, data.receptance_im, ur, ui)
    offset = math.hypot(q[0] - zr, q[1] - zi) + math.hypot(v[0], v[1]) / data.omega
    return offset <= data.rtol * (math.hypot(zr, zi) + data.a_ref)


@numba.njit(cache=True, nogil=True)
def advance(data, q, v, a, since, step, status, settle_time, marks, record, rows, count, stop):
    """Integrate every moving run up to step ``stop`` at most (the steps ``step[k]`` ..
    ``stop - 1``), each by itself, in place.

    Run k has the state ``q[k]``, ``v[k]`` (SI), the acceleration estimate ``a[k]``, the
    time since when its balls stick ``since[k]`` (s, NaN: not stuck), the number of steps
    done ``step[k]`` and its ``status``; it stops when it settles (``settle_time[k]`` =
    ``since[k]``), at the cap (``step[k]`` = ``data.steps``) or when a step fails.
    ``marks[k, w]`` gets its ball angles before step ``data.marks[w]``. Run ``record``
    (-1: none) appends (t, q, v, Ω) rows to ``rows``, ``count[0]`` of them so far: every
    ``data.record_every`` steps before the step, and once after its last step.
    """
    runs, d = q.shape
    n = d - 2
    work = (
        np.empty(d),
        np.empty((8, n)),
        np.empty((2, 1 + n)),
        np.empty((d, 1 + n)),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.bool_),
    )
    last = min(stop, data.steps)
    for r in range(runs):
        if status[r] != MOVING:
            continue
        qr, vr, ar = q[r], v[r], a[r]
        k = step[r]
        while k < last:
            for m in range(2):
                if k == data.marks[m]:
                    marks[r, m] = qr[2:]
            t = k * data.dt
            h = min(data.dt, data.t_max - t)
            if r == record and k % data.record_every == 0:
                _keep(rows, count, t, qr, vr, data)
            stuck, ok = _step(data, qr, vr, ar, t, h, work)
            if not ok:
                status[r], step[r] = FAILED, k
                return
            t = t + h
            since[r] = (t if math.isnan(since[r]) else since[r]) if stuck else np.nan
            checked = k % data.check_every == 0 or k == data.steps - 1
            k += 1
            if t >= data.end and checked and _settled(data, qr, vr, t, since[r]):
                status[r], settle_time[r] = SETTLED, since[r]
                if r == record:
                    _keep(rows, count, t, qr, vr, data)
                break
        step[r] = k
        if status[r] == MOVING and k == data.steps:
            status[r] = CAPPED
            if r == record:
                _keep(rows, count, step_end(k - 1, data.dt, data.t_max), qr, vr, data)


@numba.njit(cache=True, nogil=True)
def _keep(rows, count, t, q, v, data):
    """Append the row (t, q, v, Ω(t)) to ``rows``."""
    c = count[0]
    d = q.size
    rows[c, 0] = t
    rows[c, 1 : 1 + d] = q
    rows[c, 1 + d : 1 + 2 * d] = v
    rows[c, 1 + 2 * d] = _drive(t, data.times, data.speeds)[0]
    count[0] = c + 1
