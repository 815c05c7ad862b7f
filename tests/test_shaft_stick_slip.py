"""Stick-slip time responses of the flexible shaft with Coulomb friction on its balls
(autobalancer.shaft.stick_slip, autobalancer.shaft.friction_stepping): without friction
they are the fluid-drag runs to rest, with friction every resting state is held by it and
lies in the equilibrium set, the planar limit is paper 001's stick-slip model, the resting
angles converge with the step and do not depend on the units (docs/shaft-friction.md)."""

import json

import numpy as np
import pytest
from numpy.typing import NDArray
from rotor_family import random_rotor, scaled
from test_shaft_friction import planar_on_a_shaft

from autobalancer import shaft as shaft_api
from autobalancer.cli import main
from autobalancer.errors import ParameterError
from autobalancer.friction.equilibrium_set import whirl
from autobalancer.friction.simulation import simulate
from autobalancer.presets import load
from autobalancer.shaft import compiled, friction_stepping
from autobalancer.shaft.friction_set import holds, station_whirls
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import newton
from autobalancer.shaft.response import rest_scales, simulate_to_rest
from autobalancer.shaft.stick_slip import (
    random_starts,
    simulate_stick_slip,
    stick_slip_runs,
)


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def test_without_friction_a_run_is_the_fluid_drag_run_to_rest(shaft):
    """μ = 0: no impulse, the same generalized-α steps and rest rule, bit for bit."""
    fluid = simulate_to_rest(shaft)
    dry = simulate_stick_slip(shaft, 0.0)
    assert fluid.settled and dry.settled and dry.state == "rest"
    np.testing.assert_array_equal(dry.q, fluid.q)
    assert dry.t == fluid.t and dry.settle_time == fluid.t_rest
    assert dry.ball_angles == fluid.ball_angles
    assert dry.target_function_mm2 == pytest.approx(fluid.target_function_mm2, rel=1e-12)
    assert not dry.stuck.any()


def _held_state(params, angles):
    """The full static state (Newton on the shaft's coordinates) with the balls held at
    ``angles`` (rad, rotating frame)."""
    model = ShaftModel(params)
    start = np.zeros((1, model.ndof))
    start[:, model.ball_slice()] = angles
    free = np.zeros(model.ndof, dtype=bool)
    free[: model.ball_slice().start] = True
    solved = newton(model, start, free=free)
    assert solved.converged.all()
    return model, solved.q[0]


def _held_forces(params, angles) -> tuple[float, NDArray, NDArray]:
    """At the held state of ``angles``: the largest relative difference of the exact
    normal forces from the set's m ω² (ρ + Re(w e^{-iφ})), and the μ that holds each ball
    by the full statics (|τ| / ρ|N|) and by the set's first-order forces."""
    model, q = _held_state(params, angles)
    data = compiled.pack(model)
    zero = np.zeros_like(q)
    N = np.empty(model.n_balls)
    friction_stepping.normal_forces(q, zero, zero, params.omega, 0.0, data, N)
    torque = compiled.residual_at(q, zero, zero, params.omega, 0.0, data)[model.ball_slice()]
    w, names = station_whirls(params, angles[None])
    per = params.balls_per_balancer
    first_N, first_mu, exact_mu = (np.empty_like(N) for _ in range(3))
    for i, phi in enumerate(angles):
        j = i // per
        z = w[0, names.index(f"rb{j + 1}")] * np.exp(-1j * phi)
        rho = params.race_radius[j]
        first_N[i] = params.ball_mass[j] * params.omega**2 * (rho + z.real)
        first_mu[i] = abs(z.imag) / (rho + z.real)
        exact_mu[i] = abs(torque[i]) / (rho * abs(N[i]))
    return float(np.max(np.abs(N - first_N) / first_N)), exact_mu, first_mu


def test_the_normal_force_and_the_stick_condition_are_friction_sets_to_first_order(shaft):
    """At held states (random angles, full statics by Newton) N from the ball's own
    equation of motion equals the set's m ω² (ρ + Re(w e^{-iφ})), and the friction that
    holds each ball, |τ|/(ρ|N|), the set's |Im(w e^{-iφ})|/(ρ + Re(w e^{-iφ})), within
    their second-order terms: with every eccentric mass halved the whirls halve and the
    differences fall fourfold for N (relative to N ≈ m ω² ρ) and twofold for μ (relative to
    μ ∝ |w|); measured 0.2-0.5 % and 1-5 %. holds() is exactly the set's condition."""
    half = shaft.replace(
        unbalance_mass=0.5 * shaft.unbalance_mass[0], ball_mass=0.5 * shaft.ball_mass[0]
    )
    for seed in range(2):
        angles = np.random.default_rng(seed).uniform(0, 2 * np.pi, 4)
        n_full, exact, first = _held_forces(shaft, angles)
        n_half, exact_half, first_half = _held_forces(half, angles)
        assert 1e-5 < n_full < 1e-2
        assert n_half / n_full == pytest.approx(0.25, abs=0.08)
        mu_full = np.abs(exact - first).max() / exact.max()
        mu_half = np.abs(exact_half - first_half).max() / exact_half.max()
        assert mu_full < 0.06
        assert mu_half / mu_full == pytest.approx(0.5, abs=0.15)
        need = float(first.max())
        assert holds(shaft, need * (1 + 1e-9), angles[None])[0]
        assert not holds(shaft, need * (1 - 1e-9), angles[None])[0]


