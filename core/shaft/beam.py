r"""Stiffness of the massless Euler-Bernoulli shaft on two elastic supports.

Between consecutive stations the shaft deflection is a cubic: it is exactly a Hermite
beam element with the deflection :math:`w` and slope :math:`\theta = dw/dz` at both ends,

.. math::

    K_e = \frac{EI}{a^3}\begin{bmatrix}
        12 & 6a & -12 & 6a \\ 6a & 4a^2 & -6a & 2a^2 \\
        -12 & -6a & 12 & -6a \\ 6a & 2a^2 & -6a & 4a^2 \end{bmatrix},

assembled over the stations (paper 000, Eqs. 16-24: their piecewise cubics are these
elements). The supports add :math:`K_1, K_2` to the end deflections. A slope that carries
no inertia and no applied moment (the supports, whose bending moment is zero, and
stations without a disk) is condensed out statically:

.. math:: \theta_s = -K_{ss}^{-1} K_{sm} u_m, \qquad K = K_{mm} - K_{ms} K_{ss}^{-1} K_{sm}.

The slopes carry no support stiffness, so :math:`K_{ss}` and :math:`K_{sm}` are
proportional to :math:`EI` and the condensation does not depend on :math:`EI` nor on the
supports. The condensed stiffness is therefore exactly

.. math:: K = K_\mathrm{s} + EI\,\hat K, \qquad
    K_\mathrm{s} = K_1 e_{w_0} e_{w_0}^T + K_2 e_{w_N} e_{w_N}^T,

with :math:`\hat K` (1/m³ on deflections, 1/m² deflection-slope, 1/m on slopes) the
condensed free shaft of unit bending stiffness, assembled once and kept
(:attr:`CondensedBeam.unit_stiffness`). For a stiff shaft the entries of :math:`K` are
about :math:`EI\,|\hat K|` and their rounding, :math:`\epsilon\,EI\,|\hat K|`, exceeds
:math:`K_{1,2}` once :math:`EI` is large enough: :math:`K` alone then no longer
carries the supports. Callers that need the rigid-body modes accurately (the natural
frequencies) use :math:`K_\mathrm{s}` and :math:`\hat K` separately.

The same matrices serve both bending planes (x-z and y-z) of the isotropic shaft.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError

__all__ = ["CondensedBeam", "condensed_beam", "element_stiffness"]


def element_stiffness(EI: float, a: float) -> NDArray:
    """Hermite element stiffness (N/m, N, N m) over (w1, θ1, w2, θ2), element length a (m)."""
    return (EI / a**3) * np.array(
        [
            [12.0, 6 * a, -12.0, 6 * a],
            [6 * a, 4 * a * a, -6 * a, 2 * a * a],
            [-12.0, -6 * a, 12.0, -6 * a],
            [6 * a, 2 * a * a, -6 * a, 4 * a * a],
        ]
    )


@dataclass(frozen=True)
class CondensedBeam:
    r"""Shaft stiffness over the master coordinates of one bending plane.

    Attributes
    ----------
    z : (N,) node positions, m, ascending, first 0 and last L.
    masters : list of (kind, node) with kind ``"w"`` (deflection) or ``"theta"`` (slope).
    stiffness : (m, m) condensed stiffness :math:`K = K_\mathrm{s} + EI\,\hat K`, SI
        (N/m, N, N m).
    deflection_map, slope_map : (N, m) arrays: every node's deflection and slope as a linear
        function of the master coordinates.
    unit_stiffness : (m, m) :math:`\hat K = \partial K/\partial(EI)`, the condensed free
        shaft (no supports) of unit bending stiffness, 1/m³, 1/m², 1/m; its null space is
        the rigid motion :math:`w = a + b z`, :math:`\theta = b`.
    bending_stiffness : EI, N m².
    support_stiffness : :math:`(K_1, K_2)`, N/m, on the deflections of the first and the
        last node.
    """

    z: NDArray
    masters: tuple[tuple[str, int], ...]
    stiffness: NDArray
    deflection_map: NDArray
    slope_map: NDArray
    unit_stiffness: NDArray
    bending_stiffness: float
    support_stiffness: tuple[float, float]

    @property
    def support_masters(self) -> tuple[int, int]:
        """Indices of the two support deflections ``w_0``, ``w_N`` among the masters."""
        return self.masters.index(("w", 0)), self.masters.index(("w", self.z.size - 1))


def condensed_beam(
    z: NDArray,
    EI: float,
    support_stiffness: tuple[float, float],
    keep_slopes: NDArray,
) -> CondensedBeam:
    """Assemble the shaft over nodes ``z`` and condense the slopes not in ``keep_slopes``.

    ``keep_slopes`` is a boolean mask over the nodes; deflections are always masters.
    """
    z = np.asarray(z, dtype=float)
    n = z.size
    if n < 2 or not np.all(np.diff(z) > 0):
        raise ParameterError("shaft nodes must be at least two strictly increasing positions")
    if not (math.isfinite(EI) and EI > 0):
        raise ParameterError(f"bending stiffness EI must be > 0 (got {EI!r})")
    # the free shaft of unit EI: the condensation and K-hat do not depend on EI (see above)
    unit = np.zeros((2 * n, 2 * n))
    for k in range(n - 1):
        dofs = [2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3]
        unit[np.ix_(dofs, dofs)] += element_stiffness(1.0, z[k + 1] - z[k])

    keep = np.asarray(keep_slopes, dtype=bool)
    masters: list[tuple[str, int]] = []
    master_dofs: list[int] = []
    for k in range(n):
        masters.append(("w", k))
        master_dofs.append(2 * k)
        if keep[k]:
            masters.append(("theta", k))
            master_dofs.append(2 * k + 1)
    slave_dofs = [2 * k + 1 for k in range(n) if not keep[k]]
    K_hat = unit[np.ix_(master_dofs, master_dofs)]
    # full DOF values as a linear map of the masters: identity on masters, condensation on slaves
    transform = np.zeros((2 * n, len(master_dofs)))
    transform[master_dofs, np.arange(len(master_dofs))] = 1.0
    if slave_dofs:
        K_ss = unit[np.ix_(slave_dofs, slave_dofs)]
        K_sm = unit[np.ix_(slave_dofs, master_dofs)]
        condensation = -np.linalg.solve(K_ss, K_sm)
        transform[slave_dofs] = condensation
        K_hat = K_hat + K_sm.T @ condensation
    K_hat = 0.5 * (K_hat + K_hat.T)
    K = EI * K_hat
    first, last = 0, masters.index(("w", n - 1))
    K[first, first] += support_stiffness[0]
    K[last, last] += support_stiffness[1]
    return CondensedBeam(
        z=z,
        masters=tuple(masters),
        stiffness=K,
        deflection_map=transform[0::2],
        slope_map=transform[1::2],
        unit_stiffness=K_hat,
        bending_stiffness=float(EI),
        support_stiffness=(float(support_stiffness[0]), float(support_stiffness[1])),
    )
