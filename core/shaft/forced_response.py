r"""Unbalance response of the rotor without balls: its steady whirl against the drive speed.

Without balls the unbalances are fixed in the frame turning with the shaft (:mod:`.model`),
so the rotor's steady response to them is a state at rest in that frame,

.. math:: R(q, 0, 0;\, \omega) = 0,

solved at every speed by Newton's method from the straight shaft (:mod:`.newton`, all
speeds in one batch). For a small whirl its first step is already the linear response
:math:`q = -K(\omega)^{-1} R(0;\, \omega)` with :math:`K = \partial R/\partial q` (the
shaft, the supports, the centrifugal softening :math:`-\omega^2 M`, the supports' damping
seen from the turning frame, the disks' gyroscopic stiffening): the synchronous response
that ROSS's ``run_unbalance_response`` computes in the fixed frame, here with the exact
kinematics of the disks and the unbalance masses themselves part of the rotor.

In the fixed frame every node then whirls on a circle at the drive speed: of radius
:math:`|x_k + i y_k|` (m) and at the phase :math:`\arg(x_k + i y_k)` (rad) from the
direction of unbalance angle 0 (the turning frame's x axis; negative: the whirl lags
behind it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.results import Result, Table
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import newton
from autobalancer.shaft.params import ShaftParams

__all__ = ["MAX_SPEEDS", "UnbalanceResponse", "unbalance_response"]

#: Most speeds of one response.
MAX_SPEEDS = 100_000


@dataclass(frozen=True)
class UnbalanceResponse(Result):
    """The steady whirl of every station of the rotor without balls at the speeds
    ``omega`` (rad/s): ``amplitude`` (speeds, stations) whirl radius (m) and ``phase``
    (rad, from unbalance angle 0), in the order of ``stations`` (name → position, m)."""

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speeds, rad/s",
        "stations": "position of each station (rs1.., rb1.., rim1.., rd1..), m",
        "amplitude": "whirl radius of each station at each speed (speeds × stations), m",
        "phase": "phase of each station's whirl from unbalance angle 0, rad",
    }

    omega: NDArray
    stations: dict[str, float]
    amplitude: NDArray
    phase: NDArray

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "stations": self.stations,
            "amplitude": self.amplitude,
            "phase": self.phase,
        }

    def columns(self) -> Table:
        """One row per speed: ``omega`` (rad/s), every station's whirl radius (m, its
        name) and phase (rad, ``<name>_phase``)."""
        table: Table = {"omega": self.omega}
        for i, name in enumerate(self.stations):
            table[name] = self.amplitude[:, i]
        for i, name in enumerate(self.stations):
            table[f"{name}_phase"] = self.phase[:, i]
        return table


def unbalance_response(params: ShaftParams, omegas: NDArray) -> UnbalanceResponse:
    """The steady whirl of the rotor of ``params`` without its balls at the drive speeds
    ``omegas`` (rad/s, > 0; module docstring). Raises
    :class:`~autobalancer.errors.ParameterError` naming the speeds where Newton's method
    does not converge, and why."""
    omegas = np.asarray(omegas, dtype=float).ravel()
    if not 1 <= omegas.size <= MAX_SPEEDS or not np.all(np.isfinite(omegas) & (omegas > 0)):
        raise ParameterError(
            f"the speeds must be 1 to {MAX_SPEEDS} finite values > 0 rad/s (got {omegas.size})"
        )
    model = ShaftModel(params, balls=False)
    found = newton(model, np.zeros((omegas.size, model.ndof)), omega=omegas)
    if not found.converged.all():
        bad = np.flatnonzero(~found.converged)
        reason = found.reason[bad[0]] or "no convergence within the iterations"
        raise ParameterError(
            f"the unbalance response did not converge at {bad.size} of {omegas.size} speeds "
            f"(first at ω = {omegas[bad[0]]:g} rad/s: {reason})"
        )
    m = model.plane
    D = model.layout.beam.deflection_map[list(model.layout.station_nodes)]  # (stations, m)
    whirl = (found.q[:, :m] + 1j * found.q[:, m : 2 * m]) @ D.T
    return UnbalanceResponse(
        omega=omegas, stations=params.stations(), amplitude=np.abs(whirl), phase=np.angle(whirl)
    )
