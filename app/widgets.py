"""Widgets shared by the dashboard's sections: captions, prompt sliders, downloads named
after the case they hold, the colour-range switch of the maps, the model-parameter panel
and Markdown that is cheap to change."""

from __future__ import annotations

import io
import re
from collections.abc import Callable, Collection, Sequence
from html import escape
from typing import ClassVar

import holoviews as hv
import panel as pn
import param
from bokeh.models import CustomJS
from markdown_it import MarkdownIt
from panel.custom import JSComponent
from panel.links import Callback

from autobalancer.parameters import ParameterSet
from autobalancer.presets import available, load
from autobalancer.results import Table, write_csv

__all__ = [
    "PLOT_WIDTH",
    "TEXT_BESIDE",
    "WRAPPED_LABEL",
    "HTMLText",
    "LiveMarkdown",
    "LoadingMessage",
    "ParameterPanel",
    "PromptFloatSlider",
    "case_download",
    "case_filename",
    "csv_download",
    "flex_item",
    "keep_range_switch",
    "label",
    "on_the_loop",
    "page_title",
    "pin_buttons",
    "preset_names",
    "stretched_figure",
]


def label(text: str) -> dict[str, str]:
    """Widget caption keyword: ``label`` (Panel >= 1.9 deprecates ``name``), else ``name``."""
    return {"label": text} if "label" in pn.widgets.FloatSlider.param else {"name": text}


class _PromptSlider(pn.widgets.FloatSlider):
    """A FloatSlider whose release reaches the Python side at once (Panel waits 50 ms for
    further changes of a property before processing it; dragging still waits)."""

    _priority_changes: ClassVar[list[str]] = ["value_throttled"]


class _PromptInput(pn.widgets.FloatInput):
    """A FloatInput whose entered value reaches the Python side at once (it changes only on
    Enter, leaving the box or the arrows, so there is nothing to wait for)."""

    _priority_changes: ClassVar[list[str]] = ["value", "value_throttled"]


#: The browser side of an entered value outside the slider's range: the slider's range
#: widens to it (what Panel's editable slider does, see :class:`PromptFloatSlider`).
_WIDEN_SLIDER = """
if (cb_obj.value == null) { return; }
if (cb_obj.value < slider.start) { slider.start = cb_obj.value; }
else if (cb_obj.value > slider.end) { slider.end = cb_obj.value; }
"""


class PromptFloatSlider(pn.widgets.EditableFloatSlider):
    """``pn.widgets.EditableFloatSlider`` whose released or entered value is processed
    without Panel's 50 ms wait for more changes (the equilibrium-set map follows it), with
    a ``description`` that the browser shows when the pointer rests on the caption (Panel's
    editable slider has none; ``from_param`` fills it from the parameter's ``doc``).

    Panel's editable slider widens its slider's range to a value entered beyond it with a
    ``jscallback`` on its input box, which Panel keeps in its process-wide
    ``Callback.registry``: weakly keyed by the input box, but the callback holds the slider,
    whose watchers hold this widget, and so the box; nothing of a session whose page had
    one was ever collected (2-3 MB per closed session, issue 17). This widget drops that
    registry entry and adds the same JavaScript to its own Bokeh models when it renders
    them (they go with the session's document).
    """

    description = param.String(default=None, allow_None=True, doc="What the input sets.")

    _slider_widget: ClassVar[type] = _PromptSlider
    _input_widget: ClassVar[type] = _PromptInput

    def __init__(self, **params) -> None:
        super().__init__(**params)
        Callback.registry.pop(self._value_edit, None)

    def _get_model(self, doc, root=None, parent=None, comm=None):
        model = super()._get_model(doc, root, parent, comm)
        ref = (model if root is None else root).ref["id"]
        edit = self._value_edit._models[ref][0]
        slider = self._slider._models[ref][0]
        edit.js_on_change("value", CustomJS(args={"slider": slider}, code=_WIDEN_SLIDER))
        return model

    @param.depends("label", "description", watch=True)
    def _update_name(self) -> None:
        super()._update_name()  # the caption "label:"
        if self.description and self._label.value:
            caption = escape(self._label.value)
            tooltip = escape(self.description)
            self._label.value = f'<span title="{tooltip}">{caption}</span>'


