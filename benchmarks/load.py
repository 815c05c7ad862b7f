"""How the dashboard server copes with several sessions at once: light clients on loopback.

    python benchmarks/load.py [--sessions 1,4,8,16] [--updates 15] [--num-procs N]
    python benchmarks/load.py --sessions 30 --rate 1 --seconds 30 [--num-procs N]

Starts ``autobalancer serve`` on 127.0.0.1 and, for each number N of ``--sessions``, opens
N sessions of the dashboard at once. Each is a minimal client of Bokeh's WebSocket protocol
(what a page does, without drawing: it pulls the document, then sends model changes and
reads the server's messages, decoding only their JSON): all clients share one event loop
here, so that they take little processor time from the server. Together, each session then
enters ``--updates`` new drive speeds Ω into the friction section's input one after
another, as a browser does on Enter (the input's ``value``, then ``value_throttled``, two
messages), each as soon as the previous map has arrived; no speed repeats, so no map comes
from a cache. Reported per N: the median and the 90th percentile of the time from sending
a change to receiving the new map (the message that gives the map's title the new Ω), the
slowest, the 95th percentile, the maps per second served, and the median against that of
the first N (one session by default). Back to back, the maps per second of many sessions
are the server's saturation rate.

``--rate R`` enters at a person's pace instead: each session enters a new speed every 1/R
s (starting at a random moment of the first period) for ``--seconds`` (or right after
its previous map, should that come later), as a class of N students would; the same
numbers are reported. ``--num-procs`` is the server's (``autobalancer serve
--num-procs``; each session is served by one of the processes).

Each server first serves a warm-up session per process (its first page renders the figures
for the first time). Each line also gives the server's processor time per map (its
processes' user and system time over the entries, divided by the maps: on a machine shared
with other work this varies far less than the times, and 1000 / it is the saturation rate
of one process on a core of its own), and, for the sessions opening at once before the
entries: the server's processor time per page (until the server is idle again: with the
parts a page adds once loaded), when the last document arrived and the longest the
server's event loop did not answer a trivial request (``GET /liveness``, polled every
20 ms) while it built their pages.

``--baseline DIR`` measures a second version of the package as well, in the same run:
the server started with ``PYTHONPATH=DIR`` (a copy of the package as ``DIR/autobalancer``),
each level ``--repeat`` times alternating with this version, each on a fresh server; at
the end the ratios (this version / the baseline) of the medians of these measurements.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import statistics
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from bokeh.util.token import generate_jwt_token, generate_session_id
from tornado.httpclient import HTTPRequest
from tornado.websocket import websocket_connect

sys.path.insert(0, str(Path(__file__).parent))

from browser import free_port, start_server

#: Seconds a client waits for one map before it reports a failure.
TIMEOUT = 30.0


class Client:
    """One session of the dashboard over Bokeh's protocol (messages of a header, metadata
    and content frame, then a header and a binary frame per buffer)."""

    def __init__(self, socket) -> None:
        self.socket = socket

    @classmethod
    async def open(cls, port: int) -> Client:
        token = generate_jwt_token(generate_session_id())
        request = HTTPRequest(
            f"ws://127.0.0.1:{port}/ws", connect_timeout=TIMEOUT, request_timeout=TIMEOUT
        )
        socket = await websocket_connect(
            request, subprotocols=["bokeh", token], max_message_size=2**26
        )
        socket.protocol.set_nodelay(True)  # each frame at once, as browsers send them
        client = cls(socket)
        await client.receive()  # ACK
        return client

    async def send(self, msgtype: str, content: dict) -> None:
        header = {"msgid": uuid.uuid4().hex, "msgtype": msgtype}
        for frame in (header, {}, content):
            await self.socket.write_message(json.dumps(frame))

    async def receive(self) -> tuple[dict, dict]:
        """The next message's header and content (its buffers are read and dropped)."""
        frames = []
        for _ in range(3):
            frame = await self.socket.read_message()
            if frame is None:
                raise ConnectionError("the server closed the session")
            frames.append(frame)
        header = json.loads(frames[0])
        for _ in range(2 * header.get("num_buffers", 0)):
            await self.socket.read_message()
        return header, json.loads(frames[2])

    async def document(self) -> dict:
        """The session's document; then tells the server the page is ready, as a page does
        once it has drawn (Panel treats a session as loaded from then on)."""
        await self.send("PULL-DOC-REQ", {})
        while True:
            header, content = await self.receive()
            if header["msgtype"] == "PULL-DOC-REPLY":
                break
        ready = {"type": "event", "name": "document_ready", "values": {"type": "map"}}
        event = {"kind": "MessageSent", "msg_type": "bokeh_event", "msg_data": ready}
        await self.send("PATCH-DOC", {"events": [event]})
        return content["doc"]


