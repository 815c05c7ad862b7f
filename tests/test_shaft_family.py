"""Runs to rest over a seeded random family of rotors end where the equilibria say.

For every member of :mod:`rotor_family` (fixed seeds, so deterministic):

(a) a time response from a generic start (every station slightly displaced, the balls of
    each balancer evenly spread and turned by a random angle) runs to rest
    (:func:`~autobalancer.shaft.response.simulate_to_rest`); if it comes to rest, its
    state must be an equilibrium that :func:`~autobalancer.shaft.equilibria.equilibria`
    reports, stable and of the same kind;
(b) every reported stable equilibrium without a warning, perturbed slightly, runs to rest
    and returns to it.

A state at rest matches a reported equilibrium when both have the same kind and every
station whirl radius agrees within :data:`AMPLITUDE_RTOL` of the largest one plus the floor
of the rest criterion; at an isolated equilibrium (no eigenvalue below 1e-7 of the
largest: where more balls than a plane needs form a continuum, or the tilt breaks it only
weakly, the ball angles are free or drift too slowly to settle) the ball angles must also
agree within :data:`ANGLE_TOL` (or within what the slowest mode leaves at rest,
:func:`_angle_tol`), up to the order of the balls within a balancer. The members run in
two processes. Both (a) and (b) run also on :data:`MASSIVE_MEMBERS` members whose shaft
has its own mass (beam elements with rotary inertia).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray
from rotor_family import random_rotor

from autobalancer.errors import ConvergenceError
from autobalancer.shaft.equilibria import (
    ShaftEquilibrium,
    capacity_exceeded,
    equilibria,
    equilibrium_kind,
)
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import (
    RestResponse,
    initial_state,
    rest_scales,
    simulate_to_rest,
)

#: Members of the family (seeds 0, 1, ...).
MEMBERS = 50
#: Members of the family whose shaft has its own mass (seeds [0, MASSIVE_STREAM], ...).
MASSIVE_MEMBERS = 10
MASSIVE_STREAM = 15
#: Longest run to rest, in revolutions (the members that come to rest do so within 1900;
#: a limit cycle costs all of it).
REVOLUTIONS = 2500.0
#: Station whirl radii agree within this fraction of the largest one (plus the floor).
AMPLITUDE_RTOL = 2e-3
#: Ball angles agree within this, rad.
ANGLE_TOL = 2e-3
#: Perturbation of the ball angles (rad) and of the whirl (relative, see :func:`_nudged`).
NUDGE = (math.radians(0.3), 0.01)
#: Largest static residual at rest, relative to the force scales of :func:`_residual`.
RESIDUAL = 1e-5


@dataclass(frozen=True)
class Study:
    """One member: its parameters, the run from the generic start, the reported
    equilibria (or why they could not be computed), the runs from the perturbed stable
    ones (index into ``equilibria``, response) and the seconds each part took (run,
    equilibria, perturbed runs)."""

    seed: int
    params: ShaftParams
    run: RestResponse
    equilibria: list[ShaftEquilibrium]
    error: str | None
    returns: list[tuple[int, RestResponse]]
    seconds: tuple[float, ...]


def _max_time(params: ShaftParams) -> float:
    return REVOLUTIONS * 2 * math.pi / params.omega


def _start(params: ShaftParams, seed: int) -> tuple[NDArray, NDArray]:
    """Every station displaced by the floor r0 of the rest criterion (a thousandth of the
    offset scale e, :func:`rest_scales`), the balls of each balancer evenly spread and
    turned by a random angle, at rest."""
    model = ShaftModel(params)
    rng = np.random.default_rng([seed, 1])
    q, v = initial_state(model, deflection=_floor(params))
    turn = rng.uniform(0.0, 2 * math.pi, params.balancers)
    q[model.ball_slice()] += np.repeat(turn, params.balls_per_balancer)
    return q, v


def _floor(params: ShaftParams) -> float:
    """The floor r0 (m) of the rest criterion (:func:`rest_scales`)."""
    return rest_scales(params).floor


def _nudged(params: ShaftParams, eq: ShaftEquilibrium, seed: int) -> NDArray:
    """``eq.q`` with every ball turned by ± :data:`NUDGE` [0] (random signs) and the
    deflected shaft turned about the axis by ± :data:`NUDGE` [1] rad, stretched by
    1 ± :data:`NUDGE` [1] and shifted by :data:`NUDGE` [1] of the rest floor (so that a
    straight shaft moves too); a smooth change of the whirl, which rings no stiff local
    mode."""
    model = ShaftModel(params)
    rng = np.random.default_rng([seed, 2])
    q = eq.q.copy()
    q[model.ball_slice()] += NUDGE[0] * rng.choice((-1.0, 1.0), model.n_balls)
    turn, stretch = NUDGE[1] * rng.choice((-1.0, 1.0), 2)
    m = model.plane
    x, y = q[:m].copy(), q[m : 2 * m].copy()
    q[:m] = (1 + stretch) * (math.cos(turn) * x - math.sin(turn) * y)
    q[m : 2 * m] = (1 + stretch) * (math.sin(turn) * x + math.cos(turn) * y)
    for i, (kind, _) in enumerate(model.layout.beam.masters):
        if kind == "w":
            q[i] += NUDGE[1] * _floor(params)
    return q


def _study(seed: int, massive: bool = False) -> Study:
    rng = np.random.default_rng([seed, MASSIVE_STREAM] if massive else seed)
    params = random_rotor(rng, massive=massive)
    clock = [time.perf_counter()]
    run = simulate_to_rest(params, initial=_start(params, seed), max_time=_max_time(params))
    clock.append(time.perf_counter())
    try:
        found, error = equilibria(params), None
    except ConvergenceError as exc:  # reported by the tests, with the member
        found, error = [], str(exc)
    clock.append(time.perf_counter())
    returns = []
    for k, eq in enumerate(found):
        if eq.stable and eq.warning is None:
            start = (_nudged(params, eq, seed), np.zeros_like(eq.q))
            returns.append((k, simulate_to_rest(params, initial=start, max_time=_max_time(params))))
    clock.append(time.perf_counter())
    seconds = tuple(float(b - a) for a, b in itertools.pairwise(clock))
    return Study(seed, params, run, found, error, returns, seconds)


@pytest.fixture(scope="module")
def family() -> list[Study]:
    workers = min(2, os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        studies = list(pool.map(_study, range(MEMBERS)))
    total = np.sum([s.seconds for s in studies], axis=0)
    slowest = sorted(studies, key=lambda s: -sum(s.seconds))[:3]
    print(
        f"\nfamily of {MEMBERS} in {workers} processes; seconds of the runs from the starts, "
        f"equilibria, perturbed runs: {total[0]:.1f}, {total[1]:.1f}, {total[2]:.1f}; "
        "slowest members: "
        + "; ".join(f"{s.seed} ({sum(s.seconds):.1f} s, {s.run.reason or 'rest'})" for s in slowest)
    )
    return studies


@pytest.fixture(scope="module")
def massive_family() -> list[Study]:
    """The members with a shaft of their own mass (beam elements), gram to tonne."""
    workers = min(2, os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_study, range(MASSIVE_MEMBERS), [True] * MASSIVE_MEMBERS))


def _residual(params: ShaftParams, q: NDArray) -> float:
    """max |R(q, 0, 0)| over the rows, each relative to its force scale: ω² Σ m r over the
    point masses (N) on deflection rows, times the shaft length (N m) on slope rows, and
    m ρ² ω² of the ball (N m) on a ball's row."""
    model = ShaftModel(params)
    r = np.abs(model.static_residual(q[None])[0])
    force = params.omega**2 * sum(pt.mass * pt.radius for pt in model.points)
    scale = np.empty(model.ndof)
    for plane in (0, model.plane):
        for i, (kind, _) in enumerate(model.layout.beam.masters):
            scale[plane + i] = force if kind == "w" else force * params.shaft_length
    p = params.balls_per_balancer
    scale[model.ball_slice()] = np.repeat(
        np.asarray(params.ball_mass) * np.asarray(params.race_radius) ** 2 * params.omega**2, p
    )
    return float(np.max(r / scale))