#: Widths of a plot that stretches over the room it has, pixels: from the smallest (a window
#: 800 px wide, beside the sidebar) to the largest (beyond, its explanation stands beside).
PLOT_WIDTH = {"min_width": 300, "max_width": 720}


def flex_item(basis: int) -> dict[str, str]:
    """CSS (``styles``) of an item of a ``pn.FlexBox`` that grows from ``basis`` pixels and
    may shrink: items stand side by side where the row has room for their bases, else each
    on its own line."""
    return {"flex": f"1 1 {basis}px", "min-width": "0"}


#: Keywords of a plot's explanation in a ``pn.FlexBox``: beside the plot where the row has
#: room, else below it.
TEXT_BESIDE = {
    "min_width": 280,
    "max_width": 560,
    "sizing_mode": "stretch_width",
    "styles": flex_item(300),
}


#: Where the page breaks the long titles of the views' figures into two lines (a plot may
#: be 400 px wide and Bokeh does not wrap a title): the plot's name, then the marked values.
TITLE_BREAKS = (
    ("balanced state: ", "balanced state:\n"),
    (" (star: ", "\n(star: "),
    ("the shaft at ω", "the shaft\nat ω"),
    (" s, rs1² + rb1² + rim1² = ", " s,\nrs1² + rb1² + rim1² = "),
    (" mm² with balls, ", " mm² with balls,\n"),
    ("(balancer, ball): ", "(balancer, ball):\n"),
)


def page_title(title: str) -> str:
    """``title`` (of a figure of :mod:`autobalancer.views.figures`) as the page shows it:
    broken into lines at :data:`TITLE_BREAKS` (the export keeps one line)."""
    for one, two in TITLE_BREAKS:
        title = title.replace(one, two, 1)
    return title


def stretched_figure(figure, **sizes: int):
    """A HoloViews figure drawn at a fixed width, made to stretch (its Bokeh figure) over
    the room it has, between the widths of :data:`PLOT_WIDTH` (or ``sizes``), at its
    height. (HoloViews' own ``responsive`` refuses a figure whose layers have widths.)"""
    widths = {**PLOT_WIDTH, **sizes}

    def stretch(plot, _element) -> None:
        plot.state.update(sizing_mode="stretch_width", **widths)

    if isinstance(figure, hv.Layout):  # every panel stretches (``sizes``: each panel's)
        return figure.map(lambda e: e.opts(hooks=[stretch], backend="bokeh"), [hv.Overlay])
    return figure.opts(hooks=[stretch], backend="bokeh")


#: What a download's file name keeps of a value's text: letters, digits, "-", "_", ".".
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]")


