"""Generalized-alpha integrator: order, numerical damping, agreement with scipy."""

from itertools import pairwise

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from whole_response import integrate

from autobalancer.errors import ParameterError
from autobalancer.friction.model import BalancerModel
from autobalancer.numerics.generalized_alpha import GeneralizedAlpha, stream
from autobalancer.presets import load
from autobalancer.shaft.model import ShaftModel


def oscillator(omega):
    return lambda x, v, a, t: a + omega**2 * x


def forced_duffing(x, v, a, t):
    """x'' + 0.3 x' + x + x³ = f(t) with the exact solution x = sin t + 0.1 t²."""
    s = np.sin(t) + 0.1 * t * t
    ds = np.cos(t) + 0.2 * t
    dds = -np.sin(t) + 0.2
    f = dds + 0.3 * ds + s + s**3
    return a + 0.3 * v + x + x**3 - f


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 1.0])
def test_second_order_convergence_on_a_known_nonlinear_solution(rho):
    errors = []
    hs = [0.02, 0.01, 0.005]
    for h in hs:
        r = integrate(
            forced_duffing, np.array([0.0]), np.array([1.0]), 2.0, h, method=GeneralizedAlpha(rho)
        )
        exact = np.sin(r.t) + 0.1 * r.t**2
        errors.append(np.max(np.abs(r.x[:, 0] - exact)))
    order = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(order > 1.9) and np.all(order < 2.2)


def spectral_radius(rho, omega_h):
    """Spectral radius of the method's amplification matrix on x'' + ω²x = 0 (h = 1),
    from the scheme's equations written out here: L (x, v, a)_{n+1} = R (x, v, a)_n."""
    m = GeneralizedAlpha(rho)
    w2 = omega_h**2
    b, g, am, af = m.beta, m.gamma, m.alpha_m, m.alpha_f
    L = np.array([[1, 0, -b], [0, 1, -g], [(1 - af) * w2, 0, 1 - am]])
    R = np.array([[1, 1, 0.5 - b], [0, 1, 1 - g], [-af * w2, 0, -am]])
    return np.max(np.abs(np.linalg.eigvals(np.linalg.solve(L, R))))


def measured_decay(rho, omega_h, steps):
    """Per-step amplitude factor of the integrator's free response (h = 1)."""
    omega = omega_h
    r = integrate(
        oscillator(omega),
        np.array([1.0]),
        np.array([0.0]),
        float(steps),
        1.0,
        method=GeneralizedAlpha(rho),
    )
    amplitude = np.log(np.hypot(r.x[:, 0], r.v[:, 0] / omega))
    n = np.arange(amplitude.size)
    half = amplitude.size // 2
    slope = np.polyfit(n[half:], amplitude[half:], 1)[0]
    return np.exp(slope)


@pytest.mark.parametrize("rho", [0.0, 0.3, 0.6, 0.9, 1.0])
def test_spectral_radius_at_infinite_frequency_is_rho_inf(rho):
    assert spectral_radius(rho, 1e8) == pytest.approx(rho, abs=1e-5)


@pytest.mark.parametrize("rho", [0.3, 0.6, 0.9])
@pytest.mark.parametrize("omega_h", [0.2, 1.0, 3.0])
def test_numerical_damping_matches_the_amplification_matrix(rho, omega_h):
    loss = 1 - measured_decay(rho, omega_h, 400)
    expected = 1 - spectral_radius(rho, omega_h)
    assert loss == pytest.approx(expected, rel=0.05, abs=1e-7)


def test_no_numerical_damping_for_rho_one_and_more_with_larger_steps():
    r = integrate(
        oscillator(10.0), np.array([1.0]), np.array([0.0]), 20.0, 0.05, method=GeneralizedAlpha(1.0)
    )
    energy = r.x[:, 0] ** 2 + (r.v[:, 0] / 10.0) ** 2
    assert np.ptp(energy) < 1e-10
    radii = [spectral_radius(0.5, wh) for wh in (0.1, 0.5, 1.0, 3.0, 30.0, 1e8)]
    assert all(r1 > r2 for r1, r2 in pairwise(radii))
    assert radii[0] > 1 - 1e-4 and radii[-1] == pytest.approx(0.5, abs=1e-5)


