"""Stick-slip runs to rest (issue 16): the stopping rule, the runs still moving at the cap,
convergence in the step, and the settle-time distribution at the preset's speed."""

import math

import numpy as np
import pytest

from autobalancer.errors import ParameterError
from autobalancer.friction.equilibrium_set import damped_eigenfrequency, in_equilibrium_set, whirl
from autobalancer.friction.simulation import (
    ROLLING_BAND,
    random_initial_conditions,
    random_runs,
    simulate,
)

#: Ball angles inside the equilibrium set of the preset (216.4 rad/s, μ = 2.75e-3), rad.
REST = np.array([2.0, 4.0])


def resting_state(params, beta=REST):
    """Balls stuck at ``beta``, the table on the steady whirl of those angles, at rest in the
    rotating frame: a point of the equilibrium set (Eq. 7)."""
    z = whirl(params, beta)
    q0 = np.array([[z.real, z.imag, *beta]])
    return q0, np.zeros_like(q0)


def test_a_run_at_rest_in_the_equilibrium_set_stops_at_once(cd_drive):
    """Stuck from the first step, the run ends at the first 10 ms check after ``hold``.

    Its settle time is the start of the rest (the end of the first step, dt), not the time
    the run is stopped (≈ hold): from then on the balls did not move.
    """
    assert in_equilibrium_set(cd_drive, REST)
    q0, v0 = resting_state(cd_drive)
    dt, hold = 5e-4, 0.2
    result = simulate(cd_drive, q0, v0, t_max=120.0, dt=dt, hold=hold, record=0, record_every=1)
    assert result.settled[0] and not result.rolling[0]
    assert result.settle_time[0] == pytest.approx(dt)
    stopped = result.trajectory.t[-1]
    assert hold <= stopped - result.settle_time[0] <= hold + 0.01 + 1e-9
    np.testing.assert_array_equal(result.q[0, 2:], REST)  # stuck: not moved at all
    assert np.all(result.trajectory.stick)


def test_a_run_does_not_stop_while_a_ball_slips(cd_drive):
    """Ball 1 starts sliding at 20 rad/s from the resting state: friction brakes it (about
    0.2 s), it sticks elsewhere, and only then does the rest, and the hold, begin."""
    q0, v0 = resting_state(cd_drive)
    v0[0, 2] = 20.0
    result = simulate(cd_drive, q0, v0, record=0, record_every=1)
    tr = result.trajectory
    slipping = ~np.all(tr.stick, axis=1)
    last_slip = tr.t[np.flatnonzero(slipping)[-1]]
    assert last_slip > 0.1  # it did slide for a while
    assert result.settled[0]
    assert result.settle_time[0] > last_slip
    assert tr.t[-1] >= result.settle_time[0] + result.hold - 1e-12
    assert in_equilibrium_set(cd_drive, result.beta[0])
    # Without friction the balls never stick: the run goes on to the cap, and with a cap
    # shorter than the two rolling-mode windows it is counted as slow.
    free = simulate(cd_drive.replace(mu=0.0), q0, v0, t_max=0.5, record=0)
    assert not free.settled[0] and not free.rolling[0]
    assert free.trajectory.t[-1] == pytest.approx(0.5)
    assert np.isnan(free.settle_time[0]) and np.all(np.isnan(free.ball_speed))
    assert free.to_dict()["fraction_slow"] == 1.0


def test_runs_still_moving_at_the_cap_are_rolling_or_slow(cd_drive):
    """Start 7 of seed 7 has ball 1 in the rolling mode from about 4 s (until 59 s at the
    default step); a ball still braking from a fast start is slow."""
    q0, v0 = random_initial_conditions(cd_drive, 10, seed=7)
    rolling = simulate(cd_drive, q0[7:8], v0[7:8], t_max=5.0)
    assert not rolling.settled[0] and rolling.rolling[0]
    speed = rolling.ball_speed[0, 0]  # relative to the rotor over the last second, rad/s
    w_d = damped_eigenfrequency(cd_drive)
    assert -42.0 < speed < -36.0
    assert abs(cd_drive.omega + speed - w_d) <= ROLLING_BAND * w_d
    assert abs(rolling.ball_speed[0, 1]) < 1.0  # the other ball creeps
    summary = rolling.to_dict()
    assert summary["fraction_rolling"] == 1.0 and summary["fraction_slow"] == 0.0
    assert summary["settle_time_median"] is None and summary["runs"][0]["rolling"] is True

    # μ ten times smaller: from +150 rad/s friction brakes ball 1 for about 10 s.
    slow_params = cd_drive.replace(mu=2.75e-4)
    q0, v0 = resting_state(cd_drive)
    v0[0, 2] = 150.0
    slow = simulate(slow_params, q0, v0, t_max=2.5)
    assert not slow.settled[0] and not slow.rolling[0]
    assert 50.0 < slow.ball_speed[0, 0] < 150.0
    assert slow.to_dict()["fraction_slow"] == 1.0


def test_bad_caps_are_one_line_parameter_errors(cd_drive):
    q0, v0 = resting_state(cd_drive)
    for t_max in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ParameterError, match="t_max must be a finite number > 0"):
            simulate(cd_drive, q0, v0, t_max=t_max)
    with pytest.raises(ParameterError, match=r"t_max \(0.0005 s\) must be at least two"):
        simulate(cd_drive, q0, v0, t_max=5e-4, dt=5e-4)


