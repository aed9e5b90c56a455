"""Shared fixtures: bundled models loaded once per session."""
import pytest

import slosh_pin as sp


@pytest.fixture(scope="session")
def triana_pendulum():
    return sp.load("triana_pendulum")


@pytest.fixture(scope="session")
def triana_slug():
    return sp.load("triana_slug")


@pytest.fixture(scope="session")
def bundled_time_constants():
    """Both methods once per bundled model at 60 rpm (the simulations are the slow part)."""
    return {n: {r.method: r for r in sp.time_constants(sp.load(n), 60.0, "both")} for n in sp.models.names()}
