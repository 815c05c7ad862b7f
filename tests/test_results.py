"""The one result type: every analysis returns a Result whose dictionary, table, files and
figure agree with each other; the public API; core never imports the dashboard."""

from __future__ import annotations

import ast
import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import autobalancer as ab
from autobalancer.cli import main
from autobalancer.results import Result, jsonable, write_csv

CORE = Path(__file__).resolve().parents[1] / "core"


def _all_results() -> dict[str, Result]:
    """One small run of every analysis, on the presets (and the lab rotor for the shaft)."""
    shaft = ab.load("flexible-shaft").params
    cd = ab.load("cd-drive").params
    trajectory = ab.friction.simulate(
        cd, np.array([[1e-4, 0.0, 0.3, 2.0]]), np.zeros((1, 4)), t_max=0.05, record=0
    )
    return {
        "frequencies": ab.shaft.frequencies(shaft),
        "equilibria": ab.shaft.find_equilibria(shaft),
        "stability": ab.shaft.stability(shaft, np.linspace(60.0, 330.0, 5)),
        "campbell": ab.shaft.campbell(shaft, np.linspace(60.0, 330.0, 5), modes=4),
        "unbalance_response": ab.shaft.unbalance_response(shaft, np.linspace(60.0, 330.0, 5)),
        "mode_shapes": ab.shaft.mode_shapes(shaft, modes=3, points=21),
        "deflected_shape": ab.shaft.deflected_shape(shaft, points=21),
        "stability_map": ab.shaft.stability_map(
            shaft, np.linspace(60.0, 330.0, 4), np.array([0.0, 3.6, 10.0])
        ),
        "placement": ab.shaft.design_placement(shaft, z_grid=np.linspace(0.4, 1.6, 4)),
        "shaft_friction_set": ab.shaft.friction_set_map(shaft, 0.05, grid=16),
        "shaft_friction_fractions": ab.shaft.friction_set_fractions(shaft, 0.05, samples=1000),
        "shaft_stick_slip": ab.shaft.simulate_stick_slip(shaft, 0.05),
        "shaft_stick_slip_runs": ab.shaft.stick_slip_runs(shaft, 0.05, 2, 0),
        "resting_targets": ab.shaft.resting_targets(
            shaft, (1.0, 1.0), ab.shaft.UnbalanceRange(z=0.9, mass=0.3, cases=1), 0.01, runs=2
        ),
        "friction_ranking": ab.shaft.rank_with_friction(
            shaft,
            ab.shaft.design_placement(shaft, z_grid=np.linspace(0.4, 1.6, 4)),
            ab.shaft.UnbalanceRange(cases=2),
            0.03,
            candidates=2,
            runs=2,
        ),
        "simulate": ab.shaft.simulate(shaft, 0.01),
        "compare_responses": ab.shaft.compare_responses(shaft, 0.01),
        "simulate_to_rest": ab.shaft.simulate_to_rest(
            shaft.replace(balancers=1, balancer_z=1.0, unbalance_mass=0.5, support_damping=1e3)
        ),
        "equilibrium_set": ab.friction.equilibrium_set_map(cd, 32, covering=True),
        "set_sweep": ab.friction.set_fraction_sweep(cd, mu=np.array([1e-3, 3e-3]), grid=32),
        "viscous": ab.friction.analyse_viscous(cd),
        "runs": ab.friction.random_runs(cd, 3, 1, t_max=0.05),
        "basins": ab.friction.basin_map(cd, 4, t_max=0.5),
        "trajectory": trajectory.trajectory,
        "startup": ab.friction.compare_startup(
            cd, runs=2, spin_up=0.05, dwell=0.05, final_ramp=0.05, settle_after=0.05
        ),
        "identify": ab.friction.identify_friction(cd, 28.89, 30.2087),
    }


@pytest.fixture(scope="module")
def results() -> dict[str, Result]:
    return _all_results()


def _subclasses(cls: type) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        out |= {sub} | _subclasses(sub)
    return out


