r"""Natural frequencies of the shaft at rest (paper 000, Eq. 55, generalised).

At rest and for small motion the kinetic energy is quadratic in the master velocities:

* every node's deflection carries its translating mass (support, disks, unbalances, and the
  balls if asked for);
* every disk node's slopes carry the disk's diametral inertia :math:`J_b = M_b R^2 / 4`
  (Eq. 50);
* a mass at offset :math:`c` in its station's plane (an unbalance at :math:`l`, the disk's
  eccentricity, a ball on the race) moves axially by :math:`-(c_x s_x + c_y s_y)` when the
  station tilts by the slopes :math:`s`, so it adds the rotary inertia :math:`m\,g^T g`.

With the condensed shaft stiffness :math:`K` in both planes the frequencies solve
:math:`K\phi = \omega^2 M\phi`. Eq. 55 of the paper is this matrix for its layout (with its
support term misprinted as :math:`8K_1`); ours is assembled for any layout.

**Rigid and flexible coordinates.** A stiff shaft on soft supports has a few nearly
rigid-body modes (bounce and rocking on the springs) far below the bending modes. Solved
as it stands, the problem loses them twice: the entries of :math:`K = K_\mathrm{s} +
K_\mathrm{shaft}` (:mod:`.beam`) round by :math:`\epsilon|K_\mathrm{shaft}|`, which
exceeds the support stiffness for a stiff enough shaft, and a symmetric eigensolver's
absolute error is about :math:`\epsilon\,\lambda_\max`, so the relative error of
:math:`\lambda_\min` is :math:`\epsilon\,\lambda_\max/\lambda_\min`
(:math:`\lambda = \omega^2`). Both grow with the bending stiffness. So in each plane
the masters :math:`u` are written as

.. math:: u = T \begin{bmatrix} a \\ b \end{bmatrix}, \qquad
    T = \begin{bmatrix} r_1 & r_2 & F \end{bmatrix},

where :math:`r_1, r_2` are the rigid shaft on two supports at :math:`z_1 \ne z_2`
(deflection :math:`w(z) = a_1 (z_2 - z)/(z_2 - z_1) + a_2 (z - z_1)/(z_2 - z_1)`:
:math:`a_{1,2}` are those supports' deflections, m) and :math:`F` selects all other
masters (:math:`b`: their deflection and slope relative to that chord). Since
:math:`K_\mathrm{shaft} r_i = 0`, exactly and without any cancellation

.. math:: \tilde K = T^T K T = T^T K_\mathrm{s} T + \begin{bmatrix} 0 & 0 \\
    0 & K_{\mathrm{shaft},FF} \end{bmatrix}, \qquad \tilde M = T^T M T,

with :math:`K_{\mathrm{shaft},FF}` the shaft pinned at the two supports (rows and columns
of their deflections struck out); on two supports :math:`T^T K_\mathrm{s} T =
\operatorname{diag}(K_1, K_2) \oplus 0`.

**Jacobi SVD.** With Cholesky factors :math:`\tilde K = L_K L_K^T` (the rigid block
first: its pivots are the supports' own, which so survive any bending stiffness) and
:math:`\tilde M = L_M L_M^T`, the pencil is
:math:`G G^T = L_M^{-1}\tilde K L_M^{-T}` with :math:`G = L_M^{-1} L_K`, and the natural
frequencies are the singular values :math:`\omega_i = \sigma_i(G)` (rad/s, no square
root, no :math:`\omega^2` over- or underflow). They are computed by LAPACK's preconditioned
one-sided Jacobi SVD ``dgejsv`` (Drmač and Veselić 2008) in its mode for
:math:`G = D_1 B D_2` with arbitrary diagonal gradings (here: the masses on the rows, the
support and bending stiffness on the columns): its relative error is about
:math:`\epsilon\,\kappa(B)`, for every singular value and whatever the gradings, where a
symmetric eigensolver gives :math:`\epsilon\,\lambda_\max/\lambda`. Should it not
converge, the eigenvalues are taken from the two classical formulations instead, each where
it is accurate: the direct :math:`\tilde K\psi = \lambda\tilde M\psi` (absolute error
:math:`\epsilon\lambda_\max`) for :math:`\lambda \ge \sqrt{\lambda_\min\lambda_\max}` and
the reciprocal :math:`\tilde M\psi = \mu\tilde K\psi`, :math:`\mu = 1/\lambda` (absolute
error :math:`\epsilon\mu_\max`) below. Measured accuracy: docs/shaft-model.md, Sec. 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cholesky, eigh
from scipy.linalg.lapack import dgejsv

from autobalancer.errors import ParameterError
from autobalancer.results import Result, Table
from autobalancer.shaft.layout import Layout, layout
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "NaturalFrequencies",
    "frequencies",
    "natural_frequencies",
    "rest_mass_matrix",
    "rigid_flexible_basis",
    "split_stiffness_matrix",
    "stiffness_matrix",
]


def stiffness_matrix(lay: Layout) -> NDArray:
    """Condensed shaft stiffness of both planes, block-diagonal, SI (N/m, N, N m)."""
    return _both_planes(lay.beam.stiffness)


def rest_mass_matrix(params: ShaftParams, lay: Layout, *, balls: bool = False) -> NDArray:
    """Mass matrix over the masters of both planes at rest, for small motion, SI."""
    m = lay.plane_size
    D, S = lay.beam.deflection_map, lay.beam.slope_map
    M = np.zeros((2 * m, 2 * m))
    node_mass = np.zeros(lay.nodes)
    np.add.at(node_mass, list(lay.support_node), params.support_mass)
    np.add.at(node_mass, list(lay.disk_node), params.disk_mass)
    tilt = [
        *zip(lay.disk_node, params.disk_diametral_inertia, strict=True),
        *(
            (k, 0.25 * mass * R**2)
            for k, mass, R in zip(
                lay.balancer_node, params.balancer_mass, params.balancer_radius, strict=True
            )
        ),
    ]
    for k, J in tilt:
        M[:m, :m] += J * np.outer(S[k], S[k])
        M[m:, m:] += J * np.outer(S[k], S[k])
    offsets: list[tuple[int, float, float, float]] = []  # (node, mass, c_x, c_y)
    for j, k in enumerate(lay.balancer_node):
        mass = params.balancer_mass[j]
        node_mass[k] += mass
        offsets.append((k, mass, params.balancer_eccentricity[j], 0.0))
        if balls:
            p = params.balls_per_balancer
            node_mass[k] += p * params.ball_mass[j]
            race = params.race_radius[j]
            for angle in 2 * np.pi * np.arange(p) / p:
                offsets.append((k, params.ball_mass[j], race * np.cos(angle), race * np.sin(angle)))
    for t, k in enumerate(lay.unbalance_node):
        node_mass[k] += params.unbalance_mass[t]
        ecc, gamma = params.unbalance_eccentricity[t], params.unbalance_angle[t]
        offsets.append((k, params.unbalance_mass[t], ecc * np.cos(gamma), ecc * np.sin(gamma)))
    for k in range(lay.nodes):
        M[:m, :m] += node_mass[k] * np.outer(D[k], D[k])
        M[m:, m:] += node_mass[k] * np.outer(D[k], D[k])
    for k, mass, cx, cy in offsets:
        g = np.concatenate([cx * S[k], cy * S[k]])
        M += mass * np.outer(g, g)
    M += _both_planes(lay.translational_mass + lay.rotary_mass)  # the shaft's own
    return 0.5 * (M + M.T)


def _reference_supports(lay: Layout) -> tuple[int, int]:
    """The first two supports at distinct nodes (indices into the supports)."""
    nodes = lay.support_node
    second = next(i for i in range(1, len(nodes)) if nodes[i] != nodes[0])
    return 0, second


def rigid_flexible_basis(lay: Layout) -> NDArray:
    r"""Basis :math:`T = [r_1\; r_2\; F]` of one plane's masters, shape (m, m), dimensionless
    and 1/m.

    Column 0 (1) is the rigid shaft with unit deflection at the first support, at
    :math:`z_1`, (the first other support, at :math:`z_2`) and none at the other:
    deflection masters :math:`(z_2 - z_k)/(z_2 - z_1)` (:math:`(z_k - z_1)/(z_2 - z_1)`),
    slope masters :math:`-1/(z_2 - z_1)` (:math:`1/(z_2 - z_1)`). The other columns are the
    unit vectors of all masters except those two support deflections, in master order.
    """
    a, b = (lay.z[lay.support_node[i]] for i in _reference_supports(lay))
    T = np.zeros((lay.plane_size, lay.plane_size))
    for i, (kind, k) in enumerate(lay.beam.masters):
        if kind == "w":
            T[i, 0], T[i, 1] = (b - lay.z[k]) / (b - a), (lay.z[k] - a) / (b - a)
        else:
            T[i, 0], T[i, 1] = -1.0 / (b - a), 1.0 / (b - a)
    others = _flexible_masters(lay)
    T[others, 2 + np.arange(len(others))] = 1.0
    return T


def split_stiffness_matrix(lay: Layout) -> NDArray:
    r"""One plane's stiffness in the basis of :func:`rigid_flexible_basis`, SI (N/m, N, N m).

    :math:`\tilde K = T^T K_\mathrm{s} T + (0 \oplus K_{\mathrm{shaft},FF})`: the shaft
    does not resist the rigid motions, so its part needs no product with :math:`T` and
    suffers no cancellation; the supports' part is small and exact. With two supports it
    is :math:`\operatorname{diag}(K_1, K_2) \oplus K_{\mathrm{shaft},FF}`.
    """
    beam = lay.beam
    T = rigid_flexible_basis(lay)
    rows = T[list(beam.support_masters)]  # (supports, m)
    out = rows.T @ (np.asarray(beam.support_stiffness)[:, None] * rows)
    others = _flexible_masters(lay)
    out[2:, 2:] += beam.shaft_stiffness[np.ix_(others, others)]
    return 0.5 * (out + out.T)


def _flexible_masters(lay: Layout) -> list[int]:
    """Indices of the masters other than the two reference support deflections."""
    reference = [lay.beam.support_masters[i] for i in _reference_supports(lay)]
    return [i for i in range(lay.plane_size) if i not in reference]


def _split_stiffness_factor(lay: Layout) -> NDArray:
    r"""Lower Cholesky factor of :func:`split_stiffness_matrix` (√(N/m) and so on): the
    rigid block first, so its small pivots are not lost beside the shaft's."""
    return _cholesky(split_stiffness_matrix(lay), "stiffness matrix", "stiffnesses")


