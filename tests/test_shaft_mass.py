"""The shaft's own mass: beam elements in the nonlinear model, checked against closed forms.

A shaft with density carries consistent translational and rotary inertia
(:meth:`~autobalancer.shaft.model.ShaftModel._shaft_inertia`). Checks: the massless shaft
is the special case; on nearly rigid supports the natural frequencies converge (as h⁴) to
those of a pinned-pinned Rayleigh beam; the rotating-frame eigenvalues at speed are the
forward and backward whirl of a spinning Rayleigh beam, undamped; the rotary inertia of
each cross-section is the model's own exact thin disk, linearised (a second formulation).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autobalancer.presets import load
from autobalancer.shaft.layout import layout
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel

STEEL = 7850.0  # kg/m³


def _pinned(**overrides):
    """The preset's shaft on nearly rigid, nearly massless supports with negligible
    stations: a uniform pinned-pinned beam (spans 0-0.5-1-2 m)."""
    values = {
        "shaft_density": STEEL,
        "support_stiffness": 1e12,
        "support_mass": 1e-9,
        "support_damping": 0.0,
        "balancers": 1,
        "balancer_z": [0.5],
        "balancer_mass": 1e-9,
        "balancer_radius": 1e-4,
        "race_radius": 1e-4,
        "balancer_eccentricity": 0.0,
        "unbalance_mass": [1e-9],
        "unbalance_eccentricity": [0.0],
    }
    return load("flexible-shaft").params.replace(**(values | overrides))


def _rayleigh_beam(p, n):
    """Wave number k = nπ/L and the section data of the pinned-pinned Rayleigh beam."""
    (E,), (R,), L = p.youngs_modulus, p.shaft_radius, p.shaft_length
    area, inertia = math.pi * R**2, math.pi * R**4 / 4
    return n * math.pi / L, E * inertia, STEEL * area, STEEL * inertia


def _jacobians(model, omega=None, omega_dot=None):
    """∂R/∂q, ∂R/∂q', ∂R/∂q'' at q = 0 by complex steps."""
    d = model.ndof
    out = []
    for which in range(3):
        args = [np.zeros((d, d), complex) for _ in range(3)]
        args[which] += 1e-30j * np.eye(d)
        w = None if omega is None else np.full(d, omega)
        wd = None if omega_dot is None else np.full(d, omega_dot)
        out.append(model.residual(*args, w, wd).imag.T / 1e-30)
    return out


def test_the_massless_shaft_is_the_special_case():
    """At density 0 the elements per span change nothing: the same nodes and residual."""
    base = load("flexible-shaft").params
    one, many = (
        ShaftModel(base.replace(shaft_elements=1)),
        ShaftModel(base.replace(shaft_elements=8)),
    )
    np.testing.assert_array_equal(one.layout.z, many.layout.z)
    rng = np.random.default_rng(3)
    q, v, a = (rng.normal(size=(2, one.ndof)) for _ in range(3))
    np.testing.assert_array_equal(one.residual(q, v, a), many.residual(q, v, a))
    assert not one.layout.translational_mass.any() and not one.layout.rotary_mass.any()
    massive = layout(base.replace(shaft_density=STEEL, shaft_elements=3))
    assert massive.nodes == 13 and len(massive.beam.masters) == 26  # every slope kept
    total = massive.translational_mass[::2, ::2].sum()  # rigid translation: ρAL
    assert total == pytest.approx(STEEL * math.pi * 0.02**2 * 2.0, rel=1e-12)


