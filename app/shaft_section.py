"""The flexible-shaft section of the page (paper 000): the stability diagram and the (ω, D)
stability map, the balanced state, where dry friction holds the balls of balancer 1 (the
(β1, β2) map at the friction coefficient μ of a slider) and the time responses with and
without balls.

The tab fits windows from 800 px wide (issue 14): every row is a flex box whose plots
stretch over the room they have and whose explanations stand beside the plots where there
is room, else below (:meth:`ShaftSection.panel`).

An engineer compares cases (issue 14): *Pin this case* keeps the stability diagram's curve
and the time responses shown and draws them faint beside those of later inputs, named by
their values in the legend (:meth:`ShaftSection.pin_case`); the maps can keep their colour
range; every download's file name carries the inputs of its data.

The diagrams come from one *linearised balanced branch* per set of parameters other than ω
and D (:func:`~autobalancer.app.cache.cached_branch`): with the branch known, a new ω only
moves the marks and a new D costs one batch of eigenvalues, in the input's callback. A new
branch (a new balancer position or shaft parameter) is computed on a worker thread, first
as a quick diagram, then in full (:meth:`ShaftSection._compute`). docs/dashboard.md
describes the timings.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import panel as pn
import param
from panel.io import hold

from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.parameters import ParameterSet
from autobalancer.presets import DEFAULTS, views
from autobalancer.results import Table
from autobalancer.shaft.branch import LinearisedBranch, linearised_branch
from autobalancer.shaft.campbell_diagram import CampbellDiagram
from autobalancer.shaft.equilibria import EquilibriumSet, ShaftEquilibrium
from autobalancer.shaft.friction_set import ShaftFrictionSet, friction_set_map
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import pair_columns
from autobalancer.shaft.shapes import DeflectedShape, ModeShapes, deflected_shape, mode_shapes
from autobalancer.views.figures import (
    Frame,
    ball_angle_frame,
    ball_angle_overlay,
    campbell_figure,
    deflected_shape_frame,
    deflected_shape_overlay,
    mode_shapes_frame,
    mode_shapes_overlay,
    shaft_friction_set_frame,
    shaft_friction_set_overlay,
    shaft_whirl_frame,
    shaft_whirl_overlay,
)

from .background import Emit, Job
from .cache import (
    BRANCHES,
    RESPONSES,
    STABILITY_MAPS,
    balanced_state,
    branch_key,
    cached_branch,
    cached_campbell,
    cached_responses,
    cached_stability_map,
    cached_sweep,
    first_natural_frequency,
    shaft_grid,
)
from .live_plot import LivePlot, LiveResponse, LiveStability, LiveStabilityMap
from .placement_panel import PlacementPanel
from .section import Section, checked_time, help_text
from .state import MAX_PAGE_BALANCERS, ShaftInputs
from .summaries import response_summary, shaft_summary
from .widgets import (
    PLOT_WIDTH,
    TEXT_BESIDE,
    WRAPPED_LABEL,
    LiveMarkdown,
    PromptFloatSlider,
    csv_download,
    flex_item,
    keep_range_switch,
    label,
    page_title,
    pin_buttons,
    stretched_figure,
)

__all__ = [
    "DEFAULT_MU",
    "DEFAULT_T_END",
    "FRICTION_GRID",
    "MAX_T_END",
    "QUICK_STEP",
    "REFINE_AFTER",
    "ShaftSection",
    "case_label",
    "friction_markdown",
]

#: Simulated time of the time responses: default (the preset's views) and largest value, s.
DEFAULT_T_END = views("flexible-shaft")["t_end"]
MAX_T_END = 20.0

#: Every how many of the speeds (:func:`~autobalancer.app.cache.shaft_grid`) the quick
#: diagram of a new balancer position is computed at (41 of the 161 speeds: a fast first
#: look; the full diagram follows).
QUICK_STEP = 4

#: Seconds a quick diagram of a new balancer position stays before the full branch is
#: computed (unless the inputs change again meanwhile).
REFINE_AFTER = 0.5

#: The friction coefficient of the balls the tab starts with, and the end of its slider
#: (steel balls rolling in a steel race: about 0.001 to 0.05; 0: no friction).
DEFAULT_MU, MAX_SLIDER_MU = 0.01, 0.05
#: Grid points per ball angle of the (β1, β2) friction map (128²: about 6 ms, in the
#: input's callback).
FRICTION_GRID = 128


class _PageTitles(LivePlot):
    """A live plot that shows the titles of its frames broken into lines where the page
    breaks them (:func:`~autobalancer.app.widgets.page_title`)."""

    def show(self, frame: Frame, **options: Any) -> None:
        super().show(dataclasses.replace(frame, title=page_title(frame.title)), **options)


class _Stability(LiveStability, _PageTitles):
    """The stability diagram with the page's titles."""


