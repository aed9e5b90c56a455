"""Shared fixtures: bundled models loaded once per session."""
import pytest

import slosh_pin as sp


@pytest.fixture(scope="session")
def triana_pendulum():
    return sp.load("triana_pendulum")


@pytest.fixture(scope="session")
def triana_slug():
    return sp.load("triana_slug")
