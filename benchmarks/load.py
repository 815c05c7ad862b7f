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
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import sys
import time
import uuid
from pathlib import Path

from bokeh.util.token import generate_jwt_token, generate_session_id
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
        socket = await websocket_connect(
            f"ws://127.0.0.1:{port}/ws", subprotocols=["bokeh", token], max_message_size=2**26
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
    port: int, speeds: list[float], start: asyncio.Event, period: float = 0.0
) -> list[float]:
    """Open a session, wait for ``start``, enter ``speeds`` (one every ``period`` s from a
    random moment of the first period; 0: each as soon as the previous map is there); the
    time of each map (s)."""
    client = await Client.open(port)
    omega = speed_input(await client.document())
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


async def measure(
    port: int, sessions: int, updates: int, base: float, period: float = 0.0
) -> tuple[list, float]:
    """All map times of ``sessions`` sessions at once (s) and the wall time of the run."""
    start = asyncio.Event()
    tasks = [
        asyncio.ensure_future(
            session(
                port,
                [round(base + 0.1 * i + 3.1 * k, 1) for k in range(updates)],
                start,
                period,
            )
        )
        for i in range(sessions)
    ]
    # every session opened and its document pulled (each page costs the server ~1 s)
    await asyncio.sleep(2.0 + 1.0 * sessions)
    began = time.perf_counter()
    start.set()
    results = await asyncio.gather(*tasks)
    return [t for times in results for t in times], time.perf_counter() - began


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
    port = free_port()
    server = start_server(port, args.num_procs)
    try:
        baseline = None
        for index, n in enumerate(levels):
            # Speeds of each level start higher than any of the level before: no map of an
            # earlier level repeats (a level spans 0.1 * 31 + 3.1 * (updates - 1)).
            base = 230.0 + (3.1 * updates + 4) * index
            try:
                times, wall = asyncio.run(measure(port, n, updates, base, period))
            except (TimeoutError, ConnectionError, OSError) as exc:
                raise SystemExit(f"{n} sessions: {type(exc).__name__}: {exc}") from None
            median = statistics.median(times)
            baseline = baseline or median
            print(
                f"{n:2d} sessions: median {median * 1e3:.0f} ms, "
                f"90 % {percentile(times, 90) * 1e3:.0f} ms, "
                f"slowest {max(times) * 1e3:.0f} ms, 95 % {percentile(times, 95) * 1e3:.0f} ms, "
                f"{len(times) / wall:.1f} maps/s; median {median / baseline:.2f} x that of "
                f"{levels[0]}",
                flush=True,
            )
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
