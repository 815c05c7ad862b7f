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
balls); both extend :class:`~autobalancer.app.section.Section`. Results follow a released
slider or a typed value (``value_throttled``). The quick results are computed in the
input's callback and drawn in the views' figures rendered once and patched in place
(:mod:`autobalancer.app.live_plot`); the longer
computations run on worker threads (:mod:`autobalancer.app.background`: a progress bar
shows while they run, a newer input supersedes them). Results are cached on the
(hashable) parameter sets (:mod:`autobalancer.app.cache`). An invalid value shows an alert
and keeps the last valid results. docs/dashboard.md describes the page and its
performance.
"""

from __future__ import annotations

import gc
import weakref
from collections import Counter

import panel as pn
import param
from panel.template.base import BaseTemplate

from .friction_section import DEFAULT_GRID, DEFAULT_PRESET, FrictionSection
from .section import help_text
from .shaft_section import ShaftSection

__all__ = ["create_app", "live_objects"]

#: The per-session objects of every page built (the template, its sections and their jobs),
#: held weakly: what :func:`live_objects` counts. A closed session's must all be collected.
_SESSION_OBJECTS: weakref.WeakSet = weakref.WeakSet()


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

    def open_shaft(event: param.parameterized.Event) -> None:
        if event.new == 1 and not shaft.objects:
            with pn.config.set(design=None):  # the page's design, not one of its own
                section = ShaftSection()
                shaft.objects = [section.panel()]
            _SESSION_OBJECTS.add(section)

    tabs.param.watch(open_shaft, "active")
    # The sidebar holds the open tab's inputs: the friction section's, or a note on the
    # shaft tab (whose inputs stand beside its plots; two presets, cards and resets at once
    # confused, issue 14).
    friction_inputs = pn.Column(*friction.sidebar(), sizing_mode="stretch_width")
    shaft_note = pn.pane.Markdown(
        help_text("shaft-intro"), visible=False, sizing_mode="stretch_width"
    )

    def show_inputs(event: param.parameterized.Event) -> None:
        friction_inputs.visible = event.new == 0
        shaft_note.visible = event.new == 1

    tabs.param.watch(show_inputs, "active")
    # Inputs in the sidebar; the tabs in the main area.
    template = pn.template.BootstrapTemplate(
        title="autobalancer",
        sidebar=[friction_inputs, shaft_note],
        main=[tabs],
        sidebar_width=340,
        busy_indicator=None,
    )
    _SESSION_OBJECTS.add(template)
    return template
