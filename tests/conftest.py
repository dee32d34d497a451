"""Shared fixtures: FMUs built once per session (the builder skips up-to-date ones)."""

import pytest

from cosim import fmus


@pytest.fixture(scope="session")
def fmu_paths():
    return fmus.ensure(fmus.available())
