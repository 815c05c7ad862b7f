"""Where the stations sit on the shaft and which coordinates describe them.

Nodes are the distinct axial positions of the two supports (z = 0 and z = L), the
balancers and the unbalances; stations at the same position share one node (a balancer
in the plane of an unbalance, two balancers at one z). A shaft with mass (density > 0)
has ``shaft_elements`` equal beam elements between neighbouring stations, and so nodes
between them. Every node has a deflection in each bending plane. On the massless shaft a
node that carries a balancer disk also keeps its two slopes as coordinates and all other
slopes are condensed out of the shaft (see :mod:`.beam`); a shaft with mass keeps every
slope (each carries rotary inertia).

Master coordinates of one plane are ordered node by node: ``w_k``, then ``theta_k`` where
kept. The 3-D coordinate vector is ``(x-plane masters, y-plane masters, ball angles)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft.beam import CondensedBeam, condensed_beam
from autobalancer.shaft.elements import assemble
from autobalancer.shaft.params import ShaftParams

__all__ = ["Layout", "layout"]


@dataclass(frozen=True)
class Layout:
    """Nodes, the node of every station, the condensed shaft and the shaft's inertia.

    ``translational_mass`` and ``rotary_mass`` (m, m; kg, kg m, kg m²) are one plane's
    consistent mass matrices of the shaft over the masters, of its translation (ρA) and
    of the rotation of its cross-sections (ρI; the polar inertia of a section is twice
    that); zero for the massless shaft.
    """

    z: NDArray
    balancer_node: tuple[int, ...]
    unbalance_node: tuple[int, ...]
    beam: CondensedBeam
    translational_mass: NDArray
    rotary_mass: NDArray

    @property
    def nodes(self) -> int:
        return self.z.size

    @property
    def support_node(self) -> tuple[int, int]:
        return 0, self.z.size - 1

    @property
    def plane_size(self) -> int:
        """Number of master coordinates of one bending plane."""
        return len(self.beam.masters)


def bending_stiffness(params: ShaftParams) -> float:
    """EI of the solid circular shaft, N m^2: E π r^4 / 4."""
    return params.youngs_modulus * math.pi * params.shaft_radius**4 / 4.0


def layout(params: ShaftParams) -> Layout:
    """Nodes of the shaft for these parameters and the condensed beam over them."""
    L = params.shaft_length
    tol = 1e-9 * L
    positions = sorted({0.0, L, *params.balancer_z, *params.unbalance_z})
    z: list[float] = []
    for value in positions:
        if not z or value - z[-1] > tol:
            z.append(value)
    z[-1] = L
    stations = np.asarray(z)
    massive = params.shaft_density > 0
    if massive:  # equal elements between neighbouring stations
        n = params.shaft_elements
        steps = np.linspace(0.0, 1.0, n + 1)[:-1]
        inner = [a + (b - a) * steps for a, b in itertools.pairwise(stations)]
        nodes = np.append(np.concatenate(inner), L)
    else:
        nodes = stations

    def node_of(value: float) -> int:
        return int(np.argmin(np.abs(nodes - value)))

    balancer_node = tuple(node_of(v) for v in params.balancer_z)
    unbalance_node = tuple(node_of(v) for v in params.unbalance_z)
    keep = np.full(nodes.size, massive)
    keep[list(balancer_node)] = True
    beam = condensed_beam(nodes, bending_stiffness(params), params.support_stiffness, keep)
    m = len(beam.masters)
    translation = rotation = np.zeros((m, m))
    if massive:  # every slope is a master: the masters are (w0, θ0, w1, θ1, ...)
        E, rho, r = params.youngs_modulus, params.shaft_density, params.shaft_radius
        translation = assemble(nodes, E, E, rho, r, rotary_inertia=False).mass
        rotation = assemble(nodes, E, E, rho, r).gyroscopic / 2  # ρI R (the polar 2ρI R)
    return Layout(nodes, balancer_node, unbalance_node, beam, translation, rotation)
