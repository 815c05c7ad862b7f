"""Tests of the dashboard (autobalancer.app): figures, wiring, errors and a real server."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
import warnings
from pathlib import Path

import holoviews as hv
import numpy as np
import param
import pytest
from bokeh.client import pull_session
from bokeh.core.validation import check_integrity
from bokeh.document import Document
from bokeh.models import ColorBar, Image, MultiLine, Scatter, Span, Tabs
from bokeh.models import Model as BokehModel
from bokeh.plotting import figure

from autobalancer.app.cache import cached_equilibria, cached_map
from autobalancer.app.friction_section import FrictionSection
from autobalancer.app.lessons import LESSONS
from autobalancer.app.page import create_app
from autobalancer.app.section import help_text
from autobalancer.friction.equilibrium_set import equilibrium_set_map
from autobalancer.friction.viscous import viscous_equilibria
from autobalancer.presets import load
from autobalancer.views import figures

GRID = 64  # small maps keep the unit tests fast


@pytest.fixture(scope="module")
def params():
    """The CD-drive preset (paper 001, Table 1)."""
    return load("cd-drive").params


@pytest.fixture
def dash() -> FrictionSection:
    """A fresh dry-friction section on a coarse grid."""
    return FrictionSection(grid=GRID)


def wait_for(job, timeout: float = 120.0) -> None:
    """Block until the latest computation of ``job`` has delivered (re-raising its error)."""
    future = job.future
    if future is not None:
        future.result(timeout)


def release(section, widget, value) -> None:
    """What the browser does when a slider is released or a typed value is entered; then
    wait until ``section`` has shown the result (its computation runs on a worker thread)."""
    with param.edit_constant(widget):
        widget.param.update(value=value, value_throttled=value)
    wait_for(section.job)


def image_of(overlay: hv.Overlay) -> hv.Image:
    """The amplitude image of an equilibrium-set figure."""
    (image,) = [el for el in overlay if isinstance(el, hv.Image)]
    return image


def render(overlay: hv.Overlay):
    """The Bokeh figure of a HoloViews object."""
    return hv.render(overlay, backend="bokeh")


# -- package ---------------------------------------------------------------------------------


def test_package_import_is_light():
    code = (
        "import sys, autobalancer.app; "
        "print(sorted(m for m in ('panel', 'holoviews', 'bokeh') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_serve_help(capsys):
    from autobalancer.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["serve", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "--port" in out and "--address" in out


# -- figures ---------------------------------------------------------------------------------


def test_figure_axes_title_and_colour_bar(params):
    result = equilibrium_set_map(params, grid=GRID)
    fig = render(figures.equilibrium_set_figure(result, viscous_equilibria(params)))
    assert fig.xaxis[0].axis_label == "β₁, ball 1 from the unbalance (deg)"
    assert fig.yaxis[0].axis_label == "β₂, ball 2 from the unbalance (deg)"
    assert "Ω = 216.4 rad/s" in fig.title.text and "μ = 0.00275" in fig.title.text
    (bar,) = [r for r in fig.right + fig.center if isinstance(r, ColorBar)]
    assert bar.title == "whirl amplitude a (µm)"
    assert check_integrity(list(fig.references())).warning == []


def test_figure_masks_points_outside_the_set_and_uses_degrees_and_micrometres(params):
    result = equilibrium_set_map(params, grid=GRID)
    image = image_of(figures.equilibrium_set_figure(result))
    z = image.dimension_values(2, flat=False)  # rows: beta2, columns: beta1
    assert z.shape == (GRID, GRID)
    np.testing.assert_array_equal(np.isnan(z), ~result.in_set.T)
    np.testing.assert_allclose(z[result.in_set.T], 1e6 * result.amplitude.T[result.in_set.T])
    x = image.dimension_values(0, expanded=False)
    np.testing.assert_allclose(x, np.degrees(result.beta1))
    # The point (beta1[i], beta2[j]) of the map sits at x = beta1[i], y = beta2[j].
    i, j = 5, 40
    expected = 1e6 * result.amplitude[i, j] if result.in_set[i, j] else np.nan
    value = image[np.degrees(result.beta1[i]), np.degrees(result.beta2[j])]
    np.testing.assert_allclose(value, expected)


def test_figure_contour_is_at_the_amplitude_without_balancer(params):
    from scipy.interpolate import RegularGridInterpolator

    result = equilibrium_set_map(params, grid=128)
    (xs,), (ys,) = figures.no_balancer_lines(result)
    points = np.column_stack([xs, ys])[np.isfinite(xs)]
    assert len(points) > 20
    x, y, z, _span = figures.amplitude_field(result, masked=False)
    amplitude = RegularGridInterpolator((y, x), z)(points[:, ::-1])
    level = 1e6 * result.amplitude_without_abb
    np.testing.assert_allclose(amplitude, level, rtol=2e-3)  # on the line: a = a0
    assert "a₀" in figures.CONTOUR_LABEL
    fig = render(figures.equilibrium_set_figure(result))
    lines = [r for r in fig.renderers if isinstance(r.glyph, MultiLine)]
    assert len(lines) == 1 and lines[0].glyph.line_dash == "dashed"


def test_figure_markers_stable_stars_unstable_open_circles(params):
    equilibria = viscous_equilibria(params)
    result = equilibrium_set_map(params, grid=GRID)
    fig = render(figures.equilibrium_set_figure(result, equilibria))
    scatter = {r.glyph.marker: r for r in fig.renderers if isinstance(r.glyph, Scatter)}
    assert set(scatter) == {"star", "circle"}
    n_stable = sum(e.stable for e in equilibria)
    assert len(scatter["star"].data_source.data["beta1"]) == n_stable == 2
    assert len(scatter["circle"].data_source.data["beta1"]) == len(equilibria) - n_stable
    assert scatter["star"].glyph.fill_alpha == 1.0
    assert scatter["circle"].glyph.fill_alpha == 0.0
    beta = np.concatenate([scatter[k].data_source.data["beta1"] for k in ("star", "circle")])
    assert np.all((beta >= 0) & (beta < 360))
    # Without equilibria there are no markers.
    fig = render(figures.equilibrium_set_figure(result))
    assert not [r for r in fig.renderers if isinstance(r.glyph, Scatter)]
    assert len([r for r in fig.renderers if isinstance(r.glyph, Image)]) == 1


def test_figure_of_an_empty_set_renders_without_warnings(params):
    result = equilibrium_set_map(params.replace(mu=0.0), grid=GRID)
    assert result.fraction_in_set == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = render(figures.equilibrium_set_figure(result))
    (mapper,) = {r.glyph.color_mapper for r in fig.renderers if isinstance(r.glyph, Image)}
    assert np.isfinite([mapper.low, mapper.high]).all() and mapper.low < mapper.high


def test_format_mu():
    assert figures.format_mu((0.003, 0.003)) == "0.003"
    assert figures.format_mu((0.001, 0.002)) == "(0.001, 0.002)"


# -- dashboard -------------------------------------------------------------------------------


def test_create_app_builds_a_document():
    app = create_app(grid=GRID)
    assert app.title == "autobalancer"
    doc = Document()
    app.server_doc(doc)
    assert doc.title == "autobalancer"
    assert check_integrity(list(doc.models)).warning == []
    # The shaft's tab is built when first opened (the first page is the friction map only).
    (model,) = doc.select({"type": Tabs})
    titles = [panel.title for panel in model.tabs]
    assert titles == ["Dry friction (paper 001)", "Flexible shaft (paper 000)"]
    guide, tabs = app.main.objects  # the lessons above the tabs
    assert guide.title == "Start here: lessons"
    assert tabs[1].objects == []
    friction_inputs, shaft_note = app.sidebar.objects
    assert friction_inputs.visible and not shaft_note.visible
    tabs.active = 1
    (section,) = tabs[1].objects
    assert "Flexible shaft with ball balancers" in section[0].object
    # the sidebar holds the open tab's inputs only
    assert not friction_inputs.visible and shaft_note.visible
    tabs.active = 0
    assert friction_inputs.visible and not shaft_note.visible


def test_dashboard_starts_from_the_preset(dash, params):
    assert dash.sliders["omega"].value == params.omega
    assert dash.sliders["mu"].value == params.mu[0]
    assert dash.sliders["ball_damping"].value == params.ball_damping[0]
    assert dash.params == params
    assert not dash.alert.visible
    text = dash.summary.object
    assert f"{100 * dash.result.fraction_in_set:.1f} %" in text
    assert f"{100 * dash.result.fraction_worse_than_without:.1f} %" in text
    assert f"{1e6 * dash.result.amplitude_without_abb:.3g} µm" in text
    assert f"{dash.result.omega_d:.4g} rad/s" in text
    assert "How to read the map" in dash.help.object
    assert dash.help.object == help_text("friction-map")


def test_releasing_a_slider_changes_the_map(dash):
    before = dash.plot.frame.layers["Amplitude"]["z"]
    summary = dash.summary.object
    release(dash, dash.sliders["omega"], 400.0)
    assert dash.params.omega == 400.0
    after = dash.plot.frame.layers["Amplitude"]["z"]
    assert not np.array_equal(before, after, equal_nan=True)
    assert "Ω = 400 rad/s" in dash.plot.bokeh.title.text
    assert dash.summary.object != summary

    fraction = dash.result.fraction_in_set
    release(dash, dash.sliders["mu"], 0.0005)
    assert dash.params.mu == (0.0005, 0.0005)
    assert dash.result.fraction_in_set < fraction


def test_the_map_updates_in_place_and_keeps_the_zoom(dash):
    from bokeh.models import Plot

    root = dash.plot.pane.get_root(Document())
    dmap = dash.plot.pane.object
    (plot,) = [m for m in root.references() if isinstance(m, Plot)]
    plot.x_range.start, plot.x_range.end = 40.0, 120.0  # the user zooms in
    release(dash, dash.sliders["omega"], 410.0)
    assert dash.plot.pane.object is dmap  # no new plot: the browser keeps its view
    assert [m for m in root.references() if isinstance(m, Plot)] == [plot]
    assert plot.title.text.startswith("Equilibrium set at Ω = 410 rad/s")
    assert (plot.x_range.start, plot.x_range.end) == (40.0, 120.0)
    (image,) = [r for r in plot.renderers if isinstance(r.glyph, Image)]
    z = image.data_source.data["image"][0]
    np.testing.assert_array_equal(z, dash.plot.frame.layers["Amplitude"]["z"])


def _shown(fig) -> dict:
    """Everything a Bokeh figure shows, model by model: the title, the axes (labels,
    ticks), each renderer's glyph (its kind and style) and data, the lines, the colour
    bars' mappers and the legend's labels (ids and the models' references left out)."""

    def plain(model) -> dict:
        values = model.properties_with_values(include_defaults=True)
        skip = {"id", "name", "tags", "js_property_callbacks", "js_event_callbacks"}
        return {
            k: plain(v) if isinstance(v, BokehModel) else v
            for k, v in values.items()
            if k not in skip and k not in ("data_source", "view", "renderers", "source")
        }

    def data(source) -> dict:
        return {
            k: [np.asarray(v) for v in c]
            if isinstance(c, list) and c and isinstance(c[0], np.ndarray)
            else np.asarray(c)
            for k, c in source.data.items()
        }

    shown = {
        "title": fig.title.text,
        "size": (fig.width, fig.height),
        "axes": [(a.axis_label, plain(a.ticker)) for a in fig.xaxis + fig.yaxis],
        "ranges": [(r.start, r.end) for r in (fig.x_range, fig.y_range)],
        "renderers": [
            (type(r.glyph).__name__, plain(r.glyph), data(r.data_source))
            for r in fig.renderers
            if not isinstance(r, Span)
        ],
        "spans": [plain(r) for r in fig.renderers + fig.center if isinstance(r, Span)],
        "colour bars": [
            (plain(b.color_mapper), b.title)
            for b in fig.right + fig.center
            if isinstance(b, ColorBar)
        ],
        "legend": [
            [getattr(i.label, "value", None) for i in legend.items] for legend in fig.legend
        ],
    }
    return shown


def _assert_same_figure(got, want) -> None:
    """``got`` (a live plot's Bokeh figure) shows what ``want`` (a fresh render) shows."""
    _assert_same(_shown(got), _shown(want), "figure")


def _assert_same(got, want, where: str) -> None:
    """Equal, but floating-point numbers only to rounding (1e-12: HoloViews computes an
    image's edges from its bounds, the live plot from the pixel centres)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), where
        for key in want:
            _assert_same(got[key], want[key], f"{where}/{key}")
    elif isinstance(want, list | tuple):
        assert isinstance(got, list | tuple) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_same(g, w, f"{where}/{i}")
    elif isinstance(want, np.ndarray | float) and np.asarray(want).dtype.kind == "f":
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0, err_msg=where)
    else:
        np.testing.assert_equal(got, want, err_msg=where)


@pytest.mark.parametrize(
    ("mu", "rested"), [(0.00275, False), (0.0, False), (0.00275, True)]
)  # the second: an empty set; the third with resting positions of simulated runs
def test_the_live_map_is_the_views_figure_with_new_data(params, mu, rested):
    """Shown a first map and then another, the live map is a fresh render of the view's
    figure of the second, model for model (the live plot only patches data in)."""
    from autobalancer.app.live_plot import LiveMap

    live = LiveMap()
    first = params.replace(omega=300.0, mu=0.004)
    live.show(equilibrium_set_map(first, grid=GRID), viscous_equilibria(first))
    p = params.replace(mu=mu)
    result, equilibria = equilibrium_set_map(p, grid=GRID), viscous_equilibria(p)
    rests = (np.array([[0.5, 7.0], [3.0, -1.0]]), np.array([20e-6, 35e-6])) if rested else None
    live.show(result, equilibria, rests)
    none = (np.zeros((0, 2)), np.zeros(0))
    want = figures.equilibrium_set_figure(
        result, equilibria, rests=rests or none, width=680, height=720
    )
    _assert_same_figure(live.bokeh, render(want))
    assert check_integrity(list(live.bokeh.references())).warning == []
    # The legend names the resting positions only when there are some.
    (legend,) = live.bokeh.legend
    visible = {i.label.value: i.visible for i in legend.items}
    assert visible == {
        "a = a₀, the whirl without balancer": True,
        "viscous balancer: stable": True,
        "viscous balancer: unstable": True,
        "simulated rest": rested,
    }


def test_dragging_without_release_does_not_recompute(dash, params):
    result = dash.result
    dash.sliders["omega"].value = 500.0  # the handle moves, value_throttled does not
    assert dash.result is result and dash.params.omega == params.omega


def test_ball_damping_changes_the_viscous_equilibria(dash):
    assert sum(e.stable for e in dash.equilibria) == 2
    release(dash, dash.sliders["ball_damping"], 0.0)
    assert dash.params.ball_damping == (0.0, 0.0)
    assert not any(e.stable for e in dash.equilibria)
    layers = dash.plot.frame.layers
    stable, unstable = (layers[f"{k}_equilibria"]["beta1"] for k in ("Stable", "Unstable"))
    assert (len(stable), len(unstable)) == (0, len(dash.equilibria))


def test_the_downloaded_parameters_load_back_into_a_new_page(dash):
    """Download parameters (TOML) -> upload in another session: the same parameters and
    the same map; a file that is not a valid preset of the section shows why."""
    release(dash, dash.sliders["omega"], 250.5)
    dash.parameters.inputs["table_mass"].value = "0.4"
    wait_for(dash.job)
    assert dash.params.table_mass == 0.4
    text = dash.download_parameters.callback().getvalue()
    other = FrictionSection(grid=GRID)
    assert other.params != dash.params
    assert other.load_file("friction-parameters.toml", text.encode("utf-8"))
    wait_for(other.job)
    assert other.params == dash.params and other.base == dash.params
    np.testing.assert_array_equal(other.result.amplitude, dash.result.amplitude)
    assert other.sliders["omega"].value == 250.5 and not other.alert.visible
    for content, message in (
        (load("flexible-shaft").params.to_toml().encode(), "is not a two-ball friction preset"),
        (text.replace("table_mass = 0.4", "table_mass = -1").encode(), "line "),
        (b"\xff\xfe", "not a UTF-8 text file"),
    ):
        assert not other.load_file("mine.toml", content)
        assert other.alert.visible and message in other.alert.object, other.alert.object
        assert other.params == dash.params  # the last valid parameters stay


def test_invalid_value_shows_alert_and_a_valid_one_clears_it(dash, params):
    frame, result = dash.plot.frame, dash.result
    release(dash, dash.sliders["omega"], -5.0)
    assert dash.alert.visible
    assert "omega" in dash.alert.object and "> 0" in dash.alert.object
    assert dash.plot.frame is frame and dash.result is result  # last valid map kept

    release(dash, dash.sliders["omega"], 300.0)
    assert not dash.alert.visible
    assert dash.params.omega == 300.0 and dash.plot.frame is not frame


def test_empty_or_out_of_range_inputs_are_reported(dash):
    release(dash, dash.sliders["mu"], None)  # an emptied input box
    assert dash.alert.visible and "mu" in dash.alert.object
    release(dash, dash.sliders["mu"], 2.0)
    assert dash.alert.visible and "<= 1" in dash.alert.object
    dash.inputs.param.update(omega=250.0, mu=0.002, ball_damping=-1.0)
    assert dash.alert.visible and "ball_damping" in dash.alert.object
    assert dash.sliders["ball_damping"].value == -1.0  # the sliders show the inputs
    release(dash, dash.sliders["ball_damping"], 1e-5)
    assert not dash.alert.visible


def test_reset_restores_the_preset(dash, params):
    release(dash, dash.sliders["omega"], 650.0)
    release(dash, dash.sliders["mu"], -1.0)
    dash.reset_inputs()
    wait_for(dash.job)
    assert dash.params == params and not dash.alert.visible
    assert dash.sliders["omega"].value == params.omega


def test_results_are_cached(params):
    assert cached_map(params, GRID) is cached_map(params, GRID)
    assert cached_equilibria(params) is cached_equilibria(params)
    other = params.replace(omega=333.0)
    assert cached_map(other, GRID) is not cached_map(params, GRID)


# -- real server -----------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_server_serves_the_page(tmp_path: Path):
    port = _free_port()
    log = tmp_path / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "autobalancer.cli", "serve", "--port", str(port)],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        deadline = time.monotonic() + 30.0
        status, html = None, ""
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"server exited with {proc.returncode}:\n{log.read_text()}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as resp:
                    status, html = resp.status, resp.read().decode("utf-8")
                break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.2)
        else:
            pytest.fail(f"server did not answer within 30 s:\n{log.read_text()}")
        assert status == 200
        assert "<title>autobalancer</title>" in html
        assert "Bokeh" in html or "bokeh" in html
        # A Bokeh client session (over the WebSocket) receives the rendered map.
        with pull_session(url=f"http://127.0.0.1:{port}/") as session:
            doc = session.document
            assert doc.title == "autobalancer"
            titles = [m.title.text for m in doc.models if isinstance(m, figure)]
            # The shaft tab is not in the document until it is opened (dynamic tabs).
            assert titles == ["Equilibrium set at Ω = 216.4 rad/s, μ = 0.00275"]
            (tabs,) = [m for m in doc.models if isinstance(m, Tabs)]
            assert [t.title for t in tabs.tabs] == [
                "Dry friction (paper 001)",
                "Flexible shaft (paper 000)",
            ]
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert "Traceback" not in log.read_text()


def test_stick_slip_run_off_the_event_loop(dash):
    dash.sim_t_max.value = 0.3
    dash.seed.value = 4
    assert dash.run_stick_slip()
    wait_for(dash.sim_job)
    layout = dash.sim_plot.object
    assert isinstance(layout, hv.Layout)
    top, bottom = (hv.render(p, backend="bokeh") for p in layout)
    assert top.title.text.startswith("Stick-slip run 4 at Ω = 216.4 rad/s, μ = 0.00275")
    assert "still slipping at t = 0.3 s" in top.title.text or "at rest" in top.title.text
    assert bottom.yaxis[0].axis_label == "β, ball angle from the unbalance (deg)"
    assert dash.sim_result.trajectory.t[-1] <= 0.3 + 1e-12

    dash.sim_t_max.value = 50.0
    assert not dash.run_stick_slip()
    assert dash.alert.visible and "t_max" in dash.alert.object and "<= 10" in dash.alert.object
    dash.seed.value = None  # an emptied box
    dash.sim_t_max.value = 0.3
    assert not dash.run_stick_slip() and "seed" in dash.alert.object


def test_random_starts_rest_on_the_map_and_leave_it_with_other_parameters(dash, params):
    from autobalancer.app.cache import RESTS
    from autobalancer.friction.equilibrium_set import in_equilibrium_set

    assert dash.download_rests.disabled and dash.download_run.disabled
    dash.rest_runs.value = 3
    assert dash.run_rests()
    wait_for(dash.rest_job)
    rests = RESTS.get((params, 3))
    assert rests is not None and rests.beta.shape == (3, 2)
    shown = dash.plot.source("Rests").data
    settled = rests.beta[rests.settled]
    assert len(settled) >= 1
    np.testing.assert_allclose(shown["beta1"], np.degrees(settled[:, 0]))
    np.testing.assert_allclose(shown["amplitude"], rests.amplitude[rests.settled] * 1e6)
    assert "of 3 at rest within 6 s" in dash.summary.object and not dash.download_rests.disabled
    # Where a run rests, dry friction can hold both balls: in the equilibrium set.
    assert all(in_equilibrium_set(params, beta) for beta in settled)
    release(dash, dash.sliders["omega"], 260.0)  # other parameters: the dots belong to the old ones
    assert len(dash.plot.source("Rests").data["beta1"]) == 0
    assert "random starts" not in dash.summary.object
    release(dash, dash.sliders["omega"], params.omega)  # back: shown again
    assert len(dash.plot.source("Rests").data["beta1"]) == int(rests.settled.sum())
    dash.rest_runs.value = 0
    assert not dash.run_rests() and "random starts" in dash.alert.object


def test_startup_comparison_shows_both_strategies(dash, monkeypatch):
    from autobalancer.app import friction_section
    from autobalancer.friction.startup import compare_startup

    def short(params, runs, cancelled):  # the dashboard's wiring, seconds instead of minutes
        return compare_startup(
            params,
            runs=runs,
            spin_up=0.2,
            dwell=0.1,
            final_ramp=0.1,
            settle_after=0.1,
            cancelled=cancelled,
        )

    monkeypatch.setattr(friction_section, "cached_startup", short)
    dash.runs.value = 2
    assert dash.run_startup()
    assert dash.startup_job.running and "Simulating 4 start-ups" in dash.startup_summary.object
    wait_for(dash.startup_job)
    assert "| direct |" in dash.startup_summary.object
    assert "| staged |" in dash.startup_summary.object
    top = hv.render(dash.startup_plot.object.values()[0], backend="bokeh")
    assert top.title.text == "Drive speed of the two start-ups"
    dash.runs.value = 0
    assert not dash.run_startup() and "runs must be an integer from 1 to 32" in dash.alert.object


@pytest.fixture(scope="module")
def shaft():
    """A flexible-shaft section with short time responses (0.1 s), settled."""
    from autobalancer.app.shaft_section import ShaftSection

    section = ShaftSection(t_end=0.1)
    wait_for(section.job)  # the diagrams of a new branch come from a worker thread
    assert section.plot.sweep is not None and section.map_plot.result is not None
    assert section.response == {} and "Press **Run" in section.response_summary.object
    assert not section.response_plots_shown.visible  # no empty plots before the first run
    assert section.run_responses()
    wait_for(section.response_job)
    assert section.response_plots_shown.visible
    return section


def test_the_shaft_tab_shows_the_campbell_diagram_of_its_rotor(shaft):
    """The locked-ball Campbell diagram of the rotor shown (not of ω or D), from a worker;
    a new balancer position gives the new rotor's; the data download is its CSV."""
    from autobalancer.app.cache import SHAFT_MAP_STEP, shaft_grid
    from autobalancer.shaft.campbell_diagram import campbell

    wait_for(shaft.campbell_job)
    speeds = shaft_grid(shaft.base)[::SHAFT_MAP_STEP]
    want = campbell(shaft.base, speeds, modes=8)
    np.testing.assert_array_equal(shaft.campbell.frequency, want.frequency)
    assert "Campbell diagram" in render(shaft.campbell_plot.object).title.text
    diagram = shaft.campbell
    shaft.inputs.param.update(ball_damping=5.0)  # the same rotor: no new diagram
    assert shaft.campbell is diagram and not shaft.campbell_job.running
    shaft.inputs.param.update(z1=0.6)
    wait_for(shaft.campbell_job)
    moved = shaft.base.replace(balancer_z=[0.6, shaft.base.balancer_z[1]])
    np.testing.assert_array_equal(
        shaft.campbell.frequency, campbell(moved, speeds, modes=8).frequency
    )
    lines = shaft.download_campbell.callback().getvalue().splitlines()
    assert lines[0] == "omega,mode,frequency,whirl,log_decrement"
    assert len(lines) == 1 + 8 * speeds.size
    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.campbell_job)


