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
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigh

from autobalancer.shaft.layout import Layout, layout
from autobalancer.shaft.params import ShaftParams

__all__ = ["natural_frequencies", "rest_mass_matrix", "stiffness_matrix"]


def stiffness_matrix(lay: Layout) -> NDArray:
    """Condensed shaft stiffness of both planes, block-diagonal, SI."""
    K = lay.beam.stiffness
    m = K.shape[0]
    out = np.zeros((2 * m, 2 * m))
    out[:m, :m] = K
    out[m:, m:] = K
    return out


def rest_mass_matrix(params: ShaftParams, lay: Layout, *, balls: bool = False) -> NDArray:
    """Mass matrix over the masters of both planes at rest, for small motion, SI."""
    m = lay.plane_size
    D, S = lay.beam.deflection_map, lay.beam.slope_map
    M = np.zeros((2 * m, 2 * m))
    node_mass = np.zeros(lay.nodes)
    node_mass[0] += params.support_mass[0]
    node_mass[-1] += params.support_mass[1]
    offsets: list[tuple[int, float, float, float]] = []  # (node, mass, c_x, c_y)
    for j, k in enumerate(lay.balancer_node):
        mass, R = params.balancer_mass[j], params.balancer_radius[j]
        node_mass[k] += mass
        J = 0.25 * mass * R**2
        M[:m, :m] += J * np.outer(S[k], S[k])
        M[m:, m:] += J * np.outer(S[k], S[k])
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
    return 0.5 * (M + M.T)


def natural_frequencies(params: ShaftParams, *, balls: bool = False) -> NDArray:
    """Natural frequencies at rest, rad/s, ascending (both bending planes: in pairs)."""
    lay = layout(params)
    values = eigh(
        stiffness_matrix(lay), rest_mass_matrix(params, lay, balls=balls), eigvals_only=True
    )
    return np.sqrt(np.clip(values, 0.0, None))
