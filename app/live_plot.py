"""The page's plots: a view's figure rendered to Bokeh once, its data then replaced in place.

The equilibrium-set map, the stability diagram, the (ω, D) stability map, the shapes along
the shaft and the time responses of the page are the figures of
:mod:`autobalancer.views.figures`, the one definition of each plot (layers, styles, labels,
legend, hover tools) that the export uses too. A :class:`LivePlot` renders the figure of
the first :class:`~autobalancer.views.figures.Frame` it is shown (HoloViews to Bokeh), and
shows every later frame by replacing, in that Bokeh figure, the data of the source
HoloViews made of each layer, the positions of the vertical lines, the colour range, the
legend labels that depend on the data, and the title. The browser receives only the new
data in one message; no HoloViews update runs (100–150 ms on the page: it re-indexes the
whole document; 0.4 s for the two streamed time-response figures, which held the event loop
that all sessions share for most of a long run), and the figure keeps the user's zoom. A
streamed time response (:class:`LiveResponse`) sends only its new rows.

A plot can keep its colour range (:meth:`LivePlot.keep_color_range`: colours compare
between inputs), and the stability diagram and the time responses can show a pinned case
beside the current one (``pin``: the layers of
:func:`~autobalancer.views.figures.pinned_frame`, drawn by the views' figure; pinning or
unpinning draws a new figure, later frames patch the pinned layers' data in as any other's).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Iterable
from typing import Any

import holoviews as hv
import numpy as np
import panel as pn
from bokeh.core.property.vectorization import value
from bokeh.models import DataRange1d
from panel.io import hold

from autobalancer.friction.equilibrium_set import EquilibriumSetMap
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.results import Table
from autobalancer.shaft.branch import StabilityMap, StabilitySweep
from autobalancer.views.figures import (
    EQUILIBRIA_LAYERS,
    PINNED,
    Frame,
    equilibrium_set_frame,
    equilibrium_set_overlay,
    pinned_frame,
    stability_frame,
    stability_map_frame,
    stability_map_overlay,
    stability_overlay,
)

__all__ = [
    "LiveMap",
    "LivePlot",
    "LiveResponse",
    "LiveStability",
    "LiveStabilityMap",
    "image_columns",
]


def image_columns(layer: dict[str, Any]) -> dict[str, list]:
    """The Bokeh ``image`` columns of an image layer (equally spaced pixel centres ``x``,
    ``y`` and values ``z`` (len(y), len(x))): the values and the image's edges, as
    HoloViews makes them."""
    edges = []
    for centres in (np.asarray(layer["x"], float), np.asarray(layer["y"], float)):
        step = float(centres[1] - centres[0]) if centres.size > 1 else 1.0
        edges.append((float(centres[0]) - step / 2, float(centres[-1] - centres[0]) + step))
    (x0, dw), (y0, dh) = edges
    return {"image": [layer["z"]], "x": [x0], "y": [y0], "dw": [dw], "dh": [dh]}


def _edges(image: dict[str, list]) -> dict[str, tuple[float, float]]:
    """The ranges of the axes that an image's columns (:func:`image_columns`) cover."""
    return {
        "x_range": (image["x"][0], image["x"][0] + image["dw"][0]),
        "y_range": (image["y"][0], image["y"][0] + image["dh"][0]),
    }


def _empty(columns: dict[str, Any]) -> bool:
    return all(len(v) == 0 for v in columns.values())


def _unchanged(new: dict[str, Any], old: dict[str, Any]) -> bool:
    """Whether a layer need not be sent again: the same data, or empty before and now (a
    legend re-renders its items whenever their data change)."""
    return new is old or (_empty(new) and _empty(old))


def _held(apply: Callable[[], None]) -> None:
    """``apply()`` with the document held: its changes reach the browser in one message."""
    with hold():
        apply()


