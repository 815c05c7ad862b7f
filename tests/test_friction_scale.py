"""The dry-friction balancer on any rig: default times and the random-start box follow the
rotor (autobalancer.friction.simulation.default_times, initial_ranges), so that the same
balancer in other units, or a faster or slower one of the same dimensionless groups, gives
the same runs; and on a seeded family of balancers from gram rigs to tonne machines every
run that rests lies in the equilibrium set (Eq. 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import autobalancer as ab
from autobalancer.friction.basins import basin_map
from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    in_equilibrium_set,
    whirl,
)
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import (
    SECTION5_RANGES,
    default_times,
    initial_ranges,
    random_runs,
    rotor_rate,
)
from autobalancer.friction.startup import compare_startup


@pytest.fixture(scope="module")
def preset() -> FrictionParams:
    return ab.load("cd-drive").params


def rescaled(p: FrictionParams, mass: float = 1.0, length: float = 1.0, time: float = 1.0):
    """The same balancer in other units: masses × ``mass``, lengths × ``length``, times ×
    ``time`` (so speeds × 1/time, stiffness × mass/time², damping × mass/time, drag torque
    coefficient × mass length²/time)."""
    return p.replace(
        omega=p.omega / time,
        table_mass=p.table_mass * mass,
        unbalance_mass=p.unbalance_mass * mass,
        ball_mass=tuple(m * mass for m in p.ball_mass),
        support_stiffness=p.support_stiffness * mass / time**2,
        support_damping=p.support_damping * mass / time,
        race_radius=p.race_radius * length,
        unbalance_eccentricity=p.unbalance_eccentricity * length,
        ball_diameter=tuple(d * length for d in p.ball_diameter),
        ball_damping=tuple(c * mass * length**2 / time for c in p.ball_damping),
    )


def _gap(a, b) -> float:
    """Largest |a - b| of angles on the circle, rad."""
    return float(np.max(np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))))


def test_the_defaults_are_the_papers_at_its_rig(preset):
    """At the preset (Ω = 216.4 rad/s above ω_n = 181.5 rad/s) the defaults are exactly
    the values the paper's runs were made with: 5e-4 s, 120 s, 0.2 s and its box."""
    assert rotor_rate(preset) == 216.4
    assert default_times(preset) == {"dt": 5e-4, "t_max": 120.0, "hold": 0.2}
    assert initial_ranges(preset) == SECTION5_RANGES
    # below ω_n the table's frequency sets the times; the box follows Ω
    slow = preset.replace(omega=100.0)
    wn = math.sqrt(preset.support_stiffness / preset.total_mass)
    assert rotor_rate(slow) == pytest.approx(wn, rel=1e-15)
    assert default_times(slow)["dt"] == pytest.approx(5e-4 * 216.4 / wn, rel=1e-15)
    box = initial_ranges(slow)
    assert box["position"] == SECTION5_RANGES["position"]
    assert box["ball_speed"] == pytest.approx(182.0 * 100.0 / 216.4, rel=1e-15)


@pytest.mark.parametrize("time", [8.0, 1 / 8])
def test_a_faster_or_slower_rig_runs_alike_bit_for_bit(preset, time):
    """Times × 8 or × 1/8 (a power of two: every product scales exactly in binary): the
    same resting angles and classes bit for bit, settle times × the factor. Before the
    defaults followed the rotor, the 8 times faster rig failed with an unsolved friction
    impulse (5e-4 s is too long a step for it)."""
    base = basin_map(preset, 8, mirror=False)
    other = basin_map(rescaled(preset, time=1 / time), 8, mirror=False)
    np.testing.assert_array_equal(other.rest_class, base.rest_class)
    np.testing.assert_array_equal(other.beta, base.beta)
    np.testing.assert_array_equal(other.settle_time * time, base.settle_time)
    runs = random_runs(preset, 12, 3)
    fast = random_runs(rescaled(preset, time=1 / time), 12, 3)
    np.testing.assert_array_equal(fast.settled, runs.settled)
    np.testing.assert_array_equal(fast.beta, runs.beta)


