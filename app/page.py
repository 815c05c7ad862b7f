"""The dashboard page: the dry-friction balancer (paper 001) and the flexible shaft (paper
000), live.

:func:`create_app` builds one page (a Panel template) per call; the server calls it once
per browser session. The page has one tab per paper: the dry-friction section
(:class:`~autobalancer.app.friction_section.FrictionSection`: presets, sliders for the
drive speed Ω, the Coulomb coefficient μ and the ball damping c, the other model
parameters in a collapsed card, the (β1, β2) map of the equilibrium set, a stick-slip run
and the start-up strategies) and the shaft's
(:class:`~autobalancer.app.shaft_section.ShaftSection`: sliders for ω, D and the balancer
positions, the stability diagram and (ω, D) map, the time responses with and without
balls), built on the tab's first opening behind a loading message
(:class:`~autobalancer.app.widgets.LoadingMessage`); both extend
:class:`~autobalancer.app.section.Section`. Above the tabs, the guided start
(:class:`~autobalancer.app.lessons.LessonGuide`): five lessons, each opening its tab
with a preset that shows one effect and a paragraph for students; in the header,
the switch to the dark or the light theme (:func:`theme_switch`). Results follow a released
slider or a typed value (``value_throttled``). The quick results are computed in the
input's callback and drawn in the views' figures rendered once and patched in place
(:mod:`autobalancer.app.live_plot`); the longer
computations run on worker threads (:mod:`autobalancer.app.background`: a bar and a line
with the percentage done and the time left show while they run, a newer input supersedes
them). Results are cached on the
(hashable) parameter sets (:mod:`autobalancer.app.cache`). An invalid value shows an alert
and keeps the last valid results. docs/dashboard.md describes the page and its
performance.
"""

from __future__ import annotations

import functools
import gc
import threading
import weakref
from collections import Counter
from typing import ClassVar

import panel as pn
import param
from bokeh.themes import Theme as BokehTheme
from panel.template.base import BaseTemplate
from panel.theme.base import Theme
from panel.theme.bootstrap import Bootstrap, BootstrapDarkTheme

from .friction_section import DEFAULT_GRID, DEFAULT_PRESET, FrictionSection
from .lessons import LessonGuide
from .section import Section, help_text
from .shaft_section import ShaftSection
from .widgets import LoadingMessage

__all__ = [
    "FRICTION_TAB",
    "LOADING_TEXT",
    "LOADING_WAIT_MS",
    "SHAFT_TAB",
    "PageDesign",
    "create_app",
    "live_objects",
    "theme_switch",
]

#: The numbers of the page's tabs.
FRICTION_TAB, SHAFT_TAB = 0, 1

#: The per-session objects of every page built (the template, its sections and their jobs),
#: held weakly: what :func:`live_objects` counts. A closed session's must all be collected.
_SESSION_OBJECTS: weakref.WeakSet = weakref.WeakSet()


#: The theme each theme's switch goes to, and its caption.
_OTHER_THEME = {"default": ("dark", "Dark theme"), "dark": ("default", "Light theme")}


#: The switch as a small outlined button in the header's colours.
_SWITCH_STYLE = """
.theme-switch {
  color: inherit; text-decoration: none; white-space: nowrap;
  border: 1px solid currentColor; border-radius: 4px; padding: 4px 10px;
}
.theme-switch:hover { opacity: 0.8; }
"""


class _DarkPage(BootstrapDarkTheme):
    """Bootstrap's dark theme for the page, without its Bokeh theme: the plots keep the
    white ground their colours are chosen for (black dots of resting balls, dark lines on
    maps mostly blank, white contours on colour maps), readable as light cards on the dark
    page. With Panel's dark Bokeh theme the friction map's ground turned dark and its
    black title and axis labels all but vanished."""

    bokeh_theme = param.ClassSelector(class_=(BokehTheme, str), default=None)


class PageDesign(Bootstrap):
    """The page's design: Bootstrap, with :class:`_DarkPage` as its dark theme."""

    _themes: ClassVar[dict[str, type[Theme]]] = {**Bootstrap._themes, "dark": _DarkPage}


def live_objects() -> dict[str, int]:
    """How many per-session objects of the pages are alive, by class name
    (``BootstrapTemplate``, ``FrictionSection``, ``ShaftSection``, ``Job``), after a full
    garbage collection; the debug endpoint of :mod:`autobalancer.app.server` reports it."""
    from .background import live_jobs

    gc.collect()
    counts = Counter(type(obj).__name__ for obj in list(_SESSION_OBJECTS))
    counts["Job"] = live_jobs()
    return dict(sorted(counts.items()))


