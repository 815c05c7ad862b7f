r"""Still balancers with three balls or more: the balls gather in groups.

A ball of a balancer whose station is held still feels, in the rotating frame, the torque
about its race (N m)

.. math:: g(\varphi) = \mathrm{Re}\big(C_0 + C_1 e^{i\varphi} + C_2 e^{2i\varphi}\big),

where :math:`C_1 \approx -i\,m\omega^2\rho\,\bar u` comes from the station's whirl u (it is
linear in u) and :math:`C_2` from the tilt of the race: a ball on a race tilted by a slope
s is nearer the axis on one diameter than on the other, so the centrifugal field pulls it
with :math:`|C_2| \sim m\omega^2\rho^2 s^2`. The coefficients are taken from the model's
own residual (a discrete Fourier transform over eight angles of a ball; the derivatives by
u by central differences, exact for a linear dependence), not from these formulas.

With two balls the station's two equations fix both ball angles. With p ≥ 3 the balls
could supply the correction :math:`c_j` that holds the station still in a (p − 2)-fold
continuum of ways, if the tilt did not act; it does, at second order in the slope, and
breaks the continuum into isolated equilibria at which the station whirls a little,
:math:`u \sim \rho s^2`, so that every ball sits at a root of the same g. A trigonometric
polynomial of degree two has at most four roots, so the balls gather in r ≤ 4 **groups**
of :math:`n_1 + \dots + n_r = p` balls at angles :math:`\alpha_i`, and an equilibrium is
(with :math:`\hat c = c_j / m\rho`, the correction in units of one ball)

.. math:: \sum_i n_i e^{i\alpha_i} = \hat c, \qquad g(\alpha_i; u) = 0 \quad (i = 1..r),

r + 2 equations in the r angles and the two components of u. Each composition
:math:`(n_1, \dots, n_r)` is solved without a search:

* r = 2: the first equation alone gives the two angles (two circles meet in at most two
  points), and the two torque conditions, linear in u, give u;
* r = 3: with :math:`\alpha_1 = t` the first equation gives the other two (two branches),
  and the three torque conditions have a solution u where the 3 × 3 determinant of
  :math:`[g_0, \partial_x g, \partial_y g](\alpha_i)` vanishes: a root in t, bracketed on a
  grid of :data:`GRID` points and refined by regula falsi (Illinois);
* r = 4 (p = 4, one ball in each group): the balls are all four roots of
  :math:`2 z^2 g = C_2 z^4 + C_1 z^3 + 2\,\mathrm{Re}(C_0) z^2 + \bar C_1 z + \bar C_2`
  (:math:`z = e^{i\varphi}`), whose sum is :math:`-C_1/C_2` (Vieta), so
  :math:`C_1(u) = -C_2\hat c`: linear in u. It is an equilibrium where all four roots lie
  on the unit circle.

These solutions of the reduced problem are Newton starts; the full equations then settle
the small changes they neglect (the correction shifts a little with u). Where the tilt is
negligible, :math:`|C_2| \le` :data:`WEAK` :math:`\rho\,|\partial C_1/\partial u|`, the
continuum is left unbroken: its members cannot be told apart within round-off. Balancers
that share a station with another balancer are not grouped (their balls see different
torques); p ≥ 5 balls in four unequal groups are not searched (docs/shaft-model.md, Sec. 3).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel

__all__ = [
    "GRID",
    "WEAK",
    "BallTorque",
    "ball_torques",
    "group_solutions",
    "grouped_starts",
    "own_station",
]

#: Points of the grid in t on which the r = 3 roots are bracketed.
GRID = 1441
#: Tilt torque |C_2| relative to ρ |∂C_1/∂u| below which a continuum counts as unbroken.
WEAK = 1e-9
_SAMPLES = 8


@dataclass(frozen=True)
class BallTorque:
    """The torque g(φ) (N m) on a ball of one balancer at one state: harmonics ``base``
    (3,) complex, :math:`C_0, C_1, C_2`, and their derivatives ``per_u`` (2, 3) by the
    station's x and y deflection (N m / m); race radius ``rho`` (m)."""

    base: NDArray
    per_u: NDArray
    rho: float

    @property
    def exact_continuum(self) -> bool:
        """Whether the tilt is too weak to break the continuum (module docstring)."""
        strong = self.rho * np.abs(self.per_u[:, 1]).max()
        return bool(abs(self.base[2]) <= WEAK * strong)

    def at(self, angles: NDArray) -> NDArray:
        """[g, ∂g/∂x, ∂g/∂y] (..., 3) at ball angles (...) rad, at the state's own u."""
        e = np.exp(1j * np.multiply.outer(angles, np.arange(3)))
        return np.real(e @ np.stack([self.base, *self.per_u], axis=1))


