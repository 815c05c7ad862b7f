"""The numerical methods, one implementation each, independent of the models.

:mod:`.complex_step` (exact derivatives), :mod:`.generalized_alpha` (the implicit
generalized-α integrator of the smooth equations, Chung and Hulbert 1993),
:mod:`.moreau_jean` (the time-stepping scheme of the dry-friction stick-slip problem).
Newton's method for the shaft's equilibria, scaled by the rotor's own sizes, is
:mod:`autobalancer.shaft.newton`.
"""
