"""The dashboard's stability diagram and (ω, D) stability map as plain Bokeh models, patched
in place.

:func:`autobalancer.views.figures.stability_figure` and
:func:`~autobalancer.views.figures.stability_map_figure` are these plots for export and the
papers' figures (HoloViews). As for the equilibrium-set map (:mod:`.live_map`), the live
versions draw the same data from the same helpers of :mod:`autobalancer.views.figures`
(:func:`~autobalancer.views.figures.stability_columns`,
:func:`~autobalancer.views.figures.stability_title`,
:func:`~autobalancer.views.figures.stability_map_field`, the styles) into one Bokeh figure
each, whose data sources, marked speeds, colour range and title are replaced on each
update: a new speed sends two numbers and a title, not a plot, and the figures keep the
user's zoom.
"""

from __future__ import annotations

import math

import numpy as np
import panel as pn
from bokeh.models import (
    ColorBar,
    ColumnDataSource,
    DataRange1d,
    HoverTool,
    LinearColorMapper,
    Range1d,
    Span,
)
from bokeh.plotting import figure
from holoviews.plotting.util import process_cmap
from numpy.typing import NDArray

from autobalancer.shaft.branch import StabilityMap, StabilitySweep
from autobalancer.views.figures import (
    BALL_DAMPING,
    CURRENT_SPEED_LINE,
    MAX_RE,
    NATURAL_FREQUENCY_LINE,
    NO_BALANCED_STATE_COLOR,
    OMEGA,
    STABILITY_COLORS,
    STABILITY_LABELS,
    STABILITY_MAP_CMAP,
    STAR_STYLE,
    stability_columns,
    stability_figure,
    stability_map_field,
    stability_map_figure,
    stability_map_title,
    stability_title,
)

__all__ = ["LiveStability", "LiveStabilityMap"]


def _speed_figure(width: int, height: int, vertical) -> figure:
    """An empty figure with the speed ω across and the dimension ``vertical`` up."""
    fig = figure(
        width=width,
        height=height,
        x_range=Range1d(0.0, 1.0),
        tools="pan,wheel_zoom,box_zoom,save,reset",
        title="",
        min_border=10,
    )
    fig.xaxis.axis_label = OMEGA.pprint_label
    fig.yaxis.axis_label = vertical.pprint_label
    fig.title.text_font_size = "12px"  # the titles name the marked values: long
    return fig


def _padded(speeds) -> tuple[float, float]:
    """The speed axis of a sweep over ``speeds``: their range and 2 % either side."""
    w = np.asarray(speeds, dtype=float)
    low, high = (float(w.min()), float(w.max())) if w.size else (0.0, 1.0)
    pad = 0.02 * (high - low) or 1.0
    return low - pad, high + pad


def _location(value: float | None) -> float | None:
    """A Span's location: the value, or None (hidden) when not finite."""
    return float(value) if value is not None and math.isfinite(value) else None


class LiveStability:
    """The stability diagram (max Re λ of the balanced state against ω): one Bokeh figure.

    :meth:`show` replaces the curve's data (only when ``sweep`` is a new object), the two
    marked speeds and the title. The speed axis covers the sweep; the growth axis follows
    the data until the user zooms (then it stays until *reset*).

    Attributes
    ----------
    pane : pn.pane.Bokeh
        What the page shows.
    bokeh : bokeh.plotting.figure
        The figure.
    sweep, natural_frequency, omega
        What was shown last (None before the first :meth:`show`).
    """

    def __init__(self, width: int = 720, height: int = 420) -> None:
        self.sweep: StabilitySweep | None = None
        self.natural_frequency: float | None = None
        self.omega: float | None = None
        self._extent: tuple[float, float] | None = None
        fig = _speed_figure(width, height, MAX_RE)
        self.curve_source = ColumnDataSource({"omega": [], "max_real_eigenvalue": []})
        self.stable_source = ColumnDataSource({"omega": [], "max_real_eigenvalue": []})
        curve = fig.line(
            "omega",
            "max_real_eigenvalue",
            source=self.curve_source,
            color=STABILITY_COLORS["curve"],
            line_width=2,
            legend_label=STABILITY_LABELS["curve"],
        )
        stable = fig.scatter(
            "omega",
            "max_real_eigenvalue",
            source=self.stable_source,
            color=STABILITY_COLORS["stable"],
            size=5,
            legend_label=STABILITY_LABELS["stable"],
        )
        fig.y_range = DataRange1d(renderers=[curve, stable])
        fig.legend.location = "top_right"
        fig.add_layout(Span(location=0.0, dimension="width", line_color="black", line_width=1))
        self.natural_frequency_line, self.speed_line = (
            Span(dimension="height", line_dash=dash, line_color=color, line_width=1.5)
            for dash, color in (NATURAL_FREQUENCY_LINE, CURRENT_SPEED_LINE)
        )
        fig.add_layout(self.natural_frequency_line)
        fig.add_layout(self.speed_line)
        fig.add_tools(
            HoverTool(
                renderers=[curve],
                tooltips=[
                    (OMEGA.pprint_label, "@{omega}"),
                    (MAX_RE.pprint_label, "@{max_real_eigenvalue}"),
                ],
            )
        )
        self.bokeh = fig
        self.pane = pn.pane.Bokeh(fig)

    @property
    def figure(self):
        """The same diagram as a HoloViews figure (export; built on each call)."""
        if self.sweep is None:
            return None
        return stability_figure(self.sweep, self.natural_frequency, self.omega)

    def show(
        self, sweep: StabilitySweep, natural_frequency: float | None, omega: float | None
    ) -> None:
        """Show ``sweep`` with the speeds ``natural_frequency`` and ``omega`` (rad/s) marked.

        In a server session the models change on the session's event loop (at once in a
        callback that holds the document, else on its next tick)."""
        new_data = sweep is not self.sweep
        self.sweep, self.natural_frequency, self.omega = sweep, natural_frequency, omega
        title = stability_title(natural_frequency, omega)
        columns = None
        if new_data:
            w, growth, stable = stability_columns(sweep)
            columns = (
                {"omega": w, "max_real_eigenvalue": growth},
                {"omega": w[stable], "max_real_eigenvalue": growth[stable]},
            )
        extent = _padded(sweep.omega)
        new_extent = extent != self._extent  # else the speed axis keeps the user's zoom
        self._extent = extent

        def apply() -> None:
            if columns is not None:
                self.curve_source.data, self.stable_source.data = columns
            if new_extent:
                self.bokeh.x_range.update(start=extent[0], end=extent[1])
            self.natural_frequency_line.location = _location(natural_frequency)
            self.speed_line.location = _location(omega)
            self.bokeh.title.text = title

        pn.state.execute(apply, schedule="auto")