class _StabilityMap(LiveStabilityMap, _PageTitles):
    """The (ω, D) map with the page's titles."""


class _Response(LiveResponse, _PageTitles):
    """A time response with the page's titles."""


def _below(cols: int) -> dict[str, Any]:
    """Bokeh options of a legend below the plot in ``cols`` columns (at the top of the
    space below: at its default place Bokeh cut off its last row)."""
    return {
        "legend_position": "bottom",
        "legend_cols": cols,
        "legend_opts": {"location": "top_left"},
    }


def _legend_below(overlay: Callable[..., Any], cols: int = 2) -> Callable[..., Any]:
    """The figure function ``overlay`` with its legend below the plot in ``cols``
    columns (the page's plots may be 400 px wide: a legend beside one leaves no room)."""

    def below(frame, **size: int):
        return overlay(frame, **size).opts(**_below(cols), backend="bokeh")

    return below


def _stretched(plot: LivePlot, height: int, basis: int | None = None, **sizes: int) -> LivePlot:
    """``plot`` with a pane that stretches over the room it has (between the widths of
    :data:`PLOT_WIDTH`, or ``sizes``) at ``height`` pixels; given a ``basis`` (pixels) it
    is an item of a flex row (:func:`flex_item`; not in a column: there the basis would
    set its height). The figure is drawn at the width given to the plot (the export's)."""
    styles = {} if basis is None else {"styles": flex_item(basis)}
    plot.pane = pn.pane.Bokeh(
        None, height=height, sizing_mode="stretch_width", **styles, **{**PLOT_WIDTH, **sizes}
    )
    return plot


