"""How the dashboard server copes with several sessions at once: light clients on loopback.

    python benchmarks/load.py [--sessions 1,4,8,16] [--updates 15]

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
slowest, the maps per second served, and the median against that of the first N (one
session by default).
"""

from __future__ import annotations

import argparse
import asyncio
import json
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


def speed_input(document: dict) -> str:
    """The id of the friction section's Ω input (the spinner with format 0.0)."""
    found = []

    def walk(node) -> None:
        if isinstance(node, dict):
            attributes = node.get("attributes", {})
            if node.get("name") == "Spinner" and attributes.get("format") == "0.0":
                found.append(node["id"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(document)
    if len(found) != 1:
        raise SystemExit(f"expected one Ω input in the page, found {len(found)}")
    return found[0]


def _is_map(content: dict, title: str) -> bool:
    return any(
        event.get("attr") == "text" and str(event.get("new", "")).startswith(title)
        for event in content.get("events", ())
    )


async def session(port: int, speeds: list[float], start: asyncio.Event) -> list[float]:
    """Open a session, wait for ``start``, enter ``speeds``; the time of each map (s)."""
    client = await Client.open(port)
    omega = speed_input(await client.document())
    await start.wait()
    times = []
    for speed in speeds:
        title = f"Equilibrium set at Ω = {speed:g} rad/s"
        began = time.perf_counter()
        for attr in ("value", "value_throttled"):
            event = {"kind": "ModelChanged", "model": {"id": omega}, "attr": attr, "new": speed}
            await client.send("PATCH-DOC", {"events": [event]})
        while True:
            header, content = await asyncio.wait_for(client.receive(), TIMEOUT)
            if header["msgtype"] == "PATCH-DOC" and _is_map(content, title):
                break
        times.append(time.perf_counter() - began)
    client.socket.close()
    return times


async def measure(port: int, sessions: int, updates: int, base: float) -> tuple[list, float]:
    """All map times of ``sessions`` sessions at once (s) and the wall time of the run."""
    start = asyncio.Event()
    tasks = [
        asyncio.ensure_future(
            session(port, [round(base + 0.1 * i + 3.1 * k, 1) for k in range(updates)], start)
        )
        for i in range(sessions)
    ]
    await asyncio.sleep(1.0 + 0.3 * sessions)  # every session opened and its document pulled
    began = time.perf_counter()
    start.set()
    results = await asyncio.gather(*tasks)
    return [t for times in results for t in times], time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", default="1,4,8,16", help="numbers of sessions (1,4,8,16)")
    parser.add_argument("--updates", type=int, default=15, help="maps per session (15)")
    args = parser.parse_args()
    levels = [int(n) for n in args.sessions.split(",")]
    if len(levels) > 6 or any(n < 1 or n > 32 for n in levels) or not 1 <= args.updates <= 20:
        raise SystemExit("give at most 6 numbers of sessions, each 1..32, and updates 1..20")
    port = free_port()
    server = start_server(port)
    try:
        baseline = None
        for index, n in enumerate(levels):
            # Speeds of each level start 70 rad/s higher: no map of an earlier level repeats
            # (a level spans 0.1 * 31 + 3.1 * 19 < 70 rad/s).
            try:
                times, wall = asyncio.run(measure(port, n, args.updates, 230.0 + 70 * index))
            except (TimeoutError, ConnectionError, OSError) as exc:
                raise SystemExit(f"{n} sessions: {type(exc).__name__}: {exc}") from None
            median = statistics.median(times)
            baseline = baseline or median
            p90 = (
                statistics.quantiles(times, n=10, method="inclusive")[-1]
                if len(times) > 1
                else times[0]
            )
            print(
                f"{n:2d} sessions: median {median * 1e3:.0f} ms, 90 % {p90 * 1e3:.0f} ms, "
                f"slowest {max(times) * 1e3:.0f} ms, {len(times) / wall:.1f} maps/s; "
                f"median {median / baseline:.2f} x that of {levels[0]}"
            )
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
