r"""Unbalance response of the rotor without balls: its steady whirl against the drive speed.

Without balls the unbalances are fixed in the frame turning with the shaft (:mod:`.model`),
so the rotor's steady response to them is a state at rest in that frame,

.. math:: R(q, 0, 0;\, \omega) = 0,

solved at every speed (all speeds in one batch) from the straight shaft by the chord
method: the first step is the linear response :math:`q_1 = -K_0^{-1} R(0;\, \omega)`
with :math:`K_0 = \partial R/\partial q` at :math:`q = 0` (the shaft, the supports, the
centrifugal softening :math:`-\omega^2 M`, the supports' damping seen from the turning
frame, the disks' gyroscopic stiffening), the synchronous response that ROSS's
``run_unbalance_response`` computes in the fixed frame; then
:math:`q_{k+1} = q_k - K_0^{-1} R(q_k)` corrects the exact kinematics of the disks and of
the unbalance masses (part of the rotor here), which contracts by the factor
:math:`|K_0^{-1}(K(q) - K_0)| = O(|q|/\ell)` per step, until a step is below
:data:`~autobalancer.shaft.newton.TOL` of the state's scales. A speed where it does not
settle in :data:`CHORD_STEPS` steps (a whirl of the size of the rotor) goes on with
Newton's method (:mod:`.newton`).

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
from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.newton import TOL, Scales, newton
from autobalancer.shaft.params import ShaftParams

__all__ = ["CHORD_STEPS", "MAX_SPEEDS", "UnbalanceResponse", "unbalance_response"]

#: Most speeds of one response.
MAX_SPEEDS = 100_000
#: Chord steps before Newton's method takes over at a speed.
CHORD_STEPS = 8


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
    q = _chord(model, omegas)
    m = model.plane
    D = model.layout.beam.deflection_map[list(model.layout.station_nodes)]  # (stations, m)
    whirl = (q[:, :m] + 1j * q[:, m : 2 * m]) @ D.T
    return UnbalanceResponse(
        omega=omegas, stations=params.stations(), amplitude=np.abs(whirl), phase=np.angle(whirl)
    )


def _chord(model: ShaftModel, omegas: NDArray) -> NDArray:
    """The states at rest (speeds, ndof) of ``model`` at the speeds ``omegas`` by the
    chord method from the straight shaft, Newton's method where it does not settle
    (module docstring)."""
    data = compiled.pack(model)
    scales = Scales.of(model)
    q = np.zeros((omegas.size, model.ndof))
    K = compiled.static_jacobians(q, omegas, data, 0)
    r = compiled.static_residuals(q, omegas, data)
    done = np.zeros(omegas.size, dtype=bool)
    for _ in range(CHORD_STEPS):
        try:
            step = -np.linalg.solve(K, r[..., None])[..., 0]
        except np.linalg.LinAlgError:  # K₀ singular at a speed (an undamped critical one)
            break
        q = q + step
        q[~np.isfinite(q).all(axis=1)] = 0.0  # diverged: Newton's method starts it again
        done = np.abs(step / scales.of_states(q)).max(axis=1) <= TOL  # NaN: not done
        if done.all():
            return q
        r = compiled.static_residuals(q, omegas, data)
    left = np.flatnonzero(~done)
    found = newton(model, q[left], omega=omegas[left])
    if not found.converged.all():
        failed = np.flatnonzero(~found.converged)
        bad = left[failed]
        reason = found.reason[failed[0]] or "no convergence within the iterations"
        raise ParameterError(
            f"the unbalance response did not converge at {bad.size} of {omegas.size} speeds "
            f"(first at ω = {omegas[bad[0]]:g} rad/s: {reason})"
        )
    q[left] = found.q
    return q
