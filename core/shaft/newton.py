r"""Newton's method for states at rest in the rotating frame, invariant to units and scale.

The unknowns of :math:`R(q, 0, 0) = 0` mix deflections (m), slopes (rad, i.e. m/m) and
ball angles (rad), and its rows mix forces (N) on the deflections with moments (N m) on the
slopes and the balls. Near a balanced state the two differ by many orders of magnitude
(station whirls of 1e-8 m, balls of a gram), so a test on the raw residual measures the
wrong rows. Here both sides are made dimensionless:

* **unknowns** are divided by their scales :math:`s`: every deflection by one length
  :math:`\ell = \max(\max_k |u_k|,\ L \max_k |\theta_k|,\ \ell_0)` (the current whirl; the
  floor :math:`\ell_0 = 10^{-6} e` with :math:`e` the rotor's mass-centre offset
  :math:`\sum m_i c_i / \sum m_i`, m: with the tolerance :data:`TOL` = 1e-10 the
  deflections are then asked for to 1e-16 e, the round-off of forces of size
  :math:`m e \omega^2`; a floor of 1e-9 e asked for 1e-19 e, which at perfect balancing
  no step can reach), every slope by :math:`\ell / L` (:math:`L` the
  shaft length) and the ball angles by 1 rad;
* **rows** are divided by the largest entry of their row of the column-scaled Jacobian
  :math:`J\,\mathrm{diag}(s)` (row equilibration: each row's units cancel).

The corrections are error-oriented (Deuflhard's NLEQ-ERR): a step
:math:`\Delta x = -J^{-1} R` is damped by :math:`\lambda \le 1` until the simplified
correction :math:`\overline{\Delta x} = -J^{-1} R(x + \lambda\Delta x)` (same Jacobian)
satisfies :math:`\|\overline{\Delta x}\| \le (1 - \lambda/4)\|\Delta x\|` in the scaled
max-norm. This test does not depend on how the rows are scaled at all, and in scaled
unknowns not on the units either.

*Stopping rule.* Converged when the scaled correction is below ``tol`` (default
:data:`TOL`: the state is known to that fraction of its scales), or when the residual is
within its own round-off: every row :math:`|R_i(q)| \le 32\,\max_\pm|R_i(\tilde q_\pm)
- R_i(q)| + 10^{-14} r_i`, where :math:`\tilde q_\pm` is the same state written otherwise
(ball angles ± 2π, the other coordinates × (1 ± 8ε)) and :math:`r_i` the row's scale. No Newton step
can lower a residual below that floor; for a shaft far stiffer than its supports, or balls
far heavier than the whirl they hold still, it lies above ``tol``. Likewise when a full
step fails the test above while its correction is below :math:`10^3\,\epsilon\,
\sigma_{max}/\sigma_{min}` of the scaled Jacobian: a correction that small is round-off
amplified by the conditioning. The reported error is the last scaled correction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel

__all__ = ["TOL", "NewtonResult", "Scales", "newton"]

#: Scaled correction below which Newton's method has converged.
TOL = 1e-10
#: Singular values of the scaled Jacobian below this fraction of the largest count as zero
#: (the directions along continua of equilibria).
RCOND = 1e-12
#: A correction that no longer contracts counts as the round-off floor when below this.
FLOOR = 1e-8


@dataclass(frozen=True)
class NewtonResult:
    """States (B, ndof), the last scaled correction (B,), converged (B,) and, for the rows
    that did not converge, why (B,) (empty strings where converged)."""

    q: NDArray
    error: NDArray
    converged: NDArray
    reason: NDArray


@dataclass(frozen=True)
class Scales:
    """The scales of :mod:`.newton`: which coordinates are deflections and slopes, the
    shaft length L (m) and the length floor ℓ₀ (m)."""

    deflection: NDArray
    slope: NDArray
    length: float
    floor: float

    @classmethod
    def of(cls, model: ShaftModel) -> Scales:
        p = model.params
        m = model.plane
        kinds = np.array([kind for kind, _ in model.layout.beam.masters] * 2)
        deflection = np.zeros(model.ndof, dtype=bool)
        slope = np.zeros(model.ndof, dtype=bool)
        deflection[: 2 * m] = kinds == "w"
        slope[: 2 * m] = kinds == "theta"
        return cls(deflection, slope, p.shaft_length, 1e-6 * mass_centre_offset(model))

    def of_states(self, q: NDArray) -> NDArray:
        """Scale of every coordinate (B, ndof): m for deflections, rad for the rest."""
        u = np.abs(q[:, self.deflection]).max(axis=1, initial=0.0)
        t = self.length * np.abs(q[:, self.slope]).max(axis=1, initial=0.0)
        ell = np.maximum(np.maximum(u, t), self.floor)
        out = np.ones(q.shape)
        out[:, self.deflection] = ell[:, None]
        out[:, self.slope] = (ell / self.length)[:, None]
        return out


def mass_centre_offset(model: ShaftModel) -> float:
    """e = Σ m_i c_i / Σ m_i (m): the offsets c_i of every point mass (unbalances, disk
    eccentricities, balls on their races) weighted by their masses, over the rotor's mass;
    the whirl scale of a rotor far above its critical speeds."""
    moment = sum(pt.mass * pt.radius for pt in model.points)
    mass = sum(pt.mass for pt in model.points)
    return moment / mass if moment > 0 else model.params.shaft_length


def newton(
    model: ShaftModel,
    q0: NDArray,
    *,
    free: NDArray | None = None,
    tol: float = TOL,
    iters: int = 40,
    omega: NDArray | None = None,
) -> NewtonResult:
    """Solve R(q, 0, 0) = 0 from a batch of starts ``q0`` (B, ndof), the method of the
    module docstring; ``free`` masks the coordinates that may change (default: all; the
    others are held), ``omega`` (B,) gives each start its own speed (rad/s)."""
    q = np.array(q0, dtype=float, ndmin=2)
    B = q.shape[0]
    w = np.full(B, model.params.omega) if omega is None else np.asarray(omega, float) * np.ones(B)
    mask = np.ones(q.shape[1], dtype=bool) if free is None else np.asarray(free, dtype=bool)
    data = compiled.pack(model)
    scales = Scales.of(model)
    continua = _has_continua(model)
    balls = model.ball_slice()
    error = np.full(B, np.inf)
    done = np.zeros(B, dtype=bool)
    reason = np.full(B, "", dtype=object)
    damping = np.ones(B)  # the last accepted λ, to start the next line search from
    for _ in range(iters):
        idx = np.flatnonzero(~done & (reason == ""))
        if idx.size == 0:
            break
        qi, wi = q[idx], w[idx]
        r = compiled.static_residuals(qi, wi, data)
        if not np.all(np.isfinite(r)):
            bad = ~np.isfinite(r).all(axis=1)
            reason[idx[bad]] = "the residual is not finite"
            idx, qi, wi, r = idx[~bad], qi[~bad], wi[~bad], r[~bad]
        s = scales.of_states(qi)[:, mask]
        J = compiled.static_jacobians(qi, wi, data, 0)[:, mask][:, :, mask] * s[:, None, :]
        rows = np.abs(J).max(axis=2)
        rows[rows == 0] = 1.0
        J /= rows[:, :, None]
        finite = np.isfinite(J).all(axis=(1, 2))
        reason[idx[~finite]] = "the Jacobian is not finite"
        J[~finite] = 0.0
        rows[~finite] = 1.0
        P = _pseudo_inverse(J) if continua else _inverse(J)
        step = np.einsum("bij,bj->bi", P, -r[:, mask] / rows)
        size = np.abs(step).max(axis=1)
        noise = np.maximum(
            *(
                np.abs(compiled.static_residuals(_same_state(qi, balls, k), wi, data) - r)
                for k in (1, -1)
            )
        )
        floor_noise = noise[:, mask] / rows
        at_floor = np.all(np.abs(r[:, mask]) / rows <= 32.0 * floor_noise + 1e-14, axis=1)
        converged = finite & ((size <= tol) | at_floor)
        error[idx[converged]] = size[converged]
        done[idx[converged]] = True
        lam = np.minimum(1.0, 2.0 * damping[idx])
        start = lam.copy()
        pending = finite & ~converged
        while pending.any():
            sub = np.flatnonzero(pending)
            trial = qi[sub].copy()
            trial[:, mask] += lam[sub, None] * step[sub] * s[sub]
            r_t = compiled.static_residuals(trial, wi[sub], data)[:, mask] / rows[sub]
            bar = np.abs(np.einsum("bij,bj->bi", P[sub], -r_t)).max(axis=1)
            bar[~np.isfinite(bar)] = np.inf
            # a trial whose residual is down to the round-off floor (of the iterate) is
            # the solution, whatever its simplified correction (then noise) says
            quiet = np.all(np.abs(r_t) <= 32.0 * floor_noise[sub] + 1e-14, axis=1)
            accept = quiet | (bar <= (1.0 - lam[sub] / 4.0) * size[sub])
            k = np.flatnonzero(accept)
            g = sub[k]
            i = idx[g]
            q[i] = trial[k]
            damping[i] = lam[g]
            error[i] = np.where(quiet[k], lam[g] * size[g], bar[k])
            done[i] = quiet[k] | (error[i] <= tol)
            pending[sub[accept]] = False
            rejected = sub[~accept]
            first = rejected[lam[rejected] == start[rejected]]
            if first.size:  # a correction within the round-off the conditioning allows
                sigma = np.linalg.svd(J[first], compute_uv=False)
                kept = np.where(sigma >= RCOND * sigma[:, :1], sigma, np.inf).min(axis=1)
                floor = 1e3 * np.finfo(float).eps * sigma[:, 0] / kept
                noisy = first[size[first] <= floor]
                error[idx[noisy]] = size[noisy]
                done[idx[noisy]] = True
                pending[noisy] = False
                rejected = rejected[~np.isin(rejected, noisy)]
            lam[rejected] *= 0.5
            failed = rejected[lam[rejected] < 1e-4]
            for g in failed:
                reason[idx[g]] = (
                    f"the line search failed: the correction ({size[g]:.1e} of the state's "
                    "scales) does not contract, and the residual is above its round-off"
                )
            pending[failed] = False
    reason[~done & (reason == "")] = f"no convergence in {iters} iterations"
    return NewtonResult(q, error, done, reason)


def _same_state(q: NDArray, balls: slice, sign: int) -> NDArray:
    """The states q (B, ndof) written otherwise: ball angles ± 2π, the other coordinates ×
    (1 ± 8ε) (``sign``). The residual there differs from the residual at q by its
    round-off (and by a change of 8ε in the state); two such samples measure the floor no
    Newton step can go below."""
    out = q * (1.0 + sign * 8.0 * np.finfo(float).eps)
    out[:, balls] = q[:, balls] + sign * 2.0 * np.pi
    return out


def _has_continua(model: ShaftModel) -> bool:
    """Whether some balancer node carries three balls or more: then its still states form
    continua, and the Jacobian is singular along them."""
    nodes = model.layout.balancer_node
    per = model.params.balls_per_balancer if model.n_balls else 0
    return any(per * nodes.count(k) >= 3 for k in set(nodes))


def _inverse(A: NDArray) -> NDArray:
    """A⁻¹ for a batch (B, d, d); the pseudo-inverse for the rows that are singular."""
    try:
        return np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return _pseudo_inverse(A)


def _pseudo_inverse(A: NDArray) -> NDArray:
    """A⁺ for a batch (B, d, d): singular values below 1e-12 of the largest are dropped,
    so that on a continuum of solutions (more balls than a plane needs) the least-norm
    step has no part along it."""
    return np.linalg.pinv(A, rcond=RCOND)
