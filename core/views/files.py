"""Figures written to files: PNG and SVG by matplotlib (no browser), HTML by Bokeh (inline,
offline), each at the size asked for.

A figure's size is given in pixels at 100 dpi (its size in 1/100 inch, :data:`SIZE_LIMITS`);
a PNG has size × dpi / 100 pixels (:data:`DPI_LIMITS`), an SVG is that size in inches
whatever the dpi, an HTML figure that size in CSS pixels. PNG and SVG are not cropped
("tight"): the axes are moved so that everything drawn fits the figure
(:func:`_fit_to_figure`). :func:`render` is the one way a figure reaches a file, for
``autobalancer export``, ``autobalancer figures`` and :meth:`Result.save`.
"""

from __future__ import annotations

import math
import os
import textwrap
from pathlib import Path
from typing import Any

import holoviews as hv
from bokeh.resources import Resources

from autobalancer.errors import AutobalancerError, ParameterError

__all__ = [
    "DPI",
    "DPI_LIMITS",
    "FORMATS",
    "SIZE_LIMITS",
    "check_output",
    "check_size",
    "render",
]

#: Output formats and the HoloViews backend that renders each.
FORMATS = {"png": "matplotlib", "svg": "matplotlib", "html": "bokeh"}

#: Resolution of PNG files by default, dots per inch (figure sizes are in inches = px / 100).
DPI = 100

#: Resolutions a PNG may have, dots per inch (default :data:`autobalancer.views.DPI`, 100).
DPI_LIMITS = (50, 1200)
#: Widths and heights a figure may have, pixels at 100 dpi (1/100 inch).
SIZE_LIMITS = (200, 4000)
#: Passes that fit the axes to the figure (:func:`_fit_to_figure`); each brings the drawing's
#: edges within a pixel of the figure's or, for axes of a fixed aspect, centres it.
FIT_PASSES = 5
#: Most lines a title is broken into to fit beside its axes (:func:`_fit_to_figure`).
TITLE_LINES = 4


def check_size(width: int | None, height: int | None, dpi: int | None) -> None:
    """Raise :class:`~autobalancer.errors.ParameterError` unless ``width`` and ``height``
    (pixels at 100 dpi) are None or integers within :data:`SIZE_LIMITS` and ``dpi`` (dots
    per inch) is None or an integer within :data:`DPI_LIMITS`."""
    for label, value, (low, high), unit in (
        ("dpi", dpi, DPI_LIMITS, "dots per inch"),
        ("width", width, SIZE_LIMITS, "px"),
        ("height", height, SIZE_LIMITS, "px"),
    ):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high
        ):
            raise ParameterError(
                f"{label} must be an integer from {low} to {high} {unit} (got {value!r})"
            )


def check_output(fmt: str, width: int | None, height: int | None, dpi: int | None) -> None:
    """Raise :class:`~autobalancer.errors.ParameterError` unless ``fmt`` is one of
    :data:`FORMATS` and the size and resolution are valid for it (:func:`check_size`;
    ``dpi`` only for PNG): what :func:`render` checks, for callers to check before the
    work of a figure."""
    if fmt not in FORMATS:
        raise ParameterError(f"unknown format '{fmt}'; known: {', '.join(FORMATS)}")
    check_size(width, height, dpi)
    if dpi is not None and fmt != "png":
        raise ParameterError(
            f"dpi applies to PNG only; {fmt.upper()} scales to any resolution (got --dpi {dpi})"
        )


def _size(
    default: tuple[float, float], width: int | None, height: int | None
) -> tuple[float, float]:
    """The figure's size, px at 100 dpi: ``width`` and ``height`` where given, the other in
    proportion to ``default`` (the figure's own size) where one is None, ``default`` where
    both are."""
    if width is None and height is None:
        return default
    if height is None:
        return float(width), default[1] * width / default[0]
    if width is None:
        return default[0] * height / default[1], float(height)
    return float(width), float(height)


def _balanced_lines(text: str, count: int) -> str:
    """``text`` broken at spaces into ``count`` lines of about equal length (fewer for
    few words)."""
    width = math.ceil(len(text) / count)
    while len(lines := textwrap.wrap(text, width, break_long_words=False)) > count:
        width += 1
    return "\n".join(lines)


def _colour_bars(fig: Any) -> list[tuple[Any, Any, tuple[float, float, float, float]]]:
    """The colour bars of ``fig`` as placed by HoloViews: (the bar's axes, the axes of its
    image, the bar's box from that axes' right edge and bottom, in units of its width and
    height)."""
    bars = []
    for cax in fig.axes:
        parent = getattr(getattr(getattr(cax, "_colorbar", None), "mappable", None), "axes", None)
        if parent is not None:
            p, c = parent.get_position(), cax.get_position(original=True)
            place = ((c.x0 - p.x1) / p.width, (c.y0 - p.y0) / p.height)
            bars.append((cax, parent, (*place, c.width / p.width, c.height / p.height)))
    return bars