def test_other_units_give_the_same_runs(preset):
    """Grams, millimetres and tenths of a second at once (not powers of two: the numbers
    agree to rounding). The basin map starts at rest and agrees to 1e-12 rad; random runs
    start with the balls spinning at up to 182 rad/s, and their many stick-slip events
    amplify rounding differences into the resting angles (measured up to 0.015 rad at
    other factors), so those are compared to 0.05 rad with the same classes."""
    other = rescaled(preset, mass=1e3, length=1e3, time=10.0)
    base, mine = basin_map(preset, 8, mirror=False), basin_map(other, 8, mirror=False)
    np.testing.assert_array_equal(mine.rest_class, base.rest_class)
    assert _gap(mine.beta, base.beta) < 1e-12
    np.testing.assert_allclose(mine.settle_time, 10.0 * base.settle_time, rtol=1e-12)
    np.testing.assert_allclose(mine.amplitude, 1e3 * base.amplitude, rtol=1e-9)
    runs, theirs = random_runs(preset, 12, 3), random_runs(other, 12, 3)
    np.testing.assert_array_equal(theirs.settled, runs.settled)
    assert _gap(theirs.beta, runs.beta) < 0.05
    # the start-up comparison (its profile durations are given in seconds: scaled too)
    a = compare_startup(preset, runs=4, seed=1, spin_up=1.0, dwell=4.0, final_ramp=5.0)
    b = compare_startup(
        other, runs=4, seed=1, spin_up=10.0, dwell=40.0, final_ramp=50.0, settle_after=30.0
    )
    for x, y in ((a.direct, b.direct), (a.staged, b.staged)):
        np.testing.assert_array_equal(x.settled, y.settled)
        assert _gap(x.beta, y.beta) < 1e-6


def random_balancer(rng: np.random.Generator) -> FrictionParams:
    """A two-ball balancer drawn from dimensionless groups, then scaled: table mass 3 g to
    1 t (log), race radius with the cube root of it (×10^±0.3), table frequency ω_n 10 to
    3000 rad/s (log), damping ratio 1 % to 10 % (log), ball and unbalance masses 0.03 % to
    0.3 % of the table's (log), balls of 0.15 to 0.35 L, capacity 2mL / (m_I e) 0.7 to 5
    (log), μ 1e-3 to 1e-2 (log), and Ω/ω_n 1.1 to 3 (70 %) or 0.4 to 0.9 (30 %)."""

    def log(lo, hi):
        return float(10 ** rng.uniform(math.log10(lo), math.log10(hi)))

    table = log(3e-3, 1e3)
    race = 1.15e-2 * (table / 0.324) ** (1 / 3) * log(0.5, 2.0)
    ball, unbalance = table * log(3e-4, 3e-3), table * log(3e-4, 3e-3)
    eccentricity = 2 * ball * race / (log(0.7, 5.0) * unbalance)
    total = table + unbalance + 2 * ball
    wn, zeta = log(10.0, 3000.0), log(0.01, 0.1)
    k = total * wn**2
    ratio = rng.uniform(1.1, 3.0) if rng.random() < 0.7 else rng.uniform(0.4, 0.9)
    return FrictionParams(
        omega=ratio * wn,
        table_mass=table,
        support_stiffness=k,
        support_damping=2 * zeta * math.sqrt(k * total),
        unbalance_mass=unbalance,
        unbalance_eccentricity=eccentricity,
        race_radius=race,
        ball_mass=ball,
        ball_diameter=race * rng.uniform(0.15, 0.35),
        mu=log(1e-3, 1e-2),
    )


@pytest.mark.parametrize("seed", range(6))
def test_a_family_of_rigs_rests_in_the_equilibrium_set(seed):
    """On each member: an 8 x 8 basin map from rest and 8 random runs; every run that
    rests lies in the set, within the stopping rule's documented margin (tests/test_basins:
    the table within rtol (|z| + a₀) of the static whirl); a start at rest inside the set,
    on its whirl, stays exactly put."""
    p = random_balancer(np.random.default_rng(seed))
    result = basin_map(p, 8, mirror=False)
    runs = random_runs(p, 8, seed)
    # Near resonance many random runs are captured in the rolling mode (Sommerfeld), and
    # with little friction some still brake at the cap: enough rest for the check to bite.
    assert result.settled.sum() + runs.settled.sum() >= 16
    for beta in (result.beta[result.settled], runs.beta[runs.settled]):
        z = whirl(p, beta)
        d = 0.02 * (np.abs(z) + amplitude_without_balancer(p))
        w = z[:, None] * np.exp(-1j * beta)
        ratio = np.abs(w.imag) / (w.real + p.race_radius)
        margin = (d / (p.race_radius - np.abs(z) - d))[:, None]
        assert np.all(ratio <= np.asarray(p.mu) + margin)
    still = basin_map(p, 8, table="whirl")
    inside = still.start_in_set
    if inside.any():
        starts = np.stack(np.meshgrid(still.beta1_start, still.beta2_start, indexing="ij"), -1)
        assert _gap(still.beta[inside], starts[inside]) == 0.0
        assert np.all(still.settled[inside])
    assert np.all(in_equilibrium_set(p, still.beta[still.settled & inside]))
