"""Where friction leaves the balls of a placement (autobalancer.shaft.placement_friction): the
limit of small friction, the growth with friction, the result and the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autobalancer.cli import main
from autobalancer.errors import ParameterError
from autobalancer.presets import load
from autobalancer.shaft.placement import UnbalanceRange
from autobalancer.shaft.placement_friction import RestingTargets, resting_targets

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


def test_the_command_line(capsys):
    """``design-placement --mu`` adds the resting target functions at the best placement;
    ``--rest-runs`` alone is refused in one line."""
    assert main(["design-placement", "--grid", "0.5:1.5:3", "--unbalance-z", "0.9",
                 "--unbalance-mass", "0.3", "--cases", "1", "--mu", "0.01", "--rest-runs",
                 "2", "--workers", "1", "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    friction = out["with_friction"]
    assert friction["z"] == out["best_z"] and friction["runs"] == 2
    assert np.isfinite(friction["expected_resting_target"])
    assert main(["design-placement", "--grid", "0.5:1.5:3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["with_friction"] is None
    assert main(["design-placement", "--rest-runs", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "autobalancer: error: --rest-runs needs --mu (the friction of the stick-slip runs)"
    ]
