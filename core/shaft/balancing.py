r"""Starts for Newton's method from the linear balancing problem: balanced and collinear states.

A ball of mass m on a race of radius ρ at a station whose whirl in the rotating frame is
:math:`u` (complex, m) feels the torque :math:`m\omega^2\rho\,\mathrm{Im}(\bar u\,
e^{i\varphi})` about the race (plus terms of second order in the station's tilt). So at
an equilibrium every balancer is either

* **still**: its station does not whirl (u = 0), and its p ≥ 2 balls, spread, supply the
  correction :math:`c_j = m_j\rho_j\sum_l e^{i\varphi_{jl}}` (kg m) that holds it still; or
* **collinear**: all its balls lie on the line of its station's whirl, k of them along it
  and p − k against it, supplying :math:`c_j = m_j\rho_j (2k - p) e^{i\psi_j}`.

To first order in the deflections (the shaft is linear; only the tilt kinematics is not)
the static rotating-frame equations of the deflection rows are
:math:`J u + F_0 + \sum_j G_j c_j = 0`, with the stiffness :math:`J = \partial R/\partial u`
at zero deflection (shaft, supports, :math:`-\omega^2` of every mass, the dampers'
:math:`\omega C` cross terms), the forces of the unbalances :math:`F_0` and the unit
correction forces :math:`G_j` (all three taken from the model's own residual, so they are
exact in this limit). Holding the still stations at u = 0 makes it a square linear system
for the other deflections and the corrections: the **linear balancing solution**. A plane
whose correction exceeds what its balls can give, :math:`|c_j| > p\,m_j\rho_j`, cannot be
held still. The balls' angles follow from :math:`c_j`: for two balls
:math:`\arg c_j \pm \arccos(|c_j|/2m\rho)`; for more, spread symmetrically about
:math:`\arg c_j` (a member of the continuum of equilibria that more balls allow).

A collinear plane's direction :math:`\psi_j` is unknown: the condition that each such
station's whirl lies on its balls' line, :math:`\mathrm{Im}(u_j e^{-i\psi_j}) = 0`, is a
small system in the ψ alone (one angle per collinear plane), solved by Newton's method from
a grid of directions; each distinct root is a start.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import mass_centre_offset

__all__ = ["BalancingProblem", "ball_angles_for", "collinear_starts", "linear_balancing"]


@dataclass(frozen=True)
class BalancingProblem:
    """The linear static problem :math:`J u + F_0 + \\sum_j G_j c_j = 0` at speeds (B,).

    ``J`` (B, 2m, 2m) over the deflection rows and coordinates of both planes, ``F0``
    (B, 2m) in N (N m on slope rows), ``G`` (B, nodes, 2, 2m): the residual of a unit
    correction (1 kg m) along x and along y at each balancer node; ``nodes`` the distinct
    balancer nodes, ``node_of`` the node index (into ``nodes``) of every balancer,
    ``held`` (nodes, 2) the x and y deflection coordinates of each balancer node.
    """

    J: NDArray
    F0: NDArray
    G: NDArray
    nodes: tuple[int, ...]
    node_of: tuple[int, ...]
    held: NDArray

    def solve(self, still: tuple[bool, ...], forces: NDArray) -> tuple[NDArray, NDArray]:
        """Deflections u (B, 2m) and corrections (B, nodes) complex kg m, with the ``still``
        nodes held at u = 0 and the given corrections ``forces`` (B, nodes) complex at the
        others."""
        d = self.F0.shape[1]
        B = max(self.F0.shape[0], forces.shape[0])
        held = self.held[list(np.flatnonzero(still))].ravel()
        free = np.setdiff1d(np.arange(d), held)
        rhs = np.broadcast_to(-self.F0, (B, d)).copy()
        for k in np.flatnonzero(~np.asarray(still)):
            rhs -= (
                self.G[:, k, 0] * forces[:, k, None].real
                + self.G[:, k, 1] * forces[:, k, None].imag
            )
        cols = [self.J[:, :, free]]
        for k in np.flatnonzero(still):
            cols.append(self.G[:, k].transpose(0, 2, 1))
        A = np.concatenate(cols, axis=2)
        x = _solve(A, rhs)
        u = np.zeros((B, d))
        u[:, free] = x[:, : free.size]
        c = np.broadcast_to(forces, (B, forces.shape[1])).astype(complex)
        for i, k in enumerate(np.flatnonzero(still)):
            c[:, k] = x[:, free.size + 2 * i] + 1j * x[:, free.size + 2 * i + 1]
        return u, c


def _solve(A: NDArray, b: NDArray) -> NDArray:
    """x with A x = b for a batch (B, d, d), (B, d); NaN rows where A is singular (a
    speed without a balancing solution, or parameters too far apart in scale for the
    floating-point numbers)."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.full(b.shape, np.nan)
        for k in range(A.shape[0]):
            try:
                x[k] = np.linalg.solve(A[k], b[k])
            except np.linalg.LinAlgError:
                pass
        return x