def _in_the_set(result) -> None:
    """Every run at rest is held by friction in the full statics (the holding torque
    within its bound) and lies in the set."""
    rest = result.settled
    assert rest.sum() >= 2, result.state
    assert result.in_set[rest].all()
    assert np.all(result.friction_ratio[rest] <= 1.0 + 1e-9), result.friction_ratio


def test_resting_states_lie_in_the_equilibrium_set(shaft):
    result = stick_slip_runs(shaft, 0.05, 6, 3)
    _in_the_set(result)
    one = simulate_stick_slip(shaft, 0.02, initial=tuple(x[0] for x in random_starts(shaft, 1, 4)))
    assert one.settled and one.in_set and one.stuck.all()
    assert one.friction_ratio <= 1.0 + 1e-9
    assert np.all(one.v[model_balls(shaft)] == 0.0)


def model_balls(params) -> slice:
    return ShaftModel(params).ball_slice()


@pytest.mark.parametrize("seed", [2, 3, 1, 49])
def test_resting_states_lie_in_the_set_across_the_rotor_family(seed):
    """Seeded rotors of tests/rotor_family.py: 12 g (seed 2), 1 kg (3), 47 kg (1) and
    415 kg (49), μ = 0.1."""
    rotor = random_rotor(np.random.default_rng(seed))
    result = stick_slip_runs(rotor, 0.1, 3, 0)
    _in_the_set(result)


def _pushed_balanced_state(params) -> tuple[NDArray, NDArray]:
    """The stable balanced state of ``params`` (at rest in the rotating frame) with its
    first coordinate 2 % off: balls that need no holding torque, a shaft that rings."""
    (balanced,) = [
        e for e in shaft_api.find_equilibria(params).equilibria if e.kind == "balanced" and e.stable
    ][:1]
    q = balanced.q.copy()
    q[0] *= 1.02
    return q, np.zeros_like(q)


@pytest.mark.parametrize(
    "rotor, mu, divisors",
    [("placed", 0.01, (2, 3)), ("seed 8", 0.02, (2,)), ("seed 11", 0.02, (3,))],
)
def test_held_balls_do_not_chatter(shaft, rotor, mu, divisors):
    """Balls held at the balanced state while the shaft rings: they stay stuck from the
    first step on, where they are, and the run rests. At the generalized-α steps' old
    ρ∞ = 0.9 these steps (h/2, h/3 of rest_scales) let the rings above the resolved modes
    grow under the one-step lag of the friction impulse until the balls chattered, stuck
    and slipping by turns, and ratcheted away: the runs ended "slipping" or "settling" at
    the cap (docs/shaft-friction.md, "Chatter"). The preset with its balancers at 0.75 and
    1.25 m; family rotors 8 and 11."""
    if rotor == "placed":
        params = shaft.replace(balancer_z=(0.75, 1.25))
    else:
        params = random_rotor(np.random.default_rng(int(rotor.split()[1])))
    q0, v0 = _pushed_balanced_state(params)
    balls = model_balls(params)
    revolution = 2 * np.pi / params.omega
    for divisor in divisors:
        h = rest_scales(params).h / divisor
        run = simulate_stick_slip(
            params, mu, initial=(q0, v0), h=h, t_max=600 * revolution, record=True
        )
        assert run.settled, run.reason
        assert run.settle_time < 10 * h  # held from the first steps on
        np.testing.assert_allclose(run.q[balls], q0[balls], rtol=0, atol=1e-6)
        table = run.columns()
        assert all(np.all(table[k][1:] == 1) for k in table if k.startswith("stuck"))


def test_a_ball_pressed_against_its_friction_limit_rests():
    """Family rotor 2 (12 g) at μ = 0.005: one ball comes to rest on the boundary of the
    set, pressed against its friction limit; it creeps to it ever more slowly (3e-8 ω
    after 200 revolutions, round-off after 400) and never sticks. It counts as held (at
    most CREEP_RATE ω), so the run rests at the set's boundary instead of "slipping" at
    the cap of 4000 revolutions."""
    rotor = random_rotor(np.random.default_rng(2))
    q0, v0 = random_starts(rotor, 2, seed=2)
    run = simulate_stick_slip(rotor, 0.005, initial=(q0[0], v0[0]))
    assert run.settled, run.reason
    assert run.friction_ratio == pytest.approx(1.0, abs=5e-3)  # on the boundary (1.001)
    assert run.t < 1000 * 2 * np.pi / rotor.omega


