"""Shapes along the shaft: the Hermite interpolation, mode shapes and deflected shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.campbell_diagram import campbell
from autobalancer.shaft.equilibria import find_equilibria
from autobalancer.shaft.layout import bending_stiffness, layout
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.shapes import along, deflected_shape, mode_shapes
from tests.rotor_family import random_rotor

PRESET = load("flexible-shaft").params


@pytest.mark.parametrize("density", [0.0, 7800.0])
def test_the_interpolation_passes_through_the_nodes_with_their_slopes(density):
    lay = layout(PRESET.replace(shaft_density=density, balancer_z=(0.3, 1.6)))
    np.testing.assert_allclose(along(lay, lay.z), lay.beam.deflection_map, atol=1e-15)
    # one-sided differences at every node give the node's slope, from both sides (C¹)
    h = 1e-9
    inner = lay.z[1:-1]
    for side in (-1, 1):
        at = inner + side * h
        slope = side * (along(lay, at) - along(lay, inner)) / h
        np.testing.assert_allclose(slope, lay.beam.slope_map[1:-1], rtol=0, atol=2e-6)
    with pytest.raises(ParameterError, match="on the shaft"):
        along(lay, np.array([-0.1]))


def test_a_point_force_bends_the_massless_shaft_as_the_closed_form_beam():
    """On (nearly) rigid supports a force F at z = a bends the shaft between the stations
    as the simply supported beam does, w(z) = F b z (L² - b² - z²) / (6 EI L) for z ≤ a,
    b = L - a (and mirrored beyond a): the condensed slopes and the cubic are exact."""
    params = PRESET.replace(support_stiffness=1e14, unbalance_z=0.7)
    lay = layout(params)
    (EI,), L, a = bending_stiffness(params), params.shaft_length, 0.7
    F = 1.0
    node = lay.unbalance_node[0]
    force = F * lay.beam.deflection_map[node]
    q = np.linalg.solve(lay.beam.stiffness, force)
    z = np.linspace(0.0, L, 401)
    b = L - a
    left = F * b * z * (L**2 - b**2 - z**2) / (6 * EI * L)
    right = F * a * (L - z) * (L**2 - a**2 - (L - z) ** 2) / (6 * EI * L)
    exact = np.where(z <= a, left, right)
    np.testing.assert_allclose(along(lay, z) @ q, exact, rtol=0, atol=1e-8 * exact.max())


def test_mode_shapes_of_a_uniform_shaft_on_rigid_supports_are_sines():
    """A massive uniform shaft pinned on rigid supports (disks, balls and unbalance all
    but massless) at a low speed: its modes come in backward/forward pairs at the
    Euler-Bernoulli frequencies with rotary inertia (Rayleigh),
    ω_k² = (kπ/L)⁴ EI/(ρA) / (1 + (kπ/L)² r²/4), shaped sin(kπz/L)."""
    tiny = 1e-9
    params = PRESET.replace(
        omega=1.0,
        shaft_density=7800.0,
        shaft_elements=8,
        support_stiffness=1e14,
        support_mass=tiny,
        support_damping=0.0,
        balancer_mass=tiny,
        balancer_radius=1e-3,
        race_radius=1e-3,
        ball_mass=tiny,
        unbalance_mass=tiny,
    )
    found = mode_shapes(params, modes=6)
    L, (r,) = params.shaft_length, params.shaft_radius
    (EI,), rhoA = bending_stiffness(params), params.shaft_density[0] * math.pi * r**2
    for k in (1, 2, 3):
        beta = k * math.pi / L
        exact = math.sqrt(beta**4 * EI / rhoA / (1 + beta**2 * r**2 / 4))
        pair = found.frequency[2 * k - 2 : 2 * k]
        np.testing.assert_allclose(pair, exact, rtol=2e-4)
        assert sorted(found.forward[2 * k - 2 : 2 * k]) == [False, True]
        sine = np.sin(beta * found.z)
        for shape in found.shape[2 * k - 2 : 2 * k]:
            mac = (shape @ sine) ** 2 / ((shape @ shape) * (sine @ sine))
            assert mac > 1 - 1e-6
            assert np.max(shape) == pytest.approx(1.0)


def test_mode_shapes_are_the_campbell_diagrams_modes_at_the_speed():
    for balls in ("locked", "free"):
        found = mode_shapes(PRESET, balls=balls, modes=4)
        diagram = campbell(PRESET, [PRESET.omega], balls=balls, modes=4)
        np.testing.assert_allclose(found.frequency, np.sort(diagram.frequency[0]), rtol=1e-12)
        assert found.shape.shape == (4, found.z.size) and np.isfinite(found.shape).all()
    assert found.columns().keys() == {"z", "mode1", "mode2", "mode3", "mode4"}
    light = PRESET.replace(ball_mass=1e-3)  # the balls cannot cancel the unbalance
    with pytest.raises(ParameterError, match="no balanced state at ω = 300"):
        mode_shapes(light, balls="free")
    with pytest.raises(ParameterError, match="modes must be"):
        mode_shapes(PRESET, modes=0)


@pytest.mark.parametrize("seed", range(6))
def test_the_deflected_shape_meets_every_station_at_its_whirl(seed):
    """Across scales (the random rotor family), the shape with and without balls passes
    through the whirl radii of the equilibria at every station: with balls the first
    stable equilibrium found (else the first)."""
    params = random_rotor(np.random.default_rng(seed), massive=seed % 2 == 1)
    shape = deflected_shape(params, points=51)
    found = find_equilibria(params).equilibria
    with_balls = next((e for e in found if e.stable), found[0])
    without = find_equilibria(params, balls=False).equilibria[0]
    stability = "stable" if with_balls.stable else "unstable"
    assert shape.state == f"{with_balls.kind}, {stability}"
    for radius, equilibrium in ((shape.whirl, with_balls), (shape.whirl_without, without)):
        for name, z in shape.stations.items():
            index = np.flatnonzero(np.isclose(shape.z, z, rtol=0, atol=1e-12 * shape.z[-1]))
            assert index.size == 1, name
            expected = equilibrium.amplitudes[name]
            assert radius[index[0]] == pytest.approx(expected, rel=1e-9, abs=1e-12 * radius.max())
    model = ShaftModel(params)
    assert shape.z.size >= 51 and shape.z[-1] == pytest.approx(model.layout.z[-1])
