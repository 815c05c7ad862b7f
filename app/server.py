"""Serve the dashboard with the Bokeh server that Panel runs (blocking).

:func:`serve` is what ``autobalancer serve`` (:data:`SERVE`) runs, and so what the Docker
image's ``CMD`` runs. Every option that a container needs to change can come from
an environment variable, so the image is configured with ``docker run -e NAME=VALUE``:

``AUTOBALANCER_PORT``
    TCP port (default 5006).
``AUTOBALANCER_ADDRESS``
    address to listen on (default ``127.0.0.1``; the image sets ``0.0.0.0``).
``AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN``
    comma-separated ``host[:port]`` entries the browser page may open its WebSocket from,
    i.e. the host and port in the address bar (default: ``{address}:{port}`` and
    ``localhost:{port}``; for a wildcard address ``localhost:{port}`` and
    ``127.0.0.1:{port}``). ``*`` allows any origin.
``AUTOBALANCER_NUM_PROCS``
    server processes (default 1; 0 starts one per CPU). More than one forks the server
    (Tornado), each process with its own sessions and caches.
``AUTOBALANCER_NUM_THREADS``
    threads that process browser events (Panel's thread pool; default: none, events run on
    the server's event loop; 0 uses Python's default pool size).

An explicit argument wins over its environment variable, which wins over the default; an
empty variable counts as unset. The server always answers ``GET /liveness``
(:data:`LIVENESS_PATH`) with ``{"/liveness": true}`` and status 200 while it runs, for
container health checks.

For the tests and benchmarks only, ``AUTOBALANCER_DEBUG_SESSIONS=1`` (:data:`ENV_DEBUG`)
adds ``GET /debug/sessions`` (:data:`DEBUG_PATH`; one per server process): after a full
garbage collection, the per-session objects still alive (``live``, by class:
:func:`autobalancer.app.page.live_objects`), how many objects the garbage collector
tracks (``objects``; one page holds about 17 000), the Bokeh sessions the server holds
(``sessions``) and the process's resident memory (``rss_kib``, VmRSS, after giving free
heap memory back to the system, :func:`trim_memory`, as the server also does 10 s after
sessions are discarded). With ``?tracemalloc=start``, later ``?tracemalloc=diff``, it also
lists where the allocations still alive grew most in between (:func:`_trace`). A closed
session is discarded :data:`UNUSED_SESSION_LIFETIME_MS` after its WebSocket closed
(checked every :data:`CHECK_UNUSED_SESSIONS_MS`); its objects must then all be gone.
"""

from __future__ import annotations

import argparse
import gc
import ipaddress
import json
import os
import signal
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from urllib.parse import urlsplit

from autobalancer.cli import Command
from autobalancer.errors import AutobalancerError, ParameterError

__all__ = [
    "CHECK_UNUSED_SESSIONS_MS",
    "DEBUG_PATH",
    "DEFAULT_ADDRESS",
    "DEFAULT_PORT",
    "ENV_ADDRESS",
    "ENV_ALLOW_WEBSOCKET_ORIGIN",
    "ENV_DEBUG",
    "ENV_NUM_PROCS",
    "ENV_NUM_THREADS",
    "ENV_PORT",
    "LIVENESS_PATH",
    "UNUSED_SESSION_LIFETIME_MS",
    "ServerOptions",
    "serve",
    "server_options",
]

#: Port and address used when neither an argument nor the environment gives one.
DEFAULT_PORT = 5006
DEFAULT_ADDRESS = "127.0.0.1"

#: Environment variables read by :func:`server_options` (see the module docstring).
ENV_PORT = "AUTOBALANCER_PORT"
ENV_ADDRESS = "AUTOBALANCER_ADDRESS"
ENV_ALLOW_WEBSOCKET_ORIGIN = "AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN"
ENV_NUM_PROCS = "AUTOBALANCER_NUM_PROCS"
ENV_NUM_THREADS = "AUTOBALANCER_NUM_THREADS"

#: Path of the liveness endpoint (Panel's ``liveness`` option of the Bokeh server).
LIVENESS_PATH = "/liveness"