def test_a_run_the_step_does_not_resolve_is_run_again_with_smaller_steps(shaft):
    """The preset with its unbalance 1.65 cm from balancer 1 (a short, stiff beam element
    between them), μ = 0.03: at the default step one start failed (Newton's method, then
    a singular matrix) and another blew up and stopped with a whirl of 1e100 m, "at rest"
    where friction could hold nothing (holding torque 475 times its bound). Each run is
    run again with the step halved until it resolves: all four rest, held, near 200 mm²."""
    params = shaft.replace(unbalance_z=(0.5165276355285291,))
    q0, v0 = random_starts(params, 4, 0)
    h = rest_scales(params).h
    for k in range(4):
        run = simulate_stick_slip(params, 0.03, initial=(q0[k], v0[k]))
        assert run.settled, run.reason
        assert run.friction_ratio <= 1.0 and run.in_set
        assert 100 < run.target_function_mm2 < 300
        if k in (0, 3):  # the failed and the blown-up start
            assert run.h <= h / 2 * (1 + 1e-12)


def _planar_start(friction, rotor, beta, x, y):
    """The same start for both models: the balls at ``beta`` (rad from the unbalance), at
    rest, the table on the whirl of those angles moved by (x, y) (m); on the shaft its
    held static state (the rigid shaft's 1e-8 bending included, so that its light
    supports do not start to ring) moved as a rigid body."""
    z = complex(whirl(friction, np.asarray(beta)[None])[0]) + complex(x, y)
    model, q = _held_state(rotor, np.asarray(beta))
    for i, (kind, _) in enumerate(model.layout.beam.masters):
        if kind == "w":
            q[i], q[model.plane + i] = q[i] + x, q[model.plane + i] + y
    return np.array([z.real, z.imag, *beta]), q


def test_the_planar_limit_is_paper_001s_stick_slip_model():
    """Paper 001's balancer (point-mass balls, no drag) on a rigid, short shaft
    (test_shaft_friction.planar_on_a_shaft): from the same starts both come to rest at the
    same angles and times. The mapping leaves out the supports' millionth of the mass and
    the shaft's 1e-8 compliance (the smooth motions agree to plotting accuracy); what
    remains is the two schemes' first-order error at the stick-slip events, so both run
    at 1e-4 s (measured: 2e-3 rad at most, 1e-3 rad at 2.5e-5 s; settle times within
    1e-3 s) and must agree within 0.01 rad and 1 %."""
    friction = load("cd-drive").params.replace(ball_inertia_factor=0.0)
    rotor = planar_on_a_shaft(friction).replace(ball_damping=0.0)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3):
        beta = rng.uniform(0, 2 * np.pi, 2)
        x, y = rng.uniform(-1e-4, 1e-4, 2)
        planar_q, q = _planar_start(friction, rotor, beta, x, y)
        planar = simulate(friction, planar_q[None], np.zeros((1, 4)), t_max=30.0, dt=1e-4)
        dry = simulate_stick_slip(rotor, friction.mu[0], initial=(q, np.zeros_like(q)), h=1e-4)
        assert planar.settled[0] and dry.settled
        angles = np.mod(np.ravel(dry.ball_angles), 2 * np.pi)
        difference = np.abs(np.angle(np.exp(1j * (angles - planar.beta[0]))))
        worst = max(worst, float(difference.max()))
        assert dry.settle_time == pytest.approx(planar.settle_time[0], rel=0.01)
    assert worst <= 0.01, worst


def test_the_resting_angles_converge_with_the_step(shaft):
    """h, h/2, h/4 (h of rest_scales): the resting angles change by less than 0.03 rad
    from h to h/2 and less again from h/2 to h/4 (first order through the events;
    measured 0.004 to 0.018 rad, then 0.001 to 0.013)."""
    q0, v0 = random_starts(shaft, 2, 3)
    h = simulate_stick_slip(shaft, 0.05, t_max=1.0).h
    first, second = [], []
    for k in range(2):
        angles = [
            np.ravel(simulate_stick_slip(shaft, 0.05, initial=(q0[k], v0[k]), h=h / f).ball_angles)
            for f in (1, 2, 4)
        ]
        first.append(np.abs(angles[0] - angles[1]).max())
        second.append(np.abs(angles[1] - angles[2]).max())
    assert max(first) < 0.03
    assert sum(second) < sum(first)


