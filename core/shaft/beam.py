r"""Stiffness of the shaft on its elastic supports, condensed to the coordinates that move.

Between consecutive nodes the shaft is a beam element with the deflection :math:`w` and
slope :math:`\theta` at both ends (:mod:`.elements`: Hermite, or Timoshenko with shear;
on a massless Euler-Bernoulli shaft the deflection between loaded nodes is exactly that
cubic, paper 000, Eqs. 16-24). The elements assemble into the free shaft's stiffness
:math:`K_\mathrm{b}` over all nodes; each support adds its stiffness :math:`K_i` to the
deflection of its node. Coordinates that carry no inertia and no applied force (on the
massless shaft: the slopes of nodes without a disk, the deflections of nodes without a
mass) are condensed out statically:

.. math:: u_s = -K_{ss}^{-1} K_{sm} u_m, \qquad K = K_{mm} - K_{ms} K_{ss}^{-1} K_{sm}.

Every support's node carries a mass (:class:`~.params.ShaftParams` checks it), so the
support springs act on masters only: :math:`K_{ss}` and :math:`K_{sm}` belong to the free
shaft, the condensation does not depend on the supports, and the condensed stiffness is
exactly

.. math:: K = K_\mathrm{s} + K_\mathrm{shaft}, \qquad
    K_\mathrm{s} = \sum_i K_i\, e_{w(i)} e_{w(i)}^T,

with :math:`K_\mathrm{shaft}` the condensed free shaft, kept apart
(:attr:`CondensedBeam.shaft_stiffness`); its null space is the rigid motion
:math:`w = a + b z`, :math:`\theta = b`. For a stiff shaft the entries of :math:`K` are
about :math:`|K_\mathrm{shaft}|` and their rounding exceeds the supports' :math:`K_i` once
the shaft is stiff enough: :math:`K` alone then no longer carries the supports. Callers
that need the rigid-body modes accurately (the natural frequencies) use the two parts
separately.

The same matrices serve both bending planes (x-z and y-z) of the isotropic shaft.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError

__all__ = ["CondensedBeam", "condensed_beam"]


@dataclass(frozen=True)
class CondensedBeam:
    r"""Shaft stiffness over the master coordinates of one bending plane.

    Attributes
    ----------
    z : (N,) node positions, m, ascending, first 0 and last the shaft's length.
    masters : list of (kind, node) with kind ``"w"`` (deflection) or ``"theta"`` (slope).
    stiffness : (m, m) condensed stiffness :math:`K = K_\mathrm{s} + K_\mathrm{shaft}`, SI
        (N/m, N, N m).
    deflection_map, slope_map : (N, m) arrays: every node's deflection and slope as a linear
        function of the master coordinates.
    shaft_stiffness : (m, m) :math:`K_\mathrm{shaft}`, the condensed free shaft (no
        supports), SI; its null space is the rigid motion.
    support_masters : the master (a node's deflection) of each support, in support order.
    support_stiffness : :math:`K_i` of each support, N/m.
    """

    z: NDArray
    masters: tuple[tuple[str, int], ...]
    stiffness: NDArray
    deflection_map: NDArray
    slope_map: NDArray
    shaft_stiffness: NDArray
    support_masters: tuple[int, ...]
    support_stiffness: tuple[float, ...]

    def support_matrix(self) -> NDArray:
        r""":math:`K_\mathrm{s}` over the masters, (m, m), N/m on the support deflections."""
        m = len(self.masters)
        out = np.zeros((m, m))
        for i, k in zip(self.support_masters, self.support_stiffness, strict=True):
            out[i, i] += k
        return out


def condensed_beam(
    z: NDArray,
    free_shaft: NDArray,
    supports: Sequence[tuple[int, float]],
    keep_deflections: NDArray,
    keep_slopes: NDArray,
) -> CondensedBeam:
    """Condense the free shaft ``free_shaft`` (2N × 2N over (w0, θ0, w1, θ1, ...), SI) over
    nodes ``z`` to the kept deflections and slopes (boolean masks over the nodes), and add
    the supports, (node, stiffness N/m) each, on the deflections of their nodes (which must
    be kept).
    """
    z = np.asarray(z, dtype=float)
    n = z.size
    if n < 2 or not np.all(np.diff(z) > 0):
        raise ParameterError("shaft nodes must be at least two strictly increasing positions")
    full = np.asarray(free_shaft, dtype=float)
    if full.shape != (2 * n, 2 * n) or not np.all(np.isfinite(full)):
        raise ParameterError("the shaft's stiffness must be finite, one row per coordinate")
    keep_w = np.asarray(keep_deflections, dtype=bool)
    keep_t = np.asarray(keep_slopes, dtype=bool)
    masters: list[tuple[str, int]] = []
    master_dofs: list[int] = []
    for k in range(n):
        for kind, dof, kept in (("w", 2 * k, keep_w[k]), ("theta", 2 * k + 1, keep_t[k])):
            if kept:
                masters.append((kind, k))
                master_dofs.append(dof)
    slave_dofs = sorted(set(range(2 * n)) - set(master_dofs))
    K_shaft = full[np.ix_(master_dofs, master_dofs)]
    # every coordinate as a linear map of the masters: identity on masters, condensation
    transform = np.zeros((2 * n, len(master_dofs)))
    transform[master_dofs, np.arange(len(master_dofs))] = 1.0
    if slave_dofs:
        K_ss = full[np.ix_(slave_dofs, slave_dofs)]
        K_sm = full[np.ix_(slave_dofs, master_dofs)]
        condensation = -np.linalg.solve(K_ss, K_sm)
        transform[slave_dofs] = condensation
        K_shaft = K_shaft + K_sm.T @ condensation
    K_shaft = 0.5 * (K_shaft + K_shaft.T)
    support_masters = []
    for node, _ in supports:
        if ("w", node) not in masters:
            raise ParameterError(f"the support at z = {z[node]:g} m must be a master coordinate")
        support_masters.append(masters.index(("w", node)))
    beam = CondensedBeam(
        z=z,
        masters=tuple(masters),
        stiffness=K_shaft,
        deflection_map=transform[0::2],
        slope_map=transform[1::2],
        shaft_stiffness=K_shaft,
        support_masters=tuple(support_masters),
        support_stiffness=tuple(float(k) for _, k in supports),
    )
    object.__setattr__(beam, "stiffness", K_shaft + beam.support_matrix())
    return beam
