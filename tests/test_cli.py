"""The command line: contracts of the JSON output, CSV files and one-line errors."""

import csv
import json
import math
import subprocess
import sys

import pytest

from autobalancer.cli import main


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # exactly one JSON object
    return json.loads(out)


def run_process(*argv):
    return subprocess.run(
        [sys.executable, "-m", "autobalancer.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_presets(capsys):
    names = {p["name"] for p in run_json(capsys, "presets")["presets"]}
    assert {"cd-drive", "flexible-shaft"} <= names


def test_friction_set_contract_and_csv(capsys, tmp_path):
    target = tmp_path / "set.csv"
    out = run_json(capsys, "friction-set", "--grid", "32", "--out", str(target))
    for key in (
        "omega_d",
        "amplitude_without_abb",
        "fraction_in_set",
        "fraction_worse_than_without",
    ):
        assert isinstance(out[key], float)
    assert out["omega_d"] == pytest.approx(181.5, abs=0.1)
    with target.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["beta1", "beta2", "in_set", "amplitude"]
    assert len(rows) == 32 * 32
    in_set = sum(int(r["in_set"]) for r in rows) / len(rows)
    assert in_set == pytest.approx(out["fraction_in_set"])
    assert all(0 <= float(r["beta1"]) < 2 * math.pi for r in rows)


def test_set_overrides_reach_the_model(capsys):
    full = run_json(capsys, "friction-set", "--grid", "64", "--set", "mu=3.5e-3")
    assert full["fraction_in_set"] == 1.0
    near = run_json(capsys, "friction-set", "--grid", "64", "--set", "omega=181")
    assert near["fraction_in_set"] < 0.2


def test_friction_sweep(capsys, tmp_path):
    out = run_json(capsys, "friction-sweep", "--omega", "150:250:5", "--grid", "64")
    assert out["omega"] == [150.0, 175.0, 200.0, 225.0, 250.0]
    assert min(out["fraction_in_set"]) == out["fraction_in_set"][1]  # 175 rad/s: near resonance
    out = run_json(capsys, "friction-sweep", "--mu", "0:0.004:3", "--grid", "64")
    assert out["fraction_in_set"][0] == 0.0 and out["fraction_in_set"][-1] == 1.0


def test_friction_equilibria_contract(capsys):
    out = run_json(capsys, "friction-equilibria")
    kinds = [e["kind"] for e in out["equilibria"]]
    assert kinds.count("balanced") == 2 and "unbalanced" in kinds
    for e in out["equilibria"]:
        assert {"beta1", "beta2", "amplitude", "stable", "max_real_eigenvalue"} <= set(e)
        assert isinstance(e["stable"], bool)
        assert e["stable"] == (e["max_real_eigenvalue"] < 0)
    assert 181.5 < out["critical_speed"] < 190


def test_friction_sim_contract_and_reproducibility(capsys, tmp_path):
    argv = ("friction-sim", "--runs", "4", "--seed", "7", "--t-max", "1.0", "--workers", "1")
    a = run_json(capsys, *argv, "--out", str(tmp_path / "runs.csv"))
    b = run_json(capsys, *argv)
    assert a["runs"] == b["runs"] and len(a["runs"]) == 4
    assert a["t_max"] == 1.0
    outcomes = a["fraction_settled"] + a["fraction_rolling"] + a["fraction_slow"]
    assert outcomes == pytest.approx(1.0)
    for key in ("settle_time_median", "settle_time_p90", "settle_time_max"):
        assert a[key] is None or 0 < a[key] <= 1.0
    for run in a["runs"]:
        assert {"beta1", "beta2", "amplitude", "settled"} <= set(run)
        assert 0 <= run["beta1"] < 2 * math.pi and 0 <= run["beta2"] < 2 * math.pi
        assert isinstance(run["settled"], bool)
    assert (tmp_path / "runs.csv").read_text().startswith("beta1,beta2,amplitude,settled")


def test_friction_identify(capsys):
    out = run_json(
        capsys, "friction-identify", "--omega-dot-slip", "28.89", "--omega-slip", "30.2087"
    )
    assert out["mu"] == pytest.approx(0.03, rel=1e-3)


@pytest.mark.parametrize(
    "argv",
    [
        ("friction-set", "--set", "mu=-1"),
        ("friction-set", "--set", "table_mass=0"),
        ("friction-set", "--set", "omega=nan"),
        ("friction-set", "--set", "unknown=1"),
        ("friction-set", "--set", "ball_diameter=0.05"),
        ("friction-set", "--preset", "nope"),
        ("friction-set", "--preset", "flexible-shaft"),
        ("friction-set", "--grid", "zero"),
        ("friction-sim", "--runs", "0"),
        ("friction-sweep", "--omega", "1:2"),
        ("friction-sweep", "--omega", "1:2:3", "--mu", "0:1:2"),
        ("friction-sweep", "--omega", "-5:10:3"),
        ("friction-sim", "--runs", "2", "--t-max", "0.01", "--out", "/nonexistent/dir/x.csv"),
        ("friction-sim", "--t-max", "0"),
        ("friction-sim", "--t-max", "inf"),
        ("friction-sim", "--runs", "1", "--t-max", "1e-4"),
        ("friction-sim", "--t-end", "10"),
        ("no-such-command",),
    ],
)
def test_bad_input_is_one_line_and_nonzero(argv):
    proc = run_process(*argv)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "error" in lines[0]
    assert proc.stdout == ""


def test_help_is_fast_and_lists_commands():
    proc = run_process("--help")
    assert proc.returncode == 0
    for name in ("friction-set", "friction-equilibria", "friction-sim", "presets", "serve"):
        assert name in proc.stdout


def test_cli_does_not_import_the_dashboard():
    code = (
        "import sys; from autobalancer.cli import main; main(['presets']); "
        "heavy = {'panel', 'bokeh', 'holoviews', 'scipy'} & set(sys.modules); "
        "assert not heavy, heavy"
    )
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def test_frequencies_contract(capsys):
    out = run_json(capsys, "frequencies")
    w = out["natural_frequencies"]
    assert w == sorted(w) and 45 < w[0] < 60
    moved = run_json(capsys, "frequencies", "--set", "balancer_z=0.2,1.8")
    assert moved["natural_frequencies"] != w


def test_simulate_contract(capsys, tmp_path):
    target = tmp_path / "response.csv"
    out = run_json(capsys, "simulate", "--t-end", "0.05", "--out", str(target))
    assert set(out["converged"]["amplitudes"]) == {"rs1", "rs2", "rb1", "rb2", "rim1"}
    assert len(out["converged"]["ball_angles"]) == 2
    assert isinstance(out["settled"], bool) and out["target_function_mm2"] > 0
    header = target.read_text().splitlines()[0]
    stations = ("rs1", "rs2", "rb1", "rb2", "rim1")
    extremes = [f"{k}_{e}" for k in stations for e in ("min", "max")]
    assert header.split(",") == ["t", *stations, "phi11", "phi12", "phi21", "phi22", *extremes]
    rows = list(csv.DictReader(target.read_text().splitlines()))
    assert all(float(r["rb1_min"]) <= float(r["rb1"]) <= float(r["rb1_max"]) for r in rows)
    assert len(target.read_text().splitlines()) == 1 + 251  # a sample every 0.2 ms


def test_simulate_run_up_and_bad_ramp(capsys):
    out = run_json(capsys, "simulate", "--t-end", "0.02", "--ramp", "0:0.01", "--sample", "1e-3")
    assert out["profile"] == {"times": [0.0, 0.01], "speeds": [0.0, 300.0]}
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--t-end", "0.02", "--ramp", "0:-1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1:]
    assert len(err) == 1 and "OMEGA0:DURATION" in err[0]


LAB_RIG = [
    *("--set", "omega=350", "--set", "youngs_modulus=1e12", "--set", "shaft_length=0.4"),
    *("--set", "support_mass=0.8", "--set", "support_stiffness=8e4"),
    *("--set", "support_damping=15", "--set", "balancer_z=0.1,0.3", "--set", "balancer_mass=3"),
    *("--set", "balancer_radius=0.05", "--set", "balancer_eccentricity=0"),
    *("--set", "race_radius=0.04", "--set", "ball_mass=0.0015", "--set", "ball_damping=4e-6"),
    *("--set", "unbalances=2", "--set", "unbalance_z=0.2,0.35"),
    *("--set", "unbalance_mass=0.0004,0.0007", "--set", "unbalance_eccentricity=0.04,0.04"),
    *("--set", "unbalance_angle=0,2.0"),
]


def test_equilibria_of_a_laboratory_rig_on_a_stiff_shaft(capsys):
    """Issue 12's rotor: a time response (40 s, docs/shaft-model.md) settles at station
    whirls of about 1e-8 m with the balls at about 65.8/-126.3 and -4.1/-152.6 degrees;
    `equilibria` must report that state, balanced and stable, with the stiff bending
    modes' undecidable real parts named in a warning, and no equilibrium without balls
    may be called stable with a growing mode."""
    out = run_json(capsys, "equilibria", "--preset", "flexible-shaft", *LAB_RIG)
    assert out["no_balance_reason"] is None
    balanced = out["equilibria"][0]
    assert balanced["kind"] == "balanced" and balanced["stable"]
    angles = [sorted(round(math.degrees(a), 1) for a in plane) for plane in balanced["ball_angles"]]
    assert angles == [[-126.3, 65.8], [-152.6, -4.1]]
    assert max(balanced["amplitudes"].values()) < 2e-8
    assert "undamped to within round-off" in balanced["warning"]
    assert balanced["max_real_eigenvalue"] < 0
    bare = run_json(
        capsys,
        "equilibria",
        "--preset",
        "flexible-shaft",
        *LAB_RIG,
        "--no-balls",
        "--set",
        "omega=100",
    )
    for e in bare["equilibria"]:
        assert e["stable"] == (e["max_real_eigenvalue"] < 0)


def test_a_preset_file_gives_the_results_of_the_same_parameters(capsys, tmp_path):
    """--preset PATH.toml (a file the dashboard downloads) against --set on the default
    preset: the same results; a bad file: one line naming the key and its line."""
    from autobalancer.presets import load

    changed = load("flexible-shaft").params.replace(ball_damping=5.0, balancer_z=[0.4, 1.3])
    path = tmp_path / "rotor.toml"
    path.write_text(changed.to_toml("mine"), encoding="utf-8")
    args = ("stability", "--omega", "100:300:5")
    from_file = run_json(capsys, *args, "--preset", str(path))
    overrides = ("--set", "ball_damping=5", "--set", "balancer_z=0.4,1.3")
    assert from_file == run_json(capsys, *args, *overrides)
    text = changed.to_toml().replace("ball_damping = [5.0, 5.0]", "ball_damping = [5.0, -5.0]")
    path.write_text(text)
    number = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("ball_damping"))
    done = run_process("frequencies", "--preset", str(path))
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.strip().splitlines()
    assert f"line {number}: parameter 'ball_damping' must be >= 0" in line, line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("friction-sim", "--runs", "1", "--seed", "-1"), "expected an integer from 0 to 2^32 - 1"),
        (
            ("friction-identify", "--omega-dot-slip", "1", "--omega-slip", "1e-300"),
            "gives no finite friction coefficient",
        ),
        (("campbell", "--omega", "1e308:1e308:2"), "at most 1e50 rad/s"),
        (("campbell", "--omega", "10:20:3", "--balls", "held"), "invalid choice: 'held'"),
        (("mode-shapes", "--points", "1"), "points must be from 2 to 5001"),
        (("mode-shapes", "--modes", "50"), "modes must be from 1 to 20"),
        (
            ("mode-shapes", "--balls", "free", "--set", "ball_mass=1e-3"),
            "no balanced state at ω = 300 rad/s",
        ),
        (("deflected-shape", "--points", "0"), "expected an integer >= 1, got 0"),
        # the step options, checked together (issue 17: OverflowError, ZeroDivisionError,
        # a numba TypingError, 3.7 GB and a MemoryError)
        (("simulate", "--t-end", "1e308"), "at most 1e+08 steps"),
        (("simulate", "--t-end", "0.01", "--sample", "1e308"), "must not exceed t_end"),
        (("simulate", "--t-end", "1e-300"), "must not exceed t_end"),
        (("simulate", "--t-end", "0.01", "--h", "1e-300"), "at most 1e+08 steps"),
        (("simulate", "--t-end", "1e30"), "2e+06 samples"),
        (("friction-sim", "--runs", "1", "--dt", "5e-324"), "a run takes at most 1e+08"),
        (("friction-sim", "--runs", "1000000000000"), "runs must be from 1 to 1e+06"),
        (("friction-startup", "--runs", "1000000000000"), "runs must be from 1 to 1e+06"),
    ],
)
def test_values_that_would_overflow_or_reach_numpy_are_one_clear_line(argv, message):
    done = run_process(*argv)
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.strip().splitlines()
    assert message in line, line


