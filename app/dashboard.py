"""The dashboard page: the dry-friction balancer (paper 001) and the flexible shaft (paper
000), live.

:func:`create_app` builds one page (a Panel template) per call; the server calls it once
per browser session. The page has one tab per paper (:class:`Dashboard`: presets, sliders
for the drive speed Ω, the Coulomb coefficient μ and the ball damping c, the other model
parameters in a collapsed card, the (β1, β2) map of the equilibrium set, a stick-slip run
and the start-up strategies; :class:`ShaftSection`: sliders for ω, D and the balancer
positions, the stability diagram and (ω, D) map, the time responses with and without
balls). Results follow a released slider or a typed value (``value_throttled``). The
equilibrium-set map takes a few milliseconds, and a new speed or drag of the shaft's
stability diagrams little more once their branch is known: they are computed in the
input's callback and drawn as Bokeh models patched in place
(:class:`autobalancer.app.live_map.LiveMap`,
:mod:`autobalancer.app.live_stability`). The longer computations run on worker threads
(:mod:`autobalancer.app.background`: a progress bar shows while they run, a newer input
supersedes them). Results are cached on the (hashable) parameter sets. An invalid value
shows an alert and keeps the last valid results. docs/dashboard.md describes the
page and its performance.
"""

from __future__ import annotations

import io
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn
import param
from panel.io import hold
from panel.template.base import BaseTemplate

from autobalancer.errors import AutobalancerError, ConvergenceError, ParameterError
from autobalancer.export import (
    RESPONSE_STATIONS,
    concat_tables,
    response_blocks,
    response_columns,
    stick_slip_run,
    stick_slip_title,
)
from autobalancer.friction.equilibrium_set import EquilibriumSetMap, equilibrium_set_map
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import (
    StickSlipResult,
    random_initial_conditions,
    simulate,
)
from autobalancer.friction.startup import StartupComparison, compare_startup
from autobalancer.friction.viscous import ViscousEquilibrium, viscous_equilibria
from autobalancer.presets import load
from autobalancer.results import Table, write_csv
from autobalancer.shaft.equilibria import (
    EquilibriumSet,
    LinearisedBranch,
    ShaftEquilibrium,
    StabilitySweep,
    balanced_equilibrium,
    branch_stability_map,
    find_equilibria,
    linearised_branch,
)
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams
from autobalancer.views.figures import (
    UM_PER_M,
    ball_angle_figure,
    shaft_whirl_figure,
    startup_figure,
    stick_slip_figure,
    target_function_mm2,
)

from .background import Emit, Job
from .live_map import LiveMap
from .live_stability import LiveStability, LiveStabilityMap
from .widgets import (
    LiveMarkdown,
    ParameterPanel,
    PromptFloatSlider,
    label,
    preset_names,
    set_throttled,
)

__all__ = [
    "DEFAULT_GRID",
    "DEFAULT_PRESET",
    "HOW_TO_READ",
    "RESPONSES",
    "STARTUPS",
    "STICK_SLIPS",
    "SYNCHRONOUS_GRID",
    "Dashboard",
    "Finished",
    "ShaftSection",
    "balanced_state",
    "cached_branch",
    "cached_equilibria",
    "cached_map",
    "cached_startup",
    "cached_stick_slip",
    "create_app",
    "response_summary",
    "startup_markdown",
    "summary_markdown",
]

#: Preset the page starts from.
DEFAULT_PRESET = "cd-drive"

#: Grid points per axis of the (β1, β2) map.
DEFAULT_GRID = 256

#: Finest grid whose map is computed in the input's callback (256²: about 1.5 ms, and 3 ms
#: for the viscous equilibria); finer grids go to a worker thread.
SYNCHRONOUS_GRID = 256

#: How to read the map, shown next to it.
HOW_TO_READ = """\
**How to read the map.** Each point is a pair of ball angles β₁, β₂, counted from the \
unbalance in the direction of rotation. Coloured points are positions where dry friction \
can hold both balls at rest, coloured by the whirl amplitude the rotor then has; at blank \
points at least one ball must slide. The dashed white line is the amplitude of the same \
rotor without balls, so coloured points with a larger amplitude than that line are rest \
positions where the balancer makes the vibration worse. Filled stars and open circles \
mark the stable and the unstable equilibria of the same balancer with viscous instead \
of dry ball resistance; black dots, where simulated random starts came to rest.
"""


@lru_cache(maxsize=32)
def cached_map(params: FrictionParams, grid: int = DEFAULT_GRID) -> EquilibriumSetMap:
    """:func:`equilibrium_set_map`, cached on the parameter set and the grid."""
    return equilibrium_set_map(params, grid=grid)


@lru_cache(maxsize=128)
def cached_equilibria(params: FrictionParams) -> tuple[ViscousEquilibrium, ...]:
    """:func:`viscous_equilibria`, cached on the parameter set."""
    return tuple(viscous_equilibria(params))