def test_agrees_with_solve_ivp_on_the_planar_balancer():
    params = load("cd-drive").params.replace(omega=216.4)
    model = BalancerModel(params)

    def residual(q, v, a, t):
        f, _ = model.forces(q, v, params.omega, 0.0, viscous=True)
        return np.einsum("bij,bj->bi", model.mass_matrix(q), a) - f

    q0 = np.array([1e-4, -5e-5, 0.5, 2.5])
    v0 = np.array([0.0, 0.01, 20.0, -10.0])
    # Two unrelated methods must agree for the reference to count: a Runge-Kutta pair and
    # LSODA (linear multistep, Adams/BDF). Both meet 1e-10 here; Radau, once the second,
    # took ~40 s for its Newton iterations at rtol 1e-11 on this non-stiff problem.
    refs = [
        solve_ivp(
            lambda t, s: model.viscous_rhs(s[None], params.omega)[0],
            (0, 0.1),
            np.concatenate([q0, v0]),
            method=method,
            rtol=1e-11,
            atol=1e-14,
        ).y[:4, -1]
        for method in ("DOP853", "LSODA")
    ]
    np.testing.assert_allclose(refs[0], refs[1], rtol=1e-7, atol=1e-12)
    errors = []
    for h in (1e-4, 5e-5):
        r = integrate(residual, q0, v0, 0.1, h, method=GeneralizedAlpha(0.9))
        errors.append(np.max(np.abs(r.x[-1] - refs[0]) / (np.abs(refs[0]) + 1e-6)))
    assert errors[1] < 1e-2
    assert 3.2 < errors[0] / errors[1] < 4.8  # second order, towards scipy's answer


def test_agrees_with_solve_ivp_on_the_flexible_shaft():
    model = ShaftModel(load("flexible-shaft").params)
    rng = np.random.default_rng(0)
    q0 = rng.normal(size=model.ndof) * 1e-4
    q0[model.ball_slice()] = [2.5, -2.4, -2.4, 2.5]
    v0 = np.zeros(model.ndof)
    d = model.ndof
    ref = solve_ivp(
        lambda t, s: np.concatenate([s[d:], model.acceleration(s[None, :d], s[None, d:])[0]]),
        (0, 0.01),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-11,
        atol=1e-14,
    ).y[:d, -1]
    errors = []
    for h in (2e-5, 1e-5):
        r = integrate(
            lambda q, v, a, t: model.residual(q, v, a),
            q0,
            v0,
            0.01,
            h,
            method=GeneralizedAlpha(1.0),
        )
        errors.append(np.max(np.abs(r.x[-1] - ref)) / np.max(np.abs(ref)))
    assert errors[1] < 1e-4
    assert 3.2 < errors[0] / errors[1] < 4.8


def test_streaming_hands_out_chunks_and_can_be_cancelled():
    chunks = list(stream(oscillator(3.0), np.array([1.0]), np.array([0.0]), 1.0, 0.01, chunk=25))
    assert [c.t.size for c in chunks] == [26, 25, 25, 25]  # the first also holds t = 0
    t = np.concatenate([c.t for c in chunks])
    np.testing.assert_allclose(np.diff(t), 0.01)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0)
    seen = []
    for c in stream(
        oscillator(3.0),
        np.array([1.0]),
        np.array([0.0]),
        1.0,
        0.01,
        chunk=25,
        cancelled=lambda: len(seen) >= 2,
    ):
        seen.append(c)
    assert len(seen) == 2


def test_bad_parameters():
    with pytest.raises(ParameterError, match="rho_inf"):
        GeneralizedAlpha(1.5)
    with pytest.raises(ParameterError, match="step"):
        integrate(oscillator(1.0), np.array([1.0]), np.array([0.0]), 1.0, -0.1)