def test_the_shaft_tab_shows_the_shapes_along_the_shaft_at_its_speed(shaft):
    """The deflected shape (balls at the balanced state shown in the summary) and the mode
    shapes at the current speed are the export's figures of them, from a worker; a new
    speed moves them."""
    from autobalancer.app.widgets import page_title
    from autobalancer.shaft.equilibria import balanced_equilibrium
    from autobalancer.shaft.shapes import deflected_shape, mode_shapes

    for speed in (shaft.base.omega, 250.0):
        shaft.inputs.param.update(omega=speed)
        wait_for(shaft.job)
        wait_for(shaft.shapes_job)
        params = shaft.base.replace(omega=speed)
        balanced = balanced_equilibrium(params)
        exported = {
            shaft.deflected_plot: figures.deflected_shape_figure(
                deflected_shape(params, found=[balanced]), width=720, height=440
            ),
            shaft.modes_plot: figures.mode_shapes_figure(
                mode_shapes(params), width=720, height=500
            ),
        }
        for live, exported_figure in exported.items():
            want = render(exported_figure)
            want.title.text = page_title(want.title.text)  # the page's, in two lines
            if live is shaft.deflected_plot:
                live.bokeh.y_range = want.y_range  # the live whirl axis follows the data
            _assert_same_figure(live.bokeh, want)
        title = shaft.deflected_plot.bokeh.title.text
        assert f"ω = {speed:.4g} rad/s (with balls: balanced, stable)" in title
    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.shapes_job)