def test_natural_frequencies_converge_to_the_pinned_pinned_rayleigh_beam():
    """ω_n² = EI k⁴ / (ρA + ρI k²), k = nπ/L: from above, the error falling as h⁴."""
    errors = []
    for per_span in (1, 2, 4, 8):
        p = _pinned(shaft_elements=per_span)
        found = natural_frequencies(p)[::2][:3]  # the two planes give them in pairs
        exact = []
        for n in (1, 2, 3):
            k, EI, rhoA, rhoI = _rayleigh_beam(p, n)
            exact.append(math.sqrt(EI * k**4 / (rhoA + rhoI * k**2)))
        errors.append(found / np.array(exact) - 1)
    errors = np.array(errors)
    assert np.all(errors[1:] > -1e-7)  # consistent mass: from above (to the supports' give)
    assert np.all(errors[2:] < errors[1:-1] / 10)  # h⁴: about 16 per halving
    assert errors[-1, 0] < 1e-6 and errors[-1, 2] < 1e-4


def test_whirl_at_speed_is_the_spinning_rayleigh_beam_and_undamped():
    """In the rotating frame a fixed-frame whirl ω_f shows as |ω_f - Ω|, a backward one as
    ω_b + Ω, with (ρA + ρIk²) ω² ∓ 2ρIk²Ω ω - EIk⁴ = 0; without damping every eigenvalue
    is on the imaginary axis."""
    speed = 400.0
    p = _pinned(omega=speed, shaft_elements=8)
    K, C, M = _jacobians(ShaftModel(p, balls=False))
    d = M.shape[0]
    A = np.block([[np.zeros((d, d)), np.eye(d)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    assert np.abs(lam.real).max() < 1e-6 * np.abs(lam.imag).max()
    shown = np.abs(lam.imag)
    for n in (1, 2):
        k, EI, rhoA, rhoI = _rayleigh_beam(p, n)
        a, b, c = rhoA + rhoI * k**2, 2 * rhoI * k**2 * speed, EI * k**4
        forward = (b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
        backward = (-b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
        assert forward > backward  # the gyroscopic split
        for whirl, expected in ((forward, abs(forward - speed)), (backward, backward + speed)):
            nearest = shown[np.argmin(np.abs(shown - expected))]
            assert abs(nearest - expected) < 2e-5 * whirl, (n, expected)  # 8 per span


@pytest.mark.parametrize(("omega", "omega_dot"), [(0.0, 0.0), (250.0, 0.0), (250.0, 40.0)])
def test_the_rotary_inertia_of_a_section_is_the_models_thin_disk_linearised(omega, omega_dot):
    """The shaft's rotary terms with M_R = J_d e eᵀ (e: one slope) equal the derivatives of
    the model's exact disk (J_d, J_d, 2J_d) at rest on the axis, under a speed ramp too."""
    base = load("flexible-shaft").params.replace(
        balancers=1, balancer_z=[0.7], unbalance_mass=[1e-9], unbalance_eccentricity=[0.0]
    )
    disk = ShaftModel(base, balls=False)
    thin = ShaftModel(base.replace(balancer_radius=1e-6, race_radius=1e-6), balls=False)
    with_disk = _jacobians(disk, omega, omega_dot)
    without = _jacobians(thin, omega, omega_dot)
    J_d = disk.disks[0].diametral
    assert disk.disks[0].polar == 2 * J_d
    e = disk.layout.beam.slope_map[disk.disks[0].node]
    m = disk.plane
    section = dataclasses.replace(
        disk.layout, translational_mass=np.zeros((m, m)), rotary_mass=J_d * np.outer(e, e)
    )
    shaft = ShaftModel(base, balls=False)
    object.__setattr__(shaft, "layout", section)
    eye = 1e-30j * np.eye(disk.ndof)
    zero = np.zeros_like(eye)
    for which in range(3):  # ∂/∂q, ∂/∂q', ∂/∂q''
        steps = [eye if i == which else zero for i in range(3)]
        got = shaft._shaft_inertia(*steps, omega, omega_dot).imag.T / 1e-30
        want = (with_disk[which] - without[which])[: 2 * m]
        np.testing.assert_allclose(
            got, want[:, : 2 * m], rtol=1e-9, atol=1e-9 * np.abs(want).max() + 1e-12
        )