def problem(model: ShaftModel, omega: NDArray) -> BalancingProblem:
    """:class:`BalancingProblem` of a model with p ≥ 2 balls per balancer at speeds ω (B,)."""
    p = model.params
    per = p.balls_per_balancer
    lay = model.layout
    nodes = tuple(sorted(set(lay.balancer_node)))
    node_of = tuple(nodes.index(k) for k in lay.balancer_node)
    masters = lay.beam.masters
    m = model.plane
    held = np.array([[masters.index(("w", k)), m + masters.index(("w", k))] for k in nodes])
    data = compiled.pack(model)
    base = model.spread_state()
    first = [node_of.index(k) for k in range(len(nodes))]  # one balancer per node
    states = [base]
    for j in first:
        for angle in (0.0, 0.5 * np.pi):
            q = base.copy()
            q[model.ball_slice()][j * per : (j + 1) * per] = angle
            states.append(q)
    S = np.array(states)
    # At rest R is a polynomial of degree two in ω (centrifugal terms ω², the dampers' ω),
    # so three speeds give it at every speed exactly (to rounding).
    nodes_w = np.unique(omega) if omega.size <= 3 else np.linspace(omega.min(), omega.max(), 3)
    R = compiled.static_residuals(np.tile(S, (nodes_w.size, 1)), np.repeat(nodes_w, len(S)), data)
    R = _quadratic(nodes_w, R.reshape(nodes_w.size, len(S), -1)[:, :, : 2 * m], omega)
    F0 = R[:, 0]
    G = np.empty((omega.size, len(nodes), 2, 2 * m))
    for i, j in enumerate(first):
        unit = per * p.ball_mass[j] * p.race_radius[j]
        G[:, i, 0] = (R[:, 1 + 2 * i] - F0) / unit
        G[:, i, 1] = (R[:, 2 + 2 * i] - F0) / unit
    J = compiled.static_jacobians(np.tile(base, (nodes_w.size, 1)), nodes_w, data, 0)
    J = _quadratic(nodes_w, J[:, : 2 * m, : 2 * m], omega)
    return BalancingProblem(J, F0, G, nodes, node_of, held)


def _quadratic(nodes: NDArray, values: NDArray, at: NDArray) -> NDArray:
    """Values (len(at), ...) at the speeds ``at`` of the polynomial of degree two in ω (or
    less, for fewer ``nodes``) through ``values`` (len(nodes), ...) at ``nodes`` (rad/s)."""
    if nodes.size == at.size and np.array_equal(nodes, at):
        return values
    weights = np.ones((at.size, nodes.size))  # Lagrange basis
    for i, wi in enumerate(nodes):
        for j, wj in enumerate(nodes):
            if i != j:
                weights[:, i] *= (at - wj) / (wi - wj)
    return np.tensordot(weights, values, axes=1)


def _capacities(model: ShaftModel) -> NDArray:
    p = model.params
    return np.array(
        [p.balls_per_balancer * p.ball_mass[j] * p.race_radius[j] for j in range(p.balancers)]
    )


def ball_angles_for(model: ShaftModel, correction: NDArray) -> NDArray:
    """Ball angles (B, n_balls), rad, whose balls supply the corrections (B, balancers)
    complex kg m: spread symmetrically about arg c_j (all together where |c_j| is at or
    beyond the capacity p m ρ)."""
    p = model.params
    per = p.balls_per_balancer
    offsets = np.linspace(-1.0, 1.0, per) if per > 1 else np.zeros(1)
    cap = _capacities(model)
    need = np.clip(np.abs(correction) / cap, 0.0, 1.0)  # mean of cos(s o_l) wanted
    if per <= 2:
        spread = np.arccos(need)  # two balls at ±s: mean cos s
    else:
        lo, hi = np.zeros(need.shape), np.full(need.shape, np.pi)
        for _ in range(50):  # Σ cos(s o_l)/p decreases on [0, π]: bisection
            mid = 0.5 * (lo + hi)
            value = np.cos(mid[..., None] * offsets).mean(axis=-1)
            lo, hi = np.where(value > need, mid, lo), np.where(value > need, hi, mid)
        spread = 0.5 * (lo + hi)
    angles = np.angle(correction)[..., None] + spread[..., None] * offsets
    return angles.reshape(correction.shape[0], -1)


