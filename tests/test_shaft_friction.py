"""Equilibrium sets of ball balancers with Coulomb friction on the flexible shaft
(autobalancer.shaft.friction_set): the planar limit is paper 001's set, the first-order
whirls agree with Newton's method on the full statics, the balanced state of the fluid-drag
model lies in every set, and the map does not depend on the units."""

import itertools

import numpy as np
import pytest
from rotor_family import scaled

from autobalancer.errors import ParameterError
from autobalancer.friction.equilibrium_set import equilibrium_set_map
from autobalancer.presets import load
from autobalancer.shaft.equilibria import equilibria
from autobalancer.shaft.friction_set import friction_set_map, holds, station_whirls
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import newton


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def planar_on_a_shaft(friction):
    """Paper 001's balancer as a rigid, short, massless shaft on two equal supports (each
    half the table's stiffness and damping, a millionth of its mass), its balancer and
    unbalance at mid-span: a rigid body that only translates, as the table does."""
    p = friction
    support = 1e-6 * p.table_mass
    length = 0.02
    return load("flexible-shaft").params.replace(
        omega=p.omega,
        shaft_length=length,
        shaft_radius=0.005,
        youngs_modulus=2e14,  # 1e8 times the supports: rigid to 1e-8, rounding 1e-8
        shaft_elements=2,
        support_mass=support,
        support_stiffness=p.support_stiffness / 2,
        support_damping=p.support_damping / 2,
        balancers=1,
        balancer_z=length / 2,
        balancer_mass=p.table_mass - 2 * support,
        balancer_eccentricity=0.0,
        race_radius=p.race_radius,
        ball_mass=p.ball_mass[0],
        ball_damping=p.ball_damping[0],
        unbalance_z=length / 2,
        unbalance_mass=p.unbalance_mass,
        unbalance_eccentricity=p.unbalance_eccentricity,
    )


@pytest.mark.parametrize("mu", [1e-3, 2.75e-3, 1e-2])
def test_the_planar_limit_is_paper_001s_set(mu):
    friction = load("cd-drive").params.replace(mu=mu)
    planar = equilibrium_set_map(friction, 256)
    on_shaft = friction_set_map(planar_on_a_shaft(friction), mu, grid=256)
    np.testing.assert_array_equal(on_shaft.beta1, planar.beta1)
    differ = on_shaft.in_set != planar.in_set
    # the same set, but for points on its boundary within the rigid shaft's 1e-8
    assert differ.sum() <= 2, differ.sum()
    assert abs(on_shaft.fraction_in_set - planar.fraction_in_set) <= 1e-4
    # the whirl: on a rigid body every station whirls as the table (rs1 = rb1 = rim1)
    np.testing.assert_allclose(
        on_shaft.target, 3e6 * planar.amplitude**2, rtol=1e-6, atol=1e-12 * on_shaft.target.max()
    )
    assert on_shaft.target_without == pytest.approx(3e6 * planar.amplitude_without_abb**2, 1e-6)


def _first_order_error(params, angles) -> float:
    """Largest |w - w_exact| / max |w_exact| of the station whirls at ``angles`` (balls
    held, rotating frame), w_exact by Newton's method on the shaft's coordinates alone."""
    model = ShaftModel(params)
    whirls, names = station_whirls(params, angles)
    assert names == list(params.stations())
    start = np.zeros((angles.shape[0], model.ndof))
    start[:, model.ball_slice()] = angles
    free = np.zeros(model.ndof, dtype=bool)
    free[: model.ball_slice().start] = True
    solved = newton(model, start, free=free)
    assert solved.converged.all()
    lay, m = model.layout, model.plane
    D = lay.beam.deflection_map[list(lay.station_nodes)].T
    exact = solved.q[:, :m] @ D + 1j * (solved.q[:, m : 2 * m] @ D)
    return float(np.abs(whirls - exact).max() / np.abs(exact).max())


def test_the_first_order_whirls_agree_with_newton_on_the_full_statics(shaft):
    """At random ball angles (balls held): the first-order whirls are within 2 % of the
    full statics' on the preset (whirls of 50 mm on a 2 m shaft), and the error is of
    second order: with every eccentric mass (unbalance, balls) halved the whirls halve and
    the error falls fourfold (twofold relative to them; measured 0.44, then 0.47)."""
    angles = np.random.default_rng(4).uniform(0, 2 * np.pi, (12, 4))
    full = _first_order_error(shaft, angles)
    half = _first_order_error(
        shaft.replace(
            unbalance_mass=0.5 * shaft.unbalance_mass[0], ball_mass=0.5 * shaft.ball_mass[0]
        ),
        angles,
    )
    assert 1e-4 < full < 0.02
    assert half / full == pytest.approx(0.5, abs=0.1)


