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

import math
from collections.abc import Iterable, Sequence

import contourpy
import holoviews as hv
import holoviews.plotting.bokeh  # registers the Bokeh backend that the styles target
import holoviews.plotting.mpl  # registers matplotlib (loaded second: Bokeh stays current)
import numpy as np
from numpy.typing import NDArray

from autobalancer.friction.equilibrium_set import EquilibriumSetMap, SetFractionSweep
from autobalancer.friction.simulation import StickSlipResult, Trajectory
from autobalancer.friction.startup import StartupComparison
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.naming import TARGET_STATIONS
from autobalancer.naming import target_function_mm2 as target_of
from autobalancer.shaft.branch import StabilityMap, StabilitySweep

__all__ = [
    "AMPLITUDE",
    "BETA1",
    "BETA2",
    "CONTOUR_LABEL",
    "CONTOUR_STYLE",
    "EQUILIBRIA_LABELS",
    "MAP_TICKS",
    "MARKER_STYLES",
    "amplitude_field",
    "ball_angle_figure",
    "equilibria_points",
    "equilibria_rows",
    "equilibrium_set_figure",
    "equilibrium_set_layout",
    "equilibrium_set_title",
    "format_mu",
    "no_balancer_contour",
    "no_balancer_lines",
    "response_cases_figure",
    "resting_points",
    "set_fraction_figure",
    "shaft_response_figure",
    "shaft_whirl_figure",
    "stability_figure",
    "stability_map_figure",
    "startup_figure",
    "stick_slip_figure",
    "stick_slip_title",
    "target_function_mm2",
]

#: Micrometres per metre.
UM_PER_M = 1e6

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
    when the set is empty: an all-NaN image has no range), else of the whole plane. The
    HoloViews figure and the dashboard's live map (:mod:`autobalancer.app.live_map`) both
    draw this.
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


def _amplitude_image(result: EquilibriumSetMap, masked: bool) -> hv.Image:
    """Whirl amplitude (µm) on the (β1, β2) grid (:func:`amplitude_field`); the masked image
    carries its colour range on the amplitude dimension."""
    x, y, z, span = amplitude_field(result, masked)
    vdim = AMPLITUDE.clone(range=span) if masked else AMPLITUDE
    return hv.Image((x, y, z), kdims=[BETA1, BETA2], vdims=[vdim])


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
    (:func:`no_balancer_contour`) and the dashboard's live map both draw it."""
    level = result.amplitude_without_abb * UM_PER_M
    x, y, z, _span = amplitude_field(result, masked=False)
    if not (math.isfinite(level) and np.nanmin(z) < level < np.nanmax(z)):
        return [], []
    pieces = contourpy.contour_generator(x, y, z, line_type="Separate").lines(level)
    if not pieces:
        return [], []
    gap = np.full((1, 2), np.nan)
    path = np.concatenate([part for piece in pieces for part in (gap, piece)][1:])
    return [path[:, 0].copy()], [path[:, 1].copy()]


def no_balancer_contour(result: EquilibriumSetMap) -> hv.Contours:
    """:func:`no_balancer_lines` as a HoloViews path of constant amplitude a₀ (µm; may be
    empty). The label is :data:`CONTOUR_LABEL` for every map."""
    level = result.amplitude_without_abb * UM_PER_M
    xs, ys = no_balancer_lines(result)
    paths = [{"beta1": x, "beta2": y, "amplitude": level} for x, y in zip(xs, ys, strict=True)]
    return hv.Contours(paths, kdims=[BETA1, BETA2], vdims=[AMPLITUDE], label=CONTOUR_LABEL)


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


