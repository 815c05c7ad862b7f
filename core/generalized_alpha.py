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
for :math:`\ddot x_{n+1}` by Newton's method with the consistent Jacobian

.. math::

    S = M + h\gamma c\,\frac{\partial R}{\partial\dot x}
      + h^2\beta c\,\frac{\partial R}{\partial x}, \qquad
    c = \frac{1 - \alpha_f}{1 - \alpha_m},

where :math:`R(x, \dot x, \ddot x, t) = M(x)\ddot x + N(x, \dot x, t)`; by default all three
derivatives come from complex-step differentiation of R (exact, no step-size error).

Results can be streamed in chunks (:func:`stream`) and a run can be cancelled between
steps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lu_factor, lu_solve

from autobalancer.errors import ConvergenceError, ParameterError

__all__ = ["Chunk", "GeneralizedAlpha", "integrate", "stream"]

Residual = Callable[[NDArray, NDArray, NDArray, float], NDArray]
_STEP = 1e-30


@dataclass(frozen=True)
class GeneralizedAlpha:
    """The method's parameters for a spectral radius ``rho_inf`` in [0, 1]."""

    rho_inf: float = 0.8

    def __post_init__(self) -> None:
        if not 0.0 <= self.rho_inf <= 1.0:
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


def _jacobians(residual: Residual, x: NDArray, v: NDArray, acc: NDArray, t: float):
    """dR/dx, dR/dv, dR/da by complex steps, each (d, d)."""
    d = x.size
    eye = 1j * _STEP * np.eye(d)
    X = np.broadcast_to(x, (d, d))
    V = np.broadcast_to(v, (d, d))
    A = np.broadcast_to(acc, (d, d))
    K = residual(X + eye, V, A, t).imag.T / _STEP
    C = residual(X, V + eye, A, t).imag.T / _STEP
    M = residual(X, V, A + eye, t).imag.T / _STEP
    return K, C, M


def stream(
    residual: Residual,
    x0: NDArray,
    v0: NDArray,
    t_end: float,
    h: float,
    *,
    method: GeneralizedAlpha | None = None,
    chunk: int = 200,
    tol: float = 1e-10,
    max_iter: int = 12,
    cancelled: Callable[[], bool] | None = None,
) -> Iterator[Chunk]:
    """Integrate from ``(x0, v0)`` at t = 0 to ``t_end`` with fixed steps ``h``, yielding
    :class:`Chunk` s of ``chunk`` steps as they are computed (the first holds t = 0).

    ``residual(x, v, a, t)`` takes batches (rows) of states and returns R row by row; it
    must accept complex input. ``cancelled()`` is polled between chunks: when it returns
    True the generator stops. Raises :class:`ConvergenceError` when Newton's method does not
    converge within ``max_iter`` iterations.
    """
    method = method or GeneralizedAlpha()
    if not (np.isfinite(h) and h > 0) or not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"step h and t_end must be > 0 (got h = {h!r}, t_end = {t_end!r})")
    am, af, g, b = method.alpha_m, method.alpha_f, method.gamma, method.beta
    c = (1 - af) / (1 - am)
    x = np.asarray(x0, dtype=float).copy()
    v = np.asarray(v0, dtype=float).copy()
    _, _, M = _jacobians(residual, x, v, np.zeros_like(x), 0.0)
    acc = np.linalg.solve(M, -residual(x[None], v[None], np.zeros((1, x.size)), 0.0)[0])
    a = acc.copy()
    size = max(float(np.max(np.abs(acc))), 1e-300)  # running acceleration scale
    factor = None  # LU of the iteration matrix, reused while Newton converges fast
    steps = int(np.ceil(t_end / h - 1e-9))
    ts, xs, vs = [0.0], [x.copy()], [v.copy()]
    for n in range(steps):
        t1 = min((n + 1) * h, t_end)
        dt = t1 - n * h
        acc1 = acc.copy()  # predictor: the last acceleration
        previous = np.inf
        for _ in range(max_iter):
            a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
            x1 = x + dt * v + dt * dt * ((0.5 - b) * a + b * a1)
            v1 = v + dt * ((1 - g) * a + g * a1)
            r = residual(x1[None], v1[None], acc1[None], t1)[0]
            if factor is None or factor[1] != dt:
                factor = (_iteration_matrix(residual, x1, v1, acc1, t1, dt, b, g, c), dt)
            delta = lu_solve(factor[0], -r)
            change = float(np.max(np.abs(delta)))
            if change > 0.25 * previous:  # slow: refresh the Jacobian at this iterate
                factor = (_iteration_matrix(residual, x1, v1, acc1, t1, dt, b, g, c), dt)
                delta = lu_solve(factor[0], -r)
                change = float(np.max(np.abs(delta)))
            acc1 = acc1 + delta
            previous = change
            if change <= tol * max(size, float(np.max(np.abs(x) + dt * np.abs(v))) / (dt * dt)):
                break
        else:
            raise ConvergenceError(
                f"generalized-alpha: Newton did not converge at t = {t1:.6g} s "
                f"in {max_iter} iterations (try a smaller step)"
            )
        a1 = (af * acc + (1 - af) * acc1 - am * a) / (1 - am)
        x = x + dt * v + dt * dt * ((0.5 - b) * a + b * a1)
        v = v + dt * ((1 - g) * a + g * a1)
        a, acc = a1, acc1
        size = max(size, float(np.max(np.abs(acc))))
        ts.append(t1)
        xs.append(x.copy())
        vs.append(v.copy())
        if len(ts) >= chunk or n == steps - 1:
            yield Chunk(np.asarray(ts), np.asarray(xs), np.asarray(vs))
            ts, xs, vs = [], [], []
            if cancelled is not None and cancelled():
                return


def _iteration_matrix(residual, x, v, acc, t, dt, b, g, c):
    """LU factors of S = M + hγc ∂R/∂v + h²βc ∂R/∂x at the current iterate."""
    K, C, M = _jacobians(residual, x, v, acc, t)
    return lu_factor(M + g * dt * c * C + b * dt * dt * c * K)


def integrate(residual: Residual, x0: NDArray, v0: NDArray, t_end: float, h: float, **kw) -> Chunk:
    """The whole response of :func:`stream` as one :class:`Chunk`."""
    parts = list(stream(residual, x0, v0, t_end, h, **kw))
    return Chunk(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.v for p in parts]),
    )