def test_every_result_type_is_covered_here(results):
    """A new result type must join :func:`_all_results` (so the checks below reach it)."""
    assert {type(r) for r in results.values()} == _subclasses(Result)


def test_to_dict_is_json_with_exactly_the_documented_keys(results):
    for name, result in results.items():
        data = result.to_dict()
        text = json.dumps(data, allow_nan=False)  # no NaN reaches JSON
        assert json.loads(text) == data, name
        schema = result.schema()
        assert set(data) <= set(schema["properties"]), name
        assert set(schema["required"]) <= set(data), name
        assert all(p["description"] for p in schema["properties"].values()), name


def test_the_table_the_csv_and_the_frame_agree(results, tmp_path):
    for name, result in results.items():
        table = result.columns()
        lengths = {
            len(np.asarray(c).ravel()) if not isinstance(c, list) else len(c)
            for c in table.values()
        }
        assert len(lengths) == 1, (name, lengths)
        path = result.save(tmp_path / f"{name}.csv")
        rows = list(csv.reader(path.open(encoding="utf-8")))
        assert rows[0] == list(table), name
        assert len(rows) == 1 + lengths.pop(), name
        frame = result.to_frame()
        assert list(frame.columns) == list(table), name
        for column, values in table.items():
            got = [row[rows[0].index(column)] for row in rows[1:]]
            numeric = np.asarray(values).dtype.kind in "biuf"
            if numeric:
                np.testing.assert_allclose(
                    np.array(got, dtype=float), np.asarray(values, float), rtol=1e-9, err_msg=name
                )
                np.testing.assert_allclose(
                    frame[column].to_numpy(float), np.asarray(values, float), rtol=0, err_msg=name
                )
            else:
                assert got == [str(v) for v in values], name
        assert result.to_csv() == path.read_text(encoding="utf-8"), name


def test_missing_values_are_nan_in_tables_and_null_in_json():
    """The balanced state does not exist with one ball per balancer: NaN in the arrays and
    the CSV, null in JSON, converted in one place."""
    params = ab.load("flexible-shaft").params.replace(balls_per_balancer=1)
    sweep = ab.shaft.stability(params, [100.0, 200.0])
    assert np.isnan(sweep.max_real_eigenvalue).all()
    assert sweep.to_dict()["max_real_eigenvalue"] == [None, None]
    assert sweep.to_csv().splitlines()[1:] == ["100,nan,0", "200,nan,0"]
    assert jsonable({"a": (np.float64("nan"), np.int64(3), np.bool_(True))}) == {
        "a": [None, 3, True]
    }


def test_the_cli_prints_the_results_dictionary(tmp_path, capsys):
    params = ab.load("flexible-shaft").params
    for argv, expected in (
        (["frequencies"], ab.shaft.frequencies(params).to_dict()),
        (
            ["stability", "--omega", "100:300:3"],
            ab.shaft.stability(params, [100.0, 200.0, 300.0]).to_dict(),
        ),
        (
            ["campbell", "--omega", "100:300:3", "--modes", "4"],
            ab.shaft.campbell(params, [100.0, 200.0, 300.0], modes=4).to_dict(),
        ),
        (
            ["unbalance-response", "--omega", "100:300:3"],
            ab.shaft.unbalance_response(params, [100.0, 200.0, 300.0]).to_dict(),
        ),
        (
            ["friction-equilibria"],
            ab.friction.analyse_viscous(ab.load("cd-drive").params).to_dict(),
        ),
    ):
        out = tmp_path / f"{argv[0]}.csv"
        assert main([*argv, "--json", "--out", str(out)]) == 0
        printed = json.loads(capsys.readouterr().out)
        assert printed == {**expected, "csv": str(out)}
        assert out.read_text(encoding="utf-8").count("\n") >= 2


