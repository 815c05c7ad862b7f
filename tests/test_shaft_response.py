"""Time responses of the flexible shaft agree with the equilibria and their stability."""

import numpy as np
import pytest

from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile
from autobalancer.shaft.equilibria import balanced_equilibrium, equilibria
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


def test_balls_lag_a_spin_up_as_the_closed_form_says():
    """Balls at 0 and π on a shaft without unbalance stay opposite and the shaft stays
    straight; each then obeys m ρ² (φ'' + ω') + D φ' = 0 under the ramp ω = ω' t."""
    params = load("flexible-shaft").params.replace(
        unbalance_eccentricity=0.0, balancer_eccentricity=0.0
    )
    model = ShaftModel(params)
    q0, v0 = np.zeros(model.ndof), np.zeros(model.ndof)
    q0[model.ball_slice()] = [0.0, np.pi, 0.0, np.pi]
    rate, t_end = 100.0, 0.5  # rad/s², s
    profile = SpeedProfile.ramp(0.0, 2 * rate * t_end, 2 * t_end)
    r = simulate(params, t_end, initial=(q0, v0), profile=profile, h=1e-4, sample=1e-3)
    tau = params.ball_mass[0] * params.race_radius[0] ** 2 / params.ball_damping[0]
    t = r.t
    want = -rate * tau * (t - tau * (1 - np.exp(-t / tau)))
    got = r.q[:, model.ball_slice()] - q0[model.ball_slice()]
    np.testing.assert_allclose(got, np.repeat(want[:, None], 4, 1), atol=1e-5 * np.abs(want).max())
    assert np.abs(r.q[:, : 2 * model.plane]).max() < 1e-12


def test_slow_run_up_follows_the_steady_whirl(fast):
    """Without balls, a slow run-up passes through the steady whirl at each speed."""
    params = fast.replace(omega=150.0)
    profile = SpeedProfile.ramp(0.0, 150.0, 15.0)
    r = simulate(params, 17.0, balls=False, profile=profile, h=5e-4, sample=1e-2)
    for omega in (30.0, 150.0):
        steady = equilibria(params.replace(omega=omega), balls=False)[0].amplitudes["rim1"]
        k = min(np.searchsorted(r.t, omega / 10.0), r.t.size - 1)
        assert r.amplitudes["rim1"][k] == pytest.approx(steady, rel=0.03)


def test_samples_are_the_steps_of_a_full_run(fast):
    full = simulate(fast, 0.05, h=1e-4, sample=1e-4)
    some = simulate(fast, 0.05, h=1e-4, sample=5e-4)
    np.testing.assert_allclose(some.t, np.arange(101) * 5e-4, atol=1e-15)
    np.testing.assert_array_equal(some.q, full.q[::5])


def test_extremes_are_those_of_every_step_between_samples(fast):
    full = simulate(fast, 0.05, h=1e-4, sample=1e-4)
    some = simulate(fast, 0.05, h=1e-4, sample=5e-4)
    for name, radius in full.amplitudes.items():
        lo, hi = some.extremes[name][1:].T
        np.testing.assert_array_equal(lo, radius[1:].reshape(-1, 5).min(axis=1))
        np.testing.assert_array_equal(hi, radius[1:].reshape(-1, 5).max(axis=1))
        assert some.extremes[name][0].tolist() == [radius[0], radius[0]]


def test_table4_from_time_responses():
    """Paper 000, Table 4 / Fig. 9: from Table 2's start the responses converge to the
    balanced equilibria, and the target grows with the balancers' distance from the
    unbalance (perfect balancing in its plane)."""
    shaft = load("flexible-shaft").params
    targets = []
    for z in ((1.0, 1.0), (0.7, 1.3), (0.2, 1.8)):
        params = shaft.replace(balancer_z=z)
        r = simulate(params, 20.0)
        want = balanced_equilibrium(params)
        for k, a in want.amplitudes.items():
            assert r.converged["amplitudes"][k] == pytest.approx(a, rel=5e-3, abs=2e-5)
        targets.append(r.target_function_mm2)
    assert targets[0] < 1e-3 < 280 < targets[1] < 300 < 11000 < targets[2]
