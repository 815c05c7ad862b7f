"""Isolated equilibria of the viscous balancer and their stability (paper 001, Sec. 4)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from autobalancer.friction.equilibrium_set import damped_eigenfrequency, whirl
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.viscous import critical_speed, jacobian, viscous_equilibria


def _ball_forces(params, beta):
    model = BalancerModel(params)
    z = whirl(params, beta)
    q = np.concatenate([[z.real, z.imag], beta])[None]
    f, _ = model.forces(q, np.zeros_like(q), params.omega, 0.0)
    return f[0, 2:]


@pytest.mark.parametrize("omega", [150.0, 185.0, 216.4, 400.0])
def test_closed_form_equilibria_are_all_the_roots(cd_drive, omega):
    """Newton from a grid of starts finds exactly the closed-form equilibria."""
    params = cd_drive.replace(omega=omega)
    known = np.array([e.beta for e in viscous_equilibria(params)])
    scale = params.ball_mass[0] * params.race_radius * omega**2 * 1e-5
    found = []
    for b1 in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        for b2 in np.linspace(0, 2 * np.pi, 12, endpoint=False):
            root, info, ok, _ = fsolve(
                lambda b: _ball_forces(params, b) / scale, [b1, b2], full_output=True, xtol=1e-13
            )
            if ok == 1 and np.abs(info["fvec"]).max() < 1e-9:
                found.append(np.mod(root, 2 * np.pi))
    found = np.array(found)

    def distance(a, b):
        d = np.abs(np.angle(np.exp(1j * (a[:, None, :] - b[None, :, :]))))
        return d.max(-1)

    assert distance(found, known).min(axis=1).max() < 1e-6  # every root is a known one
    assert distance(known, found).min(axis=1).max() < 1e-6  # every known one is found
    for e in viscous_equilibria(params):
        assert e.residual < 1e-12


def test_complex_step_jacobian_matches_differences(cd_drive):
    model = BalancerModel(cd_drive)
    e = viscous_equilibria(cd_drive)[0]
    state = np.concatenate([[e.x, e.y], e.beta, np.zeros(4)]) + 1e-3 * np.arange(8) * 1e-2
    J = jacobian(model, state, cd_drive.omega)
    fd = np.empty_like(J)
    for j in range(8):
        h = 1e-7 * max(1e-3, abs(state[j]))
        dp, dm = state.copy(), state.copy()
        dp[j] += h
        dm[j] -= h
        fd[:, j] = (
            model.viscous_rhs(dp[None], cd_drive.omega)[0]
            - model.viscous_rhs(dm[None], cd_drive.omega)[0]
        ) / (2 * h)
    np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())


def test_balanced_equilibrium_stable_only_above_critical_speed(cd_drive):
    w_c = critical_speed(cd_drive)
    w_d = damped_eigenfrequency(cd_drive)
    assert w_d < w_c < 1.05 * w_d  # just above resonance (Sec. 4)
    for omega, stable in (
        (0.8 * w_c, False),
        (0.99 * w_c, False),
        (1.01 * w_c, True),
        (3 * w_c, True),
    ):
        balanced = [
            e for e in viscous_equilibria(cd_drive.replace(omega=omega)) if e.kind == "balanced"
        ]
        assert balanced and all(e.stable == stable for e in balanced)


def test_below_resonance_balls_join_the_unbalance(cd_drive):
    """Sec. 5 / Fig. 12: at 150 rad/s the stable equilibrium has both balls at the unbalance."""
    stable = [e for e in viscous_equilibria(cd_drive.replace(omega=150.0)) if e.stable]
    assert len(stable) == 1 and stable[0].kind == "unbalanced"
    beta = np.angle(np.exp(1j * np.array(stable[0].beta)))
    assert np.all(np.abs(beta) < np.radians(15))


def test_no_stable_equilibrium_just_below_the_critical_speed(cd_drive):
    """Sec. 5: "for 179 rad/s no stable equilibrium point exists". Our model has such a
    window too; with the preset's drag it spans about 179.2 to 182.6 rad/s."""

    def any_stable(omega):
        return any(e.stable for e in viscous_equilibria(cd_drive.replace(omega=omega)))

    assert any_stable(178.0) and any_stable(183.0)
    assert not any_stable(179.5) and not any_stable(181.0) and not any_stable(182.4)


def test_time_response_confirms_linear_stability(cd_drive):
    """Started near the balanced equilibrium, the viscous balancer returns above the
    critical speed and leaves below it, at the rate of its least stable eigenvalue."""
    for omega, returns in ((216.4, True), (170.0, False)):
        params = cd_drive.replace(omega=omega)
        model = BalancerModel(params)
        e = next(e for e in viscous_equilibria(params) if e.kind == "balanced")
        state = np.concatenate([[0.0, 0.0], np.array(e.beta) + 0.05, np.zeros(4)])
        # The slow mode's time constant is ~10 s: waiting (20 s) for the offset to fall
        # below 0.01 took a minute. 6 s suffice to measure its rate: the fast modes have
        # decayed by t = 2 s and the log of the offset is a straight line from there.
        times = np.linspace(2.0, 6.0, 17)
        sol = solve_ivp(
            lambda t, s, m=model, w=omega: m.viscous_rhs(s[None], w)[0],
            (0, times[-1]),
            state,
            method="LSODA",
            t_eval=times,
            rtol=1e-8,
            atol=1e-11,
        )
        offset = np.abs(np.angle(np.exp(1j * (sol.y[2:4] - np.array(e.beta)[:, None])))).max(0)
        rate = np.polyfit(times, np.log(offset), 1)[0]
        at_rest = np.concatenate([[e.x, e.y], e.beta, np.zeros(4)])
        sigma = np.linalg.eigvals(jacobian(model, at_rest, omega)).real.max()
        assert (rate < 0) == (sigma < 0) == returns
        assert rate == pytest.approx(sigma, rel=0.15)  # 1/s; off by 5 % and 4 % here
