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
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import signal
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from urllib.parse import urlsplit

from autobalancer.cli import Command
from autobalancer.errors import AutobalancerError, ParameterError

__all__ = [
    "DEFAULT_ADDRESS",
    "DEFAULT_PORT",
    "ENV_ADDRESS",
    "ENV_ALLOW_WEBSOCKET_ORIGIN",
    "ENV_NUM_PROCS",
    "ENV_NUM_THREADS",
    "ENV_PORT",
    "LIVENESS_PATH",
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
    parent = os.getpid()
    # With num_procs != 1, pn.serve forks (Tornado): the parent only waits for its children,
    # and SIGTERM ends it; each child returns from pn.serve below and stops on SIGTERM or
    # when it finds the parent gone. start=False: the handlers must be set before the loop runs.
    previous = _on_sigterm(_exit) if options.num_procs != 1 else None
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
            )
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
