"""Balancer placement design (autobalancer.shaft.placement, docs/placement.md): the paper's
Table 4 on the preset, an unknown unbalance position against a brute-force search of the
nonlinear model, the linear model's distance from it, workers, units and bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rotor_family import random_rotor, scaled

from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.placement import (
    FEASIBLE,
    NO_BALANCE,
    PlacementDesign,
    UnbalanceRange,
    _case_params,
    _speed_set,
    design_placement,
    evaluate_placement,
    reference_placement,
)

#: The unknown unbalance over the span: 0.2 to 1.8 m, 0.2 to 0.5 kg at l = 0.1 m.
UNKNOWN = UnbalanceRange(z=(0.2, 1.8), mass=(0.2, 0.5), cases=6, seed=0)
#: Speeds where the balanced state must be stable besides the operating 300 rad/s.
SPEEDS = (290.0, 310.0)


@pytest.fixture(scope="module")
def preset():
    return load("flexible-shaft").params


@pytest.fixture(scope="module")
def unknown(preset):
    """The design over an unknown position, on a grid of 13 (step 0.15 m) that holds the
    brute-force grid of 7 (step 0.3 m)."""
    return design_placement(
        preset, z_grid=np.linspace(0.1, 1.9, 13), unbalances=UNKNOWN, speeds=SPEEDS
    )


def test_table_4_both_balancers_in_the_unbalance_plane(preset):
    """Unbalance at mid-span (the preset's, one case): the optimum puts both balancers at
    z = 1 m with target function 0 (perfect balancing), checked by the full nonlinear
    search; the paper's three layouts keep its order (1492.5 > 33.5 > 0 mm² there; ours
    1.2e4 > 289 > 0 mm²: docs/placement.md)."""
    grid = np.arange(1, 10) / 5  # 0.2 .. 1.8 m, 1.0 exactly
    design = design_placement(preset, z_grid=grid)
    assert design.cases.shape == (1, 3)
    assert design.symmetric
    assert tuple(design.best_z) == (1.0, 1.0)
    assert design.best_worst < 1e-12  # mm²
    assert design.verified and abs(design.case_reference[0]) < 1e-12
    # without the balls (the disks kept) the rotor whirls: 285 mm²
    assert design.without_balls_worst == pytest.approx(284.85, rel=1e-3)
    assert np.allclose(design.worst, design.worst.T, equal_nan=True)
    assert np.array_equal(design.status, design.status.T)
    # the paper's layouts (a), (b), (c) by the brute-force nonlinear reference at 300 rad/s
    w = _speed_set(preset, None)
    case = design.cases[0]
    values = [
        reference_placement(_case_params(preset, a, b, case), w)
        for a, b in ((0.2, 1.8), (0.7, 1.3), (1.0, 1.0))
    ]
    assert all(status == FEASIBLE for _, status, _ in values)
    a, b, c = (t for t, _, _ in values)
    assert a > b > c and c < 1e-12
    assert a == pytest.approx(11957, rel=1e-3) and b == pytest.approx(288.85, rel=1e-3)
    # (0.7, 1.3): the fast evaluation is the nonlinear reference
    fast = evaluate_placement(_case_params(preset, 0.7, 1.3, case), w)
    assert fast[1] == FEASIBLE and fast[0] == pytest.approx(b, rel=1e-9)
    # (0.2, 1.8) lies beyond the balls' linear capacity: the design counts it as missing
    # (conservative), the full search finds it by continuation
    assert evaluate_placement(_case_params(preset, 0.2, 1.8, case), w)[1] == NO_BALANCE


def test_unknown_position_against_brute_force(preset, unknown):
    """The unbalance anywhere on 0.2..1.8 m (6 cases, the 4 corners among them): the
    optimum and its worst case; the brute-force search (full nonlinear search at every
    placement and case of the coarse grid, every case computed) finds the same optimum on
    its grid, the fine grid's optimum within one coarse step of it and no worse; on the
    shared points the worst-case target functions agree to 1e-6."""
    d = unknown
    assert d.status[d.status == FEASIBLE].size > 0
    i, j = (int(np.flatnonzero(np.isclose(d.z_grid, z))[0]) for z in d.best_z)
    assert d.best_worst == pytest.approx(np.max(d.case_target), rel=1e-12)
    assert d.best_worst == d.worst[i, j] == np.nanmin(d.worst)
    assert d.best_expected == pytest.approx(np.mean(d.case_target), rel=1e-12)
    assert d.verified
    np.testing.assert_allclose(d.case_reference, d.case_target, rtol=1e-6)
    assert np.all(d.case_growth < 0)
    # brute force on the coarse grid (every 2nd point)
    coarse = d.z_grid[::2]
    cases = UNKNOWN.sample(preset)
    w = _speed_set(preset, SPEEDS)
    n = coarse.size
    worst = np.full((n, n), np.nan)
    feasible = np.zeros((n, n), dtype=bool)
    for a in range(n):
        for b in range(a, n):
            values = [
                reference_placement(_case_params(preset, coarse[a], coarse[b], c), w) for c in cases
            ]
            if all(s == FEASIBLE for _, s, _ in values):
                feasible[a, b] = feasible[b, a] = True
                worst[a, b] = worst[b, a] = max(t for t, _, _ in values)
    assert feasible.any()
    fine_on_coarse = d.worst[::2, ::2]
    # every placement the design finds feasible, the full search does too, with the same J
    ours = d.status[::2, ::2] == FEASIBLE
    assert np.all(feasible[ours])
    np.testing.assert_allclose(fine_on_coarse[ours], worst[ours], rtol=1e-6)
    ba, bb = np.unravel_index(np.nanargmin(worst), worst.shape)
    step = coarse[1] - coarse[0]
    assert abs(min(d.best_z) - coarse[min(ba, bb)]) <= step + 1e-12
    assert abs(max(d.best_z) - coarse[max(ba, bb)]) <= step + 1e-12
    assert d.best_worst <= np.nanmin(worst) * (1 + 1e-6)
    assert np.nanmin(fine_on_coarse) == pytest.approx(np.nanmin(worst), rel=1e-6)


def test_linear_model_against_nonlinear(preset, unknown):
    """The linear balancing solution's target function against the nonlinear balanced
    state's over every (placement, case) the design computed feasible (within 5 % of the
    largest: measured 3.9 %): too coarse to rank placements by (their differences are
    smaller), so the design uses it only as Newton's start; and on 30 random points of
    the preset directly (10 %, measured up to about 6 %)."""
    assert unknown.linear_difference < 0.05
    rng = np.random.default_rng(3)
    w = _speed_set(preset, None)
    diffs = []
    for _ in range(30):
        a, b = np.sort(rng.uniform(0.3, 1.7, 2))
        case = np.array([rng.uniform(0.6, 1.4), rng.uniform(0.2, 1.0), rng.uniform(-3, 3)])
        target, status, _, linear = evaluate_placement(_case_params(preset, a, b, case), w)
        if status != NO_BALANCE and np.isfinite(linear):
            diffs.append(abs(linear - target) / max(target, 1e-300))
    assert len(diffs) >= 10
    assert max(diffs) < 0.1


def test_result_protocol(unknown):
    d = unknown
    assert isinstance(d, PlacementDesign)
    out = d.to_dict()
    assert set(out) == set(PlacementDesign.FIELDS)
    json.dumps(out, allow_nan=False)
    assert set(PlacementDesign.schema()["properties"]) == set(PlacementDesign.FIELDS)
    table = d.columns()
    assert {len(v) for v in table.values()} == {d.z_grid.size**2}
    assert d.to_csv().splitlines()[0] == "z_b1,z_b2,worst,expected,status,max_growth"
    np.testing.assert_array_equal(d.objective_map, d.worst)


def test_expected_objective_and_unequal_balancers(preset):
    """'expected' minimises the mean; unequal balancers are not mirrored."""
    grid = np.array([0.4, 1.0, 1.6])
    u = UnbalanceRange(z=(0.9, 1.1), mass=0.3, cases=3)
    d = design_placement(preset, z_grid=grid, unbalances=u, objective="expected")
    assert d.objective == "expected" and d.symmetric
    np.testing.assert_array_equal(d.objective_map, d.expected)
    if np.isfinite(d.best_expected):
        assert d.best_expected == np.nanmin(d.expected)
    unequal = preset.replace(ball_mass=(0.51, 0.6))
    e = design_placement(unequal, z_grid=grid, unbalances=u)
    assert not e.symmetric
    assert e.evaluations >= 1


def test_workers_give_identical_numbers(preset):
    grid = np.array([0.4, 1.0, 1.6])
    u = UnbalanceRange(z=(0.4, 1.6), mass=0.3, cases=3)
    one = design_placement(preset, z_grid=grid, unbalances=u, workers=1)
    two = design_placement(preset, z_grid=grid, unbalances=u, workers=2)
    assert one.to_json() == two.to_json()


def test_scale_invariance(preset):
    """The same rotor in other units (mass x 1e3, length x 10, time x 0.1): the status map
    and the optimum's grid point are the same, the target functions x 100 (length²)."""
    grid = np.linspace(0.1, 1.9, 7)
    u = UnbalanceRange(z=(0.2, 1.8), mass=(0.2, 0.5), cases=4)
    base = design_placement(preset, z_grid=grid, unbalances=u)
    M, L, T = 1e3, 10.0, 0.1
    big = scaled(preset, mass=M, length=L, time=T)
    u_big = UnbalanceRange(z=(0.2 * L, 1.8 * L), mass=(0.2 * M, 0.5 * M), cases=4)
    other = design_placement(big, z_grid=grid * L, unbalances=u_big)
    np.testing.assert_array_equal(base.status, other.status)
    assert (base.status == FEASIBLE).any()
    np.testing.assert_allclose(other.best_z, base.best_z * L, rtol=1e-12)
    np.testing.assert_allclose(other.worst, base.worst * L**2, rtol=1e-6)
    np.testing.assert_allclose(other.speeds, base.speeds / T, rtol=1e-12)
    np.testing.assert_allclose(other.max_growth, base.max_growth / T, rtol=1e-5, atol=1e-9 / T)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"z_grid": [0.5, 2.5]}, "on the shaft"),
        ({"z_grid": [1.0]}, "at least 2 distinct"),
        ({"z_grid": [1.0, 1.0]}, "at least 2 distinct"),
        ({"z_grid": [1.2, 0.5]}, "increase"),
        ({"z_grid": "abc"}, "positions"),
        (
            {
                "z_grid": np.linspace(0.1, 1.9, 400),
                "unbalances": UnbalanceRange(z=(0.2, 1.8), cases=5000),
            },
            "at most",
        ),
        ({"unbalances": UnbalanceRange(z=(1.5, 0.5))}, "empty"),
        ({"unbalances": UnbalanceRange(mass=(0.0, 1.0))}, "> 0"),
        ({"unbalances": UnbalanceRange(z=(0.5, 2.5))}, "on the shaft"),
        (
            {"unbalances": UnbalanceRange(z=(0.5, 1.5), mass=(0.1, 1), angle=(0, 1), cases=4)},
            "corners",
        ),
        ({"unbalances": UnbalanceRange(explicit=())}, "empty"),
        ({"unbalances": UnbalanceRange(cases=0)}, "from 1"),
        ({"unbalances": UnbalanceRange(seed=-1)}, "seed"),
        ({"unbalances": "somewhere"}, "UnbalanceRange"),
        ({"speeds": [-1.0]}, "> 0 rad/s"),
        ({"objective": "best"}, "objective"),
        ({"workers": 0}, "workers"),
    ],
)
def test_bad_inputs(preset, kwargs, message):
    with pytest.raises(ParameterError, match=message) as info:
        design_placement(preset, **kwargs)
    assert "\n" not in str(info.value)


