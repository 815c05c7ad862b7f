"""Flexible shaft: equilibria, their stability, and the paper's findings (Secs. 3-5)."""

import numpy as np
import pytest

from autobalancer.friction.params import FrictionParams
from autobalancer.friction.viscous import viscous_equilibria
from autobalancer.naming import target_function_mm2
from autobalancer.presets import load
from autobalancer.shaft.branch import linearised_branch, stability_map, stability_sweep
from autobalancer.shaft.equilibria import (
    balanced_equilibrium,
    capacity_exceeded,
    equilibria,
    station_amplitudes,
)
from autobalancer.shaft.linearisation import linearise
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


@pytest.fixture(scope="module")
def preset_equilibria(shaft):
    return equilibria(shaft)


def test_equilibria_are_equilibria(shaft, preset_equilibria):
    model = ShaftModel(shaft)
    for e in preset_equilibria:
        R = model.static_residual(e.q[None])[0]
        assert np.max(np.abs(R)) < 1e-9 * shaft.omega**2 * 0.19
    kinds = [e.kind for e in preset_equilibria]
    assert kinds[0] == "balanced" and "unbalanced" in kinds


def test_jacobians_match_finite_differences(shaft, preset_equilibria):
    model = ShaftModel(shaft)
    q = preset_equilibria[0].q
    K, C, _ = (x[0] for x in linearise(model, q[None]))
    d = model.ndof
    zero = np.zeros((1, d))
    for j in (0, 3, d - 1):
        h = 1e-7 * max(1.0, abs(q[j]))
        e = np.zeros(d)
        e[j] = h
        fd_K = (model.static_residual((q + e)[None]) - model.static_residual((q - e)[None]))[0] / (
            2 * h
        )
        fd_C = (model.residual(q[None], e[None], zero) - model.residual(q[None], -e[None], zero))[
            0
        ] / (2 * h)
        np.testing.assert_allclose(K[:, j], fd_K, rtol=1e-5, atol=1e-5 * np.abs(K).max())
        np.testing.assert_allclose(C[:, j], fd_C, rtol=1e-5, atol=1e-7 * np.abs(C).max())


def test_table3_partial_balancing(shaft, preset_equilibria):
    """Fig. 8 / Table 3: at ω = 300 rad/s the stable balanced state has the balls of each
    balancer spread about the side opposite the unbalance (paper: -139° and 152°), the
    balancer whirl rb1 nearly vanishes, and the target function drops."""
    balanced = preset_equilibria[0]
    assert balanced.stable
    angles = np.degrees(balanced.ball_angles[0])
    assert sorted(np.round(angles)) == pytest.approx([-139, 143], abs=2)
    without = equilibria(shaft, balls=False)[0]
    assert without.kind == "unbalanced" and without.stable
    assert balanced.amplitudes["rb1"] < 0.05 * without.amplitudes["rb1"]
    assert balanced.amplitudes["rs1"] < without.amplitudes["rs1"]
    assert balanced.amplitudes["rim1"] > without.amplitudes["rim1"]  # as in Table 3
    assert balanced.target_function_mm2 < without.target_function_mm2


def test_fig9_closer_balancers_balance_better(shaft):
    """Table 4: target function (a) zb = 0.2, 1.8 > (b) 0.7, 1.3 > (c) 1, 1 = 0."""
    targets = []
    for zb in ((0.2, 1.8), (0.7, 1.3), (1.0, 1.0)):
        params = shaft.replace(balancer_z=zb)
        balanced = next(e for e in equilibria(params) if e.kind == "balanced")
        assert balanced.stable
        targets.append(balanced.target_function_mm2)
    assert targets[0] > targets[1] > targets[2]
    assert targets[2] < 1e-12  # perfect balancing: the unbalance lies in the balancer planes


def test_perfect_balancing_in_the_plane_of_the_unbalance(shaft):
    """Fig. 10: a balancer in the plane of the unbalance cancels it: zero whirl everywhere,
    with the two balls at ±arccos(-m_im l / (2 m ρ)) from the unbalance."""
    params = shaft.replace(
        balancers=1, balancer_z=1.0, unbalance_mass=0.5, balancer_eccentricity=0.0
    )
    balanced = next(e for e in equilibria(params) if e.kind == "balanced")
    assert max(balanced.amplitudes.values()) < 1e-12
    expected = np.degrees(np.arccos(-0.5 * 0.1 / (2 * 0.51 * 0.12)))
    assert sorted(np.abs(np.degrees(balanced.ball_angles[0]))) == pytest.approx([expected] * 2)
    assert balanced.stable


