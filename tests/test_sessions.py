"""Sessions of the real server (loopback) leave nothing behind (issue 17).

The server runs with ``AUTOBALANCER_DEBUG_SESSIONS=1``, which adds ``GET /debug/sessions``
(:mod:`autobalancer.app.server`): after a full garbage collection, the per-session objects
still alive (page templates, sections, jobs), the Bokeh sessions held and the process's
resident memory. The sessions are the load benchmark's protocol clients (no browser): each
opens the page, enters a speed and waits for its map; every tenth also opens the shaft's
tab and waits for its stability diagram (which starts its jobs); then it closes its
connection. (Each page costs the server about a second to build, so the test takes a
minute or two.) The same few speeds repeat, so that the warm-up fills the caches (which hold
results legitimately) and later sessions add nothing to them.
"""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))

import load
from browser import free_port
from load import (
    Client,
    open_shaft_tab,
    speed_input,
    tabs_id,
    visit,
)

from autobalancer.app.server import DEBUG_PATH, ENV_DEBUG

#: Speeds the sessions enter, in turn (rad/s).
SPEEDS = (201.0, 202.5, 204.0, 205.5, 207.0)
#: Sessions opened at once (their page builds queue on the server's one event loop), and
#: every how many of them open the shaft's tab too.
AT_ONCE = 5
SHAFT_EVERY = 10
#: Generous waits: the machine may be loaded (the waiting is not what is measured).
START_TIMEOUT = 180.0
SETTLE_TIMEOUT = 120.0
load.TIMEOUT = 120.0  # for one map or diagram

#: Most memory (KiB) that a closed session may leave (10-12 % of the warm server for 50).
MAX_KIB_PER_SESSION = 1024
#: Most objects tracked by the garbage collector that 50 closed sessions may add (one
#: page holds about 17 000; measured: +1 to +21, pending timers).
MAX_NEW_OBJECTS = 1000

#: What the log must never show (a traceback, an unretrieved task exception).
FORBIDDEN = ("Traceback", "Task exception was never retrieved", "UnicodeDecodeError")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A server on loopback with the debug endpoint: (port, path of its log)."""
    port = free_port()
    log = tmp_path_factory.mktemp("server") / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "autobalancer.cli", "serve", "--port", str(port)],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=dict(os.environ, **{ENV_DEBUG: "1"}),
        )
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            try:
                report(port)
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"the server did not start:\n{log.read_text()[-3000:]}")
                time.sleep(0.3)
        yield port, log
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def report(port: int) -> dict:
    """The server's debug report (live objects after a collection, sessions, RSS)."""
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{DEBUG_PATH}", timeout=60) as answer:
        return json.loads(answer.read())


def settled(port: int) -> dict:
    """The debug report once the server has discarded every closed session."""
    deadline = time.monotonic() + SETTLE_TIMEOUT
    while (now := report(port))["sessions"] and time.monotonic() < deadline:
        time.sleep(0.5)
    assert now["sessions"] == 0, now
    return now


def visits(port: int, count: int) -> None:
    """``count`` short sessions, :data:`AT_ONCE` at a time."""

    async def run() -> None:
        for first in range(0, count, AT_ONCE):
            await asyncio.gather(
                *(
                    visit(port, SPEEDS[k % len(SPEEDS)], shaft=k % SHAFT_EVERY == 0)
                    for k in range(first, min(first + AT_ONCE, count))
                )
            )

    asyncio.run(run())


def test_closed_sessions_leave_nothing_behind(server):
    """50 sessions opened and closed: no page, section or job of theirs stays alive, and
    the server's memory comes back to within 1 MB per session of what it was after a
    warm-up (before the fixes, each closed session kept its whole page: 2-7 MB)."""
    port, log = server
    visits(port, 15)  # warm-up: the caches fill, the first renders compile (2 shaft tabs)
    warm = settled(port)
    assert warm["live"] == {"Job": 0}, warm
    visits(port, 50)
    end = settled(port)
    assert end["live"] == {"Job": 0}, end  # no template, section or job of any session
    # Nothing of theirs at all: the objects the collector tracks, the precise measure
    # (the resident memory below also moves with the allocator's free lists).
    assert end["objects"] - warm["objects"] <= MAX_NEW_OBJECTS, (warm["objects"], end["objects"])
    # Measured: 0.4-0.7 MB per session here (-2.5 % to 8 % of the warm server over 50 in
    # five runs) while Python's own allocations (tracemalloc, numpy's arrays included)
    # grew by less than 10 KiB: heap the allocator keeps, levelling off over a soak; before
    # the fixes 2.2-7.4 MB per session, every one kept.
    per_session = (end["rss_kib"] - warm["rss_kib"]) / 50
    assert per_session < MAX_KIB_PER_SESSION, (
        f"RSS {warm['rss_kib']} KiB after the warm-up, {end['rss_kib']} after 50 sessions"
    )
    text = log.read_text()
    assert not any(word in text for word in FORBIDDEN), text[-5000:]


def test_abrupt_disconnects_and_forged_tokens_log_no_traceback(server):
    """Connections dropped while the server computes for them (a new map, the shaft's
    tab with its jobs on worker threads) and WebSocket connections with forged session
    tokens: the server goes on (a later session is served) and logs no traceback."""
    port, log = server

    async def drop(shaft: bool) -> None:
        client = await Client.open(port)
        document = await client.document()
        omega = speed_input(document)
        event = {"kind": "ModelChanged", "model": {"id": omega}, "attr": "value", "new": 209.0}
        await client.send("PATCH-DOC", {"events": [event]})
        if shaft:
            await open_shaft_tab(client, tabs_id(document), wait=False)
        client.socket.close()  # at once, with the work under way

    async def forged(token: str) -> None:
        from tornado.websocket import websocket_connect

        try:
            socket = await websocket_connect(
                f"ws://127.0.0.1:{port}/ws", subprotocols=["bokeh", token]
            )
        except Exception:  # refused: what should happen
            return
        await socket.read_message()  # None once the server closes it
        socket.close()

    async def run() -> None:
        await asyncio.gather(*(drop(shaft=k % 2 == 0) for k in range(6)))
        for token in ("forged", "eyJzZXNzaW9uX2lkIjoi/w", "a.b.c", "\u00ff" * 8, "x" * 5000):
            await forged(token)
        await asyncio.sleep(3.0)  # the dropped sessions' jobs deliver to nobody meanwhile
        await visit(port, SPEEDS[0], shaft=False)  # still served

    asyncio.run(run())
    settled(port)
    text = log.read_text()
    assert not any(word in text for word in FORBIDDEN), text[-5000:]