def test_bad_rotors(preset):
    for params, message in (
        (preset.replace(balancers=1, balancer_z=1.0), "2 balancers"),
        (preset.replace(balancers=3, balancer_z=(0.5, 1.0, 1.5)), "2 balancers"),
        (preset.replace(balls_per_balancer=1), "2 balls"),
        (preset.replace(unbalances=0), "an unbalance"),
    ):
        with pytest.raises(ParameterError, match=message) as info:
            design_placement(params, z_grid=[0.5, 1.5])
        assert "\n" not in str(info.value)


def test_nearly_opposite_balls_still_hold_their_station(preset):
    """Balancers (0.4, 1.75) m, unbalance 0.2 kg at 0.5 m: the linear solution asks the
    second balancer for 1 % of its capacity, so its two balls sit within 1° of opposite,
    where the kind rule of the equilibria (balls more than about 1.3° off a line) calls the
    state unbalanced. It is the state continued from the still one (its station whirls at
    1e-3 of the first support's), stable, and :func:`accepted` takes it; the collinear
    states of the full search are not taken."""
    from autobalancer.shaft.balancing import linear_balancing
    from autobalancer.shaft.equilibria import find_equilibria
    from autobalancer.shaft.model import ShaftModel
    from autobalancer.shaft.placement import accepted

    p = _case_params(preset, 0.4, 1.75, np.array([0.5, 0.2, 0.0]))
    found = find_equilibria(p).equilibria
    assert all(e.kind == "unbalanced" for e in found)
    model = ShaftModel(p)
    lin = linear_balancing(model, np.array([p.omega]))
    assert abs(lin.correction[0, 1]) < 0.02 * lin.capacity[1]
    taken = [accepted(model, e.q[None], lin)[0] for e in found]
    assert taken[0] and not any(taken[1:])
    assert found[0].stable
    assert found[0].amplitudes["rb2"] < 1e-3 * found[0].amplitudes["rs1"]
    target, status, growth, _ = evaluate_placement(p, _speed_set(preset, None))
    assert status == FEASIBLE and growth < 0
    assert target == pytest.approx(found[0].target_function_mm2, rel=1e-9)


