"""Shared fixtures: bundled models loaded once per session.

Every slosh_pin module is imported here, before any test runs. Hypothesis (>= 6.131) mixes into its
draws constants scraped from the source of every *local* module in sys.modules at the time of each draw
(numbers, strings, bytes in slosh_pin/*.py). Without this, the derandomized tests' inputs depend on which
modules the selected/earlier tests happened to import: `pytest tests/test_fuzz.py` and the full suite
(CI) generate different inputs from the same seed. With it, the pool is the same for any selection and
order; inputs then change only with the test code, the library source or the Hypothesis version.
"""
import importlib
import pkgutil

import pytest

import slosh_pin as sp
import slosh_pin.bundled
import slosh_pin.viz


def _import_all(pkg):
    for m in sorted(pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."), key=lambda m: m.name):
        importlib.import_module(m.name)


for _pkg in (sp, slosh_pin.viz, slosh_pin.bundled):
    _import_all(_pkg)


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