class LivePlot:
    """A figure of :mod:`autobalancer.views.figures` in the page, updated in place.

    Parameters
    ----------
    overlay : callable
        The figure's ``*_overlay(frame, width=, height=)`` function.
    width, height : int
        The figure's size (pixels).
    y_follows : tuple of str, or True
        Layers whose data (and that of the layers pinning them) the vertical axis follows
        on each new frame (until the user zooms; True: all layers); otherwise the vertical
        axis stays as first drawn, or follows the image.

    Attributes
    ----------
    pane : pn.pane.Bokeh
        What the page shows (empty until the first :meth:`show`).
    bokeh : bokeh.plotting.figure or None
        The rendered figure (None before the first :meth:`show`).
    frame : Frame or None
        The frame shown last (with the colour range shown).
    kept_range : tuple[float, float] or None
        The colour range kept (:meth:`keep_color_range`); None: each frame's own.
    """

    def __init__(
        self,
        overlay: Callable[..., hv.Overlay],
        *,
        width: int,
        height: int,
        y_follows: tuple[str, ...] | bool = (),
    ) -> None:
        self._overlay = functools.partial(overlay, width=width, height=height)
        self._y_follows = y_follows
        self.frame: Frame | None = None
        self.bokeh = None
        self._handles: dict[str, dict[str, Any]] = {}
        self._image_kind: dict[str, bool] = {}
        self._legend: list[tuple[Any, list[str]]] = []
        self.kept_range: tuple[float, float] | None = None
        self._own_range: tuple[float, float] | None = None  # the last frame's, unkept
        self.pane = pn.pane.Bokeh(None, width=width, height=height)

    def keep_color_range(self, keep: bool) -> None:
        """Keep (``keep``) the colour range shown for every later frame, so that colours
        compare between inputs; or (not ``keep``) colour each frame by its own range again,
        the frame shown too (sends only the new range)."""
        if keep:
            self.kept_range = None if self.frame is None else self.frame.color_range
            return
        self.kept_range = None
        if self.frame is not None and self.frame.color_range != self._own_range:
            LivePlot.show(self, dataclasses.replace(self.frame, color_range=self._own_range))

    def show(
        self, frame: Frame, *, append: bool = False, then: Callable[[], None] | None = None
    ) -> None:
        """Show ``frame``: its layers' data, lines, colour range and title in the figure;
        with ``append`` its layers' rows are added to those shown (the layers' names as
        before). A frame whose layers have other names than the figure's is drawn in a new
        figure. ``then()``, if given, runs right after the figure's models have changed
        (e.g. to change a summary beside the plot in the same message).

        In a server session the models change on the session's event loop, on its next
        tick (a new figure at once, before it enters the page), all in one message to the
        browser (one ``PATCH-DOC``: each change sent alone cost the server a message of its
        own, 9 for a new map). While a colour range is kept (:attr:`kept_range`) the frame
        is coloured by that range instead of its own."""
        if frame is not self.frame:  # (the frame shown again is coloured as it is)
            self._own_range = frame.color_range
        if self.kept_range is not None and frame.color_range is not None:
            frame = dataclasses.replace(frame, color_range=self.kept_range)
        if self.frame is not None and set(frame.layers) != set(self.frame.layers):
            if append:
                raise ValueError(f"cannot append layers {sorted(frame.layers)} to this figure")
            self.bokeh, self.frame = None, None
        first = self.bokeh is None
        if first:
            self._render(frame)
        previous, self.frame = self.frame, frame
        columns = {
            name: self._columns(name, data)
            for name, data in frame.layers.items()
            if append or previous is None or not _unchanged(data, previous.layers[name])
        }
        if append:
            columns = {name: data for name, data in columns.items() if not _empty(data)}
        ranges = {} if previous is None else self._ranges(frame, columns, previous)
        # The browser colours the image again for each end of a new colour range.
        recolour = previous is None or frame.color_range != previous.color_range

        def apply() -> None:
            if recolour and frame.color_range is not None:
                low, high = frame.color_range
                self._handles[self._image]["color_mapper"].update(low=low, high=high)
            for name, data in columns.items():
                if append:
                    self.source(name).stream(data)
                else:
                    self.source(name).data = data
            for name, location in frame.lines.items():
                self.line(name).location = location
            for axis, (start, end) in ranges.items():
                getattr(self.bokeh, axis).update(start=start, end=end)
            for item, names in self._legend:  # an empty layer's entry is hidden
                filled = not all(_empty(frame.layers[n]) for n in names)
                item.visible = filled or (append and item.visible)
                if names and names[0] in frame.labels:
                    item.label = value(frame.labels[names[0]])
            self.bokeh.title.text = frame.title
            if then is not None:
                then()

        if first:  # the new figure is in no document yet: complete it, then show it
            apply()
            self.pane.object = self.bokeh
        else:  # on the next tick, holding the document: a button's event is handled
            # without the lock although Panel deems it safe ('auto'), and under load Bokeh
            # then refused the change ('_pending_writes should be non-None')
            pn.state.execute(functools.partial(_held, apply), schedule=True)

    def source(self, layer: str):
        """The Bokeh data source of ``layer`` (after the first :meth:`show`)."""
        return self._handles[layer]["source"]

    def line(self, name: str):
        """The Bokeh ``Span`` of the vertical line ``name`` (after the first :meth:`show`)."""
        return self._handles[name]["glyph"]

    # -- the rendered figure -------------------------------------------------------------

    def _render(self, frame: Frame) -> None:
        """Render the figure of ``frame`` (lines not drawn at first are drawn somewhere,
        then hidden by :meth:`show`, so that every line has its Bokeh model)."""
        drawn = dataclasses.replace(
            frame, lines={k: 0.0 if v is None else v for k, v in frame.lines.items()}
        )
        plot = hv.renderer("bokeh").get_plot(self._overlay(drawn))
        # Only the Bokeh models are kept. HoloViews hooks the plot to the session end of
        # its document, here Bokeh's process-wide curdoc(), never destroyed: without this
        # every figure of every closed session stayed alive (issue 17).
        plot.document = None
        layers = {**frame.layers, **frame.lines}
        self._handles, self._image_kind = {}, {}
        for subplot in plot.subplots.values():
            element = subplot.current_frame
            if element.group in layers:
                self._handles[element.group] = subplot.handles
                self._image_kind[element.group] = isinstance(element, hv.Image)
        missing = set(layers) - set(self._handles)
        if missing:
            raise RuntimeError(f"the figure has no layer {sorted(missing)}")
        self._image = next((n for n, image in self._image_kind.items() if image), None)
        figure = plot.state
        renderers = {h.get("glyph_renderer"): n for n, h in self._handles.items()}
        self._legend = [
            (item, [renderers[r] for r in item.renderers if r in renderers])
            for legend in figure.legend
            for item in legend.items
        ]
        if self._y_follows:  # (and the layers pinning these)
            follows = frame.layers if self._y_follows is True else self._y_follows
            follows = [n for n in frame.layers if n.removeprefix(PINNED) in follows]
            renderers = [self._handles[n]["glyph_renderer"] for n in follows]
            figure.y_range = DataRange1d(renderers=renderers)
        self.bokeh = figure

    def _columns(self, name: str, data: dict[str, Any]) -> dict[str, Any]:
        return image_columns(data) if self._image_kind[name] else data

    def _ranges(
        self, frame: Frame, columns: dict[str, Any], previous: Frame
    ) -> dict[str, tuple[float, float]]:
        """The axes to set: to the frame's extent and the image's edges where these
        changed (else the axes keep the user's zoom)."""
        ranges = {}
        if frame.extent and frame.extent != previous.extent:
            ranges["x_range"] = frame.extent
        if self._image in columns:
            old = _edges(image_columns(previous.layers[self._image]))
            for axis, edges in _edges(columns[self._image]).items():
                if edges != old[axis]:
                    ranges[axis] = edges
        return ranges


