r"""Generalized-α time integration (Chung & Hulbert 1993).

Solves :math:`M(x)\ddot x + N(x, \dot x, t) = 0`.

The method is written in the form of Arnold & Brüls (2007), second-order accurate also
for nonlinear systems. With the auxiliary acceleration :math:`a`,

.. math::

    x_{n+1} = x_n + h\dot x_n + h^2(\tfrac12 - \beta) a_n + h^2\beta a_{n+1}, \qquad
    \dot x_{n+1} = \dot x_n + h(1 - \gamma) a_n + h\gamma a_{n+1},

    (1 - \alpha_m) a_{n+1} + \alpha_m a_n = (1 - \alpha_f)\ddot x_{n+1} + \alpha_f \ddot x_n,

and the equations of motion hold exactly at :math:`t_{n+1}`. The parameters follow from the
spectral radius at infinite frequency :math:`\rho_\infty \in [0, 1]`:

.. math::

    \alpha_m = \frac{2\rho_\infty - 1}{\rho_\infty + 1}, \quad
    \alpha_f = \frac{\rho_\infty}{\rho_\infty + 1}, \quad
    \gamma = \tfrac12 - \alpha_m + \alpha_f, \quad
    \beta = \tfrac14(1 - \alpha_m + \alpha_f)^2.

:math:`\rho_\infty = 1` gives no numerical damping (the trapezoidal rule);
smaller values damp the high frequencies that a step cannot resolve. Each step solves
for :math:`\ddot x_{n+1}` by a simplified Newton method with the consistent iteration
matrix

.. math::

    S = M + h\gamma c\,\frac{\partial R}{\partial\dot x}
      + h^2\beta c\,\frac{\partial R}{\partial x}, \qquad
    c = \frac{1 - \alpha_f}{1 - \alpha_m},

where :math:`R(x, \dot x, \ddot x, t) = M(x)\ddot x + N(x, \dot x, t)`, renewed when Newton
slows down; its columns are complex-step derivatives of R (exact, no step-size error).
The stopping rule is in :func:`stream`.

The stepping loop is written once in plain numpy: it runs as it is for a Python
residual, and compiled by numba, whole, for a :class:`Compiled` system (the flexible
shaft: :mod:`autobalancer.shaft.response`). Results are streamed in chunks
(:func:`stream`) and a run can be cancelled between chunks.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from autobalancer.errors import ConvergenceError, ParameterError
from autobalancer.numerics.complex_step import jacobian

__all__ = ["Chunk", "Compiled", "GeneralizedAlpha", "compiled_steps", "stream"]

_PROBE = 16  # every so many steps Newton's contraction rate is measured again


@dataclass(frozen=True)
class GeneralizedAlpha:
    """The method's parameters for a spectral radius ``rho_inf`` in [0, 1]."""

    rho_inf: float = 0.8

    def __post_init__(self) -> None:
        rho = self.rho_inf
        number = isinstance(rho, numbers.Real) and not isinstance(rho, bool)
        if not (number and 0.0 <= self.rho_inf <= 1.0):
            raise ParameterError(f"rho_inf must be between 0 and 1 (got {self.rho_inf!r})")

    @property
    def alpha_m(self) -> float:
        return (2 * self.rho_inf - 1) / (self.rho_inf + 1)

    @property
    def alpha_f(self) -> float:
        return self.rho_inf / (self.rho_inf + 1)

    @property
    def gamma(self) -> float:
        return 0.5 - self.alpha_m + self.alpha_f

    @property
    def beta(self) -> float:
        return 0.25 * (1 - self.alpha_m + self.alpha_f) ** 2


@dataclass(frozen=True)
class Chunk:
    """Part of a time response: times ``t`` (s) and states ``x``, ``v`` (rows per time)."""

    t: NDArray
    x: NDArray
    v: NDArray


def _batched(residual: Callable) -> tuple[Callable, Callable]:
    """One-state residual and iteration matrix of a batched residual ``R(x, v, a, t)``."""

    def one(x, v, a, t, data):
        return residual(x[None], v[None], a[None], t)[0]

    def matrix(x, v, a, t, data, kx, kv):
        return jacobian(lambda y: residual(x + kx * y, v + kv * y, a + y, t), np.zeros(x.size))

    return one, matrix