def test_balls_at_rest_with_fluid_drag_lie_in_every_set(shaft):
    """The equilibria of the fluid-drag model need no friction (their balls feel no torque):
    they lie in the set of any μ > 0, up to what the first order leaves out (the whirls
    differ from the nonlinear state's at second order in the slopes: at the preset's
    equilibria the balls then seem to need μ = 1.6e-3 at most). Without friction they
    lie in no set."""
    found = equilibria(shaft)
    assert len(found) > 1
    for e in found:
        angles = np.array([[a for row in e.ball_angles for a in row]])
        assert holds(shaft, 5e-3, angles)[0], e.kind
        assert not holds(shaft, 0.0, angles)[0]


def test_the_map_is_the_inequalities_at_its_points(shaft):
    """The map's separable sums (ball 1 + ball 2 + the held balls) against :func:`holds`
    evaluated point by point, balancer 2 mapped with balancer 1's balls held apart."""
    others = [[0.4, 2.9], [0.0, 0.0]]
    result = friction_set_map(shaft, 0.05, balancer=2, grid=32, others=others)
    assert 0 < result.fraction_in_set < 1
    i, j = np.meshgrid(np.arange(32), np.arange(32), indexing="ij")
    angles = np.column_stack(
        [
            np.full(i.size, 0.4),
            np.full(i.size, 2.9),
            result.beta1[i.ravel()],
            result.beta2[j.ravel()],
        ]
    )
    np.testing.assert_array_equal(holds(shaft, 0.05, angles).reshape(32, 32), result.in_set)


def test_more_friction_holds_the_balls_on_more_of_the_plane(shaft):
    fractions = [
        friction_set_map(shaft, mu, grid=64).fraction_in_set for mu in (0, 1e-3, 1e-2, 0.1, 1)
    ]
    assert fractions[0] == 0.0
    assert all(a <= b for a, b in itertools.pairwise(fractions))
    assert fractions[-1] > 0.9


def test_the_map_does_not_depend_on_the_units(shaft):
    mass, length, time = 1e3, 1e-2, 10.0
    other = scaled(shaft, mass=mass, length=length, time=time)
    a = friction_set_map(shaft, 0.05, grid=64)
    b = friction_set_map(other, 0.05, grid=64)
    assert (a.in_set != b.in_set).sum() <= 2
    np.testing.assert_allclose(b.target, a.target * length**2, rtol=1e-7)
    assert b.target_without == pytest.approx(a.target_without * length**2, rel=1e-7)


@pytest.mark.parametrize(
    ("change", "options", "message"),
    [
        ({"balls_per_balancer": 3}, {}, "exactly 2 balls"),
        ({}, {"balancer": 3}, "balancer must be from 1 to 2"),
        ({}, {"balancer": 1.5}, "balancer must be an integer"),
        ({}, {"grid": 1}, "grid must be from 2"),
        ({}, {"grid": 5000}, "grid must be from 2"),
        ({}, {"mu": -1.0}, "mu must be finite"),
        ({}, {"mu": [0.1, 0.1, 0.1]}, "mu needs one value or 2"),
        ({}, {"mu": float("nan")}, "mu must be finite"),
        ({}, {"others": [[0.0]]}, "others needs 2 rows"),
        ({}, {"others": [[0.0, "x"], [0.0, 1.0]]}, "others must be ball angles"),
    ],
)
def test_bad_inputs_are_one_line(shaft, change, options, message):
    options = {"mu": 0.01, **options}
    mu = options.pop("mu")
    with pytest.raises(ParameterError, match=message):
        friction_set_map(shaft.replace(**change), mu, **options)


def test_sampled_fractions_of_the_whole_space_agree_with_the_map(shaft):
    """With one balancer the whole space is the (β1, β2) plane: the sampled fractions lie
    within four standard errors of the 512² map's; with two balancers (four free balls)
    the estimate is reproducible from its seed and its error shrinks as 1/sqrt(N)."""
    from autobalancer.shaft.friction_set import friction_set_fractions

    one = shaft.replace(balancers=1, balancer_z=1.0)
    plane = friction_set_map(one, 0.05, grid=512)
    sampled = friction_set_fractions(one, 0.05, samples=200_000, seed=3)
    for name in ("fraction_in_set", "fraction_worse_than_without"):
        value = getattr(sampled, name)
        assert abs(value - getattr(plane, name)) <= 4 * sampled.error(value) + 1e-5, name
    assert sampled.target_without == pytest.approx(plane.target_without)
    a = friction_set_fractions(shaft, 0.05, samples=20_000, seed=1)
    b = friction_set_fractions(shaft, 0.05, samples=20_000, seed=1)
    assert a == b and 0 < a.fraction_worse_than_without < a.fraction_in_set < 1
    c = friction_set_fractions(shaft, 0.05, samples=80_000, seed=2)
    assert c.error(c.fraction_in_set) == pytest.approx(a.error(a.fraction_in_set) / 2, rel=0.1)
    for bad in ({"samples": 0}, {"samples": 1.5}, {"seed": -1}):
        with pytest.raises(ParameterError):
            friction_set_fractions(shaft, 0.05, **bad)
