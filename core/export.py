"""Headless export of the figures: PNG and SVG through matplotlib, HTML through Bokeh.

Every exportable plot is named in :data:`FIGURES`. Its :class:`FigureSpec` builds the
HoloViews object of :mod:`autobalancer.views.figures` and the data table behind it from a
parameter set and a few figure options (grid sizes, sweep ranges). :func:`export` writes
one figure and, next to it, the data as CSV (same stem, ``.csv``; SI units: rad, rad/s,
m, 1/s, N m s; booleans as 0/1, missing values as ``nan``). :func:`export_papers`
regenerates the figures of papers 000 and 001 that the package can compute so far, with an
``index.html`` that shows them with captions.

PNG and SVG need no browser (matplotlib's Agg backend; SVG keeps its text as text). HTML
files carry BokehJS inline, so they open offline. Sizes and resolutions are those of
:func:`autobalancer.views.files.render`: pixels at 100 dpi, a PNG's pixels size × dpi / 100.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import holoviews as hv
import numpy as np

from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.parameters import ParameterSet
from autobalancer.presets import DEFAULTS, load, shaft_drags, shaft_speeds, views
from autobalancer.results import Table, write_csv
from autobalancer.shaft.response import concat_tables
from autobalancer.views import FORMATS, figures
from autobalancer.views.files import DPI_LIMITS, SIZE_LIMITS, check_output, check_size, render

__all__ = [
    "DPI_LIMITS",
    "FIGURES",
    "FORMATS",
    "SIZE_LIMITS",
    "FigureSpec",
    "export",
    "export_papers",
]

#: The default views of each model (:func:`autobalancer.presets.views`).
FRICTION_VIEWS, SHAFT_VIEWS = views("friction"), views("flexible-shaft")


def map_speeds(omega: float | None = None) -> tuple[float, float, int]:
    """The speeds of the (ω, D) map: every ``map_speed_step``-th of the stability
    diagram's speeds (start, stop, count; rad/s), of a rotor operating at ``omega``
    (:func:`~autobalancer.presets.shaft_speeds`; None: the default preset's)."""
    start, stop, count = SHAFT_VIEWS["speeds"] if omega is None else shaft_speeds(omega)
    step = SHAFT_VIEWS["map_speed_step"]
    if (count - 1) % step:
        raise AutobalancerError(f"views: map_speed_step {step} must divide count - 1 = {count - 1}")
    return (start, stop, (count - 1) // step + 1)


Build = Callable[..., tuple[Any, Table]]


@dataclass(frozen=True)
class FigureSpec:
    """One exportable plot.

    ``build(params, **options)`` returns the HoloViews object and its data table (a dict of
    equal-length columns). ``model`` is the parameter model it needs (``"friction"`` or
    ``"flexible-shaft"``); ``options`` are the figure options with their defaults (an int,
    a float, or a ``(start, stop, count)`` range).
    """

    name: str
    model: str
    caption: str
    build: Build
    options: dict[str, Any] = field(default_factory=dict)


# -- builders --------------------------------------------------------------------------------


def _prefixed(table: Table, prefix: Mapping[str, float]) -> Table:
    """``table`` with a constant column in front for each item of ``prefix``."""
    n = len(next(iter(table.values())))
    return {**{key: np.full(n, value) for key, value in prefix.items()}, **table}


def _equilibrium_set(params, grid: int) -> tuple[Any, Table]:
    from autobalancer.friction.equilibrium_set import equilibrium_set_map
    from autobalancer.friction.viscous import viscous_equilibria

    result = equilibrium_set_map(params, grid)
    return figures.equilibrium_set_figure(result, viscous_equilibria(params)), result.columns()


def _set_layout(params, name: str, values: Sequence[float], grid: int) -> tuple[Any, Table]:
    from autobalancer.friction.equilibrium_set import equilibrium_set_map
    from autobalancer.friction.viscous import viscous_equilibria

    results, equilibria, tables = [], [], []
    for value in values:
        p = params.replace(**{name: float(value)})
        result = equilibrium_set_map(p, grid)
        results.append(result)
        equilibria.append(viscous_equilibria(p))
        tables.append(_prefixed(result.columns(), {name: float(value)}))
    table = {key: np.concatenate([t[key] for t in tables]) for key in tables[0]}
    cols = 2 if len(values) <= 4 else 3
    return figures.equilibrium_set_layout(results, equilibria, cols=cols), table


def _set_sweep(params, name: str, sweep: tuple[float, float, int], grid: int):
    from autobalancer.friction.equilibrium_set import set_fraction_sweep

    result = set_fraction_sweep(params, grid=grid, **{name: np.linspace(*sweep)})
    fixed = (
        f"μ = {figures.format_mu(params.mu)}"
        if name == "omega"
        else f"Ω = {params.omega:.4g} rad/s"
    )
    title = (
        "Equilibrium set against "
        + ("drive speed Ω" if name == "omega" else "friction μ")
        + f" ({fixed})"
    )
    return figures.set_fraction_figure(result, title=title), result.columns()


def _set_vs_omega(params, omega_range: tuple[float, float, int], grid: int):
    return _set_sweep(params, "omega", omega_range, grid)


def _set_vs_mu(params, mu_range: tuple[float, float, int], grid: int):
    return _set_sweep(params, "mu", mu_range, grid)


def _check_speeds(start: float, stop: float) -> None:
    if start <= 0 or stop <= 0:
        raise ParameterError(f"speeds must be > 0 rad/s (got {start:g}:{stop:g})")


def _shaft_stability(params, omega_range: tuple[float, float, int]) -> tuple[Any, Table]:
    from autobalancer.shaft.branch import stability_sweep

    _check_speeds(omega_range[0], omega_range[1])
    sweep = stability_sweep(params, np.linspace(*omega_range))
    figure = figures.stability_figure(sweep, sweep.natural_frequency, sweep.operating_speed)
    return figure, sweep.columns()


def _shaft_stability_map(
    params, omega_range: tuple[float, float, int], damping_range: tuple[float, float, int]
) -> tuple[Any, Table]:
    from autobalancer.shaft.branch import stability_map

    _check_speeds(omega_range[0], omega_range[1])
    if min(damping_range[0], damping_range[1]) < 0:
        raise ParameterError(f"ball drags must be >= 0 N m s (got {damping_range})")
    result = stability_map(params, np.linspace(*omega_range), np.linspace(*damping_range))
    figure = figures.stability_map_figure(result, result.operating_speed, result.operating_damping)
    return figure, result.columns()


def _shaft_friction_set(params, mu: float, grid: int) -> tuple[Any, Table]:
    from autobalancer.shaft.friction_set import friction_set_map

    result = friction_set_map(params, mu, grid=grid)
    return figures.shaft_friction_set_figure(result), result.columns()


def _placement(params, grid: int, cases: int, spread: float) -> tuple[Any, Table]:
    from autobalancer.shaft.placement import UnbalanceRange, design_placement

    if not 0 <= spread <= 1:
        raise ParameterError(f"spread must be from 0 to 1 (got {spread:g})")
    if grid < 2:
        raise ParameterError(f"grid must be at least 2 positions (got {grid})")
    lo, hi = min(params.support_z), max(params.support_z)
    centre = params.unbalance_z[0] if params.unbalances else 0.5 * (lo + hi)
    half = 0.5 * spread * (hi - lo)
    unknown = UnbalanceRange(z=(max(lo, centre - half), min(hi, centre + half)), cases=cases)
    result = design_placement(
        params, z_grid=np.linspace(lo, hi, grid + 2)[1:-1], unbalances=unknown
    )
    return figures.placement_figure(result), result.columns()


def _campbell(params, omega_range: tuple[float, float, int], modes: int) -> tuple[Any, Table]:
    from autobalancer.shaft.campbell_diagram import campbell

    _check_speeds(omega_range[0], omega_range[1])
    diagram = campbell(params, np.linspace(*omega_range), modes=modes)
    return figures.campbell_figure(diagram), diagram.columns()


def _unbalance_response(params, omega_range: tuple[float, float, int]) -> tuple[Any, Table]:
    from autobalancer.shaft.forced_response import unbalance_response

    _check_speeds(omega_range[0], omega_range[1])
    result = unbalance_response(params, np.linspace(*omega_range))
    return figures.unbalance_response_figure(result), result.columns()


def _mode_shapes(params, modes: int) -> tuple[Any, Table]:
    from autobalancer.shaft.shapes import mode_shapes

    result = mode_shapes(params, modes=modes)
    return figures.mode_shapes_figure(result), result.columns()


def _deflected_shape(params) -> tuple[Any, Table]:
    from autobalancer.shaft.shapes import deflected_shape

    result = deflected_shape(params)
    return figures.deflected_shape_figure(result), result.columns()


def _shaft_response(params, t_end: float) -> tuple[Any, Table]:
    from autobalancer.shaft.response import compare_responses

    pair = compare_responses(params, t_end)
    return pair.plot(), pair.columns()


def _resting_points(params, runs: int, seed: int, t_max: float, grid: int) -> tuple[Any, Table]:
    from autobalancer.friction.equilibrium_set import equilibrium_set_map
    from autobalancer.friction.simulation import random_runs

    if runs < 1 or not t_max > 0:
        raise ParameterError(f"runs must be >= 1 and t_max > 0 s (got {runs}, {t_max:g})")
    result = random_runs(params, runs, seed, t_max=t_max, workers=min(2, os.cpu_count() or 1))
    settled = result.settled
    base = figures.equilibrium_set_figure(equilibrium_set_map(params, grid))
    points = figures.resting_points(result.beta[settled], result.amplitude[settled])
    title = (
        f"Where {int(settled.sum())} of {runs} stick-slip runs came to rest within {t_max:g} s "
        f"(Ω = {params.omega:.4g} rad/s, μ = {figures.format_mu(params.mu)})"
    )
    figure = (
        (base * points)
        .opts(title=title, legend_position="bottom", backend="bokeh")
        .opts(
            title=title,
            legend_position="bottom",
            legend_cols=1,
            fig_inches=(6.8, 6.4),
            aspect="square",
            backend="matplotlib",
        )
    )
    return figure, result.columns()


def _basins(params, grid: int, t_max: float) -> tuple[Any, Table]:
    from autobalancer.friction.basins import basin_map
    from autobalancer.friction.equilibrium_set import equilibrium_set_map

    result = basin_map(params, grid, t_max=t_max, workers=min(2, os.cpu_count() or 1))
    outline = equilibrium_set_map(params, max(grid, FRICTION_VIEWS["grid"]))
    return figures.basin_map_figure(result, outline), result.columns()


def _stick_slip(params, seed: int = 1, t_max: float = 3.0) -> tuple[Any, Table]:
    from autobalancer.friction.simulation import random_runs

    result = random_runs(params, 1, seed, t_max=t_max, record=0, record_every=10)
    title = figures.stick_slip_title(result)
    figure = figures.stick_slip_figure(result.trajectory, result.amplitude_without_abb, title=title)
    return figure, result.trajectory.columns()


def _startup(
    params,
    runs: int = 8,
    seed: int = 0,
    spin_up: float = 1.0,
    dwell: float = 4.0,
    final_ramp: float = 5.0,
    settle_after: float = 3.0,
) -> tuple[Any, Table]:
    from autobalancer.friction.startup import compare_startup

    comparison = compare_startup(
        params,
        runs=runs,
        seed=seed,
        spin_up=spin_up,
        dwell=dwell,
        final_ramp=final_ramp,
        settle_after=settle_after,
    )
    return figures.startup_figure(comparison), comparison.columns()


FIGURES: dict[str, FigureSpec] = {
    spec.name: spec
    for spec in (
        FigureSpec(
            "equilibrium-set",
            "friction",
            "Equilibrium set of the dry-friction balancer over the ball angles (β1, β2), "
            "coloured by the whirl amplitude (µm); dashed: the amplitude without balancer; "
            "stars and circles: stable and unstable equilibria of the viscous balancer.",
            _equilibrium_set,
            {"grid": FRICTION_VIEWS["grid"]},
        ),
        FigureSpec(
            "set-vs-omega",
            "friction",
            "Fraction of the (β1, β2) plane in the equilibrium set, and in it with a larger "
            "whirl than without balancer, against the drive speed Ω (rad/s).",
            _set_vs_omega,
            {"omega_range": FRICTION_VIEWS["omega_sweep"], "grid": FRICTION_VIEWS["grid"]},
        ),
        FigureSpec(
            "set-vs-mu",
            "friction",
            "Fraction of the (β1, β2) plane in the equilibrium set, and in it with a larger "
            "whirl than without balancer, against the friction coefficient μ.",
            _set_vs_mu,
            {"mu_range": FRICTION_VIEWS["mu_sweep"], "grid": FRICTION_VIEWS["grid"]},
        ),
        FigureSpec(
            "resting-points",
            "friction",
            "Resting points of stick-slip runs from random initial conditions (paper 001, "
            "Sec. 5) on the equilibrium set.",
            _resting_points,
            {"runs": 64, "seed": 1, "t_max": 6.0, "grid": FRICTION_VIEWS["grid"]},
        ),
        FigureSpec(
            "friction-basins",
            "friction",
            "Basins of attraction: where the balls come to rest from every initial ball "
            "angle (β1(0), β2(0)) (deg), the table starting at rest at the origin and the "
            "balls at rest on the rotor: at rest with a whirl no larger than without "
            "balancer, larger, or not at rest at the cap; and the settle time (s). Black: "
            "the boundary of the equilibrium set.",
            _basins,
            {"grid": 32, "t_max": 120.0},
        ),
        FigureSpec(
            "stick-slip",
            "friction",
            "One stick-slip run (paper 001, Sec. 5) from a random initial state: whirl "
            "amplitude (µm; dashed: without balancer) and ball angles (deg) over time (s).",
            _stick_slip,
            {"seed": 1, "t_max": 3.0},
        ),
        FigureSpec(
            "startup",
            "friction",
            "Start-up strategies of paper 001, Sec. 7: drive speed of the direct and the "
            "staged run-up (rad/s over s) and the resting whirl (µm) of every run.",
            _startup,
            {
                "runs": 8,
                "seed": 0,
                "spin_up": 1.0,
                "dwell": 4.0,
                "final_ramp": 5.0,
                "settle_after": 3.0,
            },
        ),
        FigureSpec(
            "shaft-stability",
            "flexible-shaft",
            "Largest real part of the eigenvalues (1/s) of the balanced state against the "
            "drive speed ω (rad/s); stable below the zero line. Dotted: first natural "
            "frequency at rest without balls; dashed: the preset's speed.",
            _shaft_stability,
            {"omega_range": SHAFT_VIEWS["speeds"]},
        ),
        FigureSpec(
            "shaft-stability-map",
            "flexible-shaft",
            "Largest real part of the eigenvalues (1/s) of the balanced state over the drive "
            "speed ω (rad/s) and the ball drag D (N m s, every balancer); blue: stable, red: "
            "unstable, grey: no balanced state. Star: the preset's point.",
            _shaft_stability_map,
            {"omega_range": map_speeds(), "damping_range": SHAFT_VIEWS["map_dampings"]},
        ),
        FigureSpec(
            "shaft-friction-set",
            "flexible-shaft",
            "Where Coulomb friction (coefficient μ) holds the two balls of the shaft's first "
            "balancer at rest, over their angles from the unbalance (deg), the other "
            "balancers' balls spread evenly: the target function rs1² + rb1² + rim1² (mm²) "
            "in the set, blank where a ball slips; dashed: the target function without balls.",
            _shaft_friction_set,
            {"mu": 0.05, "grid": 128},
        ),
        FigureSpec(
            "shaft-placement",
            "flexible-shaft",
            "Where to put the two balancers: the worst target function rs1² + rb1² + rim1² "
            "(mm²) over the unbalance cases against the positions z_b1 and z_b2 of the two "
            "balancers (m), for the preset's unbalance (spread > 0: its position unknown over "
            "that fraction of the span); grey: infeasible (no balanced state, or unstable); "
            "star: the best placement.",
            _placement,
            {"grid": 19, "cases": 4, "spread": 0.0},
        ),
        FigureSpec(
            "campbell",
            "flexible-shaft",
            "Campbell diagram: the natural frequencies (rad/s) of the rotor with the balls "
            "locked at their rest positions against the drive speed ω (rad/s), each mode "
            "followed by its shape (modal assurance criterion); forward whirl solid, "
            "backward dashed; circles where a forward mode meets the dotted line "
            "frequency = speed (critical speeds).",
            _campbell,
            {"omega_range": SHAFT_VIEWS["speeds"], "modes": 8},
        ),
        FigureSpec(
            "unbalance-response",
            "flexible-shaft",
            "Unbalance response of the rotor without balls: the steady whirl radius (mm) of "
            "every station against the drive speed ω (rad/s); its peaks are the critical "
            "speeds. Hover for the phase of the whirl from unbalance angle 0 (deg).",
            _unbalance_response,
            {"omega_range": SHAFT_VIEWS["speeds"]},
        ),
        FigureSpec(
            "mode-shapes",
            "flexible-shaft",
            "The lowest modes of the rotor at the preset's speed, balls locked at their rest "
            "positions: each mode's deflection along the shaft (1 where it is largest) "
            "against the position z (m), with its whirl frequency (rad/s); backward modes "
            "dashed; the supports, balancers and unbalances marked on the axis.",
            _mode_shapes,
            {"modes": 4},
        ),
        FigureSpec(
            "deflected-shape",
            "flexible-shaft",
            "The radius (mm) at which the shaft whirls at every position z (m) at the "
            "preset's speed: with the balls at the state they rest at (solid) and without "
            "balls (dashed); the supports, balancers and unbalances marked on the axis.",
            _deflected_shape,
            {},
        ),
        FigureSpec(
            "shaft-response",
            "flexible-shaft",
            "Time response of the flexible shaft from the initial state of paper 000, Table 2: "
            "whirl radii rs1, rb1, rim1 (mm) with balls (solid) and without (dashed), and the "
            "ball angles φ (deg, from the unbalance) over time t (s).",
            _shaft_response,
            {"t_end": SHAFT_VIEWS["t_end"]},
        ),
    )
}


# -- options, parameters, writing ------------------------------------------------------------


def parse_option(spec: FigureSpec, key: str, text: str) -> Any:
    """A figure option from text: an int, a float, or START:STOP:COUNT for a range."""
    default = spec.options[key]
    try:
        if isinstance(default, tuple):
            start, stop, count = text.split(":")
            value: Any = (float(start), float(stop), int(count))
            ok = math.isfinite(value[0]) and math.isfinite(value[1]) and 1 <= value[2] <= 10000
        elif isinstance(default, int):
            value = int(text)
            ok = value >= 1
        else:
            value = float(text)
            ok = math.isfinite(value)
    except ValueError:
        ok = False
    if not ok:
        kind = "START:STOP:COUNT" if isinstance(default, tuple) else type(default).__name__
        raise ParameterError(f"figure option '{key}' expects {kind}, got {text!r}")
    return value


def split_assignments(
    spec: FigureSpec, assignments: Sequence[str]
) -> tuple[dict[str, Any], list[str]]:
    """Split ``KEY=VALUE`` texts into figure options (parsed) and parameter overrides."""
    options: dict[str, Any] = {}
    rest: list[str] = []
    for text in assignments:
        key, sep, value = text.partition("=")
        if sep and key.strip() in spec.options:
            options[key.strip()] = parse_option(spec, key.strip(), value.strip())
        else:
            rest.append(text)
    return options, rest


def default_params(spec: FigureSpec, preset: str | None = None) -> ParameterSet:
    """The parameters of ``preset`` (default: the model's preset), checked against the spec."""
    loaded = load(preset or DEFAULTS[spec.model])
    if loaded.model != spec.model:
        raise ParameterError(
            f"figure '{spec.name}' needs a {spec.model} preset; '{loaded.name}' is a "
            f"{loaded.model} preset"
        )
    return loaded.params


def _spec(name: str) -> FigureSpec:
    if name not in FIGURES:
        raise ParameterError(f"unknown figure '{name}'; known: {', '.join(FIGURES)}")
    return FIGURES[name]


def _writable(path: Path) -> None:
    """Raise AutobalancerError unless ``path`` can be written (creating its folder)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AutobalancerError(f"cannot write {path}: {exc.strerror or exc}") from None
    if path.is_dir() or not os.access(path.parent, os.W_OK):
        raise AutobalancerError(f"cannot write {path}: not a writable file location")


def _title(obj: Any) -> str | None:
    """The Bokeh title of a figure (first panel of a layout)."""
    element = obj
    if isinstance(obj, hv.Layout):
        element = obj.values()[0]
    options = hv.Store.lookup_options("bokeh", element, "plot").kwargs
    return options.get("title")


def export(
    name: str,
    fmt: str,
    out_path: str | os.PathLike,
    params: ParameterSet | None = None,
    options: Mapping[str, Any] | None = None,
    *,
    width: int | None = None,
    height: int | None = None,
    dpi: int | None = None,
) -> dict[str, Any]:
    """Write figure ``name`` as ``fmt`` (png, svg, html) to ``out_path`` and its data as CSV
    next to it (same stem, ``.csv``).

    ``params`` defaults to the figure's preset; ``options`` override the figure options of
    the spec (e.g. ``{"grid": 64}``). ``width`` and ``height`` are the figure's size in
    pixels at 100 dpi (None: the figure's own; one alone keeps its proportions); ``dpi``
    is a PNG's resolution, dots per inch (None: :data:`~autobalancer.views.files.DPI`, 100),
    refused for SVG and HTML, which have none. Returns the paths written and the figure's
    title.
    """
    spec = _spec(name)
    fmt = fmt.lower()
    check_output(fmt, width, height, dpi)
    unknown = set(options or {}) - set(spec.options)
    if unknown:
        raise ParameterError(
            f"unknown option(s) {', '.join(sorted(unknown))} for figure '{name}'; "
            f"known: {', '.join(spec.options) or 'none'}"
        )
    path = Path(out_path)
    _writable(path)
    params = default_params(spec) if params is None else params
    if params.model != spec.model:
        raise ParameterError(f"figure '{name}' needs {spec.model} parameters")
    chosen = {**spec.options, **_rotor_speeds(spec, params), **(options or {})}
    obj, table = spec.build(params, **chosen)
    title = _title(obj)
    render(obj, fmt, path, title, width=width, height=height, dpi=dpi)
    data = path.with_suffix(".csv")
    write_csv(table, data)
    return {"figure": name, "format": fmt, "path": str(path), "csv": str(data), "title": title}


def _rotor_speeds(spec: FigureSpec, params: ParameterSet) -> dict[str, Any]:
    """The default speeds of a shaft figure for the rotor of ``params``: the stability
    diagram's (:func:`~autobalancer.presets.shaft_speeds`; thinned for the (ω, D) map,
    whose drags are :func:`~autobalancer.presets.shaft_drags`)."""
    if spec.model != "flexible-shaft" or "omega_range" not in spec.options:
        return {}
    count = spec.options["omega_range"][2]
    if spec.name == "shaft-stability-map":
        return {"omega_range": map_speeds(params.omega), "damping_range": shaft_drags(params)}
    return {"omega_range": (*shaft_speeds(params.omega)[:2], count)}


# -- the papers' figures ---------------------------------------------------------------------


@dataclass(frozen=True)
class PaperFigure:
    """A figure of paper 000 or 001: ``build()`` gives its HoloViews object and data table;
    None when it is not generated yet."""

    stem: str
    label: str
    caption: str
    build: Callable[[], tuple[Any, Table]] | None = None


def _friction(**overrides: float) -> ParameterSet:
    return load(DEFAULTS["friction"]).params.replace(**overrides)


def _shaft() -> ParameterSet:
    return load(DEFAULTS["flexible-shaft"]).params


#: Simulated time of the paper 000 responses (Figs. 6-10), s: the paper's 20 s, or 2 s quick.
PAPER_RESPONSE = {False: 20.0, True: 2.0}
#: Stick-slip runs of paper 001, Fig. 13, and the cap on each run's time (s): the paper's
#: 64 runs of at most 6 s, or 8 of at most 1 s quick.
PAPER_RUNS = {False: (64, 6.0), True: (8, 1.0)}

MU_FIG11 = (1e-4, 1e-3, 2.75e-3, 3.5e-3)
OMEGA_FIG12 = (150.0, 170.0, 179.0, 185.0, 200.0, 216.4)


def paper_figures(quick: bool = False) -> list[PaperFigure]:
    """The figures of papers 001 and 000, with builders where available; ``quick``: coarse
    grids, few runs and short responses (:data:`PAPER_RUNS`, :data:`PAPER_RESPONSE`), which
    the captions state."""
    runs, t_max = PAPER_RUNS[quick]
    t_end = PAPER_RESPONSE[quick]

    def grid(full: int = FRICTION_VIEWS["grid"]) -> int:
        return 48 if quick else full

    def sweep(full: tuple[float, float, int], count: int = 12) -> tuple[float, float, int]:
        return (*full[:2], count) if quick else full

    return [
        PaperFigure(
            "paper001-fig09",
            "Paper 001, Fig. 9",
            "Equilibrium set at Ω = 216.4 rad/s, μ = 2.75e-3 (preset cd-drive), coloured by the "
            "whirl amplitude, with the viscous balancer's equilibria.",
            lambda: _equilibrium_set(_friction(), grid()),
        ),
        PaperFigure(
            "paper001-fig10",
            "Paper 001, Fig. 10",
            "The same map as Fig. 9: our equilibrium-set figure already draws the amplitude "
            "as a colour map with the contour a = a₀ (amplitude without balancer), which is "
            "what Fig. 10 shows.",
            lambda: _equilibrium_set(_friction(), grid()),
        ),
        PaperFigure(
            "paper001-fig11",
            "Paper 001, Fig. 11",
            "Equilibrium sets at Ω = 216.4 rad/s for μ = "
            + ", ".join(f"{m:g}" for m in MU_FIG11)
            + ". The CSV has a column mu.",
            lambda: _set_layout(_friction(), "mu", MU_FIG11, grid(128)),
        ),
        PaperFigure(
            "paper001-fig12",
            "Paper 001, Fig. 12",
            "Equilibrium sets at μ = 2.75e-3 for Ω = "
            + ", ".join(f"{w:g}" for w in OMEGA_FIG12)
            + " rad/s. The CSV has a column omega.",
            lambda: _set_layout(_friction(), "omega", OMEGA_FIG12, grid(128)),
        ),
        PaperFigure(
            "paper001-fig13",
            "Paper 001, Fig. 13",
            f"Resting points of {runs} stick-slip runs (each until its balls rest, at most "
            f"{t_max:g} s; seed 1) from random initial conditions on the equilibrium set at "
            f"Ω = 216.4 rad/s, μ = 2.75e-3; runs still moving at {t_max:g} s are not drawn "
            "(the CSV lists every run with settled 0/1).",
            lambda: _resting_points(_friction(), runs=runs, seed=1, t_max=t_max, grid=grid()),
        ),
        PaperFigure(
            "paper001-fig14",
            "Paper 001, Fig. 14",
            "Equilibrium positions measured on the experimental set-up: measurements, not a "
            "model result, so not regenerated; our model's counterpart is Fig. 13.",
        ),
        PaperFigure(
            "paper001-fig16",
            "Paper 001, Fig. 16",
            "Equilibrium set with the identified μ = 0.03 at Ω = 216.4 rad/s: the whole plane.",
            lambda: _equilibrium_set(_friction(mu=0.03), grid()),
        ),
        PaperFigure(
            "paper001-set-vs-mu",
            "Paper 001, supplement to Fig. 11",
            "Fraction of the plane in the set, and in it and worse than without balancer, "
            "against μ at Ω = 216.4 rad/s.",
            lambda: _set_vs_mu(_friction(), sweep(FRICTION_VIEWS["mu_sweep"]), grid()),
        ),
        PaperFigure(
            "paper001-set-vs-omega",
            "Paper 001, supplement to Fig. 12",
            "Fraction of the plane in the set, and in it and worse than without balancer, "
            "against Ω at μ = 2.75e-3.",
            lambda: _set_vs_omega(_friction(), sweep(FRICTION_VIEWS["omega_sweep"]), grid()),
        ),
        PaperFigure(
            "paper000-fig05a",
            "Paper 000, Fig. 5a",
            "Stability of the balanced state of the flexible shaft (preset flexible-shaft) "
            "against the drive speed, 10 to 330 rad/s.",
            lambda: _shaft_stability(_shaft(), sweep(SHAFT_VIEWS["speeds"], 21)),
        ),
        PaperFigure(
            "paper000-fig05b",
            "Paper 000, Fig. 5b",
            "Stability of the balanced state over the drive speed (20 to 330 rad/s) and the "
            "ball drag D (0 to 10 N m s).",
            lambda: _shaft_stability_map(
                _shaft(), (20.0, 330.0, 10 if quick else 40), (0.0, 10.0, 10 if quick else 40)
            ),
        ),
        PaperFigure(
            "paper000-fig06",
            "Paper 000, Fig. 6",
            "Whirl radii rs1, rb1, rim1 of the flexible shaft without balls at ω = 300 rad/s "
            f"from the initial state of Table 2, {t_end:g} s; the bands are the extremes of every "
            "integration step between the drawn samples.",
            lambda: _paper_response(_shaft(), quick, runs=("_free",)),
        ),
        PaperFigure(
            "paper000-fig07",
            "Paper 000, Fig. 7",
            "The same with the two ball balancers of Table 1 (at 0.5 and 1.5 m): whirl "
            "radii rs1, rb1, rim1.",
            lambda: _paper_response(_shaft(), quick, runs=("",)),
        ),
        PaperFigure(
            "paper000-fig08",
            "Paper 000, Fig. 8",
            "Ball angles φ11, φ12 (first balancer) and φ21, φ22 from the unbalance over "
            "time, with the balancer whirl rb1 in the CSV.",
            lambda: _paper_response(_shaft(), quick, angles=True),
        ),
        PaperFigure(
            "paper000-fig09",
            "Paper 000, Fig. 9",
            "Whirl radii with the balancers at (a) 0.2 and 1.8 m, (b) 0.7 and 1.3 m, (c) 1 m "
            f"(the unbalance plane), {t_end:g} s each; the CSV has columns zb1, zb2.",
            lambda: _placements(_shaft(), quick),
        ),
        PaperFigure(
            "paper000-fig10",
            "Paper 000, Fig. 10",
            "Whirl radii with both balancers in the unbalance plane (zb1 = zb2 = 1 m): the "
            "whirl decays towards perfect balancing.",
            lambda: _paper_response(_shaft().replace(balancer_z=(1.0, 1.0)), quick, runs=("",)),
        ),
    ]


@lru_cache(maxsize=8)
def _response_table(params, t_end: float) -> Table:
    from autobalancer.shaft.response import compare_responses

    return compare_responses(params, t_end).table


def _paper_response(params, quick: bool, runs=("", "_free"), angles: bool = False):
    t_end = PAPER_RESPONSE[quick]
    table = _response_table(params, t_end)
    if angles:
        return figures.ball_angle_figure(table, t_end), table
    return figures.shaft_whirl_figure(table, t_end, runs=runs), table


PLACEMENTS = ((0.2, 1.8), (0.7, 1.3), (1.0, 1.0))  # m, paper 000 Fig. 9 (a), (b), (c)


def _placements(params, quick: bool):
    t_end = PAPER_RESPONSE[quick]
    cases, tables = [], []
    for case, z in zip("abc", PLACEMENTS, strict=True):
        table = _response_table(params.replace(balancer_z=z), t_end)
        cases.append((f"({case}) zb1 = {z[0]:g} m, zb2 = {z[1]:g} m", table))
        n = len(table["t"])
        tables.append({"zb1": np.full(n, z[0]), "zb2": np.full(n, z[1]), **table})
    return figures.response_cases_figure(cases, t_end), concat_tables(tables)


def _index_html(entries: list[tuple[PaperFigure, bool]]) -> str:
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        "<title>autobalancer: figures of papers 000 and 001</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}"
        "img{max-width:100%}figure{margin:2em 0}</style></head><body>",
        "<h1>Figures of papers 000 and 001</h1>",
        "<p>Generated by <code>autobalancer figures</code>. Each figure links its SVG and the "
        "CSV of the data behind it (SI units).</p>",
    ]
    missing = []
    for fig, done in entries:
        label, caption = html.escape(fig.label), html.escape(fig.caption)
        if not done:
            missing.append(f"<li>{label}: not generated. {caption}</li>")
            continue
        stem = html.escape(fig.stem)
        parts.append(
            f'<figure id="{stem}"><img src="{stem}.png" alt="{label}">'
            f"<figcaption><b>{label}.</b> {caption} "
            f'[<a href="{stem}.svg">SVG</a>, <a href="{stem}.csv">CSV</a>]'
            "</figcaption></figure>"
        )
    if missing:
        parts += ["<h2>Not generated</h2>", "<ul>", *missing, "</ul>"]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def export_papers(
    out_dir: str | os.PathLike,
    quick: bool = False,
    *,
    width: int | None = None,
    height: int | None = None,
    dpi: int | None = None,
) -> dict[str, Any]:
    """Regenerate the papers' figures that exist so far in ``out_dir``: PNG, SVG and CSV per
    figure and an ``index.html`` with captions (relative links). ``quick`` uses coarse grids
    and few runs (for tests). ``width``, ``height`` (px at 100 dpi) and ``dpi`` (of the
    PNGs; the SVGs have none) as for :func:`export`, for every figure. Returns the files
    written and the figures not generated.
    """
    check_size(width, height, dpi)
    out = Path(out_dir)
    _writable(out / "index.html")
    written: list[str] = []
    entries = []
    for fig in paper_figures(quick):
        if fig.build is None:
            entries.append((fig, False))
            continue
        obj, table = fig.build()
        for fmt in ("png", "svg"):
            resolution = dpi if fmt == "png" else None
            render(obj, fmt, out / f"{fig.stem}.{fmt}", width=width, height=height, dpi=resolution)
            written.append(f"{fig.stem}.{fmt}")
        write_csv(table, out / f"{fig.stem}.csv")
        written.append(f"{fig.stem}.csv")
        entries.append((fig, True))
    (out / "index.html").write_text(_index_html(entries), encoding="utf-8")
    return {
        "out": str(out),
        "index": str(out / "index.html"),
        "files": written,
        "not_generated": [f.label for f, done in entries if not done],
    }
