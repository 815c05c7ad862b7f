"""Where friction leaves the balls of a placement (autobalancer.shaft.placement_friction): the
limit of small friction, the growth with friction, the result and the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autobalancer.cli import main
from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.placement import UnbalanceRange, design_placement
from autobalancer.shaft.placement_friction import (
    FrictionRanking,
    RestingTargets,
    best_placements,
    rank_with_friction,
    resting_targets,
)

#: One unbalance of 0.3 kg at 0.9 m, both balancers at mid-span (the balls stick within
#: seconds there: about 0.35 s of computing per run).
CASE = UnbalanceRange(z=0.9, mass=0.3, cases=1)


@pytest.fixture(scope="module")
def preset():
    return load("flexible-shaft").params


def test_small_friction_rests_at_the_balanced_state_and_more_friction_further(preset):
    """The equilibrium set shrinks to the balanced state as μ → 0, so the resting target
    function tends to the balanced state's (measured 9.44 mm² at μ = 1e-3 against its
    9.21 mm²), and friction holds the balls further from it the larger μ is (12.1, 32.3
    and 89.5 mm² at 3e-3, 1e-2 and 3e-2: at 3e-2 worse than without the balls, 29.7)."""
    means = []
    for mu in (1e-3, 1e-2, 3e-2):
        result = resting_targets(preset, (1.0, 1.0), CASE, mu, runs=6)
        assert result.fraction_settled.tolist() == [1.0]
        means.append(float(result.mean_target[0]))
        balanced, without = float(result.balanced_target[0]), float(result.target_without[0])
    assert means[0] == pytest.approx(balanced, rel=0.05)
    assert balanced < means[0] < means[1] < means[2]
    assert means[1] > 2 * balanced and means[2] > without


def test_the_result(preset):
    result = resting_targets(preset, (1.0, 1.0), CASE, 0.01, runs=3, seed=4)
    assert isinstance(result, RestingTargets)
    out = result.to_dict()
    assert set(out) == set(RestingTargets.FIELDS)
    json.dumps(out, allow_nan=False)
    assert out["expected_resting_target"] == pytest.approx(out["cases"][0]["mean_target"])
    assert out["cases"][0]["states"]["rest"] == 3
    assert result.to_csv().splitlines()[0].startswith("z,mass,angle,mean_target")
    # the same seed gives the same runs
    again = resting_targets(preset, (1.0, 1.0), CASE, 0.01, runs=3, seed=4)
    assert again.to_dict() == out


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"runs": 0}, "runs must be"),
        ({"z": (1.0,)}, "z must be two positions"),
        ({"unbalances": "x"}, "unbalances must be an UnbalanceRange"),
        ({"runs": 10_000, "unbalances": UnbalanceRange(z=(0.5, 1.5), cases=20)}, "at most"),
    ],
)
def test_bad_inputs(preset, kwargs, message):
    args = {"z": (1.0, 1.0), "unbalances": CASE, "mu": 0.01, "runs": 2} | kwargs
    with pytest.raises(ParameterError, match=message):
        resting_targets(preset, args.pop("z"), args.pop("unbalances"), args.pop("mu"), **args)


@pytest.fixture(scope="module")
def design(preset):
    """A small design: 4 positions, the one unbalance case."""
    return design_placement(preset, z_grid=np.linspace(0.5, 1.5, 4), unbalances=CASE)


def test_the_best_placements_are_the_designs_feasible_ones_in_its_order(design):
    z, values = best_placements(design, 100)
    feasible = (design.status == 0) & np.triu(np.ones(design.status.shape, dtype=bool))
    assert z.shape == (int(feasible.sum()), 2) and np.all(z[:, 0] <= z[:, 1])
    np.testing.assert_array_equal(z[0], design.best_z)
    assert values[0] == pytest.approx(design.best_worst) and np.all(np.diff(values) >= 0)
    grid = {float(v): k for k, v in enumerate(design.z_grid)}
    for (a, b), value in zip(z, values, strict=True):
        assert design.worst[grid[a], grid[b]] == value and design.status[grid[a], grid[b]] == 0
    assert best_placements(design, 2)[0].shape == (2, 2)


def test_ranking_with_friction_picks_the_least_expected_resting_target(preset, design):
    """The design's best placements, each with its resting target functions (the same as
    resting_targets' at that placement: the same starts), the best the least expected."""
    ranking = rank_with_friction(preset, design, CASE, 0.03, candidates=3, runs=2, seed=1)
    assert isinstance(ranking, FrictionRanking) and ranking.candidates.shape == (3, 2)
    expected = [r.expected_resting_target for r in ranking.resting]
    assert ranking.best == int(np.argmin(expected))
    again = resting_targets(preset, ranking.candidates[2], CASE, 0.03, runs=2, seed=1)
    np.testing.assert_array_equal(again.mean_target, ranking.resting[2].mean_target)
    out = ranking.to_dict()
    assert set(out) == set(FrictionRanking.FIELDS)
    assert out["best_z"] == [float(v) for v in ranking.candidates[ranking.best]]
    assert out["same_as_design"] == (ranking.best == 0)
    assert out["best_expected_resting_target"] == pytest.approx(min(expected))
    json.dumps(out)
    table = ranking.columns()
    np.testing.assert_allclose(table["expected_resting_target"], expected)
    with pytest.raises(ParameterError, match="candidates must be"):
        rank_with_friction(preset, design, CASE, 0.03, candidates=0)
    with pytest.raises(ParameterError, match="at most"):
        rank_with_friction(preset, design, CASE, 0.03, candidates=20, runs=10_000)


def test_the_command_line(capsys):
    """``design-placement --mu`` ranks the best placements again by their resting target
    functions; ``--rest-runs`` or ``--rest-candidates`` alone is refused in one line."""
    assert main(["design-placement", "--grid", "0.5:1.5:3", "--unbalance-z", "0.9",
                 "--unbalance-mass", "0.3", "--cases", "1", "--mu", "0.01", "--rest-runs",
                 "2", "--rest-candidates", "2", "--workers", "1", "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    friction = out["with_friction"]
    assert friction["candidates"][0]["z"] == out["best_z"] and len(friction["candidates"]) == 2
    assert friction["with_friction"]["runs"] == 2
    assert friction["best_z"] in [c["z"] for c in friction["candidates"]]
    assert np.isfinite(friction["best_expected_resting_target"])
    assert main(["design-placement", "--grid", "0.5:1.5:3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["with_friction"] is None
    assert main(["design-placement", "--mu", "0.01", "--rest-candidates", "50"]) == 2  # at once
    assert capsys.readouterr().err.strip() == (
        "autobalancer: error: --rest-candidates must be from 1 to 20, an integer (got 50)"
    )
    for option in ("--rest-runs", "--rest-candidates"):
        assert main(["design-placement", option, "2"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [
            f"autobalancer: error: {option} needs --mu (the friction of the stick-slip runs)"
        ]
