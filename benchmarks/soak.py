"""A soak of the dashboard server: steady sessions at a person's pace, others opening and
closing, the server's memory over time.

    python benchmarks/soak.py [--minutes 5] [--sessions 8] [--churn 2] [--num-procs 1]

Starts ``autobalancer serve`` on 127.0.0.1 (with ``AUTOBALANCER_DEBUG_SESSIONS=1``) and
runs, for ``--minutes``, the load benchmark's protocol clients (benchmarks/load.py):

* ``--sessions`` steady sessions, each entering a new drive speed Ω once a second (the
  speeds cycle through 64 values, more than the map cache holds);
* ``--churn`` clients that each open a session, enter a speed, every fourth time also open
  the shaft's tab (its jobs start), close it and open the next, for the whole run.

Every 30 s it prints the server's resident memory (VmRSS of its processes, MiB), the
sessions opened so far and, with one server process, the per-session objects alive
(``/debug/sessions``, after a collection: those of the open sessions and of closed ones not
yet discarded), and the median, 95th percentile and slowest map of the steady sessions in
that interval. At the end: the same over the whole run, the memory at the start of the
run and at the end once every session is closed and discarded, and that difference per
session opened, from the start (which includes the warm-up: caches filling, the first
renders) and from the first report.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from browser import free_port, start_server
from load import Client, enter_speed, percentile, process_tree, speed_input, visit

#: Seconds between reports, and the steady sessions' pause between entries.
REPORT_EVERY = 30.0
PERIOD = 1.0
#: Speeds the sessions cycle through (rad/s; the map cache holds 32).
SPEEDS = [round(200.0 + 0.7 * k, 1) for k in range(64)]


def rss_mib(pid: int) -> float:
    """VmRSS of process ``pid`` and of its child processes (MiB)."""
    total = 0
    for current in process_tree(pid):
        try:
            with open(f"/proc/{current}/status", encoding="ascii") as status:
                total += next(int(line.split()[1]) for line in status if line.startswith("VmRSS"))
        except (OSError, StopIteration):
            continue
    return total / 1024


def debug(port: int) -> dict | None:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/debug/sessions", timeout=60) as r:
            return json.loads(r.read())
    except OSError:
        return None


def summary(times: list[float]) -> str:
    if not times:
        return "no maps"
    return (
        f"median {statistics.median(times) * 1e3:.0f} ms, 95 % "
        f"{percentile(times, 95) * 1e3:.0f} ms, slowest {max(times) * 1e3:.0f} ms "
        f"({len(times)} maps)"
    )


async def soak(port: int, pid: int, args: argparse.Namespace, marks: list) -> int:
    """Run the sessions; ``marks`` gets (sessions opened, RSS MiB) at each report."""
    end = time.monotonic() + 60 * args.minutes
    times: list[float] = []
    opened = [0]
    errors: list[str] = []

    async def steady(index: int) -> None:
        client = await Client.open(port)
        omega = speed_input(await client.document())
        opened[0] += 1
        k = index * 7
        due = time.monotonic()
        while time.monotonic() < end:
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            due += PERIOD
            speed = SPEEDS[k % len(SPEEDS)]
            k += 1
            began = time.perf_counter()
            await enter_speed(client, omega, speed)
            times.append(time.perf_counter() - began)
        client.socket.close()

    async def churn(index: int) -> None:
        k = index
        while time.monotonic() < end:
            try:
                await visit(port, SPEEDS[(3 * k) % len(SPEEDS)], shaft=k % 4 == 0)
            except (TimeoutError, ConnectionError, OSError) as exc:
                errors.append(f"{type(exc).__name__}: {exc}")
            opened[0] += 1
            k += args.churn

    async def report() -> None:
        began, shown = time.monotonic(), 0
        while time.monotonic() < end:
            await asyncio.sleep(min(REPORT_EVERY, max(0.0, end - time.monotonic())))
            state = await asyncio.get_running_loop().run_in_executor(None, debug, port)
            live = state["live"] if state and args.num_procs == 1 else "-"
            marks.append((opened[0], rss_mib(pid)))
            print(
                f"{(time.monotonic() - began) / 60:5.1f} min: RSS {marks[-1][1]:6.0f} MiB, "
                f"{opened[0]} sessions opened, live {live}; {summary(times[shown:])}",
                flush=True,
            )
            shown = len(times)

    tasks = [steady(i) for i in range(args.sessions)] + [churn(i) for i in range(args.churn)]
    await asyncio.gather(report(), *tasks)
    print(f"whole run: {summary(times)}; {len(errors)} client errors", flush=True)
    for error in errors[:5]:
        print("  ", error)
    return opened[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0, help="length of the run (5)")
    parser.add_argument("--sessions", type=int, default=8, help="steady sessions (8)")
    parser.add_argument("--churn", type=int, default=2, help="clients opening and closing (2)")
    parser.add_argument("--num-procs", type=int, default=1, help="server processes (1)")
    args = parser.parse_args()
    if not (0.1 <= args.minutes <= 240 and 0 <= args.sessions <= 64 and 0 <= args.churn <= 16):
        raise SystemExit("give 0.1..240 minutes, 0..64 steady sessions and 0..16 churn clients")
    if not 1 <= args.num_procs <= 8:
        raise SystemExit("give 1..8 server processes")
    port = free_port()
    server = start_server(port, args.num_procs, {"AUTOBALANCER_DEBUG_SESSIONS": "1"})
    try:
        first = rss_mib(server.pid)
        print(f"server started: RSS {first:.0f} MiB", flush=True)
        marks: list = []
        opened = asyncio.run(soak(port, server.pid, args, marks))
        deadline = time.monotonic() + 120  # until the closed sessions are discarded
        while (state := debug(port)) and state["sessions"] and time.monotonic() < deadline:
            time.sleep(1.0)
        last = rss_mib(server.pid)
        live = state["live"] if state and args.num_procs == 1 else "-"
        print(
            f"after the run, every session closed: RSS {last:.0f} MiB (from {first:.0f}), "
            f"{(last - first) * 1024 / max(opened, 1):.0f} KiB per session opened "
            f"({opened}); live {live}"
        )
        if len(marks) >= 2 and opened > marks[0][0]:  # the first report: after the warm-up
            since = (last - marks[0][1]) * 1024 / (opened - marks[0][0])
            print(
                f"since the first report ({marks[0][1]:.0f} MiB, {marks[0][0]} sessions opened): "
                f"{since:.0f} KiB per session opened"
            )
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
