"""HoloViews figures of the dry-friction ball balancer, built from result objects.

Every function here is pure: it takes results of :mod:`autobalancer.friction` and returns
HoloViews elements styled for the Bokeh backend. Nothing here creates widgets or imports
Panel, so the same functions serve the dashboard and headless exporters
(``holoviews.save(figure, "map.html")``).

Units on the figures: angles in degrees, whirl amplitudes in micrometres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import holoviews as hv
import holoviews.plotting.bokeh  # registers the Bokeh backend that the styles target
import numpy as np
from holoviews.operation import contours

from autobalancer.friction.equilibrium_set import EquilibriumSetMap
from autobalancer.friction.viscous import ViscousEquilibrium

__all__ = [
    "AMPLITUDE",
    "BETA1",
    "BETA2",
    "equilibria_points",
    "equilibrium_set_figure",
    "format_mu",
    "no_balancer_contour",
]

#: Micrometres per metre.
UM_PER_M = 1e6

BETA1 = hv.Dimension("beta1", label="β₁, ball 1 from the unbalance", unit="deg", range=(0, 360))
BETA2 = hv.Dimension("beta2", label="β₂, ball 2 from the unbalance", unit="deg", range=(0, 360))
AMPLITUDE = hv.Dimension("amplitude", label="whirl amplitude a", unit="µm")
KIND = hv.Dimension("kind", label="equilibrium")

#: Marker colour of the viscous equilibria (stands out on viridis and on white).
MARKER_COLOR = "#e4003b"


def format_mu(mu: Sequence[float]) -> str:
    """μ for a title: one number when every ball has the same value, else a tuple."""
    values = tuple(float(v) for v in mu)
    if values and all(v == values[0] for v in values):
        return f"{values[0]:.4g}"
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def _amplitude_image(result: EquilibriumSetMap, masked: bool) -> hv.Image:
    """Whirl amplitude (µm) on the (β1, β2) grid; NaN outside the set when ``masked``.

    The masked image carries its colour range on the amplitude dimension: the amplitudes in
    the set, or of the whole plane when the set is empty (an all-NaN image has no range).
    """
    x = np.degrees(result.beta1)
    y = np.degrees(result.beta2)
    # hv.Image wants rows = y = beta2, columns = x = beta1; in_set is indexed [beta1, beta2].
    z = result.amplitude.T * UM_PER_M
    vdim = AMPLITUDE
    if masked:
        inside = result.in_set.T
        shown = z[inside] if inside.any() else z
        vdim = AMPLITUDE.clone(range=(float(shown.min()), float(shown.max())))
        z = np.where(inside, z, np.nan)
    return hv.Image((x, y, z), kdims=[BETA1, BETA2], vdims=[vdim])


def no_balancer_contour(result: EquilibriumSetMap) -> hv.Contours:
    """The line a(β1, β2) = a without balancer, over the whole plane (may be empty)."""
    level = result.amplitude_without_abb * UM_PER_M
    label = f"without balancer: a₀ = {level:.3g} µm"
    field = _amplitude_image(result, masked=False)
    low, high = field.range(AMPLITUDE)
    if not (math.isfinite(level) and low < level < high):
        return hv.Contours([], kdims=[BETA1, BETA2], vdims=[AMPLITUDE], label=label)
    lines = contours(field, levels=[level], filled=False)
    return lines.relabel(label)


def equilibria_points(equilibria: Iterable[ViscousEquilibrium], stable: bool) -> hv.Points:
    """Ball angles (deg) of the stable or the unstable viscous equilibria, as points."""
    rows = [
        (
            math.degrees(e.beta[0]) % 360.0,
            math.degrees(e.beta[1]) % 360.0,
            e.amplitude * UM_PER_M,
            e.kind,
        )
        for e in equilibria
        if len(e.beta) == 2 and bool(e.stable) == stable
    ]
    label = "viscous balancer: stable" if stable else "viscous balancer: unstable"
    return hv.Points(rows, kdims=[BETA1, BETA2], vdims=[AMPLITUDE, KIND], label=label)


def equilibrium_set_figure(
    result: EquilibriumSetMap,
    equilibria: Iterable[ViscousEquilibrium] | None = None,
    *,
    width: int = 680,
    height: int = 640,
) -> hv.Overlay:
    """Map of the equilibrium set over (β1, β2), coloured by whirl amplitude.

    Layers: the amplitude (µm) where both balls can rest under dry friction, blank (NaN)
    elsewhere; a dashed contour at the amplitude without balancer; and, when
    ``equilibria`` is given, the viscous equilibria (stable: filled star, unstable: open
    circle). The title gives Ω and μ. ``width`` and ``height`` (pixels) include the axes,
    colour bar and legend.
    """
    image = _amplitude_image(result, masked=True).opts(
        cmap="viridis",
        colorbar=True,
        clipping_colors={"NaN": "transparent"},
        tools=["hover"],
        width=width,
        height=height,
        xticks=list(range(0, 361, 60)),
        yticks=list(range(0, 361, 60)),
        backend="bokeh",
    )
    line = no_balancer_contour(result).opts(
        color="white", line_width=2.5, line_dash="dashed", backend="bokeh"
    )
    layers: list[hv.Element] = [image, line]
    if equilibria is not None:
        equilibria = list(equilibria)
        layers.append(
            equilibria_points(equilibria, stable=True).opts(
                marker="star",
                size=18,
                color=MARKER_COLOR,
                line_color="white",
                tools=["hover"],
                backend="bokeh",
            )
        )
        layers.append(
            equilibria_points(equilibria, stable=False).opts(
                marker="circle",
                size=12,
                fill_alpha=0.0,
                line_color=MARKER_COLOR,
                line_width=2.5,
                tools=["hover"],
                backend="bokeh",
            )
        )
    title = f"Equilibrium set at Ω = {result.omega:.4g} rad/s, μ = {format_mu(result.mu)}"
    return hv.Overlay(layers).opts(
        title=title,
        legend_position="bottom",
        show_legend=True,
        backend="bokeh",
    )
