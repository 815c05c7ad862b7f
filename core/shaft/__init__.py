"""The Stodola-Green flexible shaft with n ball balancers of paper 000.

The analyses (each returns a :class:`~autobalancer.results.Result`):

=========================== ============================================================
:func:`frequencies`         natural frequencies at rest, without and with the balls
:func:`find_equilibria`     equilibria at the parameters' speed, with their stability
:func:`stability`           stability of the balanced state over drive speeds (Fig. 5a)
:func:`stability_map`       the same over speeds and ball drags (Fig. 5b)
:func:`campbell`            natural frequencies and damping against speed, modes followed
:func:`unbalance_response`  the steady whirl without balls against speed
:func:`mode_shapes`         the lowest modes at one speed and their shapes along the shaft
:func:`deflected_shape`     the whirl radius along the shaft, with and without balls
:func:`simulate`            a time response by generalized-α integration (Figs. 6-10)
:func:`simulate_to_rest`    the same until the state is at rest in the rotating frame
:func:`compare_responses`   the responses with and without balls, side by side
:func:`from_ross`           the parameters of a ROSS rotor (the optional extra ``[ross]``)
:func:`design_placement`    where to put two balancers for an unknown unbalance
:func:`resting_targets`     with friction: where the balls of a placement rest, per case
:func:`rank_with_friction`  a design's best placements ranked again by their resting targets
:func:`friction_set_map`    where Coulomb friction holds a balancer's balls (β1, β2)
:func:`friction_set_fractions` the same fractions of all balls' angles, by sampling
:func:`simulate_stick_slip` a stick-slip time response with Coulomb friction, to rest
:func:`stick_slip_runs`     stick-slip runs from random starts: resting angles, J, fractions
=========================== ============================================================

Modules: :mod:`.params` (parameters), :mod:`.beam` (assembled, condensed shaft
stiffness), :mod:`.layout` (nodes and coordinates), :mod:`.modal` (natural frequencies at
rest), :mod:`.elements` (beam elements of a shaft with mass), :mod:`.campbell_diagram` (the
Campbell diagram), :mod:`.shapes` (mode shapes and the deflected shape along the shaft),
:mod:`.model` (nonlinear equations of motion in the rotating frame),
:mod:`.linearisation` (linearisation at rest), :mod:`.equilibria` (equilibria at one speed),
:mod:`.branch` (the balanced branch over speeds, stability sweeps and maps),
:mod:`.response` (time responses), :mod:`.forced_response` (the steady whirl without
balls), :mod:`.ross` (rotors from ROSS), :mod:`.placement` (balancer placement),
:mod:`.placement_friction` (its resting target functions with friction),
:mod:`.friction_set` (equilibrium sets with Coulomb friction), :mod:`.friction_stepping`
(nonsmooth generalized-α steps with Coulomb friction, compiled), :mod:`.stick_slip`
(stick-slip runs to rest and their Monte Carlo).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "UnbalanceRange",
    "campbell",
    "compare_responses",
    "deflected_shape",
    "design_placement",
    "find_equilibria",
    "frequencies",
    "friction_set_fractions",
    "friction_set_map",
    "from_ross",
    "mode_shapes",
    "rank_with_friction",
    "resting_targets",
    "simulate",
    "simulate_stick_slip",
    "simulate_to_rest",
    "stability",
    "stability_map",
    "stick_slip_runs",
    "unbalance_response",
]

#: Public name -> (module, attribute); imported on first use (the solvers load numba).
_API = {
    "frequencies": ("modal", "frequencies"),
    "find_equilibria": ("equilibria", "find_equilibria"),
    "stability": ("branch", "stability_sweep"),
    "stability_map": ("branch", "stability_map"),
    "campbell": ("campbell_diagram", "campbell"),
    "unbalance_response": ("forced_response", "unbalance_response"),
    "from_ross": ("ross", "from_ross"),
    "mode_shapes": ("shapes", "mode_shapes"),
    "deflected_shape": ("shapes", "deflected_shape"),
    "simulate": ("response", "simulate"),
    "simulate_to_rest": ("response", "simulate_to_rest"),
    "compare_responses": ("response", "compare_responses"),
    "design_placement": ("placement", "design_placement"),
    "resting_targets": ("placement_friction", "resting_targets"),
    "rank_with_friction": ("placement_friction", "rank_with_friction"),
    "UnbalanceRange": ("placement", "UnbalanceRange"),
    "friction_set_map": ("friction_set", "friction_set_map"),
    "friction_set_fractions": ("friction_set", "friction_set_fractions"),
    "simulate_stick_slip": ("stick_slip", "simulate_stick_slip"),
    "stick_slip_runs": ("stick_slip", "stick_slip_runs"),
}


def __getattr__(name: str) -> Any:
    if name in _API:
        module, attribute = _API[name]
        return getattr(importlib.import_module(f"autobalancer.shaft.{module}"), attribute)
    raise AttributeError(f"module 'autobalancer.shaft' has no attribute {name!r}")