#: The layers of the equilibrium-set map that depend on the map alone (not on the viscous
#: equilibria or the resting positions).
MAP_LAYERS = ("Amplitude", "No_balancer")


class LiveMap(LivePlot):
    """The equilibrium-set map (:func:`~autobalancer.views.figures.equilibrium_set_figure`).

    Attributes
    ----------
    result, equilibria, rests
        The map shown last (None and () before the first :meth:`show`) and the resting
        positions on it (ball angles (runs, 2) rad, amplitudes (runs,) m; or None).
    """

    def __init__(self, width: int = 680, height: int = 720) -> None:
        super().__init__(equilibrium_set_overlay, width=width, height=height)
        self.result: EquilibriumSetMap | None = None
        self.equilibria: tuple[ViscousEquilibrium, ...] = ()
        self.rests: tuple[np.ndarray, np.ndarray] | None = None

    def show(  # type: ignore[override]
        self,
        result: EquilibriumSetMap,
        equilibria: Iterable[ViscousEquilibrium],
        rests: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        then: Callable[[], None] | None = None,
    ) -> None:
        """Show ``result``, ``equilibria`` and the resting positions ``rests`` of simulated
        runs at the same parameters (None: none; the layer stays, empty); ``then``: see
        :meth:`LivePlot.show`."""
        equilibria = tuple(equilibria)
        previous = self.frame
        same_map, same_equilibria = result is self.result, equilibria is self.equilibria
        if previous is not None and same_map and same_equilibria and rests is self.rests:
            frame = previous  # the same map again: nothing of the figure is sent again
        else:
            none = (np.zeros((0, 2)), np.zeros(0))
            frame = equilibrium_set_frame(result, equilibria, rests or none)
            if previous is not None:
                # The layers of what did not change stay the objects shown: not sent again
                # (a new ball damping c keeps the map, a new μ the viscous equilibria).
                kept = dict.fromkeys(MAP_LAYERS if same_map else ())
                if same_equilibria:
                    kept.update(dict.fromkeys(EQUILIBRIA_LAYERS.values()))
                if rests is self.rests:
                    kept["Rests"] = None
                layers = {
                    name: previous.layers[name] if name in kept else data
                    for name, data in frame.layers.items()
                }
                frame = dataclasses.replace(frame, layers=layers)
        self.result, self.equilibria, self.rests = result, equilibria, rests
        super().show(frame, then=then)