def _same_angles(a: list[list[float]], b: list[list[float]], tol: float) -> bool:
    """Ball angles equal within ``tol`` (rad) up to 2π and the order within a balancer."""
    for x, y in zip(a, b, strict=True):
        gap = np.angle(np.exp(1j * (np.sort(np.mod(x, 2 * np.pi)) - np.sort(np.mod(y, 2 * np.pi)))))
        if np.max(np.abs(gap)) > tol:
            return False
    return True


def _angle_tol(params: ShaftParams, run: RestResponse, eq: ShaftEquilibrium) -> float:
    """:data:`ANGLE_TOL`, or more where the slowest mode of ``eq`` (|λ| least) leaves more:
    a run counts as at rest once the balls turn slower than ``run.tol`` ω, which a mode
    of rate |λ| still does Δ = run.tol ω / |λ| from its end (a margin of ten)."""
    slowest = float(np.min(np.abs(eq.eigenvalues)))
    return max(ANGLE_TOL, 10.0 * run.tol * params.omega / slowest)


def _isolated(eq: ShaftEquilibrium) -> bool:
    """No zero eigenvalue: not a point of a continuum of equilibria."""
    lam = np.abs(eq.eigenvalues)
    return bool(np.min(lam) > 1e-7 * np.max(lam))