class ShaftSection(Section):
    """The flexible-shaft part of the page: stability diagram and map, the balanced state and
    the time responses with and without balls.

    Attributes
    ----------
    sliders : dict[str, PromptFloatSlider]
        ``omega``, ``ball_damping``, ``z1``, ``z2`` (ω rad/s, D N m s, balancer positions
        m); the results follow their ``value_throttled``.
    t_end : pn.widgets.FloatInput
        Simulated time of the responses, s (0 < t_end <= :data:`MAX_T_END`).
    run : pn.widgets.Button
        Starts the time responses (:meth:`run_responses`); they are not computed for every
        visitor of the page, only on request (or shown at once from the cache).
    plot, map_plot : LiveStability, LiveStabilityMap
        max Re λ against ω, and over (ω, D) with the current point starred; patched in
        place (a new ω or D with a known branch: in the input's callback).
    mu : PromptFloatSlider
        The friction coefficient μ of the balls (every balancer, dimensionless); the
        (β1, β2) map follows its ``value_throttled`` (in the callback: a few ms).
    friction_plot, friction_summary, download_friction
        Where friction μ holds the balls of balancer 1 at the balanced state shown
        (:func:`~autobalancer.shaft.friction_set.friction_set_map` on a
        :data:`FRICTION_GRID`² grid, the other balancers' balls at their balanced-state
        angles; the view's :func:`~autobalancer.views.figures.shaft_friction_set_figure`),
        its fractions in numbers and its CSV.
    friction : ShaftFrictionSet or None
        The (β1, β2) map shown.
    download_data, download_map, download_responses
        CSV of the diagram, the (ω, D) map and the responses; every download's file is
        named after the inputs of its data (:meth:`~autobalancer.app.section.Section.filename`).
    keep_map_range, keep_friction_range : pn.Row
        The checkboxes "Keep the colour range" of the (ω, D) map and of the (β1, β2) map.
    whirl_plot, angle_plot : LiveResponse
        The time responses; they grow while :attr:`response_job` streams them.
    response_case : tuple[ShaftParams, float]
        The parameters and simulated time (s) of the responses shown or being computed.
    pin, unpin : pn.widgets.Button
        *Pin this case* (:meth:`pin_case`) and *Unpin* (:meth:`unpin_case`).
    pinned : ShaftParams or None
        The case pinned.
    job, response_job : Job
        The stability computations and the time responses, each off the event loop.
    placement : PlacementPanel
        Where to put two balancers for an unbalance known within ranges.
    """

    model = ShaftParams
    Inputs = ShaftInputs
    kind = f"flexible-shaft (1 to {MAX_PAGE_BALANCERS} balancers)"
    fixed = frozenset()
    slider_options: ClassVar[dict[str, dict[str, Any]]] = {
        "omega": {"css_classes": ["shaft-speed"]},
        "ball_damping": {"css_classes": ["shaft-drag"]},
        **{f"z{k}": {"css_classes": [f"shaft-z{k}"]} for k in range(1, MAX_PAGE_BALANCERS + 1)},
    }
    parameters_title = "dashboard: flexible shaft"
    parameters_file = "shaft-parameters"

    def __init__(
        self, preset: str = DEFAULTS["flexible-shaft"], t_end: float = DEFAULT_T_END
    ) -> None:
        super().__init__(preset)
        self.t_end = pn.widgets.FloatInput(
            **label(f"t_end, simulated time of the responses (s, at most {MAX_T_END:g})"),
            value=_checked_t_end(t_end),
            step=0.5,
            sizing_mode="stretch_width",
            stylesheets=[WRAPPED_LABEL],
        )
        self.plot = _stretched(_Stability(width=640, height=400), 400)
        self.map_plot = _stretched(_StabilityMap(width=720, height=500), 500, basis=420)
        self.summary = LiveMarkdown()
        text = {"sizing_mode": "stretch_width"}
        self.mu = PromptFloatSlider(
            **label("μ, Coulomb coefficient (every ball)"),
            description=(
                "Coulomb friction coefficient between each ball and its race (dimensionless): "
                "about 0.001 to 0.05 for steel balls in a steel race; 0: no friction, only the "
                "fluid drag D. It sets where friction can hold the balls at rest (the (β1, β2) "
                "map); the other results do not depend on it."
            ),
            start=0.0,
            end=MAX_SLIDER_MU,
            step=0.0005,
            value=DEFAULT_MU,
            format="0.0000",
            sizing_mode="stretch_width",
            css_classes=["shaft-mu"],
        )
        self.mu.param.watch(lambda _event: self._show_friction(), "value_throttled")
        self.friction_plot = _stretched(
            _PageTitles(shaft_friction_set_overlay, width=600, height=580), 580, max_width=600
        )
        self.friction: ShaftFrictionSet | None = None
        self._friction_inputs: tuple[ShaftParams, list | None, list, str] | None = None
        self.friction_summary = LiveMarkdown()
        self.friction_help = pn.pane.Markdown(help_text("shaft-friction-map"), **text)
        self.download_friction = csv_download(
            lambda: self.friction.columns(),
            lambda: self.filename(
                "shaft-friction-set", "csv", self._friction_inputs[0], mu=self.friction.mu
            ),
            "(β1, β2) map data",
        )
        self.keep_friction_range = keep_range_switch(self.friction_plot.keep_color_range)
        self.help = pn.pane.Markdown(help_text("shaft-stability"), **text)
        self.map_help = pn.pane.Markdown(help_text("shaft-map"), **text)
        self.response_help = pn.pane.Markdown(help_text("shaft-responses"), **text)
        self.response_summary = pn.pane.Markdown("", **text)
        self.download_data = csv_download(
            lambda: self.sweep.columns(),
            lambda: self.filename("shaft-stability", "csv", keep="D z"),
            "diagram data",
        )
        self.download_map = csv_download(
            lambda: self.map_plot.result.columns(),
            lambda: self.filename("shaft-stability-map", "csv", keep="z"),
            "(ω, D) map data",
        )
        self.keep_map_range = keep_range_switch(self.map_plot.keep_color_range)
        self.download_responses = csv_download(
            lambda: self.response,
            lambda: self.filename("shaft-responses", "csv", self.response_case[0]),
            "time responses",
        )
        self.response: Table = {}
        self.response_case: tuple[ShaftParams, float] = (self.base, self.t_end.value)
        # the legends below the plots (a pinned case's label is long), in two columns
        with_balls = functools.partial(shaft_whirl_frame, runs=("",))  # pinned: those only
        whirl = _legend_below(shaft_whirl_overlay)
        self.whirl_plot = _stretched(
            _Response(shaft_whirl_frame, whirl, pinned=with_balls, width=720, height=480), 480
        )
        angles = _legend_below(ball_angle_overlay)
        self.angle_plot = _stretched(
            _Response(ball_angle_frame, angles, width=720, height=400), 400
        )
        for plot in self.response_plots:
            plot.start(pair_columns(self.base), self.t_end.value)
        # shown from the first run (empty, they have no axes); a Bokeh pane's own
        # visibility cannot change (Panel then copies the figure's style sheets onto it)
        self.response_plots_shown = pn.Column(
            self.whirl_plot.pane,
            pn.Spacer(height=12),  # (its legend reaches down to the bottom of its pane)
            self.angle_plot.pane,
            visible=False,
            sizing_mode="stretch_width",
            max_width=720,
            styles=flex_item(420),
        )
        self.run = pn.widgets.Button(**label("Run the time responses"))
        self.run.on_click(lambda _event: self.run_responses())
        self.pin, self.unpin = pin_buttons(
            "Pin this case",
            "the stability diagram's curve and the time responses shown (once run)",
            self.pin_case,
            self.unpin_case,
            enabled=True,
        )
        self.pinned: ShaftParams | None = None
        self.responses_on = False  # after the first run, new inputs restart the responses
        self.requested: ShaftParams = self.base  # the latest valid inputs
        self._shown_branch: LinearisedBranch | None = None  # the diagram's, last computed
        self.t_end.param.watch(lambda _event: self._restart_responses(), "value")
        self.job = Job(
            self._show_summary, self._invalid, self._show_diagrams, title="Stability diagrams"
        )
        self.campbell: CampbellDiagram | None = None
        self._campbell_key: ShaftParams | None = None
        self.campbell_plot = pn.pane.HoloViews(
            None,
            linked_axes=False,
            sizing_mode="stretch_width",
            styles=flex_item(420),
            **PLOT_WIDTH,
        )
        self.campbell_help = pn.pane.Markdown(help_text("shaft-campbell"), **text)
        self.download_campbell = csv_download(
            lambda: self.campbell.columns(),
            lambda: self.filename("shaft-campbell", "csv", keep="z"),
            "Campbell diagram data",
        )
        self.campbell_job = Job(self._show_campbell, self._invalid, title="Campbell diagram")
        self.deflected_plot = _stretched(
            _PageTitles(
                _legend_below(deflected_shape_overlay, 3), width=720, height=440, y_follows=True
            ),
            440,
        )
        self.modes_plot = _stretched(
            _PageTitles(_legend_below(mode_shapes_overlay), width=720, height=500), 500
        )
        self.shapes_help = pn.pane.Markdown(help_text("shaft-shapes"), **text)
        self.shapes_job = Job(self._show_shapes, self._invalid, title="Shapes")
        self.response_job = Job(
            self._response_done,
            self._invalid,
            self._response_partial,
            title="Time responses",
            measured=True,
        )
        self.placement = PlacementPanel(lambda: self.params)
        # Known results at once (with the section), else from a worker thread.
        self.refresh()
        cached = RESPONSES.get((self.base, self.t_end.value))
        if cached is None:
            self.response_summary.object = help_text("shaft-responses-prompt")
        else:
            self._response_done(cached)

    @staticmethod
    def accepts(params: ParameterSet) -> bool:
        """Rotors with 1 to :data:`MAX_PAGE_BALANCERS` balancers (a slider sets each one's
        position)."""
        return isinstance(params, ShaftParams) and 1 <= params.balancers <= MAX_PAGE_BALANCERS

    @staticmethod
    def case(params: ShaftParams) -> dict[str, float | tuple[float, ...]]:
        """ω (``omega``, rad/s), D (``D``, N m s, per balancer) and the balancer positions
        (``z``, m) of ``params``."""
        return {"omega": params.omega, "D": params.ball_damping, "z": params.balancer_z}

    def pin_case(self) -> None:
        """Pin the case shown: the stability diagram's curve (of its D and balancer
        positions) and the time responses with balls (at once if they have run to their
        end, else once they have, unless the inputs change first) are drawn faint beside
        those of every later input, named by their values in the legend
        (:func:`case_label`), until :meth:`unpin_case` or another pin."""
        self.pinned = self.params
        self.plot.pin(self.plot.sweep, case_label(self.params, speed=False))
        if self.response:
            self._pin_responses()
        else:  # pinned once they have run
            for plot in self.response_plots:
                plot.pin(None)
        self.unpin.disabled = False

    def _pin_responses(self) -> None:
        """Pin the time responses shown (of :attr:`response_case`)."""
        shown, t_end = self.response_case
        for plot in self.response_plots:
            plot.pin(self.response, t_end, case_label(shown))

    def unpin_case(self) -> None:
        """Remove the pinned case from the plots."""
        self.pinned = None
        self.plot.pin(None)
        for plot in self.response_plots:
            plot.pin(None)
        self.unpin.disabled = True

    def refresh(self) -> bool:
        """Recompute from the inputs; a new number of balancers typed in the card takes the
        positions of the sliders (a new balancer starts where the last one is)."""
        count = self.parameters.inputs["balancers"].value.strip()
        base = self.base
        if count.isdigit() and 1 <= int(count) <= MAX_PAGE_BALANCERS:
            if int(count) != base.balancers:
                n = int(count)
                positions = self.inputs.positions(base.balancers)
                positions += [positions[-1]] * (n - len(positions))
                try:
                    base = base.replace(balancers=n, balancer_z=positions[:n])
                except AutobalancerError as exc:
                    self._invalid(exc)
                    return False
        elif count.isdigit():
            self._invalid(
                ParameterError(f"the page shows 1 to {MAX_PAGE_BALANCERS} balancers (got {count})")
            )
            return False
        self._show_position_sliders(base.balancers)
        return self.refresh_from(base)

    def reset_inputs(self) -> None:
        """Every input back to the preset's values, the placement design's ranges too."""
        super().reset_inputs()
        self.placement.reset(self.base)
        with param.edit_constant(self.mu):
            self.mu.param.update(value=DEFAULT_MU, value_throttled=DEFAULT_MU)

    def _show_position_sliders(self, balancers: int) -> None:
        """The position sliders of the rotor's balancers only."""
        for k in range(MAX_PAGE_BALANCERS):
            self.sliders[f"z{k + 1}"].visible = k < balancers

    def recompute(self, params: ShaftParams) -> None:
        """Show the diagrams and the balanced state of ``params``: in this callback when
        the branch is known, else from :attr:`job`; restart the time responses once run."""
        self.requested = params
        key = branch_key(params, self.base)
        if self._campbell_key != key:  # a new rotor: its diagram on a worker thread
            self._campbell_key = key
            self.campbell_job.start(lambda _emit, _cancelled: cached_campbell(key))
        branch = BRANCHES.get(key)
        if branch is not None:
            self._shown_branch = branch
        diagrams = self._cached_diagrams(params, branch)
        balanced = None if diagrams is None else balanced_state(params, branch, search=False)
        with hold():  # one message: what is known at once, and the cleared alert
            self.alert.visible = False
            if diagrams is not None:
                self._show_diagrams(diagrams)
            if balanced is not None:
                self._show_summary((params, *balanced, diagrams[2]))
        if balanced is None:  # the rest on a worker thread
            shown = diagrams is not None
            self.job.start(lambda emit, cancelled: self._compute(params, emit, shown, cancelled))
        else:
            self.job.cancel()  # an older computation must not overwrite these
        self._restart_responses()

    def run_responses(self) -> bool:
        """Stream the time responses of the current inputs (the Run button); from now on a
        change of the inputs restarts them. False (alert shown) if t_end is invalid."""
        self.responses_on = True
        return self._restart_responses()

    def _restart_responses(self) -> bool:
        if not self.responses_on:
            return True
        t_end = self.checked(lambda: _checked_t_end(self.t_end.value))
        if t_end is None:
            return False
        self._start_response(self.requested, t_end)
        return True

    def _cached_diagrams(
        self, params: ShaftParams, branch: LinearisedBranch | None
    ) -> tuple | None:
        """The diagrams of ``params`` (see :meth:`_show_diagrams`) when their linearised
        ``branch`` (None: not kept) and (ω, D) map are kept (then a new speed costs nothing
        and a new drag D one batch of eigenvalues, 25 ms, here in the callback); else None."""
        key = branch_key(params, self.base)
        stability = STABILITY_MAPS.get(key)
        if branch is None or stability is None:
            return None
        sweep = cached_sweep(params, self.base, branch)
        return params, sweep, first_natural_frequency(key), stability

    def _compute(
        self, params: ShaftParams, emit: Emit, shown: bool, cancelled: Callable[[], bool]
    ) -> tuple | None:
        """Unless ``shown``: the stability diagram, then the (ω, D) map, each emitted when
        ready; then the balanced state at the speed of ``params``. Returns the summary's
        inputs (None if superseded). Runs on a worker thread.

        A branch not kept yet is first followed without searching where it is lost
        (:func:`~autobalancer.shaft.branch.linearised_branch` with ``search=False``;
        the same states where found) and from the last branch shown (its state at the
        preset's speed starts Newton's method there instead of a search), at every
        :data:`QUICK_STEP`-th speed, and its diagram is emitted. The full branch (up to
        seconds more, where searches run) follows :data:`REFINE_AFTER` later unless
        superseded by then; a superseded one stops."""
        key = branch_key(params, self.base)
        w1 = first_natural_frequency(key)
        if not shown and BRANCHES.get(key) is None:
            shown_branch = self._shown_branch  # the nearby parameters' branch, as a start
            start = None if shown_branch is None else shown_branch.state_at(key.omega)
            speeds = shaft_grid(key)[::QUICK_STEP]
            quick = linearised_branch(key, speeds, search=False, start=start)
            self._shown_branch = quick
            emit((params, quick.sweep(ShaftModel(params).ball_drag()), w1, None), 0.2)
            # Someone moving a balancer moves it again soon: the full branch then only
            # takes processor time from the next quick one.
            deadline = time.monotonic() + REFINE_AFTER
            while time.monotonic() < deadline:
                if cancelled():
                    return None
                time.sleep(0.02)
        branch = cached_branch(key, cancelled)
        self._shown_branch = branch
        if not shown:
            sweep = cached_sweep(params, self.base, branch)
            emit((params, sweep, w1, None), 0.3)
            emit((params, sweep, w1, cached_stability_map(key, branch)), 0.6)
        return params, *balanced_state(params, branch), w1

    def _show_diagrams(self, computed: tuple) -> None:
        """Show (params, sweep, ω₁, (ω, D) map or None) in place: a new speed moves the
        dashed line and the star, new data replace the curve or the image (the plots keep
        the user's zoom)."""
        params, sweep, w1, stability = computed
        self.params, self.sweep = params, sweep
        self.plot.show(sweep, w1, params.omega)
        self.download_data.disabled = False
        if stability is not None:
            self.map_plot.show(stability, params.omega, float(params.ball_damping[0]))
            self.download_map.disabled = False

    def _show_campbell(self, diagram: CampbellDiagram) -> None:
        self.campbell = diagram
        figure = campbell_figure(diagram, width=720, height=500)
        self.campbell_plot.object = stretched_figure(figure.opts(**_below(2), backend="bokeh"))
        self.download_campbell.disabled = False

    def _show_summary(self, computed: tuple) -> None:
        """Show the balanced state (params, balanced, others, ω₁), its (β1, β2) friction
        map and start the shapes."""
        self.summary.object = shaft_summary(*computed)
        params, balanced, others = computed[:3]
        found = [balanced] if balanced is not None else others.equilibria if others else []
        self._friction_inputs = (params, *_held_angles(balanced, others))
        doc = pn.state.curdoc
        if doc is not None and doc.session_context:  # after the diagrams' message (~10 ms)
            pn.state.execute(self._show_friction, schedule=True)
        else:
            self._show_friction()
        self.shapes_job.start(lambda _emit, _cancelled: _shapes(params, found))

    def _show_friction(self) -> None:
        """The (β1, β2) map of balancer 1 with friction μ at the balanced state shown (the
        other balancers' balls held where it puts them), computed here (a few ms); the last
        map stays, with the reason beside it, where it cannot be computed."""
        if self._friction_inputs is None:  # before the first balanced state
            return
        params, held, marks, where = self._friction_inputs
        mu = self.mu.value_throttled
        try:
            if mu is None or not math.isfinite(mu) or mu < 0:
                raise ParameterError(f"μ must be a number >= 0 (got {mu!r})")
            result = friction_set_map(
                params, float(mu), grid=FRICTION_GRID, balancer=1, others=held
            )
        except AutobalancerError as exc:
            self.friction_summary.object = f"**No (β1, β2) map:** {exc}."
            return
        self.friction = result
        self.friction_plot.show(shaft_friction_set_frame(result, np.reshape(marks, (-1, 2))))
        self.friction_summary.object = friction_markdown(result, where)
        self.download_friction.disabled = False

    def _show_shapes(self, shapes: tuple[DeflectedShape, ModeShapes]) -> None:
        deflected, modes = shapes
        self.deflected_plot.show(deflected_shape_frame(deflected))
        self.modes_plot.show(mode_shapes_frame(modes))

    # -- time responses ----------------------------------------------------------------------

    def _start_response(self, params: ShaftParams, t_end: float) -> None:
        """Clear the response plots and stream the responses of ``params`` up to ``t_end`` s."""
        self.response, self.response_case = {}, (params, t_end)
        self.download_responses.disabled = True
        self.response_summary.object = f"Computing the time responses up to t = {t_end:g} s …"

        def clear() -> None:  # once nothing of an older run can arrive
            for plot in self.response_plots:
                plot.start(pair_columns(params), t_end)
            self.response_plots_shown.visible = True

        self.response_job.start(
            lambda emit, cancelled: cached_responses(params, t_end, emit, cancelled),
            prepare=clear,
        )

    @property
    def response_plots(self) -> tuple[LiveResponse, LiveResponse]:
        """The whirl radii and the ball angles over time."""
        return self.whirl_plot, self.angle_plot

    def _response_partial(self, block: Table) -> None:
        for plot in self.response_plots:
            plot.append(block)

    def _response_done(self, table: Table) -> None:
        for plot in self.response_plots:  # from the cache, nothing was streamed
            plot.finish(table)
        self.response_plots_shown.visible = True
        self.response = table
        pinned = self.pinned is not None and self.whirl_plot.pinned is None
        if pinned and self.response_case[0] == self.pinned:  # pinned while it ran
            self._pin_responses()
        self.download_responses.disabled = False
        self.response_summary.object = response_summary(table)

    def panel(self) -> pn.Column:
        """The section: its inputs, the diagrams with the balanced state, the responses.

        Every row is a flex box: the inputs (320 px) beside the stability diagram and the
        (β1, β2) map where the window has room, above them otherwise; the two plots side
        by side where there is room for both, else one below the other; each explanation
        beside its plot, else below it. The plots stretch over the room they have (300 to
        720 px wide): the tab fits a window 800 px wide (issue 14)."""
        inputs = self.controls(self.mu, self.t_end, self.run, pn.Row(self.pin, self.unpin))
        controls = pn.Column(*inputs, width=320, styles={"flex": "0 0 auto"})
        stability = pn.Column(
            self.plot.pane,
            self.summary.view,
            self.help,
            sizing_mode="stretch_width",
            max_width=720,
            styles=flex_item(420),
        )
        friction = pn.Column(
            self.friction_plot.pane,
            self.keep_friction_range,
            self.friction_summary.view,
            self.friction_help,
            self.download_friction,
            sizing_mode="stretch_width",
            max_width=600,
            styles=flex_item(420),
        )
        row = {"sizing_mode": "stretch_width"}
        return pn.Column(
            pn.pane.Markdown("## Flexible shaft with ball balancers (paper 000)"),
            self.alert,
            pn.FlexBox(
                controls,
                pn.FlexBox(stability, friction, **row, styles=flex_item(420)),
                **row,
            ),
            pn.FlexBox(
                self.map_plot.pane,
                pn.Column(self.keep_map_range, self.map_help, self.download_map, **TEXT_BESIDE),
                **row,
            ),
            self.campbell_job.view,
            pn.FlexBox(
                self.campbell_plot,
                pn.Column(self.campbell_help, self.download_campbell, **TEXT_BESIDE),
                **row,
            ),
            self.shapes_job.view,
            pn.FlexBox(
                pn.Column(
                    self.deflected_plot.pane,
                    self.modes_plot.pane,
                    sizing_mode="stretch_width",
                    max_width=720,
                    styles=flex_item(420),
                ),
                pn.Column(self.shapes_help, **TEXT_BESIDE),
                **row,
            ),
            self.placement.view(),
            pn.pane.Markdown("### Time responses"),
            self.response_job.view,
            pn.FlexBox(
                self.response_plots_shown,
                pn.Column(
                    self.response_summary,
                    self.download_responses,
                    self.response_help,
                    **TEXT_BESIDE,
                ),
                **row,
            ),
            sizing_mode="stretch_width",
        )