def test_shaft_section_updates_and_reports_bad_positions(shaft):
    section = shaft
    first = section.plot.frame
    assert "stable" in section.summary.object
    # No fluid drag: never stable.
    section.inputs.param.update(omega=300.0, ball_damping=0.0, z1=0.5, z2=1.5)
    wait_for(section.job)
    assert section.plot.frame is not first
    assert "unstable" in section.summary.object or "No balanced" in section.summary.object
    section.inputs.param.update(ball_damping=3.6, z2=2.5)
    assert section.alert.visible and "must lie on the shaft" in section.alert.object
    section.inputs.param.update(z1=0.7, z2=1.3)
    wait_for(section.job)
    assert not section.alert.visible
    wait_for(section.response_job)


def test_shaft_diagrams_follow_speed_and_drag_in_the_callback_and_in_place(shaft):
    from autobalancer.app.cache import shaft_grid
    from autobalancer.shaft.branch import stability_sweep
    from autobalancer.shaft.equilibria import balanced_equilibrium

    speeds = shaft_grid(shaft.base)

    shaft.reset_inputs()  # the preset's inputs (the test above moved them)
    wait_for(shaft.job)
    plot, stability = shaft.plot, shaft.map_plot
    curve, image = plot.source("Growth").data, stability.source("Growth_map").data
    plot.bokeh.x_range.update(start=100.0, end=200.0)  # the user zooms in
    # A new speed: drawn before the callback returns (no worker), only the marks move.
    with param.edit_constant(shaft.sliders["omega"]):
        shaft.sliders["omega"].param.update(value=280.0, value_throttled=280.0)
    assert (
        plot.line("Speed").location == 280.0 and "ω = 280 rad/s (dashed)" in plot.bokeh.title.text
    )
    assert list(stability.source("Current").data["omega"]) == [280.0]
    assert "ω = 280 rad/s, D = 3.6 N m s" in stability.bokeh.title.text
    assert plot.source("Growth").data is curve and stability.source("Growth_map").data is image
    assert (plot.bokeh.x_range.start, plot.bokeh.x_range.end) == (100.0, 200.0)
    # The balanced state too (Newton's method from the branch): the full search's.
    assert not shaft.job.running
    full = balanced_equilibrium(shaft.params)
    assert f"{full.target_function_mm2:.4g} mm²" in shaft.summary.object
    # A new drag: a new curve, also in the callback; the same (ω, D) map, the star moves.
    with param.edit_constant(shaft.sliders["ball_damping"]):
        shaft.sliders["ball_damping"].param.update(value=5.0, value_throttled=5.0)
    assert plot.source("Growth").data is not curve and stability.source("Growth_map").data is image
    assert list(stability.source("Current").data["ball_damping"]) == [5.0]
    # ... and it is the sweep solved and linearised at that drag from scratch.
    direct = stability_sweep(shaft.params.replace(omega=shaft.base.omega), shaft_grid(shaft.base))
    np.testing.assert_allclose(
        plot.source("Growth").data["max_real_eigenvalue"],
        direct.max_real_eigenvalue,
        rtol=1e-7,
        atol=1e-9,
    )
    wait_for(shaft.job)
    # New balancer positions: a new branch, on a worker thread; then both plots are new.
    with param.edit_constant(shaft.sliders["z1"]):
        shaft.sliders["z1"].param.update(value=0.6, value_throttled=0.6)
    assert shaft.job.running and plot.source("Growth").data is not curve
    wait_for(shaft.job)
    assert stability.source("Growth_map").data is not image
    assert shaft.params.balancer_z == (0.6, shaft.sliders["z2"].value)
    assert (plot.bokeh.x_range.start, plot.bokeh.x_range.end) == (100.0, 200.0)  # still zoomed
    release(shaft, shaft.sliders["z1"], shaft.base.balancer_z[0])
    release(shaft, shaft.sliders["ball_damping"], 3.6)
    wait_for(shaft.response_job)
    # The plots' data as CSV: the diagram's sweep and every (ω, D) cell of the map.
    assert not shaft.download_data.disabled and not shaft.download_map.disabled
    lines = shaft.download_map.callback().getvalue().splitlines()
    assert lines[0] == "omega,ball_damping,max_real_eigenvalue,stable"
    assert len(lines) == 1 + stability.result.max_real_eigenvalue.size
    lines = shaft.download_data.callback().getvalue().splitlines()
    assert len(lines) == 1 + len(speeds)