def _cholesky(A: NDArray, what: str, entries: str) -> NDArray:
    """The lower Cholesky factor of the symmetric ``A``; a ParameterError where it is not
    positive definite in floating point (entries of extreme inputs far apart in scale)."""
    try:
        return cholesky(A, lower=True)
    except np.linalg.LinAlgError:
        raise ParameterError(
            f"the rotor's {what} is not positive definite in floating point: its {entries} "
            "lie too far apart in scale (values nearer their typical ranges)"
        ) from None


def _both_planes(block: NDArray) -> NDArray:
    """The block-diagonal matrix with ``block`` for the x and the y plane."""
    m = block.shape[0]
    out = np.zeros((2 * m, 2 * m))
    out[:m, :m] = out[m:, m:] = block
    return out


def _forward_substitution(L: NDArray, B: NDArray) -> NDArray:
    """L^-1 B for lower-triangular L, by plain forward substitution row by row.

    Written out because scipy's (threaded) dtrsm takes milliseconds on these small matrices
    when the cores are busy; the arithmetic is that of dtrsv.
    """
    X = np.empty_like(B)
    for i in range(L.shape[0]):
        X[i] = (B[i] - L[i, :i] @ X[:i]) / L[i, i]
    return X


def _jacobi_singular_values(G: NDArray) -> NDArray | None:
    """Singular values of G, ascending, by LAPACK dgejsv; None if it did not converge.

    JOBA='F': QR with row and column pivoting first, for G = D1 B D2 with ill-conditioned
    diagonal D1, D2; JOBR='R': the recommended range, σ_min/σ_max above about 1e-308;
    JOBT='N', JOBP='N': neither transpose nor perturb; singular values only.
    """
    sva, _, _, work, _, info = dgejsv(G, joba=2, jobu=3, jobv=3, jobr=1, jobt=0, jobp=0)
    if info != 0:
        return None
    return np.sort(sva * (work[0] / work[1]))


