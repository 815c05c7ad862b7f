"""Serve the dashboard with the Bokeh server that Panel runs (blocking)."""

from __future__ import annotations

import panel as pn

from .dashboard import create_app

__all__ = ["serve"]


def serve(port: int = 5006, address: str = "127.0.0.1", show: bool = False) -> None:
    """Serve the dashboard at ``http://{address}:{port}/`` until interrupted.

    Every browser session gets its own page (:func:`create_app` is called per session).
    WebSocket connections are accepted from ``{address}:{port}`` and ``localhost:{port}``;
    ``show`` opens a browser tab. Blocks until the process is stopped.
    """
    origins = list(dict.fromkeys([f"{address}:{port}", f"localhost:{port}"]))
    pn.serve(
        create_app,
        port=port,
        address=address,
        show=show,
        title="autobalancer",
        allow_websocket_origin=origins,
        threaded=False,
    )
