"""The reduced problem of still balancers with three balls or more (shaft/ball_groups.py).

Checked against second routes: the torque's three harmonics against the model's residual
at random angles, and the explicit solutions of the reduced problem against a brute-force
solution of the same equations (scipy's ``root`` from many random starts) for random
torques.
"""

import numpy as np
import pytest
from rotor_family import random_rotor
from scipy.optimize import root

from autobalancer.shaft import compiled
from autobalancer.shaft.balancing import linear_balancing
from autobalancer.shaft.ball_groups import BallTorque, ball_torques, group_solutions
from autobalancer.shaft.branch import balanced_branch, stability_sweep
from autobalancer.shaft.equilibria import balanced_equilibrium, equilibria, station_amplitudes
from autobalancer.shaft.model import ShaftModel


def _rotor_with(balls: int, seed: int = 3):
    params = random_rotor(np.random.default_rng(seed)).replace(balls_per_balancer=balls)
    return params, ShaftModel(params)


def test_the_torque_on_a_ball_is_a_trigonometric_polynomial_of_degree_two():
    """At a tilted, whirling state the torque on a ball at any angle is Re(C0 + C1 e^{iφ} +
    C2 e^{2iφ}) with the harmonics from eight samples, and linear in the station's whirl."""
    params, model = _rotor_with(3)
    rng = np.random.default_rng(0)
    q = linear_balancing(model, np.array([params.omega])).state[0]
    b = model.ball_slice().start
    q[:b] += 1e-3 * params.race_radius[0] * rng.standard_normal(b)  # whirl and tilt
    (torque,) = ball_torques(model, q[None], [0])
    assert abs(torque.base[2]) > 0 and not torque.exact_continuum
    phi = rng.uniform(0, 2 * np.pi, 20)
    Q = np.repeat(q[None], phi.size, axis=0)
    Q[:, b] = phi
    R = compiled.static_residuals(Q, np.full(phi.size, params.omega), compiled.pack(model))[:, b]
    assert torque.at(phi)[:, 0] == pytest.approx(R, abs=1e-9 * np.abs(R).max())
    # a whirl u of the station adds (∂g/∂x, ∂g/∂y)·u
    masters = model.layout.beam.masters
    ix = masters.index(("w", model.layout.balancer_node[0]))
    du = np.array([3e-4, -2e-4]) * params.race_radius[0]
    Q[:, ix] += du[0]
    Q[:, model.plane + ix] += du[1]
    R2 = compiled.static_residuals(Q, np.full(phi.size, params.omega), compiled.pack(model))[:, b]
    G = torque.at(phi)
    assert G[:, 0] + G[:, 1:] @ du == pytest.approx(R2, abs=1e-9 * np.abs(R2).max())


def _random_torque(rng: np.random.Generator) -> BallTorque:
    """Harmonics of the shape the model gives (C1 linear in u with ∂C1/∂u ~ -i m ω² ρ (1,
    -i)), a tilt term C2 and small C0 and C1 at u = 0; unit ρ."""
    c2 = 0.3 * (rng.standard_normal() + 1j * rng.standard_normal())
    base = np.array([0.02 * rng.standard_normal(), 0.05 * (rng.standard_normal() + 1j), c2])
    per_u = np.zeros((2, 3), complex)
    per_u[0, 1] = -1j * (1 + 0.1 * rng.standard_normal())
    per_u[1, 1] = -1.0 + 0.1j * rng.standard_normal()
    return BallTorque(base, per_u, 1.0)


def _brute_force(torque: BallTorque, resultant: complex, p: int, rng) -> list[np.ndarray]:
    """Distinct solutions (angles) of the p + 2 reduced equations from 120 random starts."""
    out = []

    def equations(x):
        phi, u = x[:p], x[p:]
        G = torque.at(phi)
        s = np.exp(1j * phi).sum() - resultant
        return np.concatenate([G[:, 0] + G[:, 1:] @ u, [s.real, s.imag]])

    for _ in range(120):
        x0 = np.concatenate([rng.uniform(0, 2 * np.pi, p), 0.3 * rng.standard_normal(2)])
        sol = root(equations, x0, tol=1e-13)
        angles = np.mod(sol.x[:p], 2 * np.pi)
        good = sol.success and np.abs(equations(sol.x)).max() < 1e-10
        if good and not any(_same_set(angles, a) for a in out):
            out.append(angles)
    return out


def _same_set(a: np.ndarray, b: np.ndarray) -> bool:
    k = np.arange(1, a.size + 1)
    return bool(
        np.abs(np.exp(1j * np.outer(k, a)).sum(1) - np.exp(1j * np.outer(k, b)).sum(1)).max() < 1e-6
    )


@pytest.mark.parametrize("p", [3, 4])
def test_the_explicit_solutions_are_all_solutions_of_the_reduced_problem(p):
    """For random torques and resultants: every explicit solution solves the reduced
    equations, and every solution that brute force finds is among them."""
    rng = np.random.default_rng(p)
    checked = 0
    for _ in range(5):
        torque = _random_torque(rng)
        resultant = rng.uniform(0.2, p - 0.5) * np.exp(1j * rng.uniform(0, 2 * np.pi))
        found = group_solutions(torque, resultant, p)
        for u, angles in found:
            G = torque.at(angles)
            assert np.abs(G[:, 0] + G[:, 1:] @ u).max() < 1e-8
            assert abs(np.exp(1j * angles).sum() - resultant) < 1e-10
        brute = _brute_force(torque, resultant, p, rng)
        for angles in brute:
            assert any(_same_set(angles, a) for _, a in found), np.degrees(angles)
            checked += 1
    print(f"{checked} distinct solutions found by brute force, all among the explicit ones")
    assert checked >= 10


@pytest.mark.parametrize("seed", [1, 29])
def test_the_balanced_branch_is_the_stable_group_that_the_search_reports(seed):
    """With four (seed 1) and three (seed 29, perfect balancing) balls, the stability sweep
    follows the stable balanced state that ``equilibria`` reports (where runs to rest end,
    tests/test_shaft_family.py), not the unstable symmetric one."""
    params = random_rotor(np.random.default_rng(seed))
    stable = [e for e in equilibria(params) if e.kind == "balanced" and e.stable]
    assert len(stable) == 1
    omegas = params.omega * np.array([0.95, 1.0, 1.05])
    branch = balanced_branch(params, omegas)
    sweep = stability_sweep(params, omegas)
    model = ShaftModel(params)
    got = station_amplitudes(model, branch[1])
    assert list(got.values()) == pytest.approx(
        list(stable[0].amplitudes.values()), rel=1e-6, abs=1e-12
    )
    assert sweep.stable[1]
    assert balanced_equilibrium(params).stable
