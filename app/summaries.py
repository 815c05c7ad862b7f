"""The summaries next to the dashboard's plots, as Markdown tables: the equilibrium-set map,
the start-up comparison, the shaft's balanced state and the end of its time responses."""

from __future__ import annotations

import math

import numpy as np

from autobalancer.friction.equilibrium_set import EquilibriumSetMap
from autobalancer.friction.params import FrictionParams
from autobalancer.friction.simulation import StickSlipResult
from autobalancer.friction.startup import StartupComparison
from autobalancer.friction.viscous import ViscousEquilibrium
from autobalancer.naming import TARGET_STATIONS
from autobalancer.results import Table
from autobalancer.shaft.equilibria import EquilibriumSet, ShaftEquilibrium
from autobalancer.shaft.params import ShaftParams
from autobalancer.views.figures import UM_PER_M, target_function_mm2

__all__ = ["response_summary", "shaft_summary", "startup_markdown", "summary_markdown"]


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
                f"{settled} of {rests.settled.size} at rest within {rests.t_max:g} s, "
                f"{worse} of them worse than without balancer",
            )
        )
    lines = ["| result | value |", "|:--|--:|"]
    lines += [f"| {name} | {value} |" for name, value in rows]
    return "\n".join(lines)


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


def response_summary(table: Table) -> str:
    """The end of the time responses as a Markdown table (mm, mm², deg)."""
    end = {k: float(np.asarray(v)[-1]) for k, v in table.items()}
    rows = [("at t", f"{end['t']:.3g} s")]
    for suffix, run in (("", "with balls"), ("_free", "without balls")):
        radii = ", ".join(f"{end[k + suffix] * 1e3:.3g}" for k in TARGET_STATIONS)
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
