"""Basins of attraction of the dry-friction balancer (autobalancer.friction.basins): where
the balls rest from a grid of initial ball angles, its symmetry, scale invariance, bounds,
command line, figure and the dashboard's job."""

from __future__ import annotations

import csv
import json
import math

import holoviews as hv
import numpy as np
import pytest

import autobalancer as ab
from autobalancer.cli import main
from autobalancer.errors import Cancelled, ParameterError
from autobalancer.friction.basins import CLASSES, MOVING, BasinMap, basin_map
from autobalancer.friction.equilibrium_set import (
    amplitude_without_balancer,
    in_equilibrium_set,
    whirl,
)

GRID = 16  # 256 starts, about 1 s of runs to rest on one core


@pytest.fixture(scope="module")
def params():
    return ab.load("cd-drive").params


@pytest.fixture(scope="module")
def full(params) -> BasinMap:
    """The preset's map integrated at every point (no mirror shortcut)."""
    return basin_map(params, GRID, mirror=False)


def _angle_gap(a, b):
    """|a - b| of angles (rad) on the circle."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def _starts(result: BasinMap):
    return np.stack(np.meshgrid(result.beta1_start, result.beta2_start, indexing="ij"), -1)


def test_every_settled_point_rests_in_the_equilibrium_set(params, full):
    """A settled run rests where dry friction holds both balls (Eq. 7). The stopping rule
    accepts the table within rtol (|z| + a₀) of the static whirl z(β) (rtol = 0.02), and a
    ball sticks under the forces of that table position: the tangential force it needs,
    |x sin β - y cos β|, and its normal force, x cos β + y sin β + L, then differ from the
    static ones by at most that offset d, so a resting point may exceed the static bound
    by up to d / (L - |z| - d) in the ratio of the two. We allow that margin and require
    every point of this map to be strictly inside (it is)."""
    settled = full.settled
    assert settled.mean() == 1.0  # from these starts every run of the preset rests
    beta = full.beta[settled]
    assert np.all(in_equilibrium_set(params, beta))
    assert np.all(full.in_set[settled])
    # The documented margin, for any parameters: the ratio within μ + d / (L - |z| - d).
    for mu in (1e-3, 2.75e-3):
        p = params.replace(mu=mu)
        result = full if mu == params.mu[0] else basin_map(p, 8, t_max=30.0)
        beta = result.beta[result.settled]
        z = whirl(p, beta)
        d = 0.02 * (np.abs(z) + amplitude_without_balancer(p))
        w = z[:, None] * np.exp(-1j * beta)
        ratio = np.abs(w.imag) / (w.real + p.race_radius)
        margin = (d / (p.race_radius - np.abs(z) - d))[:, None]
        assert np.all(ratio <= mu + margin)
        assert np.mean(in_equilibrium_set(p, beta)) == 1.0


def test_the_map_is_symmetric_under_the_swap_of_the_balls(full):
    """Computed in full (mirror=False): the start (b, a) rests as (a, b) with the balls
    swapped, in the same class, with the same amplitude and settle time."""
    assert not full.mirrored and full.runs == GRID * GRID
    swapped = full.beta.transpose(1, 0, 2)[..., ::-1]
    assert _angle_gap(full.beta, swapped).max() < 1e-9
    np.testing.assert_array_equal(full.rest_class, full.rest_class.T)
    np.testing.assert_allclose(full.amplitude, full.amplitude.T, rtol=1e-9)
    np.testing.assert_allclose(full.settle_time, full.settle_time.T, atol=1e-12)
    # Not trivially symmetric: the classes differ across the plane.
    assert 0 < full.fraction("better") < 1


def test_the_mirror_shortcut_gives_the_full_map(params, full):
    half = basin_map(params, GRID)
    assert half.mirrored and half.runs == GRID * (GRID + 1) // 2
    np.testing.assert_array_equal(half.rest_class, full.rest_class)
    assert _angle_gap(half.beta, full.beta).max() < 1e-9
    np.testing.assert_allclose(half.settle_time, full.settle_time, atol=1e-12)
    unequal = params.replace(mu=(2.75e-3, 3e-3))
    with pytest.raises(ParameterError, match="identical balls"):
        basin_map(unequal, 4, mirror=True)
    assert not basin_map(unequal, 4, t_max=0.01).mirrored  # the default: in full


def test_a_rescaled_rotor_gives_the_same_map(params, full):
    """Masses and force constants ×1000, lengths ×1/1000: the same equations in other
    units, so the same resting angles, classes and settle times (amplitudes ×1/1000)."""
    s, ell = 1000.0, 1e-3
    scaled = params.replace(
        table_mass=params.table_mass * s,
        unbalance_mass=params.unbalance_mass * s,
        ball_mass=tuple(m * s for m in params.ball_mass),
        support_stiffness=params.support_stiffness * s,
        support_damping=params.support_damping * s,
        race_radius=params.race_radius * ell,
        unbalance_eccentricity=params.unbalance_eccentricity * ell,
        ball_diameter=tuple(d * ell for d in params.ball_diameter),
    )
    other = basin_map(scaled, GRID, mirror=False)
    np.testing.assert_array_equal(other.rest_class, full.rest_class)
    assert _angle_gap(other.beta, full.beta).max() < 1e-9
    np.testing.assert_allclose(other.amplitude, full.amplitude * ell, rtol=1e-9)
    np.testing.assert_allclose(other.settle_time, full.settle_time, atol=1e-12)
    assert other.amplitude_without_abb == pytest.approx(full.amplitude_without_abb * ell)


def test_the_number_of_workers_does_not_change_the_map(params):
    """Bit for bit: 144 starts in three pieces, in this process or in two others."""
    one = basin_map(params, 12, mirror=False, workers=1)
    two = basin_map(params, 12, mirror=False, workers=2)
    for name in ("beta", "amplitude", "settled", "settle_time", "rolling", "rest_class"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)
    assert one.to_dict() == two.to_dict()


def test_a_start_at_rest_inside_the_set_stays_put(params):
    """With the table on the whirl of the start (table="whirl") a start in the set is an
    equilibrium: its balls never move (resting angles = start exactly, settled from the
    first step) and its class is that of the set's amplitude there."""
    result = basin_map(params, GRID, table="whirl")
    start = _starts(result)
    inside = in_equilibrium_set(params, start)
    assert 0.5 < inside.mean() < 1.0
    np.testing.assert_array_equal(result.start_in_set, inside)
    np.testing.assert_array_equal(result.beta[inside], start[inside])
    assert np.all(result.settle_time[inside] == result.dt)
    worse = np.abs(whirl(params, start)) > amplitude_without_balancer(params)
    np.testing.assert_array_equal(result.rest_class[inside], worse[inside].astype(int))
    # Outside the set the balls must move: none rests where it started.
    assert not np.any(np.all(result.beta == start, axis=-1)[~inside])