def equilibria_points(equilibria: Iterable[ViscousEquilibrium], stable: bool) -> hv.Points:
    """Ball angles (deg) of the stable or the unstable viscous equilibria, as points."""
    rows = equilibria_rows(equilibria, stable)
    return hv.Points(
        rows, kdims=[BETA1, BETA2], vdims=[AMPLITUDE, KIND], label=EQUILIBRIA_LABELS[stable]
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
    position (None: no legend, which a plot updated in place needs: Bokeh re-attaches a
    legend outside the axes on every update).
    """
    image = _amplitude_image(result, masked=True).opts(
        cmap="viridis",
        colorbar=True,
        clipping_colors={"NaN": "transparent"},
        tools=["hover"],
        width=width,
        height=height,
        xticks=MAP_TICKS,
        yticks=MAP_TICKS,
        backend="bokeh",
    )
    image = image.opts(
        cmap="viridis",
        colorbar=True,
        clipping_colors={"NaN": "white"},
        xticks=MAP_TICKS,
        yticks=MAP_TICKS,
        backend="matplotlib",
    )
    line = (
        no_balancer_contour(result)
        .opts(**CONTOUR_STYLE, backend="bokeh")
        .opts(color="black", linewidth=1.5, linestyle="dashed", backend="matplotlib")
    )
    layers: list[hv.Element] = [image, line]
    if equilibria is not None:
        equilibria = list(equilibria)
        layers.append(
            equilibria_points(equilibria, stable=True)
            .opts(**MARKER_STYLES[True], tools=["hover"], backend="bokeh")
            .opts(marker="*", s=220, color=MARKER_COLOR, edgecolors="white", backend="matplotlib")
        )
        layers.append(
            equilibria_points(equilibria, stable=False)
            .opts(**MARKER_STYLES[False], tools=["hover"], backend="bokeh")
            .opts(
                marker="o",
                s=90,
                facecolors="none",
                edgecolors=MARKER_COLOR,
                linewidth=2,
                backend="matplotlib",
            )
        )
    if rests is not None:
        layers.append(resting_points(*rests))
    title = equilibrium_set_title(result)
    return (
        hv.Overlay(layers)
        .opts(
            title=title,
            legend_position=legend or "bottom",
            show_legend=legend is not None,
            backend="bokeh",
        )
        .opts(
            title=title,
            legend_position="bottom",
            legend_cols=1,
            show_legend=True,
            fig_inches=(width / 100, height / 100),
            aspect="square",
            backend="matplotlib",
        )
    )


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


def resting_points(beta: NDArray, amplitude: NDArray) -> hv.Points:
    """Where simulated runs came to rest: ball angles ``beta`` (runs, 2) in rad, amplitude m."""
    points = hv.Points(
        resting_rows(beta, amplitude), kdims=[BETA1, BETA2], vdims=[AMPLITUDE], label=RESTING_LABEL
    )
    return points.opts(**RESTING_STYLE, tools=["hover"], backend="bokeh").opts(
        marker="o", s=16, color="black", edgecolors="white", linewidth=0.5, backend="matplotlib"
    )


def _vline(x: float, dash: str, color: str) -> hv.VLine:
    return (
        hv.VLine(x)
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


def stability_figure(
    sweep: StabilitySweep,
    natural_frequency: float | None,
    omega: float | None,
    *,
    width: int = 720,
    height: int = 420,
) -> hv.Overlay:
    """max Re(λ) (1/s) of the balanced state against the drive speed ω (rad/s), Fig. 5a.

    ``sweep`` is a :class:`~autobalancer.shaft.branch.StabilitySweep` (NaN entries,
    where the balanced state does not exist, leave gaps). A solid line marks
    max Re λ = 0 (stable below), a dotted vertical line the first natural frequency
    ``natural_frequency`` (rad/s) and a dashed one the current speed ``omega`` (rad/s);
    either may be None.
    """
    w, growth, stable = stability_columns(sweep)
    curve = (
        hv.Curve((w, growth), kdims=[OMEGA], vdims=[MAX_RE], label=STABILITY_LABELS["curve"])
        .opts(color=STABILITY_COLORS["curve"], line_width=2, tools=["hover"], backend="bokeh")
        .opts(color=STABILITY_COLORS["curve"], linewidth=1.8, backend="matplotlib")
    )
    marks = (
        hv.Points(
            (w[stable], growth[stable]), kdims=[OMEGA, MAX_RE], label=STABILITY_LABELS["stable"]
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
    if _finite(natural_frequency):
        layers.append(_vline(natural_frequency, *NATURAL_FREQUENCY_LINE))
    if _finite(omega):
        layers.append(_vline(omega, *CURRENT_SPEED_LINE))
    title = stability_title(natural_frequency, omega)
    return _overlay(layers, title, width, height, legend="top_right")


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


def stability_map_figure(
    result: StabilityMap,
    omega: float | None = None,
    damping: float | None = None,
    *,
    width: int = 720,
    height: int = 520,
) -> hv.Overlay:
    """max Re(λ) (1/s) of the balanced state over the (ω, D) plane, Fig. 5b.

    ``result`` is a :class:`~autobalancer.shaft.branch.StabilityMap`. The
    colour scale is diverging and centred on zero: blue is stable, red unstable (clipped at
    the largest |max Re λ| of the stable side so the boundary stands out), grey where no
    balanced state exists. A star marks the current point (``omega`` rad/s, ``damping``
    N m s) when both are given.
    """
    w, d, growth, span = stability_map_field(result)
    mesh = hv.QuadMesh((w, d, growth), kdims=[OMEGA, BALL_DAMPING], vdims=[MAX_RE])
    colours = {
        "cmap": STABILITY_MAP_CMAP,
        "clim": (-span, span),
        "colorbar": True,
        "clipping_colors": {"NaN": NO_BALANCED_STATE_COLOR},
    }
    mesh = mesh.opts(tools=["hover"], **colours, backend="bokeh").opts(
        **colours, backend="matplotlib"
    )
    layers: list[hv.Element] = [mesh]
    if _finite(omega) and _finite(damping):
        star = dict(STAR_STYLE)
        layers.append(
            hv.Points([(omega, damping)], kdims=[OMEGA, BALL_DAMPING], label="current")
            .opts(**star, backend="bokeh")
            .opts(marker="*", s=250, color=star["color"], edgecolors="black", backend="matplotlib")
        )
    title = stability_map_title(omega, damping)
    return _overlay(layers, title, width, height, legend=None, colorbar=True)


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


def shaft_whirl_figure(
    table: dict,
    t_end: float,
    *,
    width: int = 720,
    height: int = 380,
    runs: Sequence[str] = ("", "_free"),
    title: str | None = None,
) -> hv.Overlay:
    """Whirl radii rs1, rb1, rim1 (mm) against time (s), with balls (solid) and without
    (dashed), from a table of :func:`autobalancer.shaft.response.response_table` (SI units).
    When the table has each radius's extremes between rows, the line runs through them
    (down to the smallest, up to the largest at every row), so it covers everything the
    integration steps passed through however far apart the rows are.

    The time axis spans [0, ``t_end``] s, so a response that is still being computed grows
    into it; once the table reaches ``t_end`` the title gives the target function
    rs1² + rb1² + rim1² at the end with and without balls. ``runs`` picks the runs drawn
    (suffixes of :data:`RESPONSE_RUNS`); ``title`` replaces the first part of the title.
    """
    t = np.asarray(table["t"], dtype=float)
    curves = []
    for suffix, dash, label in (r for r in RESPONSE_RUNS if r[0] in runs):
        for station, color in STATION_COLORS.items():
            x, y = t, np.asarray(table.get(station + suffix, np.zeros(t.size)), dtype=float)
            low, high = (table.get(f"{station}{suffix}_{e}") for e in ("min", "max"))
            if low is not None and high is not None:  # through every row's extremes
                x, y = np.repeat(t, 2), np.column_stack([low, high]).astype(float).ravel()
            curves.append(
                hv.Curve((x, y * MM_PER_M), kdims=[TIME], vdims=[WHIRL])
                .relabel(f"{station} {label}")
                .opts(color=color, line_width=1.5, line_dash=dash, backend="bokeh")
                .opts(color=color, linewidth=1.2, linestyle=dash, backend="matplotlib")
            )
    title = title or "Whirl radii over time"
    if t.size and t[-1] >= t_end * (1 - 1e-9):
        targets = ", ".join(
            f"{target_function_mm2(table, suffix):.4g} mm² {label}"
            for suffix, _, label in RESPONSE_RUNS
            if suffix in runs
        )
        title += f": at t = {t[-1]:.3g} s, rs1² + rb1² + rim1² = {targets}"
    return _over_time(curves, title, width, height, t_end)


def _over_time(
    curves: list[hv.Curve], title: str, width: int, height: int, t_end: float
) -> hv.Overlay:
    """Curves against time, the time axis [0, ``t_end``] s, the legend on the right."""
    return (
        _overlay(curves, title, width, height, legend="top_right", mpl_legend="right")
        .opts(xlim=(0.0, t_end), backend="bokeh")
        .opts(xlim=(0.0, t_end), backend="matplotlib")
    )


def ball_angle_figure(
    table: dict, t_end: float, *, width: int = 720, height: int = 320
) -> hv.Overlay:
    """Ball angles φ (deg, from the first unbalance) against time (s), one curve per ball,
    from a table of :func:`autobalancer.shaft.response.response_table`; time axis [0, ``t_end``]."""
    t = np.asarray(table["t"], dtype=float)
    names = _response_columns(table, "phi") or ["phi11"]
    curves = [
        hv.Curve(
            (t, np.degrees(np.asarray(table.get(name, np.zeros(t.size)), dtype=float))),
            kdims=[TIME],
            vdims=[BALL_ANGLE],
        )
        .relabel(f"φ{name[3:]}")
        .opts(line_width=1.5, backend="bokeh")
        .opts(linewidth=1.2, backend="matplotlib")
        for name in names
    ]
    title = "Ball angles over time (balancer, ball)"
    if t.size and t[-1] >= t_end * (1 - 1e-9):
        final = ", ".join(
            f"φ{n[3:]} = {math.degrees(_wrapped(np.asarray(table[n])[-1])):.0f}°" for n in names
        )
        title += f": at the end {final}"
    return _over_time(curves, title, width, height, t_end)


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
    whether (and when) its balls came to rest."""
    end = (
        f"balls at rest from t = {result.settle_time[0]:.3g} s"
        if result.settled[0]
        else f"still slipping at t = {result.t_end:g} s"
    )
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
) -> hv.Layout:
    """One stick-slip run of the dry-friction balancer over time (paper 001, Sec. 5).

    Above: the whirl amplitude |ρ| (µm) with the amplitude without balancer dashed; below:
    the ball angles β (deg in [0, 360), as dots, so a rolling ball draws a saw-tooth instead
    of a jump line). ``trajectory`` is
    :attr:`autobalancer.friction.simulation.StickSlipResult.trajectory`; ``title`` is put
    before the panels' own titles.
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
    top = _overlay([amplitude, without], title or "Stick-slip run", width, height, legend=None)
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
        times = [*profile.times, result.t_end]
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


def _column(panels: Sequence[hv.Overlay], width: int, height: int) -> hv.Layout:
    """Panels one above the other, ``width`` x ``height`` pixels in all for matplotlib."""
    return (
        hv.Layout(list(panels))
        .cols(1)
        .opts(shared_axes=False, backend="bokeh")
        .opts(
            sublabel_format="",
            shared_axes=False,
            fig_inches=(width / 100, height / 100),
            vspace=0.4,
            backend="matplotlib",
        )
    )