def _held_angles(
    balanced: ShaftEquilibrium | None, others: EquilibriumSet | None
) -> tuple[list | None, list, str]:
    """Where the friction map holds the balls of every balancer (rad from the first
    unbalance, per balancer; None: spread evenly), the marks of balancer 1 (its balanced
    ball angles; none without a balanced state) and where that is, in words: at the
    balanced state, else at the stable state the summary shows instead."""
    if balanced is not None:
        held = [list(a) for a in balanced.ball_angles]
        return held, [held[0]], "at the balanced state"
    stable = [e for e in (others.equilibria if others is not None else []) if e.stable]
    if stable:
        held = [list(a) for a in stable[0].ball_angles]
        return held, [], "where the stable state shown instead puts them (no balanced state)"
    return None, [], "spread evenly (no balanced or stable state)"


def friction_markdown(result: ShaftFrictionSet, where: str) -> str:
    """What the (β1, β2) map shows, in numbers: the fraction of the plane in the set and
    there worse than without balls (the no-ball target function J₀, mm²), or with μ = 0
    that only the balanced state holds the balls; and ``where`` the other balancers'
    balls are held (when there are others)."""
    if all(m == 0 for m in result.mu):
        lines = [
            "**μ = 0: no friction.** The balls come to rest only where the forces on them "
            "vanish, at the balanced state (star) or another equilibrium of the fluid drag "
            "alone: single points, no region of the plane."
        ]
    else:
        lines = [
            f"**{result.fraction_in_set:.1%} of the (β1, β2) plane** is in the set (friction "
            f"holds both balls of balancer 1 at μ = {result.mu[0]:.4g}); in "
            f"**{result.fraction_worse_than_without:.1%}** the target function is above "
            f"J₀ = {result.target_without:.4g} mm², the rotor's without balls (on the "
            "far side of the dashed line from the star)."
        ]
    if len(result.others) > 1:
        lines.append(f"The other balancers' balls are held {where}.")
    return "\n\n".join(lines)


def case_label(params: ShaftParams, speed: bool = True) -> str:
    """The values of a case in words for a legend: ω (with ``speed``; rad/s, then a line
    break: the legends below the time responses have two columns), D (N m s; one value when
    every balancer's is the same) and the balancer positions z (m), e.g.
    "ω = 300 rad/s,\nD = 3.6 N m s, z = 0.5, 1.5 m"."""
    drags = list(dict.fromkeys(params.ball_damping))
    label = "D = " + ", ".join(f"{d:.3g}" for d in drags) + " N m s, "
    label += "z = " + ", ".join(f"{z:.3g}" for z in params.balancer_z) + " m"
    return f"ω = {params.omega:.4g} rad/s,\n{label}" if speed else label


def _checked_t_end(t_end: float | None) -> float:
    return checked_time(t_end, "t_end", MAX_T_END)


def _shapes(params: ShaftParams, found: list) -> tuple[DeflectedShape, ModeShapes]:
    """The deflected shape (with balls at the first stable state of ``found``) and the mode
    shapes (balls locked) at the speed of ``params``; on a worker thread."""
    return deflected_shape(params, found=found), mode_shapes(params)