def test_presets_writes_its_table_with_out(tmp_path, capsys):
    """``--out`` is not ignored (issue 17): the presets as a table, or one line where the
    file cannot be written."""
    out = tmp_path / "presets.csv"
    assert main(["presets", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["csv"] == str(out)
    lines = out.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "name,model,title" and any(line.startswith("cd-drive,") for line in lines)
    assert main(["presets", "--out", str(tmp_path / "missing" / "x.csv")]) == 2
    assert "cannot write" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["frequencies", "--set", "omega=a\nb"],
        ["frequencies", "--set", "nope" + "x" * 5000 + "=1"],
        ["stability", "--omega", "1:2:x\ny"],
    ],
)
def test_an_error_is_one_short_line_whatever_the_input(argv, capsys):
    """A newline or a huge input in an argument: still one line, at most 1500 characters
    (issue 17: two-line errors, and one of 137 KB)."""
    try:
        status = main(argv)
    except SystemExit as exit:  # argparse's errors end the program
        status = exit.code
    assert status == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) <= 1500 + len("autobalancer: error: \n") + 20


def test_a_step_larger_than_the_sample_interval_steps_by_the_sample():
    """``h`` beyond ``sample``: a step is a sample interval (it divided by zero), so the
    samples still come every ``sample`` s."""
    import numpy as np

    from autobalancer.presets import load
    from autobalancer.shaft.response import simulate

    response = simulate(load("flexible-shaft").params, 0.01, h=1e308)
    np.testing.assert_allclose(np.diff(response.t), 2e-4, rtol=1e-9)
    assert response.t.size == 51


