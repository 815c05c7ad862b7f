r"""Campbell diagram: the rotor's natural frequencies and damping against the drive speed.

The model is written in the frame turning with the shaft (:mod:`.model`). At each speed
Ω it is linearised exactly (complex steps, :func:`~autobalancer.shaft.compiled.static_jacobians`)
about a state at rest in that frame, and :math:`(\lambda^2 M + \lambda C + K)\phi = 0` is
solved as a first-order eigenproblem. A mode :math:`e^{\lambda t}\phi`,
:math:`\lambda = \sigma + i\nu`, moves every node as :math:`z = x + iy`, the sum of a
circle turning at :math:`+\nu` (amplitude :math:`|\phi_x + i\phi_y|/2`) and one at
:math:`-\nu` (:math:`|\phi_x - i\phi_y|/2`), in the turning frame; the larger part over
the shaft's deflections gives the mode's signed frequency :math:`\nu_r = \pm\nu` there,
and in the fixed frame it whirls at

.. math:: \omega_f = \nu_r + \Omega,

forward (in the sense of the spin) where :math:`\omega_f > 0`, backward where
:math:`\omega_f < 0`; the diagram shows :math:`|\omega_f|`. The decay rate σ is the same in
both frames. (A rotor that is not axisymmetric, with an unbalance or locked balls off the
axis, has elliptic modes: the sum of two circles, at :math:`\Omega + \nu` and
:math:`\Omega - \nu` in the fixed frame; the diagram gives the larger one.)
Logarithmic decrement :math:`\delta = -2\pi\sigma/|\omega_f|`, damping ratio
:math:`\zeta = -\sigma/\sqrt{\sigma^2 + \omega_f^2}`.

Two states:

* ``balls="locked"``: the balls held at their rest positions on the races (evenly spread),
  their angles removed from the coordinates, about the straight shaft: the rotor's own
  Campbell diagram (the unbalances count as masses; their forcing is not a mode);
* ``balls="free"``: about the balanced state at each speed (the balanced branch,
  :func:`~autobalancer.shaft.branch.balanced_branch`), the balls' angles free: the modes
  whose decay the stability diagram shows; none (NaN) where there is no balanced state.

Modes are followed from speed to speed by the modal assurance criterion of their shapes,
:math:`\mathrm{MAC}(a, b) = |a^H b|^2 / (a^H a\, b^H b)`, paired by the assignment that
maximises the total MAC (:func:`scipy.optimize.linear_sum_assignment`). The speeds where
a forward mode's frequency crosses the drive speed (:math:`\omega_f = \Omega`) are the
critical speeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from autobalancer.errors import ParameterError
from autobalancer.parameters import check_integer
from autobalancer.results import Result, Table
from autobalancer.shaft import compiled
from autobalancer.shaft.branch import balanced_branch
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "BALLS",
    "DAMPING",
    "MAC_MIN",
    "CampbellDiagram",
    "campbell",
    "kept",
    "modes_at",
    "states",
]

#: The states of the balls a diagram is computed about.
BALLS = ("locked", "free")
#: The measures of damping a diagram gives.
DAMPING = ("logdec", "ratio")
#: Least MAC of a shape with its predecessor to count as the same mode.
MAC_MIN = 0.5
#: Most speeds and modes of one diagram.
MAX_SPEEDS, MAX_MODES = 2000, 40


@dataclass(frozen=True)
class CampbellDiagram(Result):
    """Natural frequencies (rad/s, fixed frame) and damping of the rotor's modes against
    the drive speed, each mode followed across the speeds.

    ``frequency``, ``damping`` and ``forward`` are (speeds, modes): the whirl frequency
    :math:`|\\omega_f|`, the logarithmic decrement or the damping ratio (``measure``), and
    whether the mode whirls forward; NaN (and False) where a mode does not exist (no
    balanced state with ``balls="free"``). ``critical_speeds`` (rad/s): where a forward
    mode's frequency equals the drive speed.
    """

    FIELDS: ClassVar[dict[str, str]] = {
        "omega": "drive speeds, rad/s",
        "balls": "the balls' state: locked (at rest positions) or free (about the balanced state)",
        "damping_measure": "logdec (logarithmic decrement) or ratio (damping ratio)",
        "frequency": "whirl frequency of each mode at each speed, fixed frame, rad/s",
        "damping": "log decrement or damping ratio of each mode at each speed (negative: grows)",
        "forward": "whether each mode whirls forward (in the sense of the spin) at each speed",
        "critical_speeds": "drive speeds where a forward mode's frequency equals the speed, rad/s",
    }
    #: Missing where: a mode that does not exist at a speed.
    MISSING: ClassVar[frozenset[str]] = frozenset({"frequency", "damping"})

    omega: NDArray
    balls: str
    measure: str
    frequency: NDArray
    damping: NDArray
    forward: NDArray

    @property
    def critical_speeds(self) -> NDArray:
        """Speeds (rad/s, ascending) where a forward mode's frequency crosses the drive
        speed, linearly interpolated between the neighbouring speeds where it is found."""
        found = []
        gap = np.where(self.forward, self.frequency - self.omega[:, None], np.nan)
        for mode in range(gap.shape[1]):
            finite = np.isfinite(gap[:, mode])  # across a gap too (the band of a critical
            g, w = gap[finite, mode], self.omega[finite]  # speed, where a mode diverges)
            for k in np.flatnonzero((g[:-1] == 0.0) | (g[:-1] * g[1:] < 0)):
                found.append(w[k] + (w[k + 1] - w[k]) * g[k] / (g[k] - g[k + 1]))
        return np.sort(np.array(found, dtype=float))

    def _dict(self) -> dict:
        return {
            "omega": self.omega,
            "balls": self.balls,
            "damping_measure": self.measure,
            "frequency": self.frequency,
            "damping": self.damping,
            "forward": self.forward,
            "critical_speeds": self.critical_speeds,
        }

    def columns(self) -> Table:
        """One row per speed and mode: omega (rad/s), mode (1..), frequency (rad/s),
        whirl (forward/backward, empty where none), and ``log_decrement`` or
        ``damping_ratio``."""
        speeds, modes = self.frequency.shape
        whirl = np.where(self.forward, "forward", "backward").astype(object)
        whirl[~np.isfinite(self.frequency)] = ""
        name = "log_decrement" if self.measure == "logdec" else "damping_ratio"
        return {
            "omega": np.repeat(self.omega, modes),
            "mode": np.tile(np.arange(1, modes + 1), speeds),
            "frequency": self.frequency.ravel(),
            "whirl": list(whirl.ravel()),
            name: self.damping.ravel(),
        }


def campbell(
    params: ShaftParams,
    omegas: NDArray,
    *,
    balls: str = "locked",
    damping: str = "logdec",
    modes: int = 8,
) -> CampbellDiagram:
    """The Campbell diagram of ``params`` at the drive speeds ``omegas`` (rad/s, > 0): the
    ``modes`` lowest modes at the first speed, followed across the others (module
    docstring); ``balls`` one of :data:`BALLS`, ``damping`` one of :data:`DAMPING`."""
    omegas = np.asarray(omegas, dtype=float).ravel()
    if balls not in BALLS:
        raise ParameterError(f"balls must be one of {', '.join(BALLS)} (got {balls!r})")
    if damping not in DAMPING:
        raise ParameterError(f"damping must be one of {', '.join(DAMPING)} (got {damping!r})")
    if not 1 <= omegas.size <= MAX_SPEEDS or not np.all(np.isfinite(omegas) & (omegas > 0)):
        raise ParameterError(
            f"the speeds must be 1 to {MAX_SPEEDS} finite values > 0 rad/s (got {omegas.size})"
        )
    modes = check_integer("modes", modes, 1, MAX_MODES)
    model = ShaftModel(params)
    keep = kept(model, balls)
    data = compiled.pack(model)
    shape = (omegas.size, modes)
    frequency, decay, forward = (
        np.full(shape, np.nan),
        np.full(shape, np.nan),
        np.zeros(shape, bool),
    )
    previous = before = None
    last = 0
    for k, (w, q) in enumerate(zip(omegas, states(model, omegas, balls), strict=True)):
        if np.isnan(q[0]):
            continue
        signed, sigma, shapes = modes_at(model, data, w, q, keep)
        if previous is None:
            take = np.argsort(np.abs(signed + w))[:modes]
            previous, before = shapes[:, take], signed[take] + w
        else:
            step = abs(w - omegas[last])
            take = _follow(previous, before, shapes, signed + w, step)
        found = take >= 0
        columns, rows = np.flatnonzero(found), take[found]
        fixed = signed[rows] + w
        frequency[k, columns] = np.abs(fixed)
        forward[k, columns] = fixed > 0
        decay[k, columns] = sigma[rows]
        # a mode not found here is followed on from its last shape and frequency
        previous[:, columns], before[columns] = shapes[:, rows], fixed
        last = k
    with np.errstate(invalid="ignore", divide="ignore"):
        if damping == "logdec":
            value = -2 * math.pi * decay / frequency
        else:
            value = -decay / np.hypot(decay, frequency)
    return CampbellDiagram(omegas, balls, damping, frequency, value, forward)


def states(model: ShaftModel, omegas: NDArray, balls: str) -> NDArray:
    """The state at rest (speeds, ndof) linearised about at each speed (NaN rows where
    ``balls="free"`` finds no balanced state)."""
    if balls == "free":
        return balanced_branch(model.params, omegas)
    return np.tile(model.spread_state(), (omegas.size, 1))


def modes_at(
    model: ShaftModel, data: tuple, omega: float, q: NDArray, keep: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    r"""The oscillating modes of ``model`` (packed as ``data``, :func:`compiled.pack`)
    linearised about the state ``q`` at rest at speed ``omega`` (rad/s) over the
    coordinates ``keep`` (:func:`kept`): signed turning-frame frequencies ν_r (rad/s),
    decay rates σ (1/s), and shapes (2·plane, modes) whose dominant circle at every node is
    :math:`\phi_x + i\phi_y` (module docstring)."""
    K, C, M = (
        compiled.static_jacobians(q[None], np.array([omega]), data, rates)[0][np.ix_(keep, keep)]
        for rates in (0, 1, 2)
    )
    if not (np.isfinite(K).all() and np.isfinite(C).all() and np.isfinite(M).all()):
        raise ParameterError(
            f"at ω = {omega:g} rad/s the linearised equations overflow (ω² times the masses "
            "exceeds the floating-point range): give smaller speeds"
        )
    return _modes(K, C, M, model.plane)


def kept(model: ShaftModel, balls: str) -> NDArray:
    """The coordinates of the linearisation: all, or without the balls' (locked)."""
    keep = np.ones(model.ndof, dtype=bool)
    if balls == "locked":
        keep[model.ball_slice()] = False
    return keep


