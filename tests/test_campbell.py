"""The Campbell diagram against closed forms and the other analyses.

Checks: at a low speed the frequencies are the rest frequencies of the modal analysis (a
second formulation); on a spinning pinned-pinned Rayleigh beam the followed modes are its
forward and backward whirl and the critical speed its closed form; the two measures of
damping agree; about the balanced state the slowest decay is the stability diagram's;
the diagram does not depend on the units; bad input is one clear error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_family import scaled
from test_shaft_mass import _pinned, _rayleigh_beam

from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.branch import stability_sweep
from autobalancer.shaft.campbell_diagram import campbell
from autobalancer.shaft.modal import natural_frequencies


def _beam(**overrides):
    """The pinned-pinned steel shaft without balls' or stations' mass to speak of."""
    return _pinned(ball_mass=1e-9, shaft_elements=4, **overrides)


def test_at_a_low_speed_the_frequencies_are_those_at_rest():
    """Undamped (the modal analysis has no damping), balls locked: modal.py's own rest
    frequencies with the balls fixed."""
    params = load("flexible-shaft").params.replace(support_damping=0.0)
    speed = 1e-3
    diagram = campbell(params, np.array([speed]), modes=6)
    rest = natural_frequencies(params, balls=True)[:6]
    # the unbalance and the locked balls make the rotor slightly anisotropic: its modes at
    # rest are planar, whose circle in the fixed frame is ν_r ± Ω (module docstring)
    np.testing.assert_allclose(np.sort(diagram.frequency[0]), rest, rtol=1e-9, atol=2 * speed)
    assert diagram.forward[0].sum() == 3  # each pair: one forward, one backward


def test_the_spinning_rayleigh_beam_whirls_forward_and_backward_as_in_closed_form():
    """(ρA + ρIk²) ω² ∓ 2ρIk²Ω ω − EIk⁴ = 0 for the forward (−) and backward (+) whirl of
    mode n; the forward mode-1 whirl meets ω = Ω at Ω_c = √(EIk⁴ / (ρA − ρIk²))."""
    params = _beam()
    k, EI, rhoA, rhoI = _rayleigh_beam(params, 1)
    critical = math.sqrt(EI * k**4 / (rhoA - rhoI * k**2))
    speeds = np.linspace(0.2, 3.0, 15) * critical
    diagram = campbell(params, speeds, modes=4)
    for n, columns in ((1, (0, 1)), (2, (2, 3))):
        k, EI, rhoA, rhoI = _rayleigh_beam(params, n)
        a, b, c = rhoA + rhoI * k**2, 2 * rhoI * k**2 * speeds, EI * k**4
        forward = (b + np.sqrt(b * b + 4 * a * c)) / (2 * a)
        backward = (-b + np.sqrt(b * b + 4 * a * c)) / (2 * a)
        for column in columns:  # each followed mode keeps its direction and its branch
            ahead = diagram.forward[:, column]
            assert ahead.all() or not ahead.any()
            want = forward if ahead[0] else backward
            np.testing.assert_allclose(diagram.frequency[:, column], want, rtol=3e-4)
        assert {bool(diagram.forward[0, c]) for c in columns} == {True, False}
    np.testing.assert_allclose(diagram.critical_speeds[0], critical, rtol=1e-3)


def test_the_two_measures_of_damping_agree():
    """δ = 2πζ/√(1 − ζ²) for every mode at every speed, with damping in the supports."""
    params = load("flexible-shaft").params
    speeds = np.linspace(20.0, 320.0, 7)
    logdec = campbell(params, speeds, damping="logdec", modes=6)
    ratio = campbell(params, speeds, damping="ratio", modes=6)
    np.testing.assert_array_equal(logdec.frequency, ratio.frequency)
    z = ratio.damping
    np.testing.assert_allclose(logdec.damping, 2 * np.pi * z / np.sqrt(1 - z**2), rtol=1e-9)
    assert np.all(logdec.damping > 0)  # every mode decays: the supports damp them all


def test_about_the_balanced_state_the_slowest_decay_is_the_stability_diagrams():
    """With the balls free, the decay rate σ = −δ ω_f / 2π of every oscillating mode is at
    most the stability diagram's max Re λ (the least damped mode may be a balls' mode that
    does not oscillate), and equal at some speed; no mode where there is no balanced
    state."""
    params = load("flexible-shaft").params
    speeds = np.linspace(150.0, 330.0, 7)
    diagram = campbell(params, speeds, balls="free", modes=12)
    sweep = stability_sweep(params, speeds)
    sigma = -diagram.damping * diagram.frequency / (2 * np.pi)
    exists = np.isfinite(sweep.max_real_eigenvalue)
    assert exists.sum() >= 5
    slowest = np.nanmax(sigma[exists], axis=1)
    growth = sweep.max_real_eigenvalue[exists]
    assert np.all(slowest <= growth + 1e-6 * np.abs(growth))
    assert np.isclose(slowest, growth, rtol=1e-6).any()
    assert np.all(np.isnan(diagram.frequency[~exists]))


def test_the_diagram_does_not_depend_on_the_units():
    params = load("flexible-shaft").params.replace(shaft_density=7850.0, shaft_elements=2)
    speeds = np.linspace(20.0, 320.0, 6)
    base = campbell(params, speeds, modes=6)
    other = campbell(scaled(params, mass=1e3, length=0.1, time=10.0), speeds / 10.0, modes=6)
    np.testing.assert_allclose(other.frequency * 10.0, base.frequency, rtol=1e-8)
    np.testing.assert_allclose(other.damping, base.damping, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(other.forward, base.forward)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"balls": "held"}, "balls must be one of locked, free"),
        ({"damping": "q"}, "damping must be one of logdec, ratio"),
        ({"modes": 0}, "modes must be from 1 to 40"),
        ({"omegas": np.array([0.0, 10.0])}, "speeds must be 1 to 2000 finite values > 0"),
        ({"omegas": np.array([np.nan])}, "speeds must be"),
    ],
)
def test_bad_input_is_one_clear_error(kwargs, message):
    omegas = kwargs.pop("omegas", np.array([100.0]))
    with pytest.raises(ParameterError, match=message):
        campbell(load("flexible-shaft").params, omegas, **kwargs)


def test_speeds_whose_square_overflows_are_refused_with_the_reason():
    """The API takes any finite speed (the command line stops at 1e50 rad/s); where ω²
    times the masses overflows the linearisation says so instead of returning NaN."""
    params = load("flexible-shaft").params
    with pytest.raises(ParameterError, match="the linearised equations overflow"):
        campbell(params, [1e200])