def _place_axes(fig: Any, renderer: Any, extra_artists: list, bars: list) -> None:
    """Move the axes (and figure texts) of ``fig`` so that everything drawn fills the figure
    with the savefig padding, in up to :data:`FIT_PASSES` passes; see :func:`_fit_to_figure`."""
    import matplotlib as mpl
    from matplotlib.transforms import Bbox, BboxTransform

    pad = mpl.rcParams["savefig.pad_inches"]
    width, height = fig.get_size_inches()
    for _ in range(FIT_PASSES):
        box = fig.get_tightbbox(renderer, bbox_extra_artists=extra_artists).padded(pad)
        edges = (box.x0, box.y0, box.x1 - width, box.y1 - height)
        if max(abs(e) for e in edges) * 100 < 0.5:  # within half a pixel at 100 dpi
            return
        # figure fractions of the drawing's box (inches) to those of the whole figure
        move = BboxTransform(
            Bbox.from_bounds(
                box.x0 / width, box.y0 / height, box.width / width, box.height / height
            ),
            Bbox.unit(),
        )
        for ax in fig.axes:
            ax.set_position(ax.get_position(original=True).transformed(move), which="original")
        for text in fig.texts:
            text.set_position(move.transform(text.get_position()))
        for cax, parent, (dx, dy, w, h) in bars:
            parent.apply_aspect()
            p = parent.get_position()
            cax.set_position(
                (p.x1 + dx * p.width, p.y0 + dy * p.height, w * p.width, h * p.height),
                which="original",
            )


def _fit_to_figure(fig: Any, extra_artists: list, bars: list) -> None:
    """Move the axes (and figure texts) of ``fig`` so that everything drawn, ticks, labels,
    legends outside the axes and colour bars, fills the figure with the savefig padding:
    what ``bbox_inches="tight"`` achieves by cropping, keeping the figure's size. The colour
    ``bars`` (:func:`_colour_bars`) keep their place beside their axes (an axes of a fixed
    aspect may draw narrower than its box). A title wider than what its axes draw besides
    (:func:`_title_room`) is broken into balanced lines, up to :data:`TITLE_LINES`, rather
    than the axes shrunk to make room for it; and the axes placed anew."""
    renderer = fig.canvas.get_renderer()
    titles = [(ax.title, ax) for ax in fig.axes] + [(text, None) for text in fig.texts]
    words = {text: text.get_text() for text, _ in titles if " " in text.get_text().strip()}
    lines = dict.fromkeys(words, 1)

    def wrap() -> bool:
        """Break the titles too wide by one more line; whether there were any."""
        wide = [
            text
            for text, ax in titles
            if text in words
            and lines[text] < TITLE_LINES
            and text.get_window_extent(renderer).width
            > (fig.bbox.width if ax is None else _title_room(ax, bars, renderer))
        ]
        for text in wide:
            lines[text] += 1
            text.set_text(_balanced_lines(words[text], lines[text]))
        return bool(wide)

    wrap()
    for _ in range(TITLE_LINES):  # each round breaks a title at most once more
        _place_axes(fig, renderer, extra_artists, bars)
        if not wrap():
            return


def _title_room(ax: Any, bars: list, renderer: Any) -> float:
    """The width (display pixels) of what ``ax`` draws besides its title: its ticks, labels
    and legend, and its colour bars (``bars``, :func:`_colour_bars`)."""
    from matplotlib.transforms import Bbox

    ax.title.set_visible(False)
    try:
        boxes = [ax.get_tightbbox(renderer)]
    finally:
        ax.title.set_visible(True)
    boxes += [cax.get_tightbbox(renderer) for cax, parent, _ in bars if parent is ax]
    boxes = [box for box in boxes if box is not None]  # None: nothing drawn
    return Bbox.union(boxes).width if boxes else ax.figure.bbox.width


def _free_aspects(plot: Any) -> None:
    """Let the axes of ``plot`` (a HoloViews matplotlib plot) whose ``aspect`` option is a
    number take any shape: that number only makes the axes as wide and high as the figure
    (``figures._overlay``), which a legend beside them or a size of one's own belies; axes
    of a shape that matters (``aspect="square"``: the maps over two angles) keep it."""
    for axis, aspect in plot.traverse(
        lambda p: (p.handles.get("axis"), getattr(p, "aspect", None))
    ):
        if axis is not None and isinstance(aspect, int | float) and not isinstance(aspect, bool):
            axis.set_aspect("auto")


