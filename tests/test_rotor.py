"""A rotor of one's own: stepped and hollow shaft sections, supports anywhere, disks.

Each layout is checked against a closed form it did not produce (beam tables, the unit-load
method, the rigid body on springs, the Timoshenko beam) or against a second description of
the same rotor.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from test_beam_elements import LENGTH, RHO, THICK, _timoshenko_simply_supported

from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.campbell_diagram import campbell
from autobalancer.shaft.elements import shear_coefficient
from autobalancer.shaft.layout import bending_stiffness, layout
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.params import ShaftParams

RIGID = 1e13  # N/m: supports that do not move (their compliance changes the results < 1e-7)
TINY = 1e-3  # kg: the mass a massless shaft needs at its supports, far from the modes


def _bare(**overrides) -> ShaftParams:
    """The paper-000 shaft on rigid supports without balancers and unbalances."""
    base = dict(
        balancers=0, unbalances=0, support_stiffness=RIGID, support_mass=TINY, support_damping=0
    )
    return ShaftParams().replace(**(base | overrides))


def _point_mass_frequency(params: ShaftParams) -> float:
    """The lowest natural frequency, rad/s, of a rotor whose only inertia is one disk."""
    return natural_frequencies(params)[0]


def test_an_overhung_mass_is_the_cantilever_beyond_a_simply_supported_span():
    """Tip stiffness 3EI / (a² (s + a)) of a beam on supports s apart with the overhang a."""
    span, a, m = 1.5, 0.5, 20.0
    p = _bare(shaft_length=span + a, support_z=(0.0, span), disks=1, disk_z=span + a, disk_mass=m)
    (EI,) = bending_stiffness(p)
    expected = math.sqrt(3 * EI / (a**2 * (span + a)) / m)
    assert _point_mass_frequency(p) == pytest.approx(expected, rel=1e-6)


def test_a_mass_on_a_two_span_continuous_beam():
    """Three supports s apart, P at the middle of the first span: 23 P s³ / (1536 EI)."""
    span, m = 1.0, 15.0
    p = _bare(
        shaft_length=2 * span,
        supports=3,
        support_z=(0.0, span, 2 * span),
        disks=1,
        disk_z=span / 2,
        disk_mass=m,
    )
    (EI,) = bending_stiffness(p)
    assert _point_mass_frequency(p) == pytest.approx(
        math.sqrt(1536 * EI / (23 * span**3) / m), rel=1e-6
    )


def test_a_stepped_hollow_shaft_by_the_unit_load_method():
    """Flexibility at the mass δ = ∫ M(z)² / EI(z) dz of the simply supported beam under a
    unit load at the mass, integrated section by section, plus the supports' springs."""
    L, a, m = 2.0, 0.7, 12.0
    sections = dict(
        sections=3,
        section_z=(0.0, 0.5, 1.4),
        shaft_radius=(0.02, 0.03, 0.025),
        shaft_inner_radius=(0.0, 0.015, 0.01),
        youngs_modulus=(207e9, 110e9, 207e9),
    )
    p = _bare(shaft_length=L, disks=1, disk_z=a, disk_mass=m, **sections)
    EI = bending_stiffness(p)
    ends = p.section_ends()

    def moment(z):  # of a unit load at a on the span 0..L
        return (L - a) * z / L if z <= a else a * (L - z) / L

    delta = sum(
        quad(lambda z, k=k: moment(z) ** 2 / EI[k], start, end, points=[a])[0]
        for k, (start, end) in enumerate(zip(p.section_z, ends, strict=True))
    )
    delta += ((L - a) ** 2 + a**2) / (L**2 * RIGID)
    assert _point_mass_frequency(p) == pytest.approx(1 / math.sqrt(delta * m), rel=1e-9)
    assert EI[1] == pytest.approx(110e9 * math.pi * (0.03**4 - 0.015**4) / 4)


def test_a_rigid_shaft_on_three_springs_bounces_and_rocks():
    """Symmetric supports at 0, L/2, L: bounce √(3K/M) and rocking √(2K (L/2)² / J)."""
    L, K, m_s = 2.0, 4e4, 1.5
    p = ShaftParams(
        youngs_modulus=1e18,
        shaft_length=L,
        supports=3,
        support_z=(0.0, L / 2, L),
        support_stiffness=K,
        support_mass=m_s,
        balancers=2,
        balancer_z=(0.4, 1.6),
        balancer_eccentricity=0.0,
        unbalances=0,
    )
    mass = 3 * m_s + sum(p.balancer_mass)
    inertia = 2 * m_s * (L / 2) ** 2 + sum(
        mb * (z - L / 2) ** 2 + 0.25 * mb * R**2
        for mb, z, R in zip(p.balancer_mass, p.balancer_z, p.balancer_radius, strict=True)
    )
    w = natural_frequencies(p)
    np.testing.assert_allclose(w[:2], math.sqrt(3 * K / mass), rtol=1e-7)
    np.testing.assert_allclose(w[2:4], math.sqrt(2 * K * (L / 2) ** 2 / inertia), rtol=1e-7)


