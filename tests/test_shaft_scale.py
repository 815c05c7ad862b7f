"""Equilibria, eigenvalues and verdicts do not depend on the units or the scale of a rotor.

The same rotor with every mass × 10^k, length × 10^m and time × 10^n (k, m, n from -3 to
3) must give the same nondimensional equilibria (deflections / 10^m, angles unchanged),
the same eigenvalues times the time scale, the same kinds, verdicts and warnings: every
stable equilibrium, and all but at most 2 % of the unstable ones (of rotors with dozens of
them, a start on the boundary of two basins may converge in one unit system and not in
the other). Where the slopes leave the small-slope theory (the set's ``warning``) the
search is not complete, and only the stable equilibria are compared.
"""

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st
from rotor_family import random_rotor, scaled

from autobalancer.shaft.equilibria import _matches, _signatures, find_equilibria
from autobalancer.shaft.model import ShaftModel


def _nondimensional(model: ShaftModel, q: np.ndarray, length: float) -> np.ndarray:
    out = q.copy()
    kinds = np.array([kind for kind, _ in model.layout.beam.masters] * 2)
    out[: 2 * model.plane][kinds == "w"] /= length
    return out


def _twins(model: ShaftModel, a: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Indices of the states ``others`` (B, ndof) that are the state a (ndof,) by the
    equilibria's own rule for the same state (``_matches``), all nondimensional."""
    sig_a, sig = _signatures(model, a[None])[0], _signatures(model, others)
    return np.flatnonzero(_matches(model, a, sig_a, others, sig, 1e-5))


@settings(
    max_examples=24,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: each example takes a second
)
@given(
    seed=st.integers(0, 2**31),
    k=st.floats(-3.0, 3.0),
    m=st.floats(-3.0, 3.0),
    n=st.floats(-3.0, 3.0),
)
def test_equilibria_are_the_same_in_any_units(seed, k, m, n):
    base = random_rotor(np.random.default_rng(seed))
    mass, length, time = 10.0**k, 10.0**m, 10.0**n
    other = scaled(base, mass=mass, length=length, time=time)
    a, b = find_equilibria(base), find_equilibria(other)
    assert (a.no_balance_reason is None) == (b.no_balance_reason is None)
    assert (a.warning is None) == (b.warning is None)
    model_a, model_b = ShaftModel(base), ShaftModel(other)

    unmatched = 0
    others = np.array([_nondimensional(model_b, eb.q, length) for eb in b.equilibria])
    for ea in a.equilibria:
        found = [b.equilibria[i] for i in _twins(model_a, ea.q, others)]
        assert len(found) <= 1
        if not found:
            # every stable equilibrium has its twin; of rotors with dozens of unstable
            # ones (three balancers, four balls), a start on the boundary of two basins
            # may converge in one unit system and not in the other (docs/shaft-model.md)
            assert not ea.stable, ea.ball_angles
            unmatched += 1
            continue
        eb = found[0]
        assert (eb.kind, eb.stable, eb.warning is None) == (ea.kind, ea.stable, ea.warning is None)
        la = np.sort_complex(ea.eigenvalues)
        lb = np.sort_complex(eb.eigenvalues * time)
        top = np.abs(la).max()
        # each eigenvalue of one is an eigenvalue of the other (times the time scale)
        gap = np.abs(la[:, None] - lb[None, :]).min(axis=1)
        assert gap.max() <= 1e-7 * top
        assert eb.max_real_eigenvalue * time == pytest.approx(
            ea.max_real_eigenvalue, rel=1e-5, abs=1e-9 * top
        )
    stable_b = sum(e.stable for e in b.equilibria)
    assert sum(e.stable for e in a.equilibria) == stable_b
    if a.warning is None:  # (outside the small-slope theory the search is not complete)
        assert unmatched <= 0.02 * len(a.equilibria)
        assert abs(len(a.equilibria) - len(b.equilibria)) <= 0.02 * len(a.equilibria)