def _cells(centres: NDArray, name: str) -> tuple[float, float]:
    """Start and length of an image axis whose pixels are centred on equally spaced
    ``centres`` (a Bokeh image needs equal spacing; ``name`` is for the error)."""
    step = float(centres[1] - centres[0]) if centres.size > 1 else 1.0
    if centres.size > 2 and not np.allclose(np.diff(centres), step, rtol=1e-9):
        raise ValueError(f"the live stability map needs equally spaced {name}")
    return float(centres[0]) - step / 2, float(centres[-1] - centres[0]) + step


class LiveStabilityMap:
    """The (ω, D) stability map with the current point starred: one Bokeh figure.

    :meth:`show` replaces the image and colour range (only when ``result`` is a new
    object), the star and the title.

    Attributes
    ----------
    pane : pn.pane.Bokeh
        What the page shows.
    bokeh : bokeh.plotting.figure
        The figure.
    result, omega, damping
        What was shown last (None before the first :meth:`show`).
    """

    def __init__(self, width: int = 720, height: int = 520) -> None:
        self.result: StabilityMap | None = None
        self.omega: float | None = None
        self.damping: float | None = None
        self._extent: tuple[float, float, float, float] | None = None
        fig = _speed_figure(width, height, BALL_DAMPING)
        fig.y_range = Range1d(0.0, 1.0)
        fig.xgrid.visible = fig.ygrid.visible = False
        self.mapper = LinearColorMapper(
            palette=process_cmap(STABILITY_MAP_CMAP, 256),
            low=-1.0,
            high=1.0,
            nan_color=NO_BALANCED_STATE_COLOR,
        )
        self.image_source = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []})
        image = fig.image(
            source=self.image_source, color_mapper=self.mapper, x="x", y="y", dw="dw", dh="dh"
        )
        fig.add_layout(ColorBar(color_mapper=self.mapper, title=MAX_RE.pprint_label), "right")
        self.star_source = ColumnDataSource({"omega": [], "ball_damping": []})
        star = dict(STAR_STYLE)
        fig.scatter(
            "omega",
            "ball_damping",
            source=self.star_source,
            fill_color=star.pop("color"),
            legend_label="current",
            **star,
        )
        fig.legend.location = "top_right"
        fig.add_tools(
            HoverTool(
                renderers=[image],
                tooltips=[
                    (OMEGA.pprint_label, "$x"),
                    (BALL_DAMPING.pprint_label, "$y"),
                    (MAX_RE.pprint_label, "@image"),
                ],
            )
        )
        self.bokeh = fig
        self.pane = pn.pane.Bokeh(fig)

    @property
    def figure(self):
        """The same map as a HoloViews figure (export; built on each call)."""
        if self.result is None:
            return None
        return stability_map_figure(self.result, self.omega, self.damping)

    def show(self, result: StabilityMap, omega: float | None, damping: float | None) -> None:
        """Show ``result`` with the point (``omega`` rad/s, ``damping`` N m s) starred."""
        new_data = result is not self.result
        self.result, self.omega, self.damping = result, omega, damping
        title = stability_map_title(omega, damping)
        marked = _location(omega) is not None and _location(damping) is not None
        star = {"omega": [omega] if marked else [], "ball_damping": [damping] if marked else []}
        image, extent = None, self._extent
        if new_data:
            w, d, growth, span = stability_map_field(result)
            (x0, dw), (y0, dd) = _cells(w, "ω"), _cells(d, "D")
            data = {"image": [growth], "x": [x0], "y": [y0], "dw": [dw], "dh": [dd]}
            image, extent = (data, span), (x0, x0 + dw, y0, y0 + dd)
        new_extent = extent != self._extent  # else the axes keep the user's zoom
        self._extent = extent

        def apply() -> None:
            if image is not None:
                data, span = image
                self.mapper.update(low=-span, high=span)
                self.image_source.data = data
            if new_extent:
                left, right, bottom, top = extent
                self.bokeh.x_range.update(start=left, end=right)
                self.bokeh.y_range.update(start=bottom, end=top)
            self.star_source.data = star
            self.bokeh.title.text = title

        pn.state.execute(apply, schedule="auto")