def test_capacity_exceeded_is_reported(shaft):
    params = shaft.replace(ball_mass=0.01)
    assert capacity_exceeded(params)
    found = equilibria(params)
    assert all(e.kind == "unbalanced" for e in found)


def test_rigid_shaft_single_disk_is_the_planar_jeffcott_balancer(shaft):
    """One disk at midspan with the unbalance in its plane on a (nearly) rigid shaft: the
    planar viscous balancer of paper 001 with k = K1 + K2, b = C1 + C2, point balls."""
    params = shaft.replace(
        balancers=1,
        balancer_z=1.0,
        unbalance_mass=0.5,
        youngs_modulus=1e16,
        balancer_eccentricity=0.0,
    )
    planar = FrictionParams(
        omega=params.omega,
        table_mass=sum(params.support_mass) + params.balancer_mass[0],
        support_stiffness=sum(params.support_stiffness),
        support_damping=sum(params.support_damping),
        unbalance_mass=0.5,
        unbalance_eccentricity=params.unbalance_eccentricity[0],
        race_radius=params.race_radius[0],
        balls=2,
        ball_mass=params.ball_mass[0],
        ball_diameter=0.01,
        ball_inertia_factor=0.0,
        mu=0.0,
        ball_damping=params.ball_damping[0],
    )
    flat = [e for e in viscous_equilibria(planar)]
    found = equilibria(params)
    for e in found:
        beta = np.mod(np.array(e.ball_angles[0]), 2 * np.pi)
        match = [
            v
            for v in flat
            if np.max(np.abs(np.angle(np.exp(1j * (np.sort(beta) - np.sort(v.beta)))))) < 1e-4
        ]
        assert match, np.degrees(beta)
        assert e.amplitudes["rb1"] == pytest.approx(match[0].amplitude, rel=1e-4, abs=1e-12)
    balanced = next(e for e in found if e.kind == "balanced")
    planar_balanced = next(v for v in flat if v.kind == "balanced")
    assert balanced.stable == planar_balanced.stable
    # every eigenvalue of the planar balancer is one of the shaft's
    for lam in np.linalg.eigvals(_planar_jacobian(planar)):
        assert np.min(np.abs(balanced.eigenvalues - lam)) < 1e-4 * max(1.0, abs(lam))


def _planar_jacobian(planar):
    from autobalancer.friction.model import BalancerModel
    from autobalancer.friction.viscous import jacobian

    e = next(v for v in viscous_equilibria(planar) if v.kind == "balanced")
    state = np.concatenate([[e.x, e.y], e.beta, np.zeros(4)])
    return jacobian(BalancerModel(planar), state, planar.omega)


def test_fig5a_stable_well_above_the_first_critical_speed(shaft):
    w1, w2 = natural_frequencies(shaft, balls=True)[[0, 2]]
    sweep = stability_sweep(shaft, np.array([0.8 * w1, 1.5 * w1, 2.2 * w2, 300.0, 500.0]))
    assert sweep.stable.tolist() == [False, False, True, True, True]
    assert np.all(np.isfinite(sweep.max_real_eigenvalue))


def test_fig5b_no_balancing_without_fluid_damping(shaft):
    """D = 0: the balanced state is not asymptotically stable at any of these speeds."""
    sweep = stability_sweep(shaft.replace(ball_damping=0.0), np.array([150.0, 300.0, 500.0]))
    assert not sweep.stable.any()


def test_paper_support_damping_as_printed_is_unstable(shaft):
    """Table 1's C = "0.03 N m s" taken as 0.03 N s/m leaves the balanced state unstable at
    300 rad/s; read as 0.03 N s/mm (our preset) it is stable. See docs/shaft-model.md."""
    printed = shaft.replace(support_damping=0.03)
    balanced = next(e for e in equilibria(printed) if e.kind == "balanced")
    assert not balanced.stable