def matches(params: ShaftParams, run: RestResponse, eq: ShaftEquilibrium) -> bool:
    """The state at rest of ``run`` is ``eq`` (module docstring)."""
    if equilibrium_kind(params, run.q) != eq.kind:
        return False
    names = list(eq.amplitudes)
    got = np.array([run.amplitudes[k] for k in names])
    want = np.array([eq.amplitudes[k] for k in names])
    tol = AMPLITUDE_RTOL * max(got.max(), want.max()) + run.scales.floor
    if np.max(np.abs(got - want)) > tol:
        return False
    if _isolated(eq):
        return _same_angles(run.ball_angles, eq.ball_angles, _angle_tol(params, run, eq))
    return True


def _gap(run: RestResponse, eq: ShaftEquilibrium) -> float:
    """Largest difference of the station whirl radii, relative to the largest radius."""
    scale = max(*run.amplitudes.values(), *eq.amplitudes.values(), run.scales.floor)
    return max(abs(run.amplitudes[k] - a) for k, a in eq.amplitudes.items()) / scale


def _member(s: Study) -> str:
    """Which member came to rest where, for failure messages."""
    p, run = s.params, s.run
    return (
        f"seed {s.seed} (n{p.balancers} p{p.balls_per_balancer} q{p.unbalances}): "
        f"{equilibrium_kind(p, run.q)} at rest after "
        f"{run.t_rest * p.omega / (2 * math.pi):.0f} revolutions, whirl "
        f"{max(run.amplitudes.values()):.3g} m, balls at "
        f"{np.round(np.degrees(run.ball_angles), 2).tolist()} deg"
    )


def _nearest(s: Study, found: list[ShaftEquilibrium]) -> str:
    """What was reported near the state at rest of ``s``."""
    if s.error:
        return f"equilibria failed: {s.error}"
    if found:
        w = s.params.omega
        return "matching reported: " + ", ".join(
            f"{e.kind} stable={e.stable} (max Re λ/ω {e.max_real_eigenvalue / w:.2g})"
            for e in found
        )
    kind = equilibrium_kind(s.params, s.run.q)
    same = [e for e in s.equilibria if e.kind == kind]
    if not same:
        return f"none of the {len(s.equilibria)} reported is {kind}"
    e = min(same, key=lambda e: _gap(s.run, e))
    return (
        f"none of the {len(s.equilibria)} reported matches; nearest {kind}: whirl gap "
        f"{_gap(s.run, e):.1e}, stable={e.stable}, balls at "
        f"{np.round(np.degrees(e.ball_angles), 2).tolist()} deg"
    )


def test_family_covers_laboratory_rigs_to_machines():
    """The members span the intended classes and scales (without running anything)."""
    members = [random_rotor(np.random.default_rng(seed)) for seed in range(MEMBERS)]
    speed = np.array([p.omega / natural_frequencies(p, balls=True)[0] for p in members])
    mass = np.array([sum(pt.mass for pt in ShaftModel(p).points) for p in members])
    assert np.sum(speed < 1) >= 3 and np.mean(speed > 1.3) >= 0.7
    assert sum(capacity_exceeded(p) for p in members) >= 3
    assert {p.balancers for p in members} == {1, 2, 3}
    assert {p.balls_per_balancer for p in members} == {2, 3, 4}
    assert {p.unbalances for p in members} == {1, 2, 3}
    assert mass.min() < 0.01 and mass.max() > 1000  # grams to tonnes
    assert min(p.shaft_length for p in members) < 0.05  # centimetres to metres
    assert max(p.shaft_length for p in members) > 2
    assert max(p.youngs_modulus[0] for p in members) > 1e15  # nearly rigid laboratory shafts


