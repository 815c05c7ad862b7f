"""The dry-friction section of the page (paper 001): the (β1, β2) map of the equilibrium
set, a stick-slip run, where random starts come to rest and the start-up strategies.

The map of a new input takes a few milliseconds (1.5 ms + 3 ms for the viscous equilibria
on the 256² grid, cached): it is computed in the input's callback and drawn by
:class:`~autobalancer.app.live_plot.LiveMap`, patched in place. The simulations run on
worker threads (:class:`~autobalancer.app.background.Job`), each with its bar and line of
progress, which keep their space while no job runs (nothing below them moves): the basin
map (where the balls rest from a grid of starts) with the fraction of its starts done and
the time left; the stick-slip run, the resting positions and the start-up comparison with
the elapsed time only (their simulations report no fraction done; they take well under a
second, the figure of a stick-slip run about a second more).
"""

from __future__ import annotations

import functools
import weakref
from typing import Any, ClassVar

import panel as pn
from panel.io import hold

from autobalancer.friction.basins import BasinMap
from autobalancer.friction.equilibrium_set import EquilibriumSetMap
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import StickSlipResult
from autobalancer.friction.startup import StartupComparison
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.parameters import ParameterSet
from autobalancer.presets import DEFAULTS, views
from autobalancer.views.figures import basin_map_figure, format_mu, startup_figure

from .background import Job
from .cache import (
    cached_basins,
    cached_equilibria,
    cached_map,
    cached_rests,
    cached_startup,
    cached_stick_slip,
)
from .live_plot import LiveMap
from .section import Section, checked_int, checked_time, help_text
from .state import FrictionInputs
from .summaries import startup_markdown, summary_markdown
from .widgets import (
    PLOT_WIDTH,
    TEXT_BESIDE,
    LiveMarkdown,
    case_download,
    csv_download,
    flex_item,
    keep_range_switch,
    label,
    pin_buttons,
    stretched_figure,
)

__all__ = [
    "DEFAULT_BASIN_GRID",
    "DEFAULT_GRID",
    "DEFAULT_PRESET",
    "MAX_BASIN_GRID",
    "MAX_REST_RUNS",
    "MAX_STARTUP_RUNS",
    "MAX_STICK_SLIP_T_MAX",
    "SYNCHRONOUS_GRID",
    "FrictionSection",
    "basin_markdown",
]

#: Preset the page starts from, and the grid points per axis of the (β1, β2) map.
DEFAULT_PRESET = DEFAULTS["friction"]
DEFAULT_GRID = views("friction")["grid"]

#: Finest grid whose map is computed in the input's callback (256²: about 1.5 ms, and 3 ms
#: for the viscous equilibria); finer grids go to a worker thread.
SYNCHRONOUS_GRID = 256

#: Largest cap on the simulated time of a stick-slip run, s (the run stops once its balls
#: rest), most runs per start-up strategy and most random starts of one scatter of resting
#: positions.
MAX_STICK_SLIP_T_MAX = 10.0
MAX_STARTUP_RUNS = 32
MAX_REST_RUNS = 64

#: Rough wall-clock time of one run of both start-ups on one core, s (for the message).
STARTUP_SECONDS_PER_RUN = 2.5

#: Initial angles per ball of the page's basin map: the default (32², about 1 s on one
#: core) and the most (64², about 4 s at the preset).
DEFAULT_BASIN_GRID, MAX_BASIN_GRID = 32, 64


