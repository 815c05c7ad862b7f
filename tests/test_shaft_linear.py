"""Flexible shaft: assembled stiffness and natural frequencies at rest (paper 000, Eq. 55)."""

import math

import numpy as np
import pytest
from rotor_family import scaled
from scipy.linalg import eigh

from autobalancer.errors import ParameterError
from autobalancer.parameters import MAGNITUDE
from autobalancer.presets import load
from autobalancer.shaft import modal
from autobalancer.shaft.beam import condensed_beam
from autobalancer.shaft.elements import assemble
from autobalancer.shaft.layout import bending_stiffness, layout
from autobalancer.shaft.modal import (
    natural_frequencies,
    rest_mass_matrix,
    rigid_flexible_basis,
    split_stiffness_matrix,
    stiffness_matrix,
)
from autobalancer.shaft.params import ShaftParams


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def _beam(z, EI, supports, keep_slopes):
    """The uniform massless shaft of bending stiffness EI (N m²) over nodes z on the
    supports (K1, K2) at its ends, every deflection kept."""
    free = assemble(z, 4 * EI / math.pi, 1.0, 0.0, 1.0).stiffness  # I = π/4 m⁴
    ends = [(0, supports[0]), (z.size - 1, supports[1])]
    return condensed_beam(z, free, ends, np.ones(z.size, dtype=bool), keep_slopes)


def test_static_deflection_of_a_beam_on_springs_under_a_point_load():
    """w(a) = P a² b² / (3 EI L) + P (b² / K1 + a² / K2) / L² (beam plus support springs)."""
    EI, L, a, K1, K2, P = 2.6e4, 2.0, 0.7, 3e4, 8e4, 100.0
    b = L - a
    beam = _beam(np.array([0.0, a, L]), EI, (K1, K2), np.zeros(3, dtype=bool))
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
    EI, L = bending_stiffness(shaft)[0], shaft.shaft_length
    K1, K2 = shaft.support_stiffness
    z = np.array([0.0, L / 4, L / 2, 3 * L / 4, L])
    beam = _beam(z, EI, (K1, K2), np.array([False, True, True, True, False]))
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
    EI, L = bending_stiffness(p)[0], p.shaft_length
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


# -- a numerically rigid shaft: seeded random rotors ---------------------------------------


def _random_rotor(rng: np.random.Generator, *, isotropic: bool) -> ShaftParams:
    """A rotor of gram- to tonne-scale stations, 0-3 balancers and 0-3 unbalances on a grid
    of 41 positions (so stations may share a node or sit on a support), with a shaft that
    is flexible at E = 1e11 Pa (48 EI / L³ = 0.1 to 100 times K1 + K2). ``isotropic``: all
    eccentricities zero and at least three balls per balancer, so that both bending planes
    are the same (also with the balls)."""
    mass = 10.0 ** rng.uniform(-3, 3)  # kg
    L = 10.0 ** rng.uniform(-1, 0.5)  # m
    nb, nq = int(rng.integers(0, 4)), int(rng.integers(0, 4))
    K = mass * 10.0 ** rng.uniform(3, 6, 2)  # N/m: bounce at 30 to 1000 rad/s
    EI = 10.0 ** rng.uniform(-1, 2) * K.sum() * L**3 / 48
    R = L * 10.0 ** rng.uniform(-1.5, -0.5, nb)

    def positions(n: int) -> list[float]:
        return (L * (rng.integers(0, 41, n) / 40)).tolist()

    def offsets(n: int, scale: float) -> list[float]:
        return [0.0] * n if isotropic else (scale * 10.0 ** rng.uniform(-3, 0, n)).tolist()

    return ShaftParams(
        youngs_modulus=1e11,
        shaft_radius=(4 * EI / (math.pi * 1e11)) ** 0.25,
        shaft_length=L,
        support_mass=(mass * 10.0 ** rng.uniform(-1, 0.5, 2)).tolist(),
        support_stiffness=K.tolist(),
        balancers=nb,
        balancer_z=positions(nb),
        balancer_mass=(mass * 10.0 ** rng.uniform(-0.5, 0.5, nb)).tolist(),
        balancer_radius=R.tolist(),
        balancer_eccentricity=offsets(nb, 0.01 * L),
        race_radius=(R * rng.uniform(0.3, 1.0, nb)).tolist(),
        balls_per_balancer=int(rng.integers(3, 5) if isotropic else rng.integers(1, 5)),
        ball_mass=(mass * 10.0 ** rng.uniform(-4, -2, nb)).tolist(),
        unbalances=nq,
        unbalance_z=positions(nq),
        unbalance_mass=(mass * 10.0 ** rng.uniform(-4, -1, nq)).tolist(),
        unbalance_eccentricity=offsets(nq, 0.1 * L),
        unbalance_angle=rng.uniform(0, 2 * np.pi, nq).tolist(),
    )