def test_the_friction_coefficient_moves_the_shaft_friction_map(shaft):
    """Moving μ redraws balancer 1's (β1, β2) map in the slider's callback: its fraction in
    the set is friction_set_map's at that μ, the other balancer's balls held at the
    balanced state (starred); μ = 0 leaves only the balanced state. Reset puts μ back."""
    from autobalancer.app.shaft_section import DEFAULT_MU, FRICTION_GRID
    from autobalancer.shaft.equilibria import balanced_equilibrium
    from autobalancer.shaft.friction_set import friction_set_map

    shaft.reset_inputs()
    wait_for(shaft.job)
    balanced = balanced_equilibrium(shaft.params)
    held = [list(a) for a in balanced.ball_angles]
    plot, fractions = shaft.friction_plot, []
    for mu in (0.005, 0.03):
        with param.edit_constant(shaft.mu):
            shaft.mu.param.update(value=mu, value_throttled=mu)
        want = friction_set_map(shaft.params, mu, grid=FRICTION_GRID, others=held)
        got = shaft.friction
        assert got.mu == (mu, mu) and got.balancer == 1
        # the same set (the balanced state's angles from Newton's method on the branch)
        assert abs(got.fraction_in_set - want.fraction_in_set) <= 4 / FRICTION_GRID**2
        assert f"{got.fraction_in_set:.1%} of the (β1, β2) plane" in shaft.friction_summary.object
        image = plot.source("Target").data["image"][0]  # blank (NaN) where the balls slip
        assert np.isnan(image).mean() == pytest.approx(1 - got.fraction_in_set)
        assert f"μ = {mu:g}" in plot.bokeh.title.text
        fractions.append(got.fraction_in_set)
    assert 0 < fractions[0] < fractions[1] < 1  # more friction holds the balls in more places
    star = plot.source("Balanced").data
    np.testing.assert_allclose(
        [star["beta1"][0], star["beta2"][0]], np.degrees(held[0]) % 360, atol=1e-6
    )
    with param.edit_constant(shaft.mu):
        shaft.mu.param.update(value=0.0, value_throttled=0.0)
    assert shaft.friction.fraction_in_set == 0 and "μ = 0: no friction" in (
        shaft.friction_summary.object
    )
    assert len(star["beta1"]) == 1  # the balanced state stays marked
    lines = shaft.download_friction.callback().getvalue().splitlines()
    assert lines[0] == "beta1,beta2,in_set,target" and len(lines) == 1 + FRICTION_GRID**2
    shaft.reset_inputs()
    wait_for(shaft.job)
    assert shaft.mu.value_throttled == DEFAULT_MU and shaft.friction.mu == (DEFAULT_MU,) * 2


