"""The presets: one default per model, with the views the plots start from."""

import math

import pytest

from autobalancer.errors import PresetError
from autobalancer.export import FIGURES, map_speeds
from autobalancer.presets import DEFAULTS, MODELS, load, parse, shaft_drags, views


def test_every_model_has_a_default_preset_of_that_model():
    assert set(DEFAULTS) == set(MODELS)
    for model, name in DEFAULTS.items():
        assert load(name).model == model


def test_the_views_are_valid_ranges_and_numbers():
    for model in DEFAULTS:
        table = views(model)
        assert table
        for key, value in table.items():
            if isinstance(value, tuple):
                start, stop, count = value
                assert math.isfinite(start) and start < stop and count >= 2, key
            else:
                assert value > 0, key
    start, stop, count = map_speeds()
    assert (start, stop) == views("flexible-shaft")["speeds"][:2] and count >= 2


def test_the_exported_figures_start_from_the_views():
    shaft, friction = views("flexible-shaft"), views("friction")
    assert FIGURES["shaft-stability"].options["omega_range"] == shaft["speeds"]
    assert FIGURES["shaft-stability-map"].options["damping_range"] == shaft["map_dampings"]
    assert FIGURES["shaft-response"].options["t_end"] == shaft["t_end"]
    assert FIGURES["set-vs-mu"].options["mu_range"] == friction["mu_sweep"]
    assert FIGURES["equilibrium-set"].options["grid"] == friction["grid"]


def test_the_drags_of_a_stability_map_follow_the_rotor():
    """Paper 000's rotor keeps the paper's 0-10 N m s; the same rotor in other units (kg x
    10^3, m x 10^-2, s x 10: N m s x 10^-2) gets the same range in those units; a rotor
    with much lighter balls (ROSS's example) gets a range that holds its own drag and is
    not 99 % beyond it."""
    from rotor_family import scaled

    paper = load("flexible-shaft").params
    assert shaft_drags(paper) == views("flexible-shaft")["map_dampings"]
    other = scaled(paper, mass=1e3, length=1e-2, time=10.0)
    start, stop, count = shaft_drags(other)
    assert (start, count) == (0.0, 40) and stop == pytest.approx(10.0 * 1e3 * 1e-4 / 10.0)
    ross = load("ross-example").params
    start, stop, _ = shaft_drags(ross)
    assert start == 0.0 and 1.25 * ross.ball_damping[0] <= stop < 0.1 * 10.0
    heavy = ross.replace(ball_damping=5.0)  # beyond the nondimensional range: still shown
    assert shaft_drags(heavy)[1] == pytest.approx(6.25)


def test_a_bad_preset_file_says_what_is_wrong():
    with pytest.raises(PresetError, match="no \\[parameters\\] table"):
        parse('model = "friction"\n', "x")
    with pytest.raises(PresetError, match="must set model"):
        parse('model = "rotor"\n[parameters]\n', "x")


# -- preset files ------------------------------------------------------------------------


@pytest.mark.parametrize("model", sorted(DEFAULTS))
def test_a_preset_file_loads_back_exactly_what_was_written(model, tmp_path):
    """to_toml (the dashboard's download) then load(PATH): the same parameters, to the bit,
    also for values that are not round in decimal and for changed counts."""
    params = load(DEFAULTS[model]).params
    changes = {"omega": 123.456789012345678}
    if model == "flexible-shaft":
        changes |= {"balancers": 3, "balancer_z": [0.3, 1.1 / 3, 1.7], "ball_mass": 1 / 3}
    else:
        changes |= {"mu": [1 / 3 * 1e-2, 2.5e-3]}
    for p in (params, params.replace(**changes)):
        path = tmp_path / "mine.toml"
        path.write_text(p.to_toml("my rotor"), encoding="utf-8")
        preset = load(path)
        assert preset.params == p and preset.title == "my rotor" and preset.name == str(path)
        assert load(str(path)).params == p


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'model = "flexible-shaft"\n[parameters]\nomega = 300.0\nshaft_length = -1\n',
            "line 4: parameter 'shaft_length' must be > 0 m",
        ),
        (
            'model = "friction"\ntitle = "t"\n\n[parameters]\nmu = "abc"\n',
            "line 5: parameter 'mu' must be a number",
        ),
        (
            'model = "friction"\n[paramters]\nmu = 0.001\n',
            "line 2: unknown key or table 'paramters'",
        ),
        ('model = "friction"\ncolour = 3\n[parameters]\n', "line 2: unknown key or table 'colour'"),
        ('model = "rotor"\n[parameters]\n', "line 1 must set model"),
        ('model = "friction"\n[parameters]\nmu = 0.001\nomega = 3 00\n', "at line 4"),
        ('model = "friction"\n[parameters]\nspeed = 1\n', "unknown parameter 'speed'"),
    ],
)
def test_a_bad_preset_file_names_the_key_and_its_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(PresetError) as info:
        load(path)
    assert message in str(info.value) and str(path) in str(info.value)
    assert "\n" not in str(info.value)


def test_a_missing_or_unreadable_preset_file_is_a_clear_error(tmp_path):
    with pytest.raises(PresetError, match=r"cannot read preset file .*No such file"):
        load(tmp_path / "none.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00model")
    with pytest.raises(PresetError, match="not UTF-8 text"):
        load(binary)
    with pytest.raises(PresetError, match=r"or a file: PATH\.toml"):
        load("no-such-preset")
