"""Sweeps on Dask (autobalancer.parallel): a seeded run gives the same numbers however it
is split and wherever its pieces run, in this process, on a local cluster of two
processes, or on a cluster started as the README says (``dask scheduler`` and
``dask worker``); a cluster that cannot be reached is one line."""

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autobalancer import parallel
from autobalancer.cli import main
from autobalancer.errors import AutobalancerError, ParameterError
from autobalancer.friction.equilibrium_set import set_fraction_sweep
from autobalancer.friction.simulation import random_runs
from autobalancer.presets import load
from autobalancer.shaft.branch import stability_map

DASK = Path(sys.executable).with_name("dask")


@pytest.fixture(scope="module")
def cd_drive():
    return load("cd-drive").params


@pytest.fixture(scope="module")
def shaft():
    return load("flexible-shaft").params


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and one `dask worker` of two processes on loopback, as in the README."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    with open(logs / "scheduler.log", "w") as s_log, open(logs / "worker.log", "w") as w_log:
        scheduler = subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=s_log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        worker = subprocess.Popen(
            [DASK, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
            stdout=w_log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        try:
            from distributed import Client

            with Client(address, timeout=60, set_as_default=False) as client:
                client.wait_for_workers(2, timeout=120)
            yield address
        finally:
            for proc in (worker, scheduler):
                proc.terminate()
            for proc in (worker, scheduler):
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _same_runs(a, b) -> None:
    for name in ("q", "v", "settle_time", "ball_speed", "amplitude"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("settled", "rolling", "in_set"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_local_cluster_of_two_processes_gives_the_runs_of_one_process(cd_drive):
    one = random_runs(cd_drive, 24, seed=5, t_max=4.0, workers=1)
    two = random_runs(cd_drive, 24, seed=5, t_max=4.0, workers=2)
    _same_runs(one, two)
    assert one.settled.any()  # the runs did something to compare


def test_a_running_cluster_gives_the_same_numbers_as_this_process(cluster, cd_drive, shaft):
    here = random_runs(cd_drive, 24, seed=9, t_max=4.0)
    there = random_runs(cd_drive, 24, seed=9, t_max=4.0, scheduler=cluster)
    _same_runs(here, there)
    mu = np.linspace(1e-3, 8e-3, 5)
    a = set_fraction_sweep(cd_drive, mu=mu, grid=48)
    b = set_fraction_sweep(cd_drive, mu=mu, grid=48, scheduler=cluster)
    np.testing.assert_array_equal(a.fraction_in_set, b.fraction_in_set)
    np.testing.assert_array_equal(a.fraction_worse_than_without, b.fraction_worse_than_without)
    omegas, drags = np.linspace(10, 330, 17), np.linspace(0, 10, 7)
    c = stability_map(shaft, omegas, drags)
    d = stability_map(shaft, omegas, drags, scheduler=cluster)
    np.testing.assert_array_equal(c.max_real_eigenvalue, d.max_real_eigenvalue)
    np.testing.assert_array_equal(c.stable, d.stable)
    assert np.isfinite(c.max_real_eigenvalue).any()


def test_the_command_line_runs_a_sweep_on_a_cluster(cluster, capsys):
    argv = ["friction-sweep", "--mu", "0.001:0.008:4", "--grid", "32", "--json"]
    assert main(argv) == 0
    here = capsys.readouterr().out
    assert main([*argv, "--scheduler", cluster]) == 0
    assert capsys.readouterr().out == here
    argv = ["stability-map", "--omega", "50:300:6", "--damping", "0:10:3", "--json"]
    assert main(argv) == 0
    here = capsys.readouterr().out
    assert main([*argv, "--workers", "2"]) == 0
    assert capsys.readouterr().out == here


def test_an_unreachable_scheduler_and_bad_workers_are_one_line(monkeypatch, capsys, cd_drive):
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 2.0)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.monotonic()
    with pytest.raises(AutobalancerError, match="cannot reach the Dask scheduler"):
        random_runs(cd_drive, 4, seed=1, t_max=1.0, scheduler=address)
    assert time.monotonic() - start < 30
    assert main(["friction-sweep", "--mu", "0.001:0.002:2", "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot reach the Dask scheduler" in err
    for workers in (0, 1000, 1.5, True):
        with pytest.raises(ParameterError, match="workers"):
            parallel.map_pieces(abs, [1, 2], workers=workers)
    with pytest.raises(ParameterError, match="scheduler"):
        parallel.map_pieces(abs, [1, 2], scheduler="  ")


def test_progress_and_cancelling_between_pieces():
    seen = []
    assert parallel.map_pieces(abs, [-1, -2, -3], progress=lambda d, n: seen.append((d, n))) == [
        1,
        2,
        3,
    ]
    assert seen == [(1, 3), (2, 3), (3, 3)]
    from autobalancer.errors import Cancelled

    with pytest.raises(Cancelled):
        parallel.map_pieces(abs, [-1, -2, -3], cancelled=lambda: True)
