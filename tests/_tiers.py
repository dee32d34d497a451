"""The test tiers of CONTRIBUTING.md: the inner loop (``pytest -m "not slow"``)
keeps one case of each behaviour family, the full suite runs every case."""

import pytest


def first_fast(values, keep=1, unpack=False):
    """``values`` for ``parametrize`` with all but the first ``keep`` marked
    slow. ``unpack``: each value is the tuple of several argnames. The test
    ids stay those of the plain values."""
    values = list(values)
    slow = [pytest.param(*v, marks=pytest.mark.slow) if unpack
            else pytest.param(v, marks=pytest.mark.slow) for v in values[keep:]]
    return values[:keep] + slow
