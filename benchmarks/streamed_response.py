"""What a streamed time response costs the server's event loop per block of rows.

    python benchmarks/streamed_response.py [--t-end 20] [--blocks 10]

The page streams the responses of the shaft tab in blocks (every 0.25 s of computation).
Each block's update runs on the event loop that every session of the server shares, so it
must cost a small part of those 0.25 s whatever the run's length. Baseline: the figures
drawn again from all rows so far (a HoloViews DynamicMap on a Buffer, as the page did
until session 9: 0.4 s per block, so a 20 s run held the event loop and another session's
map waited 30 s). Now: :class:`~autobalancer.app.live_plot.LiveResponse` appends only the
new rows. Both in the same run (shared machines: only the ratio counts); target: at least
20 times cheaper, and under 25 ms per block.
"""

from __future__ import annotations

import argparse
import time

import holoviews as hv
import numpy as np
import pandas as pd
import panel as pn
from bokeh.document import Document

from autobalancer.app.live_plot import LiveResponse
from autobalancer.presets import load
from autobalancer.shaft.response import pair_columns, stream_pair
from autobalancer.views.figures import (
    ball_angle_figure,
    ball_angle_frame,
    ball_angle_overlay,
    shaft_whirl_figure,
    shaft_whirl_frame,
    shaft_whirl_overlay,
)

#: Least ratio of the redraw's time per block over the append's, and the most per block, s.
TARGET_RATIO, TARGET_BLOCK = 20.0, 0.025


def _blocks(t_end: float, count: int) -> list[dict]:
    """The responses of the preset up to ``t_end`` s in ``count`` blocks of rows."""
    params = load("flexible-shaft").params
    rows = list(stream_pair(params, t_end))
    parts = np.array_split(np.arange(len(rows)), count)
    return [{k: np.concatenate([rows[i][k] for i in part]) for k in rows[0]} for part in parts]


def redraw(blocks: list[dict], t_end: float) -> list[float]:
    """Seconds per block of the baseline: both figures drawn again from all rows."""
    columns = pair_columns(load("flexible-shaft").params)
    buffer = hv.streams.Buffer(pd.DataFrame({k: np.zeros(0) for k in columns}), length=20001)
    panes = [
        pn.pane.HoloViews(hv.DynamicMap(lambda data, f=f: f(data, t_end), streams=[buffer]))
        for f in (shaft_whirl_figure, ball_angle_figure)
    ]
    doc = Document()
    for pane in panes:
        pane.get_root(doc)
    times = []
    for block in blocks:
        start = time.perf_counter()
        buffer.send(pd.DataFrame(block))
        times.append(time.perf_counter() - start)
    return times


def append(blocks: list[dict], t_end: float) -> list[float]:
    """Seconds per block of the page's live plots: only the new rows appended."""
    columns = pair_columns(load("flexible-shaft").params)
    plots = [
        LiveResponse(shaft_whirl_frame, shaft_whirl_overlay, width=720, height=380),
        LiveResponse(ball_angle_frame, ball_angle_overlay, width=720, height=320),
    ]
    doc = Document()
    for plot in plots:
        plot.start(columns, t_end)
        plot.pane.get_root(doc)
    times = []
    for block in blocks:
        start = time.perf_counter()
        for plot in plots:
            plot.append(block)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=20.0, help="simulated seconds (20)")
    parser.add_argument("--blocks", type=int, default=10, help="blocks of rows (10)")
    args = parser.parse_args()
    blocks = _blocks(args.t_end, args.blocks)
    old = np.median(redraw(blocks, args.t_end))
    new = np.median(append(blocks, args.t_end))
    print(f"per block of {len(blocks[0]['t'])} rows (median of {len(blocks)}):")
    print(f"  redraw from all rows (baseline): {old * 1e3:8.1f} ms")
    print(f"  append the new rows (the page):  {new * 1e3:8.1f} ms")
    ratio = old / new
    verdict = "meets" if ratio >= TARGET_RATIO and new <= TARGET_BLOCK else "misses"
    print(
        f"ratio {ratio:.0f} (target >= {TARGET_RATIO:g}, and <= {TARGET_BLOCK * 1e3:g} ms "
        f"per block): {verdict} the target"
    )


if __name__ == "__main__":
    main()