#: ``1`` adds the debug endpoint :data:`DEBUG_PATH` (tests and benchmarks only).
ENV_DEBUG = "AUTOBALANCER_DEBUG_SESSIONS"
DEBUG_PATH = "/debug/sessions"

#: A session whose WebSocket has closed (or never opened) is discarded this long after
#: (Bokeh's default: the page's WebSocket must connect within it), checked every
#: :data:`CHECK_UNUSED_SESSIONS_MS` (Bokeh's default is 17 s).
UNUSED_SESSION_LIFETIME_MS = 15_000
CHECK_UNUSED_SESSIONS_MS = 2_000

_WILDCARD_ADDRESSES = frozenset({"", "0.0.0.0", "::"})


@dataclass(frozen=True)
class ServerOptions:
    """The resolved options of one server: what :func:`serve` passes to ``pn.serve``."""

    port: int
    address: str
    allow_websocket_origin: tuple[str, ...]
    num_procs: int
    num_threads: int | None


def _env(environ: Mapping[str, str], name: str) -> str | None:
    value = environ.get(name, "").strip()
    return value or None


def _int(value: int | str, name: str, low: int, high: int | None = None) -> int:
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    try:
        number = int(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an integer, got {value!r}") from None
    if number < low or (high is not None and number > high):
        bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ParameterError(f"{name} must be an integer {bounds}, got {number}")
    return number


def _origins(entries: Iterable[str], name: str) -> tuple[str, ...]:
    """``host[:port]`` entries, split on commas; a scheme (``http://``) and a path are dropped."""
    origins: list[str] = []
    for entry in entries:
        for item in str(entry).split(","):
            item = item.strip()
            if not item:
                continue
            if "://" in item:
                item = urlsplit(item).netloc
            item = item.rstrip("/")
            if item.startswith("["):
                raise ParameterError(
                    f"{name}: Bokeh's server cannot allow an IPv6 literal ({item[:100]!r}); "
                    "open the page by a host name (localhost:PORT) and allow that"
                )
            if not item or "/" in item or any(c.isspace() for c in item) or not _valid(item):
                raise ParameterError(
                    f"{name}: expected host[:port] entries, got {str(entry)[:100]!r}"
                )
            origins.append(item)
    return tuple(dict.fromkeys(origins))


def _valid(origin: str) -> bool:
    """Whether ``origin`` is a host (a name, an IPv4 address or ``*``) with an optional
    port in [0, 65535]."""
    try:
        parts = urlsplit(f"//{origin}")
        port = parts.port
    except ValueError:
        return False
    host = parts.hostname
    return bool(host) and ":" not in host and (port is None or 0 <= port <= 65535)


def _listen_address(address: str) -> str:
    """``address`` without the brackets of an IPv6 literal (``[::1]`` -> ``::1``), checked:
    an IPv6 literal, or an IPv4 address or host name (empty: every interface)."""
    bare = address[1:-1] if address.startswith("[") and address.endswith("]") else address
    wrong = ParameterError(f"address: not an IP address or host name: {address[:100]!r}")
    if ":" in bare:
        try:
            ipaddress.IPv6Address(bare)
        except ValueError:
            raise wrong from None
    elif any(c.isspace() or c in "/[]" for c in bare):
        raise wrong
    return bare


def server_options(
    port: int | None = None,
    address: str | None = None,
    *,
    allow_websocket_origin: Iterable[str] | None = None,
    num_procs: int | None = None,
    num_threads: int | None = None,
    environ: Mapping[str, str] | None = None,
) -> ServerOptions:
    """Resolve the server options: arguments, then the environment, then the defaults.

    ``environ`` defaults to :data:`os.environ`. Raises
    :class:`~autobalancer.errors.ParameterError` for a port outside [0, 65535], a negative
    process or thread count, a non-integer environment value or a malformed origin.
    """
    env = os.environ if environ is None else environ
    if port is None:
        port_text = _env(env, ENV_PORT)
        port_number = DEFAULT_PORT if port_text is None else _int(port_text, ENV_PORT, 0, 65535)
    else:
        port_number = _int(port, "port", 0, 65535)
    if address is None:
        address = _env(env, ENV_ADDRESS) or DEFAULT_ADDRESS
    address = _listen_address(address.strip())

    if allow_websocket_origin is not None:
        origins = _origins(allow_websocket_origin, "allow_websocket_origin")
    elif (text := _env(env, ENV_ALLOW_WEBSOCKET_ORIGIN)) is not None:
        origins = _origins([text], ENV_ALLOW_WEBSOCKET_ORIGIN)
    else:
        origins = ()
    if not origins:
        if address in _WILDCARD_ADDRESSES:
            hosts: tuple[str, ...] = ("localhost", "127.0.0.1")
        elif ":" in address:  # IPv6: Bokeh takes no IPv6 literal origin, localhost serves
            hosts = ("localhost",)
        else:
            hosts = (address, "localhost")
        origins = tuple(dict.fromkeys(f"{host}:{port_number}" for host in hosts))

    if num_procs is None:
        procs_text = _env(env, ENV_NUM_PROCS)
        procs = 1 if procs_text is None else _int(procs_text, ENV_NUM_PROCS, 0)
    else:
        procs = _int(num_procs, "num_procs", 0)

    if num_threads is None:
        threads_text = _env(env, ENV_NUM_THREADS)
        threads = None if threads_text is None else _int(threads_text, ENV_NUM_THREADS, 0)
    else:
        threads = _int(num_threads, "num_threads", 0)

    return ServerOptions(
        port=port_number,
        address=address,
        allow_websocket_origin=origins,
        num_procs=procs,
        num_threads=threads,
    )


def _use_thread_pool(num_threads: int | None) -> None:
    """Let Panel process browser events on ``num_threads`` threads (None: leave as is)."""
    if num_threads is None:
        return
    import panel as pn

    current = pn.config.nthreads  # also reflects Panel's own PANEL_NUM_THREADS
    if current is None:
        pn.config.nthreads = num_threads
    elif current != num_threads:
        raise ParameterError(
            f"num_threads={num_threads} conflicts with Panel's thread pool of {current} "
            "(PANEL_NUM_THREADS); set one of them"
        )


def rss_kib() -> int:
    """The resident memory of this process (VmRSS, KiB; 0 where /proc is missing)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def trim_memory() -> None:
    """Give the C heap's free memory back to the system (glibc's ``malloc_trim``; nothing
    elsewhere). Python frees a closed session's objects, but glibc keeps the freed pages."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _trim_after_sessions(server: object) -> None:
    """After sessions are discarded, trim the heap once (at most every 10 s)."""
    import panel as pn

    loop = server.io_loop.asyncio_loop
    pending: list = []

    def trim() -> None:
        pending.clear()
        trim_memory()

    def destroyed(_context: object) -> None:
        if not pending:
            pending.append(loop.call_later(10.0, trim))

    pn.state.on_session_destroyed(destroyed)