def _angle_difference(a, b):
    """|a - b| wrapped to [0, π], rad."""
    return np.abs(np.angle(np.exp(1j * (a - b))))


def test_resting_angles_and_settle_times_converge_with_the_step(cd_drive):
    """The starts of seed 3 among its first 24 that rest within 4 s at dt = 5e-4 s (13 of
    them; the others are in the rolling mode then), again at dt/4 = 1.25e-4 s.

    Measured, dt against dt/4, over the 12 runs that rest at the same place (24 angles):
    resting angles median 0.43°, 90 % 3.8°, largest 14.0°; settle times median 3.2 ms,
    largest 11.3 ms. One run (index 23) rests 146° away at dt/4: a ball that stops where
    the force driving it barely stays below μN is carried on by a small change. dt/2
    against dt/4 gives 0.17°, 1.5°, 2.7°, 0.8 ms and 5.8 ms, about a third as first order
    predicts. Tolerances: 3 times the measured values, and at most 2 of the 13 runs
    elsewhere (measured 1). Runs that go through the rolling mode are not compared one by
    one: when they leave it and where they then rest depend on the step
    (docs/friction-model.md, Sec. 4).
    """
    q0, v0 = random_initial_conditions(cd_drive, 24, seed=3)
    coarse = simulate(cd_drive, q0, v0, t_max=4.0, dt=5e-4)
    fast = np.flatnonzero(coarse.settled)
    assert fast.size == 13
    fine = simulate(cd_drive, q0[fast], v0[fast], t_max=6.0, dt=1.25e-4)
    assert fine.settled.all()
    d_beta = np.degrees(_angle_difference(fine.beta, coarse.beta[fast]))
    d_time = np.abs(fine.settle_time - coarse.settle_time[fast])
    elsewhere = np.any(d_beta > 30.0, axis=1)
    assert elsewhere.sum() <= 2
    same = ~elsewhere
    assert np.median(d_beta[same]) <= 3 * 0.43
    assert np.percentile(d_beta[same], 90) <= 3 * 3.8
    assert d_beta[same].max() <= 3 * 14.0
    assert np.median(d_time[same]) <= 3 * 3.2e-3
    assert d_time[same].max() <= 3 * 11.3e-3


#: The runs to rest of seed 1, 1000 starts (``autobalancer friction-sim --runs 1000 --seed 1
#: --json``, cap 120 s, dt = 5e-4 s): every run settled; settle-time median 2.47 s, 90th
#: percentile 62.5 s, largest 105.8 s; 55.5 % settled within 10 s.
REFERENCE = {"median": 2.465, "p90": 62.53, "within_10s": 0.555}


def _three_sigma(p: float, n: int, n_reference: int = 1000) -> float:
    """Three binomial standard errors of a fraction p seen in n runs, against a reference
    fraction from n_reference runs: 3 sqrt(p(1 - p)(1/n + 1/n_reference))."""
    return 3 * math.sqrt(p * (1 - p) * (1 / n + 1 / n_reference))


def test_200_runs_come_to_rest_with_the_reference_settle_time_distribution(cd_drive):
    """200 random starts of seed 2 at 216.4 rad/s, μ = 2.75e-3, each to rest (cap 120 s).

    Every one of the 1000 reference runs settled, so the fraction of runs that never do is
    below 0.3 % (95 %, rule of three): at most 3 of 200 may be left (Poisson probability
    of more: 0.3 %). The settle-time quantiles are tested by their ranks: the number of
    runs below the reference median (90th percentile) is binomial with p = 0.5 (0.9), so
    its fraction must lie within three standard errors, those of this sample and of the
    reference together (:func:`_three_sigma`: ±0.116 and ±0.070); likewise the fraction at
    rest within 10 s (p = 0.555, ±0.115). Measured for seed 2: all 200 settled; median
    5.24 s, 90 % 63.4 s, largest 69.6 s; below the reference median 47.5 %, below its 90th
    percentile 85.5 %, within 10 s 54.5 %. The median itself is loose (2.47 s for seed 1,
    5.24 s here): it falls in the gap between the runs that rest within a few seconds and
    those that leave the rolling mode after 10-100 s. About 5 s on two busy cores.
    """
    result = random_runs(cd_drive, 200, seed=2, t_max=120.0, workers=2)
    n = result.settled.size
    assert result.settled.sum() >= n - 3
    times = result.settle_time[result.settled]
    below_median = np.sum(times <= REFERENCE["median"]) / n
    below_p90 = np.sum(times <= REFERENCE["p90"]) / n
    within_10s = np.sum(times <= 10.0) / n
    assert abs(below_median - 0.5) <= _three_sigma(0.5, n)
    assert abs(below_p90 - 0.9) <= _three_sigma(0.9, n)
    assert abs(within_10s - REFERENCE["within_10s"]) <= _three_sigma(REFERENCE["within_10s"], n)
    summary = result.to_dict()
    assert summary["settle_time_median"] == pytest.approx(np.median(times))
    assert summary["settle_time_p90"] == pytest.approx(np.percentile(times, 90))
    assert summary["settle_time_max"] == pytest.approx(times.max()) and times.max() <= 120.0
    assert summary["fraction_rolling"] + summary["fraction_slow"] == pytest.approx(
        1 - summary["fraction_settled"]
    )
    assert in_equilibrium_set(cd_drive, result.beta[result.settled]).all()