def test_the_live_stability_plots_are_the_views_figures_with_new_data():
    """Shown a first result and then another, the live stability diagram and (ω, D) map
    are fresh renders of the view's figures of the second (the growth axis of the live
    diagram follows the data); marks that are not given are hidden."""
    from autobalancer.app.live_plot import LiveStability, LiveStabilityMap
    from autobalancer.shaft.branch import linearised_branch, stability_map

    shaft = load("flexible-shaft").params
    branch = linearised_branch(shaft, np.linspace(10.0, 330.0, 41))
    other = linearised_branch(shaft.replace(ball_damping=8.0), np.linspace(20.0, 300.0, 31))
    sweep, first_sweep = branch.sweep(), other.sweep()
    result = stability_map(shaft, np.linspace(20.0, 330.0, 12), np.linspace(0.0, 10.0, 6))
    first = stability_map(shaft, np.linspace(40.0, 300.0, 8), np.linspace(1.0, 8.0, 4))

    diagram = LiveStability()
    diagram.show(first_sweep, None, 100.0)
    diagram.show(sweep, 52.5, 250.0)
    want = render(figures.stability_figure(sweep, 52.5, 250.0))
    assert type(diagram.bokeh.y_range).__name__ == "DataRange1d"
    diagram.bokeh.y_range = want.y_range  # the one difference: the live growth axis
    _assert_same_figure(diagram.bokeh, want)

    stability = LiveStabilityMap()
    stability.show(first, None, None)
    stability.show(result, 250.0, 3.6)
    _assert_same_figure(stability.bokeh, render(figures.stability_map_figure(result, 250.0, 3.6)))
    for live in (diagram, stability):
        assert check_integrity(list(live.bokeh.references())).warning == []

    # A new speed sends the marks and the title, not the curve again.
    curve = diagram.source("Growth").data
    diagram.show(sweep, None, float("nan"))
    assert diagram.source("Growth").data is curve
    assert diagram.bokeh.title.text == "Stability of the balanced state"
    assert diagram.line("Speed").location is None
    assert diagram.line("Natural_frequency").location is None
    stability.show(result, None, 2.0)
    assert stability.source("Current").data["omega"].size == 0


def test_a_live_response_grows_by_appended_rows_and_redraws_for_other_balls():
    """Blocks appended to a live time response make the export's figure of their table;
    a table with other balls is drawn in a new figure with a curve per ball."""
    from autobalancer.app.live_plot import LiveResponse
    from autobalancer.shaft.response import pair_columns, stream_pair

    shaft = load("flexible-shaft").params
    blocks = list(stream_pair(shaft, 0.05, chunk=10))
    assert len(blocks) >= 3
    table = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}
    live = LiveResponse(figures.ball_angle_frame, figures.ball_angle_overlay, width=720, height=320)
    live.start(pair_columns(shaft), 0.05)
    empty = live.bokeh
    assert all(not item.visible for legend in empty.legend for item in legend.items)
    for block in blocks:
        live.append(block)
    assert live.bokeh is empty and live.rows == len(table["t"])
    want = render(figures.ball_angle_figure(table, 0.05))
    live.bokeh.y_range = want.y_range  # the one difference: the live axis follows the data
    _assert_same_figure(live.bokeh, want)
    live.finish(table)  # every row was appended: nothing is sent again
    assert live.source("Angle_phi11").data["t"].size == len(table["t"])

    three = shaft.replace(balls_per_balancer=3)
    live.start(pair_columns(three), 0.05)
    assert live.bokeh is not empty and live.pane.object is live.bokeh
    assert [i.label.value for i in live.bokeh.legend[0].items] == [
        f"φ{b}{k}" for b in (1, 2) for k in (1, 2, 3)
    ]
    with pytest.raises(ValueError, match="cannot append"):
        live.append(table)


def test_shaft_time_responses_stream_and_end_with_the_target_function(shaft):
    from autobalancer.app.widgets import page_title

    table = shaft.response
    assert len(table["t"]) == 501 and table["t"][-1] == pytest.approx(0.1)  # every 0.2 ms
    assert shaft.whirl_plot.rows == shaft.angle_plot.rows == 501
    assert "target function with balls" in shaft.response_summary.object
    whirl = shaft.whirl_plot.bokeh
    assert "mm² with balls" in whirl.title.text and "t = 0.1 s" in whirl.title.text
    assert whirl.xaxis[0].axis_label == "t, time (s)"
    assert whirl.yaxis[0].axis_label == "whirl radius (mm)"
    # rs1, rb1, rim1 with and without balls, each through its extremes at the 501 rows
    lines = [r for r in whirl.renderers if len(r.data_source.data.get("t", [])) == 2 * 501]
    assert len(lines) == 6
    assert shaft.angle_plot.bokeh.yaxis[0].axis_label == "φ, ball angle (deg)"

    # A longer run streams: the plots grow in blocks of new rows before the end arrives,
    # and end as the export's figures of the whole table.
    sizes = []
    shaft.response_job.on_partial = lambda block: (
        shaft._response_partial(block),
        sizes.append(shaft.whirl_plot.rows),
    )
    try:
        shaft.t_end.value = 10.0  # 2000 samples, 5 ms apart; about a second of work
        wait_for(shaft.response_job)
    finally:
        shaft.response_job.on_partial = shaft._response_partial
    assert len(sizes) >= 2 and sizes == sorted(sizes) and sizes[-1] == 2001
    assert len(shaft.response["t"]) == 2001
    for live, exported in (
        (shaft.whirl_plot, figures.shaft_whirl_figure(shaft.response, 10.0, height=480)),
        (shaft.angle_plot, figures.ball_angle_figure(shaft.response, 10.0, height=400)),
    ):
        want = render(exported)
        live.bokeh.y_range = want.y_range  # the one difference: the live axis follows the data
        want.title.text = page_title(want.title.text)  # and the page's title, in two lines
        _assert_same_figure(live.bokeh, want)
    shaft.t_end.value = 0.1  # from the cache: shown at once
    wait_for(shaft.response_job)
    assert shaft.whirl_plot.rows == 501
    assert len(shaft.whirl_plot.source("Whirl_rs1").data["t"]) == 2 * 501


def test_a_bad_simulated_time_shows_the_alert(shaft):
    shaft.t_end.value = 50.0
    assert shaft.alert.visible and "t_end" in shaft.alert.object and "<= 20" in shaft.alert.object
    shaft.t_end.value = 0.1
    assert not shaft.alert.visible
    wait_for(shaft.job)
    wait_for(shaft.response_job)


def test_new_inputs_supersede_a_running_time_response(shaft):
    shaft.t_end.value = 5.0  # would take seconds
    first = shaft.response_job.generation
    old = shaft.response_job._future
    shaft.t_end.value = 0.1
    wait_for(shaft.response_job)
    old.result(timeout=5)  # the old run stopped at its next block
    assert shaft.response_job.generation == first + 1
    assert shaft.whirl_plot.rows == 501 and shaft.response["t"][-1] == pytest.approx(0.1)
    wait_for(shaft.job)


# -- background jobs -------------------------------------------------------------------------


def test_a_new_start_supersedes_the_running_job_and_drops_its_results():
    import threading

    from autobalancer.app.background import Job

    done, partial, errors = [], [], []
    job = Job(done.append, errors.append, partial.append)
    started, stopped = threading.Event(), threading.Event()

    def slow(emit, cancelled):
        started.set()
        while not cancelled():
            emit("old", 0.5)
            time.sleep(0.005)
        stopped.set()
        return "old result"

    first = job.start(slow)
    assert started.wait(10) and job.running
    job.start(lambda emit, cancelled: emit("new", 0.25) or "new result")
    wait_for(job)
    first.result(10)
    assert stopped.is_set()  # the old work saw cancelled() and returned
    assert done == ["new result"] and errors == []
    assert partial[-1] == "new" and partial.count("new") == 1
    assert not job.running and job.progress.value == -1


def test_a_job_reports_progress_and_errors():
    from autobalancer.app.background import IDLE, Job
    from autobalancer.errors import ParameterError

    done, errors = [], []
    job = Job(done.append, errors.append)
    seen = []

    def work(emit, cancelled):
        emit(None, 0.4)
        seen.append((job.running, job.progress.value))
        raise ParameterError("bad value")

    job.start(work)
    wait_for(job)
    assert seen == [(True, 40)]
    assert done == [] and [str(e) for e in errors] == ["bad value"]
    # idle: the bar in the colour its style sheet does not draw, the line empty; both keep
    # their space (never hidden: what is below them does not move)
    assert not job.running and job.progress.bar_color == IDLE and job.status.html == ""
    assert job.view.visible and job.progress.visible and job.status.visible


def test_the_progress_text_gives_the_percentage_and_the_time_left():
    from autobalancer.app.background import progress_text

    assert progress_text("Time responses", 0.42, 2.0) == "Time responses: 42 % · about 3 s left"
    assert progress_text("Basin map", 0.25, 90.0) == "Basin map: 25 % · about 4 min 30 s left"
    # too early to tell: under 10 % done or under 1 s elapsed
    assert progress_text("Basin map", 0.05, 30.0) == "Basin map: 5 % · estimating…"
    assert progress_text("Basin map", 0.5, 0.5) == "Basin map: 50 % · estimating…"
    assert progress_text("Basin map", 0.99, 50.0) == "Basin map: 99 % · about 1 s left"
    assert progress_text("Basin map", 1.0, 50.0) == "Basin map: 100 % · finishing…"