class Dashboard:
    """Widgets, map and results of one session, wired together.

    Attributes
    ----------
    omega, mu, ball_damping : PromptFloatSlider
        Inputs (editable sliders); the map follows their ``value_throttled`` at once.
        Typed values may leave the slider range (an invalid one shows :attr:`alert`).
    plot : LiveMap
        The (β1, β2) map, Bokeh models updated in place (it keeps the user's zoom); its
        ``figure`` is the same map as a HoloViews figure.
    summary : pn.pane.Markdown
        Fractions of the plane, amplitude without balancer, ω_d, equilibria count.
    alert : pn.pane.Alert
        Visible only while the inputs are invalid.
    params, result, equilibria
        The last valid parameter set and its results.
    seed, sim_t_end, simulate, sim_plot, sim_result
        One stick-slip run at the current Ω, μ (button :attr:`simulate`, off the event loop).
    rest_runs, scatter, rests
        Runs from random initial states (button :attr:`scatter`) and, as (parameters,
        result), where they came to rest: dots on the map while those parameters are shown.
    runs, compare, startup_plot, startup_summary, startup
        The start-up comparison of paper 001, Sec. 7 (button :attr:`compare`).
    download_parameters, download_data, download_run, download_rests, download_startup
        TOML of the parameters and CSV of each plot's data (enabled once the data exist).
    job, sim_job, rest_job, startup_job : Job
        The map (on a worker thread only for grids finer than :data:`SYNCHRONOUS_GRID`),
        the stick-slip run, the resting positions and the start-up comparison, each on a
        worker thread.
    """

    def __init__(self, preset: str = DEFAULT_PRESET, grid: int = DEFAULT_GRID) -> None:
        base = load(preset).params
        if not isinstance(base, FrictionParams) or base.balls != 2:
            raise ParameterError(f"the dashboard needs a two-ball friction preset (got '{preset}')")
        self.base: FrictionParams = base
        self.preset = pn.widgets.Select(
            **label("preset"),
            options=preset_names("friction", lambda p: p.balls == 2),
            value=preset,
            sizing_mode="stretch_width",
        )
        self.preset.param.watch(lambda event: self.load_preset(event.new), "value")
        self.parameters = ParameterPanel(
            base, exclude={"omega", "mu", "ball_damping"}, fixed={"balls"}, on_change=self.refresh
        )
        self.grid = grid
        self.params: FrictionParams = base
        self.result: EquilibriumSetMap | None = None
        self.equilibria: tuple[ViscousEquilibrium, ...] = ()

        self.omega = PromptFloatSlider(
            **label("Ω, drive speed (rad/s)"),
            start=min(100.0, base.omega),
            end=max(800.0, base.omega),
            step=0.1,
            value=base.omega,
            format="0.0",
            sizing_mode="stretch_width",
        )
        self.mu = PromptFloatSlider(
            **label("μ, Coulomb coefficient (both balls)"),
            start=0.0,
            end=max(0.01, base.mu[0]),
            step=1e-5,
            value=base.mu[0],
            format="0.00000",
            sizing_mode="stretch_width",
        )
        self.ball_damping = PromptFloatSlider(
            **label("c, viscous ball damping (N m s)"),
            start=0.0,
            end=max(1e-4, base.ball_damping[0]),
            step=1e-7,
            value=base.ball_damping[0],
            format="0.0000000",
            sizing_mode="stretch_width",
        )
        self.reset = pn.widgets.Button(**label("Reset to preset"))
        self.reset.on_click(lambda _event: self.reset_inputs())
        self.download_parameters = pn.widgets.FileDownload(
            callback=lambda: io.StringIO(self.params.to_toml("dashboard: dry-friction balancer")),
            filename="friction-parameters.toml",
            label="Download parameters (TOML)",
            sizing_mode="stretch_width",
        )
        self.download_data = pn.widgets.FileDownload(
            callback=lambda: io.StringIO(self.result.to_csv()),
            filename="equilibrium-set.csv",
            label="Download map data (CSV)",
            sizing_mode="stretch_width",
        )

        self.alert = pn.pane.Alert("", alert_type="danger", visible=False)
        self.plot = LiveMap()
        self.summary = LiveMarkdown()
        self.help = pn.pane.Markdown(HOW_TO_READ, sizing_mode="stretch_width")

        self.job = Job(self._show, self._invalid)

        self.seed = pn.widgets.IntInput(
            **label("initial state (seed of the random draw)"),
            value=1,
            sizing_mode="stretch_width",
        )
        self.sim_t_end = pn.widgets.FloatInput(
            **label(f"t_end, simulated time (s, at most {MAX_STICK_SLIP_T_END:g})"),
            value=3.0,
            step=0.5,
            sizing_mode="stretch_width",
        )
        self.simulate = pn.widgets.Button(**label("Simulate stick-slip"))
        self.simulate.on_click(lambda _event: self.run_stick_slip())
        self.sim_plot = pn.pane.HoloViews(None, linked_axes=False)
        self.sim_help = pn.pane.Markdown(STICK_SLIP_HOW_TO_READ, sizing_mode="stretch_width")
        self.sim_job = Job(self._show_stick_slip, self._invalid)
        self.sim_result = None
        self.download_run = _download(
            lambda: self.sim_result.trajectory.columns(), "stick-slip-run.csv", "run"
        )

        self.rest_runs = pn.widgets.IntInput(
            **label(f"random starts (at most {MAX_REST_RUNS})"),
            value=16,
            sizing_mode="stretch_width",
        )
        self.scatter = pn.widgets.Button(**label("Where do they come to rest?"))
        self.scatter.on_click(lambda _event: self.run_rests())
        self.rest_job = Job(self._show_rests, self._invalid)
        self.rests: tuple[FrictionParams, StickSlipResult] | None = None
        self.download_rests = _download(
            lambda: self.rests[1].columns(), "resting-positions.csv", "resting positions"
        )

        self.runs = pn.widgets.IntInput(
            **label(f"runs per strategy (at most {MAX_STARTUP_RUNS})"),
            value=8,
            sizing_mode="stretch_width",
        )
        self.compare = pn.widgets.Button(**label("Compare start-ups"))
        self.compare.on_click(lambda _event: self.run_startup())
        self.startup_plot = pn.pane.HoloViews(None, linked_axes=False)
        self.startup_summary = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.startup_help = pn.pane.Markdown(STARTUP_HOW_TO_READ, sizing_mode="stretch_width")
        self.startup_job = Job(self._show_startup, self._invalid)
        self.startup = None
        self.download_startup = _download(
            lambda: self.startup.columns(), "startup-runs.csv", "start-up runs"
        )

        pn.bind(
            self.update,
            omega=self.omega.param.value_throttled,
            mu=self.mu.param.value_throttled,
            ball_damping=self.ball_damping.param.value_throttled,
            watch=True,
        )
        self._show(self._compute(base))  # the first page arrives complete

    def update(self, omega: float | None, mu: float | None, ball_damping: float | None) -> bool:
        """Check these inputs and recompute the page off the event loop.

        Returns False (and shows the alert, keeping the last valid map) if they are invalid;
        otherwise the map follows when :attr:`job` delivers.
        """
        try:
            base = self.parameters.apply(self.base)
            params = base.replace(omega=omega, mu=mu, ball_damping=ball_damping)
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        if self.grid <= SYNCHRONOUS_GRID:
            # A few milliseconds (map and viscous equilibria, both cached): at once, in this
            # callback (no hop through a worker thread), every change in one message.
            self.job.cancel()  # an older computation on a worker must not overwrite this one
            with hold():
                self.alert.visible = False
                self._show(self._compute(params))
        else:
            self.alert.visible = False
            self.job.start(lambda _emit, _cancelled: self._compute(params))
        return True

    def refresh(self) -> bool:
        """:meth:`update` with the sliders' current values (after a parameter was typed)."""
        return self.update(self.omega.value, self.mu.value, self.ball_damping.value)

    def load_preset(self, name: str) -> None:
        """Start from preset ``name``: its values in every input (recomputes the page)."""
        try:
            base = load(name).params
            if not isinstance(base, FrictionParams) or base.balls != 2:
                raise ParameterError(f"preset '{name}' is not a two-ball friction preset")
        except AutobalancerError as exc:
            self._invalid(exc)
            return
        self.base = base
        self.omega.end = max(self.omega.end, base.omega)
        self.mu.end = max(self.mu.end, base.mu[0])
        self.ball_damping.end = max(self.ball_damping.end, base.ball_damping[0])
        self.reset_inputs()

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
        with hold():  # the browser receives the map and the summary in one message
            self.plot.show(result, equilibria, shown)  # new data, same figure: the zoom stays
            self.summary.object = summary_markdown(params, result, equilibria, rests)

    def _invalid(self, exc: AutobalancerError) -> None:
        kept = "" if self.result is None else " The map still shows the last valid values."
        self.alert.object = f"**Invalid input:** {exc}.{kept}"
        self.alert.visible = True

    def run_stick_slip(self) -> bool:
        """Simulate one stick-slip run at the current Ω, μ off the event loop (the button);
        False (alert shown) if the seed or t_end is invalid."""
        try:
            seed = _checked_int(self.seed.value, "seed", 0, 2**32 - 1)
            t_end = _checked_time(self.sim_t_end.value, "t_end", MAX_STICK_SLIP_T_END)
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.alert.visible = False
        params = self.params
        self.sim_job.start(
            lambda _emit, cancelled: self._stick_slip(params, seed, t_end, cancelled)
        )
        return True

    def _stick_slip(self, params: FrictionParams, seed: int, t_end: float, cancelled) -> tuple:
        result = cached_stick_slip(params, seed, t_end, cancelled)
        title = stick_slip_title(params, seed, result)
        return result, stick_slip_figure(
            result.trajectory, result.amplitude_without_abb, title=title
        )

    def _show_stick_slip(self, computed: tuple) -> None:
        self.sim_result, self.sim_plot.object = computed
        self.download_run.disabled = False

    def run_rests(self) -> bool:
        """Simulate runs from random initial states at the current parameters off the event
        loop (the button) and mark where they rest on the map; False (alert shown) if the
        number of runs is invalid."""
        try:
            runs = _checked_int(self.rest_runs.value, "random starts", 1, MAX_REST_RUNS)
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.alert.visible = False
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
        try:
            runs = _checked_int(self.runs.value, "runs", 1, MAX_STARTUP_RUNS)
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.alert.visible = False
        params = self.params
        self.startup_summary.object = (
            f"Simulating {2 * runs} start-ups (about {STARTUP_SECONDS_PER_RUN * runs:.0f} s) …"
        )
        self.startup_job.start(lambda _emit, cancelled: cached_startup(params, runs, cancelled))
        return True

    def _show_startup(self, comparison: StartupComparison) -> None:
        self.startup = comparison
        self.download_startup.disabled = False
        self.startup_plot.object = startup_figure(comparison)
        self.startup_summary.object = startup_markdown(comparison)

    def reset_inputs(self) -> None:
        """Put every input back to the preset value (recomputes the map)."""
        self.parameters.show(self.base)
        set_throttled(self.omega, self.base.omega)
        set_throttled(self.mu, self.base.mu[0])
        set_throttled(self.ball_damping, self.base.ball_damping[0])
        self.refresh()  # also when no slider moved (only typed parameters were reset)

    def template(self) -> pn.template.BootstrapTemplate:
        """The page: inputs in the sidebar; alert, map, results and help in the main area."""
        sidebar = [
            pn.pane.Markdown(
                "Two-ball balancer with dry friction. Drag a slider and release it, or type "
                "a value and press Enter, to recompute the map.",
                sizing_mode="stretch_width",
            ),
            self.preset,
            self.omega,
            self.mu,
            self.ball_damping,
            self.job.progress,
            self.parameters.card,
            self.reset,
            self.download_parameters,
            self.download_data,
        ]
        side = {"sizing_mode": "stretch_width", "min_width": 280}
        main = [
            pn.Column(
                self.alert,
                pn.Row(self.plot.pane, pn.Column(self.summary.view, self.help, **side)),
                pn.pane.Markdown("### Stick-slip time response"),
                self.sim_job.progress,
                pn.Row(
                    pn.Column(
                        self.seed,
                        self.sim_t_end,
                        self.simulate,
                        self.download_run,
                        pn.pane.Markdown("**Resting positions on the map**"),
                        self.rest_runs,
                        self.scatter,
                        self.rest_job.progress,
                        self.download_rests,
                        width=260,
                    ),
                    self.sim_plot,
                    pn.Column(self.sim_help, **side),
                ),
                pn.pane.Markdown("### Start-up: direct or staged (paper 001, Sec. 7)"),
                self.startup_job.progress,
                pn.Row(
                    pn.Column(self.runs, self.compare, self.download_startup, width=260),
                    self.startup_plot,
                    pn.Column(self.startup_summary, self.startup_help, **side),
                ),
                sizing_mode="stretch_width",
            )
        ]
        return pn.template.BootstrapTemplate(
            title="autobalancer",
            sidebar=sidebar,
            main=main,
            sidebar_width=340,
            busy_indicator=None,
        )


