r"""Shapes along the shaft at one speed: the mode shapes and the deflected (whirl) shape.

Between two neighbouring nodes :math:`z_k < z_{k+1}` (:mod:`.layout`) the deflection of one
bending plane is the Hermite cubic of the nodes' deflections :math:`w` and slopes
:math:`\theta`, with :math:`a = z_{k+1} - z_k` and :math:`\xi = (z - z_k)/a`:

.. math::

    w(z) = (1 - 3\xi^2 + 2\xi^3)\,w_k + a(\xi - 2\xi^2 + \xi^3)\,\theta_k
         + (3\xi^2 - 2\xi^3)\,w_{k+1} + a(\xi^3 - \xi^2)\,\theta_{k+1}.

On the massless shaft this is exact (an unloaded span of a beam bends as a cubic; the
condensed slopes are those of the assembled beam, :mod:`.beam`); on a shaft with mass it
is the beam elements' own interpolation. Both planes share it, so the complex deflection
:math:`c(z) = x(z) + i y(z)` in the frame turning with the shaft is the same linear map of
the masters' :math:`x + iy` (:func:`along`).

* **Mode shapes** (:func:`mode_shapes`): the modes of the Campbell diagram
  (:mod:`.campbell_diagram`) at the parameters' speed, the lowest first. A mode's
  dominant circle has the complex amplitude :math:`c(z)` at every :math:`z`; the shape
  drawn is :math:`\mathrm{Re}\,[c(z)/c(z_\ast)]`, with :math:`z_\ast` where :math:`|c|` is
  largest: 1 there, signed elsewhere (a node of the mode where it changes sign). The
  imaginary part, which damping and gyroscopic coupling leave, is small and not drawn.
* **Deflected shape** (:func:`deflected_shape`): in the turning frame a steady whirl is a
  state at rest, :math:`q^*` (an equilibrium, :mod:`.equilibria`), and :math:`|c(z)|` (m)
  is the radius at which the shaft's centre line whirls about the bearing axis at every
  :math:`z`: with the balls at the state they rest at, and without balls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.parameters import check_integer
from autobalancer.results import Result, Table
from autobalancer.shaft import compiled
from autobalancer.shaft.campbell_diagram import BALLS, kept, modes_at, states
from autobalancer.shaft.equilibria import ShaftEquilibrium, find_equilibria
from autobalancer.shaft.layout import Layout, layout
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = ["DeflectedShape", "ModeShapes", "along", "deflected_shape", "mode_shapes"]

#: Points along the shaft of a shape by default, and the most.
POINTS, MAX_POINTS = 201, 5001
#: Most modes of one :func:`mode_shapes`.
MAX_MODES = 20


def along(lay: Layout, z: NDArray) -> NDArray:
    """The deflection at the positions ``z`` (m, within [0, L]) as a linear map of one
    plane's master coordinates, (len(z), plane): the Hermite cubic of every span (module
    docstring)."""
    z = np.asarray(z, dtype=float)
    nodes = lay.z
    if z.size and (z.min() < nodes[0] - 1e-12 * nodes[-1] or z.max() > nodes[-1] * (1 + 1e-12)):
        raise ParameterError(f"positions must lie on the shaft, 0 to {nodes[-1]:g} m")
    k = np.clip(np.searchsorted(nodes, z, side="right") - 1, 0, nodes.size - 2)
    a = nodes[k + 1] - nodes[k]
    xi = np.clip((z - nodes[k]) / a, 0.0, 1.0)[:, None]
    D, S = lay.beam.deflection_map, lay.beam.slope_map
    return (
        (1 - 3 * xi**2 + 2 * xi**3) * D[k]
        + a[:, None] * (xi - 2 * xi**2 + xi**3) * S[k]
        + (3 * xi**2 - 2 * xi**3) * D[k + 1]
        + a[:, None] * (xi**3 - xi**2) * S[k + 1]
    )


def _positions(params: ShaftParams, points: int) -> NDArray:
    """``points`` equally spaced positions along the shaft and every station's, m."""
    points = check_integer("points", points, 2, MAX_POINTS)
    z = np.linspace(0.0, params.shaft_length, points)
    return np.unique(np.concatenate([z, list(params.stations().values()), params.disk_z]))


