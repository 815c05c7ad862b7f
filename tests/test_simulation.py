"""Stick-slip simulation of the balancer, random initial conditions, start-up, identification."""

import numpy as np
import pytest
from slip_experiment import SlipExperiment

from autobalancer.errors import Cancelled, ParameterError
from autobalancer.friction.equilibrium_set import in_equilibrium_set, whirl
from autobalancer.friction.identification import friction_from_slip
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.simulation import random_initial_conditions, simulate
from autobalancer.friction.startup import compare_startup
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile


@pytest.fixture(scope="module")
def batch(cd_drive):
    q0, v0 = random_initial_conditions(cd_drive, 48, seed=5)
    return q0, v0, simulate(cd_drive, q0, v0, t_max=6.0)


def test_initial_conditions_are_seeded_and_in_the_section5_box(cd_drive):
    a = random_initial_conditions(cd_drive, 500, seed=1)
    b = random_initial_conditions(cd_drive, 500, seed=1)
    c = random_initial_conditions(cd_drive, 500, seed=2)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.array_equal(a[0], c[0])
    q, v = a
    assert np.abs(q[:, :2]).max() <= 5.75e-4 and np.abs(v[:, :2]).max() <= 0.0209
    assert q[:, 2:].min() >= 0 and q[:, 2:].max() < 2 * np.pi and np.abs(v[:, 2:]).max() <= 182


def test_settled_balls_lie_in_the_equilibrium_set_some_worse_than_without(cd_drive, batch):
    """Fig. 13: resting positions fill part of the set, including where a > a_without."""
    _, _, result = batch
    settled = result.settled
    assert settled.sum() >= 10
    assert in_equilibrium_set(cd_drive, result.beta[settled]).all()
    assert np.any(result.amplitude[settled] > result.amplitude_without_abb)
    assert np.any(result.amplitude[settled] < result.amplitude_without_abb)
    # at rest the table performs the whirl of the ball angles: rho = z(beta)
    z = whirl(cd_drive, result.q[settled, 2:])
    offset = np.hypot(result.q[settled, 0] - z.real, result.q[settled, 1] - z.imag)
    assert np.all(offset <= 0.02 * (np.abs(z) + result.amplitude_without_abb))
    assert np.all(result.v[settled, 2:] == 0.0)
    assert np.all((result.beta >= 0) & (result.beta < 2 * np.pi))


def test_parallel_runs_equal_serial_runs(cd_drive, batch):
    q0, v0, serial = batch
    parallel = simulate(cd_drive, q0[:8], v0[:8], t_max=6.0, workers=2)
    for name in ("q", "v", "beta", "settled", "settle_time"):  # bit for bit
        np.testing.assert_array_equal(getattr(parallel, name), getattr(serial, name)[:8])


def test_stuck_balls_make_a_jeffcott_rotor_that_reaches_the_closed_form_whirl(cd_drive):
    """With μ = 1 the balls never slip: the table alone must settle on z = H U(β)."""
    params = cd_drive.replace(mu=1.0)
    beta = np.array([[0.3, 2.0], [4.0, 4.5]])
    q0 = np.column_stack([np.zeros(2), np.zeros(2), beta])
    result = simulate(params, q0, np.zeros_like(q0), t_max=15.0, dt=2.5e-4, rtol=1e-4)
    assert result.settled.all()
    np.testing.assert_array_equal(result.q[:, 2:], beta)
    z = whirl(params, beta)
    np.testing.assert_allclose(result.q[:, 0] + 1j * result.q[:, 1], z, atol=2e-4 * np.abs(z).max())


def test_frictionless_stepping_conserves_the_jacobi_integral_to_second_order(cd_drive):
    params = cd_drive.replace(mu=0.0, support_damping=0.0)
    model = BalancerModel(params)
    q0, v0 = random_initial_conditions(params, 1, seed=3)
    drifts = []
    for dt in (4e-4, 2e-4, 1e-4):
        r = simulate(params, q0, v0, t_max=0.2, dt=dt, record=0, record_every=1)
        tr = r.trajectory
        h = model.jacobi_integral(tr.q, tr.v, params.omega)
        drifts.append(np.ptp(h) / np.abs(h).max())
    drifts = np.array(drifts)
    assert drifts[-1] < 1e-4
    order = np.log2(drifts[:-1] / drifts[1:])
    assert np.all(order > 1.7)


def test_speed_profiles():
    ramp = SpeedProfile.ramp(0.0, 200.0, 2.0)
    assert ramp.omega(1.0) == 100.0 and ramp.domega(1.0) == 100.0 and ramp.domega(3.0) == 0.0
    staged = SpeedProfile.staged(200.0, 750.0, spin_up=1.0, dwell=4.0, final_ramp=5.0)
    assert staged.omega(3.0) == 200.0 and staged.omega(10.0) == 750.0 and staged.end == 10.0
    assert staged.domega(7.0) == pytest.approx(110.0)
    with pytest.raises(ParameterError, match="increase"):
        SpeedProfile((0.0, 0.0), (1.0, 2.0))


def test_ramp_is_followed_and_startup_strategies_compare(cd_drive):
    comparison = compare_startup(
        cd_drive,
        runs=4,
        seed=1,
        omega_final=300.0,
        spin_up=0.5,
        dwell=1.0,
        final_ramp=1.0,
        settle_after=0.5,
    )
    summary = comparison.to_dict()
    assert summary["omega_final"] == 300.0
    for name in ("direct", "staged"):
        assert 0 <= summary[name]["fraction_settled"] <= 1
        median = summary[name]["median_amplitude"]
        assert median is None or 0 < median < 1e-3
    assert comparison.staged_profile.end == 2.5


def test_friction_identification_recovers_mu_from_a_simulated_slip_experiment():
    """Eq. 8 applied to the simulated slip of one ball gives back the μ simulated."""
    m, d, L = 1.4e-4, 3e-3, 1.15e-2
    J = 0.4 * m * (d / 2) ** 2
    errors = []
    for dt in (1e-3, 1e-4, 1e-5):
        experiment = SlipExperiment(m, L, d, J, mu=0.03, omega0=30.0, jerk=2000.0)
        dw, w, history = experiment.run(dt, t_max=1.0)
        assert np.all(history == 0.0)  # sticking until the slip
        mu = friction_from_slip(dw, w, mass=m, race_radius=L, diameter=d, inertia=J)
        errors.append(abs(mu - 0.03))
    assert errors[-1] < 1e-5 and errors[0] > errors[1] > errors[-1]


def test_bad_simulation_input(cd_drive):
    q0, v0 = random_initial_conditions(cd_drive, 2, seed=0)
    with pytest.raises(ParameterError, match="t_max"):
        simulate(cd_drive, q0, v0, t_max=-1.0)
    with pytest.raises(ParameterError, match="shape"):
        simulate(cd_drive, q0[:, :3], v0[:, :3])
    with pytest.raises(ParameterError, match="finite"):
        simulate(cd_drive, q0 * np.nan, v0)


def test_a_run_stops_when_cancelled():
    params = load("cd-drive").params
    q0, v0 = random_initial_conditions(params, 2, seed=3)
    polls = []

    def cancelled():
        polls.append(1)
        return len(polls) > 5

    with pytest.raises(Cancelled, match=r"cancelled at t = 0\.05"):
        simulate(params, q0, v0, t_max=10.0, cancelled=cancelled)
    assert len(polls) == 6  # polled every 10 ms of simulated time, stopped at once
    with pytest.raises(Cancelled):
        compare_startup(params, runs=2, cancelled=lambda: True)