#: Largest simulated time of a stick-slip run, s, and most runs per start-up strategy.
MAX_STICK_SLIP_T_END = 10.0
MAX_STARTUP_RUNS = 32

#: Rough wall-clock time of one run of both start-ups on one core, s (for the message).
STARTUP_SECONDS_PER_RUN = 2.5

STICK_SLIP_HOW_TO_READ = """\
**How to read the run.** The table starts displaced and moving and the balls anywhere on \
their race, rolling (paper 001, Sec. 5). While a ball slides, friction brakes it; once the \
force that drives it along the race is smaller than μ times the normal force, it sticks and \
stays there. So the balls stop wherever that first happens inside the equilibrium set, not \
at the balancing position, and the whirl ends above the dashed line (no balancer) in some \
runs. In our model some runs keep one ball rolling backwards near the table's natural \
frequency and never come to rest (docs/friction-results.md). *Where do they come to \
rest?* simulates many random starts at once (6 s each) and marks every resting position \
on the map as a black dot: they fill the equilibrium set, not only its balancing corner.
"""

STARTUP_HOW_TO_READ = """\
**Start-up strategies.** Paper 001 (Sec. 7) suggests running up only to just above \
resonance, where the equilibrium set is small and lies around the balancing positions, \
letting the balls settle there, and then ramping slowly to the operating speed Ω while \
friction holds them. *Direct*: from rest to Ω in 1 s. *Staged*: to 1.1 ω_d in 1 s, 4 s \
dwell, 5 s ramp to Ω. Both run 3 s more at Ω, from the same random ball positions. The \
paper did not simulate this; in ours, at the paper's μ the slow balls are often captured \
in a rolling mode during the dwell, and the staged start did not balance better \
(docs/friction-results.md). Each run takes a few seconds to compute.
"""


