"""The ``autobalancer`` command line.

``autobalancer COMMAND [--preset NAME] [--set KEY=VALUE ...] [--json] [--out PATH]``

Results are printed as text, or with ``--json`` as exactly one JSON object on stdout in SI
units (rad, rad/s, m, s). Bad input exits with status 2 and one line on stderr.
Heavy modules are imported inside the commands, so ``--help`` starts fast.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from autobalancer.errors import AutobalancerError, ParameterError

__all__ = ["main"]

FRICTION_PRESET = "cd-drive"
SHAFT_PRESET = "flexible-shaft"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _preset_params(args: argparse.Namespace, model: str, default: str):
    """The parameters of ``--preset`` (default ``default``) with the ``--set`` overrides;
    the preset must be of ``model``."""
    from autobalancer.presets import load

    preset = load(args.preset or default)
    if preset.model != model:
        raise ParameterError(
            f"command '{args.command}' needs a {model} preset; '{preset.name}' is a "
            f"{preset.model} preset"
        )
    return preset.params.with_assignments(args.set or [])


def _friction_params(args: argparse.Namespace):
    return _preset_params(args, "friction", FRICTION_PRESET)


def _shaft_params(args: argparse.Namespace):
    return _preset_params(args, "flexible-shaft", SHAFT_PRESET)


def _write_csv(path: str, header: Sequence[str], columns: Sequence[Any]) -> None:
    import numpy as np

    data = np.column_stack([np.asarray(c, dtype=float).ravel() for c in columns])
    target = Path(path)
    try:
        np.savetxt(target, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    except OSError as exc:
        raise AutobalancerError(f"cannot write {target}: {exc.strerror or exc}") from None


def cmd_presets(args: argparse.Namespace) -> dict:
    from autobalancer.presets import available, load

    return {
        "presets": [
            {"name": n, "model": load(n).model, "title": load(n).title} for n in available()
        ]
    }


def cmd_frequencies(args: argparse.Namespace) -> dict:
    from autobalancer.shaft.frequencies import natural_frequencies

    params = _shaft_params(args)
    return {
        "omega": params.omega,
        "natural_frequencies": natural_frequencies(params),
        "natural_frequencies_with_balls": natural_frequencies(params, balls=True),
    }


def cmd_equilibria(args: argparse.Namespace) -> dict:
    from autobalancer.shaft.equilibria import capacity_exceeded, find_equilibria

    params = _shaft_params(args)
    found = find_equilibria(params, balls=not args.no_balls)
    return {
        "omega": params.omega,
        "balls": not args.no_balls,
        "capacity_exceeded": (not args.no_balls) and capacity_exceeded(params),
        "no_balance_reason": None if args.no_balls else found.no_balance_reason,
        "warning": found.warning,
        "equilibria": [e.to_dict() for e in found.equilibria],
    }


def cmd_stability(args: argparse.Namespace) -> dict:
    import numpy as np

    from autobalancer.shaft.equilibria import stability_sweep

    params = _shaft_params(args)
    start, stop, count = args.omega
    if start <= 0 or stop <= 0:
        raise ParameterError(f"--omega speeds must be > 0 rad/s (got {start:g}:{stop:g})")
    out = stability_sweep(params, np.linspace(start, stop, count))
    if args.out:
        _write_csv(
            args.out,
            ["omega", "max_real_eigenvalue", "stable"],
            [
                out["omega"],
                [np.nan if v is None else v for v in out["max_real_eigenvalue"]],
                np.asarray(out["stable"], dtype=int),
            ],
        )
        out["csv"] = args.out
    return out


def cmd_simulate(args: argparse.Namespace) -> dict:

    from autobalancer.profiles import SpeedProfile
    from autobalancer.shaft.response import simulate

    params = _shaft_params(args)
    profile = None
    if args.ramp is not None:
        start, duration = args.ramp
        profile = SpeedProfile.ramp(start, params.omega, duration)
    response = simulate(
        params,
        args.t_end,
        h=args.h,
        rho_inf=args.rho_inf,
        balls=not args.no_balls,
        profile=profile,
        sample=args.sample,
    )
    out = {
        "omega": params.omega,
        "profile": None if profile is None else {"times": profile.times, "speeds": profile.speeds},
        "t_end": float(response.t[-1]),
        "h": args.h,
        "rho_inf": args.rho_inf,
        "balls": not args.no_balls,
        "converged": response.converged,
        "target_function_mm2": response.target_function_mm2,
        "settled": response.settled,
    }
    if args.out:
        names = list(response.amplitudes)
        angles = response.ball_angles.reshape(response.t.size, -1)
        per = params.balls_per_balancer
        angle_names = [f"phi{j // per + 1}{j % per + 1}" for j in range(angles.shape[1])]
        extremes = [response.extremes[k][:, j] for k in names for j in (0, 1)]
        _write_csv(
            args.out,
            ["t", *names, *angle_names, *(f"{k}_{e}" for k in names for e in ("min", "max"))],
            [response.t, *(response.amplitudes[k] for k in names), *angles.T, *extremes],
        )
        out["csv"] = args.out
    return out


def cmd_friction_set(args: argparse.Namespace) -> dict:
    import numpy as np

    from autobalancer.friction.equilibrium_set import covering_friction, equilibrium_set_map

    params = _friction_params(args)
    result = equilibrium_set_map(params, args.grid)
    out = result.summary()
    out["covering_mu"] = covering_friction(params, min(args.grid, 512))
    if args.out:
        b1, b2 = np.meshgrid(result.beta1, result.beta2, indexing="ij")
        _write_csv(
            args.out,
            ["beta1", "beta2", "in_set", "amplitude"],
            [b1, b2, result.in_set.astype(int), result.amplitude],
        )
        out["csv"] = args.out
    return out


def cmd_friction_sweep(args: argparse.Namespace) -> dict:
    import numpy as np

    from autobalancer.friction.equilibrium_set import set_fraction_sweep

    params = _friction_params(args)
    if (args.omega is None) == (args.mu is None):
        raise ParameterError(
            "give exactly one of --omega START:STOP:COUNT or --mu START:STOP:COUNT"
        )
    name = "omega" if args.omega is not None else "mu"
    start, stop, count = getattr(args, name)
    values = np.linspace(start, stop, count)
    sweep = set_fraction_sweep(params, grid=args.grid, **{name: values})
    out = {
        name: sweep["value"],
        "fraction_in_set": sweep["fraction_in_set"],
        "fraction_worse_than_without": sweep["fraction_worse_than_without"],
    }
    if args.out:
        _write_csv(
            args.out,
            [name, "fraction_in_set", "fraction_worse_than_without"],
            [sweep["value"], sweep["fraction_in_set"], sweep["fraction_worse_than_without"]],
        )
        out["csv"] = args.out
    return out


def cmd_friction_equilibria(args: argparse.Namespace) -> dict:
    from autobalancer.errors import ConvergenceError
    from autobalancer.friction.equilibrium_set import damped_eigenfrequency
    from autobalancer.friction.viscous import critical_speed, viscous_equilibria

    params = _friction_params(args)
    equilibria = viscous_equilibria(params)
    try:
        w_crit: float | None = critical_speed(params)
    except ConvergenceError:
        w_crit = None
    return {
        "omega": params.omega,
        "omega_d": damped_eigenfrequency(params),
        "critical_speed": w_crit,
        "equilibria": [e.to_dict() for e in equilibria],
    }


def cmd_friction_sim(args: argparse.Namespace) -> dict:
    import numpy as np

    from autobalancer.friction.equilibrium_set import in_equilibrium_set
    from autobalancer.friction.simulation import random_initial_conditions, simulate

    params = _friction_params(args)
    if args.runs < 1:
        raise ParameterError(f"--runs must be >= 1 (got {args.runs})")
    q0, v0 = random_initial_conditions(params, args.runs, args.seed)
    workers = args.workers if args.workers else min(2, os.cpu_count() or 1)
    options = {"dt": args.dt} if args.dt is not None else {}
    result = simulate(params, q0, v0, t_end=args.t_end, workers=workers, **options)
    settled = result.settled
    inside = in_equilibrium_set(params, result.beta[settled])
    out = {
        "omega": params.omega,
        "mu": list(params.mu),
        "t_end": args.t_end,
        "dt": result.dt,
        "seed": args.seed,
        "amplitude_without_abb": result.amplitude_without_abb,
        "fraction_settled": float(np.mean(settled)),
        "fraction_settled_in_set": float(np.mean(inside)) if inside.size else None,
        "fraction_settled_worse_than_without": (
            float(np.mean(result.amplitude[settled] > result.amplitude_without_abb))
            if settled.any()
            else None
        ),
        "runs": result.runs(),
    }
    if args.out:
        _write_csv(
            args.out,
            [*(f"beta{i + 1}" for i in range(params.balls)), "amplitude", "settled"],
            [*result.beta.T, result.amplitude, settled.astype(int)],
        )
        out["csv"] = args.out
    return out


def cmd_friction_startup(args: argparse.Namespace) -> dict:
    from autobalancer.friction.startup import compare_startup

    params = _friction_params(args)
    workers = args.workers if args.workers else min(2, os.cpu_count() or 1)
    result = compare_startup(
        params, runs=args.runs, seed=args.seed, omega_final=args.omega_final, workers=workers
    )
    return result.summary()


def cmd_friction_identify(args: argparse.Namespace) -> dict:
    from autobalancer.friction.identification import friction_from_slip

    params = _friction_params(args)
    mu = friction_from_slip(
        args.omega_dot_slip,
        args.omega_slip,
        mass=params.ball_mass[0],
        race_radius=params.race_radius,
        diameter=params.ball_diameter[0],
        inertia=params.ball_inertia[0],
    )
    return {"mu": mu, "omega_dot_slip": args.omega_dot_slip, "omega_slip": args.omega_slip}


def cmd_serve(args: argparse.Namespace) -> dict | None:
    """Serve the dashboard until stopped; options left unset come from AUTOBALANCER_* variables."""
    from autobalancer.app.server import serve

    serve(
        port=args.port,
        address=args.address,
        show=False,
        allow_websocket_origin=args.allow_websocket_origin,
        num_procs=args.num_procs,
        num_threads=args.num_threads,
    )
    return None


def cmd_export(args: argparse.Namespace) -> dict | None:
    """One figure as PNG, SVG or HTML with its data as CSV next to it; or --list the names."""
    from autobalancer.app.export import FIGURES, export, split_assignments

    if args.list:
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
    fmt = args.format or Path(args.out).suffix.lstrip(".").lower()
    if fmt not in ("png", "svg", "html"):
        raise ParameterError(f"unknown format '{fmt}'; give --format png, svg or html")
    options, assignments = split_assignments(spec, args.set or [])
    params_args = argparse.Namespace(**{**vars(args), "set": assignments})
    params = (
        _shaft_params(params_args)
        if spec.model == "flexible-shaft"
        else _friction_params(params_args)
    )
    return export(args.figure, fmt, args.out, params, options)


def cmd_figures(args: argparse.Namespace) -> dict:
    """The papers' figures that exist so far, as PNG, SVG and CSV, with an index.html."""
    from autobalancer.app.export import export_papers

    return export_papers(args.out, quick=args.quick)