class LiveStability(LivePlot):
    """The stability diagram (:func:`~autobalancer.views.figures.stability_figure`); the
    growth axis follows the data until the user zooms.

    Attributes
    ----------
    sweep, natural_frequency, omega
        What was shown last (None before the first :meth:`show`).
    pinned : tuple[StabilitySweep, str] or None
        The pinned case's sweep and its label (:meth:`pin`), drawn with every sweep.
    """

    def __init__(self, width: int = 720, height: int = 420) -> None:
        super().__init__(
            stability_overlay, width=width, height=height, y_follows=("Growth", "Stable")
        )
        self.sweep: StabilitySweep | None = None
        self.natural_frequency: float | None = None
        self.omega: float | None = None
        self.pinned: tuple[StabilitySweep, str] | None = None
        self._pinned_layers: dict[str, dict[str, Any]] = {}

    def pin(self, sweep: StabilitySweep | None, label: str = "") -> None:
        """Draw the curve of ``sweep`` (another case; None: none) faint with every later
        sweep, named ``pinned: <label>`` in the legend; redraws the sweep shown (in a new
        figure: the layers change)."""
        self.pinned = None if sweep is None else (sweep, label)
        self._pinned_layers = {}
        if sweep is not None:
            self._pinned_layers = {"Growth": stability_frame(sweep, None, None).layers["Growth"]}
        if self.sweep is not None:
            self.sweep, sweep = None, self.sweep  # not "the same sweep": its layers change
            self.show(sweep, self.natural_frequency, self.omega)

    def show(  # type: ignore[override]
        self, sweep: StabilitySweep, natural_frequency: float | None, omega: float | None
    ) -> None:
        """Show ``sweep`` with the speeds ``natural_frequency`` and ``omega`` (rad/s) marked
        (None or NaN: not marked), and the pinned case (:meth:`pin`). A new speed sends two
        numbers and a title."""
        frame = stability_frame(sweep, natural_frequency, omega)
        if sweep is self.sweep:  # only the marks move: the curve is not sent again
            frame = dataclasses.replace(frame, layers=self.frame.layers)
        elif self.pinned is not None:  # the same pinned layer object: not sent again
            case = Frame("", self._pinned_layers)
            frame = pinned_frame(frame, case, self.pinned[1])
        self.sweep, self.natural_frequency, self.omega = sweep, natural_frequency, omega
        super().show(frame)


class LiveStabilityMap(LivePlot):
    """The (ω, D) stability map (:func:`~autobalancer.views.figures.stability_map_figure`)
    with the current point starred.

    Attributes
    ----------
    result, omega, damping
        What was shown last (None before the first :meth:`show`).
    """

    def __init__(self, width: int = 720, height: int = 520) -> None:
        super().__init__(stability_map_overlay, width=width, height=height)
        self.result: StabilityMap | None = None
        self.omega: float | None = None
        self.damping: float | None = None

    def show(  # type: ignore[override]
        self, result: StabilityMap, omega: float | None, damping: float | None
    ) -> None:
        """Show ``result`` with the point (``omega`` rad/s, ``damping`` N m s) starred."""
        frame = stability_map_frame(result, omega, damping)
        if result is self.result:  # only the star moves: the image is not sent again
            kept = {"Growth_map": self.frame.layers["Growth_map"]}
            frame = dataclasses.replace(frame, layers={**frame.layers, **kept})
        self.result, self.omega, self.damping = result, omega, damping
        super().show(frame)


