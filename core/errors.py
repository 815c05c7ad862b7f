"""Exceptions raised by autobalancer.

Every error a user can cause derives from :class:`AutobalancerError`, so the
command line and the dashboard can report it as one readable line.
"""


class AutobalancerError(Exception):
    """Base class of all errors autobalancer raises on purpose."""


class ParameterError(AutobalancerError, ValueError):
    """A parameter is missing, unknown, malformed or outside its physical range."""


class PresetError(AutobalancerError, ValueError):
    """A preset is unknown or its file is malformed."""


class ConvergenceError(AutobalancerError, RuntimeError):
    """A solver did not converge to the requested tolerance."""


class Cancelled(AutobalancerError):
    """A computation stopped early because its caller's ``cancelled()`` returned True."""


class NonFiniteError(AutobalancerError, ArithmeticError):
    """A result is NaN or infinite where it must be a number: the inputs lie outside what
    the model can compute in floating point (an overflow)."""