def _common(parser: argparse.ArgumentParser) -> None:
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
        "simulate": (cmd_simulate, "flexible shaft: time response (generalized-alpha)"),
        "friction-set": (cmd_friction_set, "equilibrium set of the dry-friction balancer"),
        "friction-sweep": (cmd_friction_sweep, "set fractions against Ω or μ (Figs. 11, 12)"),
        "friction-equilibria": (cmd_friction_equilibria, "viscous balancer: equilibria, stability"),
        "friction-sim": (cmd_friction_sim, "stick-slip runs from random initial conditions"),
        "friction-startup": (cmd_friction_startup, "direct against staged start-up"),
        "friction-identify": (cmd_friction_identify, "friction coefficient from a slip test"),
        "serve": (cmd_serve, "start the dashboard"),
        "export": (cmd_export, "write one figure as PNG, SVG or HTML, with its data as CSV"),
        "figures": (cmd_figures, "regenerate the papers' figures with an index.html"),
    }
    parsers = {}
    for name, (func, help_text) in commands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        if name not in ("serve", "export", "figures"):
            _common(p)
        parsers[name] = p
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
    parsers["stability"].add_argument(
        "--omega", type=_range, metavar="START:STOP:COUNT", required=True, help="speeds, rad/s"
    )
    for name in ("friction-set", "friction-sweep"):
        parsers[name].add_argument(
            "--grid", type=_positive_int, default=256, help="points per angle"
        )
    sweep = parsers["friction-sweep"]
    sweep.add_argument("--omega", type=_range, metavar="START:STOP:COUNT", help="speeds, rad/s")
    sweep.add_argument(
        "--mu", type=_range, metavar="START:STOP:COUNT", help="friction coefficients"
    )
    for name in ("friction-sim", "friction-startup"):
        p = parsers[name]
        p.add_argument("--runs", type=_positive_int, default=100, help="number of runs")
        p.add_argument("--seed", type=int, default=0, help="random seed (reproducible)")
        p.add_argument(
            "--workers", type=_positive_int, default=None, help="processes (default: up to 2)"
        )
    parsers["friction-startup"].set_defaults(runs=16)
    parsers["friction-startup"].add_argument(
        "--omega-final", type=_positive_float, default=None, help="operating speed, rad/s"
    )
    sim = parsers["friction-sim"]
    sim.add_argument(
        "--t-end", type=_positive_float, default=10.0, help="simulated time per run, s"
    )
    sim.add_argument("--dt", type=_positive_float, default=None, help="time step, s (5e-4)")
    ident = parsers["friction-identify"]
    ident.add_argument(
        "--omega-dot-slip", type=_finite_float, required=True, help="rad/s^2 at slip"
    )
    ident.add_argument("--omega-slip", type=_positive_float, required=True, help="rad/s at slip")
    export = parsers["export"]
    export.add_argument("--figure", metavar="NAME", help="figure name (see --list)")
    export.add_argument(
        "--format", type=str.lower, default=None, help="png, svg or html (default: from --out)"
    )
    export.add_argument("--out", metavar="PATH", help="figure file; the data go to PATH.csv")
    export.add_argument("--list", action="store_true", help="list the figure names")
    export.add_argument("--preset", help="preset name (default: the figure's model's preset)")
    export.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a preset parameter or a figure option (grid, omega_range=A:B:N, ...)",
    )
    export.add_argument("--json", action="store_true", help="print one JSON object")
    papers = parsers["figures"]
    papers.add_argument("--out", metavar="DIR", required=True, help="output folder")
    papers.add_argument("--quick", action="store_true", help="coarse grids, few runs (preview)")
    papers.add_argument("--json", action="store_true", help="print one JSON object")
    serve = parsers["serve"]
    serve.add_argument(
        "--port", type=_positive_int, default=None, help="TCP port ($AUTOBALANCER_PORT or 5006)"
    )
    serve.add_argument(
        "--address",
        default=None,
        help="address to listen on ($AUTOBALANCER_ADDRESS or 127.0.0.1; 0.0.0.0: all)",
    )
    serve.add_argument(
        "--allow-websocket-origin",
        action="append",
        default=None,
        metavar="HOST[:PORT]",
        help="host the page is opened from; comma-separated, repeatable "
        "($AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN or ADDRESS:PORT and localhost:PORT)",
    )
    serve.add_argument(
        "--num-procs",
        type=int,
        metavar="N",
        default=None,
        help="server processes, 0: one per CPU ($AUTOBALANCER_NUM_PROCS or 1)",
    )
    serve.add_argument(
        "--num-threads",
        type=int,
        metavar="N",
        default=None,
        help="threads for browser events ($AUTOBALANCER_NUM_THREADS or none)",
    )
    return parser


def _jsonable(value: Any) -> Any:
    """Plain Python values for json.dumps; non-finite floats become null."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except AutobalancerError as exc:
        print(f"autobalancer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if result is None:
        return 0
    if args.json:
        print(json.dumps(_jsonable(result), allow_nan=False))
    else:
        _print_text(_jsonable(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
