"""The dashboard's (β1, β2) map of the equilibrium set as plain Bokeh models, patched in place.

:func:`autobalancer.views.figures.equilibrium_set_figure` is the map for export and the
papers' figures (HoloViews). Redrawing it live costs a HoloViews update per change (its
``freeze`` re-indexes the whole Bokeh document, 100–150 ms on the dashboard's page); this
draws the same layers from the same data helpers of :mod:`autobalancer.views.figures`
(:func:`~autobalancer.views.figures.amplitude_field`,
:func:`~autobalancer.views.figures.no_balancer_lines`,
:func:`~autobalancer.views.figures.equilibria_rows`, the title, labels and styles) with one
Bokeh figure whose data sources, colour range and title are replaced on each update: the
browser receives only the new data, and the figure keeps its ranges (the user's zoom).

The image arrives coloured (:func:`rgba_image`, the rule of Bokeh's ``LinearColorMapper``
applied here): the browser would otherwise colour it again for each of the new data, the
new lower and the new upper end of the colour range (6–9 ms each on a 2-core machine).
The amplitudes travel alongside for the hover, and the colour bar has the range.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import panel as pn
from bokeh.models import ColorBar, ColumnDataSource, HoverTool, LinearColorMapper
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from autobalancer.friction.equilibrium_set import EquilibriumSetMap
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.views.figures import (
    AMPLITUDE,
    BETA1,
    BETA2,
    CONTOUR_STYLE,
    MAP_TICKS,
    MARKER_STYLES,
    RESTING_LABEL,
    RESTING_STYLE,
    amplitude_field,
    equilibria_rows,
    equilibrium_set_figure,
    equilibrium_set_title,
    no_balancer_lines,
    resting_rows,
)

__all__ = ["PALETTE", "LiveMap", "map_columns", "rgba_image"]

#: The map's colours (the HoloViews figure's default, viridis).
PALETTE = list(Viridis256)


def rgba_image(values: np.ndarray, low: float, high: float, palette: list[str]) -> np.ndarray:
    """``values`` coloured as Bokeh's ``LinearColorMapper(palette, low, high)`` colours
    them, packed for ``image_rgba`` (uint32, bytes R, G, B, A): colour
    ``floor((v - low) / (high - low) * N)`` of the N colours, clipped to the first and the
    last; NaN transparent."""
    colours = np.array(
        [[int(c[i : i + 2], 16) for i in (1, 3, 5)] + [255] for c in palette], dtype=np.uint8
    )
    finite = np.isfinite(values)
    scaled = (np.where(finite, values, low) - low) / (high - low) * len(palette)
    index = np.clip(np.floor(scaled), 0, len(palette) - 1).astype(np.intp)
    rgba = colours[index]
    rgba[~finite] = 0
    return np.ascontiguousarray(rgba).view(np.uint32).reshape(values.shape)


def map_columns(
    result: EquilibriumSetMap, equilibria: Iterable[ViscousEquilibrium]
) -> tuple[dict, dict, dict[bool, dict], tuple[float, float]]:
    """The data of the live map: the image's (``image`` RGBA, ``amplitude`` µm), the
    contour's and the stable and unstable equilibria's ColumnDataSource columns, and the
    colour range."""
    x, y, z, span = amplitude_field(result, masked=True)
    dx = float(x[1] - x[0]) if len(x) > 1 else 1.0
    dy = float(y[1] - y[0]) if len(y) > 1 else 1.0
    low, high = span
    if not high > low:  # a constant image still needs a colour range
        low, high = low - 0.5, high + 0.5
    image = {
        "image": [rgba_image(z, low, high, PALETTE)],
        "amplitude": [z],
        "x": [float(x[0]) - dx / 2],
        "y": [float(y[0]) - dy / 2],
        "dw": [float(x[-1] - x[0]) + dx],
        "dh": [float(y[-1] - y[0]) + dy],
    }
    xs, ys = no_balancer_lines(result)
    equilibria = list(equilibria)
    points = {}
    for stable in (True, False):
        rows = equilibria_rows(equilibria, stable)
        columns = list(zip(*rows, strict=True)) if rows else [(), (), (), ()]
        points[stable] = {
            "beta1": np.asarray(columns[0], dtype=float),
            "beta2": np.asarray(columns[1], dtype=float),
            "amplitude": np.asarray(columns[2], dtype=float),
            "kind": list(columns[3]),
        }
    return image, {"xs": xs, "ys": ys}, points, (low, high)


class LiveMap:
    """The dashboard's equilibrium-set map: one Bokeh figure updated in place.

    Attributes
    ----------
    pane : pn.pane.Bokeh
        What the page shows.
    bokeh : bokeh.plotting.figure
        The figure; :meth:`show` changes only its data sources, colour range and title.
    result, equilibria, rests
        The map shown last (None and () before the first :meth:`show`) and the resting
        positions on it (ball angles (runs, 2) rad, amplitudes (runs,) m; or None).
    """

    def __init__(self, width: int = 680, height: int = 640) -> None:
        self.result: EquilibriumSetMap | None = None
        self.equilibria: tuple[ViscousEquilibrium, ...] = ()
        self.rests: tuple[np.ndarray, np.ndarray] | None = None
        self._figure = None
        fig = figure(
            width=width,
            height=height,
            x_range=(0, 360),
            y_range=(0, 360),
            tools="pan,wheel_zoom,box_zoom,save,reset",
            title="",
            min_border=10,
        )
        fig.xaxis.axis_label = BETA1.pprint_label
        fig.yaxis.axis_label = BETA2.pprint_label
        fig.xaxis.ticker = fig.yaxis.ticker = MAP_TICKS
        fig.xgrid.visible = fig.ygrid.visible = False
        self.mapper = LinearColorMapper(  # of the colour bar (the image comes coloured)
            palette=PALETTE, low=0.0, high=1.0, nan_color=(0, 0, 0, 0)
        )
        self.image_source = ColumnDataSource(
            {"image": [], "amplitude": [], "x": [], "y": [], "dw": [], "dh": []}
        )
        image = fig.image_rgba(source=self.image_source, x="x", y="y", dw="dw", dh="dh")
        fig.add_layout(ColorBar(color_mapper=self.mapper, title=AMPLITUDE.pprint_label), "right")
        self.line_source = ColumnDataSource({"xs": [], "ys": []})
        style = dict(CONTOUR_STYLE)
        fig.multi_line(
            xs="xs",
            ys="ys",
            source=self.line_source,
            line_color=style.pop("color"),
            **style,
        )
        self.point_sources = {}
        point_renderers = []
        for stable in (True, False):
            source = ColumnDataSource({"beta1": [], "beta2": [], "amplitude": [], "kind": []})
            self.point_sources[stable] = source
            style = dict(MARKER_STYLES[stable])
            color = style.pop("color", None)
            if color is not None:
                style.update(fill_color=color)
            point_renderers.append(fig.scatter(x="beta1", y="beta2", source=source, **style))
        self.rest_source = ColumnDataSource({"beta1": [], "beta2": [], "amplitude": []})
        style = dict(RESTING_STYLE)
        rests = fig.scatter(
            x="beta1",
            y="beta2",
            source=self.rest_source,
            fill_color=style.pop("color"),
            legend_label=RESTING_LABEL,
            **style,
        )
        fig.legend.visible = False  # its one entry, the resting positions: shown with them
        labels = [BETA1.pprint_label, BETA2.pprint_label, AMPLITUDE.pprint_label]
        fig.add_tools(
            HoverTool(
                renderers=[image],
                tooltips=[(labels[0], "$x"), (labels[1], "$y"), (labels[2], "@amplitude")],
            ),
            HoverTool(
                renderers=[rests],
                tooltips=[
                    (labels[0], "@{beta1}"),
                    (labels[1], "@{beta2}"),
                    (labels[2], "@{amplitude}"),
                    ("", RESTING_LABEL),
                ],
            ),
            HoverTool(
                renderers=point_renderers,
                tooltips=[
                    (labels[0], "@{beta1}"),
                    (labels[1], "@{beta2}"),
                    (labels[2], "@{amplitude}"),
                    ("equilibrium", "@{kind}"),
                ],
            ),
        )
        self.bokeh = fig
        self.pane = pn.pane.Bokeh(fig)

    @property
    def figure(self):
        """The same map as a HoloViews figure (export; built on first use after a change)."""
        if self._figure is None and self.result is not None:
            self._figure = equilibrium_set_figure(
                self.result, self.equilibria, legend=None, rests=self.rests
            )
        return self._figure

    def show(
        self,
        result: EquilibriumSetMap,
        equilibria: Iterable[ViscousEquilibrium],
        rests: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Show ``result``, ``equilibria`` and the resting positions ``rests`` (ball angles
        (runs, 2) rad, amplitudes (runs,) m) of simulated runs at the same parameters: new
        data in the same figure (the zoom stays).

        In a server session the models change on the session's event loop (at once in a
        callback that holds the document, else on its next tick)."""
        # The legend (of the resting positions) re-renders its items whenever their data
        # change: leave an empty layer untouched.
        new_rests = rests is not None or self.rests is not None
        self.result, self.equilibria, self.rests = result, tuple(equilibria), rests
        self._figure = None
        rows = resting_rows(*rests) if rests is not None else np.zeros((0, 3))
        rest = {"beta1": rows[:, 0], "beta2": rows[:, 1], "amplitude": rows[:, 2]}
        image, lines, points, (low, high) = map_columns(result, self.equilibria)
        title = equilibrium_set_title(result)

        def apply() -> None:
            self.mapper.update(low=low, high=high)
            self.image_source.data = image
            self.line_source.data = lines
            for stable, source in self.point_sources.items():
                source.data = points[stable]
            if new_rests:
                self.rest_source.data = rest
                self.bokeh.legend.visible = rests is not None
            self.bokeh.title.text = title

        pn.state.execute(apply, schedule="auto")
