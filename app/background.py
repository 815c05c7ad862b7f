"""Long computations of the dashboard off the server's event loop, with progress and supersession.

A :class:`Job` belongs to one part of one browser session (a map, a time response). Its
:meth:`Job.start` runs ``work(emit, cancelled)`` on a thread of the process-wide pool
:data:`EXECUTOR` and returns at once, so the event loop keeps serving every session while
the computation runs. ``work`` reports partial results with ``emit(value, fraction)``
and polls ``cancelled()`` (e.g. the ``cancelled`` callback of
:func:`autobalancer.shaft.response.stream_response`); its return value is the final
result. Partial results, the final result and an :class:`~autobalancer.errors.AutobalancerError`
reach the page as callbacks on the session's event loop (the document's next-tick
callbacks, through ``pn.state.execute``), where Panel objects may be changed safely.

Starting a job again supersedes the running computation: a generation counter makes the
old one's ``cancelled()`` return True and drops whatever it still emits. Closing the
browser tab cancels too. Outside a server session (unit tests, notebooks) the callbacks
run directly on the worker thread; the :attr:`Job.future` of the latest computation
completes once they have run.

While a job runs, its :attr:`Job.view` shows a bar and a line of text (issue 14): where
``work`` reports the fraction done, a determinate bar and e.g. "Time responses: 42 % · about
3 s left" (the estimate from the elapsed time and the fraction, :func:`progress_text`;
"estimating…" below :data:`ESTIMATE_FROM` done or :data:`ESTIMATE_AFTER` s); where it does
not, an indefinite bar and the elapsed time. In a server session the line is renewed every
:data:`TICK` ms between reports. The view keeps its height while the job is idle (the bar
drawn in the idle colour, which its style sheet does not draw, and an empty line): showing
or hiding a component moved what is below it and made BokehJS lay out the page again.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import weakref
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from html import escape
from typing import Any

import panel as pn
from panel.io.callbacks import PeriodicCallback
from panel.io.state import set_curdoc

from autobalancer.errors import AutobalancerError

from .widgets import HTMLText

__all__ = [
    "ESTIMATE_AFTER",
    "ESTIMATE_FROM",
    "EXECUTOR",
    "IDLE",
    "TICK",
    "Emit",
    "Job",
    "Work",
    "cancel_all",
    "live_jobs",
    "progress_text",
]

_log = logging.getLogger(__name__)

#: Worker threads shared by every session of the process. More threads than cores: a long
#: computation (a start-up comparison takes tens of seconds) must not make the short ones of
#: other sessions (a map, 50 ms) wait in the queue; the cores are shared either way.
EXECUTOR = ThreadPoolExecutor(
    max_workers=4 * max(2, os.cpu_count() or 1), thread_name_prefix="autobalancer-job"
)

#: ``emit(value, fraction)``: a partial result and the fraction done in [0, 1] (or None).
Emit = Callable[[Any, "float | None"], None]
#: ``work(emit, cancelled) -> result``, run on a worker thread.
Work = Callable[[Emit, Callable[[], bool]], Any]


#: The estimate of the time left needs this fraction done and this many seconds elapsed
#: (before, the first reports of a job say little about its pace).
ESTIMATE_FROM, ESTIMATE_AFTER = 0.1, 1.0

#: Milliseconds between two renewals of a running job's line of text in a server session.
TICK = 500

#: The bar's colour while its job is idle: its style sheet does not draw it (its space kept).
IDLE = "light"
_IDLE_STYLE = f"progress.{IDLE} {{ visibility: hidden; }}"

#: The line of text: one line, small, cut with an ellipsis where the column is narrow.
_LINE_STYLE = """
:host { font-size: 0.9em; line-height: 18px; }
:host div { white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
"""


def _duration(seconds: float) -> str:
    """``seconds`` in words: "3 s", or "2 min 05 s" from a minute."""
    whole = max(0, round(seconds))
    if whole < 60:
        return f"{whole} s"
    return f"{whole // 60} min {whole % 60:02d} s"


def progress_text(title: str, fraction: float | None, elapsed: float) -> str:
    """The line beside a running job's bar: ``title``, then the percentage done of
    ``fraction`` (in [0, 1]) and the time left, estimated as ``elapsed`` (s) times
    (1 - fraction) / fraction once the fraction is :data:`ESTIMATE_FROM` and the elapsed
    time :data:`ESTIMATE_AFTER` s ("estimating…" before); without a fraction (None) the
    elapsed time only. E.g. "Time responses: 42 % · about 3 s left"."""
    if fraction is None:
        return f"{title}: {_duration(elapsed)} elapsed"
    fraction = min(max(fraction, 0.0), 1.0)
    done = f"{title}: {math.floor(100 * fraction)} %"
    if fraction >= 1.0:
        return f"{done} · finishing…"
    if fraction < ESTIMATE_FROM or elapsed < ESTIMATE_AFTER:
        return f"{done} · estimating…"
    left = elapsed * (1.0 - fraction) / fraction
    return f"{done} · about {_duration(max(left, 1.0))} left"


#: Every live job of the process, for :func:`cancel_all`.
_JOBS: weakref.WeakSet[Job] = weakref.WeakSet()


def live_jobs() -> int:
    """How many jobs are alive (not yet collected)."""
    return len(_JOBS)


def cancel_all() -> None:
    """Cancel every job's computation (the server calls this when it stops, so that the
    process exits without waiting for the worker threads to finish their work)."""
    for job in list(_JOBS):
        job.cancel()


class Job:
    """One kind of long computation of one session; a new :meth:`start` supersedes the old.

    ``on_partial(value)``, ``on_done(result)`` and ``on_error(exc)`` (for an
    :class:`AutobalancerError` raised by ``work``) run on the session's event loop.
    ``on_partial`` may be None when the work emits nothing. Other exceptions are bugs: they
    are logged and the progress is cleared. ``title`` names the job in its line of text
    ("Time responses"); ``measured``: whether ``work`` emits the fraction done (the bar then
    starts at 0 % instead of indefinite).

    Attributes
    ----------
    progress : pn.indicators.Progress
        The percentage done (-1: unknown, an indefinite bar); never hidden, drawn in the
        colour :data:`IDLE` (not drawn) while the job is idle.
    status : HTMLText
        The line of text of :func:`progress_text`; empty while the job is idle.
    view : pn.Column
        The bar above the line, of the same height whether the job runs or not.
    """

    def __init__(
        self,
        on_done: Callable[[Any], None],
        on_error: Callable[[AutobalancerError], None],
        on_partial: Callable[[Any], None] | None = None,
        title: str = "Computing",
        measured: bool = False,
    ) -> None:
        self.on_done, self.on_error, self.on_partial = on_done, on_error, on_partial
        self.title, self.measured = title, measured
        self.progress = pn.indicators.Progress(
            value=-1,
            max=100,
            bar_color=IDLE,
            sizing_mode="stretch_width",
            height=12,
            margin=(5, 10, 0, 10),
            stylesheets=[_IDLE_STYLE],
        )
        self._colour = pn.indicators.Progress.param.bar_color.default
        self.status = HTMLText(
            sizing_mode="stretch_width", height=18, margin=(2, 10, 4, 10), stylesheets=[_LINE_STYLE]
        )
        self.view = pn.Column(self.progress, self.status, sizing_mode="stretch_width", margin=0)
        self.generation = 0
        self._running = False
        self._started = 0.0  # time.monotonic() of the latest start
        self._fraction: float | None = None
        self._ticker: PeriodicCallback | None = None
        # Held while the generation changes and, outside a server session, while a result
        # is delivered: a superseded computation can then not deliver after cancel() or
        # start() has returned.
        self._lock = threading.RLock()
        self._future: Future | None = None
        self._watched_doc = None
        _JOBS.add(self)

    @property
    def future(self) -> Future | None:
        """The future of the latest computation (None before the first :meth:`start`)."""
        return self._future

    @property
    def running(self) -> bool:
        """True while the latest computation has not delivered its result or error."""
        return self._running

    @property
    def text(self) -> str:
        """The line of text shown: :func:`progress_text` while running, else empty."""
        if not self._running:
            return ""
        return progress_text(self.title, self._fraction, time.monotonic() - self._started)

    def cancel(self) -> None:
        """Supersede the running computation without starting another."""
        with self._lock:
            self.generation += 1
        self._deliver(self.generation, self._hide, None)

    def start(self, work: Work, prepare: Callable[[], None] | None = None) -> Future:
        """Run ``work`` on a worker thread; returns its future (already superseding any older).
        ``prepare()``, if given, runs first on the calling thread once the older computation
        is superseded and can deliver nothing more (e.g. to clear what it showed)."""
        with self._lock:
            self.generation += 1
            generation = self.generation
            if prepare is not None:
                prepare()
        doc = pn.state.curdoc
        in_session = doc is not None and bool(doc.session_context)
        if in_session and doc is not self._watched_doc:
            self._watched_doc = doc
            doc.on_session_destroyed(lambda _context: self.cancel())
        self._running, self._started = True, time.monotonic()
        self._fraction = 0.0 if self.measured else None
        self._show_progress()
        if in_session and self._ticker is None:
            self._ticker = pn.state.add_periodic_callback(self._tick, period=TICK)

        def cancelled() -> bool:
            return generation != self.generation

        def emit(value: Any, fraction: float | None = None) -> None:
            if cancelled():
                return
            if fraction is not None:
                self._deliver(generation, self._set_progress, fraction, doc)
            if self.on_partial is not None and value is not None:
                self._deliver(generation, self.on_partial, value, doc)

        def run() -> None:
            try:
                result = work(emit, cancelled)
            except AutobalancerError as exc:
                self._deliver(generation, self._finish, (self.on_error, exc), doc)
                return
            except BaseException:
                self._deliver(generation, self._hide, None, doc)
                raise
            if not cancelled():
                self._deliver(generation, self._finish, (self.on_done, result), doc)

        future = EXECUTOR.submit(run)
        future.add_done_callback(self._report)
        self._future = future
        return future

    # -- delivery ----------------------------------------------------------------------------

    def _deliver(self, generation: int, callback: Callable[[Any], None], value: Any, doc=None):
        """Run ``callback(value)`` on the session's event loop if ``generation`` is current."""

        def current() -> None:
            if generation == self.generation:
                callback(value)

        if doc is None or not doc.session_context:
            with self._lock:
                current()
            return
        with set_curdoc(doc):
            pn.state.execute(current, schedule=True)

    def _set_progress(self, fraction: float) -> None:
        self._fraction = min(max(fraction, 0.0), 1.0)
        self._show_progress()

    def _show_progress(self) -> None:
        """The bar and the line of the running job (its fraction, or indefinite)."""
        value = -1 if self._fraction is None else math.floor(100 * self._fraction)
        self.progress.param.update(value=value, bar_color=self._colour)
        self.status.html = escape(self.text)

    def _tick(self) -> None:
        """Renew the line of text (the elapsed time, the estimate) between reports."""
        if self._running:
            self.status.html = escape(self.text)

    def _hide(self, _value: Any) -> None:
        self._running = False
        if self._ticker is not None:
            self._ticker.stop()
            self._ticker = None
        if self.progress.value != -1 or self.progress.bar_color != IDLE:  # (else no message)
            self.progress.param.update(value=-1, bar_color=IDLE)
        if self.status.html:
            self.status.html = ""

    def _finish(self, pair: tuple[Callable[[Any], None], Any]) -> None:
        callback, value = pair
        self._hide(None)
        callback(value)

    @staticmethod
    def _report(future: Future) -> None:
        """Log an unexpected exception of a worker."""
        exc = future.exception()
        if exc is not None:
            _log.error("dashboard computation failed", exc_info=exc)