class FrictionSection(Section):
    """The dry-friction part of the page, wired together (one per session).

    Attributes
    ----------
    sliders : dict[str, PromptFloatSlider]
        ``omega``, ``mu`` and ``ball_damping`` (Ω rad/s, μ, c N m s; μ and c of both balls);
        the map follows their ``value_throttled`` at once. Typed values may leave the
        slider range (an invalid one shows :attr:`alert`).
    plot : LiveMap
        The (β1, β2) map, Bokeh models updated in place (it keeps the user's zoom); its
        ``figure`` is the same map as a HoloViews figure.
    keep_range : pn.Row
        The checkbox "Keep the colour range" of the map (with its tooltip).
    summary : LiveMarkdown
        Fractions of the plane, amplitude without balancer, ω_d, equilibria count.
    params, result, equilibria
        The last valid parameter set and its results.
    seed, sim_t_max, simulate, sim_plot, sim_result
        One stick-slip run at the current Ω, μ (button :attr:`simulate`, off the event loop).
    pin_run, unpin_run, pinned_run
        *Pin this run* keeps the run shown (:meth:`pin_stick_slip`): its amplitude is drawn
        faint in every later run's plot, named by its values in the legend, until *Unpin*;
        ``pinned_run`` is its (result, label) or None.
    rest_runs, scatter, rests
        Runs from random initial states (button :attr:`scatter`) and, as (parameters,
        result), where they came to rest: dots on the map while those parameters are shown.
    runs, compare, startup_plot, startup_summary, startup
        The start-up comparison of paper 001, Sec. 7 (button :attr:`compare`).
    basin_grid, map_basins, basin_plot, basin_summary, basins
        The basin map (:func:`~autobalancer.friction.basins.basin_map`, button
        :attr:`map_basins`): where the balls rest from every start on a grid of
        ``basin_grid`` initial angles per ball, beside the equilibrium-set map.
    download_data, download_run, download_rests, download_startup, download_basins
        CSV of each plot's data (enabled once the data exist), each file named after the
        inputs of its data (:meth:`~autobalancer.app.section.Section.filename`).
    sim_params, startup_params, basin_params
        The parameters of the stick-slip run, the start-up comparison and the basin map
        shown (None before the first).
    job, sim_job, rest_job, startup_job, basin_job : Job
        The map (on a worker thread only for grids finer than :data:`SYNCHRONOUS_GRID`),
        the stick-slip run, the resting positions, the start-up comparison and the basin
        map, each on a worker thread.
    """

    model = FrictionParams
    Inputs = FrictionInputs
    kind = "two-ball friction"
    fixed = frozenset({"balls"})
    slider_options: ClassVar[dict[str, dict[str, Any]]] = {
        "omega": {"format": "0.0"},
        "mu": {"format": "0.00000"},
        "ball_damping": {"format": "0.0000000"},
    }
    parameters_title = "dashboard: dry-friction balancer"
    parameters_file = "friction-parameters"
    kept = " The map still shows the last valid values."

    def __init__(self, preset: str = DEFAULT_PRESET, grid: int = DEFAULT_GRID) -> None:
        super().__init__(preset)
        self.grid = grid
        self.result: EquilibriumSetMap | None = None
        self.equilibria: tuple[ViscousEquilibrium, ...] = ()
        self.download_data = case_download(
            lambda: self.result.to_csv(),
            lambda: self.filename("equilibrium-set", "csv", keep="Omega mu"),
            "Download map data (CSV)",
        )
        self.plot = LiveMap()
        self.keep_range = keep_range_switch(self.plot.keep_color_range)
        self.summary = LiveMarkdown()
        self.help = pn.pane.Markdown(help_text("friction-map"), sizing_mode="stretch_width")
        self.job = Job(self._show, self._invalid, title="Equilibrium-set map")

        self.seed = pn.widgets.IntInput(
            **label("initial state (seed of the random draw)"),
            value=1,
            sizing_mode="stretch_width",
        )
        self.sim_t_max = pn.widgets.FloatInput(
            **label(f"t_max, longest simulated time (s, at most {MAX_STICK_SLIP_T_MAX:g})"),
            value=3.0,
            step=0.5,
            sizing_mode="stretch_width",
        )
        self.simulate = pn.widgets.Button(**label("Simulate stick-slip"))
        self.simulate.on_click(lambda _event: self.run_stick_slip())
        self.sim_plot = _stretching_pane()
        self.sim_help = pn.pane.Markdown(help_text("stick-slip"), sizing_mode="stretch_width")
        self.sim_job = Job(self._show_stick_slip, self._invalid, title="Stick-slip run")
        self.sim_result: StickSlipResult | None = None
        self.sim_params: FrictionParams | None = None
        self.pinned_run: tuple[StickSlipResult, str] | None = None
        self.pin_run, self.unpin_run = pin_buttons(
            "Pin this run",
            "this run's whirl amplitude",
            self.pin_stick_slip,
            self.unpin_stick_slip,
            enabled=False,
        )
        self.download_run = csv_download(
            lambda: self.sim_result.trajectory.columns(),
            lambda: self.filename(
                "stick-slip-run", "csv", self.sim_params, seed=self.sim_result.seed
            ),
            "run",
        )

        self.rest_runs = pn.widgets.IntInput(
            **label(f"random starts (at most {MAX_REST_RUNS})"),
            value=16,
            sizing_mode="stretch_width",
        )
        self.scatter = pn.widgets.Button(**label("Where do they come to rest?"))
        self.scatter.on_click(lambda _event: self.run_rests())
        self.rest_job = Job(self._show_rests, self._invalid, title="Resting positions")
        self.rests: tuple[FrictionParams, StickSlipResult] | None = None
        self.download_rests = csv_download(
            lambda: self.rests[1].columns(),
            lambda: self.filename("resting-positions", "csv", self.rests[0]),
            "resting positions",
        )

        self.runs = pn.widgets.IntInput(
            **label(f"runs per strategy (at most {MAX_STARTUP_RUNS})"),
            value=8,
            sizing_mode="stretch_width",
        )
        self.compare = pn.widgets.Button(**label("Compare start-ups"))
        self.compare.on_click(lambda _event: self.run_startup())
        self.startup_plot = _stretching_pane()
        self.startup_summary = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.startup_help = pn.pane.Markdown(help_text("startup"), sizing_mode="stretch_width")
        self.startup_job = Job(self._show_startup, self._invalid, title="Start-ups")
        self.startup: StartupComparison | None = None
        self.startup_params: FrictionParams | None = None
        self.download_startup = csv_download(
            lambda: self.startup.columns(),
            lambda: self.filename("startup-runs", "csv", self.startup_params),
            "start-up runs",
        )

        self.basin_grid = pn.widgets.IntInput(
            **label(f"initial angles per ball (2 to {MAX_BASIN_GRID})"),
            value=DEFAULT_BASIN_GRID,
            sizing_mode="stretch_width",
        )
        self.map_basins = pn.widgets.Button(**label("Map where the balls rest"))
        self.map_basins.on_click(lambda _event: self.run_basins())
        self.basin_plot = _stretching_pane(max_width=1000)
        self.basin_summary = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.basin_help = pn.pane.Markdown(help_text("basins"), sizing_mode="stretch_width")
        self.basin_job = Job(self._show_basins, self._invalid, title="Basin map", measured=True)
        self.basins: BasinMap | None = None
        self.basin_params: FrictionParams | None = None
        self.download_basins = csv_download(
            lambda: self.basins.columns(),
            lambda: self.filename("basin-map", "csv", self.basin_params),
            "basin map",
        )
        self._show(self._compute(self.base))  # the first page arrives with its map
        # In a server session the parameter card and the parts below the map and its
        # summary join the page once it has loaded, each on a tick of the event loop of
        # its own (:meth:`later`): the first page is lighter, and building a page no
        # longer holds the loop that every session shares for a second or more at once.
        self._later: list[tuple[pn.Column, list[pn.viewable.Viewable]]] = []
        doc = pn.state.curdoc
        self._deferred = doc is not None and doc.session_context is not None
        if self._deferred:
            pn.state.onload(functools.partial(_add_later, weakref.ref(self)))

    @staticmethod
    def accepts(params: ParameterSet) -> bool:
        """Two-ball friction presets (the map is over the angles of two balls)."""
        return isinstance(params, FrictionParams) and params.balls == 2

    @staticmethod
    def case(params: FrictionParams) -> dict[str, float | tuple[float, ...]]:
        """Ω (``Omega``, rad/s), μ (``mu``) and c (``c``, N m s) of ``params``."""
        return {"Omega": params.omega, "mu": params.mu, "c": params.ball_damping}

    def recompute(self, params: FrictionParams) -> None:
        """Show the map of ``params``: in this callback (a few milliseconds, cached), or
        from :attr:`job` for grids finer than :data:`SYNCHRONOUS_GRID`."""
        if self.grid <= SYNCHRONOUS_GRID:
            # At once, in this callback (no hop through a worker thread), every change in
            # one message.
            self.job.cancel()  # an older computation on a worker must not overwrite this one
            with hold():
                self.alert.visible = False
                self._show(self._compute(params))
        else:
            self.alert.visible = False
            self.job.start(lambda _emit, _cancelled: self._compute(params))

    def _compute(self, params: FrictionParams) -> tuple:
        """Map and viscous equilibria of ``params`` (may run on a worker thread)."""
        return params, cached_map(params, self.grid), cached_equilibria(params)

    def _show(self, computed: tuple) -> None:
        params, result, equilibria = computed
        self.params, self.result, self.equilibria = params, result, equilibria
        rests = self.rests[1] if self.rests is not None and self.rests[0] == params else None
        shown = (
            None if rests is None else (rests.beta[rests.settled], rests.amplitude[rests.settled])
        )
        text = summary_markdown(params, result, equilibria, rests)
        # New data, same figure (the zoom stays); the summary changes with the map's models,
        # so that the browser receives both in one message.
        self.plot.show(result, equilibria, shown, then=functools.partial(self._summarise, text))

    def _summarise(self, text: str) -> None:
        self.summary.object = text

    def run_stick_slip(self) -> bool:
        """Simulate one stick-slip run at the current Ω, μ off the event loop (the button);
        False (alert shown) if the seed or t_max is invalid."""
        inputs = self.checked(
            lambda: (
                checked_int(self.seed.value, "seed", 0, 2**32 - 1),
                checked_time(self.sim_t_max.value, "t_max", MAX_STICK_SLIP_T_MAX),
            )
        )
        if inputs is None:
            return False
        seed, t_max = inputs
        params = self.params
        self.sim_job.start(
            lambda _emit, cancelled: self._stick_slip(params, seed, t_max, cancelled)
        )
        return True

    def _stick_slip(self, params: FrictionParams, seed: int, t_max: float, cancelled) -> tuple:
        result = cached_stick_slip(params, seed, t_max, cancelled)
        return params, result, self._stick_slip_figure(result)

    def _stick_slip_figure(self, result: StickSlipResult):
        """The recorded run, titled (:mod:`autobalancer.views`), with the pinned run
        (:attr:`pinned_run`), stretching over the room it has."""
        pinned = self.pinned_run
        case = None if pinned is None else (pinned[0].trajectory, pinned[1])
        return stretched_figure(result.plot(pinned=case))

    def _show_stick_slip(self, computed: tuple) -> None:
        self.sim_params, self.sim_result, self.sim_plot.object = computed
        self.download_run.disabled = False
        self.pin_run.disabled = False

    def pin_stick_slip(self) -> None:
        """Pin the stick-slip run shown: its whirl amplitude is drawn faint in the plot of
        this and every later run, named in the legend by its seed, Ω, μ and c (in two
        lines: the plot may be 300 px wide)."""
        result = self.sim_result
        omega, mu = self.sim_params.omega, format_mu(self.sim_params.mu)
        c = format_mu(self.sim_params.ball_damping)
        label = f"run {result.seed} at Ω = {omega:.4g} rad/s,\nμ = {mu}, c = {c} N m s"
        self.pinned_run = (result, label)
        self.sim_plot.object = self._stick_slip_figure(result)
        self.unpin_run.disabled = False

    def unpin_stick_slip(self) -> None:
        """Remove the pinned run from the stick-slip plot."""
        self.pinned_run = None
        self.sim_plot.object = self._stick_slip_figure(self.sim_result)
        self.unpin_run.disabled = True

    def run_rests(self) -> bool:
        """Simulate runs from random initial states at the current parameters off the event
        loop (the button) and mark where they rest on the map; False (alert shown) if the
        number of runs is invalid."""
        runs = self.checked(
            lambda: checked_int(self.rest_runs.value, "random starts", 1, MAX_REST_RUNS)
        )
        if runs is None:
            return False
        params = self.params
        self.rest_job.start(
            lambda _emit, cancelled: (params, cached_rests(params, runs, cancelled))
        )
        return True

    def _show_rests(self, computed: tuple[FrictionParams, StickSlipResult]) -> None:
        self.rests = computed
        self.download_rests.disabled = False
        if computed[0] == self.params and self.result is not None:
            self._show((self.params, self.result, self.equilibria))

    def run_startup(self) -> bool:
        """Compare the direct and the staged start-up at the current parameters (Ω is the
        final speed) off the event loop (the button); False (alert shown) if runs is invalid."""
        runs = self.checked(lambda: checked_int(self.runs.value, "runs", 1, MAX_STARTUP_RUNS))
        if runs is None:
            return False
        params = self.params
        self.startup_summary.object = (
            f"Simulating {2 * runs} start-ups (about {STARTUP_SECONDS_PER_RUN * runs:.0f} s) …"
        )
        self.startup_job.start(
            lambda _emit, cancelled: (params, cached_startup(params, runs, cancelled))
        )
        return True

    def _show_startup(self, computed: tuple[FrictionParams, StartupComparison]) -> None:
        self.startup_params, comparison = computed
        self.startup = comparison
        self.download_startup.disabled = False
        self.startup_plot.object = stretched_figure(startup_figure(comparison))
        self.startup_summary.object = startup_markdown(comparison)

    def run_basins(self) -> bool:
        """Map where the balls rest from every start of a grid of initial ball angles at
        the current parameters off the event loop, with progress (the button); False
        (alert shown) if the grid size is invalid."""
        grid = self.checked(
            lambda: checked_int(self.basin_grid.value, "basin grid", 2, MAX_BASIN_GRID)
        )
        if grid is None:
            return False
        params, grid_of_set = self.params, self.grid
        self.basin_summary.object = (
            f"Simulating {grid * (grid + 1) // 2} starts to rest (mirrored: {grid}² points) …"
        )

        def work(emit, cancelled) -> tuple:
            result = cached_basins(params, grid, emit, cancelled)
            outline = cached_map(params, grid_of_set)
            figure = basin_map_figure(result, outline, width=1000, height=500)
            return params, result, stretched_figure(figure, min_width=150, max_width=500)

        self.basin_job.start(work)
        return True

    def _show_basins(self, computed: tuple) -> None:
        self.basin_params, self.basins, self.basin_plot.object = computed
        self.download_basins.disabled = False
        self.basin_summary.object = basin_markdown(self.basins)

    def later(self, objects: list[pn.viewable.Viewable]) -> pn.Column:
        """A column of ``objects``; in a server session empty until the page has loaded,
        then filled on a tick of the event loop of its own (in the order of the calls)."""
        column = pn.Column(sizing_mode="stretch_width", margin=0)
        if self._deferred:
            self._later.append((column, objects))
        else:
            column.objects = objects
        return column

    def sidebar(self) -> list[pn.viewable.Viewable]:
        """The page's sidebar: how to use it, then the inputs (the parameter card joins
        once the page has loaded: :meth:`later`)."""
        intro = pn.pane.Markdown(help_text("friction-intro"), sizing_mode="stretch_width")
        card = self.parameters.card
        return [intro, *(self.later([c]) if c is card else c for c in self.controls())]

    def panel(self) -> pn.Column:
        """The section's main area: alert, map, results and help (what is below the map and
        its summary joins once the page has loaded, a part at a time: :meth:`later`). Every
        row wraps (``pn.FlexBox``): the plots stretch over the room they have, between the
        widths of :data:`~autobalancer.app.widgets.PLOT_WIDTH`, and the explanations
        stand beside them where the row has room, else below."""
        # the map keeps its aspect (square axes) while it stretches
        self.plot.pane.param.update(
            width=None, sizing_mode="scale_width", min_width=300, max_width=680,
            styles=flex_item(420),
        )  # fmt: skip
        return pn.Column(
            self.alert,
            pn.FlexBox(
                self.plot.pane,
                pn.Column(self.keep_range, self.summary.view, self.help, **TEXT_BESIDE),
                sizing_mode="stretch_width",
            ),
            self.later(self._basin_part()),
            self.later(self._stick_slip_part()),
            self.later(self._startup_part()),
            sizing_mode="stretch_width",
        )

    def _basin_part(self) -> list[pn.viewable.Viewable]:
        return [
            pn.pane.Markdown("### Basins of attraction: where the balls rest from each start"),
            self.basin_job.view,
            # Below the map, at the page's width: its two panels do not fit beside it.
            _row(
                pn.Column(self.basin_grid, width=260),
                pn.Column(self.map_basins, width=220, align="end"),
                pn.Column(self.download_basins, width=300, align="end"),
            ),
            self.basin_plot,
            _row(
                pn.Column(self.basin_summary, width=360),
                pn.Column(self.basin_help, **TEXT_BESIDE),
            ),
        ]

    def _stick_slip_part(self) -> list[pn.viewable.Viewable]:
        return [
            pn.pane.Markdown("### Stick-slip time response"),
            self.sim_job.view,
            _row(
                pn.Column(
                    self.seed,
                    self.sim_t_max,
                    self.simulate,
                    pn.Row(self.pin_run, self.unpin_run, sizing_mode="stretch_width"),
                    self.download_run,
                    pn.pane.Markdown("**Resting positions on the map**"),
                    self.rest_runs,
                    self.scatter,
                    self.rest_job.view,
                    self.download_rests,
                    width=260,
                ),
                self.sim_plot,
                pn.Column(self.sim_help, **TEXT_BESIDE),
            ),
        ]

    def _startup_part(self) -> list[pn.viewable.Viewable]:
        return [
            pn.pane.Markdown("### Start-up: direct or staged (paper 001, Sec. 7)"),
            self.startup_job.view,
            _row(
                pn.Column(self.runs, self.compare, self.download_startup, width=260),
                self.startup_plot,
                pn.Column(self.startup_summary, self.startup_help, **TEXT_BESIDE),
            ),
        ]


