"""Time responses of the flexible shaft agree with the equilibria and their stability."""

import numpy as np
import pytest
from rotor_family import random_rotor, scaled

from autobalancer.errors import ConvergenceError, ParameterError
from autobalancer.presets import load
from autobalancer.profiles import SpeedProfile
from autobalancer.shaft import response
from autobalancer.shaft.equilibria import balanced_equilibrium, equilibria
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.response import (
    REST_TOL,
    initial_state,
    rest_measure,
    rest_scales,
    simulate,
    simulate_to_rest,
)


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


# -- runs to rest ---------------------------------------------------------------------


def _samples_of(params, run, initial=None):
    """The samples of ``run`` recomputed by a fixed-time :func:`simulate` to ``run.t`` with
    its steps, and their rest measures."""
    s = run.scales
    r = simulate(params, run.t, h=s.h, sample=s.stride * s.h, initial=initial)
    return r, rest_measure(ShaftModel(params), r.q, r.v, s.floor)


def test_a_run_to_rest_stops_once_at_rest_over_the_window(fast):
    run = simulate_to_rest(fast)
    s = run.scales
    assert run.settled and run.reason is None and run.restarts == 0
    assert run.measure <= run.tol == REST_TOL
    assert run.growth < 0  # beside the stable balanced state
    assert s.window <= run.t - run.t_rest < s.window + s.stride * s.h
    assert run.t < 0.5 * s.max_time  # stopped at rest, long before the time limit
    # the criterion on the same samples of a fixed-time run: above tol just before t_rest,
    # at most tol from there on
    full, measure = _samples_of(fast, run)
    np.testing.assert_allclose(full.t[-1], run.t, rtol=1e-12)
    np.testing.assert_allclose(full.q[-1], run.q, rtol=1e-9, atol=1e-12)
    start = int(np.argmin(np.abs(full.t - run.t_rest)))
    assert measure[start - 1] > run.tol and np.all(measure[start:] <= run.tol)
    # and it is the stable balanced equilibrium: perfect balancing, the balls at ±114°
    balanced = next(e for e in equilibria(fast) if e.kind == "balanced")
    np.testing.assert_allclose(
        np.sort(run.ball_angles[0]), np.sort(balanced.ball_angles[0]), atol=1e-5
    )
    assert max(run.amplitudes.values()) < s.floor


def test_the_time_of_rest_depends_on_the_start_not_on_a_fixed_time(fast):
    """From near the balanced state the run comes to rest sooner than from Table 2,
    at the same state."""
    far = simulate_to_rest(fast)
    near_start = far.q.copy()
    near_start[ShaftModel(fast).ball_slice()] += np.radians(0.5)
    near = simulate_to_rest(fast, initial=(near_start, np.zeros_like(far.q)))
    assert near.settled and near.t_rest < 0.7 * far.t_rest
    np.testing.assert_allclose(near.ball_angles, far.ball_angles, atol=1e-4)


def test_a_run_that_cannot_come_to_rest_says_so(fast):
    # not long enough: stopped at max_time, still moving
    short = simulate_to_rest(fast, max_time=3 * rest_scales(fast).window)
    assert not short.settled and short.t_rest is None
    assert short.t == pytest.approx(short.scales.max_time, rel=1e-12)
    assert short.measure > short.tol
    assert short.reason.startswith("not at rest by max_time")
    # at rest, but for less than the window when the time is up
    run = simulate_to_rest(fast)
    late = simulate_to_rest(fast, max_time=run.t_rest + 0.5 * run.scales.window)
    assert not late.settled and "at rest only since" in late.reason
    assert late.measure <= late.tol
    # balls without drag never come to rest: the longest default time, and a reason
    free = fast.replace(ball_damping=0.0)
    scales = rest_scales(free)
    assert scales.decay == 0.0
    assert scales.max_time * free.omega / (2 * np.pi) == pytest.approx(2e4)
    run = simulate_to_rest(free, max_time=100 * 2 * np.pi / free.omega)
    assert not run.settled and "rest measure" in run.reason and run.measure > 1e3 * run.tol
    with pytest.raises(ParameterError, match="max_time must exceed the window"):
        simulate_to_rest(fast, max_time=0.5 * scales.window)
    with pytest.raises(ParameterError, match="tol"):
        simulate_to_rest(fast, tol=0.0)
    with pytest.raises(ParameterError, match="initial state"):
        simulate_to_rest(fast, initial=(np.zeros(3), np.zeros(3)))