@dataclass(frozen=True)
class ModeShapes(Result):
    """The lowest modes of the rotor at one drive speed and their shapes along the shaft.

    ``shape`` is (modes, points): each mode's deflection :math:`\\mathrm{Re}[c(z)/c(z_*)]`
    (1 where it is largest, module docstring) at the positions ``z`` (m);
    ``frequency`` its whirl frequency (rad/s, fixed frame), ``forward`` its direction,
    ``log_decrement`` its logarithmic decrement (negative: it grows).
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "balls": "the balls' state: locked (at rest positions) or free (about the balanced state)",
        "z": "positions along the shaft, m",
        "frequency": "whirl frequency of each mode, fixed frame, rad/s",
        "forward": "whether each mode whirls forward (in the sense of the spin)",
        "log_decrement": "logarithmic decrement of each mode (negative: it grows)",
        "shape": "each mode's deflection along the shaft, 1 where it is largest",
        "stations": "position of each station (rs1, rs2, rb1.., rim1..), m",
    }
    #: Missing where: a mode of frequency 0.
    MISSING: ClassVar[frozenset[str]] = frozenset({"log_decrement"})

    omega: float
    balls: str
    z: NDArray
    frequency: NDArray
    forward: NDArray
    log_decrement: NDArray
    shape: NDArray
    stations: dict[str, float]

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "balls": self.balls,
            "z": self.z,
            "frequency": self.frequency,
            "forward": self.forward,
            "log_decrement": self.log_decrement,
            "shape": self.shape,
            "stations": self.stations,
        }

    def columns(self) -> Table:
        """One row per position: ``z`` (m) and ``mode1``, ``mode2``, .. (the shapes)."""
        return {"z": self.z, **{f"mode{k + 1}": s for k, s in enumerate(self.shape)}}


def mode_shapes(
    params: ShaftParams, *, balls: str = "locked", modes: int = 4, points: int = POINTS
) -> ModeShapes:
    """The ``modes`` lowest modes (by whirl frequency) at the speed ``params.omega`` with
    their shapes at ``points`` positions along the shaft (and at every station); ``balls``
    as for :func:`~autobalancer.shaft.campbell_diagram.campbell`. With ``balls="free"``
    there must be a balanced state at that speed."""
    if balls not in BALLS:
        raise ParameterError(f"balls must be one of {', '.join(BALLS)} (got {balls!r})")
    modes = check_integer("modes", modes, 1, MAX_MODES)
    z = _positions(params, points)
    model = ShaftModel(params)
    w = params.omega
    q = states(model, np.array([w]), balls)[0]
    if np.isnan(q[0]):
        raise ParameterError(
            f"no balanced state at ω = {w:g} rad/s: the modes with the balls free exist only "
            "about one (use balls='locked')"
        )
    signed, sigma, shapes = modes_at(model, compiled.pack(model), w, q, kept(model, balls))
    fixed = signed + w
    order = np.argsort(np.abs(fixed))[:modes]
    m = model.plane
    c = along(model.layout, z) @ (shapes[:m, order] + 1j * shapes[m : 2 * m, order])
    peak = c[np.argmax(np.abs(c), axis=0), np.arange(order.size)]
    frequency = np.abs(fixed[order])
    with np.errstate(divide="ignore", invalid="ignore"):
        log_decrement = -2 * math.pi * sigma[order] / frequency
    return ModeShapes(
        omega=float(w),
        balls=balls,
        z=z,
        frequency=frequency,
        forward=fixed[order] > 0,
        log_decrement=log_decrement,
        shape=(c / peak).real.T,
        stations=params.stations(),
    )


@dataclass(frozen=True)
class DeflectedShape(Result):
    """The radius (m) at which the shaft whirls at every position ``z`` (m) at one drive
    speed: ``whirl`` with the balls at the state they rest at (``state``: its kind and
    stability; NaN and ``state`` "none" when no equilibrium is found), ``whirl_without``
    without balls."""

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speed, rad/s",
        "z": "positions along the shaft, m",
        "whirl": "whirl radius with the balls at the state they rest at, m",
        "whirl_without": "whirl radius of the rotor without balls, m",
        "state": "the state with balls: balanced/unbalanced, stable/unstable (or none)",
        "stations": "position of each station (rs1, rs2, rb1.., rim1..), m",
    }
    #: Missing where: no equilibrium with balls.
    MISSING: ClassVar[frozenset[str]] = frozenset({"whirl"})

    omega: float
    z: NDArray
    whirl: NDArray
    whirl_without: NDArray
    state: str
    stations: dict[str, float]

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "z": self.z,
            "whirl": self.whirl,
            "whirl_without": self.whirl_without,
            "state": self.state,
            "stations": self.stations,
        }

    def columns(self) -> Table:
        """One row per position: ``z`` (m), ``whirl`` and ``whirl_without`` (m)."""
        return {"z": self.z, "whirl": self.whirl, "whirl_without": self.whirl_without}


def deflected_shape(
    params: ShaftParams,
    *,
    points: int = POINTS,
    found: Sequence[ShaftEquilibrium] | None = None,
) -> DeflectedShape:
    """The whirl radius along the shaft at ``points`` positions (and every station) at the
    speed ``params.omega``, with balls and without. With balls the state is the first
    stable one of the equilibria ``found`` (default: :func:`find_equilibria`'s, balanced
    before unbalanced), else the first of them (none: NaN)."""
    z = _positions(params, points)
    if found is None:
        found = find_equilibria(params).equilibria
    with_balls = next((e for e in found if e.stable), found[0] if found else None)
    without = find_equilibria(params, balls=False).equilibria
    if not without:
        raise ParameterError(f"the rotor without balls has no steady whirl at ω = {params.omega:g}")
    lay = layout(params)  # the same with balls and without: they add coordinates after
    shape, m = along(lay, z), lay.plane_size  # the shaft's
    whirl = [
        np.full(z.size, np.nan)
        if equilibrium is None
        else np.abs(shape @ (equilibrium.q[:m] + 1j * equilibrium.q[m : 2 * m]))
        for equilibrium in (with_balls, without[0])
    ]
    state = "none"
    if with_balls is not None:
        state = f"{with_balls.kind}, {'stable' if with_balls.stable else 'unstable'}"
    return DeflectedShape(
        omega=float(params.omega),
        z=z,
        whirl=whirl[0],
        whirl_without=whirl[1],
        state=state,
        stations=params.stations(),
    )