def _disagreements(members: list[Study]) -> list[str]:
    """The members of ``members`` that came to rest where no stable reported equilibrium
    of their kind is, with what was found instead."""
    failures = []
    for s in members:
        if not s.run.settled:
            continue
        residual = _residual(s.params, s.run.q)
        found = [e for e in s.equilibria if matches(s.params, s.run, e)]
        if s.error or residual > RESIDUAL or not any(e.stable for e in found):
            failures.append(f"{_member(s)}: residual {residual:.1e}; " + _nearest(s, found))
    return failures


def test_runs_to_rest_end_at_reported_stable_equilibria(family):
    """(a) and the statistics: a run that comes to rest is at a stable reported
    equilibrium of its kind, every time, with two balls per balancer and with more; enough
    of the members come to rest, balanced or not."""
    settled = [s for s in family if s.run.settled]
    kinds = {s.seed: equilibrium_kind(s.params, s.run.q) for s in settled}
    failures = _disagreements(family)
    balanced = sum(k == "balanced" for k in kinds.values())
    more = [s for s in settled if s.params.balls_per_balancer > 2]
    print(
        f"\n{len(settled)} of {len(family)} members came to rest within {REVOLUTIONS:g} "
        f"revolutions ({balanced} balanced, {len(settled) - balanced} unbalanced; "
        f"{len(more)} with three or four balls per balancer); "
        f"{1 - len(failures) / max(len(settled), 1):.0%} at a stable reported equilibrium "
        "of their kind"
    )
    assert not failures, "\n".join(failures)
    assert len(settled) - len(more) >= 10 and len(more) >= 8
    assert balanced >= 0.3 * len(family)
    assert len(settled) - balanced >= 0.1 * len(family)


def test_with_shaft_mass_runs_to_rest_end_at_reported_stable_equilibria(massive_family):
    """(a) and (b) on the members whose shaft has its own mass: every run that comes to
    rest is at a stable reported equilibrium of its kind, every perturbed stable one comes
    back; the members span grams to tonnes and most of them come to rest."""
    members = massive_family
    mass = [sum(pt.mass for pt in ShaftModel(s.params).points) for s in members]
    assert min(mass) < 0.01 and max(mass) > 1000 and all(s.params.massive for s in members)
    failures = _disagreements(members)
    returns = [(s, s.equilibria[k], run) for s in members for k, run in s.returns]
    away = [
        f"seed {s.seed}: {eq.kind} equilibrium did not come back ({run.reason or 'elsewhere'})"
        for s, eq, run in returns
        if not (run.settled and matches(s.params, run, eq))
    ]
    settled = sum(s.run.settled for s in members)
    print(f"\n{settled} of {len(members)} massive members came to rest; {len(returns)} returns")
    assert not failures, "\n".join(failures)
    assert not away, "\n".join(away)
    assert settled >= 0.6 * len(members) and len(returns) >= 0.3 * len(members)


def test_reported_stable_equilibria_attract_nearby_states(family):
    """(b): every reported stable equilibrium without a warning, perturbed, comes back."""
    returns = [(s, s.equilibria[k], run) for s in family for k, run in s.returns]
    failures = [
        f"seed {s.seed}: {eq.kind} equilibrium, balls at "
        f"{np.round(np.degrees(eq.ball_angles), 2).tolist()} deg: "
        + (
            f"at rest elsewhere, whirl gap {_gap(run, eq):.1e}, balls at "
            f"{np.round(np.degrees(run.ball_angles), 2).tolist()} deg"
            if run.settled
            else run.reason
        )
        for s, eq, run in returns
        if not (run.settled and matches(s.params, run, eq))
    ]
    print(f"\n{len(returns) - len(failures)} of {len(returns)} perturbed equilibria came back")
    assert not failures, "\n".join(failures)
    assert len(returns) >= 0.3 * len(family)