def test_an_unexpected_exception_is_one_line_and_debug_shows_the_traceback(monkeypatch, capsys):
    """Any exception that is not an AutobalancerError (a bug, a missing check) is one line
    naming its type and exit status 1; ``--debug`` (before or after the command) prints
    the traceback instead (issue 17)."""
    import autobalancer.cli as cli

    def broken(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli, "cmd_presets", broken)
    assert main(["presets"]) == cli.EXIT_INTERNAL == 1
    err = capsys.readouterr().err
    assert err == (
        "autobalancer: error: internal error: ZeroDivisionError: float division by zero "
        "(run with --debug for the traceback)\n"
    )
    for argv in (["--debug", "presets"], ["presets", "--debug"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.startswith("Traceback") and "ZeroDivisionError" in err, err
    monkeypatch.undo()
    assert main(["--debug", "presets", "--json"]) == 0  # no effect without an error
    assert json.loads(capsys.readouterr().out)["presets"]


def test_a_usage_error_starts_as_every_error_does():
    done = run_process("stability")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == (
        "autobalancer: error: stability: the following arguments are required: --omega\n"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # options a command does not use are refused, not ignored (issue 17)
        (("presets", "--set", "mu=1"), "unrecognized arguments: --set mu=1"),
        (("presets", "--preset", "cd-drive"), "unrecognized arguments: --preset"),
        (("export", "--list", "--figure", "startup"), "takes no --figure"),
        (("export", "--list", "--set", "grid=8"), "takes no --set"),
        (("export", "--figure", "startup", "--format", "png", "--out", "f.svg"), "contradicts"),
        (("friction-set", "--set", "balancer_z=0.5"), "unknown parameter 'balancer_z'"),
        (("frequencies", "--set", "table_mass=1"), "unknown parameter 'table_mass'"),
        (("friction-set", "--runs", "2"), "unrecognized arguments: --runs 2"),
        # an empty --out was ignored; a file that cannot be written was a traceback
        (("friction-set", "--grid", "4", "--out", ""), "--out needs a path"),
        (("figures", "--quick", "--out", ""), "--out needs a path"),
        # speeds whose square is 0 (a singular matrix) or overflows
        (("stability", "--omega", "5e-324:1e-320:2"), "at least 1e-50 and at most 1e50"),
    ],
)
def test_what_a_command_does_not_use_or_cannot_take_is_one_line(argv, message, capsys):
    try:
        status = main(list(argv))
    except SystemExit as exit:  # argparse's errors end the program
        status = exit.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("autobalancer: error: ") and message in line, line


def test_a_result_that_is_not_finite_is_an_error_not_null(monkeypatch, capsys):
    """A NaN where a result promises a number (an overflow) is one line and status 2,
    before any output or file (issue 17: ``amplitude_without_abb: null``)."""
    import autobalancer.cli as cli
    from autobalancer.friction.identification import FrictionEstimate

    monkeypatch.setattr(
        cli, "cmd_friction_identify", lambda args: FrictionEstimate(math.nan, 1.0, 1.0)
    )
    argv = ["friction-identify", "--omega-dot-slip", "1", "--omega-slip", "1", "--json"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("autobalancer: error: the result 'mu' is not a finite")


def test_an_overflowing_value_of_the_issue_is_refused_before_any_work():
    done = run_process("friction-set", "--set", "unbalance_eccentricity=1e308", "--json")
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.strip().splitlines()
    assert "parameter 'unbalance_eccentricity' must be >= 0 m" in line, line


def test_simulate_a_rotor_with_an_overhang_at_its_left_end(capsys):
    """Supports at 1 and 2 m leave the end z = 0 free: its deflection is condensed out of
    the massless shaft, and Table 2's initial state looked it up (issue 17's fuzz: a
    ValueError from tuple.index)."""
    out = run_json(
        capsys, "simulate", "--t-end", "0.01", "--sample", "1e-3", "--set", "support_z=1,2"
    )
    assert all(math.isfinite(a) for a in out["converged"]["amplitudes"].values())


def test_a_mass_matrix_singular_in_floating_point_is_one_line():
    """ω = 1 rad/s with an eccentricity of 2.6e16 m: the linearised mass matrix is
    singular in floating point (issue 17's fuzz, design-placement: a LinAlgError)."""
    done = run_process(
        "equilibria",
        "--set",
        "omega=1",
        "--set",
        "support_stiffness=1070",
        "--set",
        "unbalance_eccentricity=2.649e16",
        "--json",
    )
    assert done.returncode == 2 and done.stdout == ""
    (line,) = done.stderr.strip().splitlines()
    assert "linearised mass matrix is singular in floating point" in line, line


def test_a_reader_that_goes_away_ends_the_command_quietly():
    """`autobalancer ... | head`: the output's reader closes the pipe after one byte of the
    map's 170 kB of JSON; the command stops with 141 (128 + SIGPIPE) and no message, not an
    internal error."""
    import subprocess
    import sys

    big = [sys.executable, "-m", "autobalancer.cli", "stability-map", "--omega", "10:330:100"]
    proc = subprocess.Popen(
        [*big, "--damping", "0:10:60", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.read(1)
    proc.stdout.close()
    assert proc.wait(timeout=300) == 141
    assert proc.stderr.read() == b""
