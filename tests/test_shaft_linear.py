"""Flexible shaft: assembled stiffness and natural frequencies at rest (paper 000, Eq. 55)."""

import numpy as np
import pytest

from autobalancer.presets import load
from autobalancer.shaft.beam import condensed_beam
from autobalancer.shaft.frequencies import natural_frequencies
from autobalancer.shaft.layout import bending_stiffness, layout


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def test_static_deflection_of_a_beam_on_springs_under_a_point_load():
    """w(a) = P a² b² / (3 EI L) + P (b² / K1 + a² / K2) / L² (beam plus support springs)."""
    EI, L, a, K1, K2, P = 2.6e4, 2.0, 0.7, 3e4, 8e4, 100.0
    b = L - a
    beam = condensed_beam(np.array([0.0, a, L]), EI, (K1, K2), np.zeros(3, dtype=bool))
    F = np.zeros(3)
    F[1] = P
    w = np.linalg.solve(beam.stiffness, F)
    expected = P * a**2 * b**2 / (3 * EI * L) + P * (b**2 / K1 + a**2 / K2) / L**2
    assert w[1] == pytest.approx(expected, rel=1e-12)
    # the condensed slopes are the slopes of the exact deflection curve
    slope_left = (beam.slope_map @ w)[0]
    support_tilt = (w[2] - w[0]) / L
    exact = P * b * (L**2 - b**2) / (6 * EI * L) + support_tilt
    assert slope_left == pytest.approx(exact, rel=1e-12)


def test_assembly_is_eq55_with_its_support_misprint_corrected(shaft):
    """Eq. 55 for z = 0, L/4, L/2, 3L/4, L with slopes kept at b1, im1, b2, and K1, K2 not
    multiplied by 8."""
    EI, L = bending_stiffness(shaft), shaft.shaft_length
    K1, K2 = shaft.support_stiffness
    z = np.array([0.0, L / 4, L / 2, 3 * L / 4, L])
    beam = condensed_beam(z, EI, (K1, K2), np.array([False, True, True, True, False]))
    eq55 = np.array(
        [
            [24, -24, 6 * L, 0, 0, 0, 0, 0],
            [-24, 120, 6 * L, -96, 12 * L, 0, 0, 0],
            [6 * L, 6 * L, 7 * L**2 / 2, -12 * L, L**2, 0, 0, 0],
            [0, -96, -12 * L, 192, 0, -96, 12 * L, 0],
            [0, 12 * L, L**2, 0, 4 * L**2, -12 * L, L**2, 0],
            [0, 0, 0, -96, -12 * L, 120, -6 * L, -24],
            [0, 0, 0, 12 * L, L**2, -6 * L, 7 * L**2 / 2, -6 * L],
            [0, 0, 0, 0, 0, -24, -6 * L, 24],
        ]
    ) * (8 * EI / L**3)
    eq55[0, 0] += K1
    eq55[7, 7] += K2
    assert [kind for kind, _ in beam.masters] == [
        "w",
        "w",
        "theta",
        "w",
        "theta",
        "w",
        "theta",
        "w",
    ]
    np.testing.assert_allclose(beam.stiffness, eq55, rtol=1e-12, atol=1e-9 * np.abs(eq55).max())


def test_single_disk_on_rigid_supports_is_the_jeffcott_rotor(shaft):
    p = shaft.replace(
        balancers=1, balancer_z=1.0, unbalances=0, support_stiffness=1e13, balancer_eccentricity=0.0
    )
    w1 = natural_frequencies(p)[0]
    EI, L = bending_stiffness(p), p.shaft_length
    assert w1 == pytest.approx(np.sqrt(48 * EI / (p.balancer_mass[0] * L**3)), rel=1e-6)


def test_rigid_shaft_gives_bounce_and_rocking_on_the_supports(shaft):
    p = shaft.replace(youngs_modulus=1e18, unbalance_eccentricity=0.0, balancer_eccentricity=0.0)
    K = p.support_stiffness[0]
    mass = sum(p.support_mass) + sum(p.balancer_mass) + sum(p.unbalance_mass)
    c = p.shaft_length / 2
    inertia = (
        sum(m * (z - c) ** 2 for m, z in zip(p.balancer_mass, p.balancer_z, strict=True))
        + sum(m * (z - c) ** 2 for m, z in zip(p.unbalance_mass, p.unbalance_z, strict=True))
        + sum(p.support_mass) * c**2
        + sum(0.25 * m * R**2 for m, R in zip(p.balancer_mass, p.balancer_radius, strict=True))
    )
    w = natural_frequencies(p)
    np.testing.assert_allclose(w[:2], np.sqrt(2 * K / mass), rtol=1e-6)
    np.testing.assert_allclose(w[2:4], np.sqrt(2 * K * c**2 / inertia), rtol=1e-6)


def test_coincident_stations_share_a_node(shaft):
    """Two balancers at one z act as one disk of twice the mass (same radius)."""
    two = shaft.replace(balancer_z=(1.0, 1.0))
    one = shaft.replace(balancers=1, balancer_z=1.0, balancer_mass=24.0)
    assert layout(two).nodes == 3  # supports and the shared station
    np.testing.assert_allclose(natural_frequencies(two), natural_frequencies(one), rtol=1e-10)


def test_preset_frequencies_come_in_plane_pairs(shaft):
    w = natural_frequencies(shaft)
    assert np.all(np.diff(w) >= 0) and w.size == 2 * layout(shaft).plane_size
    assert w[0] == pytest.approx(w[1], rel=1e-9)  # isotropic bounce pair
    assert 45 < w[0] < 60  # paper: ω1 = 300 / 5 = 60 rad/s; see docs/shaft-results.md
    assert natural_frequencies(shaft, balls=True)[0] < w[0]