def _modes(K: NDArray, C: NDArray, M: NDArray, plane: int) -> tuple[NDArray, NDArray, NDArray]:
    """Signed rotating-frame frequencies ν_r (rad/s), decay rates σ (1/s) and shapes
    (2·plane, n; the shaft's coordinates, of the motion :math:`e^{i\nu_r t}`) of the
    oscillating modes (one of each conjugate pair)."""
    d = K.shape[0]
    A = np.block([[np.zeros((d, d)), np.eye(d)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam, vectors = np.linalg.eig(A)
    # one of each conjugate pair; the overdamped (real λ, to rounding of its own size) dropped
    oscillating = lam.imag > 1e-9 * np.abs(lam)
    lam, phi = lam[oscillating], vectors[:d, oscillating]
    x, y = phi[:plane], phi[plane : 2 * plane]
    ahead = np.linalg.norm(x + 1j * y, axis=0) >= np.linalg.norm(x - 1j * y, axis=0)
    signed = np.where(ahead, lam.imag, -lam.imag)
    # the shape that turns at the signed frequency (e^{i ν_r t}: the conjugate vector where
    # ν_r < 0), continuous where ν_r changes sign (a critical speed)
    shapes = np.where(ahead, phi, phi.conj())[: 2 * plane]
    return signed, lam.real, shapes


def _follow(
    previous: NDArray, before: NDArray, shapes: NDArray, now: NDArray, step: float
) -> NDArray:
    """For each mode of ``previous`` (shapes as columns, fixed-frame frequencies
    ``before``, rad/s, signed) the index of its continuation among ``shapes`` (with
    ``now``): the pairing of largest total MAC among the candidates whose frequency moved
    by less than half of it plus the speed ``step`` (rad/s); -1 where the best has a MAC
    below :data:`MAC_MIN` (the mode is not oscillating there, e.g. in the band about a
    critical speed where an anisotropic rotor diverges, or there are fewer shapes)."""
    cross = np.abs(previous.conj().T @ shapes) ** 2
    norms = np.outer(
        np.einsum("ij,ij->j", previous.conj(), previous).real,
        np.einsum("ij,ij->j", shapes.conj(), shapes).real,
    )
    near = np.abs(now[None, :] - before[:, None]) <= 0.5 * np.abs(before[:, None]) + step
    mac = np.where(near, cross / norms, 0.0)
    rows, cols = linear_sum_assignment(-mac)
    order = np.full(previous.shape[1], -1, dtype=int)
    alike = mac[rows, cols] >= MAC_MIN
    order[rows[alike]] = cols[alike]
    return order
