"""Where the stations sit on the shaft and which coordinates describe them.

Stations are the shaft's two ends, the starts of its sections, the supports, the disks,
the balancers and the unbalances; stations at the same position (within 1e-9 of the
shaft's length) share one node (a balancer in the plane of an unbalance, a disk on a
support). A shaft with mass has ``shaft_elements`` equal beam elements between
neighbouring stations, and so nodes between them; each element takes the cross-section
and material of the section it lies in. Every node has a deflection and a slope in each
bending plane.

On the massless shaft only the coordinates that carry inertia are masters: the deflection
of every node with a mass (supports, disks, balancers, unbalances) and the slopes of the
nodes with a balancer or a disk of diametral inertia; all others are condensed out of the
shaft (see :mod:`.beam`). A shaft with mass keeps every coordinate (each carries inertia).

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
from autobalancer.shaft.elements import ShaftMatrices, assemble, shear_coefficient
from autobalancer.shaft.params import ShaftParams

__all__ = ["Layout", "layout", "shaft_matrices"]


@dataclass(frozen=True)
class Layout:
    """Nodes, the node of every station, the condensed shaft and the shaft's inertia.

    ``translational_mass`` and ``rotary_mass`` (m, m; kg, kg m, kg m²) are one plane's
    consistent mass matrices of the shaft over the masters, of its translation (ρA) and
    of the rotation of its cross-sections (ρI; the polar inertia of a section is twice
    that); zero for the massless shaft.
    """

    z: NDArray
    support_node: tuple[int, ...]
    disk_node: tuple[int, ...]
    balancer_node: tuple[int, ...]
    unbalance_node: tuple[int, ...]
    beam: CondensedBeam
    translational_mass: NDArray
    rotary_mass: NDArray
    massive: bool

    @property
    def nodes(self) -> int:
        return self.z.size

    @property
    def station_nodes(self) -> tuple[int, ...]:
        """The node of every station, in the order of :meth:`ShaftParams.stations`."""
        return (*self.support_node, *self.balancer_node, *self.unbalance_node, *self.disk_node)

    @property
    def plane_size(self) -> int:
        """Number of master coordinates of one bending plane."""
        return len(self.beam.masters)


def bending_stiffness(params: ShaftParams) -> tuple[float, ...]:
    """EI of each section, N m²: E π (r_o⁴ - r_i⁴) / 4."""
    return tuple(
        E * math.pi * (ro**4 - ri**4) / 4.0
        for E, ro, ri in zip(
            params.youngs_modulus, params.shaft_radius, params.shaft_inner_radius, strict=True
        )
    )


def nodes_of(params: ShaftParams) -> NDArray:
    """The shaft's nodes, m: its stations and, on a shaft with mass, the element nodes."""
    L = params.shaft_length
    tol = 1e-9 * L
    stations = [0.0, L, *params.section_z, *params.support_z, *params.disk_z]
    positions = sorted({*stations, *params.balancer_z, *params.unbalance_z})
    z: list[float] = []
    for value in positions:
        if not z or value - z[-1] > tol:
            z.append(value)
    z[-1] = L
    if not params.massive:
        return np.asarray(z)
    steps = np.linspace(0.0, 1.0, params.shaft_elements + 1)[:-1]
    inner = [a + (b - a) * steps for a, b in itertools.pairwise(z)]
    return np.append(np.concatenate(inner), L)


def shaft_matrices(params: ShaftParams, nodes: NDArray) -> ShaftMatrices:
    """The free shaft's stiffness, mass and gyroscopic matrices over ``nodes`` (one plane,
    every deflection and slope), each element of its section's cross-section and material;
    Timoshenko elements with Cowper's shear coefficient if ``shear_deformation``."""
    middle = 0.5 * (nodes[1:] + nodes[:-1])
    section = np.searchsorted(np.asarray(params.section_z), middle, side="right") - 1

    def per_element(values: tuple[float, ...]) -> NDArray:
        return np.asarray(values)[section]

    E, G = per_element(params.youngs_modulus), per_element(params.shear_modulus)
    ro, ri = per_element(params.shaft_radius), per_element(params.shaft_inner_radius)
    kappa = shear_coefficient(E, G, ro, ri) if params.shear_deformation else None
    rho = per_element(params.shaft_density)
    return assemble(nodes, E, G, rho, ro, ri, shear_factor=kappa)


def layout(params: ShaftParams) -> Layout:
    """Nodes of the shaft for these parameters and the condensed beam over them."""
    nodes = nodes_of(params)

    def node_of(value: float) -> int:
        return int(np.argmin(np.abs(nodes - value)))

    support_node = tuple(node_of(v) for v in params.support_z)
    disk_node = tuple(node_of(v) for v in params.disk_z)
    balancer_node = tuple(node_of(v) for v in params.balancer_z)
    unbalance_node = tuple(node_of(v) for v in params.unbalance_z)
    massive = params.massive
    keep_w = np.full(nodes.size, massive)
    keep_t = np.full(nodes.size, massive)
    loaded = [
        *(k for k, m in zip(support_node, params.support_mass, strict=True) if m > 0),
        *(k for k, m in zip(disk_node, params.disk_mass, strict=True) if m > 0),
        *balancer_node,
        *unbalance_node,
    ]
    keep_w[loaded] = True
    tilting = [k for k, J in zip(disk_node, params.disk_diametral_inertia, strict=True) if J > 0]
    keep_t[[*balancer_node, *tilting]] = True
    shaft = shaft_matrices(params, nodes)
    supports = list(zip(support_node, params.support_stiffness, strict=True))
    beam = condensed_beam(nodes, shaft.stiffness, supports, keep_w, keep_t)
    m = len(beam.masters)
    translation = rotation = np.zeros((m, m))
    if massive:  # every coordinate is a master: (w0, θ0, w1, θ1, ...)
        rotation = shaft.gyroscopic / 2  # ρI R (the polar 2ρI R)
        translation = shaft.mass - rotation
    return Layout(
        nodes,
        support_node,
        disk_node,
        balancer_node,
        unbalance_node,
        beam,
        translation,
        rotation,
        massive,
    )