def test_no_balanced_state_when_the_balls_cannot_cancel_the_unbalance():
    params = load("flexible-shaft").params.replace(unbalance_mass=2.5)  # 0.25 > 4·0.51·0.12
    assert capacity_exceeded(params)
    assert balanced_equilibrium(params) is None
    sweep = stability_sweep(params, np.linspace(100.0, 300.0, 5))
    assert np.isnan(sweep.max_real_eigenvalue).all() and not sweep.stable.any()
    assert sweep.to_dict()["max_real_eigenvalue"] == [None] * 5  # JSON: null where none


def test_a_linearised_branch_gives_the_stability_at_another_drag(shaft):
    """The branch linearised at the preset's D and re-dragged agrees with a sweep solved
    and linearised at that D (C is linear in D; the equilibria do not depend on it), and
    its thinned speeds agree with a branch followed over those speeds only."""
    speeds = np.linspace(60.0, 330.0, 28)
    branch = linearised_branch(shaft, speeds)
    assert branch.found.sum() >= 20
    for drag in (0.0, 1.0, 7.5):
        direct = stability_sweep(shaft.replace(ball_damping=drag), speeds)
        redragged = branch.sweep(drag)
        np.testing.assert_array_equal(redragged.stable, direct.stable)
        np.testing.assert_allclose(
            redragged.max_real_eigenvalue, direct.max_real_eigenvalue, rtol=1e-7, atol=1e-9
        )
    assert branch.sweep(speed=shaft.omega).to_dict() == stability_sweep(shaft, speeds).to_dict()
    np.testing.assert_allclose(
        branch.growth(np.repeat(shaft.ball_damping, shaft.balls_per_balancer))[0],
        branch.growth()[0],
        rtol=1e-12,
    )
    thinned = branch.thinned(3)
    np.testing.assert_array_equal(thinned.omega, speeds[::3])
    mapped = stability_map(shaft, speeds[::3], np.array([0.5, 3.6]))
    for row, drag in enumerate((0.5, 3.6)):
        np.testing.assert_allclose(
            thinned.growth(drag)[0], mapped.max_real_eigenvalue[row], rtol=1e-6, atol=1e-9
        )


def test_the_balanced_state_from_the_branch_is_the_searched_one(shaft):
    """Newton's method from the branch interpolated at a speed between its grid speeds
    reaches the balanced state the full search finds; without the search, a start that
    leads nowhere gives None."""
    branch = linearised_branch(shaft, np.linspace(60.0, 330.0, 28))
    for omega in (97.0, 213.3, 251.0):
        here = shaft.replace(omega=omega)
        quick = balanced_equilibrium(here, branch.state_at(omega), search=False)
        full = balanced_equilibrium(here)
        assert quick is not None and quick.stable == full.stable
        np.testing.assert_allclose(quick.q, full.q, atol=1e-9)
        assert quick.target_function_mm2 == pytest.approx(full.target_function_mm2, rel=1e-9)
    assert branch.state_at(20.0) is None and branch.state_at(400.0) is None
    far = np.zeros_like(branch.states[0])  # all balls together at zero: not balanced
    assert balanced_equilibrium(shaft, far, search=False) is None


def test_a_branch_followed_without_searches_equals_the_full_one_where_found(shaft, monkeypatch):
    """``search=False`` is Newton's method from the linear balancing solution at every
    speed, nothing else (with balancer 1 at 0.33 m the balanced state ends below about
    210 rad/s, and the full procedure follows it there from its neighbours): the same
    states where it found them, and the full branch finds more."""
    import autobalancer.shaft.branch as module

    calls = []
    for name in ("_continued", "by_unbalance_continuation", "balanced_equilibrium"):
        original = getattr(module, name)
        monkeypatch.setattr(
            module, name, lambda *a, _f=original, _n=name, **k: (calls.append(_n), _f(*a, **k))[1]
        )
    params = shaft.replace(balancer_z=(0.33, shaft.balancer_z[1]))
    speeds = np.linspace(10.0, 330.0, 161)  # the dashboard's speeds
    quick = linearised_branch(params, speeds, search=False)
    assert calls == []
    full = linearised_branch(params, speeds)
    assert "_continued" in calls
    assert 5 <= quick.found.sum() < full.found.sum() < speeds.size
    assert not (quick.found & ~full.found).any()
    np.testing.assert_array_equal(quick.states[quick.found], full.states[quick.found])
    both = quick.found
    assert quick.sweep().stable[both].tolist() == full.sweep().stable[both].tolist()


