"""Shared fixtures."""

import pytest

from autobalancer.friction.params import FrictionParams
from autobalancer.presets import load


@pytest.fixture(scope="session")
def cd_drive() -> FrictionParams:
    """The paper-001 CD-ROM rig (Table 1) at Ω = 216.4 rad/s, μ = 2.75e-3."""
    return load("cd-drive").params
