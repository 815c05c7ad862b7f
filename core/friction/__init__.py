"""The planar ball balancer with dry (Coulomb) friction of paper 001.

The analyses (each returns a :class:`~autobalancer.results.Result`):

==========================  =========================================================
:func:`equilibrium_set_map` the equilibrium set over (β1, β2) (Eq. 7, Figs. 9, 10)
:func:`set_fraction_sweep`  its fractions against Ω or μ (Figs. 11, 12)
:func:`analyse_viscous`     the viscous balancer: equilibria, critical speed
:func:`random_runs`         stick-slip runs from random initial states (Fig. 13)
:func:`basin_map`           where the balls rest from a grid of initial ball angles
:func:`simulate`            stick-slip runs from given initial states
:func:`compare_startup`     direct against staged start-up
:func:`identify_friction`   μ from a slip experiment (Eq. 8)
==========================  =========================================================

Modules: :mod:`.params` (parameters), :mod:`.model` (equations of motion),
:mod:`.equilibrium_set` (Eq. 7 sets and whirl amplitudes), :mod:`.viscous` (isolated
equilibria of the viscous variant and their stability), :mod:`.simulation` (stick-slip
runs), :mod:`.basins` (basins of attraction), :mod:`.startup` (start-up strategies),
:mod:`.identification` (Eq. 8).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "analyse_viscous",
    "basin_map",
    "compare_startup",
    "equilibrium_set_map",
    "identify_friction",
    "random_runs",
    "set_fraction_sweep",
    "simulate",
]

#: Public name -> module; imported on first use.
_API = {
    "analyse_viscous": "viscous",
    "basin_map": "basins",
    "compare_startup": "startup",
    "equilibrium_set_map": "equilibrium_set",
    "identify_friction": "identification",
    "random_runs": "simulation",
    "set_fraction_sweep": "equilibrium_set",
    "simulate": "simulation",
}


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(f"autobalancer.friction.{_API[name]}"), name)
    raise AttributeError(f"module 'autobalancer.friction' has no attribute {name!r}")
