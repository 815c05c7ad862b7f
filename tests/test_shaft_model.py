"""Nonlinear flexible-shaft equations, checked against what they were not built from."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh

from autobalancer.presets import load
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def _undamped(params):
    zeros2, zeros_n = (0.0, 0.0), 0.0
    return params.replace(
        support_damping=zeros2,
        ball_damping=zeros_n,
        balancer_translational_damping=zeros_n,
        balancer_rotational_damping=zeros_n,
    )


def _state(model, seed, scale=1e-3):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(1, model.ndof)) * scale
    qd = rng.normal(size=(1, model.ndof)) * scale * 20
    if model.n_balls:
        q[:, model.ball_slice()] = rng.uniform(0, 2 * np.pi, (1, model.n_balls))
        qd[:, model.ball_slice()] = rng.normal(size=(1, model.n_balls)) * 5
    return q, qd


def kinetic_energy(model, q, qd):
    """T from the absolute velocity of every point mass and the absolute angular velocity of
    every disk, both by complex-step differentiation of positions and rotation matrices."""
    h = 1e-30
    w = model.params.omega
    qc = q + 1j * h * qd
    T = np.zeros(q.shape[0])
    for pt, r, rc in zip(model.points, model.positions(q), model.positions(qc), strict=True):
        rd = rc.imag / h
        v = rd + w * np.stack([-r[:, 1].real, r[:, 0].real, np.zeros(q.shape[0])], -1)
        T += 0.5 * pt.mass * np.sum(v**2, -1)
    z_hat = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0]]) * w
    for disk, R, Rc in zip(
        model.disks, model.disk_rotations(q), model.disk_rotations(qc), strict=True
    ):
        R = R.real
        Rd = Rc.imag / h
        skew = np.swapaxes(R, 1, 2) @ (z_hat @ R + Rd)
        Om = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], -1)
        T += 0.5 * (disk.diametral * (Om[:, 0] ** 2 + Om[:, 1] ** 2) + disk.polar * Om[:, 2] ** 2)
    return T


def lagrange_residual(model, q, qd, qdd):
    """d/dt(dT/dq') - dT/dq + dV/dq by central differences of T and V (no damping).

    Every perturbed state goes through :func:`kinetic_energy` in one batch (the same
    differences as state by state, ~2600 states, in a fraction of the time)."""
    d = model.ndof
    steps = np.concatenate([np.eye(d), -np.eye(d)])  # +e_1 .. +e_d, then -e_1 .. -e_d
    hq, hv = 1e-6, 1e-2
    q0, v0 = q[0], qd[0]

    def dT_dv(Q, V):
        """dT/dq' at each row of (Q, V), shape (n, d)."""
        n = Q.shape[0]
        Qs = np.repeat(Q, 2 * d, axis=0)
        Vs = (V[:, None, :] + hv * steps[None]).reshape(-1, d)
        T = kinetic_energy(model, Qs, Vs).reshape(n, 2, d)
        return (T[:, 0] - T[:, 1]) / (2 * hv)

    def central(values, h):
        """Central differences along each e_i of values at q0 ± h e_i (or v0 ± h e_i)."""
        plus, minus = values.reshape(2, d, *values.shape[1:])
        return (plus - minus) / (2 * h)

    V0, Q0 = np.tile(v0, (2 * d, 1)), np.tile(q0, (2 * d, 1))
    M = central(dT_dv(Q0, v0 + hv * steps), hv)
    mixed = central(dT_dv(q0 + hq * steps, V0), hq).T
    dT_dq = central(kinetic_energy(model, q0 + hq * steps, V0), hq)
    dV_dq = central(model.potential_energy(q0 + hq * steps), hq)
    return M @ qdd[0] + mixed @ v0 - dT_dq + dV_dq, M


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {
            "balancers": 1,
            "balancer_z": 0.7,
            "unbalances": 2,
            "unbalance_z": (0.7, 1.6),
            "unbalance_angle": (0.0, 1.0),
            "balls_per_balancer": 3,
        },
        {"balancer_z": (1.0, 1.0), "balancer_eccentricity": 0.01},
    ],
)
def test_equations_are_lagrange_of_the_kinematic_energy(shaft, overrides):
    model = ShaftModel(_undamped(shaft.replace(**overrides)))
    q, qd = _state(model, 3)
    qdd = np.random.default_rng(4).normal(size=q.shape)
    R = model.residual(q, qd, qdd)[0]
    R_ref, M_ref = lagrange_residual(model, q, qd, qdd)
    np.testing.assert_allclose(
        model.mass_matrix(q)[0], M_ref, rtol=1e-6, atol=1e-8 * np.abs(M_ref).max()
    )
    np.testing.assert_allclose(R, R_ref, rtol=1e-5, atol=1e-6 * np.abs(R_ref).max())


def test_jacobi_integral_is_conserved_without_damping(shaft):
    model = ShaftModel(_undamped(shaft))
    q, qd = _state(model, 5, scale=2e-3)

    def rhs(t, s):
        d = model.ndof
        return np.concatenate([s[d:], model.acceleration(s[None, :d], s[None, d:])[0]])

    # rtol 1e-9 (not 1e-11): 40 % fewer steps, and the drift of h stays at the level of
    # rounding (7e-12; 3e-12 at 1e-11), four orders below the bound checked.
    sol = solve_ivp(
        rhs, (0, 0.05), np.concatenate([q[0], qd[0]]), method="DOP853", rtol=1e-9, atol=1e-11
    )
    d = model.ndof
    qq, vv = sol.y[:d].T, sol.y[d:].T  # every state of the run, as one batch
    T = kinetic_energy(model, qq, vv)
    T_minus = kinetic_energy(model, qq, -vv)
    T0 = kinetic_energy(model, qq, np.zeros_like(vv))
    h = 0.5 * (T + T_minus) - 2 * T0 + model.potential_energy(qq)
    assert h.shape == (sol.t.size,) and sol.t.size > 100
    assert np.ptp(h) < 1e-7 * np.abs(h).max()


def test_linearisation_at_rest_gives_the_natural_frequencies(shaft):
    params = shaft.replace(omega=1e-9)
    model = ShaftModel(params, balls=False)
    q = np.zeros((1, model.ndof))
    h = 1e-30
    K = np.array(
        [model.static_residual(q + 1j * h * e[None]).imag[0] / h for e in np.eye(model.ndof)]
    ).T
    M = model.mass_matrix(q)[0]
    w = np.sqrt(np.clip(eigh(K, M, eigvals_only=True), 0, None))
    np.testing.assert_allclose(w, natural_frequencies(params), rtol=1e-8)


def test_drive_acceleration_term_is_lagrange_of_the_time_dependent_frame(shaft):
    """With ω = ω(t), d/dt(∂T/∂q') gains ω̇ ∂²T/∂ω∂q'; nothing else in R depends on ω̇."""
    params = _undamped(shaft)
    model = ShaftModel(params)
    q, qd = _state(model, 9)
    qdd = np.zeros_like(q)
    wd, dw, hv = 250.0, 1e-2, 1e-2

    def dT_dv(omega):
        m = ShaftModel(params.replace(omega=omega))
        T = lambda b: kinetic_energy(m, q, b[None])[0]  # noqa: E731
        return np.array(
            [(T(qd[0] + hv * e) - T(qd[0] - hv * e)) / (2 * hv) for e in np.eye(m.ndof)]
        )

    w = params.omega
    want = wd * (dT_dv(w + dw) - dT_dv(w - dw)) / (2 * dw)
    got = (model.residual(q, qd, qdd, omega_dot=np.array([wd])) - model.residual(q, qd, qdd))[0]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())
