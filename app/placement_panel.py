"""The shaft tab's placement design: where to put two balancers for an unbalance whose
position and mass are known only within ranges
(:func:`~autobalancer.shaft.placement.design_placement`), computed on a worker thread with
its progress and drawn by the view's figure
(:func:`~autobalancer.views.figures.placement_figure`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import panel as pn

from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.placement import PlacementDesign, UnbalanceRange, design_placement
from autobalancer.views.figures import placement_figure, placement_title

from .background import Job
from .section import checked_int, help_text
from .widgets import (
    PLOT_WIDTH,
    TEXT_BESIDE,
    WRAPPED_LABEL,
    csv_download,
    flex_item,
    label,
    page_title,
    stretched_figure,
)

__all__ = ["DEFAULT_CASES", "DEFAULT_POSITIONS", "MAX_CASES", "MAX_POSITIONS", "PlacementPanel"]

#: Positions tried per balancer (the default, and the most: 25 positions are 325 placements
#: of identical balancers, about 5 s per case on one core).
DEFAULT_POSITIONS, MAX_POSITIONS = 13, 25
#: Unbalance cases (the default, and the most).
DEFAULT_CASES, MAX_CASES = 4, 12


class PlacementPanel:
    """Inputs, button, progress, figure, summary and CSV of the placement design.

    ``params()`` gives the section's current parameters (ShaftParams). The unbalance's
    position and mass ranges start at the rotor's first unbalance, widened by the user.
    """

    def __init__(self, params: Callable[[], ShaftParams]) -> None:
        self.params = params
        wrapped = {"sizing_mode": "stretch_width", "stylesheets": [WRAPPED_LABEL]}
        self.z_range = pn.widgets.RangeSlider(
            **label("unbalance position range (m)"), format="0.00", **wrapped
        )
        self.mass_range = pn.widgets.RangeSlider(
            **label("unbalance mass range (kg)"), format="0.000", **wrapped
        )
        self.reset(params())
        self.cases = pn.widgets.IntInput(
            **label(f"unbalance cases (1 to {MAX_CASES}; the range's ends first)"),
            value=DEFAULT_CASES,
            **wrapped,
        )
        self.positions = pn.widgets.IntInput(
            **label(f"positions tried per balancer (5 to {MAX_POSITIONS})"),
            value=DEFAULT_POSITIONS,
            **wrapped,
        )
        self.button = pn.widgets.Button(**label("Find where to put the two balancers"))
        self.button.on_click(lambda _event: self.run())
        self.alert = pn.pane.Alert("", alert_type="danger", visible=False, **wrapped)
        self.plot = pn.pane.HoloViews(
            None,
            linked_axes=False,
            sizing_mode="stretch_width",
            styles=flex_item(420),
            **PLOT_WIDTH,
        )
        self.summary = pn.pane.Markdown("", sizing_mode="stretch_width")
        self.help = pn.pane.Markdown(help_text("shaft-placement"), sizing_mode="stretch_width")
        self.result: PlacementDesign | None = None
        self.download = csv_download(
            lambda: self.result.columns(), "shaft-placement.csv", "placement map"
        )
        self.job = Job(self._show, self._invalid, title="Placement design", measured=True)

    def reset(self, params: ShaftParams) -> None:
        """The ranges of a new rotor: over its length and up to twice its first unbalance's
        mass, both starting at that unbalance (known)."""
        length = params.shaft_length
        z0 = params.unbalance_z[0] if params.unbalances else 0.5 * length
        m0 = params.unbalance_mass[0] if params.unbalances else 0.0
        top = 2 * m0 if m0 > 0 else 1.0
        self.z_range.param.update(start=0.0, end=length, value=(z0, z0), step=length / 100)
        self.mass_range.param.update(start=0.0, end=top, value=(m0, m0), step=top / 100)

    def _request(self) -> tuple[ShaftParams, dict]:
        """The parameters and the design's options of the inputs, checked."""
        params = self.params()
        if params.balancers != 2:
            raise ParameterError(
                f"the placement map is for two balancers (this rotor has {params.balancers}: "
                "set balancers = 2 in the model parameters)"
            )
        cases = checked_int(self.cases.value, "unbalance cases", 1, MAX_CASES)
        count = checked_int(self.positions.value, "positions per balancer", 5, MAX_POSITIONS)
        lo, hi = min(params.support_z), max(params.support_z)
        z_grid = np.linspace(lo, hi, count + 2)[1:-1]
        unknown = UnbalanceRange(
            z=tuple(float(v) for v in self.z_range.value),
            mass=tuple(float(v) for v in self.mass_range.value),
            cases=cases,
        )
        return params, {"z_grid": z_grid, "unbalances": unknown}

    def run(self) -> bool:
        """Start the design on a worker thread (the button); False, with the message beside
        the inputs, if they are invalid."""
        try:
            params, options = self._request()
        except AutobalancerError as exc:
            self._invalid(exc)
            return False
        self.alert.visible = False
        self.summary.object = "Solving the balanced state of every placement and case …"

        def work(emit, cancelled) -> tuple[PlacementDesign, object]:
            result = design_placement(
                params, **options, progress=lambda f: emit(None, f), cancelled=cancelled
            )
            figure = placement_figure(result, width=720, height=560)
            title = page_title(placement_title(result))
            return result, stretched_figure(figure.opts(title=title, backend="bokeh"))

        self.job.start(work)
        return True

    def _show(self, computed: tuple) -> None:
        self.result, self.plot.object = computed
        self.download.disabled = False
        self.summary.object = placement_markdown(self.result)

    def _invalid(self, exc: AutobalancerError) -> None:
        self.alert.object = f"**Cannot design the placement:** {exc}."
        self.alert.visible = True
        self.summary.object = ""

    def view(self) -> pn.viewable.Viewable:
        """The block of the shaft tab: inputs beside the explanation, then the figure."""
        inputs = pn.Column(
            self.z_range,
            self.mass_range,
            self.cases,
            self.positions,
            self.button,
            self.alert,
            width=320,
            styles={"flex": "0 0 auto"},
        )
        return pn.Column(
            pn.pane.Markdown("### Where to put the balancers"),
            pn.FlexBox(inputs, pn.Column(self.help, **TEXT_BESIDE), sizing_mode="stretch_width"),
            self.job.view,
            pn.FlexBox(
                self.plot,
                pn.Column(self.summary, self.download, **TEXT_BESIDE),
                sizing_mode="stretch_width",
            ),
            sizing_mode="stretch_width",
        )


def placement_markdown(result: PlacementDesign) -> str:
    """The summary of a design: the best placement and its target functions against the
    rotor's without balls (mm²), and how many placements were feasible."""
    status = np.asarray(result.status)
    feasible = int((status == 0).sum())
    cases = len(result.cases)
    lines = [
        f"**{feasible} of {status.size} placements feasible** over {cases} unbalance "
        f"case{'s' if cases != 1 else ''} "
        f"(balanced state found and stable at ω = {result.operating_speed:.4g} rad/s)."
    ]
    if np.isfinite(result.best_z).all():
        lines.append(
            f"Best: **z_b1 = {result.best_z[0]:.3g} m, z_b2 = {result.best_z[1]:.3g} m**, "
            f"worst target function {result.best_worst:.4g} mm² (without balls "
            f"{result.without_balls_worst:.4g} mm²), mean {result.best_expected:.4g} mm² "
            f"(without balls {result.without_balls_expected:.4g} mm²)."
        )
    else:
        lines.append(
            "No placement balances every case stably: narrow the unbalance's range, lighten "
            "it, or give the balls more drag or mass."
        )
    return "\n\n".join(lines)
