"""Parameters and presets: validation, overrides, round trips, clear errors."""

import math

import pytest

from autobalancer.cli import main
from autobalancer.errors import ParameterError, PresetError
from autobalancer.friction.params import FrictionParams
from autobalancer.parameters import MAGNITUDE
from autobalancer.presets import available, load, parse
from autobalancer.shaft.params import ShaftParams


def test_presets_listed_and_valid():
    assert {"cd-drive", "flexible-shaft"} <= set(available())
    assert isinstance(load("cd-drive").params, FrictionParams)
    shaft = load("flexible-shaft")
    assert isinstance(shaft.params, ShaftParams)
    assert shaft.params.support_stiffness == (5.0e4, 5.0e4)  # "50 N mm" read as 50 N/mm
    assert shaft.extra["initial"]["phi12"] == pytest.approx(math.pi)


def test_cd_drive_is_table_1(cd_drive):
    p = cd_drive
    assert (p.table_mass, p.support_stiffness, p.support_damping) == (0.324, 1.07e4, 1.28)
    assert (p.unbalance_mass, p.unbalance_eccentricity, p.race_radius) == (5.6e-4, 3.7e-3, 1.15e-2)
    assert p.ball_mass == (1.4e-4, 1.4e-4) and p.ball_diameter == (3e-3, 3e-3)
    assert p.total_mass == pytest.approx(0.324 + 5.6e-4 + 2.8e-4)


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("table_mass", 0.0, "'table_mass' must be > 0 kg"),
        ("table_mass", -1.0, "'table_mass' must be > 0 kg"),
        ("ball_mass", -1e-4, "'ball_mass' must be > 0 kg"),
        ("mu", -0.1, "'mu' must be >= 0"),
        ("support_stiffness", 0.0, "'support_stiffness' must be > 0 N/m"),
        ("omega", math.nan, "'omega' must be > 0 rad/s"),
        ("omega", math.inf, "'omega'"),
        ("balls", 2.5, "an integer"),
        ("support_damping", "abc", "'support_damping' must be a number"),
    ],
)
def test_non_physical_values_name_parameter_and_range(name, value, fragment):
    with pytest.raises(ParameterError, match=None) as info:
        FrictionParams().replace(**{name: value})
    assert fragment in str(info.value)


@pytest.mark.parametrize(
    "argv",
    [
        ["friction-set", "--set", "support_stiffness=1e-320"],
        ["friction-set", "--set", "unbalance_eccentricity=1e308", "--json"],
        ["frequencies", "--set", "balancer_radius=1e308"],
        ["frequencies", "--set", "ball_mass=1.7976931348623157e308"],
        ["equilibria", "--set", "support_mass=1e308"],
        ["stability", "--omega", "50:50:1", "--set", "balancer_mass=1e308"],
        ["stability", "--omega", "1e308:1e308:3"],
        ["campbell", "--omega", "1:1e60:3"],
    ],
)
def test_magnitudes_that_would_overflow_are_refused_in_one_line(argv, capsys):
    """Each value in its range, but beyond 1e50 (or below 1e-50) in size: products of a
    few of them overflowed (issue 17's fuzz: OverflowError, LinAlgError, null in JSON)."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1e50" in err


def test_the_magnitude_window_is_wide_for_any_rotor():
    """Gram-scale rigs to tonne-scale machines are far inside it; zero stays allowed."""
    ShaftParams(support_stiffness=1e12, youngs_modulus=1e15, balancer_eccentricity=1e-9)
    ShaftParams(unbalance_angle=0.0, balancer_eccentricity=0.0)
    assert MAGNITUDE == 1e50


def test_balls_that_do_not_fit_the_race():
    with pytest.raises(ParameterError, match="do not fit the race"):
        FrictionParams(ball_diameter=0.02)
    with pytest.raises(ParameterError, match="do not fit the race"):
        FrictionParams(balls=30)  # 30 balls of 3 mm on an 11.5 mm circle overlap


def test_per_item_broadcast_and_count():
    p = FrictionParams(balls=3, mu=0.01)
    assert p.mu == (0.01, 0.01, 0.01)
    assert p.ball_mass == (1.4e-4,) * 3  # uniform values follow the ball count
    with pytest.raises(ParameterError, match="needs one value or 3 values"):
        FrictionParams(balls=3, mu=(0.01, 0.02))
    assert FrictionParams().replace(balls=4).ball_diameter == (3e-3,) * 4


def test_assignments_override_by_name():
    p = FrictionParams().with_assignments(["omega=300", "mu=0.01,0.02", "support_damping=2"])
    assert p.omega == 300.0 and p.mu == (0.01, 0.02) and p.support_damping == 2.0
    with pytest.raises(ParameterError, match="unknown parameter 'nope'"):
        FrictionParams().with_assignments(["nope=1"])
    with pytest.raises(ParameterError, match="KEY=VALUE"):
        FrictionParams().with_assignments(["omega"])


def test_toml_round_trip():
    p = FrictionParams().replace(mu=(0.01, 0.02), omega=123.0)
    again = parse(p.to_toml("x")).params
    assert again == p and hash(again) == hash(p)


def test_bad_presets_give_clear_errors():
    with pytest.raises(PresetError, match="unknown preset 'nope'; available: cd-drive"):
        load("nope")
    with pytest.raises(PresetError, match="not valid TOML"):
        parse("model = = 1")
    with pytest.raises(PresetError, match="must set model"):
        parse('model = "other"\n[parameters]\n')
    with pytest.raises(PresetError, match=r"no \[parameters\] table"):
        parse('model = "friction"\n')
    with pytest.raises(PresetError, match="'table_mass' must be > 0"):
        parse('model = "friction"\n[parameters]\ntable_mass = -1\n')


def test_shaft_balancer_off_the_shaft_is_an_error():
    with pytest.raises(ParameterError, match="must lie on the shaft"):
        ShaftParams(balancer_z=(0.5, 2.5))
    with pytest.raises(ParameterError, match="'balancer_z' must be >= 0"):
        ShaftParams(balancer_z=(-0.1, 1.0))
    assert ShaftParams().replace(balancers=0).balancer_z == ()


@pytest.mark.parametrize(
    ("model", "preset"), [(FrictionParams, "cd-drive"), (ShaftParams, "flexible-shaft")]
)
def test_every_parameter_has_a_label_and_soft_bounds_inside_its_range(model, preset):
    """What an input needs (symbol, label, soft bounds) is declared with each parameter:
    a slider's range lies inside the values validation admits and holds the preset's."""
    params = load(preset).params
    for name, spec in model.specs().items():
        assert spec.label.strip() and spec.description.strip(), name
        if spec.soft is None:
            continue
        low, high = spec.soft
        assert low < high and spec.admits(low) and spec.admits(high), name
        value = getattr(params, name)
        for v in value if isinstance(value, tuple) else (value,):
            assert low <= v <= high, (name, v)
