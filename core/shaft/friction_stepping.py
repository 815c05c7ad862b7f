r"""Nonsmooth generalized-α steps of the flexible shaft with Coulomb friction on its balls,
compiled with numba (the scheme: docs/shaft-friction.md).

The equations are those of :mod:`autobalancer.shaft.model` (fluid drag D included) plus a
friction torque on every ball coordinate,

.. math:: R(q, \dot q, \ddot q) = E\tau, \qquad
    \tau_i \in -\mu_j\rho_j|N_i|\,\mathrm{Sign}(\dot\varphi_i),

with :math:`N_i` the race's normal force on ball i (:func:`normal_forces`). One step
n → n+1 of length h (the decoupled form of the nonsmooth generalized-α scheme of Chen,
Brüls & Golinval 2013, with a Moreau-Jean impulse for the friction; docs/shaft-friction.md
says why):

1. **Smooth part.** The generalized-α step of
   :func:`~autobalancer.numerics.generalized_alpha._advance`, operation for operation, with
   the residual evaluated at the state that the previous step's friction impulse gives
   (:math:`\tilde x + \tfrac h2 GP_n`, :math:`\tilde v + GP_n`): it gives
   :math:`\tilde x_{n+1}, \tilde v_{n+1}` (without this step's friction), the acceleration
   :math:`\ddot q_{n+1}` and the auxiliary acceleration :math:`a_{n+1}`, which never see
   the friction torque itself, so a stuck ball does not make them oscillate.
2. **Friction impulse.** With the inverse mass matrix :math:`M^{-1}` (formed again when a
   ball has turned by more than :data:`REFRESH_ANGLE` since, or has just stuck more than
   :data:`STUCK_ANGLE` away from where it was formed) and :math:`G = M^{-1}E`, the
   impulses :math:`P` (N m s) solve the box LCP on the Delassus matrix :math:`W = E^TG`:

   .. math:: v_E = \tilde v_E + W P, \quad |P_i| \le h\mu_j\rho_j|N_i|, \quad
       P_i \in -h\mu_j\rho_j|N_i|\,\mathrm{Sign}(v_{E,i}),

   by projected Gauss-Seidel and then exactly on its active set
   (:func:`autobalancer.friction.compiled._friction_impulse`, the planar model's solver).
   Then :math:`v_{n+1} = \tilde v_{n+1} + GP` (a stuck ball's rate set to exactly 0) and
   :math:`x_{n+1} = \tilde x_{n+1} + \tfrac h2 GP` (the impulse of a force constant over
   the step moves the coordinates by h/2 times their velocity jump).
3. **Normal force.** :math:`N_i` at :math:`(\tilde x_{n+1}, \tilde v_{n+1})` with the
   acceleration :math:`\ddot q_{n+1} + GP_n/h`: the current step's smooth acceleration
   (implicit) plus the previous step's friction acceleration (explicit, O(h)).

A held state is an exact fixed point: with every ball stuck at a static state the
smooth step's velocities are :math:`h\ddot q = -hM^{-1}E\tau` (τ the static torques), the
impulse is :math:`P = h\tau` exactly, every velocity returns to 0, the positions to
where they were, and the normal force is the static one; so a ball sticks exactly where
:math:`|\tau_i| \le \mu_j\rho_j|N_i|` of the full statics.

With every bound zero (μ = 0) the LCP is skipped and a step is
:func:`~autobalancer.numerics.generalized_alpha._advance`'s to the last bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer.friction.compiled import _friction_impulse
from autobalancer.shaft import compiled
from autobalancer.shaft.compiled import ShaftData, _nodes, _second, speed
from autobalancer.shaft.model import ShaftModel

__all__ = ["REFRESH_ANGLE", "FrictionData", "advance_steps", "normal_forces", "pack_friction"]

#: A ball that turned by more than this (rad) since the iteration matrix was formed has
#: it formed again before the next friction impulse (the Delassus matrix follows the balls).
REFRESH_ANGLE = 0.05
#: A ball that has just stuck more than this (rad) away from where the mass matrix was
#: formed has it formed again: a held ball's impulse is then exactly its static torque.
STUCK_ANGLE = 1e-6
#: A ball that slips at most this rate relative to ω (rad/s per rad/s) after its friction
#: impulse counts as held (:func:`_impulse`): pressed against its friction limit, it
#: creeps to it ever more slowly and never sticks in finite time (rates of 1e-14 ω seen,
#: round-off), having but about CREEP_RATE ω over its decay rate of travel left. The same
#: bound as the rest measure's for balls without friction (response.REST_TOL).
CREEP_RATE = 1e-6
#: Newton's contraction rate is measured again every so many steps (as generalized_alpha).
_PROBE = 16


class FrictionData(NamedTuple):
    """Per ball coordinate (in ball order): ``lever`` μ_j ρ_j (m, the friction torque per
    newton of normal force); ``column`` its index among the coordinates; ``active``: some
    lever is nonzero."""

    lever: NDArray
    column: NDArray
    active: bool


def pack_friction(model: ShaftModel, mus: list[float]) -> FrictionData:
    """:class:`FrictionData` of ``model`` with the friction coefficient ``mus[j]`` of the
    balls of balancer j."""
    p = model.params
    lever = np.repeat(
        np.asarray(mus, dtype=float) * np.asarray(p.race_radius), p.balls_per_balancer
    )
    column = model.ball_slice().start + np.arange(model.n_balls, dtype=np.int64)
    return FrictionData(lever, column, bool(np.any(lever > 0)))


@numba.njit(cache=True, nogil=True)
def normal_forces(q, v, a, w, wd, data: ShaftData, out):
    r"""The race's normal force on every ball (N, positive towards the race's centre) into
    ``out``, at the state (q, v), generalised acceleration a, speed w (rad/s) and its rate
    wd (rad/s²): :math:`N = -m\,a_{abs}\cdot e_r`, with the ball's absolute acceleration
    :math:`a_{abs}` of the model's exact kinematics and the race's in-plane radial unit
    vector :math:`e_r = R_k(\cos\varphi, \sin\varphi, 0)`. A ball's own φ'' is tangential
    and does not enter; at rest :math:`N = m\omega^2 (r_\perp\cdot e_r)`."""
    m = data.plane
    nodes = _nodes(q, v, a, data)
    for p in range(data.mass.size):
        b = data.ball[p]
        if b < 0:
            continue
        k, mass, radius = data.node[p], data.mass[p], data.radius[p]
        n = nodes[k]
        ux, uy = n[0], n[1]
        dal, dbe, ddal, ddbe = n[7], n[6], n[11], n[10]
        ca, sa, cb, sb = n[12], n[13], n[14], n[15]
        ph, dph, ddph = q[2 * m + b], v[2 * m + b], a[2 * m + b]
        X, Y = radius * np.cos(ph), radius * np.sin(ph)
        g0 = (X * cb, X * sa * sb + Y * ca, -X * ca * sb + Y * sa)
        ga = (0.0, X * ca * sb - Y * sa, X * sa * sb + Y * ca)
        gb = (-X * sb, X * sa * cb, -X * ca * cb)
        gp = (-Y * cb, -Y * sa * sb + X * ca, Y * ca * sb + X * sa)
        gaa = (0.0, -X * sa * sb - Y * ca, X * ca * sb - Y * sa)
        gab = (0.0, X * ca * cb, X * sa * cb)
        gap = (0.0, -Y * ca * sb - X * sa, -Y * sa * sb + X * ca)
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
        out[b] = -mass * (ax * g0[0] + ay * g0[1] + _second(g, rates, 2) * g0[2]) / radius


@numba.njit(cache=True, nogil=True, inline="always")
def _impulse(data, fric, minv, x, v, acc, kick, t, h, work):
    """Step 2 and 3 of the module docstring on the smooth end state (x, v) in place;
    ``kick`` (in: the previous step's friction acceleration, out: this step's). Returns
    (every ball with friction held: stuck, or creeping at most :data:`CREEP_RATE` ω;
    solved)."""
    N, bound, W, vfree, P, previous, stick, G, xs = work
    nf = fric.column.size
    d = x.size
    w, wd = speed(t, data.times, data.speeds)
    normal_forces(x, v, acc + kick, w, wd, data, N)
    for i in range(nf):
        bound[i] = h * (fric.lever[i] * abs(N[i]))
        vfree[i] = v[fric.column[i]]
        for j in range(nf):
            W[i, j] = minv[fric.column[i], fric.column[j]]
    ok = _friction_impulse(W, vfree, bound, P, previous, stick, G, xs)
    all_stuck = True
    for r in range(d):
        dv = 0.0
        for j in range(nf):
            dv += minv[r, fric.column[j]] * P[j]
        v[r] += dv
        x[r] += 0.5 * h * dv
        kick[r] = dv / h
    for i in range(nf):
        if fric.lever[i] > 0.0:
            if stick[i]:
                v[fric.column[i]] = 0.0
            elif abs(v[fric.column[i]]) > CREEP_RATE * abs(w):
                all_stuck = False
        else:
            stick[i] = False
    return all_stuck, ok


def _loop(
    residual,
    matrix,
    data,
    fric,
    state,
    inverse,
    minv,
    scalars,
    anchor,
    held,
    first,
    steps,
    stride,
    h,
    coefficients,
    tol,
    max_iter,
):
    """``steps`` steps from step number ``first``, keeping every ``stride``-th: the loop of
    :func:`~autobalancer.numerics.generalized_alpha._advance` with the friction impulse
    after each step. ``state`` rows (x, v, acc, a, kick), ``scalars`` (θ, largest |acc|,
    the time since when every ball with friction has been held, :func:`_impulse`, NaN if
    not), ``anchor`` the ball angles where the matrix was formed. Returns the kept
    positions, velocities, the "held since" times and each ball's stick flag, the steps
    done (fewer when Newton's method or the impulse problem failed) and whether the impulse
    failed."""
    am, af, g, b = coefficients
    c = (1 - af) / (1 - am)
    x, v, acc, a = state[0].copy(), state[1].copy(), state[2].copy(), state[3].copy()
    kick = state[4].copy()
    d = x.size
    nf = fric.column.size
    X, V = np.empty((steps // stride, d)), np.empty((steps // stride, d))
    SINCE = np.empty(steps // stride)
    STUCK = np.zeros((steps // stride, nf), dtype=np.bool_)
    theta, largest, since = scalars[0], max(scalars[1], np.max(np.abs(acc))), scalars[2]
    work = (
        np.empty(nf),
        np.empty(nf),
        np.empty((nf, nf)),
        np.empty(nf),
        np.empty(nf),
        np.empty(nf),
        np.zeros(nf, dtype=np.bool_),
        np.empty((nf, nf)),
        np.empty(nf),
    )
    stick = work[6]
    stick[:] = held
    before = np.zeros(nf, dtype=np.bool_)
    changed = scalars[3] != 0.0
    for n in range(steps):
        floor = 1e-13 * max(largest, np.max(np.abs(x) + h * np.abs(v)) / (h * h))
        t1 = (first + n + 1) * h
        acc1 = acc.copy()
        probe = (first + n) % _PROBE == 0
        previous = np.inf
        done = False
        fresh = False
        for k in range(max_iter):
            a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
            x1 = x + h * v + h * h * ((0.5 - b) * a + b * a1)
            v1 = v + h * ((1 - g) * a + g * a1)
            if fric.active:  # at the state that the last step's friction impulse gives
                r = residual(x1 + (0.5 * h * h) * kick, v1 + h * kick, acc1, t1, data)
            else:
                r = residual(x1, v1, acc1, t1, data)
            delta = -(inverse @ r)
            scale = 1.0 / (tol * np.abs(acc1 + delta - acc) + floor)
            change = np.max(np.abs(delta) * scale)
            if k > 0:
                rate = change / previous
                slow = 0.5 if fric.active else 0.25
                if rate > slow and fresh and fric.active:
                    # no contraction with a matrix formed in this very step: the
                    # corrections are round-off (a shaft far stiffer than its supports)
                    acc1 = acc1 + delta
                    done = True
                    break
                if rate > slow:
                    fresh = True
                    inverse[:, :] = np.linalg.inv(
                        matrix(x1, v1, acc1, t1, data, b * h * h * c, g * h * c)
                    )
                    delta = -(inverse @ r)
                    change = np.max(np.abs(delta) * scale)
                    rate = 0.9
                if k == 1:
                    theta = rate
            acc1 = acc1 + delta
            previous = change
            if (k > 0 or not probe) and change * theta / (1 - theta) <= 1.0:
                done = True
                break
        if not done:
            scalars[0], scalars[1], scalars[2], scalars[3] = theta, largest, since, changed
            return (
                X[: n // stride],
                V[: n // stride],
                SINCE[: n // stride],
                STUCK[: n // stride],
                n,
                False,
            )
        a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
        x = x + h * v + h * h * ((0.5 - b) * a + b * a1)
        v = v + h * ((1 - g) * a + g * a1)
        a, acc = a1, acc1
        largest = max(largest, np.max(np.abs(acc)))
        if fric.active:
            turned = 0.0
            for i in range(nf):
                turned = max(turned, abs(x[fric.column[i]] - anchor[i]))
            if turned > REFRESH_ANGLE or (changed and turned > STUCK_ANGLE):
                minv[:, :] = np.linalg.inv(matrix(x, v, acc, t1, data, 0.0, 0.0))
                for i in range(nf):
                    anchor[i] = x[fric.column[i]]
            for i in range(nf):
                before[i] = stick[i]
            stuck, ok = _impulse(data, fric, minv, x, v, acc, kick, t1, h, work)
            changed = False
            for i in range(nf):
                changed = changed or (stick[i] and not before[i])
                held[i] = stick[i]
            if not ok:
                scalars[0], scalars[1], scalars[2], scalars[3] = theta, largest, since, changed
                return (
                    X[: n // stride],
                    V[: n // stride],
                    SINCE[: n // stride],
                    STUCK[: n // stride],
                    n,
                    True,
                )
            if stuck:
                if np.isnan(since):
                    since = t1
            else:
                since = np.nan
        if (n + 1) % stride == 0:
            X[n // stride], V[n // stride] = x, v
            SINCE[n // stride] = since
            STUCK[n // stride] = stick
        state[0], state[1], state[2], state[3], state[4] = x, v, acc, a, kick
    scalars[0], scalars[1], scalars[2], scalars[3] = theta, largest, since, changed
    return X, V, SINCE, STUCK, steps, False


_compiled_loop = numba.njit(cache=True, nogil=True)(_loop)


@numba.njit(cache=True, nogil=True)
def advance_steps(
    data,
    fric,
    state,
    inverse,
    minv,
    scalars,
    anchor,
    held,
    first,
    steps,
    stride,
    h,
    coefficients,
    tol,
    max_iter,
):
    """:func:`_loop` of the shaft's compiled residual and iteration matrix."""
    return _compiled_loop(
        compiled.residual,
        compiled.iteration_matrix,
        data,
        fric,
        state,
        inverse,
        minv,
        scalars,
        anchor,
        held,
        first,
        steps,
        stride,
        h,
        coefficients,
        tol,
        max_iter,
    )
