"""The compiled equations and stepping loop equal the numpy model and the Python loop."""

import numpy as np
import pytest
from bounds_checked import run_bounds_checked
from whole_response import integrate

from autobalancer.numerics.generalized_alpha import GeneralizedAlpha
from autobalancer.presets import load
from autobalancer.shaft import compiled
from autobalancer.shaft.model import ShaftModel
from autobalancer.shaft.response import initial_state, system

LAYOUTS = [
    {},
    {
        "balancers": 1,
        "balancer_z": 0.7,
        "unbalances": 2,
        "unbalance_z": (0.7, 1.6),
        "unbalance_angle": (0.0, 1.0),
        "balls_per_balancer": 3,
        "balancer_translational_damping": 40.0,
        "balancer_rotational_damping": 2.0,
    },
    {"balancer_z": (1.0, 1.0), "balancer_eccentricity": 0.01, "support_damping": (30.0, 0.0)},
    {"shaft_density": 7850.0, "shaft_elements": 3},  # a steel shaft of 12 beam elements
    {  # a stepped, hollow Timoshenko shaft on three supports with an overhung disk
        "sections": 3,
        "section_z": (0.0, 0.6, 1.5),
        "shaft_radius": (0.02, 0.03, 0.015),
        "shaft_inner_radius": (0.0, 0.01, 0.0),
        "shaft_density": 7850.0,
        "shear_deformation": 1,
        "shaft_elements": 2,
        "supports": 3,
        "support_z": (0.2, 1.0, 1.8),
        "support_mass": (0.0, 0.5, 0.0),
        "support_damping": (30.0, 0.0, 50.0),
        "disks": 1,
        "disk_z": 2.0,
        "disk_mass": 4.0,
        "disk_polar_inertia": 0.02,
        "disk_diametral_inertia": 0.011,
    },
]


def _state(model, seed):
    rng = np.random.default_rng(seed)
    d = model.ndof
    q, v, a = rng.normal(size=d) * 1e-2, rng.normal(size=d) * 0.3, rng.normal(size=d) * 30
    q[model.ball_slice()] = rng.uniform(0, 2 * np.pi, model.n_balls)
    return q, v, a


@pytest.mark.parametrize("balls", [True, False])
@pytest.mark.parametrize("overrides", LAYOUTS)
@pytest.mark.parametrize("t", [0.0, 0.3, 2.0])
def test_residual_equals_the_numpy_model_under_a_speed_profile(overrides, t, balls):
    model = ShaftModel(load("flexible-shaft").params.replace(**overrides), balls=balls)
    data = compiled.pack(model, times=(0.1, 1.0), speeds=(50.0, 320.0))
    w, wd = compiled.speed(t, data.times, data.speeds)
    assert (w, wd) == pytest.approx({0.0: (50, 0), 0.3: (110, 300), 2.0: (320, 0)}[t])
    q, v, a = _state(model, 7)
    want = model.residual(q[None], v[None], a[None], np.array([w]), np.array([wd]))[0]
    got = compiled.residual(q, v, a, t, data)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("overrides", [LAYOUTS[0], LAYOUTS[1], LAYOUTS[3]])
def test_iteration_matrix_is_the_combination_of_the_three_jacobians(overrides):
    model = ShaftModel(load("flexible-shaft").params.replace(**overrides))
    data = compiled.pack(model)
    q, v, a = _state(model, 8)
    d, h = model.ndof, 1e-30
    E = 1j * h * np.eye(d)
    Q, V, A = (np.broadcast_to(x, (d, d)) for x in (q, v, a))
    K = model.residual(Q + E, V, A).imag.T / h
    C = model.residual(Q, V + E, A).imag.T / h
    M = model.residual(Q, V, A + E).imag.T / h
    want = M + 0.3 * C + 0.02 * K
    got = compiled.iteration_matrix(q, v, a, 0.0, data, 0.02, 0.3)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("overrides", LAYOUTS)
def test_static_jacobians_are_the_derivatives_of_the_numpy_model_at_rest(overrides):
    model = ShaftModel(load("flexible-shaft").params.replace(**overrides))
    data = compiled.pack(model)
    q, _v, _a = _state(model, 9)
    d, h, w = model.ndof, 1e-30, 250.0
    E = 1j * h * np.eye(d)
    Q, zero = np.broadcast_to(q, (d, d)), np.zeros((d, d))
    omega = np.full(d, w)
    for rates, (dq, dv, da) in enumerate(((E, zero, zero), (zero, E, zero), (zero, zero, E))):
        want = model.residual(Q + dq, zero + dv, zero + da, omega).imag.T / h
        got = compiled.static_jacobians(q[None], np.array([w]), data, rates)[0]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_compiled_stepping_loop_equals_the_python_loop():
    params = load("flexible-shaft").params
    model = ShaftModel(params)
    q0, v0 = initial_state(model)
    q0[model.ball_slice()] = [0.3, 2.0, -1.0, 2.5]
    method = GeneralizedAlpha(0.8)
    fast = integrate(system(model), q0, v0, 0.02, 1e-3, method=method, chunk=7)
    slow = integrate(lambda q, v, a, t: model.residual(q, v, a), q0, v0, 0.02, 1e-3, method=method)
    np.testing.assert_array_equal(fast.t, slow.t)
    scale = np.abs(slow.x).max(axis=0)
    np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-9 * scale.max())
    assert np.max(np.abs(fast.x - slow.x) / scale) < 1e-8


def test_compiled_code_stays_inside_its_arrays(tmp_path):
    """numba does not check indices: run every layout, with and without balls, once with
    bounds checking on (in a fresh process with its own cache)."""
    script = """
import sys
sys.path.insert(0, "tests")  # the helper modules of the tests, as pytest puts them there
import numpy as np
from autobalancer.presets import load
from autobalancer.shaft.response import simulate
from tests.test_shaft_compiled import LAYOUTS
for overrides in LAYOUTS:
    for balls in (True, False):
        simulate(load("flexible-shaft").params.replace(**overrides), 2e-3, h=1e-4, balls=balls)
print("ok")
"""
    run_bounds_checked(script, tmp_path)