def _debug_handler(sessions: Callable[[], int]) -> type:
    """The Tornado handler of :data:`DEBUG_PATH`; ``sessions()`` counts the Bokeh sessions."""
    from tornado.web import RequestHandler

    from .page import live_objects

    snapshots: list = []

    class DebugSessions(RequestHandler):
        def get(self) -> None:
            live = live_objects()  # collects garbage first
            trim_memory()
            report = {
                "live": live,
                "objects": len(gc.get_objects()),  # collected by live_objects
                "sessions": sessions(),
                "rss_kib": rss_kib(),
            }
            trace = self.get_query_argument("tracemalloc", "")
            if trace:
                report["tracemalloc"] = _trace(trace, snapshots)
            self.set_header("Content-Type", "application/json")
            self.write(json.dumps(report))

    return DebugSessions


def _trace(what: str, snapshots: list) -> list[str]:
    """``?tracemalloc=start``: trace allocations from now on (25 frames; slow), the
    snapshot to compare with taken; ``=diff``: the 40 places whose allocations still alive
    grew most since (``file:line: size diff`` with the innermost frames of the package);
    ``=stop``: stop tracing."""
    import tracemalloc

    if what == "start":
        tracemalloc.start(25)
        snapshots[:] = [tracemalloc.take_snapshot()]
        return []
    if what == "stop":
        tracemalloc.stop()
        snapshots.clear()
        return []
    if what != "diff" or not snapshots:
        return ["give tracemalloc=start, then tracemalloc=diff (or stop)"]
    stats = tracemalloc.take_snapshot().compare_to(snapshots[0], "traceback")
    lines = []
    for stat in stats[:40]:
        frames = [f"{f.filename.split('site-packages/')[-1]}:{f.lineno}" for f in stat.traceback]
        lines.append(
            f"{stat.size_diff / 1024:+.0f} KiB {stat.count_diff:+d}: " + " < ".join(frames[-8:])
        )
    return lines