def _advance(
    residual,
    matrix,
    data,
    state,
    inverse,
    scalars,
    first,
    steps,
    stride,
    h,
    coefficients,
    tol,
    max_iter,
):
    """``steps`` steps from step number ``first``, keeping every ``stride``-th one.

    Updates in place ``state`` = (x, v, acc, a) rows, ``inverse`` (of the iteration
    matrix) and ``scalars`` = (Newton's contraction rate θ, largest |acc| so far). Returns
    positions and velocities (steps // stride, d) and the number of steps done (fewer when
    Newton's method failed). Plain numpy: run as it is for Python residuals and compiled
    by numba for numba ones.
    """
    am, af, g, b = coefficients
    c = (1 - af) / (1 - am)
    x, v, acc, a = state[0].copy(), state[1].copy(), state[2].copy(), state[3].copy()
    d = x.size
    X, V = np.empty((steps // stride, d)), np.empty((steps // stride, d))
    theta, largest = scalars[0], max(scalars[1], np.max(np.abs(acc)))
    for n in range(steps):
        # below this no correction matters: rounding level of the accelerations and of the
        # positions (an acceleration error δ moves x by about h² δ / 4)
        floor = 1e-13 * max(largest, np.max(np.abs(x) + h * np.abs(v)) / (h * h))
        t1 = (first + n + 1) * h
        acc1 = acc.copy()  # predictor: the last acceleration
        probe = (first + n) % _PROBE == 0  # two iterations at least: measure θ afresh
        previous = np.inf
        done = False
        for k in range(max_iter):
            a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
            x1 = x + h * v + h * h * ((0.5 - b) * a + b * a1)
            v1 = v + h * ((1 - g) * a + g * a1)
            r = residual(x1, v1, acc1, t1, data)
            delta = -(inverse @ r)
            # each coordinate against its own change over the step (and a floor)
            scale = 1.0 / (tol * np.abs(acc1 + delta - acc) + floor)
            change = np.max(np.abs(delta) * scale)
            if k > 0:
                rate = change / previous
                if rate > 0.25:  # slow: refresh the matrix at this iterate
                    inverse[:, :] = np.linalg.inv(
                        matrix(x1, v1, acc1, t1, data, b * h * h * c, g * h * c)
                    )
                    delta = -(inverse @ r)
                    change = np.max(np.abs(delta) * scale)
                    rate = 0.9  # unknown until measured with the new matrix
                if k == 1:  # θ of the first correction, the one most steps stop after
                    theta = rate
            acc1 = acc1 + delta
            previous = change
            if (k > 0 or not probe) and change * theta / (1 - theta) <= 1.0:
                done = True
                break
        if not done:
            scalars[0], scalars[1] = theta, largest
            return X[: n // stride], V[: n // stride], n
        a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
        x = x + h * v + h * h * ((0.5 - b) * a + b * a1)
        v = v + h * ((1 - g) * a + g * a1)
        a, acc = a1, acc1
        largest = max(largest, np.max(np.abs(acc)))
        if (n + 1) % stride == 0:
            X[n // stride], V[n // stride] = x, v
        state[0], state[1], state[2], state[3] = x, v, acc, a
    scalars[0], scalars[1] = theta, largest
    return X, V, steps


#: The stepping loop for numba-compiled residuals. Call it from a compiled, cached function
#: that passes the residual and the matrix in as attributes of their module
#: (``compiled_steps(module.residual, module.matrix, ...)``): numba caches such a function,
#: but not one that passes bare global names of compiled functions.
compiled_steps = numba.njit(cache=True)(_advance)


class Compiled(NamedTuple):
    """A system compiled with numba, for :func:`stream`.

    ``residual(x, v, a, t, data)`` and ``matrix(x, v, a, t, data, kx, kv)`` (= ∂R/∂a
    + kv ∂R/∂v + kx ∂R/∂x) act on one state; ``advance(data, state, inverse, scalars,
    first, steps, stride, h, coefficients, tol, max_iter)`` is a compiled function that
    returns
    ``compiled_steps(residual, matrix, data, state, ...)``; ``data`` holds the system's
    arrays.
    """

    residual: Callable
    matrix: Callable
    advance: Callable
    data: Any


def stream(
    residual: Callable,
    x0: NDArray,
    v0: NDArray,
    t_end: float,
    h: float,
    *,
    method: GeneralizedAlpha | None = None,
    stride: int = 1,
    chunk: int = 200,
    tol: float = 1e-2,
    max_iter: int = 12,
    cancelled: Callable[[], bool] | None = None,
) -> Iterator[Chunk]:
    """Integrate from ``(x0, v0)`` at t = 0 to ``t_end``, yielding :class:`Chunk` s of
    ``chunk`` kept steps as they are computed (the first also holds t = 0).

    The steps are equal: the largest ``h' <= h`` with ``t_end = N stride h'``; every
    ``stride``-th step is kept (output every ``stride h'``). ``residual`` is either a
    Python function ``R(x, v, a, t)`` on batches (rows) of states that accepts complex
    input (the iteration matrix then comes from complex steps of it), or a
    :class:`Compiled` system, whose whole stepping loop runs compiled.

    Newton's method (simplified: the iteration matrix is kept while it contracts by
    θ < 1/4 per iteration) stops when the error left after its last correction δ,
    estimated as θ/(1 - θ)·|δ| (Hairer & Wanner, Sec. IV.8), is below ``tol`` times the
    change of the acceleration over the step, coordinate by coordinate (plus 1e-13 of the
    largest acceleration so far, or of |x|/h²). The step's local error is of order h² times that
    change, so Newton's share stays a small fraction of it at every step size; most
    steps need one residual. θ is measured again at least every 16 steps.
    ``cancelled()`` is polled between chunks: when it returns True the generator stops.
    Raises :class:`ConvergenceError` when Newton's method does not converge within
    ``max_iter`` iterations.
    """
    method = method or GeneralizedAlpha()
    if not (np.isfinite(h) and h > 0) or not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"step h and t_end must be > 0 (got h = {h!r}, t_end = {t_end!r})")
    if isinstance(residual, Compiled):
        residual, matrix, advance, data = residual
    else:
        residual, matrix = _batched(residual)
        data = None

        def advance(*args):
            return _advance(residual, matrix, *args)

    if not (isinstance(stride, int) and stride >= 1):
        raise ParameterError(f"stride must be a positive integer (got {stride!r})")
    steps = stride * int(np.ceil(t_end / (h * stride) - 1e-9))
    h = t_end / steps
    x = np.asarray(x0, dtype=float).copy()
    v = np.asarray(v0, dtype=float).copy()
    zero = np.zeros_like(x)
    acc = np.linalg.solve(matrix(x, v, zero, 0.0, data, 0.0, 0.0), -residual(x, v, zero, 0.0, data))
    state = np.stack([x, v, acc, acc])  # x, v, acceleration, auxiliary acceleration a
    am, af, g, b = method.alpha_m, method.alpha_f, method.gamma, method.beta
    inverse = np.linalg.inv(matrix(x, v, acc, 0.0, data, b * h * h * (1 - af) / (1 - am), 0.0))
    coefficients = (am, af, g, b)
    scalars = np.array([0.9, 0.0])  # Newton's contraction rate (until measured), largest |acc|
    done = 0
    while done < steps:
        n = min(chunk * stride, steps - done)
        X, V, ok = advance(
            data, state, inverse, scalars, done, n, stride, h, coefficients, tol, max_iter
        )
        t = (done + stride * (1 + np.arange(ok // stride))) * h
        if done == 0:
            t, X, V = np.concatenate([[0.0], t]), np.vstack([x, X]), np.vstack([v, V])
        if ok < n:
            raise ConvergenceError(
                f"generalized-alpha: Newton did not converge at t = {(done + ok + 1) * h:.6g} s "
                f"in {max_iter} iterations (try a smaller step)"
            )
        done += n
        yield Chunk(t, X, V)
        if cancelled is not None and cancelled():
            return