def _rigid_limit(p: ShaftParams, *, balls: bool = False) -> np.ndarray:
    """Frequencies (rad/s) of the same stations on a rigid shaft on the two springs,
    assembled from the parameters alone: coordinates (w1, w2) of each plane, the support
    deflections; a station at z moves by w1 (1 - z/L) + w2 z/L and tilts by (w2 - w1)/L;
    a mass at offset c in its station's plane adds m (c_x s_x + c_y s_y)²; K = diag(K1, K2)."""
    L = p.shaft_length
    tilt = np.array([-1.0, 1.0]) / L
    M = np.zeros((4, 4))

    def point(mass: float, z: float, cx: float = 0.0, cy: float = 0.0) -> None:
        a = np.array([1 - z / L, z / L])
        M[:2, :2] += mass * np.outer(a, a)
        M[2:, 2:] += mass * np.outer(a, a)
        g = np.concatenate([cx * tilt, cy * tilt])
        M[:, :] += mass * np.outer(g, g)

    point(p.support_mass[0], 0.0)
    point(p.support_mass[1], L)
    for j in range(p.balancers):
        mass, z = p.balancer_mass[j], p.balancer_z[j]
        point(mass, z, p.balancer_eccentricity[j])
        J = mass * p.balancer_radius[j] ** 2 / 4
        M[:2, :2] += J * np.outer(tilt, tilt)
        M[2:, 2:] += J * np.outer(tilt, tilt)
        if balls:
            n, rho = p.balls_per_balancer, p.race_radius[j]
            for angle in 2 * np.pi * np.arange(n) / n:
                point(p.ball_mass[j], z, rho * np.cos(angle), rho * np.sin(angle))
    for t in range(p.unbalances):
        ecc, gamma = p.unbalance_eccentricity[t], p.unbalance_angle[t]
        point(p.unbalance_mass[t], p.unbalance_z[t], ecc * np.cos(gamma), ecc * np.sin(gamma))
    K = np.diag([p.support_stiffness[0], p.support_stiffness[1]] * 2)
    return np.sqrt(eigh(K, M, eigvals_only=True))


def _relative_distance(rigid: np.ndarray, w: np.ndarray) -> np.ndarray:
    return (rigid - w[:4]) / rigid