@dataclass(frozen=True)
class LinearBalancing:
    """The linear balancing solution at speeds (B,): ``correction`` (B, balancers) complex
    kg m each balancer's balls must supply, ``capacity`` (balancers,) p m ρ, ``feasible``
    (B, balancers) whether they can, and a Newton start ``state`` (B, ndof)."""

    correction: NDArray
    capacity: NDArray
    feasible: NDArray
    state: NDArray


def linear_balancing(model: ShaftModel, omega: NDArray) -> LinearBalancing:
    """The linear balancing solution of the module docstring at speeds ``omega`` (B,)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    prob = problem(model, omega)
    n_nodes = len(prob.nodes)
    u, c_node = prob.solve((True,) * n_nodes, np.zeros((omega.size, n_nodes), complex))
    cap = _capacities(model)
    share = np.array(
        [cap[j] / cap[np.array(prob.node_of) == prob.node_of[j]].sum() for j in range(cap.size)]
    )
    correction = c_node[:, list(prob.node_of)] * share
    state = np.zeros((omega.size, model.ndof))
    # Perfect balancing (every deflection within 1e-9 of the mass-centre offset e): the
    # whirl is zero, where the linear problem is exact; its round-off (~ε e) would
    # otherwise set the scale of the balls' rows in Newton's method.
    perfect = np.abs(u).max(axis=1) <= 1e-9 * mass_centre_offset(model)
    state[:, : 2 * model.plane] = np.where(perfect[:, None], 0.0, u)
    state[:, model.ball_slice()] = ball_angles_for(model, correction)
    return LinearBalancing(correction, cap, np.abs(correction) <= cap, state)


def collinear_starts(model: ShaftModel, omega: float) -> NDArray:
    """Newton starts (S, ndof) at speed ω for every equilibrium with at least one collinear
    balancer (module docstring): for every split of the balancer nodes into still and
    collinear ones and every net count n = 2k − p ≥ 0 of a collinear node's balls, each
    distinct root ψ of the reduced problem."""
    p = model.params
    per = p.balls_per_balancer
    prob = problem(model, np.array([omega]))
    n_nodes = len(prob.nodes)
    unit = np.array(
        [
            sum(
                p.ball_mass[j] * p.race_radius[j]
                for j in range(p.balancers)
                if prob.node_of[j] == i
            )
            for i in range(n_nodes)
        ]
    )
    counts = range(per % 2, per + 1, 2)  # net counts n ≥ 0 along the line
    maps: dict[tuple[bool, ...], tuple[NDArray, NDArray, NDArray, NDArray]] = {}
    starts = []
    for modes in itertools.product([None, *counts], repeat=n_nodes):
        coll = [i for i, mode in enumerate(modes) if mode is not None]
        if not coll:
            continue
        if per < 2 and len(coll) < n_nodes:
            continue  # a single ball cannot hold a station still
        still = tuple(mode is None for mode in modes)
        if still not in maps:
            maps[still] = _affine(prob, still, coll)
        u0, U, c0, Cm = maps[still]
        net = np.array([unit[i] * modes[i] for i in coll])
        grid = (8, 8, 5)[len(coll) - 1] if len(coll) <= 3 else 4  # ≤ 125 starts per root set
        held = prob.held[coll].ravel()
        for psi in _reduced_roots(u0[held], U[held], net, grid):
            F = np.stack([net * np.cos(psi), net * np.sin(psi)], axis=-1).ravel()
            q = np.zeros(model.ndof)
            q[: 2 * model.plane] = u0 + U @ F
            c_node = c0 + Cm @ F
            angles = q[model.ball_slice()].reshape(p.balancers, per)
            for j in range(p.balancers):
                i = prob.node_of[j]
                if modes[i] is None:
                    angles[j] = ball_angles_for(model, _split(c_node[i], j, prob, model))[0][
                        j * per : (j + 1) * per
                    ]
                else:
                    k = (per + modes[i]) // 2
                    angles[j] = psi[coll.index(i)] + np.pi * (np.arange(per) >= k)
            q[model.ball_slice()] = angles.ravel()
            starts.append(q)
    return np.array(starts).reshape(-1, model.ndof)


def _affine(
    prob: BalancingProblem, still: tuple[bool, ...], coll: list[int]
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The linear balancing solution with the ``still`` nodes held, as affine maps of the
    corrections F (x, y components, 2 len(coll)) at the collinear nodes ``coll``:
    deflections u = u0 + U F (m) and node corrections c = c0 + C F (complex kg m)."""
    n = len(coll)
    forces = np.zeros((2 * n + 1, len(still)), complex)
    for k in range(2 * n):
        forces[1 + k, coll[k // 2]] = 1.0 if k % 2 == 0 else 1j
    u, c = prob.solve(still, forces)
    return u[0], (u[1:] - u[0]).T, c[0], (c[1:] - c[0]).T


def _split(c_node: complex, j: int, prob: BalancingProblem, model: ShaftModel) -> NDArray:
    """Corrections (1, balancers) with balancer j's share of its node's correction."""
    cap = _capacities(model)
    same = np.array(prob.node_of) == prob.node_of[j]
    out = np.zeros((1, cap.size), complex)
    out[0, same] = c_node * cap[same] / cap[same].sum()
    return out


def _reduced_roots(a: NDArray, B: NDArray, net: NDArray, grid: int) -> list[NDArray]:
    """Distinct roots ψ (rad) of f_i = Im(z_i e^{-iψ_i}) = 0 for the collinear nodes, whose
    whirls (x, y components) are affine in their corrections, z = a + B F(ψ) with
    F_l = n_l (cos ψ_l, sin ψ_l) and the net corrections ``net`` (kg m) along their lines;
    f and its Jacobian are explicit. Newton's method from a grid of ``grid`` directions
    per node."""
    n = net.size
    psi = np.array(list(itertools.product(2 * np.pi * np.arange(grid) / grid, repeat=n)))

    def parts(x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        c, s = np.cos(x), np.sin(x)
        F = np.stack([net * c, net * s], axis=-1).reshape(x.shape[0], 2 * n)
        z = (a + F @ B.T).reshape(x.shape[0], n, 2)
        return z, c, s

    scale = np.abs(a).max() + np.abs(B).max() * np.abs(net).max() + 1e-300
    Bb = B.reshape(n, 2, n, 2)
    active = np.arange(psi.shape[0])
    for _ in range(40):
        x = psi[active]
        z, c, s = parts(x)
        f = z[..., 1] * c - z[..., 0] * s
        # ∂z_j/∂ψ_l = B_jl n_l (−sin ψ_l, cos ψ_l)
        dz = np.einsum("jalb,plb->pjal", Bb, np.stack([-net * s, net * c], axis=-1))
        J = dz[..., 1, :] * c[..., None] - dz[..., 0, :] * s[..., None]
        J[:, np.arange(n), np.arange(n)] -= z[..., 1] * s + z[..., 0] * c
        det_ok = np.abs(np.linalg.det(J)) > 1e-300
        step = np.zeros_like(x)
        step[det_ok] = np.linalg.solve(J[det_ok], -f[det_ok][..., None])[..., 0]
        psi[active] = x + np.clip(np.nan_to_num(step), -0.5, 0.5)
        moving = det_ok & (np.abs(step).max(axis=1) > 1e-13)
        active = active[moving]
        if active.size == 0:
            break
    z, c, s = parts(psi)
    good = np.abs(z[..., 1] * c - z[..., 0] * s).max(axis=1) <= 1e-12 * scale
    # distinct roots: equal where every angle agrees to 1e-6 rad (compared on a grid of
    # 1e-7 rad, and with its neighbour cell, so that no pair straddling a cell is missed)
    roots = np.mod(psi[good], 2 * np.pi)
    keys = np.round(roots / 1e-7).astype(np.int64) % round(2 * np.pi / 1e-7)
    _, first = np.unique(keys // 20, axis=0, return_index=True)
    out: list[NDArray] = []
    for x in roots[np.sort(first)]:
        if not any(np.abs(np.angle(np.exp(1j * (x - y)))).max() < 1e-6 for y in out):
            out.append(x)
    return out
