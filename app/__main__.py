"""``python -m autobalancer.app``: serve the dashboard (:func:`autobalancer.app.server.serve`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``--port``, ``--address``, ``--show`` and serve until interrupted; returns 0."""
    parser = argparse.ArgumentParser(
        prog="python -m autobalancer.app",
        description="Serve the autobalancer dashboard (dry-friction ball balancer).",
    )
    parser.add_argument(
        "--port", type=int, default=None, help="TCP port (default: $AUTOBALANCER_PORT or 5006)"
    )
    parser.add_argument(
        "--address",
        default=None,
        help="address to listen on (default: $AUTOBALANCER_ADDRESS or 127.0.0.1)",
    )
    parser.add_argument("--show", action="store_true", help="open the page in a browser")
    args = parser.parse_args(argv)

    from .server import serve  # imported here so that --help stays fast

    try:
        serve(port=args.port, address=args.address, show=args.show)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