def _quiet_closed_connections(loop: object) -> None:
    """Let the asyncio ``loop`` drop the exceptions of writes to a connection that has closed.

    A browser tab closed (or a network gone) while the server sends to it: Panel hands
    Tornado's unawaited write futures around, and when the session is discarded before
    they are awaited, asyncio logged each as "Task exception was never retrieved" with a
    ``WebSocketClosedError`` traceback. Bokeh already logs one warning for such a send;
    any other exception goes to the default handler as before.
    """
    from tornado.iostream import StreamClosedError
    from tornado.websocket import WebSocketClosedError

    def handler(loop, context: dict) -> None:
        if isinstance(context.get("exception"), WebSocketClosedError | StreamClosedError):
            return
        loop.default_exception_handler(context)

    loop.set_exception_handler(handler)


def _refuse_bad_tokens_quietly() -> None:
    """Make the server's WebSocket handler refuse a malformed or forged session token with
    one warning line instead of a traceback.

    Bokeh's handler raises from ``open`` for a bad token (a ``ProtocolError``, or a
    ``UnicodeDecodeError``/``ValueError`` for one that is not base64 JSON), which Tornado
    logged as an uncaught exception with its traceback; anybody could fill the log so.
    The connection is closed either way. (Panel's handler, the one served, subclassed.)
    """
    import logging

    from bokeh.protocol.exceptions import ProtocolError
    from bokeh.server import urls

    index = next(i for i, (path, *_) in enumerate(urls.per_app_patterns) if path == r"/ws")
    path, panel_handler, *rest = urls.per_app_patterns[index]
    if getattr(panel_handler, "_refuses_quietly", False):
        return
    log = logging.getLogger(__name__)

    class QuietWSHandler(panel_handler):
        _refuses_quietly = True

        def open(self, *args, **kwargs):
            try:
                return super().open(*args, **kwargs)
            except (ProtocolError, ValueError, KeyError, TypeError) as exc:
                log.warning(
                    "refused a WebSocket connection from %s: %s",
                    self.request.remote_ip,
                    str(exc)[:200] or type(exc).__name__,
                )
                self.close()
                return None

    urls.per_app_patterns[index] = (path, QuietWSHandler, *rest)


def _exit(signum: int, frame: object) -> None:
    """SIGTERM handler of the process that forks the server processes: exit with status 0."""
    raise SystemExit(0)


def _on_sigterm(handler: Callable[..., object] | int) -> Callable[..., object] | int | None:
    """Set the SIGTERM handler; returns the previous one, or None off the main thread."""
    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # signals can only be handled on the main thread
        return None