def _node_coordinates(model: ShaftModel, j: int) -> tuple[int, int]:
    masters = model.layout.beam.masters
    i = masters.index(("w", model.layout.balancer_node[j]))
    return i, model.plane + i


def ball_torques(
    model: ShaftModel,
    states: NDArray,
    balancers: list[int],
    omega: NDArray | None = None,
) -> list[BallTorque]:
    """:class:`BallTorque` of the first ball of each balancer in ``balancers`` at the
    matching row of ``states`` (len(balancers), ndof) and speed ``omega`` (len(balancers),
    rad/s; default the model's), from one batch of residuals."""
    p = model.params
    per = p.balls_per_balancer
    phi = 2 * np.pi * np.arange(_SAMPLES) / _SAMPLES
    rows, steps = [], []
    for q, j in zip(states, balancers, strict=True):
        ix, iy = _node_coordinates(model, j)
        h = 1e-3 * p.race_radius[j]  # g is linear in u: central differences are exact
        steps.append(h)
        for coord, sign in ((None, 0), (ix, 1), (ix, -1), (iy, 1), (iy, -1)):
            Q = np.repeat(q[None], _SAMPLES, axis=0)
            Q[:, model.ball_slice().start + j * per] = phi
            if coord is not None:
                Q[:, coord] += sign * h
            rows.append(Q)
    if not rows:
        return []
    w = np.full(len(balancers), p.omega) if omega is None else np.asarray(omega, float)
    R = compiled.static_residuals(
        np.concatenate(rows), np.repeat(w, 5 * _SAMPLES), compiled.pack(model)
    )
    out = []
    for k, j in enumerate(balancers):
        g = np.empty((5, _SAMPLES))
        for s in range(5):
            block = R[(5 * k + s) * _SAMPLES : (5 * k + s + 1) * _SAMPLES]
            g[s] = block[:, model.ball_slice().start + j * per]
        F = np.fft.fft(g, axis=1) / _SAMPLES  # g = Re(F_0 + 2 Σ_{k≥1} F_k e^{ikφ})
        C = np.concatenate([F[:, :1], 2 * F[:, 1:3]], axis=1)
        h = steps[k]
        per_u = np.stack([(C[1] - C[2]) / (2 * h), (C[3] - C[4]) / (2 * h)])
        out.append(BallTorque(C[0], per_u, float(p.race_radius[j])))
    return out


def _compositions(p: int, r: int) -> Iterator[tuple[int, ...]]:
    """Non-increasing tuples of r positive integers summing to p."""
    if r == 1:
        yield (p,)
        return
    for first in range(p - r + 1, 0, -1):
        for rest in _compositions(p - first, r - 1):
            if rest[0] <= first:
                yield (first, *rest)


def _meet(d: NDArray, a: float, b: float, sign: float) -> tuple[NDArray, NDArray, NDArray]:
    """Angles α, β with a e^{iα} + b e^{iβ} = d (two circles meeting; ``sign`` picks the
    branch) and whether they exist, for complex d (...)."""
    r = np.abs(d)
    cos = (a * a + r * r - b * b) / (2 * a * np.maximum(r, 1e-300))
    ok = (np.abs(cos) <= 1.0) & (r > 0)
    alpha = np.angle(d) + sign * np.arccos(np.clip(cos, -1.0, 1.0))
    beta = np.angle(d - a * np.exp(1j * alpha))
    return alpha, beta, ok


