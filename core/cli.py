"""The ``autobalancer`` command line.

``autobalancer COMMAND [--preset NAME] [--set KEY=VALUE ...] [--json] [--out PATH]``

Results are printed as text, or with ``--json`` as exactly one JSON object on stdout in SI
units (rad, rad/s, m, s). Bad input exits with status 2 and one line on stderr; any other
exception (a bug, or a check still missing) with status 1 and one line naming it
(``--debug``: its traceback). Heavy modules are imported inside the commands, so
``--help`` starts fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from autobalancer.errors import AutobalancerError, ParameterError

if TYPE_CHECKING:
    from autobalancer.results import Result

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2, starting
    ``autobalancer: error:`` as every error does (a command's name after it)."""

    def error(self, message: str) -> NoReturn:
        command = self.prog.partition(" ")[2]
        where = f"{command}: " if command else ""
        self.exit(2, f"autobalancer: error: {where}{_one_line(message)}\n")


#: Longest error message printed, characters (an input is echoed shortened, not whole).
MESSAGE_LIMIT = 1500


def _one_line(text: str) -> str:
    """``text`` on one line (its whitespace runs, newlines too, as single spaces), at most
    :data:`MESSAGE_LIMIT` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= MESSAGE_LIMIT else text[: MESSAGE_LIMIT - 1] + "…"


def _preset_params(args: argparse.Namespace, model: str):
    """The parameters of ``--preset`` (default: the model's default preset) with the
    ``--set`` overrides; the preset must be of ``model``."""
    from autobalancer.presets import DEFAULTS, load

    preset = load(args.preset or DEFAULTS[model])
    if preset.model != model:
        raise ParameterError(
            f"command '{args.command}' needs a {model} preset; '{preset.name}' is a "
            f"{preset.model} preset"
        )
    return preset.params.with_assignments(args.set or [])


def _friction_params(args: argparse.Namespace):
    return _preset_params(args, "friction")


def _shaft_params(args: argparse.Namespace):
    return _preset_params(args, "flexible-shaft")


@dataclass(frozen=True)
class Command:
    """A command that another package plugs into ``autobalancer`` (the dashboard's
    ``serve``): an entry point of the group :data:`PLUGINS` names one. ``run(args)``
    returns what a command returns (a Result, a dict to print, or None)."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Any]


#: Entry-point group of the plugged-in commands (pyproject.toml).
PLUGINS = "autobalancer.commands"


def _plugins() -> dict[str, Command]:
    """The plugged-in commands by name (loading each names only a light module)."""
    from importlib.metadata import entry_points

    return {ep.name: ep.load() for ep in entry_points(group=PLUGINS)}


def cmd_presets(args: argparse.Namespace) -> dict:
    from autobalancer.presets import available, load
    from autobalancer.results import write_csv

    rows = [{"name": n, "model": load(n).model, "title": load(n).title} for n in available()]
    if args.out:  # the table: one row per preset
        try:
            write_csv({key: [row[key] for row in rows] for key in rows[0]}, args.out)
        except OSError as exc:
            raise ParameterError(f"cannot write {args.out}: {exc.strerror}") from None
        return {"presets": rows, "csv": args.out}
    return {"presets": rows}


def cmd_frequencies(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.modal import frequencies

    return frequencies(_shaft_params(args))


def cmd_equilibria(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.equilibria import find_equilibria

    return find_equilibria(_shaft_params(args), balls=not args.no_balls)


def _speeds(args: argparse.Namespace):
    """The drive speeds of ``--omega START:STOP:COUNT``, rad/s: > 0, at least
    1/:data:`~autobalancer.parameters.MAGNITUDE` (ω² of 5e-324 is 0) and at most
    :data:`~autobalancer.parameters.MAGNITUDE` (where ω² of any mass overflows)."""
    import numpy as np

    from autobalancer.parameters import MAGNITUDE

    start, stop, count = args.omega
    low = 1 / MAGNITUDE
    if not (low <= start <= MAGNITUDE and low <= stop <= MAGNITUDE):
        raise ParameterError(
            "--omega speeds must be > 0, at least 1e-50 and at most 1e50 rad/s "
            f"(got {start:g}:{stop:g})"
        )
    return np.linspace(start, stop, count)


def cmd_stability(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.branch import stability_sweep

    return stability_sweep(_shaft_params(args), _speeds(args))


def cmd_stability_map(args: argparse.Namespace) -> Result:
    import numpy as np

    from autobalancer.parameters import MAGNITUDE
    from autobalancer.shaft.branch import stability_map

    start, stop, count = args.damping
    if not (0 <= start <= MAGNITUDE and 0 <= stop <= MAGNITUDE):
        raise ParameterError(
            f"--damping drags must be >= 0 and at most 1e50 N m s (got {start:g}:{stop:g})"
        )
    return stability_map(
        _shaft_params(args), _speeds(args), np.linspace(start, stop, count), **_where(args, 1)
    )


def _span(text: str) -> tuple[float, float]:
    """A or A:B, finite numbers: one value or a (low, high) range (checked by the analysis)."""
    parts = text.split(":")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A or A:B, got {text!r}") from None
    if len(values) not in (1, 2) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite A or A:B, got {text!r}")
    return values[0], values[-1]


def cmd_design_placement(args: argparse.Namespace) -> Result:
    import numpy as np

    from autobalancer.shaft.placement import UnbalanceRange, design_placement

    unknown = UnbalanceRange(
        z=args.unbalance_z,
        mass=args.unbalance_mass,
        angle=args.unbalance_angle,
        cases=args.cases,
        seed=args.seed,
    )
    friction_options = {"--rest-runs": args.rest_runs, "--rest-candidates": args.rest_candidates}
    for option, value in friction_options.items():
        if value is not None and args.mu is None:
            raise ParameterError(f"{option} needs --mu (the friction of the stick-slip runs)")
    from autobalancer.parameters import check_integer
    from autobalancer.shaft.placement_friction import MAX_CANDIDATES, MAX_RUNS

    for option, value, most in (
        ("--rest-runs", args.rest_runs, MAX_RUNS),
        ("--rest-candidates", args.rest_candidates, MAX_CANDIDATES),
    ):
        if value is not None:  # before the design's work, not after it
            check_integer(option, value, 1, most)
    params = _shaft_params(args)
    design = design_placement(
        params,
        z_grid=None if args.grid is None else np.linspace(*args.grid),
        unbalances=unknown,
        speeds=None if args.speeds is None else np.linspace(*args.speeds),
        objective=args.objective,
        **_where(args, 1),
    )
    if args.mu is None or not np.isfinite(design.best_z).all():  # no feasible placement
        return design
    from autobalancer.shaft.placement_friction import rank_with_friction

    ranking = rank_with_friction(
        params,
        design,
        unknown,
        args.mu,
        candidates=3 if args.rest_candidates is None else args.rest_candidates,
        runs=8 if args.rest_runs is None else args.rest_runs,
        seed=args.seed,
        **_where(args),
    )
    return dataclasses.replace(design, with_friction=ranking)


def cmd_shaft_friction_set(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.friction_set import friction_set_map

    return friction_set_map(_shaft_params(args), args.mu, balancer=args.balancer, grid=args.grid)


def cmd_shaft_stick_slip(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.stick_slip import stick_slip_runs

    return stick_slip_runs(
        _shaft_params(args),
        args.mu,
        args.runs,
        args.seed,
        drag=not args.no_drag,
        t_max=args.t_max,
        **_where(args),
    )


def cmd_campbell(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.campbell_diagram import campbell

    return campbell(
        _shaft_params(args), _speeds(args), balls=args.balls, damping=args.damping, modes=args.modes
    )


def cmd_unbalance_response(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.forced_response import unbalance_response

    return unbalance_response(_shaft_params(args), _speeds(args))


def cmd_import_ross(args: argparse.Namespace) -> dict:
    from autobalancer.shaft.ross import from_ross, load_ross

    rotor = load_ross(args.rotor)
    anisotropic = "average" if args.average_anisotropic else "refuse"
    params = from_ross(rotor, speed=args.speed, anisotropic=anisotropic)
    params = params.with_assignments(args.set or [])
    title = f"Imported from the ROSS rotor {Path(args.rotor).name}"
    if anisotropic == "average":
        title += " (anisotropic bearings averaged)"
    try:
        Path(args.out).write_text(params.to_toml(title), encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    return {
        "out": args.out,
        "sections": params.sections,
        "supports": params.supports,
        "disks": params.disks,
        "shaft_length": params.shaft_length,
    }


def cmd_mode_shapes(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.shapes import mode_shapes

    return mode_shapes(_shaft_params(args), balls=args.balls, modes=args.modes, points=args.points)


def cmd_deflected_shape(args: argparse.Namespace) -> Result:
    from autobalancer.shaft.shapes import deflected_shape

    return deflected_shape(_shaft_params(args), points=args.points)


def cmd_simulate(args: argparse.Namespace) -> Result:
    from autobalancer.profiles import SpeedProfile
    from autobalancer.shaft.response import simulate

    params = _shaft_params(args)
    profile = None
    if args.ramp is not None:
        start, duration = args.ramp
        profile = SpeedProfile.ramp(start, params.omega, duration)
    return simulate(
        params,
        args.t_end,
        h=args.h,
        rho_inf=args.rho_inf,
        balls=not args.no_balls,
        profile=profile,
        sample=args.sample,
    )


def cmd_friction_set(args: argparse.Namespace) -> Result:
    from autobalancer.friction.equilibrium_set import equilibrium_set_map

    return equilibrium_set_map(_friction_params(args), args.grid, covering=True)


def cmd_friction_sweep(args: argparse.Namespace) -> Result:
    import numpy as np

    from autobalancer.friction.equilibrium_set import set_fraction_sweep

    params = _friction_params(args)
    if (args.omega is None) == (args.mu is None):
        raise ParameterError(
            "give exactly one of --omega START:STOP:COUNT or --mu START:STOP:COUNT"
        )
    name = "omega" if args.omega is not None else "mu"
    values = np.linspace(*getattr(args, name))
    return set_fraction_sweep(params, grid=args.grid, **{name: values}, **_where(args, 1))


def cmd_friction_equilibria(args: argparse.Namespace) -> Result:
    from autobalancer.friction.viscous import analyse_viscous

    return analyse_viscous(_friction_params(args))


def _where(args: argparse.Namespace, default: int | None = None) -> dict:
    """``workers`` and ``scheduler`` of a sweep (:mod:`autobalancer.parallel`): ``--workers``
    (default ``default``, else up to 2) local processes, or the Dask cluster of
    ``--scheduler``."""
    workers = args.workers or default or min(2, os.cpu_count() or 1)
    return {"workers": workers, "scheduler": args.scheduler}


def cmd_friction_sim(args: argparse.Namespace) -> Result:
    from autobalancer.friction.simulation import random_runs

    options = {"dt": args.dt} if args.dt is not None else {}
    return random_runs(
        _friction_params(args),
        args.runs,
        args.seed,
        t_max=args.t_max,
        **_where(args),
        **options,
    )


def cmd_friction_startup(args: argparse.Namespace) -> Result:
    from autobalancer.friction.startup import compare_startup

    return compare_startup(
        _friction_params(args),
        runs=args.runs,
        seed=args.seed,
        omega_final=args.omega_final,
        **_where(args),
    )


def cmd_friction_identify(args: argparse.Namespace) -> Result:
    from autobalancer.friction.identification import identify_friction

    return identify_friction(_friction_params(args), args.omega_dot_slip, args.omega_slip)


def cmd_friction_basins(args: argparse.Namespace) -> Result:
    from autobalancer.friction.basins import basin_map

    options = {"dt": args.dt} if args.dt is not None else {}
    return basin_map(
        _friction_params(args),
        args.grid,
        t_max=args.t_max,
        table=args.table,
        **_where(args),
        **options,
    )


def cmd_export(args: argparse.Namespace) -> dict | None:
    """One figure as PNG, SVG or HTML with its data as CSV next to it; or --list the names."""
    from autobalancer.export import FIGURES, export, split_assignments

    if args.list:
        given = {"--figure": args.figure, "--out": args.out, "--format": args.format}
        given.update({"--preset": args.preset, "--set": args.set})
        given.update({"--width": args.width, "--height": args.height, "--dpi": args.dpi})
        unused = [option for option, value in given.items() if value is not None]
        if unused:  # refused, not ignored (issue 17)
            raise ParameterError(f"--list lists the figures and takes no {unused[0]}")
        if not args.json:
            for name in FIGURES:
                print(name)
            return None
        return {
            "figures": [{"name": name, "caption": spec.caption} for name, spec in FIGURES.items()]
        }
    if not args.figure or not args.out:
        raise ParameterError("give --figure NAME and --out PATH (or --list)")
    if args.figure not in FIGURES:
        raise ParameterError(f"unknown figure '{args.figure}'; known: {', '.join(FIGURES)}")
    spec = FIGURES[args.figure]
    suffix = Path(args.out).suffix.lstrip(".").lower()
    fmt = args.format or suffix
    if fmt not in ("png", "svg", "html"):
        raise ParameterError(f"unknown format '{fmt}'; give --format png, svg or html")
    if args.format and suffix in ("png", "svg", "html") and suffix != fmt:
        raise ParameterError(f"--format {fmt} contradicts the file name {Path(args.out).name}")
    options, assignments = split_assignments(spec, args.set or [])
    params_args = argparse.Namespace(**{**vars(args), "set": assignments})
    params = (
        _shaft_params(params_args)
        if spec.model == "flexible-shaft"
        else _friction_params(params_args)
    )
    size = {"width": args.width, "height": args.height, "dpi": args.dpi}
    return export(args.figure, fmt, args.out, params, options, **size)


def cmd_figures(args: argparse.Namespace) -> dict:
    """The papers' figures that exist so far, as PNG, SVG and CSV, with an index.html."""
    from autobalancer.export import export_papers

    size = {"width": args.width, "height": args.height, "dpi": args.dpi}
    return export_papers(args.out, quick=args.quick, **size)


def _figure_size(parser: argparse.ArgumentParser, dpi_help: str) -> None:
    """The size options of ``export`` and ``figures``: integers, their ranges checked by
    :func:`autobalancer.export.check_size` (one line, exit status 2)."""
    for name, what in (("--width", "width"), ("--height", "height")):
        parser.add_argument(
            name,
            type=_positive_int,
            metavar="PX",
            help=f"figure {what} in pixels at 100 dpi, 200 to 4000 (the figure's own; given "
            "alone, the other side keeps the figure's proportions)",
        )
    parser.add_argument("--dpi", type=_positive_int, help=dpi_help)


def _common(parser: argparse.ArgumentParser, parameters: bool = True) -> None:
    if parameters:
        parser.add_argument("--preset", help="preset name (see `autobalancer presets`)")
        parser.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a preset parameter; lists are comma-separated (repeatable)",
        )
    parser.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    parser.add_argument("--out", metavar="PATH", help="also write the data behind the result (CSV)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _ramp(text: str) -> tuple[float, float]:
    """OMEGA0:DURATION with OMEGA0 >= 0 rad/s and DURATION > 0 s."""
    parts = text.split(":")
    try:
        start, duration = (float(x) for x in parts) if len(parts) == 2 else (None, None)
    except ValueError:
        start = duration = None
    if start is None or not (math.isfinite(start) and start >= 0 and 0 < duration < math.inf):
        raise argparse.ArgumentTypeError(
            f"expected OMEGA0:DURATION with OMEGA0 >= 0 rad/s and DURATION > 0 s, got {text!r}"
        )
    return start, duration


def _range(text: str) -> tuple[float, float, int]:
    """START:STOP:COUNT with finite START, STOP and COUNT >= 1."""
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected START:STOP:COUNT, got {text!r}")
    try:
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP:COUNT, got {text!r}") from None
    if not (math.isfinite(start) and math.isfinite(stop)) or not 1 <= count <= 10000:
        raise argparse.ArgumentTypeError(
            f"expected finite START, STOP and 1 <= COUNT <= 10000, got {text!r}"
        )
    return start, stop, count


def _seed(text: str) -> int:
    """A seed of NumPy's generator: an integer from 0 to 2³² − 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"expected an integer from 0 to 2^32 - 1, got {text!r}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="autobalancer",
        description="Automatic ball balancers on rotors: equilibria, stability, stick-slip.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    commands: dict[str, tuple[Callable, str]] = {
        "presets": (cmd_presets, "list the parameter presets"),
        "frequencies": (cmd_frequencies, "flexible shaft: natural frequencies at rest"),
        "equilibria": (cmd_equilibria, "flexible shaft: equilibria and their stability"),
        "stability": (cmd_stability, "flexible shaft: max Re(eigenvalue) against speed"),
        "stability-map": (
            cmd_stability_map,
            "flexible shaft: stability over speed and ball drag (Fig. 5b)",
        ),
        "shaft-friction-set": (
            cmd_shaft_friction_set,
            "flexible shaft: where Coulomb friction holds one balancer's two balls",
        ),
        "shaft-stick-slip": (
            cmd_shaft_stick_slip,
            "flexible shaft: stick-slip runs with Coulomb friction from random starts to rest",
        ),
        "design-placement": (
            cmd_design_placement,
            "flexible shaft: where to put two balancers for an unknown unbalance",
        ),
        "campbell": (cmd_campbell, "flexible shaft: natural frequencies and damping against speed"),
        "unbalance-response": (
            cmd_unbalance_response,
            "flexible shaft: steady whirl without balls against speed",
        ),
        "mode-shapes": (cmd_mode_shapes, "flexible shaft: the lowest modes and their shapes at ω"),
        "deflected-shape": (
            cmd_deflected_shape,
            "flexible shaft: whirl radius along the shaft at ω",
        ),
        "simulate": (cmd_simulate, "flexible shaft: time response (generalized-alpha)"),
        "friction-set": (cmd_friction_set, "equilibrium set of the dry-friction balancer"),
        "friction-sweep": (cmd_friction_sweep, "set fractions against Ω or μ (Figs. 11, 12)"),
        "friction-equilibria": (cmd_friction_equilibria, "viscous balancer: equilibria, stability"),
        "friction-sim": (cmd_friction_sim, "stick-slip runs from random initial conditions"),
        "friction-startup": (cmd_friction_startup, "direct against staged start-up"),
        "friction-identify": (cmd_friction_identify, "friction coefficient from a slip test"),
        "friction-basins": (cmd_friction_basins, "where the balls rest from a grid of starts"),
        "import-ross": (cmd_import_ross, "a rotor saved by ROSS as a flexible-shaft preset file"),
        "export": (cmd_export, "write one figure as PNG, SVG or HTML, with its data as CSV"),
        "figures": (cmd_figures, "regenerate the papers' figures with an index.html"),
    }
    parsers = {}
    for name, (func, help_text) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        if name not in ("export", "figures", "import-ross"):
            _common(p, parameters=name != "presets")  # presets has no parameters to set
        parsers[name] = p
    for name, command in _plugins().items():
        p = sub.add_parser(name, help=command.help, description=command.help)
        p.set_defaults(func=command.run)
        command.add_arguments(p)
    parsers["equilibria"].add_argument("--no-balls", action="store_true", help="without balls")
    simulate = parsers["simulate"]
    simulate.add_argument("--t-end", type=_positive_float, required=True, help="simulated time, s")
    simulate.add_argument("--no-balls", action="store_true", help="without balls")
    simulate.add_argument("--h", type=_positive_float, default=5e-5, help="time step, s (5e-5)")
    simulate.add_argument(
        "--rho-inf", type=float, default=0.9, help="spectral radius at infinity, 0..1 (0.9)"
    )
    simulate.add_argument(
        "--sample", type=_positive_float, default=2e-4, help="output interval, s (2e-4)"
    )
    simulate.add_argument(
        "--ramp",
        type=_ramp,
        metavar="OMEGA0:DURATION",
        help="run-up: the drive speed rises linearly from OMEGA0 (rad/s) to omega in DURATION s",
    )
    for name in ("stability", "stability-map", "campbell", "unbalance-response"):
        parsers[name].add_argument(
            "--omega", type=_range, metavar="START:STOP:COUNT", required=True, help="speeds, rad/s"
        )
    for name in ("campbell", "mode-shapes"):
        parsers[name].add_argument(
            "--balls",
            choices=("locked", "free"),
            default="locked",
            help="balls locked at rest positions, or free about the balanced state (locked)",
        )
    parsers["mode-shapes"].add_argument(
        "--modes", type=_positive_int, default=4, help="modes, the lowest at ω (4)"
    )
    for name in ("mode-shapes", "deflected-shape"):
        parsers[name].add_argument(
            "--points", type=_positive_int, default=201, help="positions along the shaft (201)"
        )
    campbell = parsers["campbell"]
    campbell.add_argument(
        "--damping",
        choices=("logdec", "ratio"),
        default="logdec",
        help="logarithmic decrement or damping ratio (logdec)",
    )
    campbell.add_argument(
        "--modes",
        type=_positive_int,
        default=8,
        help="modes followed, the lowest at the first speed (8)",
    )
    for name in ("friction-set", "friction-sweep"):
        parsers[name].add_argument(
            "--grid", type=_positive_int, default=256, help="points per angle"
        )
    parsers["stability-map"].add_argument(
        "--damping",
        type=_range,
        metavar="START:STOP:COUNT",
        required=True,
        help="ball drags D of every balancer, N m s",
    )
    friction_set = parsers["shaft-friction-set"]
    friction_set.add_argument(
        "--mu", type=_finite_float, required=True, help="friction coefficient of every ball"
    )
    friction_set.add_argument(
        "--balancer", type=_positive_int, default=1, help="the balancer mapped (1)"
    )
    friction_set.add_argument(
        "--grid", type=_positive_int, default=256, help="points per angle, 2 to 1024 (256)"
    )
    stick_slip = parsers["shaft-stick-slip"]
    stick_slip.add_argument(
        "--mu", type=_finite_float, required=True, help="friction coefficient of every ball"
    )
    stick_slip.add_argument("--runs", type=_positive_int, default=20, help="number of runs (20)")
    stick_slip.add_argument(
        "--seed", type=_seed, default=0, help="random seed, 0 to 2^32 - 1 (reproducible)"
    )
    stick_slip.add_argument(
        "--t-max",
        type=_positive_float,
        default=None,
        help="cap on the simulated time of each run, s (from the rotor's time scales)",
    )
    stick_slip.add_argument(
        "--no-drag", action="store_true", help="without the fluid drag D beside the friction"
    )
    placement = parsers["design-placement"]
    placement.add_argument(
        "--grid",
        type=_range,
        metavar="START:STOP:COUNT",
        help="positions tried for each balancer, m (40 equal steps inside the supports)",
    )
    placement.add_argument(
        "--unbalance-z",
        type=_span,
        metavar="A[:B]",
        help="axial position of the unknown unbalance, or its range, m (the preset's)",
    )
    placement.add_argument(
        "--unbalance-mass",
        type=_span,
        metavar="A[:B]",
        help="its mass, or its range, kg, at the preset's eccentricity (the preset's)",
    )
    placement.add_argument(
        "--unbalance-angle",
        type=_span,
        metavar="A[:B]",
        default=(0.0, 0.0),
        help="its angle, or its range, rad (0)",
    )
    placement.add_argument(
        "--cases",
        type=_positive_int,
        default=20,
        help="unbalance cases: the corners of the ranges, then random samples (20)",
    )
    placement.add_argument(
        "--seed", type=_seed, default=0, help="random seed of the cases, 0 to 2^32 - 1 (0)"
    )
    placement.add_argument(
        "--speeds",
        type=_range,
        metavar="START:STOP:COUNT",
        help="speeds where the balanced state must be stable besides omega, rad/s",
    )
    placement.add_argument(
        "--objective",
        choices=("worst", "expected"),
        default="worst",
        help="minimise the worst or the mean target function over the cases (worst)",
    )
    placement.add_argument(
        "--mu",
        type=_finite_float,
        default=None,
        help=(
            "with Coulomb friction of every ball: the best placements ranked again by "
            "where their balls rest from random starts, per case (with_friction)"
        ),
    )
    placement.add_argument(
        "--rest-runs",
        type=_positive_int,
        default=None,
        help="stick-slip runs per case with --mu (8)",
    )
    placement.add_argument(
        "--rest-candidates",
        type=_positive_int,
        default=None,
        metavar="K",
        help="with --mu: the K best placements of the design ranked with friction (3)",
    )
    # sweeps (autobalancer.parallel), with their default number of local processes
    sweeps = {"friction-sim": "up to 2", "friction-startup": "up to 2"}
    sweeps |= {"friction-basins": "up to 2", "friction-sweep": "1", "stability-map": "1"}
    sweeps["design-placement"] = "1"
    sweeps["shaft-stick-slip"] = "up to 2"
    for name, default in sweeps.items():
        parsers[name].add_argument(
            "--workers",
            type=_positive_int,
            default=None,
            help=f"local Dask worker processes ({default})",
        )
        parsers[name].add_argument(
            "--scheduler",
            metavar="ADDRESS",
            default=None,
            help="run the pieces on the Dask cluster of this scheduler (tcp://host:8786) "
            "instead of local processes",
        )
    sweep = parsers["friction-sweep"]
    sweep.add_argument("--omega", type=_range, metavar="START:STOP:COUNT", help="speeds, rad/s")
    sweep.add_argument(
        "--mu", type=_range, metavar="START:STOP:COUNT", help="friction coefficients"
    )
    for name in ("friction-sim", "friction-startup"):
        p = parsers[name]
        p.add_argument("--runs", type=_positive_int, default=100, help="number of runs")
        p.add_argument(
            "--seed", type=_seed, default=0, help="random seed, 0 to 2^32 - 1 (reproducible)"
        )
    parsers["friction-startup"].set_defaults(runs=16)
    parsers["friction-startup"].add_argument(
        "--omega-final", type=_positive_float, default=None, help="operating speed, rad/s"
    )
    sim = parsers["friction-sim"]
    sim.add_argument(
        "--t-max",
        type=_positive_float,
        default=None,
        help=(
            "cap on the simulated time of each run, s; a run stops once its balls rest "
            "(25968 / max(omega, omega_n): 120 at the preset)"
        ),
    )
    sim.add_argument(
        "--dt",
        type=_positive_float,
        default=None,
        help="time step, s (0.1082 / max(omega, omega_n): 5e-4 at the preset)",
    )
    ident = parsers["friction-identify"]
    ident.add_argument(
        "--omega-dot-slip", type=_finite_float, required=True, help="rad/s^2 at slip"
    )
    ident.add_argument("--omega-slip", type=_positive_float, required=True, help="rad/s at slip")
    # friction-basins: its arguments in a block of their own.
    basins = parsers["friction-basins"]
    basins.add_argument(
        "--grid", type=_positive_int, default=32, help="initial angles per ball, 2 to 1024 (32)"
    )
    basins.add_argument(
        "--t-max",
        type=_positive_float,
        default=None,
        help=(
            "cap on the simulated time of each run, s; a run stops once its balls rest "
            "(25968 / max(omega, omega_n): 120 at the preset)"
        ),
    )
    basins.add_argument(
        "--dt",
        type=_positive_float,
        default=None,
        help="time step, s (0.1082 / max(omega, omega_n): 5e-4 at the preset)",
    )
    basins.add_argument(
        "--table",
        choices=("origin", "whirl"),
        default="origin",
        help="the table's start, at rest: at the origin or on the whirl of the start (origin)",
    )
    ross = parsers["import-ross"]
    ross.add_argument("rotor", metavar="ROTOR_FILE", help="a rotor saved by ROSS's Rotor.save")
    ross.add_argument("--out", metavar="PATH", required=True, help="the preset file to write")
    ross.add_argument(
        "--speed",
        type=_positive_float,
        default=None,
        help="operating speed, rad/s (needed for speed-dependent bearings)",
    )
    ross.add_argument(
        "--average-anisotropic",
        action="store_true",
        help="take the means of kxx, kyy and cxx, cyy of anisotropic bearings (changes the rotor)",
    )
    ross.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="add or override a parameter"
    )
    ross.add_argument("--json", action="store_true", help="print one JSON object")
    export = parsers["export"]
    export.add_argument("--figure", metavar="NAME", help="figure name (see --list)")
    export.add_argument(
        "--format", type=str.lower, default=None, help="png, svg or html (default: from --out)"
    )
    export.add_argument(
        "--out",
        metavar="PATH",
        help="figure file; the data go beside it, its suffix replaced by .csv (fig.png: fig.csv)",
    )
    export.add_argument("--list", action="store_true", help="list the figure names")
    export.add_argument("--preset", help="preset name (default: the figure's model's preset)")
    export.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a preset parameter or a figure option (grid, omega_range=A:B:N, ...)",
    )
    export.add_argument("--json", action="store_true", help="print one JSON object")
    _figure_size(
        export,
        "resolution of a PNG, dots per inch, 50 to 1200 (100): its pixels are the figure's "
        "size x DPI / 100; refused for SVG and HTML, which scale to any resolution",
    )
    papers = parsers["figures"]
    papers.add_argument("--out", metavar="DIR", required=True, help="output folder")
    papers.add_argument("--quick", action="store_true", help="coarse grids, few runs (preview)")
    papers.add_argument("--json", action="store_true", help="print one JSON object")
    _figure_size(
        papers,
        "resolution of the PNGs, dots per inch, 50 to 1200 (100): their pixels are the "
        "figure's size x DPI / 100; the SVGs have none",
    )
    for p in (parser, *sub.choices.values()):  # before the command or after it
        p.add_argument(
            "--debug",
            action="store_true",
            default=False if p is parser else argparse.SUPPRESS,
            help="show the traceback of an internal error",
        )
    return parser


def _print_text(result: dict, indent: str = "") -> None:
    for key, value in result.items():
        if isinstance(value, list) and value and isinstance(value[0], dict):
            print(f"{indent}{key}: {len(value)}")
            for item in value[:20]:
                print(f"{indent}  - " + ", ".join(f"{k}={_fmt(v)}" for k, v in item.items()))
            if len(value) > 20:
                print(f"{indent}  ... ({len(value) - 20} more; use --json)")
        elif isinstance(value, dict):
            print(f"{indent}{key}:")
            _print_text(value, indent + "  ")
        else:
            print(f"{indent}{key}: {_fmt(value)}")


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


#: Exit status of bad input (an AutobalancerError: one line naming the cause).
EXIT_ERROR = 2
#: Exit status of an internal error (any other exception: a bug or a missing check).
EXIT_INTERNAL = 1
#: Exit status when the reader of the output went away (128 + SIGPIPE, as a shell has it).
EXIT_PIPE = 141


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status: 0, :data:`EXIT_ERROR` for bad input
    and :data:`EXIT_INTERNAL` for any unexpected exception (each one line on stderr;
    ``--debug``: the traceback of an internal error), 130 when interrupted,
    :data:`EXIT_PIPE` when the output's reader went away."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _run(args)
    except AutobalancerError as exc:
        print(f"autobalancer: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader stopped early (`| head`): nothing left to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_PIPE
    except Exception as exc:
        if getattr(args, "debug", False):
            traceback.print_exc()
        else:
            what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            print(
                f"autobalancer: error: internal error: {_one_line(what)} "
                "(run with --debug for the traceback)",
                file=sys.stderr,
            )
        return EXIT_INTERNAL
    return 0


def _run(args: argparse.Namespace) -> None:
    """Run the command of ``args`` and print its result (text, or JSON with ``--json``).

    A result's numbers are checked before anything is written: NaN or infinite values
    raise :class:`~autobalancer.errors.NonFiniteError` (:meth:`Result.to_dict`, which
    allows only its :attr:`~autobalancer.results.Result.MISSING` keys to be missing)."""
    from autobalancer.errors import NonFiniteError
    from autobalancer.results import Result, jsonable, non_finite  # after --help (numpy)

    if getattr(args, "out", None) == "":
        raise ParameterError("--out needs a path (got an empty one)")
    result = args.func(args)
    if result is None:
        return
    if isinstance(result, Result):
        out = getattr(args, "out", None)
        values = result.to_dict()
        if out:
            result.to_csv(out)
        result = {**values, **({"csv": out} if out else {})}
    key = non_finite(result)
    if key is not None:
        raise NonFiniteError(f"the result '{key}' is not a finite number")
    if getattr(args, "json", False):
        print(json.dumps(jsonable(result), allow_nan=False))
    else:
        _print_text(jsonable(result))


if __name__ == "__main__":
    sys.exit(main())
