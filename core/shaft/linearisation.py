r"""Linearisation about states at rest and the stability rule, invariant to units and scale.

About a state at rest :math:`q^*`, :math:`M\,\Delta\ddot q + C\,\Delta\dot q + K\,\Delta q
= 0` with :math:`K = \partial R/\partial q`, :math:`C = \partial R/\partial\dot q` and
:math:`M = \partial R/\partial\ddot q`, each column one complex-step derivative of the
compiled residual (exact to rounding). The eigenvalues λ (1/s) of the first-order form
decide stability.

*The rule.* A computed eigenvalue carries a round-off error of about
:math:`\epsilon\,\|A\|\approx\epsilon\,\max|\lambda|` (the solver is backward stable and
balances the matrix), times its condition number. So

* the **noise level** is :math:`\nu = 10^{-10}\max_k|\lambda_k|` (a margin of about
  :math:`10^6` over ε); an eigenvalue with :math:`|\lambda| \le \nu` is **zero** (a continuum
  of equilibria, e.g. more balls than a plane needs: neutral, not unstable);
* an eigenvalue is **undetermined** when :math:`|\mathrm{Re}\,\lambda| \le \tau =
  \max(\nu,\ 10^{-9}|\lambda|)`: a mode so lightly damped (less than :math:`10^{-9}` per
  radian of its oscillation) that the sign of its growth rate is within round-off, as for
  the stiff and nearly undamped bending modes of a shaft far stiffer than its supports;
* the state is **unstable** when some eigenvalue has :math:`\mathrm{Re}\,\lambda > \tau`,
  else **stable**.

Both thresholds are relative (to :math:`|\lambda|` and to the spectrum), so the verdict is
the same in any units or time scale. A ``warning`` says so when the verdict rests on
undetermined modes, when the deciding eigenvalue lies within ten times its threshold, or
when there are more zero eigenvalues than the continua of equilibria explain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel

__all__ = [
    "NOISE",
    "RTOL",
    "Verdict",
    "eigenvalues",
    "growth_and_stability",
    "linearise",
    "thresholds",
    "verdict",
]

#: Noise level of the eigenvalues relative to the largest |λ|.
NOISE = 1e-10
#: Growth per radian of oscillation below which a mode counts as undamped.
RTOL = 1e-9


def linearise(
    model: ShaftModel, q: NDArray, omega: NDArray | None = None
) -> tuple[NDArray, NDArray, NDArray]:
    """K, C, M (B, ndof, ndof) at states at rest q (B, ndof), speeds ``omega`` (B,) rad/s
    (default the model's)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    w = np.full(q.shape[0], model.params.omega) if omega is None else np.asarray(omega, float)
    w = w * np.ones(q.shape[0])
    data = compiled.pack(model)
    return tuple(compiled.static_jacobians(q, w, data, rates) for rates in (0, 1, 2))


def eigenvalues(K: NDArray, C: NDArray, M: NDArray) -> NDArray:
    r"""Eigenvalues (B, 2 ndof), 1/s, of M x'' + C x' + K x = 0, batched: those of the
    first-order form :math:`A = \begin{pmatrix} 0 & I \\ -M^{-1}K & -M^{-1}C \end{pmatrix}`
    (one factorisation of M for both blocks)."""
    B, d, _ = K.shape
    A = np.zeros((B, 2 * d, 2 * d))
    A[:, :d, d:] = np.eye(d)
    A[:, d:, :] = -np.linalg.solve(M, np.concatenate([K, C], axis=2))
    return np.linalg.eigvals(A)


@dataclass(frozen=True)
class Verdict:
    """Stability of one state: ``stable``; ``growth`` the largest real part (1/s) among the
    determined eigenvalues (or the largest of all if none is); ``warning`` or None."""

    stable: bool
    growth: float
    warning: str | None


def thresholds(lam: NDArray) -> tuple[NDArray, NDArray]:
    """(noise level ν (...,), threshold τ per eigenvalue (..., k)) of the module docstring
    for eigenvalues (..., k)."""
    nu = NOISE * np.abs(lam).max(axis=-1)
    return nu, np.maximum(nu[..., None], RTOL * np.abs(lam))


def growth_and_stability(lam: NDArray) -> tuple[NDArray, NDArray]:
    """The rule for a batch of spectra (B, k): largest real part (B,) and stable (B,)."""
    _, tau = thresholds(lam)
    return lam.real.max(axis=-1), ~np.any(lam.real > tau, axis=-1)


def verdict(lam: NDArray, expected_zeros: int = 0) -> Verdict:
    """The rule of the module docstring for one spectrum; ``expected_zeros`` is the number
    of zero eigenvalues that continua of equilibria explain."""
    nu, tau = thresholds(lam)
    zero = np.abs(lam) <= nu
    undetermined = ~zero & (np.abs(lam.real) <= tau)
    determined = ~zero & ~undetermined
    unstable = lam.real > tau
    growth = float(lam.real[determined].max()) if determined.any() else float(lam.real.max())
    notes = []
    if undetermined.any():
        speeds = np.abs(lam[undetermined])
        notes.append(
            f"{int(undetermined.sum())} eigenvalues (|λ| {speeds.min():.3g} to "
            f"{speeds.max():.3g} 1/s) are undamped to within round-off (|Re λ| ≤ "
            f"{RTOL:g} |λ|): their stability is not decided and the verdict leaves them out"
        )
    if determined.any():
        k = np.flatnonzero(determined)[np.argmax((lam.real / tau)[determined])]
        if abs(lam.real[k]) <= 10 * tau[k]:
            notes.append(
                f"the deciding eigenvalue (Re λ = {lam.real[k]:.3g} 1/s) is within ten "
                f"times its noise threshold {tau[k]:.2g} 1/s"
            )
    if zero.sum() > expected_zeros:
        notes.append(
            f"{int(zero.sum())} eigenvalues are zero within round-off, {expected_zeros} "
            "explained by continua of equilibria"
        )
    return Verdict(not unstable.any(), growth, "; ".join(notes) or None)