def _two_formulation_frequencies(K: NDArray, M: NDArray) -> NDArray:
    r"""Frequencies (rad/s, ascending) of :math:`K\phi = \omega^2 M\phi`, each eigenvalue from
    the direct or the reciprocal formulation, whichever has the smaller relative error
    estimate: :math:`\epsilon\lambda_\max/\lambda` or :math:`\epsilon\mu_\max/\mu =
    \epsilon\lambda/\lambda_\min`; where both are meaningful that is
    :math:`\lambda \gtrless \sqrt{\lambda_\min\lambda_\max}`, and a value lost in its
    formulation's error (even :math:`\le 0`) is never taken."""

    def equilibrated(factored: NDArray, other: NDArray) -> tuple[NDArray, NDArray]:
        # congruence with diag(factored)^(-1/2): the eigenvalues do not change
        d = 1.0 / np.sqrt(np.diag(factored))
        return factored * np.outer(d, d), other * np.outer(d, d)

    Md, Kd = equilibrated(M, K)
    direct = eigh(Kd, Md, eigvals_only=True)  # λ ascending
    Kr, Mr = equilibrated(K, M)
    mu = eigh(Mr, Kr, eigvals_only=True)[::-1]  # μ = 1/λ descending: λ ascending
    with np.errstate(divide="ignore"):
        reciprocal = np.where(mu > 0, 1.0 / mu, np.inf)
    use_direct = (direct / direct[-1]) * (reciprocal / reciprocal[0]) >= 1.0
    values = np.sort(np.where(use_direct, direct, reciprocal))
    return np.sqrt(np.clip(values, 0.0, None))