def test_the_branch_finds_a_balanced_state_wherever_the_single_speed_solver_does(shaft):
    """A second route at every speed: with the balancers far from the unbalance (paper
    000, Fig. 9a) the linear balancing solution says the balls cannot balance at many
    speeds where a balanced state exists (the nonlinear one, found by continuation in the
    unbalance); the branch has one wherever :func:`balanced_equilibrium` finds one, and the
    same one where that is unique."""
    params = shaft.replace(balancer_z=(0.2, 1.8))
    speeds = np.linspace(10.0, 330.0, 33)
    branch = linearised_branch(params, speeds)
    single = [balanced_equilibrium(params.replace(omega=float(w))) for w in speeds]
    alone = np.array([e is not None for e in single])
    assert alone.sum() >= 10 and not (alone & ~branch.found).any()
    for k in np.flatnonzero(alone):
        np.testing.assert_allclose(
            single[k].target_function_mm2,
            target_function_mm2(station_amplitudes(ShaftModel(params), branch.states[k])),
            rtol=1e-6,
        )


def test_following_a_branch_can_be_cancelled(shaft):
    from autobalancer.errors import Cancelled

    polls = []

    def cancelled():
        polls.append(1)
        return len(polls) > 1

    params = shaft.replace(balancer_z=(0.33, shaft.balancer_z[1]))
    speeds = np.linspace(10.0, 330.0, 161)
    with pytest.raises(Cancelled):
        linearised_branch(params, speeds, cancelled=cancelled)
    assert len(polls) == 2  # it stopped at the first poll that said so
    branch = linearised_branch(params, speeds, cancelled=lambda: False)
    assert branch.sweep().to_dict() == linearised_branch(params, speeds).sweep().to_dict()


def test_a_branch_started_from_a_nearby_one_is_the_same_branch(shaft):
    """The state of a branch of nearby parameters (balancer 1 moved by 5 cm) at the preset's
    speed, given as ``start``, leads to the same branch; a start of another model (other
    coordinates) is ignored."""
    speeds = np.linspace(60.0, 330.0, 28)
    nearby = linearised_branch(shaft, speeds)
    params = shaft.replace(balancer_z=(0.55, shaft.balancer_z[1]))
    searched = linearised_branch(params, speeds, search=False)
    started = linearised_branch(params, speeds, search=False, start=nearby.state_at(shaft.omega))
    np.testing.assert_array_equal(started.found, searched.found)
    np.testing.assert_allclose(
        started.states[started.found], searched.states[searched.found], atol=1e-8
    )
    other = linearised_branch(params, speeds, search=False, start=np.zeros(3))
    np.testing.assert_array_equal(other.states, searched.states)


def test_perfect_balancing_of_a_family_member_is_found():
    """A balancer in the plane of the only unbalance balances it perfectly: the linear
    solution is exact and the station whirls vanish (about 1e-18 m). Newton's length floor
    was 1e-9 e (e the mass-centre offset, 1.3 mm here), so its tolerance asked for the
    deflections to 1e-19 e, below the round-off of forces of size m_u e ω²: from the exact
    solution the line search failed and no balanced state was reported. With the floor at
    1e-6 e the perfect balance is found, balanced and stable (seed 17 of the family, the
    lighter case of its placement test)."""
    from rotor_family import random_rotor

    from autobalancer.shaft.equilibria import find_equilibria

    p = random_rotor(np.random.default_rng(17))
    z = 0.3 * p.shaft_length
    rotor = p.replace(
        balancer_z=(z, 0.9 * p.shaft_length),
        unbalances=1,
        unbalance_z=(z,),
        unbalance_mass=(0.5 * p.unbalance_mass[0],),
        unbalance_eccentricity=(p.unbalance_eccentricity[0],),
        unbalance_angle=(0.0,),
    )
    found = find_equilibria(rotor)
    first = found.equilibria[0]
    assert found.no_balance_reason is None
    assert first.kind == "balanced" and first.stable
    assert max(first.amplitudes.values()) < 1e-15 * rotor.shaft_length