def serve(
    port: int | None = None,
    address: str | None = None,
    show: bool = False,
    *,
    allow_websocket_origin: list[str] | None = None,
    num_procs: int | None = None,
    num_threads: int | None = None,
) -> None:
    """Serve the dashboard at ``http://{address}:{port}/`` until stopped.

    Every browser session gets its own page (:func:`create_app` is called per session) and
    ``GET /liveness`` answers 200 while the server runs. Arguments left at None come from the
    ``AUTOBALANCER_*`` environment variables, then from the defaults (port 5006, address
    127.0.0.1, WebSocket origins ``{address}:{port}`` and ``localhost:{port}``, one process,
    no thread pool); see the module docstring and :func:`server_options`. ``show`` opens a
    browser tab.

    Blocks until the process gets SIGINT or SIGTERM (what ``docker stop`` sends), then stops
    the server and returns. Raises :class:`~autobalancer.errors.ParameterError` for invalid
    options before anything is started.
    """
    options = server_options(
        port,
        address,
        allow_websocket_origin=allow_websocket_origin,
        num_procs=num_procs,
        num_threads=num_threads,
    )
    import panel as pn
    from tornado.ioloop import PeriodicCallback

    from .background import cancel_all
    from .page import create_app

    _use_thread_pool(options.num_threads)
    _refuse_bad_tokens_quietly()
    parent = os.getpid()
    # With num_procs != 1, pn.serve forks (Tornado): the parent only waits for its children,
    # and SIGTERM ends it; each child returns from pn.serve below and stops on SIGTERM or
    # when it finds the parent gone. start=False: the handlers must be set before the loop runs.
    previous = _on_sigterm(_exit) if options.num_procs != 1 else None
    holder: list = []  # the server, once made (the debug endpoint counts its sessions)
    extra = []
    if os.environ.get(ENV_DEBUG, "").strip() == "1":

        def sessions() -> int:
            return sum(len(ctx.sessions) for ctx in holder[0]._tornado._applications.values())

        extra.append((DEBUG_PATH, _debug_handler(sessions)))
    try:
        try:
            server = pn.serve(
                create_app,
                port=options.port,
                address=options.address,
                websocket_origin=list(options.allow_websocket_origin),
                show=show,
                start=False,
                title="autobalancer",
                threaded=False,
                num_procs=options.num_procs,
                liveness=LIVENESS_PATH.lstrip("/"),
                extra_patterns=extra,
                unused_session_lifetime_milliseconds=UNUSED_SESSION_LIFETIME_MS,
                check_unused_sessions_milliseconds=CHECK_UNUSED_SESSIONS_MS,
            )
            holder.append(server)
        except OSError as exc:  # e.g. the port is taken or the address is not this machine's
            raise AutobalancerError(
                f"cannot listen on {options.address}:{options.port}: {exc.strerror or exc}"
            ) from None

        def stop(*_: object) -> None:
            server.io_loop.asyncio_loop.call_soon_threadsafe(server.io_loop.stop)

        def stop_if_orphaned() -> None:
            if os.getppid() != parent:
                stop()

        replaced = _on_sigterm(stop)
        if previous is None:
            previous = replaced
        if os.getpid() != parent:
            PeriodicCallback(stop_if_orphaned, 1000).start()
        if (asyncio_loop := getattr(server.io_loop, "asyncio_loop", None)) is not None:
            _quiet_closed_connections(asyncio_loop)
            _trim_after_sessions(server)
        try:
            server.start()
            server.io_loop.start()
        finally:
            server.stop()
            cancel_all()  # the worker threads stop at their next cancelled() check
    finally:
        if previous is not None:
            _on_sigterm(previous)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``autobalancer serve``."""
    parser.add_argument(
        "--port", type=int, default=None, help="TCP port ($AUTOBALANCER_PORT or 5006)"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="address to listen on ($AUTOBALANCER_ADDRESS or 127.0.0.1; 0.0.0.0: all)",
    )
    parser.add_argument(
        "--allow-websocket-origin",
        action="append",
        default=None,
        metavar="HOST[:PORT]",
        help="host the page is opened from; comma-separated, repeatable "
        "($AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN or ADDRESS:PORT and localhost:PORT)",
    )
    parser.add_argument(
        "--num-procs",
        type=int,
        metavar="N",
        default=None,
        help="server processes, 0: one per CPU ($AUTOBALANCER_NUM_PROCS or 1)",
    )
    parser.add_argument(
        "--num-threads",
        type=int,
        metavar="N",
        default=None,
        help="threads for browser events ($AUTOBALANCER_NUM_THREADS or none)",
    )


def _run(args: argparse.Namespace) -> None:
    """Serve until stopped; options left unset come from AUTOBALANCER_* variables."""
    serve(
        port=args.port,
        address=args.address,
        show=False,
        allow_websocket_origin=args.allow_websocket_origin,
        num_procs=args.num_procs,
        num_threads=args.num_threads,
    )


#: ``autobalancer serve``, plugged into the command line (pyproject.toml entry point).
SERVE = Command("start the dashboard", _add_arguments, _run)