def model_ids(document: dict, name: str, **attributes) -> list[str]:
    """The ids of the document's models of type ``name`` with these ``attributes``."""
    found = []

    def walk(node) -> None:
        if isinstance(node, dict):
            values = node.get("attributes", {})
            if node.get("name") == name and all(values.get(k) == v for k, v in attributes.items()):
                found.append(node["id"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(document)
    return found


def speed_input(document: dict) -> str:
    """The id of the friction section's Ω input (the spinner with format 0.0)."""
    found = model_ids(document, "Spinner", format="0.0")
    if len(found) != 1:
        raise SystemExit(f"expected one Ω input in the page, found {len(found)}")
    return found[0]


def tabs_id(document: dict) -> str:
    """The id of the page's tabs (one per paper)."""
    (found,) = model_ids(document, "panel.models.tabs.Tabs")
    return found


async def enter_speed(client: Client, omega: str, speed: float) -> None:
    """Enter ``speed`` into the Ω input ``omega`` as a page does on Enter; returns once
    the new map has arrived."""
    title = f"Equilibrium set at Ω = {speed:g} rad/s"
    for attr in ("value", "value_throttled"):
        event = {"kind": "ModelChanged", "model": {"id": omega}, "attr": attr, "new": speed}
        await client.send("PATCH-DOC", {"events": [event]})
    while True:
        header, content = await asyncio.wait_for(client.receive(), TIMEOUT)
        if header["msgtype"] == "PATCH-DOC" and _is_map(content, title):
            return


async def open_shaft_tab(client: Client, tabs: str, wait: bool = True) -> None:
    """Open the shaft's tab (``tabs``: :func:`tabs_id`); with ``wait``, return once its
    stability diagram has arrived."""
    event = {"kind": "ModelChanged", "model": {"id": tabs}, "attr": "active", "new": 1}
    await client.send("PATCH-DOC", {"events": [event]})
    while wait:
        _header, content = await asyncio.wait_for(client.receive(), TIMEOUT)
        if "over speed" in json.dumps(content, ensure_ascii=False):
            return


async def visit(port: int, speed: float, shaft: bool) -> None:
    """One short session: open the page, enter ``speed``, with ``shaft`` open the shaft's
    tab, then close the connection."""
    client = await Client.open(port)
    document = await client.document()
    await enter_speed(client, speed_input(document), speed)
    if shaft:
        await open_shaft_tab(client, tabs_id(document))
    client.socket.close()


def _is_map(content: dict, title: str) -> bool:
    return any(
        event.get("attr") == "text" and str(event.get("new", "")).startswith(title)
        for event in content.get("events", ())
    )


async def session(
    port: int,
    speeds: list[float],
    start: asyncio.Event,
    period: float = 0.0,
    opened: list[float] | None = None,
) -> list[float]:
    """Open a session, wait for ``start``, enter ``speeds`` (one every ``period`` s from a
    random moment of the first period; 0: each as soon as the previous map is there); the
    time of each map (s). The seconds from opening to the document are added to
    ``opened``."""
    began = time.perf_counter()
    client = await Client.open(port)
    omega = speed_input(await client.document())
    if opened is not None:
        opened.append(time.perf_counter() - began)
    await start.wait()
    times = []
    due = time.perf_counter() + random.uniform(0.0, period)
    for speed in speeds:
        if period:
            await asyncio.sleep(max(0.0, due - time.perf_counter()))
            due += period
        began = time.perf_counter()
        await enter_speed(client, omega, speed)
        times.append(time.perf_counter() - began)
    client.socket.close()
    return times


@dataclass
class Run:
    """One level's measurements: every map's time (s), the wall time of the entries (s),
    the server's processor time over them (s), the seconds each session took to get its
    document, the longest the server took to answer a trivial request meanwhile (s) and
    the server's processor time per page opened (s; until the entries start, including
    the parts a page adds once loaded)."""

    times: list[float]
    wall: float
    cpu: float
    opened: list[float]
    loop_held: float
    cpu_per_page: float

    @property
    def cpu_per_map(self) -> float:
        return self.cpu / len(self.times)


def process_tree(pid: int) -> list[int]:
    """Process ``pid`` and its child processes, theirs and so on (those still running)."""
    pids, tree = [pid], []
    while pids:
        current = pids.pop()
        tree.append(current)
        try:
            with open(f"/proc/{current}/task/{current}/children", encoding="ascii") as kids:
                pids.extend(int(p) for p in kids.read().split())
        except (OSError, ValueError):
            continue
    return tree


def server_cpu(pid: int) -> float:
    """User and system processor time (s) of process ``pid`` and its child processes."""
    ticks = 0
    for current in process_tree(pid):
        try:
            with open(f"/proc/{current}/stat", encoding="ascii") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
            ticks += int(fields[11]) + int(fields[12])  # utime, stime
        except (OSError, IndexError, ValueError):
            continue
    return ticks / os.sysconf("SC_CLK_TCK")


async def probe(port: int, done: asyncio.Event) -> float:
    """The longest answer (s) to ``GET /liveness``, asked every 20 ms until ``done``."""
    from tornado.httpclient import AsyncHTTPClient

    client, longest = AsyncHTTPClient(), 0.0
    while not done.is_set():
        began = time.perf_counter()
        await client.fetch(f"http://127.0.0.1:{port}/liveness", request_timeout=120)
        longest = max(longest, time.perf_counter() - began)
        await asyncio.sleep(0.02)
    return longest


async def measure(
    port: int, pid: int, sessions: int, updates: int, base: float, period: float = 0.0
) -> Run:
    """The measurements of ``sessions`` sessions at once on the server ``pid``."""
    start = asyncio.Event()
    opened: list[float] = []
    cpu_before = server_cpu(pid)
    tasks = [
        asyncio.ensure_future(
            session(
                port,
                [round(base + 0.1 * i + 3.1 * k, 1) for k in range(updates)],
                start,
                period,
                opened,
            )
        )
        for i in range(sessions)
    ]
    built = asyncio.Event()
    prober = asyncio.ensure_future(probe(port, built))
    # every session opened and its document pulled (each page costs the server ~1 s)
    deadline = time.perf_counter() + 2.0 + 1.0 * sessions
    while len(opened) < sessions and time.perf_counter() < deadline + TIMEOUT:
        await asyncio.sleep(0.05)
    built.set()
    loop_held = await prober
    await asyncio.sleep(max(0.0, deadline - time.perf_counter()))
    # then until the server is idle: the pages have added their later parts
    cpu = server_cpu(pid)
    for _ in range(120):
        await asyncio.sleep(0.5)
        cpu, before = server_cpu(pid), cpu
        if cpu - before < 0.05:
            break
    cpu_per_page = (cpu - cpu_before) / sessions
    began = time.perf_counter()
    start.set()
    results = await asyncio.gather(*tasks)
    wall = time.perf_counter() - began
    cpu = server_cpu(pid) - cpu
    times = [t for times in results for t in times]
    return Run(times, wall, cpu, opened, loop_held, cpu_per_page)


def percentile(times: list[float], q: int) -> float:
    """The ``q``-th percentile of ``times`` (inclusive method)."""
    if len(times) == 1:
        return times[0]
    return statistics.quantiles(times, n=100, method="inclusive")[q - 1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", default="1,4,8,16", help="numbers of sessions (1,4,8,16)")
    parser.add_argument("--updates", type=int, default=15, help="maps per session (15)")
    parser.add_argument(
        "--rate", type=float, default=0.0, help="entries per second per session (0: no pause)"
    )
    parser.add_argument(
        "--seconds", type=float, default=30.0, help="with --rate: how long each enters (30)"
    )
    parser.add_argument("--num-procs", type=int, default=1, help="server processes (1)")
    parser.add_argument(
        "--baseline", default="", help="directory holding a baseline copy of the package"
    )
    parser.add_argument(
        "--repeat", type=int, default=3, help="with --baseline: runs of each version (3)"
    )
    args = parser.parse_args()
    levels = [int(n) for n in args.sessions.split(",")]
    if len(levels) > 6 or any(n < 1 or n > 32 for n in levels) or not 1 <= args.updates <= 20:
        raise SystemExit("give at most 6 numbers of sessions, each 1..32, and updates 1..20")
    period = 0.0
    updates = args.updates
    if args.rate:
        if not (0.05 <= args.rate <= 10 and 1 <= args.seconds * args.rate <= 120):
            raise SystemExit("give a rate of 0.05..10 per second and 1..120 entries per session")
        period, updates = 1.0 / args.rate, int(args.seconds * args.rate)
    if not 1 <= args.num_procs <= 8:
        raise SystemExit("give 1..8 server processes")
    versions = [("", None)]
    if args.baseline:
        if not (Path(args.baseline) / "autobalancer" / "__init__.py").is_file():
            raise SystemExit(f"--baseline: no package {args.baseline}/autobalancer")
        versions = [("baseline", {"PYTHONPATH": args.baseline}), ("this", None)]
    if not 1 <= args.repeat <= 10:
        raise SystemExit("give 1..10 repeats")
    runs: dict[tuple[str, int], list[Run]] = {}
    for _ in range(args.repeat if args.baseline else 1):
        for name, env in versions:
            for index, n, run in levels_of(levels, updates, period, args.num_procs, env):
                runs.setdefault((name, n), []).append(run)
                first = runs[(name, levels[0])][-1] if index else run
                print(line(n, run, first, levels[0], name), flush=True)
    if args.baseline:
        for n in levels:
            this, base = runs[("this", n)], runs[("baseline", n)]
            ratios = ", ".join(
                f"{label} {statistics.median(map(of, this)) / statistics.median(map(of, base)):.2f}"
                for label, of in MEASURES
            )
            print(f"{n:2d} sessions, this / baseline (medians of {args.repeat}): {ratios}")


#: What the baseline comparison gives the ratios of.
MEASURES = (
    ("median", lambda run: statistics.median(run.times)),
    ("95 %", lambda run: percentile(run.times, 95)),
    ("maps/s", lambda run: len(run.times) / run.wall),
    ("CPU per map", lambda run: run.cpu_per_map),
    ("CPU per page", lambda run: run.cpu_per_page),
    ("last document", lambda run: max(run.opened)),
    ("loop held", lambda run: run.loop_held),
)


def levels_of(levels: list[int], updates: int, period: float, num_procs: int, env):
    """(index, sessions, :class:`Run`) of each level, on one fresh server."""
    port = free_port()
    server = start_server(port, num_procs, env)
    try:
        # A warm-up session per process: the first page of a process renders its figures
        # for the first time (several seconds), not what a class meets.
        async def warm_up() -> None:
            await asyncio.gather(*(visit(port, 229.0, shaft=False) for _ in range(num_procs)))

        asyncio.run(warm_up())
        for index, n in enumerate(levels):
            # Speeds of each level start higher than any of the level before: no map of an
            # earlier level repeats (a level spans 0.1 * 31 + 3.1 * (updates - 1)).
            base = 230.0 + (3.1 * updates + 4) * index
            try:
                run = asyncio.run(measure(port, server.pid, n, updates, base, period))
            except (TimeoutError, ConnectionError, OSError) as exc:
                raise SystemExit(f"{n} sessions: {type(exc).__name__}: {exc}") from None
            yield index, n, run
    finally:
        server.terminate()
        server.wait(timeout=30)


def line(n: int, run: Run, first: Run, first_n: int, name: str = "") -> str:
    """The report of one level (``first``: the run of the first level, ``first_n`` sessions)."""
    times, median = run.times, statistics.median(run.times)
    return (
        (f"{name}: " if name else "") + f"{n:2d} sessions: median {median * 1e3:.0f} ms, "
        f"90 % {percentile(times, 90) * 1e3:.0f} ms, "
        f"slowest {max(times) * 1e3:.0f} ms, 95 % {percentile(times, 95) * 1e3:.0f} ms, "
        f"{len(times) / run.wall:.1f} maps/s; median {median / statistics.median(first.times):.2f} "
        f"x that of {first_n}; server CPU {run.cpu_per_map * 1e3:.1f} ms per map; "
        f"{run.cpu_per_page * 1e3:.0f} ms per page opened, last document after "
        f"{max(run.opened):.1f} s, loop held up to {run.loop_held * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()
