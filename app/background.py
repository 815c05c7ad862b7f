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

The job's :attr:`Job.progress` bar shows the fraction of the work done (or an indefinite
bar when ``work`` gives no fraction) while it runs and is hidden otherwise.
"""

from __future__ import annotations

import logging
import os
import threading
import weakref
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import panel as pn
from panel.io.state import set_curdoc

from autobalancer.errors import AutobalancerError

__all__ = ["EXECUTOR", "Emit", "Job", "Work", "cancel_all", "live_jobs"]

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
    are logged and the progress bar is hidden.
    """

    def __init__(
        self,
        on_done: Callable[[Any], None],
        on_error: Callable[[AutobalancerError], None],
        on_partial: Callable[[Any], None] | None = None,
    ) -> None:
        self.on_done, self.on_error, self.on_partial = on_done, on_error, on_partial
        self.progress = pn.indicators.Progress(
            value=-1, max=100, visible=False, sizing_mode="stretch_width", height=12
        )
        self.generation = 0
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
        return self.progress.visible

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
        if doc is not None and doc.session_context and doc is not self._watched_doc:
            self._watched_doc = doc
            doc.on_session_destroyed(lambda _context: self.cancel())
        self.progress.param.update(value=-1, visible=True)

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
        self.progress.value = round(100 * min(max(fraction, 0.0), 1.0))

    def _hide(self, _value: Any) -> None:
        self.progress.param.update(visible=False, value=-1)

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