def test_a_job_of_unknown_fraction_shows_the_elapsed_time_only():
    from autobalancer.app.background import progress_text

    text = progress_text("Campbell diagram", None, 64.4)
    assert text == "Campbell diagram: 1 min 04 s elapsed"
    assert "%" not in text and "left" not in text


def test_a_running_job_shows_its_percentage_and_estimate_beside_the_bar():
    """A measured job starts at 0 % (estimating), shows the fraction it reports and, after
    a second, the time left; a job without fractions has an indefinite bar and the elapsed
    time only; the line is empty again once the job is done."""
    import threading

    from autobalancer.app.background import Job

    done = []
    measured = Job(done.append, pytest.fail, title="Time responses", measured=True)
    seen = []
    at_start = threading.Event()

    def work(emit, _cancelled):
        at_start.wait(10)
        emit(None, 0.5)
        seen.append((measured.progress.value, measured.text))
        time.sleep(1.05)  # elapsed 1.05 s at 50 %: about 1 s left
        emit(None, 0.5)
        seen.append((measured.progress.value, measured.status.html))
        return "result"

    measured.start(work)
    seen.append((measured.progress.value, measured.text))
    at_start.set()
    wait_for(measured)
    assert seen == [
        (0, "Time responses: 0 % · estimating…"),
        (50, "Time responses: 50 % · estimating…"),
        (50, "Time responses: 50 % · about 1 s left"),
    ]
    assert done == ["result"] and measured.text == "" and measured.status.html == ""

    unknown = Job(done.append, pytest.fail, title="Campbell diagram")
    lines = []
    unknown.start(lambda _emit, _cancelled: lines.append((unknown.progress.value, unknown.text)))
    wait_for(unknown)
    assert lines == [(-1, "Campbell diagram: 0 s elapsed")]


def test_the_map_is_computed_in_the_callback_and_a_finer_grid_off_the_calling_thread(
    dash, monkeypatch
):
    import threading

    from autobalancer.app import friction_section

    caller = threading.get_ident()
    threads = []
    original = dash._compute
    dash._compute = lambda p: threads.append(threading.get_ident()) or original(p)
    with param.edit_constant(dash.sliders["omega"]):  # a few ms: shown before the callback returns
        dash.sliders["omega"].param.update(value=415.0, value_throttled=415.0)
    assert threads == [caller] and dash.params.omega == 415.0
    assert "Ω = 415 rad/s" in dash.plot.bokeh.title.text

    monkeypatch.setattr(friction_section, "SYNCHRONOUS_GRID", GRID // 2)  # GRID is now "finer"
    release(dash, dash.sliders["omega"], 420.0)
    assert len(threads) == 2 and threads[1] != caller
    assert dash.params.omega == 420.0
    assert "Ω = 420 rad/s" in dash.plot.bokeh.title.text


# -- presets and the parameter panel ---------------------------------------------------------


def test_parameter_panel_lists_the_other_parameters_with_units(dash, params):
    panel = dash.parameters
    assert panel.card.collapsed
    assert set(panel.inputs) == set(params.specs()) - {"omega", "mu", "ball_damping"}
    stiffness = panel.inputs["support_stiffness"]
    assert stiffness.label.startswith("support_stiffness (N/m): k:")
    assert stiffness.value == f"{params.support_stiffness:.10g}"
    assert panel.inputs["ball_mass"].value == ", ".join(f"{m:.10g}" for m in params.ball_mass)
    assert panel.inputs["balls"].disabled and not stiffness.disabled
    # the friction presets: the paper's and the friction lesson
    assert dash.preset.options == ["cd-drive", "lesson-friction-worse"]
    assert dash.preset.value == "cd-drive"


def test_the_sliders_are_built_from_the_parameters_specs(dash, shaft):
    """Caption "symbol, label (unit)", range from the soft bounds (the balancers' positions:
    the shaft), tooltip from the description; a preset's value beyond them widens it."""
    from autobalancer.friction.params import FrictionParams

    assert {name: s.label for name, s in dash.sliders.items()} == {
        "omega": "Ω, drive speed (rad/s)",
        "mu": "μ, Coulomb coefficient (both balls)",
        "ball_damping": "c, viscous ball damping (N m s)",
    }
    assert {name: s.label for name, s in shaft.sliders.items()} == {
        "omega": "ω, shaft speed (rad/s)",
        "ball_damping": "D, fluid drag per ball (N m s)",
        "z1": "z_b1, axial position (m, balancer 1)",
        "z2": "z_b2, axial position (m, balancer 2)",
        "z3": "z_b3, axial position (m, balancer 3)",
        "z4": "z_b4, axial position (m, balancer 4)",
    }
    ranges = [(s.start, s.end, s.step) for s in (*dash.sliders.values(), *shaft.sliders.values())]
    assert ranges == [
        (100.0, 800.0, 0.1),
        (0.0, 0.01, 1e-5),
        (0.0, 1e-4, 1e-7),
        (10.0, 330.0, 1.0),
        (0.0, 10.0, 0.1),
        *[(0.0, 2.0, 0.05)] * 4,
    ]
    omega = dash.sliders["omega"]
    description = FrictionParams.specs()["omega"].description
    assert omega.description == description
    assert f'<span title="{description}">Ω, drive speed (rad/s):</span>' == omega._label.value
    dash.inputs.show(dash.base.replace(omega=900.0))
    assert (omega.start, omega.end, omega.value, dash.params.omega) == (100.0, 900.0, 900.0, 900.0)


def test_the_texts_are_package_data():
    from importlib import resources

    names = [p.name for p in (resources.files("autobalancer.app") / "text").iterdir()]
    assert "friction-map.md" in names and "shaft-friction-map.md" in names
    assert {f"{lesson.preset}.md" for lesson in LESSONS} <= set(names) and len(names) == 19
    for name in names:
        assert help_text(name.removesuffix(".md")).strip()


def test_typed_parameters_recompute_and_bad_ones_show_the_alert(dash, params):
    omega_d = dash.result.omega_d
    dash.parameters.inputs["support_stiffness"].value = f"{2 * params.support_stiffness:g}"
    wait_for(dash.job)
    assert dash.params.support_stiffness == 2 * params.support_stiffness
    assert dash.result.omega_d > 1.3 * omega_d and not dash.alert.visible
    result = dash.result
    dash.parameters.inputs["table_mass"].value = "-1"
    assert dash.alert.visible and "table_mass" in dash.alert.object and "> 0" in dash.alert.object
    assert dash.result is result  # the last valid map stays
    release(
        dash, dash.sliders["omega"], 230.0
    )  # still invalid: the alert stays, nothing recomputed
    assert dash.alert.visible and dash.result is result
    dash.reset_inputs()
    wait_for(dash.job)
    assert dash.params == params and not dash.alert.visible
    assert dash.parameters.inputs["table_mass"].value == f"{params.table_mass:.10g}"


def test_shaft_parameters_and_reset(shaft):
    base = shaft.base
    shaft.parameters.inputs["unbalance_mass"].value = "1.5"  # within the balls' capacity
    wait_for(shaft.job)
    assert shaft.params.unbalance_mass == (1.5,)
    shaft.parameters.inputs["support_mass"].value = "1, -2"
    assert shaft.alert.visible and "support_mass" in shaft.alert.object
    release(shaft, shaft.sliders["z1"], 0.6)
    assert shaft.alert.visible  # the bad support mass still blocks
    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.response_job)
    assert shaft.params == base and not shaft.alert.visible
    # the counts are typed too (balancers, balls, unbalances: the page follows them)
    assert not any(shaft.parameters.inputs[k].disabled for k in ("balancers", "unbalances"))


def test_a_cancelled_start_up_comparison_stops_at_once_and_is_not_kept(dash):
    from autobalancer.app import cache

    dash.runs.value = 3
    future = dash.startup_job.start(
        lambda _emit, cancelled: cache.cached_startup(dash.params, 3, cancelled)
    )
    start = time.monotonic()
    dash.startup_job.cancel()  # as a newer input or a closed tab does
    future.result(timeout=30)
    assert time.monotonic() - start < 5  # the full comparison takes tens of seconds
    assert cache.STARTUPS.get((dash.params, 3)) is None