def create_app(preset: str = DEFAULT_PRESET, grid: int = DEFAULT_GRID) -> BaseTemplate:
    """Build the dashboard page for one session (a :class:`pn.template.BootstrapTemplate`
    with a tab per paper; ``preset`` and ``grid`` are the dry-friction section's).

    A Panel template is servable but not a :class:`pn.viewable.Viewable`; hence the
    return type :class:`panel.template.base.BaseTemplate`.
    """
    friction = FrictionSection(preset, grid)
    _SESSION_OBJECTS.add(friction)
    # One tab per paper. Only the open tab is in the browser's document (dynamic): every
    # update of a plot makes Bokeh re-index the whole document, so a smaller one is faster.
    # The shaft's section is built when its tab is first opened (a lighter first page).
    shaft = pn.Column(sizing_mode="stretch_width")
    tabs = pn.Tabs(
        ("Dry friction (paper 001)", friction.panel()),
        ("Flexible shaft (paper 000)", shaft),
        dynamic=True,
        sizing_mode="stretch_width",
    )
    built: list[ShaftSection] = []  # the shaft's section, once built
    # Callbacks may run on Panel's threads: one builds the section, the others wait for it
    # (or, for the loading message's, skip it).
    building = threading.Lock()

    def build_shaft(wait: bool = True) -> ShaftSection | None:
        """The shaft's section, built into its tab if not yet (about 3 s); None without
        ``wait`` if another callback is building it."""
        if not building.acquire(blocking=wait):
            return None
        try:
            if not built:
                with pn.config.set(design=None):  # the page's design, not one of its own
                    section = ShaftSection()
                    shaft.objects = [section.panel()]
                built.append(section)
                _SESSION_OBJECTS.add(section)
                guide.follow(section, SHAFT_TAB)
        finally:
            building.release()
        return built[0]

    def build_later() -> None:
        pn.state.execute(functools.partial(build_shaft, wait=False), schedule=True)

    def open_shaft(event: param.parameterized.Event) -> None:
        if event.new != SHAFT_TAB or built or shaft.objects:
            return
        doc = pn.state.curdoc
        if doc is None or not doc.session_context:  # no browser to show a message to
            build_shaft()
            return
        # The build holds the event loop for seconds: the loading message first, the build
        # once the browser shows it (or after LOADING_WAIT_MS, whatever the browser does).
        message = LoadingMessage(build_later, text=LOADING_TEXT, sizing_mode="stretch_width")
        shaft.objects = [message]
        pn.state.add_periodic_callback(build_later, period=LOADING_WAIT_MS, count=1)

    def open_section(model: str) -> Section:
        """Open the tab of ``model``'s section and return the section (the shaft's built
        by opening its tab)."""
        if model != ShaftSection.model.model:
            tabs.active = FRICTION_TAB
            return friction
        section = build_shaft()  # before the tab opens: no loading message to race with
        tabs.active = SHAFT_TAB
        return section

    guide = LessonGuide(tabs, open_section)
    guide.follow(friction, FRICTION_TAB)
    tabs.param.watch(open_shaft, "active")
    # The sidebar holds the open tab's inputs: the friction section's, or a note on the
    # shaft tab (whose inputs stand beside its plots; two presets, cards and resets at once
    # confused, issue 14).
    friction_inputs = pn.Column(*friction.sidebar(), sizing_mode="stretch_width")
    shaft_note = pn.pane.Markdown(
        help_text("shaft-intro"), visible=False, sizing_mode="stretch_width"
    )

    def show_inputs(event: param.parameterized.Event) -> None:
        friction_inputs.visible = event.new == FRICTION_TAB
        shaft_note.visible = event.new == SHAFT_TAB

    tabs.param.watch(show_inputs, "active")
    # Inputs in the sidebar; the lessons and the tabs in the main area; the theme's switch
    # in the header.
    template = pn.template.BootstrapTemplate(
        title="autobalancer",
        design=PageDesign,
        header=[theme_switch(pn.config.theme)],
        sidebar=[friction_inputs, shaft_note],
        main=[guide.card, tabs],
        sidebar_width=340,
        busy_indicator=None,
    )
    _SESSION_OBJECTS.add(template)
    return template


#: What the shaft's tab shows while its section is built on first opening, and the most
#: milliseconds the build waits for the browser to show it.
LOADING_TEXT, LOADING_WAIT_MS = "Loading the flexible-shaft section…", 3000


def theme_switch(theme: str) -> pn.pane.HTML:
    """The header's switch from ``theme`` (Panel's ``"default"``, light, or ``"dark"``) to
    the other one: a link to the page with the query ``?theme=...``, which Panel's templates
    (and the Bokeh plots in them) take their theme from. The page loads again, its inputs
    from their presets."""
    other, caption = _OTHER_THEME[theme]
    return pn.pane.HTML(
        f'<a class="theme-switch" href="?theme={other}" title="Show the page in the '
        f'{"light" if other == "default" else "dark"} theme (the page loads again)">'
        f"{caption}</a>",
        stylesheets=[_SWITCH_STYLE],
        margin=(0, 10),
        align="center",
    )
