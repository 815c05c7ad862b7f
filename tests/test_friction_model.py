"""Equations of motion of the planar balancer, checked against what they were not built from."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from autobalancer.friction.equilibrium_set import whirl
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.params import FrictionParams
from autobalancer.numerics.moreau_jean import dense_implicit_update


def _states(params, count, seed):
    rng = np.random.default_rng(seed)
    n = params.balls
    q = np.concatenate([rng.uniform(-3e-4, 3e-4, (count, 2)), rng.uniform(0, 7, (count, n))], 1)
    v = np.concatenate(
        [rng.uniform(-0.02, 0.02, (count, 2)), rng.uniform(-200, 200, (count, n))], 1
    )
    return q, v


def _lagrange_forces(model, q, v, omega):
    """Generalised forces from Lagrange's equations of T (kinematics) and V, by differences.

    M = d2T/dv2 and f = dT/dq - (d2T/dv dq) v - dV/dq + Q_damping, for constant Ω, with the
    kinetic energy of every body computed from its absolute velocity only.
    """
    p = model.params
    d = model.ndof

    def T(qq, vv):
        return float(model.kinetic_energy(qq[None], vv[None], omega)[0])

    hq, hv = 1e-5, 1e-3
    eye = np.eye(d)
    dT_dv = lambda qq, vv: np.array(  # noqa: E731
        [(T(qq, vv + hv * e) - T(qq, vv - hv * e)) / (2 * hv) for e in eye]
    )
    M = np.array([(dT_dv(q, v + hv * e) - dT_dv(q, v - hv * e)) / (2 * hv) for e in eye])
    mixed = np.array([(dT_dv(q + hq * e, v) - dT_dv(q - hq * e, v)) / (2 * hq) for e in eye]).T
    dT_dq = np.array([(T(q + hq * e, v) - T(q - hq * e, v)) / (2 * hq) for e in eye])
    dV_dq = np.zeros(d)
    dV_dq[:2] = p.support_stiffness * q[:2]
    damping = np.zeros(d)
    damping[:2] = -p.support_damping * (v[:2] + omega * np.array([-q[1], q[0]]))
    damping[2:] = -np.asarray(p.ball_damping) * v[2:]
    return M, dT_dq - mixed @ v - dV_dq + damping


@pytest.mark.parametrize("balls", [1, 2, 3])
def test_equations_match_lagrange_of_the_kinetic_energy(balls):
    params = FrictionParams(balls=balls, ball_damping=1e-6, ball_mass=(1.4e-4, 2e-4, 1e-4)[:balls])
    model = BalancerModel(params)
    q, v = _states(params, 3, balls)
    for k in range(3):
        M_ref, f_ref = _lagrange_forces(model, q[k], v[k], 216.4)
        f, _ = model.forces(q[k : k + 1], v[k : k + 1], 216.4, 0.0, viscous=True)
        M = model.mass_matrix(q[k : k + 1])[0]
        np.testing.assert_allclose(M, M_ref, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(f[0], f_ref, rtol=1e-5, atol=1e-9 * np.abs(f_ref).max())


def test_velocity_jacobian_of_forces_is_exact():
    params = FrictionParams(balls=2)
    model = BalancerModel(params)
    q, v = _states(params, 4, 7)
    _, dfdv = model.forces(q, v, 216.4, 35.0, viscous=True)
    h = 1e-6
    for j in range(model.ndof):
        dv = np.zeros_like(v)
        dv[:, j] = h * max(1.0, np.abs(v[:, j]).max())
        fp, _ = model.forces(q, v + dv, 216.4, 35.0, viscous=True)
        fm, _ = model.forces(q, v - dv, 216.4, 35.0, viscous=True)
        fd = (fp - fm) / (2 * dv[:, j : j + 1])
        np.testing.assert_allclose(dfdv[:, :, j], fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("balls", [1, 2, 3])
def test_complex_step_solver_matches_dense_matrix_form(balls):
    """The fast complex-form implicit update and the dense real-form one are one equation."""
    params = FrictionParams(balls=balls, ball_damping=3e-6)
    model = BalancerModel(params)
    q, v = _states(params, 20, 11)
    for viscous in (False, True):
        fast = model.implicit_update(q, v, 216.4, 40.0, 5e-4, 0.5, viscous=viscous)
        f, dfdv = model.forces(q, v, 216.4, 40.0, viscous=viscous)
        dense = dense_implicit_update(
            model.mass_matrix(q), f, dfdv, np.arange(2, 2 + balls), 5e-4, 0.5
        )
        for a, b in zip(fast, dense, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-14 * np.abs(b).max())


def test_jacobi_integral_is_conserved_without_dissipation():
    params = FrictionParams(support_damping=0.0, ball_damping=0.0)
    model = BalancerModel(params)
    q, v = _states(params, 1, 3)
    state0 = np.concatenate([q[0], v[0]])
    sol = solve_ivp(
        lambda t, s: model.viscous_rhs(s[None], params.omega)[0],
        (0, 0.3),
        state0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        dense_output=True,
    )
    states = sol.sol(np.linspace(0, 0.3, 50)).T
    h = model.jacobi_integral(states[:, :4], states[:, 4:], params.omega)
    assert np.ptp(h) < 1e-9 * np.abs(h).max()
    # and it is not conserved with damping: the check can fail
    damped = BalancerModel(params.replace(support_damping=5.0, ball_damping=1e-6))
    sol = solve_ivp(
        lambda t, s: damped.viscous_rhs(s[None], params.omega)[0], (0, 0.3), state0, rtol=1e-10
    )
    h_end = damped.jacobi_integral(sol.y[:4, -1][None], sol.y[4:, -1][None], params.omega)
    assert abs(h_end[0] - h[0]) > 1e-3 * abs(h[0])


def test_static_equilibrium_reproduces_eq7_forces(cd_drive):
    """At rest in the rotating frame the table rows balance and each ball needs
    F_T = m Ω² (x sin β - y cos β) and feels N = m Ω² (L + x cos β + y sin β)."""
    model = BalancerModel(cd_drive)
    rng = np.random.default_rng(0)
    beta = rng.uniform(0, 2 * np.pi, (10, 2))
    z = whirl(cd_drive, beta)
    q = np.column_stack([z.real, z.imag, beta])
    v = np.zeros_like(q)
    f, _ = model.forces(q, v, cd_drive.omega, 0.0)
    w2, m, L = cd_drive.omega**2, 1.4e-4, cd_drive.race_radius
    x, y = z.real[:, None], z.imag[:, None]
    np.testing.assert_allclose(f[:, :2], 0.0, atol=1e-12 * cd_drive.total_mass * w2 * 1e-4)
    friction_needed = m * w2 * (x * np.sin(beta) - y * np.cos(beta))
    np.testing.assert_allclose(-f[:, 2:] / L, friction_needed, rtol=1e-9, atol=1e-16)
    N = model.normal_forces(q, v, np.zeros_like(q), cd_drive.omega, 0.0)
    np.testing.assert_allclose(N, m * w2 * (L + x * np.cos(beta) + y * np.sin(beta)), rtol=1e-12)