def test_a_new_balancer_position_shows_a_quick_diagram_then_the_full_one(shaft):
    """The quick diagram (every QUICK_STEP-th speed, no searches, Newton's method started
    from the branch shown) agrees with the full one at its speeds, which follows."""
    from autobalancer.app.cache import shaft_grid
    from autobalancer.app.shaft_section import QUICK_STEP
    from autobalancer.shaft.branch import stability_sweep

    shown = []
    show = shaft.job.on_partial
    shaft.job.on_partial = lambda computed: (shown.append(computed), show(computed))
    try:
        shaft.inputs.param.update(omega=300.0, ball_damping=3.6, z1=0.45, z2=1.5)
        assert not shaft.alert.visible
        wait_for(shaft.job)
    finally:
        shaft.job.on_partial = show
    sweeps = [computed[1] for computed in shown]
    speeds = shaft_grid(shaft.base)
    assert len(sweeps[0].omega) == len(speeds[::QUICK_STEP])
    assert all(len(s.omega) == speeds.size for s in sweeps[1:]) and len(sweeps) >= 2
    params = shaft.params
    full = stability_sweep(params, speeds)
    for name in ("omega", "max_real_eigenvalue", "stable"):
        np.testing.assert_array_equal(getattr(sweeps[-1], name), getattr(full, name))
    assert shown[-1][3] is not None  # and the (ω, D) map
    np.testing.assert_allclose(
        sweeps[0].max_real_eigenvalue,
        full.max_real_eigenvalue[::QUICK_STEP],
        rtol=1e-6,
        atol=1e-8,
    )


def test_shaft_summary_without_a_balanced_state_says_why_and_where_the_balls_rest():
    """Balancer 1 at 0.9 m, next to the unbalance: its balls cannot supply the correction
    that would hold its station still, so there is no balanced state; the summary says so
    and shows the stable state the rotor comes to instead (a state that time responses
    settle at: tests/test_shaft_family.py)."""
    from autobalancer.app.summaries import shaft_summary
    from autobalancer.shaft.equilibria import find_equilibria

    params = load("flexible-shaft").params.replace(balancer_z=(0.9, 1.5))
    found = find_equilibria(params)
    assert found.no_balance_reason and "balancer 1's balls" in found.no_balance_reason
    text = shaft_summary(params, None, found, 52.5)
    assert text.startswith("**No balanced state** at ω = 300 rad/s")
    assert found.no_balance_reason in text
    stable = next(e for e in found.equilibria if e.stable)
    assert "| unbalanced state | stable |" in text
    assert f"{stable.target_function_mm2:.4g} mm²" in text


def test_a_machine_of_ones_own_gets_its_own_speed_range():
    """ROSS's example rotor at 600 rad/s (the preset ross-example): the stability diagram,
    the (ω, D) map and the speed slider reach twice its speed (paper 000's rotor keeps
    10 to 330 rad/s), so the dashed line of ω and the star lie on the plots."""
    from autobalancer.app.shaft_section import ShaftSection

    section = ShaftSection("ross-example", t_end=0.1)
    wait_for(section.job)
    assert section.plot.sweep.omega[0] == 10.0 and section.plot.sweep.omega[-1] == 1200.0
    assert section.map_plot.result.omega.max() == 1200.0
    assert section.inputs.param["omega"].softbounds == (10.0, 1200.0)
    assert section.plot.line("Speed").location == 600.0
    assert "balanced state" in section.summary.object
    # Outside a server a job draws its result on its worker thread: the shapes and the
    # Campbell diagram of this section must be drawn before another section draws its
    # plots (HoloViews' rendering is not thread-safe; the server draws on its event loop).
    for job in (section.shapes_job, section.campbell_job):
        wait_for(job)
    paper = ShaftSection(t_end=0.1)
    assert paper.inputs.param["omega"].softbounds == (10.0, 330.0)


def test_balancers_are_added_and_removed_in_the_card():
    """Typing a number of balancers in the card: a new balancer starts where the last one
    is (its slider appears), lists typed per balancer keep their items and repeat the last,
    a removed one's slider hides; outside 1 to 4 the alert says why and the results stay."""
    from autobalancer.app.shaft_section import ShaftSection
    from autobalancer.shaft.equilibria import balanced_equilibrium

    section = ShaftSection(t_end=0.1)
    wait_for(section.job)
    card = section.parameters.inputs
    card["ball_mass"].value = "0.51, 0.4"
    wait_for(section.job)
    card["balancers"].value = "3"
    wait_for(section.job)
    assert not section.alert.visible
    assert section.params.balancers == 3 and section.params.balancer_z == (0.5, 1.5, 1.5)
    assert section.params.ball_mass == (0.51, 0.4, 0.4) and card["ball_mass"].value == (
        "0.51, 0.4, 0.4"
    )
    assert [section.sliders[f"z{k}"].visible for k in range(1, 5)] == [True, True, True, False]
    with param.edit_constant(section.sliders["z3"]):  # onto balancer 1 (there is a
        section.sliders["z3"].param.update(value=0.5, value_throttled=0.5)  # balanced state)
    wait_for(section.job)
    assert section.params.balancer_z == (0.5, 1.5, 0.5)
    want = balanced_equilibrium(section.params)
    assert f"{want.target_function_mm2:.4g} mm²" in section.summary.object
    card["balancers"].value = "1"
    wait_for(section.job)
    assert section.params.balancers == 1 and section.params.balancer_z == (0.5,)
    assert [section.sliders[f"z{k}"].visible for k in range(1, 5)] == [True, False, False, False]
    shown = section.params
    card["balancers"].value = "5"
    assert section.alert.visible and "1 to 4 balancers (got 5)" in section.alert.object
    assert section.params == shown


# -- the engineer's workflow: pinned cases, named downloads, kept colours (issue 14) -----------


def _legend_labels(fig) -> list[str]:
    """The labels of the visible legend items of a Bokeh figure."""
    return [i.label.value for legend in fig.legend for i in legend.items if i.visible]


def test_a_pinned_case_is_drawn_beside_later_responses_and_diagrams_until_unpinned(shaft):
    """Pin the case shown, then a new ω: the time responses show the new run and, faint,
    the pinned one (the views' figure of both, named by the pinned values in the legend);
    a new D: the stability diagram shows the new curve and the pinned one. Unpin clears."""
    from autobalancer.app.shaft_section import case_label
    from autobalancer.app.widgets import page_title

    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.response_job)
    old, t_end, old_sweep = shaft.response, shaft.t_end.value, shaft.sweep
    shaft.pin_case()
    assert not shaft.unpin.disabled
    label = "ω = 300 rad/s,\nD = 3.6 N m s, z = 0.5, 1.5 m"  # two lines
    assert case_label(shaft.params) == label
    assert f"pinned: {label}" in _legend_labels(shaft.whirl_plot.bokeh)
    assert "pinned: D = 3.6 N m s, z = 0.5, 1.5 m" in _legend_labels(shaft.plot.bokeh)
    release(shaft, shaft.sliders["omega"], 280.0)
    wait_for(shaft.response_job)
    new = shaft.response
    whirl = shaft.whirl_plot
    assert f"pinned: {label}" in _legend_labels(whirl.bokeh)
    assert "rs1 with balls" in _legend_labels(whirl.bokeh)
    current, pinned = whirl.source("Whirl_rs1").data, whirl.source("Pinned_Whirl_rs1").data
    assert len(current["t"]) == len(pinned["t"]) == 2 * len(new["t"])
    np.testing.assert_allclose(pinned["whirl"][1::2], 1e3 * old["rs1_max"])
    np.testing.assert_allclose(current["whirl"][1::2], 1e3 * new["rs1_max"])
    assert not np.allclose(current["whirl"], pinned["whirl"])  # another speed, another run
    assert "Pinned_Whirl_rs1_free" not in whirl._handles  # the run with balls only
    pin = (old, t_end, label)
    want = render(figures.shaft_whirl_figure(new, t_end, height=480, pinned=pin))
    whirl.bokeh.y_range = want.y_range  # the live axis follows the data
    want.title.text = page_title(want.title.text)
    _assert_same_figure(whirl.bokeh, want)
    angles = shaft.angle_plot
    np.testing.assert_allclose(
        angles.source("Pinned_Angle_phi11").data["phi"], np.degrees(old["phi11"])
    )
    # A new drag: a new curve in the diagram beside the pinned one, the views' figure.
    release(shaft, shaft.sliders["ball_damping"], 5.0)
    diagram = shaft.plot
    np.testing.assert_array_equal(
        diagram.source("Pinned_Growth").data["max_real_eigenvalue"],
        old_sweep.max_real_eigenvalue,
    )
    assert not np.allclose(
        diagram.source("Growth").data["max_real_eigenvalue"],
        old_sweep.max_real_eigenvalue,
        equal_nan=True,
    )
    pin = (old_sweep, "D = 3.6 N m s, z = 0.5, 1.5 m")
    want = render(
        figures.stability_figure(
            shaft.sweep, diagram.natural_frequency, 280.0, width=640, height=400, pinned=pin
        )
    )
    diagram.bokeh.y_range = want.y_range
    want.title.text = page_title(want.title.text)
    _assert_same_figure(diagram.bokeh, want)
    # Pinned while the responses run: they are pinned once they have run to their end.
    shaft.t_end.value = 3.0  # a run of a few tenths of a second, not cached
    assert shaft.response == {}
    shaft.pin_case()
    wait_for(shaft.response_job)
    assert len(whirl.source("Pinned_Whirl_rs1").data["t"]) == 2 * len(shaft.response["t"])
    assert f"pinned: {case_label(shaft.params)}" in _legend_labels(whirl.bokeh)
    # Unpin: the plots show the current case alone again.
    shaft.unpin_case()
    assert shaft.unpin.disabled and shaft.pinned is None
    for plot in (diagram, whirl, angles):
        assert not any(name.startswith("Pinned_") for name in plot._handles)
        assert not any(text.startswith("pinned") for text in _legend_labels(plot.bokeh))
    shaft.t_end.value = 0.1
    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.response_job)