def test_split_stiffness_is_exact_in_the_rigid_flexible_basis():
    """K = K_s + K_shaft, K_shaft annihilates the rigid shaft, and T^T K T is
    diag(K1, K2) ⊕ K_shaft,FF, for a rotor whose K still carries the supports."""
    for seed in range(10):
        p = _random_rotor(np.random.default_rng(seed), isotropic=False)
        lay = layout(p)
        beam = lay.beam
        T = rigid_flexible_basis(lay)
        element = 12 * bending_stiffness(p)[0] / np.diff(lay.z).min() ** 3  # the stiffest entry
        np.testing.assert_allclose(beam.shaft_stiffness @ T[:, :2], 0.0, atol=1e-12 * element)
        K = beam.stiffness
        split = split_stiffness_matrix(lay)
        np.testing.assert_allclose(T.T @ K @ T, split, rtol=0, atol=1e-10 * np.abs(K).max())
        first, last = beam.support_masters
        support = np.zeros_like(K)
        support[first, first], support[last, last] = p.support_stiffness
        np.testing.assert_allclose(K, support + beam.shaft_stiffness, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(split[:2, 2:], 0.0)


@pytest.mark.parametrize("balls", [False, True])
def test_isotropic_rotors_have_equal_pairs_from_flexible_to_rigid_shafts(balls):
    """All eccentricities zero (and ≥ 3 balls): both planes are identical, so the
    frequencies are exact pairs, for E from flexible (1e11) to 1e18: to 1e-12 (measured:
    1.3e-15; the plain eigenproblem split them by up to 4e-2 at 1e18)."""
    for seed in range(30):
        p = _random_rotor(np.random.default_rng(100 + seed), isotropic=True)
        for E in (1e11, 1e12, 1e14, 1e16, 1e18):
            w = natural_frequencies(p.replace(youngs_modulus=E), balls=balls)
            assert np.all(np.diff(w) >= 0)
            np.testing.assert_allclose(w[0::2], w[1::2], rtol=1e-12, err_msg=f"{seed=} {E=}")


def test_lowest_frequencies_approach_the_rigid_shaft_limit_as_one_over_E():
    """The four lowest frequencies tend to those of the rigid shaft on the springs from
    below, with a distance d = c/E: d(E)/d(10 E) = 10 to 2e-3 once the second-order term,
    of relative size (ω₄/ω₅)², is below 1e-4, as long as d(10 E) > 1e-11 is above rounding;
    d < 1e-13 at E = 1e24, and still at the largest E a parameter may have (1e50: nothing
    breaks down; 1e300, beyond it, is refused)."""
    for seed in range(24):
        p = _random_rotor(np.random.default_rng(200 + seed), isotropic=seed % 2 == 0)
        balls = seed % 3 == 0
        rigid = _rigid_limit(p, balls=balls)
        Es = 10.0 ** np.arange(7, 25)
        w = [natural_frequencies(p.replace(youngs_modulus=E), balls=balls) for E in Es]
        d = np.array([_relative_distance(rigid, wk) for wk in w])
        assert np.all(d > -1e-14), f"{seed=}: above the rigid limit"
        assert np.all(np.abs(d[-1]) < 1e-13), f"{seed=}"
        checked = 0
        for k in range(len(Es) - 1):
            separated = w[k].size == 4 or (w[k][3] / w[k][4]) ** 2 < 1e-4
            ok = separated & (d[k + 1] > 1e-11)
            np.testing.assert_allclose(d[k][ok] / d[k + 1][ok], 10.0, rtol=2e-3, err_msg=f"{seed=}")
            checked += ok.sum()
        assert checked >= 4 or p.balancers + p.unbalances == 0, f"{seed=}"
        w = natural_frequencies(p.replace(youngs_modulus=MAGNITUDE), balls=balls)
        assert np.all(np.abs(_relative_distance(rigid, w)) < 1e-13)
    with pytest.raises(ParameterError, match="youngs_modulus"):
        p.replace(youngs_modulus=1e300)


def test_stiff_shaft_example_is_its_rigid_limit_plus_order_one_over_E(shaft):
    """The stiff-shaft case of docs/shaft-model.md Sec. 2 (soft supports, light balls and
    unbalances): with eccentric unbalances the bounce pair stays a pair to 1e-12 and the
    distance to the rigid limit is 2.6453e8 / E."""
    p = shaft.with_assignments(
        "omega=350 shaft_length=0.4 support_mass=0.8 support_stiffness=8e4 "
        "support_damping=15 balancer_z=0.1,0.3 balancer_mass=3 balancer_radius=0.05 "
        "balancer_eccentricity=0 race_radius=0.04 ball_mass=0.0015 ball_damping=4e-6 "
        "unbalances=2 unbalance_z=0.2,0.35 unbalance_mass=0.0004,0.0007 "
        "unbalance_eccentricity=0.04,0.04 unbalance_angle=0,2.0".split()
    )
    rigid = _rigid_limit(p)
    for E in (1e12, 1e14, 1e16, 1e18):
        w = natural_frequencies(p.replace(youngs_modulus=E))
        assert w[0] == pytest.approx(w[1], rel=1e-11)
        assert _relative_distance(rigid, w)[:2] * E == pytest.approx([2.6453e8] * 2, rel=1e-3)
    w = natural_frequencies(p.replace(youngs_modulus=1e16))
    assert w[0] == pytest.approx(145.0847464, abs=1e-7)


def test_frequencies_are_invariant_under_a_change_of_units():
    """Masses × 10^k, lengths × 10^m, times × 10^t (every parameter by its unit): the same
    rotor in other units, so ω · 10^t is unchanged (to 1e-10; measured 4e-12, from the
    rounding of the rescaled parameters)."""
    rng = np.random.default_rng(300)
    for seed in range(20):
        p = _random_rotor(np.random.default_rng(300 + seed), isotropic=seed % 2 == 0)
        for E in (1e11, 1e16):
            q = p.replace(youngs_modulus=E)
            k, m, t = rng.integers(-3, 4), rng.integers(-2, 3), rng.integers(-2, 3)
            other = scaled(q, mass=10.0**k, length=10.0**m, time=10.0**t)
            for balls in (False, True):
                np.testing.assert_allclose(
                    natural_frequencies(other, balls=balls) * 10.0**t,
                    natural_frequencies(q, balls=balls),
                    rtol=1e-10,
                    err_msg=f"{seed=} {E=} {k=} {m=} {t=}",
                )


def test_two_formulation_fallback_agrees(monkeypatch):
    """Should the Jacobi SVD not converge, direct and reciprocal eigenvalues are combined;
    they agree with it to 1e-8, also for a numerically rigid shaft (E = 1e18)."""
    cases = []
    for seed in range(10):
        p = _random_rotor(np.random.default_rng(400 + seed), isotropic=seed % 2 == 0)
        for E in (1e11, 1e16):
            q = p.replace(youngs_modulus=E)
            cases.append((q, natural_frequencies(q)))
    monkeypatch.setattr(modal, "_jacobi_singular_values", lambda G: None)
    for q, jacobi in cases:
        np.testing.assert_allclose(natural_frequencies(q), jacobi, rtol=1e-8)
    q = cases[0][0].replace(youngs_modulus=1e18)
    fallback = natural_frequencies(q)
    monkeypatch.undo()
    np.testing.assert_allclose(fallback, natural_frequencies(q), rtol=1e-8)


def test_paper_preset_frequencies_are_unchanged(shaft):
    """Against the plain generalised eigenproblem of K and M (what the solver was before the
    rigid/flexible split): the same to 1e-12 for the preset's flexible shaft."""
    lay = layout(shaft)
    for balls in (False, True):
        M = rest_mass_matrix(shaft, lay, balls=balls)
        plain = np.sqrt(eigh(stiffness_matrix(lay), M, eigvals_only=True))
        np.testing.assert_allclose(natural_frequencies(shaft, balls=balls), plain, rtol=1e-12)