def test_the_page_finds_where_to_put_the_balancers():
    """The shaft tab's placement block: its job draws the view's figure of the design of
    the inputs (the preset's mid-span unbalance, known: both balancers there), with the
    summary and the CSV; a bad input and a rotor of three balancers say why beside the
    inputs."""
    import holoviews as hv

    from autobalancer.app.shaft_section import ShaftSection

    page = ShaftSection()
    block = page.placement
    assert block.z_range.value == (1.0, 1.0) and block.z_range.end == 2.0
    assert block.plot.object is None and block.download.disabled
    block.positions.value = 9  # 0.2, 0.4, ..., 1.8 m
    block.cases.value = 1
    assert block.run()
    block.job.future.result(180)
    assert isinstance(block.plot.object, hv.Overlay) and not block.download.disabled
    assert block.result is not None and tuple(block.result.best_z) == pytest.approx((1.0, 1.0))
    assert "z_b1 = 1 m, z_b2 = 1 m" in block.summary.object
    block.positions.value = 2
    assert not block.run() and "positions per balancer" in block.alert.object
    assert block.alert.visible
    page.params = page.params.replace(balancers=3, balancer_z=(0.5, 1.0, 1.5))
    block.positions.value = 9
    assert not block.run() and "two balancers" in block.alert.object