def test_a_run_pinned_while_another_streams_keeps_the_rows_shown():
    """Pinning a case while a run streams draws the rows that arrived so far again (in a
    new figure, beside the pinned run); the rows after them are appended as before."""
    from autobalancer.app.live_plot import LiveResponse
    from autobalancer.shaft.response import pair_columns, stream_pair

    shaft = load("flexible-shaft").params
    blocks = list(stream_pair(shaft, 0.05, chunk=10))
    table = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}
    live = LiveResponse(figures.ball_angle_frame, figures.ball_angle_overlay, width=720, height=320)
    live.start(pair_columns(shaft), 0.05)
    for block in blocks[:2]:
        live.append(block)
    first = live.bokeh
    live.pin(table, 0.05, "ω = 300 rad/s")
    assert live.bokeh is not first and live.pane.object is live.bokeh
    rows = sum(len(b["t"]) for b in blocks[:2])
    assert len(live.source("Angle_phi11").data["t"]) == rows
    for block in blocks[2:]:
        live.append(block)
    assert len(live.source("Angle_phi11").data["t"]) == len(table["t"])
    assert len(live.source("Pinned_Angle_phi11").data["t"]) == len(table["t"])  # not twice
    want = render(figures.ball_angle_figure(table, 0.05, pinned=(table, 0.05, "ω = 300 rad/s")))
    live.bokeh.y_range = want.y_range
    _assert_same_figure(live.bokeh, want)
    # one legend entry for all the pinned curves, in the balls' colours, faint
    assert _legend_labels(live.bokeh) == ["φ11", "φ12", "φ21", "φ22", "pinned: ω = 300 rad/s"]


def test_download_file_names_carry_the_case_in_safe_characters(dash, shaft):
    """Every download's file is named after the inputs of its data when it is clicked:
    letters, digits, '-', '_' and '.' only."""
    import re

    from autobalancer.app.widgets import case_filename

    assert (
        case_filename("a b/é", {"μ": (0.5, 0.5), "x": [1e-6, 2.5e5], "y": -2.0}, "c s v")
        == "ab_-0.5_x-1e-06-2.5e05_y--2.csv"
    )
    release(dash, dash.sliders["omega"], 250.5)
    names = {}
    for download in (dash.download_parameters, dash.download_data):
        download.callback()
        names[download.label] = download.filename
    assert names == {
        "Download parameters (TOML)": "friction-parameters_Omega-250.5_mu-0.00275_c-1e-05.toml",
        "Download map data (CSV)": "equilibrium-set_Omega-250.5_mu-0.00275.csv",
    }
    release(dash, dash.sliders["mu"], 0.004)
    dash.download_data.callback()  # the name follows the inputs
    assert dash.download_data.filename == "equilibrium-set_Omega-250.5_mu-0.004.csv"

    shaft.reset_inputs()
    wait_for(shaft.job)
    wait_for(shaft.response_job)
    expected = {
        shaft.download_parameters: "shaft-parameters_omega-300_D-3.6_z-0.5-1.5.toml",
        shaft.download_responses: "shaft-responses_omega-300_D-3.6_z-0.5-1.5.csv",
        shaft.download_data: "shaft-stability_D-3.6_z-0.5-1.5.csv",
        shaft.download_map: "shaft-stability-map_z-0.5-1.5.csv",
        shaft.download_friction: "shaft-friction-set_omega-300_D-3.6_z-0.5-1.5_mu-0.01.csv",
    }
    for download, name in expected.items():
        download.callback()
        assert download.filename == name
        assert re.fullmatch(r"[A-Za-z0-9._-]+", download.filename)


def test_a_kept_colour_range_stays_and_a_cleared_one_follows_the_map(dash, shaft):
    """ "Keep the colour range" freezes the colours of a map for new inputs; cleared, the
    map is coloured by its own range again, at once."""
    (box, _tip) = dash.keep_range.objects
    mapper = dash.plot._handles["Amplitude"]["color_mapper"]
    release(dash, dash.sliders["omega"], 230.0)
    kept = (mapper.low, mapper.high)
    assert kept == dash.plot.frame.color_range
    box.value = True
    release(dash, dash.sliders["omega"], 330.0)
    own = figures.equilibrium_set_frame(dash.result).color_range
    assert own != kept and (mapper.low, mapper.high) == kept
    box.value = False
    assert (mapper.low, mapper.high) == own == dash.plot.frame.color_range
    release(dash, dash.sliders["omega"], 230.0)  # and follows again
    assert (mapper.low, mapper.high) == kept

    shaft.reset_inputs()
    wait_for(shaft.job)
    friction = shaft.friction_plot
    mapper = friction._handles["Target"]["color_mapper"]
    kept = (mapper.low, mapper.high)
    shaft.keep_friction_range.objects[0].value = True
    release(shaft, shaft.sliders["omega"], 280.0)  # (its range is the plane's at any μ)
    own = figures.shaft_friction_set_frame(shaft.friction).color_range
    assert own != kept and (mapper.low, mapper.high) == kept
    shaft.keep_friction_range.objects[0].value = False
    assert (mapper.low, mapper.high) == own
    stability = shaft.map_plot
    mapper = stability._handles["Growth_map"]["color_mapper"]
    kept = (mapper.low, mapper.high)
    shaft.keep_map_range.objects[0].value = True
    release(shaft, shaft.sliders["z1"], 0.6)  # a new rotor: a new map
    own = figures.stability_map_frame(stability.result).color_range
    assert own != kept and (mapper.low, mapper.high) == kept
    shaft.keep_map_range.objects[0].value = False
    assert (mapper.low, mapper.high) == own
    shaft.reset_inputs()
    wait_for(shaft.job)


def test_a_pinned_stick_slip_run_is_drawn_beside_later_runs(dash):
    """Pin a stick-slip run, then another seed: the whirl amplitude of the new run and,
    faint, the pinned one, named by its values in the legend; Unpin clears it. The file of
    the run is named after its inputs and seed."""
    dash.sim_t_max.value = 0.2
    dash.seed.value = 1
    assert dash.run_stick_slip()
    wait_for(dash.sim_job)
    assert dash.pin_run.disabled is False and dash.unpin_run.disabled
    first = dash.sim_result
    dash.download_run.callback()
    assert dash.download_run.filename == (
        "stick-slip-run_Omega-216.4_mu-0.00275_c-1e-05_seed-1.csv"
    )
    dash.pin_stick_slip()
    dash.seed.value = 2
    assert dash.run_stick_slip()
    wait_for(dash.sim_job)
    top = hv.render(dash.sim_plot.object.values()[0], backend="bokeh")
    label = "pinned: run 1 at Ω = 216.4 rad/s,\nμ = 0.00275, c = 1e-05 N m s"
    assert [i.label.value for i in top.legend[0].items] == ["with balancer", label]
    curves = {i.label.value: i.renderers[0].data_source.data for i in top.legend[0].items}
    np.testing.assert_allclose(curves[label]["amplitude"], 1e6 * first.trajectory.amplitude)
    new = dash.sim_result.trajectory.amplitude
    np.testing.assert_allclose(curves["with balancer"]["amplitude"], 1e6 * new)
    assert not np.allclose(new[-10:], first.trajectory.amplitude[-10:])  # another start
    dash.unpin_stick_slip()
    top = hv.render(dash.sim_plot.object.values()[0], backend="bokeh")
    assert top.legend == [] or not any(
        i.label.value.startswith("pinned") for i in top.legend[0].items
    )
    assert dash.unpin_run.disabled