def _name_part(value: float | Sequence[float]) -> str:
    """A value in a file name: 4 significant digits; a list by "-" (one value when its
    items are equal); only the characters of :data:`_UNSAFE`'s complement."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        values = [float(v) for v in value]
        if values and all(v == values[0] for v in values):
            values = values[:1]
        return "-".join(_name_part(v) for v in values)
    return _UNSAFE.sub("", f"{float(value):.4g}")


def case_filename(stem: str, values: dict[str, float | Sequence[float]], suffix: str) -> str:
    """A download's file name that carries its case: ``stem``, then ``_name-value`` for each
    of ``values`` (the section's main inputs, by ASCII names), then ``.suffix``; e.g.
    ``shaft-responses_omega-300_D-3.6_z-0.5-1.5.csv``. Only letters, digits, "-", "_" and
    "." (what every file system and browser keeps)."""
    parts = [_UNSAFE.sub("", stem)]
    parts += [f"{_UNSAFE.sub('', name)}-{_name_part(v)}" for name, v in values.items()]
    return "_".join(parts) + "." + _UNSAFE.sub("", suffix)


def case_download(
    content: Callable[[], str], filename: Callable[[], str], text: str, **options
) -> pn.widgets.FileDownload:
    """A download button (caption ``text``) of the text ``content()``, saved as
    ``filename()``: both computed when it is clicked (Panel's FileDownload names the file
    it sends by its ``filename`` after running the callback), so the name carries the case
    the data are of. ``options``: further keywords of the FileDownload."""

    def fetch() -> io.StringIO:
        data = content()
        download.filename = filename()
        return io.StringIO(data)

    download = pn.widgets.FileDownload(
        callback=fetch,
        label=text,
        sizing_mode="stretch_width",
        **options,
    )
    return download


def csv_download(
    table: Callable[[], Table], filename: str | Callable[[], str], what: str
) -> pn.widgets.FileDownload:
    """A CSV download of ``table()``, disabled until the section enables it (its data exist);
    saved as ``filename`` (or ``filename()`` when clicked: see :func:`case_download`)."""
    name = filename if callable(filename) else lambda: filename
    return case_download(
        lambda: write_csv(table()), name, f"Download the {what} (CSV)", disabled=True
    )


def on_the_loop(action: Callable[[], None]) -> None:
    """``action()`` on the next tick of the session's event loop in a server session, else
    at once (for a button's callback: a button's event is handled without the document's
    lock, and new figures set there reached the browser only with the next change)."""
    doc = pn.state.curdoc
    if doc is not None and doc.session_context:
        pn.state.execute(action, schedule=True)
    else:
        action()


def pin_buttons(
    caption: str, what: str, pin: Callable[[], None], unpin: Callable[[], None], *, enabled: bool
) -> tuple[pn.widgets.Button, pn.widgets.Button]:
    """The buttons "``caption``" and "Unpin" of a pinned case: ``pin()`` and ``unpin()`` on
    the session's event loop (:func:`on_the_loop`); ``what`` says in the tooltip what is
    kept; the pin button ``enabled`` at first, unpin not (nothing pinned yet)."""
    keep = pn.widgets.Button(
        **label(caption),
        description=(
            f"Keep {what}: later inputs draw it faint beside their own, named by its values "
            "in the legend."
        ),
        disabled=not enabled,
        sizing_mode="stretch_width",
    )
    keep.on_click(lambda _event: on_the_loop(pin))
    drop = pn.widgets.Button(
        **label("Unpin"),
        description="Remove the pinned case from the plots.",
        disabled=True,
        sizing_mode="stretch_width",
    )
    drop.on_click(lambda _event: on_the_loop(unpin))
    return keep, drop


#: The tooltip of :func:`keep_range_switch`.
KEEP_RANGE_TIP = (
    "Keep the colours of the map as they are now: each colour stays the same value when "
    "the inputs change, so that maps of different settings can be compared (values beyond "
    "the range take the colour of its end). Off: the colours span each new map's values."
)


def keep_range_switch(keep: Callable[[bool], None]) -> pn.Row:
    """The checkbox "Keep the colour range" of a map (with a tooltip): ``keep(True)`` when
    it is ticked, ``keep(False)`` when cleared (see
    :meth:`~autobalancer.app.live_plot.LivePlot.keep_color_range`)."""
    box = pn.widgets.Checkbox(**label("Keep the colour range"), value=False, margin=(8, 5, 5, 10))
    box.param.watch(lambda event: keep(event.new), "value")
    tip = pn.widgets.TooltipIcon(value=KEEP_RANGE_TIP, margin=(5, 0))
    return pn.Row(box, tip, sizing_mode="stretch_width")


def preset_names(model: str, accept: Callable[[ParameterSet], bool] = lambda p: True) -> list[str]:
    """The shipped presets of ``model`` whose parameters ``accept`` admits."""
    names = []
    for name in available():
        preset = load(name)
        if preset.model == model and accept(preset.params):
            names.append(name)
    return names


def _text(value: object) -> str:
    """A parameter value as the text of its input: numbers with 10 digits, lists by commas."""
    if isinstance(value, tuple | list):
        return ", ".join(_text(v) for v in value)
    if isinstance(value, int):
        return str(value)
    return f"{float(value):.10g}"


#: A caption that wraps within its input's width (the card's descriptions are long).
WRAPPED_LABEL = ":host label { white-space: normal; overflow-wrap: anywhere; }"


class ParameterPanel:
    """A collapsed card listing a model's parameters (except ``exclude``, which the section's
    sliders set) with units and descriptions, one text input each.

    Per-item values are comma-separated (one value applies to every item). Parameters in
    ``fixed`` (counts the section's plots depend on) are shown but not editable.
    :meth:`apply` puts the typed values on a parameter set, validated by the model
    (:meth:`ParameterSet.with_assignments` raises a
    :class:`~autobalancer.errors.ParameterError` naming the parameter and its range).
    ``on_change`` is called with no arguments when a value is entered.
    """

    def __init__(
        self,
        params: ParameterSet,
        exclude: Collection[str],
        fixed: Collection[str],
        on_change: Callable[[], object],
    ) -> None:
        self.inputs: dict[str, pn.widgets.TextInput] = {}
        for name, spec in params.specs().items():
            if name in exclude:
                continue
            unit = f" ({spec.unit})" if spec.unit else ""
            self.inputs[name] = pn.widgets.TextInput(
                **label(f"{name}{unit}: {spec.description}"),
                value=_text(getattr(params, name)),
                disabled=name in fixed,
                sizing_mode="stretch_width",
                stylesheets=[WRAPPED_LABEL],
            )
        self._on_change = on_change
        self._quiet = False
        specs = params.specs()
        #: The inputs of the per-item parameters of each count, by the count's name.
        self._items: dict[str, list[str]] = {}
        for name in self.inputs:
            per = specs[name].per
            if isinstance(per, str) and per in self.inputs:
                self._items.setdefault(per, []).append(name)
        for name, widget in self.inputs.items():
            widget.param.watch(lambda event, name=name: self._changed(name, event), "value")
        self.card = pn.Card(
            *self.inputs.values(),
            title="Model parameters",
            collapsed=True,
            sizing_mode="stretch_width",
        )

    def _changed(self, name: str, event: param.parameterized.Event) -> None:
        if self._quiet:
            return
        if name in self._items:
            self._resize_items(name, event.new)
        self._on_change()

    def _resize_items(self, count: str, text: str) -> None:
        """A new number ``text`` of items of ``count``: the lists typed for its per-item
        parameters keep their first items and repeat their last for new ones (a single
        value applies to every item anyway)."""
        try:
            n = int(text)
        except ValueError:
            return  # the model reports the bad count
        self._quiet = True
        try:
            for name in self._items[count]:
                parts = [part.strip() for part in self.inputs[name].value.split(",")]
                if len(parts) > 1 and len(parts) != n and n >= 1:
                    parts = parts[:n] + [parts[-1]] * (n - len(parts))
                    self.inputs[name].value = ", ".join(parts)
        finally:
            self._quiet = False

    def apply(self, params: ParameterSet) -> ParameterSet:
        """``params`` with every editable input's value (raises ParameterError if invalid)."""
        assignments = [
            f"{name}={widget.value}"
            for name, widget in self.inputs.items()
            if not widget.disabled and widget.value.strip() != _text(getattr(params, name))
        ]
        return params.with_assignments(assignments) if assignments else params

    def show(self, params: ParameterSet) -> None:
        """Put the values of ``params`` in the inputs (e.g. a preset's; no ``on_change``)."""
        self._quiet = True
        try:
            for name, widget in self.inputs.items():
                widget.value = _text(getattr(params, name))
        finally:
            self._quiet = False


#: Table style of :class:`LiveMarkdown` (what Panel's Markdown pane gives its tables).
_TABLE_CSS = """
:host table { border-collapse: collapse; margin: 0.5em 0; }
:host th, :host td { padding: 0.2em 0.6em; border-bottom: 1px solid #ddd; }
"""


class HTMLText(JSComponent):
    """HTML whose change replaces the content of one element and nothing else.

    A Bokeh ``Div`` (``pn.widgets.StaticText``, ``pn.pane.HTML``) re-renders on any change
    and then lays out the whole page again from its root (20–25 ms on the dashboard's
    page); this component's browser side only sets ``innerHTML``. (Public name: Bokeh does
    not resolve data models whose names start with an underscore.)
    """

    html = param.String(default="", doc="The HTML shown.")

    _esm = """
    export function render({ model }) {
      const box = document.createElement("div");
      box.innerHTML = model.html;
      model.on("html", () => { box.innerHTML = model.html; });
      return box;
    }
    """


#: The spinner of :class:`LoadingMessage` (inline: no style sheet to fetch from a server
#: that is busy building what the message stands for).
_SPINNER_CSS = """
:host .loading { display: flex; align-items: center; gap: 12px; padding: 20px 10px; }
:host .spinner {
  width: 28px; height: 28px; flex: 0 0 auto; border-radius: 50%;
  border: 4px solid rgba(128, 128, 128, 0.3); border-top-color: #0072b5;
  animation: loading-spin 1s linear infinite;
}
@keyframes loading-spin { to { transform: rotate(360deg); } }
"""


class LoadingMessage(JSComponent):
    """A spinner and a bold ``text``, reporting when the browser shows them: then
    ``on_shown()`` runs (on the session's event loop), e.g. to build what the message stands
    for. A callback that builds for seconds holds the event loop, and the browser shows a
    new component only once it has fetched its style sheets from the server: building at
    once, or on the next tick, kept the message hidden until the build was done."""

    text = param.String(default="", doc="The message (plain text).")

    _esm = """
    export function render({ model }) {
      const box = document.createElement("div");
      box.className = "loading";
      const spinner = document.createElement("span");
      spinner.className = "spinner";
      const text = document.createElement("strong");
      text.textContent = model.text;
      box.append(spinner, text);
      const wait = () => {
        if (box.isConnected && box.offsetHeight > 0
            && box.checkVisibility({ visibilityProperty: true })) {
          requestAnimationFrame(() => model.send_msg("shown"));  // once painted
        } else {
          requestAnimationFrame(wait);
        }
      };
      requestAnimationFrame(wait);
      return box;
    }
    """

    def __init__(self, on_shown: Callable[[], None], **params) -> None:
        super().__init__(stylesheets=[_SPINNER_CSS], **params)
        self._on_shown = on_shown

    def _handle_msg(self, data: object) -> None:
        if data == "shown":
            self._on_shown()


class LiveMarkdown:
    """Markdown text that is cheap to change on a large page.

    A ``pn.pane.Markdown`` re-sends its stylesheets with every new text, and Bokeh then
    re-indexes every model of the document (about 0.1 s on the dashboard's page); this
    renders the Markdown (CommonMark with tables, markdown-it as Panel does) to HTML and
    changes only the content of an :class:`HTMLText` (which does not lay out the page).

    Attributes
    ----------
    view : HTMLText
        What the page shows.
    object : str
        The Markdown source; setting it updates the view.
    """

    _renderer = MarkdownIt("commonmark").enable("table")

    def __init__(self, text: str = "") -> None:
        self.view = HTMLText(sizing_mode="stretch_width", stylesheets=[_TABLE_CSS])
        self.object = text

    @property
    def object(self) -> str:
        return self._text

    @object.setter
    def object(self, text: str) -> None:
        self._text = text
        self.view.html = self._renderer.render(text)
