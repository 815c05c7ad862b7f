"""The Moreau-Jean stepper on stick-slip problems with closed-form solutions."""

import functools
import itertools
import math

import numpy as np
import pytest

from autobalancer.numerics.moreau_jean import (
    _solve_friction_impulse,
    dense_implicit_update,
    moreau_jean_step,
)


class CoulombOscillator:
    """m x'' + k x + F Sign(x') ∋ F_ext, a batch of identical oscillators."""

    ndof = 1
    frictional = np.array([0])

    def __init__(self, m: float, k: float, friction: float, force: float = 0.0) -> None:
        self.m, self.k, self.friction, self.force = m, k, friction, force

    def implicit_update(self, q, v, t, h, theta):
        mass = np.full((q.shape[0], 1, 1), self.m)
        f = self.force - self.k * q
        return dense_implicit_update(mass, f, np.zeros_like(mass), self.frictional, h, theta)

    def friction_bound(self, q, v, a, t):
        return np.full(q.shape, self.friction)


def _run(system, x0, h, t_end):
    q = np.array([[x0]])
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    ts, xs, vs, sticks = [], [], [], []
    for k in range(round(t_end / h)):
        step = moreau_jean_step(system, q, v, a, k * h, h)
        q, v, a = step.q, step.v, step.a
        ts.append((k + 1) * h)
        xs.append(q[0, 0])
        vs.append(v[0, 0])
        sticks.append(step.stick[0, 0])
    return np.array(ts), np.array(xs), np.array(vs), np.array(sticks)


def _closed_form(m, k, F, x0):
    """Turning points x_n = (-1)^n (x0 - 2 n F/k) every half period until |x_n| <= F/k."""
    w = math.sqrt(k / m)
    n_stop = math.ceil((x0 * k / F - 1) / 2)
    turning = [(-1) ** n * (x0 - 2 * n * F / k) for n in range(n_stop + 1)]
    return np.array(turning), n_stop * math.pi / w


#: The oscillator of the two tests below: m, k, F, x0.
OSCILLATOR = (1.0, 100.0, 2.0, 1.013)


@functools.cache
def _oscillator_run(h: float):
    """The run of :data:`OSCILLATOR` with step ``h`` to 1 s past the closed-form stop (each
    step size is run once for both tests; the arrays are read-only)."""
    m, k, F, x0 = OSCILLATOR
    _, t_stop = _closed_form(m, k, F, x0)
    arrays = _run(CoulombOscillator(m, k, F), x0, h, t_stop + 1.0)
    for a in arrays:
        a.flags.writeable = False
    return arrays


@pytest.mark.parametrize("h", [2e-3, 1e-3, 5e-4])
def test_coulomb_oscillator_loses_2F_over_k_per_half_cycle_and_stops_on_time(h):
    m, k, F, x0 = OSCILLATOR
    turning, t_stop = _closed_form(m, k, F, x0)
    t, x, v, stick = _oscillator_run(h)
    # turning points: where the velocity changes sign or the mass comes to rest
    idx = np.nonzero((v[:-1] * v[1:] < 0) | ((v[:-1] != 0) & (v[1:] == 0)))[0] + 1
    measured = x[idx][: len(turning) - 1]
    np.testing.assert_allclose(measured, turning[1:], atol=20 * h * F / k * math.sqrt(k / m))
    losses = np.abs(measured[:-1]) - np.abs(measured[1:])
    np.testing.assert_allclose(losses, 2 * F / k, atol=40 * h * F / k * math.sqrt(k / m))
    # stopping: stuck for good, at the last turning point, at the closed-form time
    last_slip = t[np.nonzero(~stick)[0][-1]]
    assert abs(last_slip - t_stop) < 4 * h
    assert np.all(v[t > t_stop + 4 * h] == 0.0)  # exact stick, not a small velocity
    assert x[-1] == pytest.approx(turning[-1], abs=20 * h * F / k * math.sqrt(k / m))


def test_errors_shrink_with_the_step():
    m, k, F, x0 = OSCILLATOR
    turning, t_stop = _closed_form(m, k, F, x0)
    errors = []
    for h in (4e-3, 2e-3, 1e-3, 5e-4):
        t, x, _, _ = _oscillator_run(h)  # the runs of the test above (one more step size)
        errors.append(abs(x[t <= t_stop + 0.5][-1] - turning[-1]))  # at t_stop + 0.5 s
    errors = np.array(errors)
    assert errors[-1] < errors[0] / 3  # at least first order overall
    assert errors[-1] < 5e-4


def test_stick_holds_exactly_below_the_friction_bound():
    """A block pushed by a constant force below μN never moves; above it, it accelerates
    at (F_ext - F)/m exactly."""
    held = CoulombOscillator(m=2.0, k=0.0, friction=3.0, force=2.9)
    t, x, v, stick = _run(held, 0.0, 1e-3, 1.0)
    assert np.all(v == 0.0) and np.all(x == 0.0) and stick.all()
    pushed = CoulombOscillator(m=2.0, k=0.0, friction=3.0, force=3.5)
    t, x, v, stick = _run(pushed, 0.0, 1e-3, 1.0)
    np.testing.assert_allclose(v, 0.25 * t, rtol=1e-12)
    assert not stick.any()


@pytest.mark.parametrize("nf", [1, 2, 3])
def test_impulse_solver_matches_enumeration_of_all_modes(nf):
    """Against brute force over every stick / slip+ / slip- combination."""
    rng = np.random.default_rng(nf)
    batch = 300
    A = rng.normal(size=(batch, nf, nf)) * 0.3
    W = np.einsum("bij,bkj->bik", A, A) + np.eye(nf) * rng.uniform(0.5, 2, (batch, 1, 1))
    v_free = rng.normal(size=(batch, nf))
    bound = rng.uniform(0, 2, (batch, nf))
    P, stick = _solve_friction_impulse(W, v_free, bound)
    for b in range(batch):
        solutions = []
        for mode in itertools.product((0, 1, -1), repeat=nf):
            G = np.array([W[b, i] if mode[i] == 0 else np.eye(nf)[i] for i in range(nf)])
            r = np.array(
                [-v_free[b, i] if mode[i] == 0 else -mode[i] * bound[b, i] for i in range(nf)]
            )
            p = np.linalg.solve(G, r)
            vel = v_free[b] + W[b] @ p
            ok = all(
                (abs(p[i]) <= bound[b, i] + 1e-12) if mode[i] == 0 else (mode[i] * vel[i] >= -1e-12)
                for i in range(nf)
            )
            if ok:
                solutions.append(p)
        assert any(np.allclose(P[b], s, atol=1e-10) for s in solutions)
        vel = v_free[b] + W[b] @ P[b]
        assert np.all(np.abs(vel[stick[b]]) < 1e-12)