def test_the_summary_the_table_and_the_classes_agree(full):
    data = full.to_dict()
    json.dumps(data, allow_nan=False)
    shares = [data[f"fraction_{name}"] for name in CLASSES]
    assert sum(shares) == pytest.approx(1.0)
    assert data["fraction_settled"] == pytest.approx(
        data["fraction_better"] + data["fraction_worse"]
    )
    times = full.settle_time[full.settled]
    assert data["settle_time_median"] == pytest.approx(np.median(times))
    assert data["settle_time_p90"] == pytest.approx(np.percentile(times, 90))
    assert 0 < data["settle_time_median"] < data["settle_time_p90"] < 5.0
    table = full.columns()
    assert len(table["class"]) == GRID * GRID
    row = 3 * GRID + 5  # start (3, 5) of the grid
    assert table["beta1_start"][row] == pytest.approx(2 * math.pi * 3 / GRID)
    assert table["beta2_start"][row] == pytest.approx(2 * math.pi * 5 / GRID)
    assert table["class"][row] == CLASSES[full.rest_class[3, 5]]
    better = full.settled & (full.amplitude <= full.amplitude_without_abb)
    np.testing.assert_array_equal(full.rest_class == 0, better)


def test_runs_cut_at_the_cap_are_moving(params):
    cut = basin_map(params, 4, t_max=0.05)
    assert np.all(cut.rest_class == MOVING) and not cut.settled.any()
    data = cut.to_dict()
    assert data["fraction_moving"] == 1.0 and data["settle_time_median"] is None
    assert np.isnan(cut.settle_time).all()


def test_progress_and_cancel(params):
    fractions = []
    basin_map(params, 12, t_max=0.05, progress=fractions.append)
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(fractions) >= 2
    with pytest.raises(Cancelled, match="basin map cancelled"):
        basin_map(params, 12, cancelled=lambda: True)


@pytest.mark.parametrize(
    ("change", "options", "match"),
    [
        ({"balls": 3}, {}, "exactly 2 balls"),
        ({"balls": 1}, {}, "exactly 2 balls"),
        ({}, {"grid": 1}, "grid must be from 2 to 1024"),
        ({}, {"grid": 1025}, "grid must be from 2 to 1024"),
        ({}, {"grid": 2.5}, "grid must be an integer"),
        ({}, {"grid": True}, "grid must be an integer"),
        ({}, {"t_max": -1.0}, "t_max must be a finite number > 0"),
        ({}, {"dt": math.nan}, "dt must be a finite number > 0"),
        ({}, {"t_max": 1e-4}, "at least two time steps"),
        ({}, {"t_max": 1e6, "dt": 1e-3}, "a run takes at most"),
        ({}, {"grid": 1024, "t_max": 1000.0}, "a basin map takes at most"),
        ({}, {"table": "moving"}, "table must be one of origin, whirl"),
        ({}, {"ball_speed": math.inf}, "ball_speed must be a finite number"),
        ({}, {"workers": 0}, "workers must be from 1 to 256"),
    ],
)
def test_bad_inputs_are_one_line_parameter_errors(params, change, options, match):
    p = params.replace(**change) if change else params
    options = {"grid": 4, **options}
    with pytest.raises(ParameterError, match=match) as info:
        basin_map(p, **options)
    assert "\n" not in str(info.value)