def test_figures_of_results_save_as_real_files(results, tmp_path):
    for name in (
        "stability",
        "campbell",
        "unbalance_response",
        "stability_map",
        "equilibrium_set",
        "set_sweep",
        "simulate",
        "compare_responses",
        "basins",
    ):
        result = results[name]
        for fmt in ("png", "svg", "html"):
            path = result.save(tmp_path / f"{name}.{fmt}")
            data = path.read_bytes()
            assert len(data) > 2000, (name, fmt)
            assert path.with_suffix(".csv").exists()
        assert path.read_bytes().startswith(b"<!DOCTYPE html>") or b"<html" in data[:500]
    with pytest.raises(ab.ParameterError, match="no figure"):
        results["identify"].plot()
    with pytest.raises(ab.ParameterError, match=r"\.json, \.csv"):
        results["identify"].save(tmp_path / "mu.txt")


def test_a_bad_path_is_a_clear_error(results, tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("")
    with pytest.raises(ab.AutobalancerError, match="cannot write"):
        results["identify"].save(blocked / "mu.csv")
    with pytest.raises(ab.AutobalancerError, match="unequal length"):
        write_csv({"a": [1, 2], "b": [1]})


def test_the_public_api_is_cheap_to_import():
    """``import autobalancer`` loads neither the solvers' heavy modules nor the figures."""
    code = (
        "import sys, autobalancer as ab; ab.load('cd-drive'); "
        "heavy = {'scipy', 'numba', 'holoviews', 'panel', 'bokeh', 'pandas'} & set(sys.modules); "
        "print(sorted(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert callable(ab.shaft.stability) and callable(ab.friction.random_runs)
    with pytest.raises(AttributeError):
        _ = ab.shaft.no_such_analysis


def _imports(path: Path) -> set[str]:
    """The modules a source file imports (relative imports resolved within autobalancer)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ["autobalancer", *path.relative_to(CORE).parent.parts]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                found.add(".".join([*base, node.module] if node.module else base))
            else:
                found.add(node.module or "")
    return found


def test_core_never_imports_the_app():
    """No module of core/ imports autobalancer.app (the dashboard plugs its ``serve``
    command in through an entry point); and importing every solver module loads neither
    the app nor the plotting libraries."""
    sources = sorted(CORE.rglob("*.py"))
    assert len(sources) > 20
    for path in sources:
        imported = _imports(path)
        assert not any(
            m == "autobalancer.app" or m.startswith("autobalancer.app.") for m in imported
        ), path
    solvers = [
        ".".join(["autobalancer", *p.relative_to(CORE).with_suffix("").parts]).removesuffix(
            ".__init__"
        )
        for p in sources
        if p.relative_to(CORE).parts[0] not in ("views", "export.py")
    ]
    code = (
        f"import importlib, sys\nfor m in {solvers!r}: importlib.import_module(m)\n"
        "print(sorted({'autobalancer.app', 'panel', 'holoviews', 'bokeh'} & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_csv_writer_keeps_ten_digits_integers_and_text():
    """Floats keep 10 significant digits, ints and bools are integers, text stays text."""
    text = write_csv({"x": [math.pi, 1e-300], "n": [np.int64(2), True], "s": ["a", "b"]})
    assert text.splitlines() == ["x,n,s", "3.141592654,2,a", "1e-300,1,b"]
    assert list(csv.reader(io.StringIO(text)))[1] == ["3.141592654", "2", "a"]


def test_the_pair_of_responses_is_the_two_runs_side_by_side(results):
    """The page's responses with and without balls (one time grid) are the CLI's runs of
    each, column for column."""
    shaft = ab.load("flexible-shaft").params
    pair = results["compare_responses"].table
    for balls, suffix in ((True, ""), (False, "_free")):
        run = ab.shaft.simulate(shaft, 0.01, balls=balls).columns()
        np.testing.assert_array_equal(pair["t"], run["t"])
        for name in ("rs1", "rb2", "rim1", "rb1_min", "rs2_max"):
            column = name.replace("_", suffix + "_") if "_" in name else name + suffix
            np.testing.assert_array_equal(pair[column], run[name])
        if balls:
            np.testing.assert_array_equal(pair["phi12"], run["phi12"])
