"""Where the independent pieces of a sweep run: here, on a local Dask cluster, or on a
running Dask cluster (:mod:`distributed`).

Every sweep that parallelises (the stick-slip Monte Carlo, the basin map, the (ω, D)
stability map, the friction sweeps over Ω or μ) splits its work into pieces whose results
do not depend on one another, runs them through :func:`map_pieces` and joins the results
in the order of the pieces. So a seeded run gives the same numbers bit for bit however it
is split, wherever the pieces run: in this process (``workers`` = 1), on ``workers`` local
processes (a :class:`distributed.LocalCluster` started for the call and closed after it,
one thread per process), or on the cluster whose scheduler listens at ``scheduler``
(``tcp://host:8786``; started with ``dask scheduler`` and ``dask worker ADDRESS``, README).

Dask is imported only when a call runs pieces elsewhere than here. Its local worker
processes are started fresh (Dask's "spawn"; forked ones can inherit a lock that another
thread held, and hang), so a script that asks for ``workers`` > 1 must keep its work under
``if __name__ == "__main__":``, as with any multiprocessing; notebooks and the command line
need nothing.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from autobalancer.errors import AutobalancerError, Cancelled, ParameterError

__all__ = ["MAX_WORKERS", "check_workers", "map_pieces"]

T = TypeVar("T")

#: Most local worker processes a call may start.
MAX_WORKERS = 256
#: Seconds to wait for a running cluster's scheduler to answer.
CONNECT_TIMEOUT = 10.0


def check_workers(workers: int, scheduler: str | None = None) -> None:
    """Refuse a worker count outside 1..:data:`MAX_WORKERS` or a scheduler address that
    is not a non-empty string, with one line."""
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise ParameterError(f"workers must be an integer (got {workers!r})")
    if not 1 <= workers <= MAX_WORKERS:
        raise ParameterError(f"workers must be from 1 to {MAX_WORKERS} (got {workers})")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ParameterError(
            f"scheduler must be an address such as tcp://host:8786 (got {scheduler!r})"
        )


def map_pieces(
    func: Callable[[Any], T],
    pieces: Sequence[Any],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> list[T]:
    """``[func(piece) for piece in pieces]``, run here, on ``workers`` local processes or
    on the Dask cluster at ``scheduler`` (module docstring); ``func`` and the pieces must
    pickle (a module-level function, or a :func:`functools.partial` of one).

    ``progress(done, total)`` is called after each piece; ``cancelled()`` is polled after
    each piece and, when True, the remaining pieces are cancelled and
    :class:`~autobalancer.errors.Cancelled` is raised. An error of a piece is raised here
    as it was raised there.
    """
    check_workers(workers, scheduler)
    total = len(pieces)
    if scheduler is None and (workers == 1 or total <= 1):
        results = []
        for k, piece in enumerate(pieces):
            results.append(func(piece))
            _report(progress, cancelled, k + 1, total)
        return results
    from distributed import Client, LocalCluster, as_completed

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise AutobalancerError(
                f"cannot reach the Dask scheduler at {scheduler} within "
                f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}: {exc})"
            ) from None
        cluster = None
    else:
        cluster = LocalCluster(
            n_workers=min(workers, total),
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0",  # its own port, never a clash
            silence_logs=logging.ERROR,
        )
        client = Client(cluster, set_as_default=False)
    try:
        futures = client.map(func, list(pieces), pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        results: list[Any] = [None] * total
        for done, future in enumerate(as_completed(futures, loop=client.loop), start=1):
            results[index[future.key]] = future.result()
            try:
                _report(progress, cancelled, done, total)
            except Cancelled:
                client.cancel(futures)
                raise
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _report(
    progress: Callable[[int, int], None] | None,
    cancelled: Callable[[], bool] | None,
    done: int,
    total: int,
) -> None:
    if progress is not None:
        progress(done, total)
    if cancelled is not None and done < total and cancelled():
        raise Cancelled("sweep cancelled")
