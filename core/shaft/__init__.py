"""The Stodola-Green flexible shaft with n ball balancers of paper 000.

Modules: :mod:`.params` (parameters), :mod:`.beam` (assembled, condensed shaft
stiffness), :mod:`.layout` (nodes and coordinates), :mod:`.frequencies` (natural
frequencies at rest), :mod:`.model` (nonlinear equations of motion in the rotating
frame), :mod:`.equilibria` (equilibria, linearisation, stability sweeps and maps).
"""
