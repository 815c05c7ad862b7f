"""Several sessions of the real server at once (loopback), through the load benchmark's
protocol clients: each session gets the map of each speed it enters (its own; no two
sessions enter the same speed), and a bad argument gives one line."""

import re
import subprocess
import sys
from pathlib import Path

BENCHMARK = Path(__file__).parents[1] / "benchmarks" / "load.py"


def test_three_sessions_at_once_each_get_their_maps():
    proc = subprocess.run(
        [sys.executable, str(BENCHMARK), "--sessions", "1,3", "--updates", "3"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert [line.split(":")[0].strip() for line in lines] == ["1 sessions", "3 sessions"]
    for line in lines:
        median, p90, slowest = (
            float(v)
            for v in re.search(r"median (\d+) ms, 90 % (\d+) ms, slowest (\d+)", line).groups()
        )
        # Each session waits for each of its maps (the title naming its own speed); none
        # of them waits for a whole minute.
        assert 0 < median <= p90 <= slowest < 60_000


def test_bad_arguments_give_one_line():
    proc = subprocess.run(
        [sys.executable, str(BENCHMARK), "--sessions", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines() == [
        "give at most 6 numbers of sessions, each 1..32, and updates 1..20"
    ]