def test_balls_creeping_past_a_saddle_are_not_at_rest():
    """ROSS's example rotor on a third, softer support, with a hollow middle: from Table 2's
    start the balls of both balancers creep towards (0, π), an unstable equilibrium that
    grows at only 0.005 1/s. Their rates stay below the rest measure's tolerance over a
    window from t = 3.3 s on, where the rule without the equilibrium's stability stopped
    (0.056 rad from the saddle); the run goes on, and says why it is not at rest."""
    params = load("ross-example").params.replace(
        supports=3,
        support_z=(0.0, 0.75, 1.5),
        support_stiffness=(1e6, 3e5, 1e6),
        shaft_radius=(0.025, 0.025, 0.03, 0.03, 0.025, 0.025),
        shaft_inner_radius=(0.0, 0.0, 0.01, 0.01, 0.0, 0.0),
    )
    saddle = [e for e in equilibria(params) if not e.stable]
    run = simulate_to_rest(params, max_time=10.0)
    assert not run.settled and run.t == pytest.approx(10.0)
    assert "beside an unstable equilibrium" in run.reason
    growth = float(run.reason.split("max Re λ = ")[1].split(" ")[0])
    assert 0 < growth < 0.01
    # the state is near one of the unstable equilibria found by the search (balls of a
    # balancer in either order)
    here = np.array(run.ball_angles)

    def apart(angles):
        there = np.array(angles)
        return max(
            min(np.abs(np.angle(np.exp(1j * (a - b)))).max() for b in (t, t[::-1]))
            for a, t in zip(here, there, strict=True)
        )

    assert min(apart(e.ball_angles) for e in saddle) < 0.1


def test_the_default_step_resolves_the_rotating_frame_motion(fast):
    s = rest_scales(fast)
    w, freqs = fast.omega, natural_frequencies(fast, balls=True)
    assert s.resolved == pytest.approx(w + max(freqs[0], freqs[freqs <= 2 * w].max()))
    assert s.resolved * s.h == pytest.approx(2 * np.pi / 24)
    assert s.window >= 4 * 2 * np.pi / w and s.window >= 2 * 2 * np.pi / freqs[0]
    assert 100 <= s.max_time * w / (2 * np.pi) <= 2e4


@pytest.mark.parametrize("seed", [None, 47])
def test_the_verdict_and_the_time_of_rest_do_not_depend_on_units(fast, seed):
    """A rotor in other units (masses × 10³, lengths × 10⁻², times × 10) comes to rest at
    the same nondimensional time ωt, at the same state (the preset-based rotor and a
    member of the random family with two unbalances)."""
    base = fast if seed is None else random_rotor(np.random.default_rng(seed))
    mass, length, time = 1e3, 1e-2, 10.0
    other = scaled(base, mass=mass, length=length, time=time)
    a, b = rest_scales(base), rest_scales(other)
    for x, y in ((a.h, b.h), (a.window, b.window), (a.max_time, b.max_time)):
        assert y * other.omega == pytest.approx(x * base.omega, rel=1e-9)
    assert b.floor == pytest.approx(a.floor * length, rel=1e-12)
    model = ShaftModel(base)
    q, v = initial_state(model, deflection=a.floor)
    # deflections scale with the lengths; slopes and ball angles do not
    factor = np.ones(model.ndof)
    factor[: 2 * model.plane][[k == "w" for k, _ in model.layout.beam.masters] * 2] = length
    runs = [
        simulate_to_rest(base, initial=(q, v)),
        simulate_to_rest(other, initial=(q * factor, v * factor / time)),
    ]
    assert runs[0].settled and runs[1].settled
    sample = a.stride * a.h * base.omega
    assert abs(runs[1].t_rest * other.omega - runs[0].t_rest * base.omega) <= 1.01 * sample
    for k, r in runs[0].amplitudes.items():
        assert runs[1].amplitudes[k] == pytest.approx(r * length, rel=1e-6, abs=1e-9 * a.floor)
    np.testing.assert_allclose(runs[1].ball_angles, runs[0].ball_angles, atol=1e-7)


def test_a_run_starts_again_where_newton_fails(fast, monkeypatch):
    """A Newton failure after the first chunk: the run starts again from the last sample
    and comes to rest where it would have; failures without progress end it."""
    real = response.stream
    calls = []

    def failing_once(*args, **kw):
        calls.append(args[3])  # the time to integrate
        for k, part in enumerate(real(*args, **kw)):
            if len(calls) == 1 and k == 1:
                raise ConvergenceError("generalized-alpha: Newton did not converge (test)")
            yield part

    plain = simulate_to_rest(fast)
    monkeypatch.setattr(response, "stream", failing_once)
    again = simulate_to_rest(fast)
    assert again.settled and again.restarts == 1 and len(calls) == 2
    assert calls[1] < calls[0]  # from the last sample on, not from the start
    np.testing.assert_allclose(again.ball_angles, plain.ball_angles, atol=1e-6)

    def failing(*args, **kw):
        raise ConvergenceError("generalized-alpha: Newton did not converge (test)")
        yield  # a generator, like stream()

    monkeypatch.setattr(response, "stream", failing)
    failed = simulate_to_rest(fast)
    assert not failed.settled and failed.restarts == response._RETRIES + 1
    assert failed.reason.startswith("integration failed") and failed.t == 0.0
