"""Time responses of the flexible shaft agree with the equilibria and their stability."""

import numpy as np
import pytest

from autobalancer.presets import load
from autobalancer.shaft.equilibria import equilibria
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.response import initial_state, simulate


@pytest.fixture(scope="module")
def fast():
    """One balancer in the plane of a small unbalance, strongly damped: fast convergence."""
    return load("flexible-shaft").params.replace(
        balancers=1,
        balancer_z=1.0,
        unbalance_mass=0.5,
        balancer_eccentricity=0.0,
        support_damping=1000.0,
        ball_damping=1.0,
    )


def test_converged_response_is_the_stable_equilibrium(fast):
    balanced = next(e for e in equilibria(fast) if e.kind == "balanced")
    assert balanced.stable and balanced.max_real_eigenvalue < -5
    model = ShaftModel(fast)
    q0, v0 = initial_state(model)
    q0[model.ball_slice()] = np.radians([60.0, -170.0])
    r = simulate(fast, 2.5, h=2e-3, initial=(q0, v0))
    assert r.settled
    got = np.sort(np.array(r.converged["ball_angles"][0]))
    want = np.sort(np.array(balanced.ball_angles[0]))
    np.testing.assert_allclose(got, want, atol=1e-3)
    assert max(r.converged["amplitudes"].values()) < 1e-6  # perfect balancing, reached


def test_an_unstable_equilibrium_is_left(fast):
    unstable = next(e for e in equilibria(fast) if not e.stable)
    model = ShaftModel(fast)
    q0 = unstable.q.copy()
    q0[model.ball_slice()] += 1e-6
    r = simulate(fast, 1.0, h=2e-3, initial=(q0, np.zeros(model.ndof)))
    drift = np.abs(np.angle(np.exp(1j * (r.q[-1] - unstable.q)[model.ball_slice()]))).max()
    assert drift > 1e-4  # a hundredfold at least
    growth = np.log(drift / 1e-6) / r.t[-1]  # 1/s, against the largest eigenvalue
    assert growth == pytest.approx(unstable.max_real_eigenvalue, rel=0.3)


def test_table2_initial_state():
    model = ShaftModel(load("flexible-shaft").params)
    q0, v0 = initial_state(model)
    for k in range(model.layout.nodes):
        x, y = model.deflection(q0[None], k)[0]
        assert x == pytest.approx(1e-8) and y == 0.0
    assert np.all(v0 == 0)
    np.testing.assert_allclose(q0[model.ball_slice()], [0.0, np.pi, 0.0, np.pi])