def _family_design(seed: int):
    """A two-balancer member of the seeded rotor family (tests/rotor_family.py), a grid of
    4 positions per balancer inside its supports and an unknown unbalance at 0.32 to 0.68
    of the span with half to all of its first unbalance's mass (4 cases: the corners)."""
    p = random_rotor(np.random.default_rng(seed))
    assert p.balancers == 2
    lo, hi = min(p.support_z), max(p.support_z)
    grid = np.linspace(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), 4)
    L, m = p.shaft_length, p.unbalance_mass[0]
    unknown = UnbalanceRange(z=(0.32 * L, 0.68 * L), mass=(0.5 * m, m), cases=4)
    return p, grid, unknown


@pytest.mark.parametrize("seed", [5, 17, 23])
def test_a_family_of_rotors_against_brute_force(seed):
    """Three members (177 kg, 2.6 kg and 15 kg of disks; four, two and three balls per
    balancer): at every placement of the grid and every case the design's status and
    target function are the full nonlinear search's (reference_placement, each speed on
    its own), and its optimum is the brute-force one. With three balls or more a still
    balancer's balls gather in groups, some stable and some not: before the design
    searched them (as balanced_equilibrium does), it judged only the state continued from
    the linear solution and found no feasible placement on seed 5, where the full search
    finds 3 of 16."""
    p, grid, unknown = _family_design(seed)
    design = design_placement(p, z_grid=grid, unbalances=unknown)
    cases, w = unknown.sample(p), _speed_set(p, None)
    n = grid.size
    status = np.full((n, n), FEASIBLE)
    worst = np.full((n, n), np.nan)
    for a in range(n):
        for b in range(n):
            values = [reference_placement(_case_params(p, grid[a], grid[b], c), w) for c in cases]
            bad = [s for _, s, _ in values if s != FEASIBLE]
            if bad:
                status[a, b] = bad[0]
            else:
                worst[a, b] = max(t for t, _, _ in values)
    feasible = status == FEASIBLE
    assert feasible.any() and not feasible.all()
    np.testing.assert_array_equal(design.status == FEASIBLE, feasible)
    np.testing.assert_allclose(design.worst[feasible], worst[feasible], rtol=1e-6)
    i, j = np.unravel_index(np.nanargmin(worst), worst.shape)
    assert sorted(design.best_z) == sorted((grid[i], grid[j]))
    assert design.verified