def test_the_command_line(tmp_path, capsys, params):
    assert main(["friction-basins", "--grid", "8", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)  # exactly one JSON object
    assert data == basin_map(params, 8, workers=2).to_dict()

    def finite(value):
        if isinstance(value, dict):
            return all(finite(v) for v in value.values())
        if isinstance(value, list):
            return all(finite(v) for v in value)
        return not isinstance(value, float) or math.isfinite(value)

    assert finite(data) and data["grid"] == 8 and data["fraction_settled"] == 1.0
    out = tmp_path / "x.csv"
    argv = ["friction-basins", "--grid", "6", "--t-max", "0.5", "--workers", "1"]
    assert main([*argv, "--set", "mu=1e-3", "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["csv"] == str(out) and printed["mu"] == [1e-3, 1e-3]
    with out.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 36 and rows[0]["class"] in CLASSES
    assert list(rows[0]) == list(basin_map(params, 2, t_max=0.01).columns())
    for argv in (
        ["friction-basins", "--grid", "2000"],
        ["friction-basins", "--grid", "4", "--set", "balls=3"],
        ["friction-basins", "--grid", "4", "--table", "nowhere"],
    ):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        assert code == 2
        err = capsys.readouterr().err
        assert err.startswith("autobalancer") and err.count("\n") == 1, err


def test_the_figure_names_its_marks_in_words(full, params):
    layout = full.plot()
    assert isinstance(layout, hv.Layout) and len(layout) == 2
    left, right = (hv.render(panel, backend="bokeh") for panel in layout)
    assert left.title.text == "Where the balls rest (Ω = 216.4 rad/s, μ = 0.00275)"
    assert left.xaxis[0].axis_label == "β₁(0), ball 1 at the start (deg)"
    assert left.yaxis[0].axis_label == "β₂(0), ball 2 at the start (deg)"
    assert right.title.text.startswith("Settle time: median")
    labels = [item.label["value"] for item in left.legend[0].items]
    assert labels == ["boundary of the equilibrium set", "start outside the equilibrium set"]
    (bar,) = [r for r in left.right if type(r).__name__ == "ColorBar"]
    assert "at rest, whirl ≤\nwithout balancer" in " ".join(bar.major_label_overrides.values())
    (bar,) = [r for r in right.right if type(r).__name__ == "ColorBar"]
    assert bar.title == "settle time (s)"


def test_the_dashboard_job_draws_the_basin_map(params):
    """The section's button starts the map on a worker thread with progress and shows it
    through the view's figure, beside the equilibrium-set map."""
    from autobalancer.app.friction_section import FrictionSection

    dash = FrictionSection(grid=32)
    assert dash.basin_plot.object is None and dash.download_basins.disabled
    dash.basin_grid.value = 6
    assert dash.run_basins()
    dash.basin_job.future.result(120)
    assert isinstance(dash.basin_plot.object, hv.Layout)
    assert dash.basins is not None and dash.basins.grid == 6
    assert not dash.download_basins.disabled and "at rest" in dash.basin_summary.object
    left = hv.render(dash.basin_plot.object.values()[0], backend="bokeh")
    assert left.title.text.startswith("Where the balls rest")
    dash.basin_grid.value = 1
    assert not dash.run_basins() and "grid" in dash.alert.object


def test_the_map_converges_with_the_step(params):
    """The default step (dt = 5e-4 s) against dt/4 on the 8² map: every class unchanged,
    resting angles within a few hundredths of a degree (docs/friction-results.md gives the
    32² numbers: no class changes at dt = 1e-3, 5e-4 or 2.5e-4 s against 1.25e-4 s)."""
    coarse = basin_map(params, 8)
    fine = basin_map(params, 8, dt=coarse.dt / 4)
    np.testing.assert_array_equal(coarse.rest_class, fine.rest_class)
    gap = np.degrees(_angle_gap(coarse.beta, fine.beta))
    assert np.median(gap) < 0.05 and gap.max() < 0.5
    np.testing.assert_allclose(coarse.settle_time, fine.settle_time, atol=0.01)