class Finished:
    """Results of long computations by key, kept once complete (a cancelled computation
    raises or returns None and is not kept); beyond ``size`` the oldest goes. Shared by
    every session of the process, thread-safe."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._results: OrderedDict[Any, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Any) -> Any:
        """The result for ``key`` if complete, else None."""
        with self._lock:
            if key in self._results:
                self._results.move_to_end(key)
                return self._results[key]
        return None

    def put(self, key: Any, value: Any) -> Any:
        with self._lock:
            self._results[key] = value
            while len(self._results) > self.size:
                self._results.popitem(last=False)
        return value

    def compute(self, key: Any, work: Callable[[], Any]) -> Any:
        """The kept result for ``key``, or ``work()`` (kept when it returns)."""
        found = self.get(key)
        return found if found is not None else self.put(key, work())


#: Finished stick-slip runs by (parameters, seed, t_end) and start-up comparisons by
#: (parameters, runs).
STICK_SLIPS, STARTUPS = Finished(16), Finished(8)

#: Most random starts of one scatter of resting positions, and their simulated time, s.
MAX_REST_RUNS = 64
REST_T_END = 6.0

#: Finished scatters of resting positions by (parameters, runs).
RESTS = Finished(16)


def cached_rests(
    params: FrictionParams, runs: int, cancelled: Callable[[], bool] | None = None
) -> StickSlipResult:
    """Where ``runs`` stick-slip runs from random initial states (seed 0, paper 001, Sec. 5)
    come to rest within :data:`REST_T_END` s, kept once finished (``cancelled``: see
    :func:`~autobalancer.friction.simulation.simulate`)."""

    def work() -> StickSlipResult:
        q0, v0 = random_initial_conditions(params, runs, 0)
        return simulate(params, q0, v0, t_end=REST_T_END, cancelled=cancelled)

    return RESTS.compute((params, runs), work)


def cached_stick_slip(
    params: FrictionParams, seed: int, t_end: float, cancelled: Callable[[], bool] | None = None
) -> StickSlipResult:
    """:func:`stick_slip_run`, kept once finished; ``cancelled`` stops it (it raises
    :class:`~autobalancer.errors.Cancelled`)."""
    return STICK_SLIPS.compute(
        (params, seed, t_end), lambda: stick_slip_run(params, seed, t_end, cancelled=cancelled)
    )


def cached_startup(
    params: FrictionParams, runs: int, cancelled: Callable[[], bool] | None = None
) -> StartupComparison:
    """:func:`compare_startup` with ``runs`` runs per strategy (seed 0), kept once
    finished; ``cancelled`` stops it (it raises :class:`~autobalancer.errors.Cancelled`)."""
    return STARTUPS.compute(
        (params, runs), lambda: compare_startup(params, runs=runs, cancelled=cancelled)
    )


def _download(table: Callable[[], Table], filename: str, what: str) -> pn.widgets.FileDownload:
    """A CSV download of ``table()``, disabled until the section enables it (its data exist)."""
    return pn.widgets.FileDownload(
        callback=lambda: io.StringIO(write_csv(table())),
        filename=filename,
        label=f"Download the {what} (CSV)",
        disabled=True,
        sizing_mode="stretch_width",
    )


def _checked_int(value: int | None, name: str, low: int, high: int) -> int:
    if value is None or not low <= value <= high:
        raise ParameterError(f"{name} must be an integer from {low} to {high} (got {value!r})")
    return int(value)


def _checked_time(value: float | None, name: str, high: float) -> float:
    if value is None or not (math.isfinite(value) and 0 < value <= high):
        raise ParameterError(f"{name} must be > 0 s and <= {high:g} s (got {value!r})")
    return float(value)


def startup_markdown(comparison: StartupComparison) -> str:
    """Settled fractions and resting whirl of both strategies as a Markdown table (µm)."""
    summary = comparison.to_dict()

    def um(value: float | None) -> str:
        return "–" if value is None else f"{value * UM_PER_M:.3g} µm"

    lines = [
        "| strategy | settled | median whirl | settled and worse than without |",
        "|:--|--:|--:|--:|",
    ]
    for name in ("direct", "staged"):
        row = summary[name]
        worse = row["fraction_settled_worse_than_without"]
        lines.append(
            f"| {name} | {100 * row['fraction_settled']:.0f} % | {um(row['median_amplitude'])} | "
            + ("–" if worse is None else f"{100 * worse:.0f} %")
            + " |"
        )
    lines.append(
        f"\nWithout balancer: {um(summary['amplitude_without_abb'])} at Ω = "
        f"{summary['omega_final']:.4g} rad/s; staged dwell at {summary['omega_settle']:.4g} rad/s."
    )
    return "\n".join(lines)


SHAFT_MAP_HOW_TO_READ = """\
**How to read the map.** The same largest real part of the eigenvalues, now over the \
shaft speed ω and the fluid drag D on each ball: blue points are stable, red unstable, grey \
where no balanced state exists (below the first critical speed). The star is the current \
(ω, D). Without drag (D = 0) the balls never settle in the balancing position (paper 000, \
Fig. 5b); the stable region lies above the critical speeds and needs a drag above a \
threshold that falls as the speed grows. Our model agrees (docs/shaft-model.md).
"""

RESPONSE_HOW_TO_READ = """\
**How to read the time responses.** The shaft starts nearly straight (Table 2 of paper \
000) and runs up at the constant speed ω from the first instant. Solid lines are the whirl \
radii at the left support (rs1), at balancer 1 (rb1) and at the unbalance (rim1) with the \
balls, dashed lines the same rotor without balls. The lower plot shows where the balls go, \
measured from the unbalance. When the balanced state is stable the balls move to the side \
opposite the unbalance and the solid lines shrink well below the dashed ones; the target \
function rs1² + rb1² + rim1² at the end compares both runs in one number.
"""

RESPONSE_PROMPT = (
    "Press **Run the time responses** to integrate the equations of motion from rest, with "
    "and without balls; the curves grow while they are computed and follow every later "
    "change of the inputs."
)

SHAFT_HOW_TO_READ = """\
**How to read the diagram.** The curve is the largest real part of the eigenvalues of the \
balanced state of the flexible shaft, linearised, against the drive speed: below the \
zero line small disturbances die out and the balls settle where they balance the rotor; \
above it they grow. The dotted line is the first natural frequency; below it balancing \
is impossible, and in our model the balanced state becomes stable only above the second \
(rocking) critical speed. Without fluid drag D the balanced state is never stable. The \
closer the balancers sit to the unbalance (at mid-span), the less the shaft whirls when \
balanced, as long as each balancer's balls can still supply the correction its station \
needs: where they cannot (with one balancer far from the other), there is no balanced \
state, and the summary says why and where the balls come to rest instead.
"""

#: Speeds of the shaft's stability diagram, rad/s: (start, stop, count).
SHAFT_SPEEDS = (10.0, 330.0, 161)

#: The (ω, D) stability map uses every SHAFT_MAP_STEP-th of those speeds (41, 8 rad/s
#: apart) and the ball drags SHAFT_MAP_DAMPINGS (start, stop, count; N m s).
SHAFT_MAP_STEP = 4
SHAFT_MAP_DAMPINGS = (0.0, 10.0, 40)

#: Simulated time of the time responses: default and largest value, s.
DEFAULT_T_END = 2.0
MAX_T_END = 20.0

#: Wall-clock time between two updates of the streamed time responses, s.
EMIT_INTERVAL = 0.25

#: Rows the streamed time responses keep (t_end / h + 1 at MAX_T_END and h = 1 ms).
BUFFER_ROWS = 20001

#: Linearised balanced branches over SHAFT_SPEEDS by parameters (with the preset's ω and D:
#: the branch starts at the preset's speed and does not depend on D), their (ω, D) maps by
#: the same key, and stability diagrams by parameters with the preset's ω.
BRANCHES, STABILITY_MAPS, SWEEPS = Finished(16), Finished(16), Finished(64)


#: Every how many of :data:`SHAFT_SPEEDS` the quick diagram of a new balancer position is
#: computed at (41 of the 161 speeds: a fast first look; the full diagram follows).
QUICK_STEP = 4

#: Seconds a quick diagram of a new balancer position stays before the full branch is
#: computed (unless the inputs change again meanwhile).
REFINE_AFTER = 0.5


def cached_branch(
    key: ShaftParams, cancelled: Callable[[], bool] | None = None
) -> LinearisedBranch:
    """:func:`linearised_branch` of ``key`` over :data:`SHAFT_SPEEDS`, kept (0.1 s to
    seconds); raises :class:`~autobalancer.errors.Cancelled` if ``cancelled()`` turns true
    (then nothing is kept)."""
    return BRANCHES.compute(
        key, lambda: linearised_branch(key, np.linspace(*SHAFT_SPEEDS), cancelled=cancelled)
    )


def _branch_key(params: ShaftParams, base: ShaftParams) -> ShaftParams:
    return params.replace(omega=base.omega, ball_damping=base.ball_damping)


@lru_cache(maxsize=64)
def first_natural_frequency(params: ShaftParams) -> float:
    """ω₁ at rest, rad/s (independent of ω and D)."""
    return float(natural_frequencies(params)[0])


#: Balanced states by parameters, each as a pair (the state or None, and where there is
#: none, all the equilibria found with the reason).
BALANCED = Finished(64)


def balanced_state(
    params: ShaftParams, branch: LinearisedBranch, search: bool = True
) -> tuple[ShaftEquilibrium | None, EquilibriumSet | None] | None:
    """The balanced state at ``params.omega`` and, where there is none, every equilibrium
    :func:`find_equilibria` finds (with why none is balanced), kept: Newton's method from
    ``branch`` (the same branch the diagrams show; a few ms), else the search of
    :func:`balanced_equilibrium` and :func:`find_equilibria` (0.1 s to seconds) unless
    ``search`` is False (then None if Newton's method did not reach it)."""
    kept = BALANCED.get(params)
    if kept is not None:
        return kept
    found = balanced_equilibrium(params, branch.state_at(params.omega), search=search)
    if found is not None:
        return BALANCED.put(params, (found, None))
    if not search:
        return None
    try:
        others = find_equilibria(params)
    except ConvergenceError as exc:
        others = EquilibriumSet([], str(exc))
    return BALANCED.put(params, (None, others))


class ShaftSection:
    """The flexible-shaft part of the page: stability diagram and map, the balanced state and
    the time responses with and without balls.

    Attributes
    ----------
    omega, damping, z1, z2 : PromptFloatSlider
        Inputs (ω rad/s, D N m s, balancer positions m); the results follow ``value_throttled``.
    t_end : pn.widgets.FloatInput
        Simulated time of the responses, s (0 < t_end <= :data:`MAX_T_END`).
    run : pn.widgets.Button
        Starts the time responses (:meth:`run_responses`); they are not computed for every
        visitor of the page, only on request (or shown at once from the cache).
    plot, map_plot : LiveStability, LiveStabilityMap
        max Re λ against ω, and over (ω, D) with the current point starred; patched in
        place (a new ω or D with a known branch: in the input's callback).
    download_parameters, download_data, download_map, download_responses
        TOML of the parameters and CSV of the diagram, the (ω, D) map and the responses.
    whirl_plot, angle_plot : pn.pane.HoloViews
        The time responses; they grow while :attr:`response_job` streams them.
    job, response_job : Job
        The stability computations and the time responses, each off the event loop.
    """

    def __init__(self, preset: str = "flexible-shaft", t_end: float = DEFAULT_T_END) -> None:
        base = load(preset).params
        if not isinstance(base, ShaftParams):
            raise ParameterError(
                f"the shaft section needs a flexible-shaft preset (got '{preset}')"
            )
        self.base: ShaftParams = base
        self.params: ShaftParams = base
        self.preset = pn.widgets.Select(
            **label("preset"),
            options=preset_names("flexible-shaft", lambda p: p.balancers == 2),
            value=preset,
            sizing_mode="stretch_width",
        )
        self.preset.param.watch(lambda event: self.load_preset(event.new), "value")
        self.parameters = ParameterPanel(
            base,
            exclude={"omega", "ball_damping", "balancer_z"},
            fixed={"balancers", "balls_per_balancer", "unbalances"},
            on_change=self.refresh,
        )
        self.reset = pn.widgets.Button(**label("Reset to preset"))
        self.reset.on_click(lambda _event: self.reset_inputs())
        self.omega = PromptFloatSlider(
            **label("ω, shaft speed (rad/s)"),
            start=10.0,
            end=330.0,
            step=1.0,
            value=base.omega,
            sizing_mode="stretch_width",
            css_classes=["shaft-speed"],
        )
        self.damping = PromptFloatSlider(
            **label("D, fluid drag per ball (N m s)"),
            start=0.0,
            end=10.0,
            step=0.1,
            value=base.ball_damping[0],
            sizing_mode="stretch_width",
            css_classes=["shaft-drag"],
        )
        self.z1 = PromptFloatSlider(
            **label("z_b1, balancer 1 position (m)"),
            start=0.0,
            end=base.shaft_length,
            step=0.05,
            value=base.balancer_z[0],
            sizing_mode="stretch_width",
            css_classes=["shaft-z1"],
        )
        self.z2 = PromptFloatSlider(
            **label("z_b2, balancer 2 position (m)"),
            start=0.0,
            end=base.shaft_length,
            step=0.05,
            value=base.balancer_z[-1],
            sizing_mode="stretch_width",
            css_classes=["shaft-z2"],
        )
        self.t_end = pn.widgets.FloatInput(
            **label(f"t_end, simulated time of the responses (s, at most {MAX_T_END:g})"),
            value=_checked_t_end(t_end),
            step=0.5,
            sizing_mode="stretch_width",
        )
        self.alert = pn.pane.Alert("", alert_type="danger", visible=False)
        self.plot = LiveStability(width=640, height=400)
        self.map_plot = LiveStabilityMap(width=720, height=500)
        self.summary = LiveMarkdown()
        self.help = pn.pane.Markdown(SHAFT_HOW_TO_READ, sizing_mode="stretch_width")
        self.map_help = pn.pane.Markdown(SHAFT_MAP_HOW_TO_READ, sizing_mode="stretch_width")
        self.response_help = pn.pane.Markdown(RESPONSE_HOW_TO_READ, sizing_mode="stretch_width")
        self.response_summary = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.download_parameters = pn.widgets.FileDownload(
            callback=lambda: io.StringIO(self.params.to_toml("dashboard: flexible shaft")),
            filename="shaft-parameters.toml",
            label="Download parameters (TOML)",
        )
        self.download_data = _download(
            lambda: self.sweep.columns(), "shaft-stability.csv", "diagram data"
        )
        self.download_map = _download(
            lambda: self.map_plot.result.columns(),
            "shaft-stability-map.csv",
            "(ω, D) map data",
        )
        self.download_responses = _download(
            lambda: self.response, "shaft-responses.csv", "time responses"
        )
        self.response: Table = {}
        self.buffer = hv.streams.Buffer(
            pd.DataFrame({k: np.zeros(0) for k in response_columns(base)}),
            length=BUFFER_ROWS,
            index=False,
        )
        self._shown_t_end = self.t_end.value
        self.whirl_plot = pn.pane.HoloViews(
            hv.DynamicMap(
                lambda data: _framewise(shaft_whirl_figure(data, self._shown_t_end)),
                streams=[self.buffer],
            ),
            linked_axes=False,
        )
        self.angle_plot = pn.pane.HoloViews(
            hv.DynamicMap(
                lambda data: _framewise(ball_angle_figure(data, self._shown_t_end)),
                streams=[self.buffer],
            ),
            linked_axes=False,
        )
        self.run = pn.widgets.Button(**label("Run the time responses"))
        self.run.on_click(lambda _event: self.run_responses())
        self.responses_on = False  # after the first run, new inputs restart the responses
        self.requested: ShaftParams = base  # the latest valid inputs
        self._shown_branch: LinearisedBranch | None = None  # the diagram's, last computed
        pn.bind(
            self.update,
            omega=self.omega.param.value_throttled,
            damping=self.damping.param.value_throttled,
            z1=self.z1.param.value_throttled,
            z2=self.z2.param.value_throttled,
            watch=True,
        )
        self.t_end.param.watch(lambda _event: self._restart_responses(), "value")
        self.job = Job(self._show_summary, self._invalid, self._show_diagrams)
        self.response_job = Job(self._response_done, self._invalid, self._response_partial)
        # Known results at once (with the section), else from a worker thread.
        self.refresh()
        cached = RESPONSES.get((base, self.t_end.value))
        if cached is None:
            self.response_summary.object = RESPONSE_PROMPT
        else:
            self._response_done(cached)

    def update(self, omega: float, damping: float, z1: float, z2: float) -> bool:
        """Check these inputs, then recompute the diagrams (and, once run, the time responses)
        off the event loop; False (and the alert shown) if an input is invalid."""
        try:
            base = self.parameters.apply(self.base)
            params = base.replace(omega=omega, ball_damping=damping, balancer_z=(z1, z2))
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.requested = params
        branch = BRANCHES.get(_branch_key(params, self.base))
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
        return True

    def refresh(self) -> bool:
        """:meth:`update` with the sliders' current values (after a parameter was typed)."""
        return self.update(self.omega.value, self.damping.value, self.z1.value, self.z2.value)

    def load_preset(self, name: str) -> None:
        """Start from preset ``name``: its values in every input (recomputes the section)."""
        try:
            base = load(name).params
            if not isinstance(base, ShaftParams) or base.balancers != 2:
                raise ParameterError(f"preset '{name}' is not a two-balancer shaft preset")
        except AutobalancerError as exc:
            self._invalid(exc)
            return
        self.base = base
        self.z1.end = self.z2.end = base.shaft_length
        self.reset_inputs()

    def reset_inputs(self) -> None:
        """Put every input back to the preset value (recomputes the section)."""
        self.parameters.show(self.base)
        set_throttled(self.omega, self.base.omega)
        set_throttled(self.damping, self.base.ball_damping[0])
        set_throttled(self.z1, self.base.balancer_z[0])
        set_throttled(self.z2, self.base.balancer_z[-1])
        self.refresh()  # also when no slider moved (only typed parameters were reset)

    def run_responses(self) -> bool:
        """Stream the time responses of the current inputs (the Run button); from now on a
        change of the inputs restarts them. False (alert shown) if t_end is invalid."""
        self.responses_on = True
        return self._restart_responses()

    def _restart_responses(self) -> bool:
        if not self.responses_on:
            return True
        try:
            t_end = _checked_t_end(self.t_end.value)
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.alert.visible = False
        self._start_response(self.requested, t_end)
        return True

    def _cached_diagrams(
        self, params: ShaftParams, branch: LinearisedBranch | None
    ) -> tuple | None:
        """The diagrams of ``params`` (see :meth:`_show_diagrams`) when their linearised
        ``branch`` (None: not kept) and (ω, D) map are kept (then a new speed costs nothing
        and a new drag D one batch of eigenvalues, 25 ms, here in the callback); else None."""
        key = _branch_key(params, self.base)
        stability = STABILITY_MAPS.get(key)
        if branch is None or stability is None:
            return None
        return params, self._sweep(params, branch), first_natural_frequency(key), stability

    def _sweep(self, params: ShaftParams, branch: LinearisedBranch) -> StabilitySweep:
        """The stability diagram's sweep of ``params`` on its (linearised) ``branch``."""
        key = params.replace(omega=self.base.omega)
        return SWEEPS.compute(key, lambda: branch.sweep(ShaftModel(params).ball_drag()))

    def _compute(
        self, params: ShaftParams, emit: Emit, shown: bool, cancelled: Callable[[], bool]
    ) -> tuple | None:
        """Unless ``shown``: the stability diagram, then the (ω, D) map, each emitted when
        ready; then the balanced state at the speed of ``params``. Returns the summary's
        inputs (None if superseded). Runs on a worker thread.

        A branch not kept yet is first followed without searching where it is lost
        (:func:`~autobalancer.shaft.equilibria.linearised_branch` with ``search=False``;
        the same states where found) and from the last branch shown (its state at the
        preset's speed starts Newton's method there instead of a search), at every
        :data:`QUICK_STEP`-th speed, and its diagram is emitted. The full branch (up to
        seconds more, where searches run) follows :data:`REFINE_AFTER` later unless
        superseded by then; a superseded one stops."""
        key = _branch_key(params, self.base)
        w1 = first_natural_frequency(key)
        if not shown and BRANCHES.get(key) is None:
            shown_branch = self._shown_branch  # the nearby parameters' branch, as a start
            start = None if shown_branch is None else shown_branch.state_at(key.omega)
            speeds = np.linspace(*SHAFT_SPEEDS)[::QUICK_STEP]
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
            sweep = self._sweep(params, branch)
            emit((params, sweep, w1, None), 0.3)
            stability = STABILITY_MAPS.compute(
                key,
                lambda: branch_stability_map(
                    branch.thinned(SHAFT_MAP_STEP), np.linspace(*SHAFT_MAP_DAMPINGS)
                ),
            )
            emit((params, sweep, w1, stability), 0.6)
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

    def _show_summary(self, computed: tuple) -> None:
        self.summary.object = shaft_summary(*computed)

    def _invalid(self, exc: AutobalancerError) -> None:
        self.alert.object = f"**Invalid input:** {exc}."
        self.alert.visible = True

    # -- time responses ----------------------------------------------------------------------

    def _start_response(self, params: ShaftParams, t_end: float) -> None:
        """Clear the response plots and stream the responses of ``params`` up to ``t_end`` s."""
        self.response = {}
        self.download_responses.disabled = True
        self._shown_t_end = t_end
        self.response_summary.object = f"Computing the time responses up to t = {t_end:g} s …"
        self.response_job.start(
            lambda emit, cancelled: _responses(params, t_end, emit, cancelled),
            prepare=self.buffer.clear,  # once nothing of an older run can arrive
        )

    def _response_partial(self, block: Table) -> None:
        self.buffer.send(pd.DataFrame(block))

    def _response_done(self, table: Table) -> None:
        if len(self.buffer.data) != len(table["t"]):  # from the cache: nothing was streamed
            self.buffer.clear()
            self.buffer.send(pd.DataFrame(table))
        self.response = table
        self.download_responses.disabled = False
        self.response_summary.object = response_summary(table)

    def panel(self) -> pn.Column:
        controls = pn.Column(
            self.preset,
            self.omega,
            self.damping,
            self.z1,
            self.z2,
            self.t_end,
            self.run,
            self.job.progress,
            self.parameters.card,
            self.reset,
            self.download_parameters,
            self.download_data,
            width=320,
        )
        # Side by side where the window is wide enough, else the text below the plot.
        text = {"min_width": 280, "max_width": 560, "sizing_mode": "stretch_width"}
        return pn.Column(
            pn.pane.Markdown("## Flexible shaft with two ball balancers (paper 000)"),
            self.alert,
            pn.Row(
                controls,
                pn.FlexBox(
                    self.plot.pane,
                    pn.Column(self.summary.view, self.help, **text),
                    sizing_mode="stretch_width",
                ),
                sizing_mode="stretch_width",
            ),
            pn.FlexBox(
                self.map_plot.pane,
                pn.Column(self.map_help, self.download_map, **text),
                sizing_mode="stretch_width",
            ),
            pn.pane.Markdown("### Time responses"),
            self.response_job.progress,
            pn.FlexBox(
                pn.Column(self.whirl_plot, self.angle_plot),
                pn.Column(
                    self.response_summary, self.download_responses, self.response_help, **text
                ),
                sizing_mode="stretch_width",
            ),
            sizing_mode="stretch_width",
        )


def _framewise(figure: hv.Overlay) -> hv.Overlay:
    """Axis ranges follow each update of a streamed figure (the curves grow into them)."""
    return figure.map(lambda curve: curve.opts(framewise=True), hv.Curve)


def _checked_t_end(t_end: float | None) -> float:
    return _checked_time(t_end, "t_end", MAX_T_END)


#: Finished time responses by (parameters, t_end).
RESPONSES = Finished(16)


def _responses(params: ShaftParams, t_end: float, emit, cancelled) -> Table | None:
    """The responses with and without balls (:func:`response_blocks`), emitted in blocks at
    most every :data:`EMIT_INTERVAL` s, and cached once complete (None when cancelled)."""
    cached = RESPONSES.get((params, t_end))
    if cached is not None:
        return cached
    blocks: list[Table] = []
    pending: list[Table] = []
    sent = time.monotonic()
    for block in response_blocks(params, t_end, cancelled=cancelled):
        blocks.append(block)
        pending.append(block)
        if time.monotonic() - sent >= EMIT_INTERVAL:
            emit(concat_tables(pending), float(block["t"][-1]) / t_end)
            pending, sent = [], time.monotonic()
    if cancelled() or not blocks:
        return None
    if pending:
        emit(concat_tables(pending), 1.0)
    return RESPONSES.put((params, t_end), concat_tables(blocks))


def response_summary(table: Table) -> str:
    """The end of the time responses as a Markdown table (mm, mm², deg)."""
    end = {k: float(np.asarray(v)[-1]) for k, v in table.items()}
    rows = [("at t", f"{end['t']:.3g} s")]
    for suffix, run in (("", "with balls"), ("_free", "without balls")):
        radii = ", ".join(f"{end[k + suffix] * 1e3:.3g}" for k in RESPONSE_STATIONS)
        rows.append((f"rs1, rb1, rim1 {run}", f"{radii} mm"))
        rows.append((f"target function {run}", f"{target_function_mm2(table, suffix):.4g} mm²"))
    angles = [k for k in table if k.startswith("phi")]
    rows.append(
        (
            "ball angles φ",
            ", ".join(f"{np.degrees(math.remainder(end[k], 2 * math.pi)):.0f}°" for k in angles),
        )
    )
    return "\n".join(
        ["| end of the run | value |", "|:--|--:|", *(f"| {n} | {v} |" for n, v in rows)]
    )


def shaft_summary(
    params: ShaftParams,
    balanced: ShaftEquilibrium | None,
    others: EquilibriumSet | None,
    w1: float,
) -> str:
    """The balanced state at the current speed as a Markdown table (mm, deg, rad/s); where
    there is none, why, and the stable state the rotor comes to instead (``others``)."""
    if balanced is None:
        reason = others.no_balance_reason if others is not None else None
        lines = [
            f"**No balanced state** at ω = {params.omega:.4g} rad/s (ω₁ = {w1:.4g} rad/s)"
            + (f": {reason}." if reason else ".")
        ]
        stable = [e for e in (others.equilibria if others is not None else []) if e.stable]
        if stable:
            lines.append(
                "\nInstead the balls come to rest where they do not balance; the stable state "
                "with the least whirl:\n"
            )
            lines.append(_state_table(stable[0], params, w1))
        else:
            lines.append("\nNo other state is stable either: the balls keep moving.")
        return "\n".join(lines)
    return _state_table(balanced, params, w1)


def _state_table(state: ShaftEquilibrium, params: ShaftParams, w1: float) -> str:
    """An equilibrium as a Markdown table: stability, whirl (mm), ball angles (deg)."""
    a = state.amplitudes
    angles = ", ".join(
        "/".join(f"{np.degrees(x):.0f}°" for x in balancer) for balancer in state.ball_angles
    )
    rows = [
        (f"{state.kind} state", "stable" if state.stable else "unstable"),
        ("largest growth rate (max Re λ)", f"{state.max_real_eigenvalue:.3g} 1/s"),
        (
            "whirl at support 1, balancer 1, unbalance 1",
            f"{a['rs1'] * 1e3:.3g}, {a['rb1'] * 1e3:.3g}, {a['rim1'] * 1e3:.3g} mm",
        ),
        ("target function", f"{state.target_function_mm2:.4g} mm²"),
        ("ball angles (from the unbalance)", angles),
        ("first natural frequency ω₁", f"{w1:.4g} rad/s (ω/ω₁ = {params.omega / w1:.3g})"),
    ]
    table = ["| result | value |", "|:--|--:|", *(f"| {n} | {v} |" for n, v in rows)]
    if state.warning:
        table.append(f"\n*Note:* {state.warning}.")
    return "\n".join(table)


def summary_markdown(
    params: FrictionParams,
    result: EquilibriumSetMap,
    equilibria: tuple[ViscousEquilibrium, ...],
    rests: StickSlipResult | None = None,
) -> str:
    """The scalar results as a Markdown table (percentages, µm, rad/s), with where the
    random starts ``rests`` came to rest when given."""
    stable = sum(1 for e in equilibria if e.stable)
    unstable = len(equilibria) - stable
    ratio = result.omega / result.omega_d if result.omega_d > 0 else float("nan")
    damping = ", ".join(f"{c:.3g}" for c in sorted(set(params.ball_damping)))
    rows = [
        ("in the equilibrium set", f"{100 * result.fraction_in_set:.1f} % of the plane"),
        (
            "in the set and worse than without balancer",
            f"{100 * result.fraction_worse_than_without:.1f} % of the plane",
        ),
        ("amplitude without balancer a₀", f"{result.amplitude_without_abb * UM_PER_M:.3g} µm"),
        ("damped eigenfrequency ω_d", f"{result.omega_d:.4g} rad/s (Ω/ω_d = {ratio:.3g})"),
        (
            "viscous equilibria",
            f"{stable} stable, {unstable} unstable (c = {damping} N m s)",
        ),
    ]
    if rests is not None:
        settled = int(rests.settled.sum())
        worse = int(np.sum(rests.amplitude[rests.settled] > result.amplitude_without_abb))
        rows.append(
            (
                "random starts (black dots)",
                f"{settled} of {rests.settled.size} at rest within {rests.t_end:g} s, "
                f"{worse} of them worse than without balancer",
            )
        )
    lines = ["| result | value |", "|:--|--:|"]
    lines += [f"| {name} | {value} |" for name, value in rows]
    return "\n".join(lines)


def create_app(preset: str = DEFAULT_PRESET, grid: int = DEFAULT_GRID) -> BaseTemplate:
    """Build the dashboard page for one session (a :class:`pn.template.BootstrapTemplate`
    with a tab per paper; ``preset`` and ``grid`` are the dry-friction section's).

    A Panel template is servable but not a :class:`pn.viewable.Viewable`; hence the
    return type :class:`panel.template.base.BaseTemplate`.
    """
    page = Dashboard(preset, grid).template()
    friction = page.main.objects[0]
    # One tab per paper. Only the open tab is in the browser's document (dynamic): every
    # update of a plot makes Bokeh re-index the whole document, so a smaller one is faster.
    # The shaft's section is built when its tab is first opened (a lighter first page).
    shaft = pn.Column(sizing_mode="stretch_width")
    tabs = pn.Tabs(
        ("Dry friction (paper 001)", friction),
        ("Flexible shaft (paper 000)", shaft),
        dynamic=True,
        sizing_mode="stretch_width",
    )

    def open_shaft(event: param.parameterized.Event) -> None:
        if event.new == 1 and not shaft.objects:
            with pn.config.set(design=None):  # the page's design, not one of its own
                section = ShaftSection().panel()
            shaft.objects = [section]

    tabs.param.watch(open_shaft, "active")
    page.main[0] = tabs
    return page
