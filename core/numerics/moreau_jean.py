r"""Moreau-Jean time stepping for mechanical systems with set-valued Coulomb friction.

The systems are

.. math::

    M(q)\,dv = f(q, v, t)\,dt + E\,dP, \qquad
    dP_i \in -c_i(q, v, t)\,\mathrm{Sign}(v_{E,i})\,dt,

where :math:`E` selects the coordinates that carry friction and :math:`c_i \ge 0` bounds
the generalised friction force on coordinate i (for a ball: lever arm times
:math:`\mu_i |N_i|`). One step of length h (the θ-method of Moreau and Jean, with the
smooth forces linearised in the velocity):

.. math::

    q_m = q_k + \tfrac{h}{2} v_k, \qquad
    [M(q_m) - h\theta\,\partial_v f]\,(v_{k+1} - v_k) = h f(q_m, v_k, t_m) + E P,

    |P_i| \le h c_i, \quad v_{E,i} = 0 \text{ if } |P_i| < h c_i, \quad
    P_i v_{E,i} \le 0, \qquad q_{k+1} = q_m + \tfrac{h}{2} v_{k+1}.

The impulse problem (a box-constrained linear complementarity problem in the Delassus
matrix :math:`W = E^T A^{-1} E`) is solved by projected Gauss-Seidel and then *exactly*
on the active set it identifies, so a sticking coordinate has velocity exactly zero:
stick is a state of the integrator, not an approximation. The scheme is first-order
accurate through stick-slip events and needs no event location.

Everything is vectorised over a leading batch axis: many runs advance together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError

__all__ = ["FrictionalSystem", "StepResult", "dense_implicit_update", "moreau_jean_step"]


class FrictionalSystem(Protocol):
    """What the stepper needs from a model (arrays with a leading batch axis B)."""

    ndof: int
    #: indices of the coordinates that carry Coulomb friction
    frictional: NDArray

    def implicit_update(
        self, q: NDArray, v: NDArray, t: float, h: float, theta: float
    ) -> tuple[NDArray, NDArray]:
        """Solve [M - hθ ∂f/∂v] Δv = h f + E P at (q, v, t): returns Δv for P = 0,
        shape (B, d), and ∂Δv/∂P, shape (B, d, nf). :func:`dense_implicit_update`
        does it for any M and f."""

    def friction_bound(self, q: NDArray, v: NDArray, a: NDArray, t: float) -> NDArray:
        """c_i >= 0, the largest generalised friction force on each frictional coordinate
        (B, nf); ``a`` is the latest estimate of the generalised acceleration."""


@dataclass
class StepResult:
    """State after one step; ``stick[b, i]`` is True where coordinate i sticks."""

    q: NDArray
    v: NDArray
    a: NDArray
    stick: NDArray


def moreau_jean_step(
    system: FrictionalSystem,
    q: NDArray,
    v: NDArray,
    a: NDArray,
    t: float,
    h: float,
    theta: float = 0.5,
) -> StepResult:
    """Advance every run of the batch by one step of length h (s)."""
    idx = system.frictional
    q_mid = q + 0.5 * h * v
    t_mid = t + 0.5 * h
    dv_free, dv_per_impulse = system.implicit_update(q_mid, v, t_mid, h, theta)
    v_free = v[:, idx] + dv_free[:, idx]
    W = dv_per_impulse[:, idx, :]
    bound = h * system.friction_bound(q_mid, v, a, t_mid)
    impulse, stick = _solve_friction_impulse(W, v_free, bound)
    dv = dv_free + np.einsum("bdf,bf->bd", dv_per_impulse, impulse)
    v_new = v + dv
    v_new[:, idx] = np.where(stick, 0.0, v_new[:, idx])
    return StepResult(q_mid + 0.5 * h * v_new, v_new, dv / h, stick)


def dense_implicit_update(
    mass: NDArray, f: NDArray, dfdv: NDArray, frictional: NDArray, h: float, theta: float
) -> tuple[NDArray, NDArray]:
    """:meth:`FrictionalSystem.implicit_update` by a dense solve, for any system."""
    nf = frictional.size
    rhs = np.zeros((*f.shape, 1 + nf))
    rhs[..., 0] = h * f
    rhs[:, frictional, 1 + np.arange(nf)] = 1.0
    sol = np.linalg.solve(mass - h * theta * dfdv, rhs)
    return sol[..., 0], sol[..., 1:]


def _solve_friction_impulse(
    W: NDArray, v_free: NDArray, bound: NDArray, sweeps: int = 50
) -> tuple[NDArray, NDArray]:
    """Solve v = v_free + W P, |P_i| <= bound_i, P in -bound Sign(v), for every batch row.

    Projected Gauss-Seidel finds the active set; the impulses are then recomputed exactly
    on it (sticking rows: v_i = 0; slipping rows: P_i = -bound_i sign(v_i)).
    """
    nf = v_free.shape[1]
    P = np.zeros_like(v_free)
    diag = np.einsum("bii->bi", W)
    for _ in range(sweeps):
        previous = P.copy()
        for i in range(nf):
            vi = v_free[:, i].copy()
            for j in range(nf):
                vi += W[:, i, j] * P[:, j]
            P[:, i] = np.clip(P[:, i] - vi / diag[:, i], -bound[:, i], bound[:, i])
        if np.all(np.abs(P - previous) <= 1e-13 * (bound + 1e-300)):
            break
    at_bound = np.abs(P) >= bound * (1 - 1e-10)
    stick = ~at_bound
    # Exact solve on the active set: stick rows W_i P = -v_free_i, slip rows P_i fixed.
    G = np.where(stick[:, :, None], W, np.eye(nf)[None])
    r = np.where(stick, -v_free, np.sign(P) * bound)
    P = _solve_batched(G, r)
    v = v_free + np.einsum("bij,bj->bi", W, P)
    scale = np.abs(v_free) + bound * np.abs(diag) + 1e-300
    bad_stick = stick & (np.abs(P) > bound * (1 + 1e-9) + 1e-12 * scale / np.abs(diag))
    bad_slip = ~stick & (P * v > 0) & (np.abs(v) > 1e-10 * scale)
    bad = bad_stick | bad_slip
    if np.any(bad):
        raise ConvergenceError(
            f"friction impulse problem unsolved in {int(np.sum(np.any(bad, axis=1)))} run(s)"
        )
    return P, stick


def _solve_batched(G: NDArray, r: NDArray) -> NDArray:
    """Solve G x = r for a batch of small systems, (B, n, n) and (B, n).

    Gaussian elimination without pivoting, vectorised over the batch: fast for the few
    unknowns of a friction problem, whose rows are identity rows or rows of the
    diagonally dominant Delassus matrix.
    """
    G = G.copy()
    x = r.copy()
    n = x.shape[1]
    for k in range(n):
        pivot = G[:, k, k]
        for i in range(k + 1, n):
            factor = G[:, i, k] / pivot
            G[:, i, k:] -= factor[:, None] * G[:, k, k:]
            x[:, i] -= factor * x[:, k]
    for k in range(n - 1, -1, -1):
        x[:, k] = (x[:, k] - np.einsum("bj,bj->b", G[:, k, k + 1 :], x[:, k + 1 :])) / G[:, k, k]
    return x