def test_a_rotor_in_other_units_rests_at_the_same_angles(shaft):
    """Every mass × 1e3, length × 1e-2, time × 10: the steps, windows and starts scale
    with the rotor, so the runs are the same in units of 1/ω but for round-off, which the
    stick-slip events amplify (measured 7e-5 rad; the step's own error is 1e-2 rad)."""
    mass, length, time = 1e3, 1e-2, 10.0
    other = scaled(shaft, mass=mass, length=length, time=time)
    a = stick_slip_runs(shaft, 0.05, 2, 5)
    b = stick_slip_runs(other, 0.05, 2, 5)
    np.testing.assert_allclose(b.angles, a.angles, atol=1e-3)
    np.testing.assert_allclose(b.target, a.target * length**2, rtol=1e-3)
    np.testing.assert_allclose(b.settle_time, a.settle_time * time, rtol=1e-2)


def test_balls_at_rest_inside_the_set_stay_put(shaft):
    """From a resting state at rest: every ball sticks from the first step on and does
    not move (the impulse of a held ball is its static torque, exactly)."""
    start = simulate_stick_slip(
        shaft, 0.05, initial=tuple(x[0] for x in random_starts(shaft, 1, 7))
    )
    assert start.settled
    q = start.q.copy()
    again = simulate_stick_slip(shaft, 0.05, initial=(q, np.zeros_like(q)), record=True)
    balls = model_balls(shaft)
    assert again.settled and again.in_set
    assert again.settle_time == pytest.approx(again.h, rel=1e-9)
    np.testing.assert_allclose(again.q[balls], q[balls], rtol=0, atol=1e-9)
    table = again.columns()
    assert all(np.all(table[k][1:] == 1) for k in table if k.startswith("stuck"))


def test_stick_slip_runs_are_the_same_on_two_workers(shaft):
    one = stick_slip_runs(shaft, 0.05, 4, 11, workers=1)
    two = stick_slip_runs(shaft, 0.05, 4, 11, workers=2)
    np.testing.assert_array_equal(one.angles, two.angles)
    np.testing.assert_array_equal(one.target, two.target)
    assert one.to_dict() == two.to_dict()
    table = one.columns()
    assert list(table)[:6] == ["run", "settled", "state", "settle_time", "target", "in_set"]
    assert len(table["phi22"]) == 4


def test_a_run_capped_before_rest_says_how_it_moves(shaft):
    capped = simulate_stick_slip(shaft, 0.05, t_max=0.5)
    assert not capped.settled and capped.state in ("slipping", "settling", "rolling")
    assert "not at rest by t_max" in capped.reason
    assert capped.to_dict()["settle_time"] is None
    assert json.dumps(capped.to_dict())


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda p: simulate_stick_slip(p, -0.1), "mu must be finite"),
        (lambda p: simulate_stick_slip(p, [0.1, 0.1, 0.1]), "mu needs one value or 2"),
        (lambda p: simulate_stick_slip(p, 0.1, tol=0.0), "tol must be"),
        (lambda p: simulate_stick_slip(p, 0.1, h=0.0), "h must be a time > 0"),
        (lambda p: simulate_stick_slip(p, 0.1, t_max=0.01), "t_max must exceed the window"),
        (lambda p: simulate_stick_slip(p, 0.1, h=1e-12), r"at most 1e\+08 steps"),
        (lambda p: simulate_stick_slip(p, 0.1, initial=(np.zeros(3), np.zeros(3))), "needs 18"),
        (lambda p: simulate_stick_slip(p, 0.1, drag="no"), "drag must be True or False"),
        (lambda p: stick_slip_runs(p, 0.1, 0, 1), "runs must be from 1"),
        (lambda p: stick_slip_runs(p, 0.1, 2, -1), "seed must be from 0"),
        (lambda p: stick_slip_runs(p, 0.1, 2, 1, whirl=2.0), "whirl must be from 0 to 1"),
        (lambda p: stick_slip_runs(p, 0.1, 2, 1, workers=0), "workers must be from 1"),
    ],
)
def test_bad_inputs_are_one_line(shaft, call, message):
    with pytest.raises(ParameterError, match=message) as error:
        call(shaft)
    assert "\n" not in str(error.value)


def test_the_command_line(capsys):
    argv = ["shaft-stick-slip", "--mu", "0.05", "--runs", "2", "--seed", "1", "--workers", "1"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 2 and out["mu"] == [0.05, 0.05] and out["drag"] is True
    assert 0 <= out["fraction_settled"] <= 1 and out["states"]["rest"] >= 1
    assert main(["shaft-stick-slip", "--mu", "-1", "--runs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("autobalancer: error:") and err.count("\n") == 1