def natural_frequencies(params: ShaftParams, *, balls: bool = False) -> NDArray:
    r"""Natural frequencies at rest, rad/s, ascending (both bending planes: in pairs).

    :math:`K\phi = \omega^2 M\phi` with :math:`K` the condensed stiffness of both planes
    (N/m, N, N m) and :math:`M` the rest mass matrix (kg, kg m, kg m²,
    :func:`rest_mass_matrix`; with ``balls`` the balls fixed at their rest positions), solved
    as :math:`\omega_i = \sigma_i(L_M^{-1} L_K)` in the rigid/flexible basis of
    :func:`rigid_flexible_basis` (module docstring).
    """
    lay = layout(params)
    T = _both_planes(rigid_flexible_basis(lay))
    M = T.T @ rest_mass_matrix(params, lay, balls=balls) @ T
    M = 0.5 * (M + M.T)
    L_K = _both_planes(_split_stiffness_factor(lay))
    G = _forward_substitution(_cholesky(M, "mass matrix", "masses and inertias"), L_K)
    omega = _jacobi_singular_values(G)
    if omega is None:
        omega = _two_formulation_frequencies(_both_planes(split_stiffness_matrix(lay)), M)
    return omega


@dataclass(frozen=True)
class NaturalFrequencies(Result):
    """Natural frequencies of the rotor at rest (rad/s, ascending; the two bending planes
    give them in pairs): ``without_balls`` (balls removed) and ``with_balls`` (the balls
    fixed at their rest positions), at the drive speed ``omega`` of the parameters."""

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed of the parameters, rad/s",
        "natural_frequencies": "natural frequencies at rest without balls, rad/s, ascending",
        "natural_frequencies_with_balls": (
            "natural frequencies at rest with the balls fixed at their rest positions, rad/s"
        ),
    }

    omega: float
    without_balls: NDArray
    with_balls: NDArray

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "natural_frequencies": self.without_balls,
            "natural_frequencies_with_balls": self.with_balls,
        }

    def columns(self) -> Table:
        """One row per mode: mode (1..), without_balls and with_balls (rad/s; NaN where one
        list is shorter)."""
        n = max(self.without_balls.size, self.with_balls.size)
        pad = lambda a: np.concatenate([a, np.full(n - a.size, math.nan)])  # noqa: E731
        return {
            "mode": np.arange(1, n + 1),
            "without_balls": pad(self.without_balls),
            "with_balls": pad(self.with_balls),
        }


def frequencies(params: ShaftParams) -> NaturalFrequencies:
    """:func:`natural_frequencies` without and with the balls."""
    return NaturalFrequencies(
        params.omega, natural_frequencies(params), natural_frequencies(params, balls=True)
    )
