"""The planar ball balancer with dry (Coulomb) friction of paper 001.

Modules: :mod:`.params` (parameters), :mod:`.model` (equations of motion),
:mod:`.equilibrium_set` (Eq. 7 sets and whirl amplitudes), :mod:`.viscous` (isolated
equilibria of the viscous variant and their stability), :mod:`.simulation` (stick-slip
runs), :mod:`.startup` (start-up strategies), :mod:`.identification` (Eq. 8).
"""
