r"""Linearisation about states at rest, exact to rounding.

About a state at rest :math:`q^*`, :math:`M\,\Delta\ddot q + C\,\Delta\dot q + K\,\Delta q
= 0` with :math:`K = \partial R/\partial q`, :math:`C = \partial R/\partial\dot q` and
:math:`M = \partial R/\partial\ddot q`, each column one complex-step derivative of the
compiled residual (exact to rounding). The eigenvalues λ (1/s) of the first-order form
decide stability. The stability rule that judges them is :mod:`autobalancer.numerics.stability`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ParameterError
from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel

__all__ = ["eigenvalues", "linearise"]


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
    try:
        A[:, d:, :] = -np.linalg.solve(M, np.concatenate([K, C], axis=2))
    except np.linalg.LinAlgError:
        raise ParameterError(
            "the rotor's linearised mass matrix is singular in floating point: the "
            "parameters lie too far apart in scale (values nearer their typical ranges)"
        ) from None
    return np.linalg.eigvals(A)