def test_a_disk_is_a_balancer_disk_with_its_balls_locked():
    """A balancer (disk M, R; four balls m evenly spread on the race r) and the one rigid
    disk it then is (mass M + 4m, I_p = MR²/2 + 4mr², I_d = MR²/4 + 2mr²): the same
    frequencies at rest and the same Campbell diagram (gyroscopic stiffening)."""
    preset = load("flexible-shaft").params
    M, R, m, r = 12.0, 0.12, 0.5, 0.1
    as_balancer = preset.replace(
        balancers=1,
        balancer_z=1.7,
        balancer_mass=M,
        balancer_radius=R,
        balancer_eccentricity=0,
        balls_per_balancer=4,
        ball_mass=m,
        race_radius=r,
    )
    as_disk = preset.replace(
        balancers=0,
        disks=1,
        disk_z=1.7,
        disk_mass=M + 4 * m,
        disk_polar_inertia=M * R**2 / 2 + 4 * m * r**2,
        disk_diametral_inertia=M * R**2 / 4 + 2 * m * r**2,
    )
    np.testing.assert_allclose(
        natural_frequencies(as_disk), natural_frequencies(as_balancer, balls=True), rtol=1e-10
    )
    speeds = np.linspace(50.0, 300.0, 6)
    disk = campbell(as_disk, speeds, modes=6)
    balancer = campbell(as_balancer, speeds, modes=6)
    np.testing.assert_allclose(disk.frequency, balancer.frequency, rtol=1e-8)
    forward = disk.frequency[:, disk.forward[0]]
    assert np.all(np.diff(forward[:, -1]) > 0)  # the highest forward mode stiffens with speed


@pytest.mark.parametrize("shear", [0, 1])
def test_a_massive_pinned_shaft_through_the_rotor_description(shear):
    """The thick steel shaft of test_beam_elements as a rotor (rigid, massless supports at
    its ends): the lowest pair of frequencies of 24 elements against the exact Rayleigh
    (no shear) or Timoshenko beam, to 1e-4."""
    p = _bare(
        shaft_length=LENGTH,
        youngs_modulus=211e9,
        shear_modulus=211e9 / 2.6,
        shaft_radius=THICK,
        shaft_density=RHO,
        shaft_elements=24,
        support_mass=0.0,
        support_stiffness=1e16,
        shear_deformation=shear,
    )
    if shear:
        exact = _timoshenko_simply_supported(1, THICK, shear_coefficient(211e9, 211e9 / 2.6, THICK))
    else:  # the Rayleigh beam: ω² = EI k⁴ / (ρA + ρI k²), k = π/L
        area, inertia, k = math.pi * THICK**2, math.pi * THICK**4 / 4, math.pi / LENGTH
        exact = math.sqrt(211e9 * inertia * k**4 / (RHO * area + RHO * inertia * k**2))
    w = natural_frequencies(p)
    np.testing.assert_allclose(w[:2], exact, rtol=1e-4)


def test_supports_at_the_ends_follow_the_length():
    p = ShaftParams()
    assert p.support_z == (0.0, 2.0)
    assert p.replace(shaft_length=3.0).support_z == (0.0, 3.0)
    assert p.with_assignments(["shaft_length=2.5"]).support_z == (0.0, 2.5)
    moved = p.replace(support_z=(0.2, 1.8))
    assert moved.replace(shaft_length=2.5).support_z == (0.2, 1.8)  # placed ones stay
    assert layout(moved).support_node == (1, 5)  # nodes 0 and L are the shaft's ends


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"supports": 3}, "needs the position of every support"),
        ({"supports": 3, "support_z": (0.0, 0.0, 2.0)}, None),
        ({"support_z": (1.0, 1.0)}, "at least two distinct positions"),
        ({"support_z": (0.0, 2.5)}, "'support_z' must lie on the shaft"),
        ({"support_mass": (1.0, 0.0)}, "must be > 0 at every support of a massless shaft"),
        ({"sections": 2, "section_z": (0.0, 2.5)}, "'section_z' must start at 0"),
        ({"sections": 2, "section_z": (0.1, 1.0)}, "'section_z' must start at 0"),
        ({"shaft_inner_radius": 0.02}, "must be smaller than shaft_radius"),
        ({"disks": 1, "disk_z": 3.0}, "'disk_z' must lie on the shaft"),
        ({"shear_deformation": 2}, "'shear_deformation' must be an integer"),
    ],
)
def test_a_rotor_that_cannot_be_built_says_why(changes, message):
    if message is None:  # two supports at one place and a third elsewhere: a valid rotor
        ShaftParams(**changes)
        return
    with pytest.raises(ParameterError, match=message):
        ShaftParams(**changes)


@pytest.mark.parametrize(
    "changes",
    [
        {},  # paper 000's rotor: a small whirl, the chord method settles at once
        {"unbalance_mass": 25.0, "unbalance_eccentricity": 0.4},  # metres of whirl near ω₁
        {"support_damping": 0.0},  # undamped: K₀ is singular at the critical speeds
    ],
)
def test_the_unbalance_response_is_the_equilibrium_without_balls(changes):
    """A second route: at each speed the response is the equilibrium find_equilibria finds
    for the rotor without balls (Newton's method with its searches), to 1e-8."""
    from autobalancer.shaft.equilibria import find_equilibria
    from autobalancer.shaft.forced_response import unbalance_response

    p = load("flexible-shaft").params.replace(**changes)
    speeds = np.array([20.0, 45.0, 52.5, 60.0, 150.0, 300.0])
    response = unbalance_response(p, speeds)
    for k, w in enumerate(speeds):
        found = find_equilibria(p.replace(omega=float(w)), balls=False).equilibria
        want = [found[0].amplitudes[name] for name in response.stations]
        np.testing.assert_allclose(response.amplitude[k], want, rtol=1e-8, atol=1e-15)
