r"""Complex-step derivatives: exact to rounding, with no step-size error.

For a real-analytic f, :math:`f(x + ih e_k) = f(x) + ih\,\partial_k f(x) + O(h^2)`, so
:math:`\partial_k f(x) = \operatorname{Im} f(x + ih e_k) / h` with no subtraction: any h
far below the scale of x is exact to rounding; :data:`STEP` = 1e-30 is far below every
scale a model in SI units has (and far above the smallest normal double). The models'
equations are written to accept complex input for this. The compiled kernels of
:mod:`autobalancer.shaft.compiled` use the same :data:`STEP` in their own loops.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["STEP", "jacobian"]

#: The imaginary step h (in the units of the argument).
STEP = 1e-30


def jacobian(f: Callable[[NDArray], NDArray], x: NDArray) -> NDArray:
    r""":math:`\partial f / \partial x` (m, n) at ``x`` (n,), for an ``f`` that maps a batch of
    arguments (B, n), complex, to a batch of values (B, m): one complex step per column,
    all in one call of f."""
    x = np.asarray(x)
    steps = x.astype(complex)[None, :] + 1j * STEP * np.eye(x.size)
    return (np.asarray(f(steps)).imag / STEP).T
