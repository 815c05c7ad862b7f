"""The presets: one default per model, with the views the plots start from."""

import math

import pytest

from autobalancer.errors import PresetError
from autobalancer.export import FIGURES, map_speeds
from autobalancer.presets import DEFAULTS, MODELS, load, parse, views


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


def test_a_bad_preset_file_says_what_is_wrong():
    with pytest.raises(PresetError, match="no \\[parameters\\] table"):
        parse('model = "friction"\n', "x")
    with pytest.raises(PresetError, match="must set model"):
        parse('model = "rotor"\n[parameters]\n', "x")