def _row(*objects: pn.viewable.Viewable) -> pn.FlexBox:
    """A row that wraps where the page is too narrow for its items side by side."""
    return pn.FlexBox(*objects, sizing_mode="stretch_width")


def _stretching_pane(**sizes: int) -> pn.pane.HoloViews:
    """A pane for a figure of :func:`~autobalancer.app.widgets.stretched_figure`: it
    stretches between the widths of :data:`~autobalancer.app.widgets.PLOT_WIDTH` (or
    ``sizes``) as an item of a flex row."""
    return pn.pane.HoloViews(
        None,
        linked_axes=False,
        sizing_mode="stretch_width",
        styles=flex_item(420),
        **{**PLOT_WIDTH, **sizes},
    )


def _add_later(ref: weakref.ref) -> None:
    """Fill the next column of :meth:`FrictionSection.later` of the section ``ref`` (held
    weakly: a session closed before its page loaded leaves nothing behind), then schedule
    the one after on the next tick of the event loop (Panel may run this on a thread: the
    columns are filled on the loop's own ticks)."""
    section = ref()
    if section is None:
        return
    pn.state.execute(functools.partial(_fill_next, ref), schedule=True)


def _fill_next(ref: weakref.ref) -> None:
    section = ref()
    if section is None or not section._later:
        return
    column, objects = section._later.pop(0)
    column.objects = objects
    if section._later:
        pn.state.execute(functools.partial(_fill_next, ref), schedule=True)


def basin_markdown(result: BasinMap) -> str:
    """The basin map's numbers: the share of the starts per class and the settle times."""
    data = result.to_dict()
    times = (
        f"settle time median {data['settle_time_median']:.3g} s, 90 % "
        f"{data['settle_time_p90']:.3g} s, longest {data['settle_time_max']:.3g} s"
        if data["settle_time_median"] is not None
        else "no start came to rest"
    )
    return (
        f"**{result.grid}² starts** ({result.runs} simulated, at most {result.t_max:g} s each):\n\n"
        f"* at rest, whirl ≤ without balancer: {data['fraction_better']:.1%}\n"
        f"* at rest, whirl > without balancer: {data['fraction_worse']:.1%}\n"
        f"* still moving at {result.t_max:g} s: {data['fraction_moving']:.1%}\n\n"
        f"{times}."
    )
