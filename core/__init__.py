"""autobalancer: automatic ball balancers on rotors.

The solver package. It imports numpy and scipy only; the dashboard lives in
:mod:`autobalancer.app` and is never imported from here.

Subpackages
-----------
friction
    Planar ball balancer on an isotropic table with dry (Coulomb) friction
    between balls and race (Rodrigues et al. 2005, "paper 001").
shaft
    Stodola-Green flexible shaft with n ball balancers ("paper 000").
"""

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
]
