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


def _api(name):
    import autobalancer as ab

    package, function = name.split(".")
    return getattr(getattr(ab, package), function)


@pytest.mark.parametrize(
    ("function", "args", "kwargs", "fragment"),
    [
        # arguments of the analyses are checked as the parameters are (issue 17's fuzz:
        # each was a TypeError, a ValueError of NumPy, an OverflowError or a LinAlgError)
        ("friction.random_runs", ("x", 0), {"t_max": 0.1}, "runs must be from 1 to 1e+06"),
        ("friction.random_runs", (1, -1), {"t_max": 0.1}, "seed must be from 0 to"),
        # None is the default (from the rotor), a string is refused
        ("friction.random_runs", (1, 0), {"t_max": "120"}, "t_max must be a finite number > 0"),
        ("friction.compare_startup", (), {"runs": 1, "final_ramp": None}, "final_ramp must be"),
        ("friction.compare_startup", (), {"runs": 2, "seed": -1}, "seed must be from 0 to"),
        ("friction.compare_startup", (), {"runs": 1, "settle_after": 1e308}, "settle_after"),
        ("friction.identify_friction", (math.nan, 1e308), {}, "omega_dot_slip must be a finite"),
        ("friction.identify_friction", (0.0, None), {}, "omega_slip must be a number"),
        ("shaft.deflected_shape", (), {"points": "x"}, "points must be from 2 to 5001"),
        ("friction.equilibrium_set_map", ("x",), {}, "grid must be between 2 and 8192 points"),
        ("friction.set_fraction_sweep", (), {"omega": "x"}, "omega must be a list of numbers"),
        ("shaft.mode_shapes", (), {"modes": 2.5}, "modes must be from 1 to 20, an integer"),
        ("shaft.find_equilibria", (), {"balls": None}, "balls must be True or False"),
        ("shaft.stability", ([5e-324],), {}, "drive speeds must be > 0 rad/s, from 1e-50"),
        ("shaft.stability_map", ([100.0], [math.nan]), {}, "ball drags must be >= 0"),
        ("shaft.stability_map", ([100.0], [1e308]), {}, "at most 1e50 N m s"),
    ],
)
def test_an_analysis_refuses_a_bad_argument_in_one_line(function, args, kwargs, fragment):
    model = "flexible-shaft" if function.startswith("shaft.") else "cd-drive"
    with pytest.raises(ParameterError) as raised:
        _api(function)(load(model).params, *args, **kwargs)
    message = str(raised.value)
    assert fragment in message and "\n" not in message, message


def test_a_non_finite_result_is_an_error_naming_its_key():
    """A NaN or infinity is an error in to_dict() (and so in every command's output)
    except under the keys a result names in MISSING (issue 17: null for a number)."""
    import numpy as np

    from autobalancer.errors import NonFiniteError
    from autobalancer.friction.identification import FrictionEstimate
    from autobalancer.results import non_finite
    from autobalancer.shaft.branch import StabilitySweep

    with pytest.raises(NonFiniteError, match="the result 'mu' is not a finite number"):
        FrictionEstimate(math.inf, 1.0, 1.0).to_dict()
    sweep = StabilitySweep(
        omega=np.array([1.0, 2.0]),
        max_real_eigenvalue=np.array([-1.0, np.nan]),  # no balanced state: missing
        stable=np.array([True, False]),
        natural_frequency=3.0,
    )
    assert sweep.to_dict()["max_real_eigenvalue"] == [-1.0, None]
    assert sweep.to_dict()["operating_speed"] is None
    bad = StabilitySweep(sweep.omega, sweep.max_real_eigenvalue, sweep.stable, math.nan)
    with pytest.raises(NonFiniteError, match="'natural_frequency'"):
        bad.to_dict()
    nested = {"runs": [{"settle_time": math.nan, "amplitude": 1.0}], "x": [1.0, math.inf]}
    assert non_finite(nested, frozenset({"runs.settle_time", "x"})) is None
    assert non_finite(nested, frozenset({"runs.settle*"})) == "x"
    assert non_finite(nested, frozenset({"x"})) == "runs.settle_time"


def test_a_balancing_problem_singular_in_floating_point_is_no_crash():
    """Parameters 1e40 apart in scale: the linear balancing problem is singular in
    floating point; its solution is missing there (Newton's method starts elsewhere), not
    a LinAlgError (issue 17's fuzz)."""
    from autobalancer.shaft.shapes import deflected_shape

    params = load("flexible-shaft").params.replace(
        balancer_eccentricity=1.4e47, disk_diametral_inertia=1e40
    )
    shape = deflected_shape(params, points=2).to_dict()
    assert all(math.isfinite(w) for w in shape["whirl"] + shape["whirl_without"])


def test_an_undamped_table_at_its_natural_frequency_is_no_crash():
    """support_damping = 0: the critical-speed scan meets the undamped resonance, where
    the receptance divided by zero (issue 17's fuzz); there is no bounded unbalanced
    equilibrium there, and the analysis goes on."""
    from autobalancer.friction.viscous import analyse_viscous

    params = load("cd-drive").params.replace(support_damping=0.0)
    result = analyse_viscous(params).to_dict()
    assert result["equilibria"] and result["omega_d"] > 0
    resonant = params.replace(omega=math.sqrt(params.support_stiffness / params.total_mass))
    kinds = {e["kind"] for e in analyse_viscous(resonant).to_dict()["equilibria"]}
    assert kinds == {"balanced"}


def test_simulate_refuses_a_time_or_a_spectral_radius_that_is_not_a_number():
    from autobalancer.shaft.response import simulate

    params = load("flexible-shaft").params
    with pytest.raises(ParameterError, match="sample must be a time > 0 s"):
        simulate(params, 0.002, sample="x")
    with pytest.raises(ParameterError, match="rho_inf must be between 0 and 1"):
        simulate(params, 0.002, rho_inf="x")


def test_a_stick_slip_step_that_divides_by_zero_is_one_clear_error():
    """Ω = 2164 rad/s with dt = 1e-3 s from the symmetric start: the compiled step met an
    exact zero and numba raised a ZeroDivisionError (issue 17's fuzz, friction-basins)."""
    import numpy as np

    from autobalancer.errors import ConvergenceError
    from autobalancer.friction.simulation import simulate

    params = load("cd-drive").params.replace(omega=2164.0)
    q0 = np.zeros((1, 4))
    with pytest.raises(ConvergenceError, match=r"divided by zero by t = 0\.002 s"):
        simulate(params, q0, np.zeros_like(q0), t_max=0.05, dt=1e-3)


def test_a_mass_matrix_singular_in_floating_point_is_one_clear_error():
    """A balancer disk of radius 1.2e11 m beside 1 kg supports: its inertia is 1e23 times
    theirs, and the Cholesky factor of the mass matrix failed (issue 17's fuzz)."""
    from autobalancer.shaft.modal import frequencies

    params = load("flexible-shaft").params.replace(ball_mass=1.02, balancer_radius=1.2e11)
    with pytest.raises(ParameterError, match="mass matrix is not positive definite"):
        frequencies(params)