def _u_for(torque: BallTorque, angles: NDArray) -> NDArray:
    """The station whirl change u (2,) m at which g vanishes at every one of the r group
    ``angles`` (least squares: for r = 3 and 4 the conditions are consistent by
    construction)."""
    G = torque.at(angles)
    return np.linalg.lstsq(G[:, 1:], -G[:, 0], rcond=None)[0]


def group_solutions(
    torque: BallTorque, resultant: complex, p: int
) -> list[tuple[NDArray, NDArray]]:
    """The solutions (u (2,) m, ball angles (p,) rad) of the reduced problem of the module
    docstring for ``p`` balls whose resultant :math:`\\sum_l e^{i\\varphi_l}` must be
    ``resultant``, distinct up to the order of the balls."""
    found: list[tuple[NDArray, NDArray]] = []

    def add(groups: NDArray, counts: tuple[int, ...]) -> None:
        u = _u_for(torque, groups)
        angles = np.repeat(np.mod(groups, 2 * np.pi), counts)
        key = np.sort(angles)
        for _, other in found:
            gap = np.angle(np.exp(1j * (np.sort(other) - key)))
            if np.abs(gap).max() < 1e-9:
                return
        found.append((u, angles))

    for counts in _compositions(p, 2):
        for sign in (1.0, -1.0):
            a, b, ok = _meet(np.asarray(resultant), *counts, sign)
            if ok:
                add(np.array([a, b], dtype=float), counts)
    cases = [(c, sign) for c in _compositions(p, 3) for sign in (1.0, -1.0)]
    if cases:
        n = np.array([c for c, _ in cases], dtype=float)  # (cases, 3)
        sign = np.array([sg for _, sg in cases])

        def groups(t: NDArray, k: NDArray) -> tuple[NDArray, NDArray]:
            """The three group angles (..., 3) on the branch of case k at α_1 = t."""
            b, c, ok = _meet(resultant - n[k, 0] * np.exp(1j * t), n[k, 1], n[k, 2], sign[k])
            return np.stack([t, b, c], axis=-1), ok

        def det(t: NDArray, k: NDArray) -> NDArray:
            return np.linalg.det(torque.at(groups(t, k)[0]))

        t = np.broadcast_to(np.linspace(0.0, 2 * np.pi, GRID), (len(cases), GRID))
        k = np.broadcast_to(np.arange(len(cases))[:, None], t.shape)
        D, ok = det(t, k), groups(t, k)[1]
        at = np.nonzero(ok[:, :-1] & ok[:, 1:] & (np.sign(D[:, :-1]) * np.sign(D[:, 1:]) < 0))
        k = at[0]
        roots = _regula_falsi(lambda x: det(x, k), t[at], t[at[0], at[1] + 1], D[at])
        for root, case in zip(roots, k, strict=True):
            add(groups(np.array([root]), np.array([case]))[0][0], cases[case][0])
    if p == 4:
        _four_groups(torque, resultant, add)
    return found


def _regula_falsi(f, lo: NDArray, hi: NDArray, f_lo: NDArray) -> NDArray:
    """Roots of f (vectorised) in the brackets [lo, hi] with f(lo) = ``f_lo`` of opposite
    sign to f(hi), to 1e-12: the Illinois variant of regula falsi."""
    f_hi = f(hi)
    side = np.zeros(lo.shape, dtype=int)  # which end was moved last: -1 lo, +1 hi
    mid = 0.5 * (lo + hi)
    for _ in range(12):  # superlinear from brackets of 2π/GRID: to 1e-12 in about six
        new = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        new = np.where(np.isfinite(new) & (new > lo) & (new < hi), new, 0.5 * (lo + hi))
        change, mid = np.abs(new - mid), new
        f_mid = f(mid)
        right = np.sign(f_mid) == np.sign(f_lo)  # the root lies in [mid, hi]: move lo
        f_hi = np.where(right & (side == -1), 0.5 * f_hi, f_hi)  # hi kept twice: halve it
        f_lo = np.where(~right & (side == 1), 0.5 * f_lo, f_lo)
        lo, f_lo = np.where(right, mid, lo), np.where(right, f_mid, f_lo)
        hi, f_hi = np.where(right, hi, mid), np.where(right, f_hi, f_mid)
        side = np.where(right, -1, 1)
        if np.all(change <= 1e-12):
            break
    return mid


