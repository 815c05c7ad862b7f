"""HoloViews figures of the ball balancers, built from result objects.

Every function here is pure: it takes results of :mod:`autobalancer.friction` or
:mod:`autobalancer.shaft` and returns HoloViews elements styled for both the Bokeh backend
(the dashboard, HTML) and the matplotlib backend (PNG and SVG without a browser, see
:mod:`autobalancer.export`); backend-only options are set per backend. Nothing here
creates widgets or imports Panel, so the same functions serve the dashboard and headless
exporters (``holoviews.save(figure, "map.html")``).

Units on the figures: angles in degrees, whirl amplitudes of the dry-friction balancer in
micrometres and whirl radii of the flexible shaft in millimetres, speeds in rad/s, time in s,
eigenvalues in 1/s, ball drag in N m s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import contourpy
import holoviews as hv
import holoviews.plotting.bokeh  # registers the Bokeh backend that the styles target
import holoviews.plotting.mpl  # registers matplotlib (loaded second: Bokeh stays current)
import numpy as np
from numpy.typing import NDArray

from autobalancer.friction.basins import BasinMap
from autobalancer.friction.equilibrium_set import EquilibriumSetMap, SetFractionSweep
from autobalancer.friction.simulation import StickSlipResult, Trajectory
from autobalancer.friction.startup import StartupComparison
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.naming import STATION_KINDS, TARGET_STATIONS
from autobalancer.naming import target_function_mm2 as target_of
from autobalancer.shaft.branch import StabilityMap, StabilitySweep
from autobalancer.shaft.campbell_diagram import CampbellDiagram
from autobalancer.shaft.forced_response import UnbalanceResponse
from autobalancer.shaft.friction_set import ShaftFrictionSet
from autobalancer.shaft.placement import PlacementDesign
from autobalancer.shaft.shapes import DeflectedShape, ModeShapes

# Bokeh draws the figures on a 2D canvas, not with WebGL (HoloViews' default): a WebGL
# plot is copied to the page's canvas on every redraw, which without a GPU (software GL,
# a headless browser) cost about 0.2 s per update of the equilibrium-set map, and a
# browser keeps only a few WebGL contexts per page.
hv.renderer("bokeh").webgl = False

__all__ = [
    "AMPLITUDE",
    "BETA1",
    "BETA2",
    "CONTOUR_LABEL",
    "CONTOUR_STYLE",
    "EQUILIBRIA_LABELS",
    "MAP_TICKS",
    "MARKER_STYLES",
    "PINNED",
    "Frame",
    "amplitude_field",
    "ball_angle_figure",
    "ball_angle_frame",
    "ball_angle_overlay",
    "basin_map_figure",
    "basin_map_title",
    "basin_set_outline",
    "campbell_figure",
    "deflected_shape_figure",
    "deflected_shape_frame",
    "deflected_shape_overlay",
    "equilibria_rows",
    "equilibrium_set_figure",
    "equilibrium_set_frame",
    "equilibrium_set_layout",
    "equilibrium_set_overlay",
    "equilibrium_set_title",
    "format_mu",
    "mode_shapes_figure",
    "mode_shapes_frame",
    "mode_shapes_overlay",
    "no_balancer_lines",
    "pinned_frame",
    "placement_figure",
    "placement_title",
    "response_cases_figure",
    "resting_points",
    "set_fraction_figure",
    "shaft_friction_set_figure",
    "shaft_friction_set_frame",
    "shaft_friction_set_overlay",
    "shaft_friction_set_title",
    "shaft_response_figure",
    "shaft_whirl_figure",
    "shaft_whirl_frame",
    "shaft_whirl_overlay",
    "stability_figure",
    "stability_frame",
    "stability_map_figure",
    "stability_map_frame",
    "stability_map_overlay",
    "stability_overlay",
    "startup_figure",
    "stick_slip_figure",
    "stick_slip_title",
    "target_function_mm2",
    "unbalance_response_figure",
]

#: Micrometres per metre.
UM_PER_M = 1e6


@dataclass(frozen=True)
class Frame:
    """What a figure shows of one result: the data that change when the dashboard's live
    plot (:mod:`autobalancer.app.live_plot`) shows a new result in the same figure.

    A figure with a frame is built by its ``*_overlay(frame)`` function, the one definition
    of its layers, styles and labels; its ``*_figure(result, ...)`` is
    ``*_overlay(*_frame(result, ...))``. Each layer is a HoloViews element whose ``group``
    is its key in :attr:`layers` (or :attr:`lines`), so the live plot finds the Bokeh data
    source that HoloViews made of it.

    Attributes
    ----------
    title : str
    layers : dict[str, dict[str, Any]]
        Layer name → its columns, named as the element's dimensions (points and curves:
        one array per dimension; an image: ``x`` and ``y``, equally spaced pixel centres,
        and ``z`` (len(y), len(x)); a path: ``xs`` and ``ys``, lists of arrays). A layer
        given empty is drawn empty (it stays in the figure for the next frame).
    lines : dict[str, float | None]
        Vertical line name → its position on the horizontal axis (None: not drawn).
    color_range : tuple[float, float] or None
        The colour scale's (low, high) of the image layer.
    extent : tuple[float, float] or None
        The horizontal axis' range; None: the range HoloViews gives the data.
    labels : dict[str, str]
        Layer name → its legend label where that depends on the data (else the figure's).
    """

    title: str
    layers: dict[str, dict[str, Any]]
    lines: dict[str, float | None] = field(default_factory=dict)
    color_range: tuple[float, float] | None = None
    extent: tuple[float, float] | None = None
    labels: dict[str, str] = field(default_factory=dict)


#: Prefix of the layers of a pinned case (:func:`pinned_frame`).
PINNED = "Pinned_"
#: Style of a pinned case's curves: its own colours, faint and wide (under the current
#: case's lines, which they would otherwise hide where the two agree).
PINNED_STYLE = {"alpha": 0.35, "line_width": 5}
PINNED_MPL_STYLE = {"alpha": 0.35, "linewidth": 4}


def pinned_frame(
    frame: Frame, case: Frame | None, label: str, layers: Iterable[str] | None = None
) -> Frame:
    """``frame`` with the curves of another ``case`` of the same figure (its frame; None:
    ``frame`` as it is) drawn too: each layer of ``case`` (those in ``layers``, by default
    all) as the layer ``Pinned_<name>``, faint in its own colour, and one legend entry
    ``pinned: <label>`` for them all (``label`` names the case's values, e.g.
    "ω = 300 rad/s, D = 3.6 N m s"). The overlays of the curve figures draw such layers
    (:func:`stability_overlay`, :func:`shaft_whirl_overlay`, :func:`ball_angle_overlay`)."""
    if case is None:
        return frame
    names = list(case.layers if layers is None else layers)
    extra = {PINNED + name: case.layers[name] for name in names}
    labels = dict.fromkeys(extra, f"pinned: {label}")
    return dataclasses.replace(
        frame, layers={**frame.layers, **extra}, labels={**frame.labels, **labels}
    )


def _pinned_curves(
    frame: Frame, kdims: list, vdims: list, color: Callable[[str], str]
) -> list[hv.Curve]:
    """The curves of the pinned layers of ``frame`` (:func:`pinned_frame`; columns named as
    ``kdims`` + ``vdims``), each in the ``color`` of the layer it pins (its name)."""
    names = [d.name for d in kdims + vdims]
    curves = []
    for name, layer in frame.layers.items():
        if name.startswith(PINNED):
            shade = color(name.removeprefix(PINNED))
            curves.append(
                hv.Curve(
                    tuple(layer[n] for n in names),
                    kdims=kdims,
                    vdims=vdims,
                    group=name,
                    label=frame.labels[name],
                )
                .opts(color=shade, **PINNED_STYLE, backend="bokeh")
                .opts(color=shade, **PINNED_MPL_STYLE, backend="matplotlib")
            )
    return curves


def _points(columns: dict[str, Any], kdims: list, vdims: list, *, group: str, label: str = ""):
    """A HoloViews Points layer of a frame's columns (named as ``kdims`` + ``vdims``)."""
    names = [d.name for d in kdims + vdims]
    return hv.Points(
        {n: columns[n] for n in names}, kdims=kdims, vdims=vdims, group=group, label=label
    )


BETA1 = hv.Dimension("beta1", label="β₁, ball 1 from the unbalance", unit="deg", range=(0, 360))
BETA2 = hv.Dimension("beta2", label="β₂, ball 2 from the unbalance", unit="deg", range=(0, 360))
AMPLITUDE = hv.Dimension("amplitude", label="whirl amplitude a", unit="µm")
KIND = hv.Dimension("kind", label="equilibrium")
BETA = hv.Dimension("beta", label="β, ball angle from the unbalance", unit="deg")
OMEGA = hv.Dimension("omega", label="ω, drive speed", unit="rad/s")
MAX_RE = hv.Dimension("max_real_eigenvalue", label="max Re λ", unit="1/s")
BALL_DAMPING = hv.Dimension("ball_damping", label="D, ball drag", unit="N m s")
FRACTION = hv.Dimension("fraction", label="fraction of the (β₁, β₂) plane", range=(0, 1.02))
SWEEP_DIMS = {
    "omega": hv.Dimension("value", label="Ω, drive speed", unit="rad/s"),
    "mu": hv.Dimension("value", label="μ, Coulomb friction coefficient"),
}

#: Marker colour of the viscous equilibria (stands out on viridis and on white).
MARKER_COLOR = "#e4003b"


def format_mu(mu: Sequence[float]) -> str:
    """μ for a title: one number when every ball has the same value, else a tuple."""
    values = tuple(float(v) for v in mu)
    if values and all(v == values[0] for v in values):
        return f"{values[0]:.4g}"
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def amplitude_field(
    result: EquilibriumSetMap, masked: bool
) -> tuple[NDArray, NDArray, NDArray, tuple[float, float]]:
    """β1 and β2 (deg), the whirl amplitude (µm, float32, rows = β2, columns = β1) and its
    colour range; NaN outside the set when ``masked``.

    The colour range is that of the amplitudes in the set when ``masked`` (of the whole plane
    when the set is empty: an all-NaN image has no range), else of the whole plane
    (:func:`equilibrium_set_frame` draws this).
    """
    x = np.degrees(result.beta1)
    y = np.degrees(result.beta2)
    # Rows = y = beta2, columns = x = beta1; in_set is indexed [beta1, beta2].
    # float32 (7 digits, far more than the map resolves) halves what the browser receives.
    z = (result.amplitude.T * UM_PER_M).astype(np.float32)
    shown = z
    if masked:
        inside = result.in_set.T
        shown = z[inside] if inside.any() else z
        z = np.where(inside, z, np.float32(np.nan))
    return x, y, z, (float(np.nanmin(shown)), float(np.nanmax(shown)))


def colour_range(span: tuple[float, float]) -> tuple[float, float]:
    """A colour scale's range of data spanning ``span``: the span, widened by 1 either side
    when it has no width (a constant image still needs a range)."""
    low, high = span
    return (low, high) if high > low else (low - 0.5, high + 0.5)


#: Label of the no-balancer contour (the same for every map: a plot updated in place keeps
#: its layers; the value of a₀ is in the dashboard's summary).
CONTOUR_LABEL = "a = a₀, the whirl without balancer"


def equilibrium_set_title(result: EquilibriumSetMap) -> str:
    """Title of an equilibrium-set map: Ω and μ."""
    return f"Equilibrium set at Ω = {result.omega:.4g} rad/s, μ = {format_mu(result.mu)}"


def no_balancer_lines(result: EquilibriumSetMap) -> tuple[list[NDArray], list[NDArray]]:
    """The line a(β1, β2) = a₀, the amplitude without balancer, over the whole plane, as
    Bokeh ``MultiLine`` columns: one path of β1 and β2 (deg) whose pieces are separated by
    NaN (empty lists when the amplitude never crosses a₀). The HoloViews figure
    (:func:`equilibrium_set_overlay`) draws it."""
    x, y, z, _span = amplitude_field(result, masked=False)
    return level_lines(x, y, z, result.amplitude_without_abb * UM_PER_M)


def level_lines(x: NDArray, y: NDArray, z: NDArray, level: float) -> tuple[list, list]:
    """The line z(x, y) = ``level`` of a field z (rows y, columns x) as Bokeh
    ``MultiLine`` columns: one path whose pieces are separated by NaN (empty lists when z
    never crosses the level)."""
    if not (math.isfinite(level) and np.nanmin(z) < level < np.nanmax(z)):
        return [], []
    pieces = contourpy.contour_generator(x, y, z, line_type="Separate").lines(level)
    if not pieces:
        return [], []
    gap = np.full((1, 2), np.nan)
    path = np.concatenate([part for piece in pieces for part in (gap, piece)][1:])
    return [path[:, 0].copy()], [path[:, 1].copy()]


def equilibria_rows(
    equilibria: Iterable[ViscousEquilibrium], stable: bool
) -> list[tuple[float, float, float, str]]:
    """(β1 deg in [0, 360), β2 deg, amplitude µm, kind) of the stable or the unstable
    viscous equilibria (two-ball ones)."""
    return [
        (
            math.degrees(e.beta[0]) % 360.0,
            math.degrees(e.beta[1]) % 360.0,
            e.amplitude * UM_PER_M,
            e.kind,
        )
        for e in equilibria
        if len(e.beta) == 2 and bool(e.stable) == stable
    ]


#: Legend labels of the viscous equilibria, stable and unstable.
EQUILIBRIA_LABELS = {True: "viscous balancer: stable", False: "viscous balancer: unstable"}

#: Bokeh styles of the map's layers (the HoloViews figure and the live map share them).
CONTOUR_STYLE = {"color": "white", "line_width": 2.5, "line_dash": "dashed"}
MARKER_STYLES = {
    True: {"marker": "star", "size": 18, "color": MARKER_COLOR, "line_color": "white"},
    False: {
        "marker": "circle",
        "size": 12,
        "fill_alpha": 0.0,
        "line_color": MARKER_COLOR,
        "line_width": 2.5,
    },
}
#: Ticks of both axes of the map (deg).
MAP_TICKS = list(range(0, 361, 60))


def _rows_columns(rows, names: Sequence[str]) -> dict[str, Any]:
    """Rows of values as columns ``names`` (float arrays; a column ``kind``: a list)."""
    columns = list(zip(*rows, strict=True)) if len(rows) else [()] * len(names)
    return {
        n: list(c) if n == "kind" else np.asarray(c, dtype=float)
        for n, c in zip(names, columns, strict=True)
    }


#: The layers of the equilibrium-set map: the stable and unstable viscous equilibria.
EQUILIBRIA_LAYERS = {True: "Stable_equilibria", False: "Unstable_equilibria"}


def equilibrium_set_frame(
    result: EquilibriumSetMap,
    equilibria: Iterable[ViscousEquilibrium] | None = None,
    rests: tuple[NDArray, NDArray] | None = None,
) -> Frame:
    """The data of an equilibrium-set map (:func:`equilibrium_set_overlay`): the amplitude
    (µm) in the set (:func:`amplitude_field`), the line a = a₀ (:func:`no_balancer_lines`),
    the viscous ``equilibria`` (layers only when given) and the resting positions ``rests``
    (ball angles (runs, 2) rad, amplitudes (runs,) m; a layer only when given)."""
    x, y, z, span = amplitude_field(result, masked=True)
    xs, ys = no_balancer_lines(result)
    layers: dict[str, dict[str, Any]] = {
        "Amplitude": {"x": x, "y": y, "z": z},
        "No_balancer": {"xs": xs, "ys": ys},
    }
    names = ("beta1", "beta2", "amplitude", "kind")
    if equilibria is not None:
        equilibria = list(equilibria)
        for stable, layer in EQUILIBRIA_LAYERS.items():
            layers[layer] = _rows_columns(equilibria_rows(equilibria, stable), names)
    if rests is not None:
        layers["Rests"] = _rows_columns(resting_rows(*rests), names[:3])
    return Frame(equilibrium_set_title(result), layers, color_range=colour_range(span))


def equilibrium_set_overlay(
    frame: Frame, *, width: int = 680, height: int = 640, legend: str | None = "bottom"
) -> hv.Overlay:
    """The equilibrium-set map of ``frame`` (:func:`equilibrium_set_frame`); see
    :func:`equilibrium_set_figure`."""
    layers = frame.layers
    image = layers["Amplitude"]
    colours = {"cmap": "viridis", "colorbar": True, "clim": frame.color_range}
    axes = {"xticks": MAP_TICKS, "yticks": MAP_TICKS}
    amplitude = (
        hv.Image(
            (image["x"], image["y"], image["z"]),
            kdims=[BETA1, BETA2],
            # The range given: HoloViews' own of an all-NaN image (an empty set) warns.
            vdims=[AMPLITUDE.clone(range=frame.color_range)],
            group="Amplitude",
        )
        .opts(
            **colours,
            **axes,
            clipping_colors={"NaN": "transparent"},
            tools=["hover"],
            width=width,
            height=height,
            backend="bokeh",
        )
        .opts(**colours, **axes, clipping_colors={"NaN": "white"}, backend="matplotlib")
    )
    paths = layers["No_balancer"]
    line = (
        hv.Contours(
            [{"beta1": x, "beta2": y} for x, y in zip(paths["xs"], paths["ys"], strict=True)],
            kdims=[BETA1, BETA2],
            group="No_balancer",
            label=CONTOUR_LABEL,
        )
        .opts(**CONTOUR_STYLE, backend="bokeh")
        .opts(color="black", linewidth=1.5, linestyle="dashed", backend="matplotlib")
    )
    elements: list[hv.Element] = [amplitude, line]
    mpl_markers = {
        True: {"marker": "*", "s": 220, "color": MARKER_COLOR, "edgecolors": "white"},
        False: {
            "marker": "o",
            "s": 90,
            "facecolors": "none",
            "edgecolors": MARKER_COLOR,
            "linewidth": 2,
        },
    }
    dims = [BETA1, BETA2], [AMPLITUDE, KIND]
    for stable, layer in EQUILIBRIA_LAYERS.items():
        if layer in layers:
            points = _points(layers[layer], *dims, group=layer, label=EQUILIBRIA_LABELS[stable])
            elements.append(
                points.opts(**MARKER_STYLES[stable], tools=["hover"], backend="bokeh").opts(
                    **mpl_markers[stable], backend="matplotlib"
                )
            )
    if "Rests" in layers:
        points = _points(layers["Rests"], [BETA1, BETA2], [AMPLITUDE], group="Rests")
        elements.append(_resting_style(points.relabel(RESTING_LABEL)))
    return (
        hv.Overlay(elements)
        .opts(
            title=frame.title,
            legend_position=legend or "bottom",
            legend_cols=1,  # one entry a row: within the width of a map 300 px wide
            # a grey ground: the white line a = a0 shows in the legend
            legend_opts={"background_fill_color": "#a8a8a8", "background_fill_alpha": 1.0},
            show_legend=legend is not None,
            backend="bokeh",
        )
        .opts(
            title=frame.title,
            legend_position="bottom",
            legend_cols=1,
            show_legend=True,
            fig_inches=(width / 100, height / 100),
            aspect="square",
            backend="matplotlib",
        )
    )


def equilibrium_set_figure(
    result: EquilibriumSetMap,
    equilibria: Iterable[ViscousEquilibrium] | None = None,
    *,
    width: int = 680,
    height: int = 640,
    legend: str | None = "bottom",
    rests: tuple[NDArray, NDArray] | None = None,
) -> hv.Overlay:
    """Map of the equilibrium set over (β1, β2), coloured by whirl amplitude.

    Layers: the amplitude (µm) where both balls can rest under dry friction, blank (NaN)
    elsewhere; a dashed contour at the amplitude without balancer; when ``equilibria`` is
    given, the viscous equilibria (stable: filled star, unstable: open circle); when
    ``rests`` is given (ball angles (runs, 2) rad, amplitudes (runs,) m), where simulated
    runs came to rest (:func:`resting_points`). The title gives Ω and μ. ``width`` and
    ``height`` (pixels) include the axes, colour bar and legend; ``legend`` is its Bokeh
    position (None: no legend).
    """
    frame = equilibrium_set_frame(result, equilibria, rests)
    return equilibrium_set_overlay(frame, width=width, height=height, legend=legend)


def equilibrium_set_layout(
    results: Sequence[EquilibriumSetMap],
    equilibria: Sequence[Iterable[ViscousEquilibrium] | None] | None = None,
    *,
    cols: int = 2,
    width: int = 420,
    height: int = 400,
) -> hv.Layout:
    """Several equilibrium-set maps side by side (paper 001, Figs. 11 and 12).

    ``equilibria`` gives the viscous equilibria of each map (or None); ``width`` and
    ``height`` (pixels) are per panel.
    """
    if equilibria is None:
        equilibria = [None] * len(results)
    small = {"title": 9, "labels": 8, "xticks": 8, "yticks": 8, "cticks": 8}
    panels = [
        equilibrium_set_figure(r, e, width=width, height=height).opts(
            show_legend=False, fontsize=small, backend="matplotlib"
        )
        for r, e in zip(results, equilibria, strict=True)
    ]
    return (
        hv.Layout(panels)
        .cols(cols)
        .opts(shared_axes=False, backend="bokeh")
        .opts(sublabel_format="", shared_axes=False, backend="matplotlib")
    )


#: Marker and legend label of simulated resting positions on the (β1, β2) map.
RESTING_STYLE = {"marker": "circle", "size": 6, "color": "black", "line_color": "white"}
RESTING_LABEL = "simulated rest"


def resting_rows(beta: NDArray, amplitude: NDArray) -> NDArray:
    """(β1, β2) in degrees within [0, 360) and the amplitude in µm of resting positions:
    ball angles ``beta`` (runs, 2) in rad, ``amplitude`` (runs,) in m."""
    beta = np.asarray(beta, dtype=float).reshape(-1, 2)
    return np.column_stack(
        [np.degrees(np.mod(beta, 2 * np.pi)), np.asarray(amplitude, dtype=float) * UM_PER_M]
    )


def _resting_style(points: hv.Points) -> hv.Points:
    return points.opts(**RESTING_STYLE, tools=["hover"], backend="bokeh").opts(
        marker="o", s=16, color="black", edgecolors="white", linewidth=0.5, backend="matplotlib"
    )


def resting_points(beta: NDArray, amplitude: NDArray) -> hv.Points:
    """Where simulated runs came to rest: ball angles ``beta`` (runs, 2) in rad, amplitude m."""
    points = hv.Points(
        resting_rows(beta, amplitude), kdims=[BETA1, BETA2], vdims=[AMPLITUDE], label=RESTING_LABEL
    )
    return _resting_style(points)


def _vline(x: float, dash: str, color: str, group: str = "VLine") -> hv.VLine:
    return (
        hv.VLine(x, group=group)
        .opts(color=color, line_dash=dash, line_width=1.5, backend="bokeh")
        .opts(color=color, linestyle=dash, linewidth=1.2, backend="matplotlib")
    )


def _overlay(
    layers: Sequence,
    title: str,
    width: int,
    height: int,
    *,
    legend: str | None,
    mpl_legend: str | None = None,
    colorbar: bool = False,
) -> hv.Overlay:
    """An overlay of ``layers`` sized ``width`` x ``height`` pixels (Bokeh; the same at
    100 dpi for matplotlib) with a title and the legend at ``legend`` (None: no legend;
    ``mpl_legend`` overrides the position for matplotlib). With a ``colorbar`` matplotlib
    sizes the axes itself (a fixed aspect would draw the colour bar over the data)."""
    bokeh = {"legend_position": legend} if legend else {}
    mpl = {"legend_position": mpl_legend or legend} if legend else {"show_legend": False}
    if not colorbar:
        mpl["aspect"] = width / height
    return (
        hv.Overlay(list(layers))
        .opts(title=title, width=width, height=height, **bokeh, backend="bokeh")
        .opts(title=title, fig_inches=(width / 100, height / 100), **mpl, backend="matplotlib")
    )


#: Bokeh font size of the titles that name the marked values (long ones).
LONG_TITLE = {"title": "12px"}

#: Colours and line styles of the stability diagram (shared with the live dashboard's).
STABILITY_COLORS = {"curve": "#1f77b4", "stable": "#2ca02c"}
NATURAL_FREQUENCY_LINE = ("dotted", "#d62728")
CURRENT_SPEED_LINE = ("dashed", "#444444")
STABILITY_LABELS = {"curve": "balanced state", "stable": "stable speeds"}


def stability_columns(sweep: StabilitySweep) -> tuple[NDArray, NDArray, NDArray]:
    """Speeds (rad/s), max Re λ (1/s, NaN where no balanced state) and stability (bool) of
    a stability sweep, as arrays."""
    return (
        np.asarray(sweep.omega, dtype=float),
        np.asarray(sweep.max_real_eigenvalue, dtype=float),
        np.asarray(sweep.stable, dtype=bool),
    )


def _finite(value: float | None) -> bool:
    return value is not None and math.isfinite(value)


def stability_title(natural_frequency: float | None, omega: float | None) -> str:
    """The stability diagram's title, naming the marked speeds that are given."""
    notes = []
    if _finite(natural_frequency):
        notes.append(f"ω₁ = {natural_frequency:.4g} rad/s ({NATURAL_FREQUENCY_LINE[0]})")
    if _finite(omega):
        notes.append(f"ω = {omega:.4g} rad/s ({CURRENT_SPEED_LINE[0]})")
    return "Stability of the balanced state" + (": " + ", ".join(notes) if notes else "")


def stability_frame(
    sweep: StabilitySweep, natural_frequency: float | None, omega: float | None
) -> Frame:
    """The data of a stability diagram (:func:`stability_overlay`): the curve, its stable
    speeds, the marked speeds (rad/s; None or NaN: not marked), and the speed axis: the
    sweep's speeds and 2 % either side."""
    w, growth, stable = stability_columns(sweep)
    low, high = (float(w.min()), float(w.max())) if w.size else (0.0, 1.0)
    pad = 0.02 * (high - low) or 1.0
    return Frame(
        stability_title(natural_frequency, omega),
        {
            "Growth": {"omega": w, "max_real_eigenvalue": growth},
            "Stable": {"omega": w[stable], "max_real_eigenvalue": growth[stable]},
        },
        lines={
            "Natural_frequency": natural_frequency if _finite(natural_frequency) else None,
            "Speed": omega if _finite(omega) else None,
        },
        extent=(low - pad, high + pad),
    )


#: Styles of the vertical lines of the stability diagram: (dash, colour).
STABILITY_LINES = {"Natural_frequency": NATURAL_FREQUENCY_LINE, "Speed": CURRENT_SPEED_LINE}


def stability_overlay(frame: Frame, *, width: int = 720, height: int = 420) -> hv.Overlay:
    """The stability diagram of ``frame`` (:func:`stability_frame`); see
    :func:`stability_figure`."""
    growth, stable = frame.layers["Growth"], frame.layers["Stable"]
    curve = (
        hv.Curve(
            (growth["omega"], growth["max_real_eigenvalue"]),
            kdims=[OMEGA],
            vdims=[MAX_RE],
            group="Growth",
            label=STABILITY_LABELS["curve"],
        )
        .opts(color=STABILITY_COLORS["curve"], line_width=2, tools=["hover"], backend="bokeh")
        .opts(color=STABILITY_COLORS["curve"], linewidth=1.8, backend="matplotlib")
    )
    marks = (
        hv.Points(
            (stable["omega"], stable["max_real_eigenvalue"]),
            kdims=[OMEGA, MAX_RE],
            group="Stable",
            label=STABILITY_LABELS["stable"],
        )
        .opts(color=STABILITY_COLORS["stable"], size=5, backend="bokeh")
        .opts(color=STABILITY_COLORS["stable"], s=12, backend="matplotlib")
    )
    zero = (
        hv.HLine(0.0)
        .opts(color="black", line_width=1, backend="bokeh")
        .opts(color="black", linewidth=0.8, backend="matplotlib")
    )
    layers: list[hv.Element] = [curve, marks, zero]  # the curve first: its axes name the plot
    layers += _pinned_curves(frame, [OMEGA], [MAX_RE], lambda _: STABILITY_COLORS["curve"])
    for name, location in frame.lines.items():
        if location is not None:
            layers.append(_vline(location, *STABILITY_LINES[name], group=name))
    figure = _overlay(layers, frame.title, width, height, legend="top_right")
    figure = figure.opts(fontsize=LONG_TITLE, backend="bokeh")
    return figure.redim.range(omega=frame.extent) if frame.extent else figure


def stability_figure(
    sweep: StabilitySweep,
    natural_frequency: float | None,
    omega: float | None,
    *,
    width: int = 720,
    height: int = 420,
    pinned: tuple[StabilitySweep, str] | None = None,
) -> hv.Overlay:
    """max Re(λ) (1/s) of the balanced state against the drive speed ω (rad/s), Fig. 5a.

    ``sweep`` is a :class:`~autobalancer.shaft.branch.StabilitySweep` (NaN entries,
    where the balanced state does not exist, leave gaps). A solid line marks
    max Re λ = 0 (stable below), a dotted vertical line the first natural frequency
    ``natural_frequency`` (rad/s) and a dashed one the current speed ``omega`` (rad/s);
    either may be None. ``pinned`` (sweep, label) draws another case's curve too, faint
    (:func:`pinned_frame`; ``label`` names its values).
    """
    frame = stability_frame(sweep, natural_frequency, omega)
    if pinned is not None:
        case, label = pinned
        frame = pinned_frame(frame, stability_frame(case, None, None), label, ["Growth"])
    return stability_overlay(frame, width=width, height=height)


#: Colours of the (ω, D) stability map: diverging about zero, grey where no balanced state.
STABILITY_MAP_CMAP = "RdBu_r"
NO_BALANCED_STATE_COLOR = "lightgrey"
STAR_STYLE = {"marker": "star", "size": 18, "color": "gold", "line_color": "black"}


def stability_map_field(result: StabilityMap) -> tuple[NDArray, NDArray, NDArray, float]:
    """Speeds ω (rad/s), drags D (N m s), max Re λ (len(D), len(ω); 1/s) of a
    :func:`~autobalancer.shaft.branch.stability_map` result and the half-width of its
    colour range: the largest |max Re λ| of the stable side (so the boundary stands out;
    of all values if none is stable, 1 if there are none)."""
    w = np.asarray(result.omega, dtype=float)
    d = np.asarray(result.ball_damping, dtype=float)
    growth = np.asarray(result.max_real_eigenvalue, dtype=float)
    finite = growth[np.isfinite(growth)]
    negative = finite[finite < 0]
    span = float(-negative.min()) if negative.size else float(np.abs(finite).max(initial=1.0))
    return w, d, growth, span if span > 0 else 1.0


def stability_map_title(omega: float | None, damping: float | None) -> str:
    """The (ω, D) map's title, naming the starred point when both are given."""
    title = "Stability of the balanced state over speed ω and ball drag D"
    if _finite(omega) and _finite(damping):
        title += f" (star: ω = {omega:.4g} rad/s, D = {damping:.3g} N m s)"
    return title


def evenly_spaced(values: NDArray) -> bool:
    """Whether ``values`` are equally spaced (to a relative 1e-6 of the step)."""
    values = np.asarray(values, dtype=float)
    return values.size < 3 or bool(np.allclose(np.diff(values), values[1] - values[0], rtol=1e-6))


def stability_map_frame(
    result: StabilityMap, omega: float | None = None, damping: float | None = None
) -> Frame:
    """The data of an (ω, D) stability map (:func:`stability_map_overlay`): max Re λ over
    the speeds and drags, its colour range and the starred point (empty
    unless both ``omega`` and ``damping`` are given)."""
    w, d, growth, span = stability_map_field(result)
    marked = _finite(omega) and _finite(damping)
    star = {"omega": [omega] if marked else [], "ball_damping": [damping] if marked else []}
    return Frame(
        stability_map_title(omega, damping),
        {
            "Growth_map": {"x": w, "y": d, "z": growth},
            "Current": {k: np.asarray(v, dtype=float) for k, v in star.items()},
        },
        color_range=(-span, span),
    )


def stability_map_overlay(frame: Frame, *, width: int = 720, height: int = 520) -> hv.Overlay:
    """The (ω, D) map of ``frame`` (:func:`stability_map_frame`); see
    :func:`stability_map_figure`."""
    field = frame.layers["Growth_map"]
    # An image on equally spaced speeds and drags (the CLI's and the page's grids), else a
    # cell around each point.
    cells = hv.Image if evenly_spaced(field["x"]) and evenly_spaced(field["y"]) else hv.QuadMesh
    image = cells(
        (field["x"], field["y"], field["z"]),
        kdims=[OMEGA, BALL_DAMPING],
        vdims=[MAX_RE.clone(range=frame.color_range)],  # as for the equilibrium set
        group="Growth_map",
    )
    colours = {
        "cmap": STABILITY_MAP_CMAP,
        "clim": frame.color_range,
        "colorbar": True,
        "clipping_colors": {"NaN": NO_BALANCED_STATE_COLOR},
    }
    image = image.opts(tools=["hover"], **colours, backend="bokeh").opts(
        **colours, aspect="auto", backend="matplotlib"
    )
    star = dict(STAR_STYLE)
    current = (
        _points(frame.layers["Current"], [OMEGA, BALL_DAMPING], [], group="Current")
        .relabel("current")
        .opts(**star, backend="bokeh")
        .opts(marker="*", s=250, color=star["color"], edgecolors="black", backend="matplotlib")
    )
    figure = _overlay([image, current], frame.title, width, height, legend=None, colorbar=True)
    return figure.opts(fontsize=LONG_TITLE, backend="bokeh")


def stability_map_figure(
    result: StabilityMap,
    omega: float | None = None,
    damping: float | None = None,
    *,
    width: int = 720,
    height: int = 520,
) -> hv.Overlay:
    """max Re(λ) (1/s) of the balanced state over the (ω, D) plane, Fig. 5b.

    ``result`` is a :class:`~autobalancer.shaft.branch.StabilityMap` (an image on
    equally spaced speeds and drags, a cell about each point on others). The colour scale
    is diverging and centred on zero: blue is stable, red unstable (clipped at the largest
    |max Re λ| of the stable side so the boundary stands out), grey where no balanced
    state exists. A star marks the current point
    (``omega`` rad/s, ``damping`` N m s) when both are given.
    """
    frame = stability_map_frame(result, omega, damping)
    return stability_map_overlay(frame, width=width, height=height)


Z_B1 = hv.Dimension("z_b1", label="z_b1, position of balancer 1", unit="m")
Z_B2 = hv.Dimension("z_b2", label="z_b2, position of balancer 2", unit="m")
PLACEMENT_OBJECTIVE = {
    "worst": hv.Dimension("objective", label="worst target function over the cases", unit="mm²"),
    "expected": hv.Dimension(
        "objective", label="expected target function over the cases", unit="mm²"
    ),
}
PLACEMENT_STATUS = hv.Dimension("status", label="0 feasible, 1 no balanced state, 2 unstable")
PLACEMENT_CMAP = "viridis"


TARGET = hv.Dimension("target", label="target function rs1² + rb1² + rim1²", unit="mm²")
TARGET_CONTOUR_LABEL = "J = J₀, the target function without balls"
BALANCED_LABEL = "balanced state"
#: Bokeh style of the line J = J₀: dark, on a map mostly blank (white).
TARGET_CONTOUR_STYLE = {"color": "black", "line_width": 2, "line_dash": "dashed"}
#: Bokeh style of the balanced state's mark on the shaft's friction set.
BALANCED_STYLE = {"marker": "star", "size": 18, "color": MARKER_COLOR, "line_color": "white"}


def shaft_friction_set_title(result: ShaftFrictionSet) -> str:
    """The shaft friction set's title: the balancer, ω and μ (short: the dashboard's plot
    may be 400 px wide)."""
    mu = format_mu(result.mu)
    return f"Balancer {result.balancer} held by friction: ω = {result.omega:.4g} rad/s, μ = {mu}"


def shaft_friction_set_frame(
    result: ShaftFrictionSet, balanced: Sequence[Sequence[float]] | None = None
) -> Frame:
    """The data of a shaft friction set (:func:`shaft_friction_set_overlay`): the target
    function (mm², float32, rows β2, columns β1) where friction holds every ball, NaN
    elsewhere; the line where the target function equals the rotor's without balls (over
    the whole plane); its colour range (of the set; of the plane when the set is empty);
    when ``balanced`` is given (rows of (β1, β2), rad from the first unbalance; may be
    empty), a layer marking those ball angles."""
    x, y = np.degrees(result.beta1), np.degrees(result.beta2)
    field = result.target.T  # rows β2, columns β1
    inside = result.in_set.T
    shown = field[inside] if inside.any() else field
    span = colour_range((float(shown.min()), float(shown.max())))
    xs, ys = level_lines(x, y, field, result.target_without)
    layers: dict[str, dict[str, Any]] = {
        "Target": {"x": x, "y": y, "z": np.where(inside, field, np.nan).astype(np.float32)},
        "No_balls": {"xs": xs, "ys": ys},
    }
    if balanced is not None:
        rows = np.degrees(np.mod(np.asarray(balanced, dtype=float).reshape(-1, 2), 2 * np.pi))
        layers["Balanced"] = {"beta1": rows[:, 0], "beta2": rows[:, 1]}
    return Frame(shaft_friction_set_title(result), layers, color_range=span)


def shaft_friction_set_overlay(frame: Frame, *, width: int = 680, height: int = 640) -> hv.Overlay:
    """The shaft friction set of ``frame`` (:func:`shaft_friction_set_frame`); see
    :func:`shaft_friction_set_figure`."""
    image = frame.layers["Target"]
    span = frame.color_range
    colours = {"cmap": "viridis", "colorbar": True, "clim": span}
    axes = {"xticks": MAP_TICKS, "yticks": MAP_TICKS}
    # the colour bar below the map: its width goes to the map in a narrow plot
    below = {"colorbar_position": "bottom"}
    target = (
        hv.Image(
            (image["x"], image["y"], image["z"]),
            kdims=[BETA1, BETA2],
            vdims=[TARGET.clone(range=span)],
            group="Target",
        )
        .opts(
            **colours,
            **axes,
            **below,
            clipping_colors={"NaN": "transparent"},
            tools=["hover"],
            backend="bokeh",
        )
        .opts(**colours, **axes, clipping_colors={"NaN": "white"}, backend="matplotlib")
    )
    paths = frame.layers["No_balls"]
    line = (
        hv.Contours(
            [{"beta1": a, "beta2": b} for a, b in zip(paths["xs"], paths["ys"], strict=True)],
            kdims=[BETA1, BETA2],
            group="No_balls",
            label=TARGET_CONTOUR_LABEL,
        )
        .opts(**TARGET_CONTOUR_STYLE, backend="bokeh")
        .opts(color="black", linewidth=1.5, linestyle="dashed", backend="matplotlib")
    )
    elements: list[hv.Element] = [target, line]
    if "Balanced" in frame.layers:
        mark = MARKER_STYLES[True]
        elements.append(
            _points(frame.layers["Balanced"], [BETA1, BETA2], [], group="Balanced")
            .relabel(BALANCED_LABEL)
            .opts(**BALANCED_STYLE, tools=["hover"], backend="bokeh")
            .opts(marker="*", s=220, color=mark["color"], edgecolors="white", backend="matplotlib")
        )
    return (
        hv.Overlay(elements)
        .opts(
            title=frame.title,
            width=width,
            height=height,
            legend_position="bottom",
            legend_cols=1,  # within the map's width in a plot 400 px wide
            legend_opts={"location": "top_left"},  # Bokeh's default cut off its bottom
            fontsize=LONG_TITLE,
            backend="bokeh",
        )
        .opts(
            title=frame.title,
            legend_position="bottom",
            fig_inches=(width / 100, height / 100),
            aspect="square",
            backend="matplotlib",
        )
    )


def shaft_friction_set_figure(
    result: ShaftFrictionSet,
    balanced: Sequence[Sequence[float]] | None = None,
    *,
    width: int = 680,
    height: int = 640,
) -> hv.Overlay:
    """The equilibrium set of a shaft's balancer over its two ball angles (deg, from the
    first unbalance): the target function rs1² + rb1² + rim1² (mm²) where friction holds
    every ball, blank elsewhere, a dashed line where it equals the rotor's without balls
    and, when ``balanced`` is given (rows of the balancer's two ball angles, rad from the
    first unbalance), a star at each. The title names the balancer, ω and μ."""
    frame = shaft_friction_set_frame(result, balanced)
    return shaft_friction_set_overlay(frame, width=width, height=height)


def placement_title(result: PlacementDesign) -> str:
    """The placement map's title, naming the best placement and its target function."""
    title = f"{result.objective.capitalize()} target function over balancer positions"
    if np.isfinite(result.best_z).all():
        value = result.best_worst if result.objective == "worst" else result.best_expected
        title += (
            f" (star: z_b1 = {result.best_z[0]:.4g} m, z_b2 = {result.best_z[1]:.4g} m, "
            f"{value:.4g} mm²; grey: infeasible)"
        )
    else:
        title += " (no feasible placement; grey: infeasible)"
    return title


def placement_figure(result: PlacementDesign, *, width: int = 640, height: int = 560) -> hv.Overlay:
    """The objective (mm²) of a :class:`~autobalancer.shaft.placement.PlacementDesign`
    over the positions of the two balancers (z_b1 across, z_b2 up, m): the worst or
    expected target function rs1² + rb1² + rim1² over the unbalance cases, grey where the
    placement is infeasible (no balanced state for some case, or unstable at some speed;
    the hover shows the status code), a star at the best placement."""
    z = np.asarray(result.z_grid, dtype=float)
    values = np.asarray(result.objective_map, dtype=float).T  # rows z_b2, columns z_b1
    status = np.asarray(result.status, dtype=float).T
    finite = values[np.isfinite(values)]
    span = (0.0, float(finite.max()) if finite.size and finite.max() > 0 else 1.0)
    cells = hv.Image if evenly_spaced(z) else hv.QuadMesh
    image = cells(
        (z, z, values, status),
        kdims=[Z_B1, Z_B2],
        vdims=[PLACEMENT_OBJECTIVE[result.objective].clone(range=span), PLACEMENT_STATUS],
        group="Placement_map",
    )
    colours = {
        "cmap": PLACEMENT_CMAP,
        "clim": span,
        "colorbar": True,
        "clipping_colors": {"NaN": NO_BALANCED_STATE_COLOR},
    }
    image = image.opts(tools=["hover"], **colours, backend="bokeh").opts(
        **colours, aspect="auto", backend="matplotlib"
    )
    best = {
        "z_b1": result.best_z[:1] if np.isfinite(result.best_z).all() else np.zeros(0),
        "z_b2": result.best_z[1:] if np.isfinite(result.best_z).all() else np.zeros(0),
    }
    star = dict(STAR_STYLE)
    marker = (
        _points(best, [Z_B1, Z_B2], [], group="Best")
        .relabel("best placement")
        .opts(**star, backend="bokeh")
        .opts(marker="*", s=250, color=star["color"], edgecolors="black", backend="matplotlib")
    )
    figure = _overlay(
        [image, marker], placement_title(result), width, height, legend=None, colorbar=True
    )
    return figure.opts(fontsize=LONG_TITLE, backend="bokeh")


#: Whirl directions of the Campbell diagram: legend label, colour, Bokeh and matplotlib dash.
WHIRL_STYLES = {
    True: ("forward whirl", "#1f77b4", "solid", "-"),
    False: ("backward whirl", "#ff7f0e", "dashed", "--"),
}
FREQUENCY = hv.Dimension("frequency", label="natural frequency", unit="rad/s")


def campbell_figure(diagram: CampbellDiagram, *, width: int = 720, height: int = 480) -> hv.Overlay:
    """The Campbell diagram: each followed mode's whirl frequency (rad/s) against the drive
    speed ω (rad/s), forward whirl solid, backward dashed; the dotted line where the
    frequency equals the speed, and circles at the critical speeds (a forward mode on it).
    Hovering a curve gives its mode and damping."""
    w = np.asarray(diagram.omega, dtype=float)
    measure = "log decrement" if diagram.measure == "logdec" else "damping ratio"
    damping = hv.Dimension("damping", label=measure)
    mode = hv.Dimension("mode")
    layers: list[hv.Element] = []
    for forward, (label, colour, dash, mpl_dash) in WHIRL_STYLES.items():
        for k in range(diagram.frequency.shape[1]):
            shown = np.where(diagram.forward[:, k] == forward, diagram.frequency[:, k], np.nan)
            if not np.isfinite(shown).any():
                continue
            curve = hv.Curve(
                (w, shown, diagram.damping[:, k], np.full(w.size, k + 1)),
                kdims=[OMEGA],
                vdims=[FREQUENCY, damping, mode],
                label=label,
            )
            layers.append(
                curve.opts(
                    color=colour, line_dash=dash, line_width=2, tools=["hover"], backend="bokeh"
                ).opts(color=colour, linestyle=mpl_dash, linewidth=1.6, backend="matplotlib")
            )
    top = float(np.nanmax(diagram.frequency, initial=w.max()))
    speed = np.array([w.min(), min(w.max(), top)])
    layers.append(
        hv.Curve((speed, speed), kdims=[OMEGA], vdims=[FREQUENCY], label="frequency = speed")
        .opts(color="grey", line_dash="dotted", line_width=1.5, backend="bokeh")
        .opts(color="grey", linestyle=":", linewidth=1.2, backend="matplotlib")
    )
    critical = diagram.critical_speeds
    layers.append(
        hv.Points((critical, critical), kdims=[OMEGA, FREQUENCY], label="critical speed")
        .opts(color="#d62728", size=9, marker="circle", backend="bokeh")
        .opts(color="#d62728", s=40, marker="o", backend="matplotlib")
    )
    state = "balls locked at rest" if diagram.balls == "locked" else "about the balanced state"
    title = f"Campbell diagram ({state})"
    return _overlay(layers, title, width, height, legend="right")


POSITION = hv.Dimension("z", label="z, position along the shaft", unit="m")
MODE_SHAPE = hv.Dimension("shape", label="mode deflection (1 where largest)")
WHIRL_ALONG = hv.Dimension("whirl", label="whirl radius", unit="mm")
#: Marks of the stations on the shapes along the shaft: name prefix → (legend label,
#: Bokeh marker, matplotlib marker, colour).
STATION_MARKS = {
    "rs": ("supports", "triangle", "^", "#555555"),
    "rb": ("balancers", "square", "s", "#2ca02c"),
    "rim": ("unbalances", "circle", "o", "#d62728"),
    "rd": ("disks", "diamond", "D", "#9467bd"),
}
#: Colours of the modes of a mode-shape figure (a mode's pair: the same colour, backward
#: dashed).
MODE_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")


def _station_layers(stations: dict[str, float], value: str) -> dict[str, dict[str, Any]]:
    """The layers of the supports, balancers, unbalances and disks on the axis (``value``
    0) at their z, m."""
    layers = {}
    for prefix, (label, *_style) in STATION_MARKS.items():
        z = np.array([at for name, at in stations.items() if name.rstrip("0123456789") == prefix])
        layers[label.capitalize()] = {"z": z, value: np.zeros(z.size)}
    return layers


def _station_marks(frame: Frame, value: hv.Dimension) -> list[hv.Points]:
    """The station layers of ``frame`` (:func:`_station_layers`) as marks on the axis."""
    marks = []
    for label, marker, mpl_marker, color in STATION_MARKS.values():
        layer = frame.layers[label.capitalize()]
        marks.append(
            hv.Points(
                (layer["z"], layer[value.name]),
                kdims=[POSITION, value],
                group=label.capitalize(),
                label=label,
            )
            .opts(color=color, marker=marker, size=11, backend="bokeh")
            .opts(color=color, marker=mpl_marker, s=60, backend="matplotlib")
        )
    return marks


def _shaft_extent(z: NDArray) -> tuple[float, float]:
    """The shaft (positions ``z`` along it, m, from end to end) and 3 % beyond either end
    (the marks of stations at its ends show whole), m."""
    length = float(np.max(z))
    return -0.03 * length, 1.03 * length


def _along_shaft(layers: list, frame: Frame, width: int, height: int) -> hv.Overlay:
    """The layers against the position along the shaft, over the frame's extent."""
    figure = _overlay(layers, frame.title, width, height, legend="right")
    return figure.opts(xlim=frame.extent, fontsize=LONG_TITLE, backend="bokeh").opts(
        xlim=frame.extent, backend="matplotlib"
    )


def mode_shapes_frame(result: ModeShapes) -> Frame:
    """The data of the mode-shape figure (:func:`mode_shapes_overlay`): one layer
    ``Mode_<k>_<forward|backward>`` (z m, shape) per mode, each labelled with its whirl
    frequency, and the stations."""
    layers, labels = {}, {}
    for k, (shape, frequency, forward) in enumerate(
        zip(result.shape, result.frequency, result.forward, strict=True)
    ):
        direction = "forward" if forward else "backward"
        name = f"Mode_{k + 1}_{direction}"
        layers[name] = {"z": result.z, "shape": shape}
        labels[name] = f"mode {k + 1}: {frequency:.4g} rad/s, {direction}"
    layers.update(_station_layers(result.stations, "shape"))
    state = "balls locked at rest" if result.balls == "locked" else "about the balanced state"
    title = f"Mode shapes at ω = {result.omega:.4g} rad/s ({state})"
    return Frame(title, layers, extent=_shaft_extent(result.z), labels=labels)


def mode_shapes_overlay(frame: Frame, *, width: int = 720, height: int = 420) -> hv.Overlay:
    """The mode shapes of ``frame`` (:func:`mode_shapes_frame`): a colour per pair of
    modes, backward dashed, the stations marked on the axis."""
    curves = []
    modes = [name for name in frame.layers if name.startswith("Mode_")]
    for k, name in enumerate(modes):
        color = MODE_COLORS[(k // 2) % len(MODE_COLORS)]
        dash, mpl_dash = ("solid", "-") if name.endswith("_forward") else ("dashed", "--")
        layer = frame.layers[name]
        curves.append(
            hv.Curve(
                (layer["z"], layer["shape"]),
                kdims=[POSITION],
                vdims=[MODE_SHAPE],
                group=name,
                label=frame.labels[name],
            )
            .opts(color=color, line_dash=dash, line_width=2, tools=["hover"], backend="bokeh")
            .opts(color=color, linestyle=mpl_dash, linewidth=1.6, backend="matplotlib")
        )
    return _along_shaft([*curves, *_station_marks(frame, MODE_SHAPE)], frame, width, height)


def mode_shapes_figure(result: ModeShapes, *, width: int = 720, height: int = 420) -> hv.Overlay:
    """The mode shapes along the shaft (deflection, 1 where largest, against z in m) at one
    speed, each labelled with its whirl frequency and direction (backward dashed), the
    stations marked on the axis."""
    return mode_shapes_overlay(mode_shapes_frame(result), width=width, height=height)


#: The curves of the deflected shape: layer, legend label, colour, Bokeh and matplotlib dash.
DEFLECTED_CURVES = (
    ("With_balls", "with balls", "#1f77b4", "solid", "-"),
    ("Without_balls", "without balls", "#7f7f7f", "dashed", "--"),
)


def deflected_shape_frame(result: DeflectedShape) -> Frame:
    """The data of the deflected-shape figure (:func:`deflected_shape_overlay`): the whirl
    radius (mm) along the shaft with and without balls, and the stations."""
    layers = {
        "With_balls": {"z": result.z, "whirl": np.asarray(result.whirl) * MM_PER_M},
        "Without_balls": {"z": result.z, "whirl": np.asarray(result.whirl_without) * MM_PER_M},
        **_station_layers(result.stations, "whirl"),
    }
    title = f"Whirl along the shaft at ω = {result.omega:.4g} rad/s (with balls: {result.state})"
    return Frame(title, layers, extent=_shaft_extent(result.z))


def deflected_shape_overlay(frame: Frame, *, width: int = 720, height: int = 420) -> hv.Overlay:
    """The whirl radii of ``frame`` (:func:`deflected_shape_frame`) along the shaft."""
    curves = [
        hv.Curve(
            (frame.layers[name]["z"], frame.layers[name]["whirl"]),
            kdims=[POSITION],
            vdims=[WHIRL_ALONG],
            group=name,
            label=label,
        )
        .opts(color=color, line_dash=dash, line_width=2, tools=["hover"], backend="bokeh")
        .opts(color=color, linestyle=mpl_dash, linewidth=1.6, backend="matplotlib")
        for name, label, color, dash, mpl_dash in DEFLECTED_CURVES
    ]
    return _along_shaft([*curves, *_station_marks(frame, WHIRL_ALONG)], frame, width, height)


def deflected_shape_figure(
    result: DeflectedShape, *, width: int = 720, height: int = 420
) -> hv.Overlay:
    """The whirl radius (mm) along the shaft (z, m) at one speed with the balls at the state
    they rest at (solid; the title names that state) and without balls (dashed), the
    stations marked on the axis."""
    return deflected_shape_overlay(deflected_shape_frame(result), width=width, height=height)


#: Line dash of each kind of station in the unbalance response (its colour: the mode's).
STATION_DASH = {"rs": ("dashed", "--"), "rb": ("solid", "-"), "rim": ("dotted", ":")}


def unbalance_response_figure(
    result: UnbalanceResponse, *, width: int = 720, height: int = 440
) -> hv.Overlay:
    """The whirl radius (mm) of every station of the rotor without balls against the drive
    speed ω (rad/s): supports dashed, balancers solid, unbalance planes dotted, disks
    dash-dotted; hovering gives the phase (deg)."""
    phase = hv.Dimension("phase", label="phase from unbalance angle 0", unit="deg")
    curves = []
    for i, (name, z) in enumerate(result.stations.items()):
        kind = name.rstrip("0123456789")
        dash, mpl_dash = STATION_DASH.get(kind, ("dashdot", "-."))
        label = f"{STATION_KINDS[kind]} {name[len(kind) :]} (z = {z:.3g} m)"
        colour = MODE_COLORS[i % len(MODE_COLORS)]
        data = (result.omega, 1e3 * result.amplitude[:, i], np.degrees(result.phase[:, i]))
        curves.append(
            hv.Curve(data, kdims=[OMEGA], vdims=[WHIRL, phase], label=label)
            .opts(color=colour, line_dash=dash, line_width=2, tools=["hover"], backend="bokeh")
            .opts(color=colour, linestyle=mpl_dash, linewidth=1.6, backend="matplotlib")
        )
    title = "Unbalance response without balls: whirl radius of each station"
    return _overlay(curves, title, width, height, legend="right")


def set_fraction_figure(
    sweep: SetFractionSweep,
    *,
    title: str | None = None,
    width: int = 720,
    height: int = 420,
) -> hv.Overlay:
    """Fractions of the (β1, β2) plane in the equilibrium set, and in it and worse than
    without balancer, against Ω (rad/s) or μ, whichever ``sweep`` swept.
    """
    name = sweep.name
    x = SWEEP_DIMS[name]
    value = np.asarray(sweep.value, dtype=float)
    styles = (
        ("fraction_in_set", "in the equilibrium set", "#1f77b4", "solid"),
        ("fraction_worse_than_without", "in the set and worse than without", "#d62728", "dashed"),
    )
    curves = [
        hv.Curve((value, np.asarray(getattr(sweep, key), dtype=float)), kdims=[x], vdims=[FRACTION])
        .relabel(label)
        .opts(color=color, line_width=2, line_dash=dash, tools=["hover"], backend="bokeh")
        .opts(color=color, linewidth=1.8, linestyle=dash, backend="matplotlib")
        for key, label, color, dash in styles
    ]
    if title is None:
        title = "Equilibrium set against " + ("drive speed Ω" if name == "omega" else "friction μ")
    return _overlay(curves, title, width, height, legend="top_left", mpl_legend="best")


#: Millimetres per metre.
MM_PER_M = 1e3

TIME = hv.Dimension("t", label="t, time", unit="s")
WHIRL = hv.Dimension("whirl", label="whirl radius", unit="mm")
BALL_ANGLE = hv.Dimension("phi", label="φ, ball angle", unit="deg")

#: Colour per station of the time responses (the without-balls run is dashed).
STATION_COLORS = {"rs1": "#1f77b4", "rb1": "#2ca02c", "rim1": "#d62728"}


def _wrapped(angle: float) -> float:
    """An angle (rad) in [-π, π]."""
    return math.remainder(float(angle), 2 * math.pi)


def _response_columns(table: dict, prefix: str) -> list[str]:
    return sorted(k for k in table if k.startswith(prefix) and k[len(prefix) :].isdigit())


def target_function_mm2(table: dict, suffix: str = "") -> float:
    """rs1² + rb1² + rim1² (mm²) at the last row of a time-response table (NaN if empty)."""
    if len(table["t"]) == 0:
        return math.nan
    return target_of(
        {k: np.asarray(table[k + suffix])[-1] for k in TARGET_STATIONS if k + suffix in table}
    )


#: The runs of a time-response table: column suffix, line dash, legend label.
RESPONSE_RUNS = (("", "solid", "with balls"), ("_free", "dashed", "without balls"))


def shaft_whirl_frame(
    table: dict, t_end: float, *, runs: Sequence[str] = ("", "_free"), title: str | None = None
) -> Frame:
    """The data of the whirl-radius figure (:func:`shaft_whirl_overlay`) of a table of
    :func:`autobalancer.shaft.response.response_table` (SI units): one layer
    ``Whirl_<station><suffix>`` (t s, whirl mm) per station and run of ``runs``, the time
    axis [0, ``t_end``] s. When the table has each radius's extremes between rows, the
    line runs through them (down to the smallest, up to the largest at every row).

    The frame of a block of rows is the part of the whole table's frame after the rows
    before it: the live plot appends it. The title gives rs1² + rb1² + rim1² (mm²) at the
    last row once that row is at ``t_end``; ``title`` replaces its first part."""
    t = np.asarray(table["t"], dtype=float)
    layers = {}
    for suffix in (r[0] for r in RESPONSE_RUNS if r[0] in runs):
        for station in STATION_COLORS:
            x, y = t, np.asarray(table.get(station + suffix, np.zeros(t.size)), dtype=float)
            low, high = (table.get(f"{station}{suffix}_{e}") for e in ("min", "max"))
            if low is not None and high is not None:  # through every row's extremes
                x, y = np.repeat(t, 2), np.column_stack([low, high]).astype(float).ravel()
            layers[f"Whirl_{station}{suffix}"] = {"t": x, "whirl": y * MM_PER_M}
    title = title or "Whirl radii over time"
    if t.size and t[-1] >= t_end * (1 - 1e-9):
        targets = ", ".join(
            f"{target_function_mm2(table, suffix):.4g} mm² {label}"
            for suffix, _, label in RESPONSE_RUNS
            if suffix in runs
        )
        title += f": at t = {t[-1]:.3g} s, rs1² + rb1² + rim1² = {targets}"
    return Frame(title, layers, extent=(0.0, float(t_end)))


def shaft_whirl_overlay(frame: Frame, *, width: int = 720, height: int = 380) -> hv.Overlay:
    """The whirl radii (mm) against time (s) of ``frame`` (:func:`shaft_whirl_frame`), a
    colour per station, with balls solid and without dashed."""
    curves = []
    for suffix, dash, label in RESPONSE_RUNS:
        for station, color in STATION_COLORS.items():
            layer = frame.layers.get(f"Whirl_{station}{suffix}")
            if layer is None:
                continue
            curves.append(
                hv.Curve(
                    (layer["t"], layer["whirl"]),
                    kdims=[TIME],
                    vdims=[WHIRL],
                    group=f"Whirl_{station}{suffix}",
                    label=f"{station} {label}",
                )
                .opts(color=color, line_width=1.5, line_dash=dash, backend="bokeh")
                .opts(color=color, linewidth=1.2, linestyle=dash, backend="matplotlib")
            )
    curves += _pinned_curves(frame, [TIME], [WHIRL], _station_color)
    return _over_time(curves, frame.title, width, height, frame.extent[1])


def _station_color(layer: str) -> str:
    """The colour of a whirl layer ``Whirl_<station><suffix>``."""
    station = layer.removeprefix("Whirl_").removesuffix("_free")
    return STATION_COLORS[station]


def shaft_whirl_figure(
    table: dict,
    t_end: float,
    *,
    width: int = 720,
    height: int = 380,
    runs: Sequence[str] = ("", "_free"),
    title: str | None = None,
    pinned: tuple[dict, float, str] | None = None,
) -> hv.Overlay:
    """Whirl radii rs1, rb1, rim1 (mm) against time (s), with balls (solid) and without
    (dashed), from a table of :func:`autobalancer.shaft.response.response_table` (SI units);
    see :func:`shaft_whirl_frame`. The time axis spans [0, ``t_end``] s, so a response that
    is still being computed grows into it. ``runs`` picks the runs drawn (suffixes of
    :data:`RESPONSE_RUNS`); ``title`` replaces the first part of the title. ``pinned``
    (table, t_end, label) draws another case's run with balls too, faint
    (:func:`pinned_frame`; ``label`` names its values)."""
    frame = shaft_whirl_frame(table, t_end, runs=runs, title=title)
    if pinned is not None:
        case, case_end, label = pinned
        frame = pinned_frame(frame, shaft_whirl_frame(case, case_end, runs=("",)), label)
    return shaft_whirl_overlay(frame, width=width, height=height)


def _over_time(
    curves: list[hv.Curve], title: str, width: int, height: int, t_end: float
) -> hv.Overlay:
    """Curves against time, the time axis [0, ``t_end``] s, the legend on the right; the
    title (which gives the values at the end) in the smaller font of long titles."""
    return (
        _overlay(curves, title, width, height, legend="top_right", mpl_legend="right")
        .opts(xlim=(0.0, t_end), fontsize=LONG_TITLE, backend="bokeh")
        .opts(xlim=(0.0, t_end), backend="matplotlib")
    )


def ball_angle_frame(table: dict, t_end: float) -> Frame:
    """The data of the ball-angle figure (:func:`ball_angle_overlay`): one layer
    ``Angle_phi<balancer><ball>`` (t s, φ deg from the first unbalance) per ball of a table
    of :func:`autobalancer.shaft.response.response_table`, the time axis [0, ``t_end``] s;
    the title gives the final angles once the last row is at ``t_end``."""
    t = np.asarray(table["t"], dtype=float)
    names = _response_columns(table, "phi") or ["phi11"]
    layers = {
        f"Angle_{name}": {
            "t": t,
            "phi": np.degrees(np.asarray(table.get(name, np.zeros(t.size)), dtype=float)),
        }
        for name in names
    }
    title = "Ball angles over time (balancer, ball)"
    if t.size and t[-1] >= t_end * (1 - 1e-9):
        final = ", ".join(
            f"φ{n[3:]} = {math.degrees(_wrapped(np.asarray(table[n])[-1])):.0f}°" for n in names
        )
        title += f": at the end {final}"
    return Frame(title, layers, extent=(0.0, float(t_end)))


def ball_angle_overlay(frame: Frame, *, width: int = 720, height: int = 320) -> hv.Overlay:
    """The ball angles (deg) against time (s) of ``frame`` (:func:`ball_angle_frame`)."""
    curves = []
    balls = [name for name in frame.layers if not name.startswith(PINNED)]
    for i, name in enumerate(balls):
        layer = frame.layers[name]
        balancer = int(name.removeprefix("Angle_phi")[0])
        dash, mpl_dash, line_width = BALANCER_LINES[(balancer - 1) % len(BALANCER_LINES)]
        color = BALL_COLORS[i % len(BALL_COLORS)]
        curves.append(
            hv.Curve(
                (layer["t"], layer["phi"]),
                kdims=[TIME],
                vdims=[BALL_ANGLE],
                group=name,
                label=f"φ{name.removeprefix('Angle_phi')}",
            )
            .opts(color=color, line_dash=dash, line_width=line_width, backend="bokeh")
            .opts(color=color, linestyle=mpl_dash, linewidth=line_width * 0.8, backend="matplotlib")
        )
    pinned = [name.removeprefix(PINNED) for name in frame.layers if name.startswith(PINNED)]
    colors = {name: BALL_COLORS[i % len(BALL_COLORS)] for i, name in enumerate(pinned)}
    curves += _pinned_curves(frame, [TIME], [BALL_ANGLE], colors.__getitem__)
    return _over_time(curves, frame.title, width, height, frame.extent[1])


#: Colours of the balls' angle curves, one per ball (Category10 after the stations' three).
BALL_COLORS = ("#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#e377c2", "#bcbd22", "#7f7f7f")
#: Lines of the angle curves by balancer (Bokeh dash, matplotlib dash, width px): the second
#: balancer's dashed and thinner over the first's, so that balls at the same angle show both.
BALANCER_LINES = (("solid", "-", 3.0), ("dashed", "--", 1.5), ("dotted", ":", 1.5))


def ball_angle_figure(
    table: dict,
    t_end: float,
    *,
    width: int = 720,
    height: int = 320,
    pinned: tuple[dict, float, str] | None = None,
) -> hv.Overlay:
    """Ball angles φ (deg, from the first unbalance) against time (s), one curve per ball,
    from a table of :func:`autobalancer.shaft.response.response_table`; time axis [0, ``t_end``].
    ``pinned`` (table, t_end, label) draws another case's angles too, faint
    (:func:`pinned_frame`; ``label`` names its values)."""
    frame = ball_angle_frame(table, t_end)
    if pinned is not None:
        case, case_end, label = pinned
        frame = pinned_frame(frame, ball_angle_frame(case, case_end), label)
    return ball_angle_overlay(frame, width=width, height=height)


def shaft_response_figure(
    table: dict, t_end: float, *, width: int = 720, runs: Sequence[str] = ("", "_free")
) -> hv.Layout:
    """:func:`shaft_whirl_figure` (of the ``runs``) above :func:`ball_angle_figure`
    (paper 000, Figs. 6-10)."""
    panels = [
        shaft_whirl_figure(table, t_end, width=width, runs=runs),
        ball_angle_figure(table, t_end, width=width),
    ]
    return _column(panels, width, 2 * width)


def response_cases_figure(
    cases: Sequence[tuple[str, dict]], t_end: float, *, width: int = 720, height: int = 380
) -> hv.Layout:
    """Whirl radii with balls of several cases one above the other: ``cases`` are (title,
    table of :func:`autobalancer.shaft.response.response_table`) pairs (paper 000, Fig. 9)."""
    panels = [
        shaft_whirl_figure(table, t_end, width=width, height=height, runs=("",), title=title)
        for title, table in cases
    ]
    return _column(panels, width, len(panels) * height)


def stick_slip_title(result: StickSlipResult) -> str:
    """The title of a recorded stick-slip run: Ω, μ, the seed of its initial state and
    whether (and when) its balls came to rest, or how they still move at the cap."""
    if result.settled[0]:
        end = f"balls at rest from t = {result.settle_time[0]:.3g} s"
    elif result.rolling[0]:
        end = f"in the rolling mode at t = {result.t_max:g} s"
    else:
        end = f"still slipping at t = {result.t_max:g} s"
    return (
        f"Stick-slip run {result.seed} at Ω = {result.omega:.4g} rad/s, "
        f"μ = {format_mu(result.mu)}: {end}"
    )


def stick_slip_figure(
    trajectory: Trajectory,
    amplitude_without_abb: float,
    *,
    title: str = "",
    width: int = 720,
    height: int = 300,
    pinned: tuple[Trajectory, str] | None = None,
) -> hv.Layout:
    """One stick-slip run of the dry-friction balancer over time (paper 001, Sec. 5).

    Above: the whirl amplitude |ρ| (µm) with the amplitude without balancer dashed; below:
    the ball angles β (deg in [0, 360), as dots, so a rolling ball draws a saw-tooth instead
    of a jump line). ``trajectory`` is
    :attr:`autobalancer.friction.simulation.StickSlipResult.trajectory`; ``title`` is put
    before the panels' own titles. ``pinned`` (trajectory, label) draws the amplitude of
    another run too, faint, named ``pinned: <label>`` in a legend (``label``: its values).
    """
    t = np.asarray(trajectory.t, dtype=float)
    level = amplitude_without_abb * UM_PER_M
    amplitude = (
        hv.Curve((t, trajectory.amplitude * UM_PER_M), kdims=[TIME], vdims=[AMPLITUDE])
        .relabel("with balancer")
        .opts(color="#1f77b4", line_width=1.5, tools=["hover"], backend="bokeh")
        .opts(color="#1f77b4", linewidth=1.2, backend="matplotlib")
    )
    without = (
        hv.HLine(level)
        .opts(color="black", line_dash="dashed", line_width=1.5, backend="bokeh")
        .opts(color="black", linestyle="dashed", linewidth=1.0, backend="matplotlib")
    )
    layers = [amplitude, without]
    if pinned is not None:
        case, label = pinned
        run = {"t": case.t, "amplitude": case.amplitude * UM_PER_M}
        frame = pinned_frame(Frame("", {}), Frame("", {"Amplitude": run}), label)
        layers += _pinned_curves(frame, [TIME], [AMPLITUDE], lambda _: "#1f77b4")
    legend = None if pinned is None else "bottom"  # (below: a pinned run's label is long)
    top = _overlay(layers, title or "Stick-slip run", width, height, legend=legend)
    beta = np.degrees(np.mod(np.asarray(trajectory.q, dtype=float)[:, 2:], 2 * np.pi))
    colors = ("#d62728", "#2ca02c")
    balls = [
        hv.Scatter((t, beta[:, i]), kdims=[TIME], vdims=[BETA])
        .relabel(f"β{i + 1}")
        .opts(color=colors[i % 2], size=2, backend="bokeh")
        .opts(color=colors[i % 2], s=2, backend="matplotlib")
        for i in range(beta.shape[1])
    ]
    bottom_title = f"Ball angles (dashed above: whirl without balancer, {level:.3g} µm)"
    bottom = _overlay(balls, bottom_title, width, height, legend="right").opts(
        ylim=(0, 360), yticks=list(range(0, 361, 90)), backend="bokeh"
    )
    bottom = bottom.opts(ylim=(0, 360), yticks=list(range(0, 361, 90)), backend="matplotlib")
    return _column([top, bottom], width, 2 * height)


def startup_figure(comparison: StartupComparison, *, width: int = 720, height: int = 300):
    """The start-up strategies of paper 001, Sec. 7: the drive speed Ω(t) of the direct and
    the staged run-up (above) and where every run came to rest, as its whirl amplitude (µm,
    settled runs only) against the run number, with the amplitude without balancer dashed
    (below). ``comparison`` is the result of
    :func:`autobalancer.friction.startup.compare_startup`."""
    styles = {"direct": ("#1f77b4", "circle", "o"), "staged": ("#ff7f0e", "triangle", "^")}
    profiles = []
    for name, profile, result in (
        ("direct", comparison.direct_profile, comparison.direct),
        ("staged", comparison.staged_profile, comparison.staged),
    ):
        color = styles[name][0]
        times = [*profile.times, result.t_max]
        speeds = [*profile.speeds, profile.speeds[-1]]
        profiles.append(
            hv.Curve((times, speeds), kdims=[TIME], vdims=[SWEEP_DIMS["omega"]])
            .relabel(name)
            .opts(color=color, line_width=2, backend="bokeh")
            .opts(color=color, linewidth=1.8, backend="matplotlib")
        )
    top = _overlay(profiles, "Drive speed of the two start-ups", width, height, legend="right")
    run = hv.Dimension("run", label="run")
    level = comparison.direct.amplitude_without_abb * UM_PER_M
    marks: list[hv.Element] = []
    counts = []
    for name, result in (("direct", comparison.direct), ("staged", comparison.staged)):
        color, marker, mpl_marker = styles[name]
        index = np.flatnonzero(result.settled)
        counts.append(f"{name} {index.size}/{result.settled.size}")
        marks.append(
            hv.Scatter(
                (index + 1, result.amplitude[index] * UM_PER_M), kdims=[run], vdims=[AMPLITUDE]
            )
            .relabel(name)
            .opts(color=color, marker=marker, size=9, tools=["hover"], backend="bokeh")
            .opts(color=color, marker=mpl_marker, s=40, backend="matplotlib")
        )
    marks.append(
        hv.HLine(level)
        .opts(color="black", line_dash="dashed", line_width=1.5, backend="bokeh")
        .opts(color="black", linestyle="dashed", linewidth=1.0, backend="matplotlib")
    )
    bottom = _overlay(
        marks,
        f"Resting whirl per run (settled: {', '.join(counts)}; dashed: without balancer)",
        width,
        height,
        legend="right",
    )
    runs = comparison.direct.settled.size
    axes = {"xlim": (0.5, runs + 0.5), "xlabel": "run", "ylabel": AMPLITUDE.pprint_label}
    bottom = bottom.opts(**axes, backend="bokeh").opts(**axes, backend="matplotlib")
    return _column([top, bottom], width, 2 * height)


def _column(panels: Sequence[hv.Overlay], width: int, height: int, cols: int = 1) -> hv.Layout:
    """Panels one above the other (or in ``cols`` columns side by side), ``width`` x
    ``height`` pixels in all for matplotlib."""
    space = {"vspace": 0.4} if cols == 1 else {"hspace": 0.8}
    return (
        hv.Layout(list(panels))
        .cols(cols)
        .opts(shared_axes=False, backend="bokeh")
        .opts(
            sublabel_format="",
            shared_axes=False,
            fig_inches=(width / 100, height / 100),
            **space,
            backend="matplotlib",
        )
    )


#: Colours of the resting classes of a basin map (:data:`autobalancer.friction.basins.CLASSES`):
#: better than without balancer, worse, not at rest at the cap.
BASIN_COLORS = {"better": "#2ca02c", "worse": "#d62728", "moving": "#7f7f7f"}
#: Words of the classes on the colour bar.
BASIN_LABELS = {
    "better": "at rest, whirl ≤\nwithout balancer",
    "worse": "at rest, whirl >\nwithout balancer",
    "moving": "still moving\nat the cap",
}
BETA1_START = hv.Dimension("beta1_start", label="β₁(0), ball 1 at the start", unit="deg")
BETA2_START = hv.Dimension("beta2_start", label="β₂(0), ball 2 at the start", unit="deg")
REST_CLASS = hv.Dimension("rest_class", label="resting class")
SETTLE_TIME = hv.Dimension("settle_time", label="settle time", unit="s")
SET_OUTLINE_LABEL = "boundary of the equilibrium set"
SET_OUTSIDE_LABEL = "start outside the equilibrium set"
#: Most dots per axis that mark the starts outside the set.
OUTSIDE_DOTS = 40


def _set_field(
    result: BasinMap, equilibrium_set: EquilibriumSetMap | None
) -> tuple[NDArray, NDArray, NDArray]:
    """β1, β2 (deg) and whether each point (rows = β2) is in the equilibrium set: of
    ``equilibrium_set`` when given, else of the basin map's own grid."""
    if equilibrium_set is not None:
        x, y = np.degrees(equilibrium_set.beta1), np.degrees(equilibrium_set.beta2)
        return x, y, equilibrium_set.in_set.T
    return np.degrees(result.beta1_start), np.degrees(result.beta2_start), result.start_in_set.T


def basin_set_outline(
    result: BasinMap, equilibrium_set: EquilibriumSetMap | None = None
) -> list[NDArray]:
    """The boundary of the equilibrium set over (β1, β2) in degrees, as paths (n, 2): of
    ``equilibrium_set`` when given (a finer map of the same parameters), else of the
    basin map's own grid (:attr:`~autobalancer.friction.basins.BasinMap.start_in_set`)."""
    x, y, inside = _set_field(result, equilibrium_set)
    field = inside.astype(float)
    if field.min() == field.max():
        return []
    return list(contourpy.contour_generator(x, y, field, line_type="Separate").lines(0.5))


def basin_set_outside(
    result: BasinMap, equilibrium_set: EquilibriumSetMap | None = None
) -> dict[str, NDArray]:
    """Points (β1, β2 in deg) outside the equilibrium set on a grid of at most
    :data:`OUTSIDE_DOTS` per axis: the dots that mark which side of the boundary is out."""
    x, y, inside = _set_field(result, equilibrium_set)
    step = max(1, math.ceil(x.size / OUTSIDE_DOTS))
    xs, ys = np.meshgrid(x[::step], y[::step])
    out = ~inside[::step, ::step]
    return {"beta1_start": xs[out], "beta2_start": ys[out]}


def basin_map_title(result: BasinMap) -> str:
    """The basin map's title: Ω and μ."""
    return f"Where the balls rest (Ω = {result.omega:.4g} rad/s, μ = {format_mu(result.mu)})"


def basin_map_figure(
    result: BasinMap,
    equilibrium_set: EquilibriumSetMap | None = None,
    *,
    width: int = 1100,
    height: int = 560,
) -> hv.Layout:
    """The basin map of the dry-friction balancer: two panels over the initial ball angles
    (β1(0), β2(0)) in degrees.

    Left: the resting class of every start (:data:`BASIN_COLORS`, named on the colour bar
    with its share of the starts: at rest with the whirl a no larger than a₀, the whirl
    without balancer; at rest with a > a₀; not at rest at the cap); right: the settle time
    (s; grey: not at rest). Both carry the boundary of the equilibrium set (black line) and
    white dots on the starts outside it (of ``equilibrium_set`` when given, else of the
    map's own grid): inside, the balls could rest where they start. ``width`` x ``height``
    pixels for both panels (Bokeh; matplotlib at 100 dpi).
    """
    x, y = np.degrees(result.beta1_start), np.degrees(result.beta2_start)
    names = list(BASIN_COLORS)
    cmap = [BASIN_COLORS[n] for n in names]
    ticks = [
        (float(k), f"{BASIN_LABELS[n]}: {result.fraction(n):.0%}") for k, n in enumerate(names)
    ]
    axes = {"xticks": MAP_TICKS, "yticks": MAP_TICKS}
    panel = (width // 2, height)
    lines = (
        hv.Contours(
            [
                {"beta1_start": p[:, 0], "beta2_start": p[:, 1]}
                for p in basin_set_outline(result, equilibrium_set)
            ],
            kdims=[BETA1_START, BETA2_START],
            label=SET_OUTLINE_LABEL,
        )
        .opts(color="black", line_width=1.5, backend="bokeh")
        .opts(color="black", linewidth=1.2, backend="matplotlib")
    )
    dots = (
        hv.Points(
            basin_set_outside(result, equilibrium_set),
            kdims=[BETA1_START, BETA2_START],
            label=SET_OUTSIDE_LABEL,
        )
        .opts(color="white", size=3, line_color="black", line_width=0.5, backend="bokeh")
        .opts(color="white", s=6, edgecolors="black", linewidth=0.3, backend="matplotlib")
    )
    classes = hv.Image(
        (x, y, result.rest_class.T.astype(float)),
        kdims=[BETA1_START, BETA2_START],
        vdims=[REST_CLASS.clone(range=(-0.5, 2.5))],
    )
    # The colour bar's ticks name the classes: no label beside them.
    class_colours = {"cmap": cmap, "clim": (-0.5, 2.5), "colorbar": True, "clabel": "", **axes}
    classes = classes.opts(**class_colours, cticks=ticks, tools=["hover"], backend="bokeh").opts(
        **class_colours, cbar_ticks=ticks, backend="matplotlib"
    )
    times = result.settle_time.T
    finite = times[np.isfinite(times)]
    span = colour_range((float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0))
    time_colours = {
        "cmap": "viridis" if finite.size else [BASIN_COLORS["moving"]],
        "clim": span,
        "colorbar": bool(finite.size),
        "clipping_colors": {"NaN": BASIN_COLORS["moving"]},
        **axes,
    }
    # No start at rest: all grey, drawn from zeros (an all-NaN image warns in matplotlib).
    shown = times if finite.size else np.zeros_like(times)
    settle = hv.Image(
        (x, y, shown), kdims=[BETA1_START, BETA2_START], vdims=[SETTLE_TIME.clone(range=span)]
    )
    settle = settle.opts(**time_colours, tools=["hover"], backend="bokeh").opts(
        **time_colours, backend="matplotlib"
    )
    left = _overlay(
        [classes, lines, dots], basin_map_title(result), *panel, legend="bottom", colorbar=True
    )
    times_title = (
        f"Settle time: median {np.median(finite):.3g} s, 90 % {np.percentile(finite, 90):.3g} s"
        + (" (grey: not at rest)" if finite.size < times.size else "")
        if finite.size
        else "Settle time: no start came to rest (grey)"
    )
    right = _overlay([settle, lines, dots], times_title, *panel, legend="bottom", colorbar=True)
    small = {"title": 10, "labels": 9, "xticks": 8, "yticks": 8, "cticks": 8, "legend": 8}
    mpl = {"fontsize": small, "legend_cols": 1, "backend": "matplotlib"}
    return _column([left.opts(**mpl), right.opts(**mpl)], width, height, cols=2)
