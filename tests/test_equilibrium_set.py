"""Equilibrium sets (paper 001, Eq. 7) and the findings of Sec. 5 from our own model."""

import numpy as np
import pytest

from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    covering_friction,
    damped_eigenfrequency,
    equilibrium_set_map,
    in_equilibrium_set,
    set_fraction_sweep,
    whirl,
)
from autobalancer.friction.model import BalancerModel
from autobalancer.friction.viscous import viscous_equilibria


def test_paper_scalars(cd_drive):
    assert damped_eigenfrequency(cd_drive) == pytest.approx(181.5, abs=0.1)  # Sec. 4
    assert amplitude_without_balancer(cd_drive) == pytest.approx(2.15e-5, rel=5e-3)  # Sec. 5


def test_no_balancer_amplitude_is_the_jeffcott_rotor(cd_drive):
    """Without balls the table is a Jeffcott rotor: a = r² (m_I e / M) / sqrt((1-r²)² + (2ζr)²)."""
    p = cd_drive
    M = p.table_mass + p.unbalance_mass
    wn = np.sqrt(p.support_stiffness / M)
    zeta = p.support_damping / (2 * np.sqrt(p.support_stiffness * M))
    for w in (50.0, 181.0, 216.4, 900.0):
        r = w / wn
        a = (
            r**2
            * p.unbalance_mass
            * p.unbalance_eccentricity
            / M
            / np.hypot(1 - r**2, 2 * zeta * r)
        )
        assert amplitude_without_balancer(p, w) == pytest.approx(a, rel=1e-12)


def test_vectorised_map_equals_pointwise_definition(cd_drive):
    result = equilibrium_set_map(cd_drive, 96)
    b1, b2 = np.meshgrid(result.beta1, result.beta2, indexing="ij")
    beta = np.stack([b1, b2], -1)
    np.testing.assert_array_equal(result.in_set, in_equilibrium_set(cd_drive, beta))
    np.testing.assert_allclose(result.amplitude, np.abs(whirl(cd_drive, beta)), rtol=1e-12)


def test_set_agrees_with_the_equations_of_motion(cd_drive):
    """A point is in the set iff the friction force the EOM need at rest is below μ N."""
    model = BalancerModel(cd_drive)
    rng = np.random.default_rng(1)
    beta = rng.uniform(0, 2 * np.pi, (4000, 2))
    z = whirl(cd_drive, beta)
    q = np.column_stack([z.real, z.imag, beta])
    v = np.zeros_like(q)
    f, _ = model.forces(q, v, cd_drive.omega, 0.0)
    needed = np.abs(f[:, 2:] / cd_drive.race_radius)
    N = model.normal_forces(q, v, np.zeros_like(q), cd_drive.omega, 0.0)
    by_eom = np.all(needed <= np.asarray(cd_drive.mu) * N, axis=1)
    np.testing.assert_array_equal(by_eom, in_equilibrium_set(cd_drive, beta))
    assert 0.3 < by_eom.mean() < 0.95  # a real mix of both answers


def test_identical_balls_make_the_map_symmetric(cd_drive):
    result = equilibrium_set_map(cd_drive, 128)
    np.testing.assert_array_equal(result.in_set, result.in_set.T)
    np.testing.assert_allclose(result.amplitude, result.amplitude.T, rtol=1e-12)


def test_fig11_whole_plane_at_mu_3_5e_3(cd_drive):
    assert equilibrium_set_map(cd_drive.replace(mu=3.5e-3), 512).fraction_in_set == 1.0
    assert 3.0e-3 < covering_friction(cd_drive) < 3.5e-3
    partial = equilibrium_set_map(cd_drive, 512)  # Fig. 9: mu = 2.75e-3 leaves white regions
    assert 0.5 < partial.fraction_in_set < 1.0
    assert partial.fraction_worse_than_without > 0.2  # Figs. 9-10: much of it is worse


def test_fig16_identified_friction_covers_the_plane(cd_drive):
    """Sec. 6.2: with μ anywhere in the 95 % interval [0.024, 0.035] the set is everything."""
    for mu in (0.024, 0.03, 0.035):
        assert equilibrium_set_map(cd_drive.replace(mu=mu), 256).fraction_in_set == 1.0


def test_fig11_set_grows_with_friction_and_shrinks_to_viscous_equilibria(cd_drive):
    sweep = set_fraction_sweep(cd_drive, mu=np.array([1e-4, 5e-4, 1e-3, 2e-3, 2.75e-3, 3.5e-3]))
    assert np.all(np.diff(sweep.fraction_in_set) > 0)
    small = cd_drive.replace(mu=1e-4)
    assert sweep.fraction_in_set[0] < 0.05
    beta = np.array([e.beta for e in viscous_equilibria(small)])
    assert in_equilibrium_set(small, beta).all()  # the isolated points lie in the set


def test_fig12_set_shrinks_near_resonance(cd_drive):
    omegas = np.array([150.0, 170.0, 179.0, 185.0, 200.0, 216.4])
    frac = set_fraction_sweep(cd_drive, omega=omegas).fraction_in_set
    near = frac[[2, 3]]
    assert near.max() < 0.1
    assert near.max() < frac[[0, 1, 4, 5]].min()
    assert frac[0] > 0.9  # far below resonance the set is large
    assert equilibrium_set_map(cd_drive.replace(omega=750.0), 256).fraction_in_set == 1.0


def test_balancing_points_have_zero_amplitude(cd_drive):
    balanced = [e for e in viscous_equilibria(cd_drive) if e.kind == "balanced"]
    assert len(balanced) == 2
    for e in balanced:
        assert abs(whirl(cd_drive, np.array(e.beta))) < 1e-18
        assert in_equilibrium_set(cd_drive, np.array(e.beta))


def test_map_rejects_bad_grid_and_ball_count(cd_drive):
    from autobalancer.errors import ParameterError

    with pytest.raises(ParameterError, match="exactly 2 balls"):
        equilibrium_set_map(cd_drive.replace(balls=3), 16)
    with pytest.raises(ParameterError, match="grid"):
        equilibrium_set_map(cd_drive, 1)