class LiveResponse(LivePlot):
    """A time-response figure (:func:`~autobalancer.views.figures.shaft_whirl_figure` or
    :func:`~autobalancer.views.figures.ball_angle_figure`) that grows while its run is
    computed: :meth:`start` empties it, :meth:`append` adds a block of rows (only the new
    rows reach the browser, so a streamed run costs the server's event loop about the same
    however long it already is), :meth:`finish` shows the whole table unless every row of
    it was appended. The vertical axis follows the data until the user zooms. A pinned run
    (:meth:`pin`) is drawn faint with every later one.

    Parameters
    ----------
    frame : callable
        The figure's frame of a table up to a time (s): ``frame(table, t_end)``.
    overlay : callable
        The figure's ``*_overlay(frame, width=, height=)``.
    pinned : callable, optional
        The frame of a pinned run (by default ``frame``: all its curves).
    width, height : int
        The figure's size (pixels).

    Attributes
    ----------
    rows : int
        The number of table rows shown.
    t_end : float
        The end of the time axis, s.
    pinned : tuple[Frame, str] or None
        The pinned run's frame and its label (:meth:`pin`).
    """

    def __init__(
        self,
        frame: Callable[[dict, float], Frame],
        overlay: Callable[..., hv.Overlay],
        *,
        pinned: Callable[[dict, float], Frame] | None = None,
        width: int,
        height: int,
    ) -> None:
        super().__init__(overlay, width=width, height=height, y_follows=True)
        self._frame_of = frame
        self._pinned_of = pinned or frame
        self.pinned: tuple[Frame, str] | None = None
        self.rows = 0
        self.t_end = 1.0
        self._names: list[str] = []  # the columns of the run shown
        self._blocks: list[Table] = []  # the rows shown (to draw them again when pinning)

    def start(self, columns: Iterable[str], t_end: float) -> None:
        """Show no rows of a table with ``columns`` on the time axis [0, ``t_end``] s."""
        self.rows, self.t_end = 0, t_end
        self._names, self._blocks = list(columns), []
        self.show(self._frame(self._table()))

    def append(self, block: dict) -> None:
        """Add the rows of ``block`` (the table's next rows) to the figure."""
        self.rows += len(block["t"])
        self._blocks.append(block)
        self.show(self._frame(block, append=True), append=True)

    def finish(self, table: dict) -> None:
        """Show the whole ``table`` (sent only if some of its rows were not appended)."""
        self._blocks = [table]
        if self.rows != len(table["t"]):
            self.rows = len(table["t"])
            self.show(self._frame(table))

    def pin(self, table: Table | None, t_end: float = 1.0, label: str = "") -> None:
        """Draw the run ``table`` (another case's, up to ``t_end`` s; None: none) faint with
        this and every later run, named ``pinned: <label>`` in the legend (the rows shown
        drawn again, in a new figure: the layers change)."""
        self.pinned = None if table is None else (self._pinned_of(table, t_end), label)
        if self._names:
            self.show(self._frame(self._table()))

    def _table(self) -> Table:
        """The rows shown, as one table."""
        if not self._blocks:
            return {name: np.zeros(0) for name in self._names}
        if len(self._blocks) == 1:
            return self._blocks[0]
        return {k: np.concatenate([b[k] for b in self._blocks]) for k in self._blocks[0]}

    def _frame(self, table: Table, append: bool = False) -> Frame:
        """The frame of ``table`` with the pinned run (no rows of it when ``append``: they
        are drawn already)."""
        frame = self._frame_of(table, self.t_end)
        if self.pinned is None:
            return frame
        case, label = self.pinned
        if append:
            empty = {n: {k: v[:0] for k, v in layer.items()} for n, layer in case.layers.items()}
            case = dataclasses.replace(case, layers=empty)
        return pinned_frame(frame, case, label)
