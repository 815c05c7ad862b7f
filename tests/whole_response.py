"""A generalized-α response in one piece, for the tests (the package streams it)."""

from __future__ import annotations

import numpy as np

from autobalancer.numerics.generalized_alpha import Chunk, stream


def integrate(residual, x0, v0, t_end, h, **kw) -> Chunk:
    """The whole response of :func:`~autobalancer.numerics.generalized_alpha.stream` as one
    :class:`~autobalancer.numerics.generalized_alpha.Chunk`."""
    parts = list(stream(residual, x0, v0, t_end, h, **kw))
    return Chunk(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.x for p in parts]),
        np.concatenate([p.v for p in parts]),
    )