def _save_matplotlib(
    obj: Any, fmt: str, path: Path, width: int | None, height: int | None, dpi: int
) -> None:
    """Write ``obj`` as PNG or SVG at ``path``: ``width`` x ``height`` px at 100 dpi
    (:func:`_size`), a PNG at ``dpi`` dots per inch, everything drawn inside the figure
    (:func:`_fit_to_figure`)."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    plot = hv.renderer("matplotlib").get_plot(obj)
    fig = plot.state
    try:
        _free_aspects(plot)
        bars = _colour_bars(fig)  # before resizing: where HoloViews put them
        inches = fig.get_size_inches()
        size = _size((inches[0] * 100, inches[1] * 100), width, height)
        fig.set_size_inches(size[0] / 100, size[1] / 100)
        fig.set_dpi(dpi)
        FigureCanvasAgg(fig)  # HoloViews leaves the figure without a canvas to draw on
        extra = plot.traverse(lambda p: p.handles.get("bbox_extra_artists"))
        _fit_to_figure(fig, [artist for artists in extra if artists for artist in artists], bars)
        fig.savefig(path, format=fmt, dpi=dpi, facecolor=fig.get_facecolor())
    except OSError as exc:
        raise AutobalancerError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def _bokeh_size(obj: Any) -> tuple[float, float]:
    """The Bokeh size of ``obj``, px: of a plot, or of a layout's grid of plots."""
    if not isinstance(obj, hv.Layout):
        options = hv.Store.lookup_options("bokeh", obj, "plot").kwargs
        # 300 px: HoloViews' default width and height
        return float(options.get("width", 300)), float(options.get("height", 300))
    sizes = [_bokeh_size(panel) for panel in obj.values()]
    cols = obj._max_cols
    rows = [sizes[i : i + cols] for i in range(0, len(sizes), cols)]
    return (
        max(sum(w for w, _ in row) for row in rows),
        sum(max(h for _, h in row) for row in rows),
    )


def _bokeh_sized(obj: Any, width: int | None, height: int | None) -> Any:
    """``obj`` (a copy) sized ``width`` x ``height`` px in Bokeh (:func:`_size`); each plot
    of a layout scaled alike."""
    if width is None and height is None:
        return obj
    default = _bokeh_size(obj)
    size = _size(default, width, height)
    scale = (size[0] / default[0], size[1] / default[1])

    def scaled(panel: Any) -> Any:
        w, h = _bokeh_size(panel)
        return panel.opts(
            width=round(w * scale[0]), height=round(h * scale[1]), backend="bokeh", clone=True
        )

    if isinstance(obj, hv.Layout):
        return obj.clone([(key, scaled(panel)) for key, panel in obj.items()])
    return scaled(obj)


class _InlineResources(Resources):
    """BokehJS inline, without the scripts and style sheets that the models of other
    packages declare for every page (Panel's, as URLs of its server or CDN): an exported
    figure draws only Bokeh's models, and a page opened from file:// could load none of
    them (issue 14)."""

    def _collect_external_resources(self, resource_attr: str) -> list[str]:
        return []

    def clone(self, *, components: list[str] | None = None) -> Resources:
        """A copy, of this class (Bokeh clones to pick the components a page needs)."""
        return _InlineResources(
            mode=self.mode, components=list(self.components) if components is None else components
        )


def _save_html(
    obj: Any, path: Path, title: str | None, width: int | None, height: int | None
) -> None:
    """Write ``obj`` as a standalone HTML page at ``path`` that needs no network: Bokeh
    alone (not through Panel, whose pages link its style sheets on a CDN), ``width`` x
    ``height`` px (:func:`_bokeh_sized`)."""
    from bokeh.embed import file_html

    plot = hv.renderer("bokeh").get_plot(_bokeh_sized(obj, width, height))
    page = file_html(plot.state, _InlineResources(mode="inline"), title=title or path.stem)
    try:
        path.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise AutobalancerError(f"cannot write {path}: {exc.strerror or exc}") from None


def render(
    obj: Any,
    fmt: str,
    path: str | os.PathLike,
    title: str | None = None,
    *,
    width: int | None = None,
    height: int | None = None,
    dpi: int | None = None,
) -> None:
    """Write the HoloViews object ``obj`` as ``fmt`` (png, svg, html) at ``path``.

    ``width`` and ``height`` are the figure's size in pixels at 100 dpi (None: the figure's
    own; one alone keeps its proportions, :func:`_size`); ``dpi`` is a PNG's resolution,
    dots per inch (None: :data:`DPI`), refused for SVG and HTML, which have none; ``title``
    is an HTML page's. Raises :class:`~autobalancer.errors.ParameterError` for a bad format
    or size and :class:`~autobalancer.errors.AutobalancerError` for a path that cannot be
    written.
    """
    check_output(fmt, width, height, dpi)
    path = Path(path)
    if fmt == "html":
        _save_html(obj, path, title, width, height)
    else:
        _save_matplotlib(obj, fmt, path, width, height, DPI if dpi is None else dpi)
