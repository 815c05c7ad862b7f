"""autobalancer: automatic ball balancers on rotors.

The solver package. The solvers import numpy, scipy and numba only; figures
(:mod:`autobalancer.views`, HoloViews) are imported when a result is plotted, and the
dashboard (:mod:`autobalancer.app`) is never imported from here.

Subpackages (imported on first use, so ``import autobalancer`` is cheap)
------------------------------------------------------------------------
friction
    Planar ball balancer on an isotropic table with dry (Coulomb) friction
    between balls and race (Rodrigues et al. 2005, "paper 001").
shaft
    Stodola-Green flexible shaft with n ball balancers ("paper 000").
views
    The figures of the results.

Every analysis returns a :class:`~autobalancer.results.Result`::

    import autobalancer as ab

    params = ab.load("flexible-shaft").params.replace(omega=250.0)
    r = ab.shaft.stability(params, [100.0, 200.0, 300.0])
    r.to_dict(); r.to_frame(); r.save("stability.csv"); r.plot()
"""

from __future__ import annotations

import importlib
from typing import Any

from autobalancer.errors import (
    AutobalancerError,
    ConvergenceError,
    ParameterError,
    PresetError,
)

__version__ = "0.1.0"

__all__ = [
    "AutobalancerError",
    "ConvergenceError",
    "ParameterError",
    "PresetError",
    "__version__",
    "available",
    "friction",
    "load",
    "shaft",
    "views",
]

_SUBPACKAGES = ("friction", "shaft", "views")
#: Functions of :mod:`autobalancer.presets` offered here.
_PRESETS = ("available", "load")


def __getattr__(name: str) -> Any:
    """Import a subpackage, or the presets, on first access (``autobalancer.shaft``,
    ``autobalancer.load``): ``import autobalancer`` loads no numerics (the command line's
    ``--help`` stays fast)."""
    if name in _SUBPACKAGES:
        return importlib.import_module(f"autobalancer.{name}")
    if name in _PRESETS:
        return getattr(importlib.import_module("autobalancer.presets"), name)
    raise AttributeError(f"module 'autobalancer' has no attribute {name!r}")
