r"""The stability rule of a state at rest from its eigenvalues, for every model.

A computed eigenvalue carries a round-off error of about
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

__all__ = ["NOISE", "RTOL", "Verdict", "growth_and_stability", "thresholds", "verdict"]

#: Noise level of the eigenvalues relative to the largest |λ|.
NOISE = 1e-10
#: Growth per radian of oscillation below which a mode counts as undamped.
RTOL = 1e-9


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


def _classes(lam: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(zero, undetermined, determined, τ) per eigenvalue of spectra (..., k)."""
    nu, tau = thresholds(lam)
    zero = np.abs(lam) <= nu[..., None]
    undetermined = ~zero & (np.abs(lam.real) <= tau)
    return zero, undetermined, ~zero & ~undetermined, tau


def _growth(lam: NDArray, determined: NDArray) -> NDArray:
    """The largest real part among the determined eigenvalues (of all where none is)."""
    among = np.where(determined, lam.real, -np.inf).max(axis=-1)
    return np.where(determined.any(axis=-1), among, lam.real.max(axis=-1))


def growth_and_stability(lam: NDArray) -> tuple[NDArray, NDArray]:
    """The rule for a batch of spectra (B, k): growth (B,) 1/s as :class:`Verdict` has it,
    and stable (B,)."""
    _, _, determined, tau = _classes(lam)
    return _growth(lam, determined), ~np.any(lam.real > tau, axis=-1)


def verdict(lam: NDArray, expected_zeros: int = 0) -> Verdict:
    """The rule of the module docstring for one spectrum; ``expected_zeros`` is the number
    of zero eigenvalues that continua of equilibria explain."""
    zero, undetermined, determined, tau = _classes(lam)
    unstable = lam.real > tau
    growth = float(_growth(lam, determined))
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
