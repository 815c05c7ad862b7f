"""Figures made from results: the one definition of every plot.

:mod:`.figures` holds the HoloViews figures (styled for Bokeh: the page and HTML; and for
matplotlib: PNG and SVG without a browser). :func:`figure` gives the figure of any
:class:`~autobalancer.results.Result` that has one (what ``result.plot()`` returns);
:func:`render` (:mod:`.files`) writes a figure to a file at the size asked for. This
package imports HoloViews (and so Panel); the solvers never import it: :meth:`Result.plot`
imports it when called.
"""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display needed; must precede pyplot (imported by HoloViews)
matplotlib.rcParams["svg.fonttype"] = "none"  # SVG text stays searchable text

from autobalancer.errors import ParameterError  # noqa: E402
from autobalancer.results import Result  # noqa: E402

from .files import DPI, FORMATS, render  # noqa: E402

__all__ = ["DPI", "FORMATS", "figure", "render"]


def figure(result: Result, **options: Any):
    """The figure of ``result`` (``options``: the figure function's keyword options, e.g.
    ``width``). Raises :class:`~autobalancer.errors.ParameterError` for a result that has
    no figure."""
    from autobalancer.friction.basins import BasinMap
    from autobalancer.friction.equilibrium_set import EquilibriumSetMap, SetFractionSweep
    from autobalancer.friction.simulation import StickSlipResult
    from autobalancer.friction.startup import StartupComparison
    from autobalancer.shaft.branch import StabilityMap, StabilitySweep
    from autobalancer.shaft.campbell_diagram import CampbellDiagram
    from autobalancer.shaft.forced_response import UnbalanceResponse
    from autobalancer.shaft.friction_set import ShaftFrictionSet
    from autobalancer.shaft.placement import PlacementDesign
    from autobalancer.shaft.response import ResponsePair, ShaftResponse
    from autobalancer.shaft.shapes import DeflectedShape, ModeShapes

    from . import figures

    if isinstance(result, EquilibriumSetMap):
        return figures.equilibrium_set_figure(result, **options)
    if isinstance(result, BasinMap):
        return figures.basin_map_figure(result, **options)
    if isinstance(result, SetFractionSweep):
        return figures.set_fraction_figure(result, **options)
    if isinstance(result, StabilitySweep):
        return figures.stability_figure(
            result, result.natural_frequency, result.operating_speed, **options
        )
    if isinstance(result, StabilityMap):
        return figures.stability_map_figure(
            result, result.operating_speed, result.operating_damping, **options
        )
    if isinstance(result, PlacementDesign):
        return figures.placement_figure(result, **options)
    if isinstance(result, ShaftFrictionSet):
        return figures.shaft_friction_set_figure(result, **options)
    if isinstance(result, CampbellDiagram):
        return figures.campbell_figure(result, **options)
    if isinstance(result, UnbalanceResponse):
        return figures.unbalance_response_figure(result, **options)
    if isinstance(result, ModeShapes):
        return figures.mode_shapes_figure(result, **options)
    if isinstance(result, DeflectedShape):
        return figures.deflected_shape_figure(result, **options)
    if isinstance(result, StartupComparison):
        return figures.startup_figure(result, **options)
    if isinstance(result, StickSlipResult) and result.trajectory is not None:
        options.setdefault("title", figures.stick_slip_title(result))
        return figures.stick_slip_figure(result.trajectory, result.amplitude_without_abb, **options)
    if isinstance(result, StickSlipResult):
        settled = result.settled
        return figures.resting_points(result.beta[settled], result.amplitude[settled])
    if isinstance(result, ResponsePair):
        return figures.shaft_response_figure(result.table, float(result.table["t"][-1]), **options)
    if isinstance(result, ShaftResponse):
        return figures.shaft_response_figure(
            result.columns(), float(result.t[-1]), runs=("",), **options
        )
    raise ParameterError(f"{type(result).__name__} has no figure yet; use to_frame() or save()")
