"""Shared fixtures (the browser tests' ``server`` and ``browser``: tests/browser_session.py,
module-scoped; a module's own fixture of the same name overrides them)."""

import pytest
from browser_session import browser, server  # noqa: F401 (fixtures)

from autobalancer.friction.params import FrictionParams
from autobalancer.presets import load


@pytest.fixture(scope="session")
def cd_drive() -> FrictionParams:
    """The paper-001 CD-ROM rig (Table 1) at Ω = 216.4 rad/s, μ = 2.75e-3."""
    return load("cd-drive").params
