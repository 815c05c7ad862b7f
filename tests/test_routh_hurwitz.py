"""Routh-Hurwitz in exact rational arithmetic as an independent check of the eigenvalue
stability test, on a small shaft: one balancer with two balls and the unbalance at a
support (two nodes: 8 coordinates, 16 states)."""

from fractions import Fraction
from itertools import pairwise

import numpy as np
import pytest

from autobalancer.presets import load
from autobalancer.shaft.equilibria import equilibria
from autobalancer.shaft.linearisation import linearise
from autobalancer.shaft.model import ShaftModel


def characteristic_polynomial(A: np.ndarray) -> list[Fraction]:
    """Coefficients (highest power first) of det(λI - A), exactly, by Faddeev-LeVerrier
    on the float matrix converted to fractions."""
    n = A.shape[0]
    a = [[Fraction(float(x)) for x in row] for row in A]
    coeffs = [Fraction(1)]
    M = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        # M_k = A M_{k-1} + c_{k-1} I ; c_k = -trace(A M_k) / k
        M = [
            [
                sum(a[i][t] * M[t][j] for t in range(n)) + (coeffs[-1] if i == j else 0)
                for j in range(n)
            ]
            for i in range(n)
        ]
        AM_trace = sum(sum(a[i][t] * M[t][i] for t in range(n)) for i in range(n))
        coeffs.append(-AM_trace / k)
    return coeffs


def routh_sign_changes(coeffs: list[Fraction]) -> int:
    """Number of roots in the right half plane from the first column of the Routh array."""
    rows = [coeffs[0::2], coeffs[1::2]]
    width = len(rows[0])
    rows[1] = rows[1] + [Fraction(0)] * (width - len(rows[1]))
    for _ in range(len(coeffs) - 2):
        upper, lower = rows[-2], rows[-1]
        if lower[0] == 0:
            pytest.fail("zero pivot in the Routh array")
        new = [
            (lower[0] * upper[j + 1] - upper[0] * lower[j + 1]) / lower[0] for j in range(width - 1)
        ] + [Fraction(0)]
        rows.append(new)
    first = [r[0] for r in rows if any(r)]
    return sum(1 for x, y in pairwise(first) if (x > 0) != (y > 0))


@pytest.mark.parametrize("omega", [30.0, 300.0])
def test_routh_hurwitz_agrees_with_the_eigenvalues(omega):
    params = load("flexible-shaft").params.replace(
        omega=omega, balancers=1, balancer_z=0.0, unbalance_z=0.0, unbalance_mass=0.5
    )
    model = ShaftModel(params)
    assert model.ndof == 8
    for e in equilibria(params)[:3]:
        K, C, M = (x[0] for x in linearise(model, e.q[None]))
        d = model.ndof
        A = np.zeros((2 * d, 2 * d))
        A[:d, d:] = np.eye(d)
        A[d:, :d] = -np.linalg.solve(M, K)
        A[d:, d:] = -np.linalg.solve(M, C)
        unstable_roots = int(np.sum(np.linalg.eigvals(A).real > 0))
        assert routh_sign_changes(characteristic_polynomial(A)) == unstable_roots
        assert (unstable_roots == 0) == e.stable