def _four_groups(torque: BallTorque, resultant: complex, add) -> None:
    """The r = 4 solution (one ball at each root), by Vieta's formula (module docstring)."""
    C2 = torque.base[2]
    A = np.array(
        [
            [torque.per_u[0, 1].real, torque.per_u[1, 1].real],
            [torque.per_u[0, 1].imag, torque.per_u[1, 1].imag],
        ]
    )
    rhs = -C2 * resultant - torque.base[1]
    try:
        u = np.linalg.solve(A, [rhs.real, rhs.imag])
    except np.linalg.LinAlgError:
        return
    C1 = torque.base[1] + torque.per_u[:, 1] @ u
    roots = np.roots([C2, C1, 2 * torque.base[0].real, np.conj(C1), np.conj(C2)])
    if roots.size == 4 and np.all(np.abs(np.abs(roots) - 1.0) < 1e-6):
        add(np.angle(roots), (1, 1, 1, 1))


def own_station(model: ShaftModel) -> NDArray:
    """Whether each balancer has its station to itself (balancers,) bool: only then do all
    the balls there see the same torque g."""
    nodes = model.layout.balancer_node
    return np.array([nodes.count(k) == 1 for k in nodes], dtype=bool)


def grouped_starts(
    model: ShaftModel, starts: NDArray, still: NDArray, omega: NDArray | None = None
) -> tuple[NDArray, NDArray]:
    """Every start (S, ndof) at its speed ``omega`` (S,) rad/s (default the model's)
    followed by its variants: for each combination of the group solutions of its
    balancers that are ``still`` (S, balancers) bool, have three balls or more and a
    station of their own (module docstring), the start with those balls' angles and
    station deflections. Returns the starts and the index of the start each came from."""
    w = np.full(len(starts), model.params.omega) if omega is None else np.asarray(omega, float)
    per = model.params.balls_per_balancer
    first = model.ball_slice().start
    groupable = np.asarray(still, bool) & own_station(model) if per >= 3 else np.zeros_like(still)
    still = [list(np.flatnonzero(row)) for row in groupable]
    pairs = [(k, j) for k, js in enumerate(still) for j in js]
    torques = dict(
        zip(
            pairs,
            ball_torques(
                model,
                starts[[k for k, _ in pairs]],
                [j for _, j in pairs],
                w[[k for k, _ in pairs]],
            ),
            strict=True,
        )
    )
    out, origin = [], []
    for k, q in enumerate(starts):
        out.append(q)
        origin.append(k)
        options = []
        for j in still[k]:
            torque = torques[k, j]
            phi = q[first + j * per : first + (j + 1) * per]
            solutions = (
                []
                if torque.exact_continuum
                else group_solutions(torque, complex(np.exp(1j * phi).sum()), per)
            )
            options.append(solutions or [None])
        for combo in itertools.product(*options):
            if all(c is None for c in combo):
                continue
            v = q.copy()
            for j, c in zip(still[k], combo, strict=True):
                if c is not None:
                    ix, iy = _node_coordinates(model, j)
                    v[ix] += c[0][0]
                    v[iy] += c[0][1]
                    v[first + j * per : first + (j + 1) * per] = c[1]
            out.append(v)
            origin.append(k)
    return np.array(out).reshape(-1, model.ndof), np.array(origin, dtype=int)
