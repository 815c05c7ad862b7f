"""The compiled stick-slip runs (autobalancer.friction.compiled) equal the numpy reference."""

import numpy as np
import pytest
from bounds_checked import run_bounds_checked

from autobalancer.errors import Cancelled
from autobalancer.friction.simulation import (
    _integrate,
    _integrate_reference,
    random_initial_conditions,
)
from autobalancer.profiles import SpeedProfile

PROFILES = {
    "constant": None,
    "ramp": SpeedProfile.ramp(200.0, 216.4, 0.5),
}


def _starts(params):
    """Starts 0-7 of seed 5 (most rest within 2 s at the preset) and start 7 of seed 7 (in
    the rolling mode from about 4 s)."""
    q5, v5 = random_initial_conditions(params, 8, seed=5)
    q7, v7 = random_initial_conditions(params, 8, seed=7)
    return np.concatenate([q5, q7[7:]]), np.concatenate([v5, v7[7:]])


def _both(params, q0, v0, **options):
    options = {"dt": 5e-4, "hold": 0.2, "rtol": 0.02, "viscous": False} | options
    options["profile"] = options.get("profile") or SpeedProfile.constant(params.omega)
    return _integrate(params, q0, v0, **options), _integrate_reference(params, q0, v0, **options)


def _angle_difference(a, b):
    """|a - b| wrapped to [0, π], rad."""
    return np.abs(np.angle(np.exp(1j * (a - b))))


@pytest.mark.parametrize("viscous", [False, True], ids=["coulomb", "viscous"])
@pytest.mark.parametrize("profile", PROFILES, ids=list(PROFILES))
def test_compiled_runs_equal_the_numpy_reference(cd_drive, profile, viscous):
    """Nine seeded runs, 3.5 s, each way: the same flags, settle times within one step,
    resting angles within 1e-9 rad, and the recorded trajectory of one run.

    On x86-64 with FMA, where numpy's complex products fuse their multiply-adds as the
    kernel's do, both are equal bit for bit (measured: every number here, and 24 runs of
    seed 7 to 60 s, some rolling for 54 s). Elsewhere they differ by rounding: a kernel
    with unfused products differs from numpy by at most 5e-13 rad in the resting angles of
    runs that rest within 2 s, by 1e-8 rad in those rolling at the cap after 4 s, and by up
    to 2e-6 rad in runs that rolled for tens of seconds (the rolling mode amplifies any
    difference, docs/friction-model.md, Sec. 4), with the same flags and settle times. So
    the tolerances: 1e-9 rad for angles at rest, 1e-6 rad/s for the mean ball speeds of a
    run rolling at the cap (an angle difference of 1e-8 rad over the 1 s window is 1e-8
    rad/s).
    """
    q0, v0 = _starts(cd_drive)
    ours, ref = _both(
        cd_drive, q0, v0, t_max=3.5, profile=PROFILES[profile], viscous=viscous, record=1
    )
    q, v, settled, settle_time, rolling, speed, trajectory = ours
    assert settled.sum() >= 3  # the comparison covers runs at rest ...
    np.testing.assert_array_equal(settled, ref[2])
    np.testing.assert_array_equal(rolling, ref[4])
    np.testing.assert_allclose(settle_time, ref[3], rtol=0, atol=5e-4)  # one step
    assert np.all(_angle_difference(q[settled, 2:], ref[0][settled, 2:]) <= 1e-9)
    assert np.all(v[settled, 2:] == 0.0) and np.all(ref[1][settled, 2:] == 0.0)
    moving = ~settled
    assert moving.any()  # ... and at the cap
    np.testing.assert_allclose(speed[moving], ref[5][moving], rtol=0, atol=1e-6)
    assert np.isnan(speed[settled]).all() and np.isnan(ref[5][settled]).all()
    expected = ref[6]
    np.testing.assert_array_equal(trajectory.t, expected.t)
    np.testing.assert_array_equal(trajectory.omega, expected.omega)
    np.testing.assert_array_equal(trajectory.stick, expected.stick)
    np.testing.assert_allclose(trajectory.q, expected.q, rtol=0, atol=1e-9)


def test_compiled_runs_of_three_balls_equal_the_reference(cd_drive):
    """Three balls: numpy's einsum adds three or more products in another order than the
    kernel's sums from the left, so the runs differ by rounding (measured: at most 5e-13 rad
    in the angles, 2e-12 rad/s in the velocities over 4 s)."""
    params = cd_drive.replace(balls=3)
    q0, v0 = random_initial_conditions(params, 6, seed=11)
    ours, ref = _both(params, q0, v0, t_max=3.0)
    np.testing.assert_array_equal(ours[2], ref[2])
    np.testing.assert_allclose(ours[3], ref[3], rtol=0, atol=5e-4)
    np.testing.assert_allclose(ours[0], ref[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours[1], ref[1], rtol=0, atol=1e-8)


def test_cancelled_is_polled_where_the_reference_polls_it(cd_drive):
    """After every 10 ms of simulated time while some run still moves, whichever way the
    runs are integrated; a callback that never cancels changes nothing."""
    q0, v0 = random_initial_conditions(cd_drive, 6, seed=5)
    polls = {"compiled": 0, "reference": 0}

    def counter(name):
        def cancelled():
            polls[name] += 1
            return False

        return cancelled

    options = dict(
        t_max=2.5,
        dt=5e-4,
        profile=SpeedProfile.constant(cd_drive.omega),
        viscous=False,
        hold=0.2,
        rtol=0.02,
    )
    ours = _integrate(cd_drive, q0, v0, cancelled=counter("compiled"), **options)
    ref = _integrate_reference(cd_drive, q0, v0, cancelled=counter("reference"), **options)
    assert polls["compiled"] == polls["reference"] > 100
    free = _integrate(cd_drive, q0, v0, **options)
    for a, b, c in zip(ours[:6], ref[:6], free[:6], strict=True):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    polled = []

    def cancelled():
        polled.append(1)
        return len(polled) == 3

    with pytest.raises(Cancelled, match=r"cancelled at t = 0\.0205 s"):
        _integrate(cd_drive, q0, v0, cancelled=cancelled, **options)


def test_the_compiled_step_stays_inside_its_arrays(tmp_path):
    """numba does not check indices: run one, two and three balls, recording, a profile and
    the viscous drag once with bounds checking on (in a fresh process, its own cache)."""
    script = """
import numpy as np
from autobalancer.presets import load
from autobalancer.friction.simulation import random_runs
from autobalancer.profiles import SpeedProfile
params = load("cd-drive").params
ramp = SpeedProfile.ramp(100.0, 216.4, 0.2)
for balls in (1, 2, 3):
    p = params.replace(balls=balls)
    random_runs(p, 3, 1, t_max=2.2, record=1, record_every=3, viscous=balls == 2)
    random_runs(p, 2, 2, t_max=0.5, profile=ramp, cancelled=lambda: False)
print("ok")
"""
    run_bounds_checked(script, tmp_path)
