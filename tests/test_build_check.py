"""The native build check trusts a fingerprint of file times and sizes
(cosim.setup.native_fmus.ensure): a second check of unchanged files does not
render and hash the inputs again, and any touched input, a replaced FMU or a
lost fingerprint brings the full check back."""

import os

import pytest

from cosim.setup import native_fmus

NAME = "ShiftActuatorPlant"


@pytest.fixture
def builds(monkeypatch):
    """The names of the FMUs whose full check ran: plan() renders and hashes
    every input of one FMU (what ensure() may skip), whether it then builds."""
    calls = []
    real = native_fmus.plan

    def plan(name, *args, **kw):
        calls.append(name)
        return real(name, *args, **kw)

    monkeypatch.setattr(native_fmus, "plan", plan)
    return calls


def touch(path):
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    return st


def test_unchanged_inputs_skip_the_full_check(builds):
    path = native_fmus.ensure([NAME])[NAME]
    builds.clear()
    assert native_fmus.ensure([NAME]) == {NAME: path}
    assert builds == []


@pytest.mark.parametrize("which", ["core", "interface", "preset", "fmu", "fingerprint"])
def test_a_touched_input_brings_the_full_check_back(builds, which):
    path = native_fmus.ensure([NAME])[NAME]
    builds.clear()
    if which == "fingerprint":
        native_fmus._checked(path).unlink()
    else:
        target = {"core": native_fmus.NATIVE / native_fmus.GLUE,
                  "interface": native_fmus.SOURCES / "shiftact" / "interface.py",
                  # the FMUs' documentation lists every preset's values
                  "preset": native_fmus.PRESET_DIR / "pid-tuned.toml",
                  "fmu": path}[which]
        st = touch(target)
    try:
        native_fmus.ensure([NAME])
        assert builds == [NAME]
        builds.clear()
        native_fmus.ensure([NAME])       # checked again: trusted again
        assert builds == []
    finally:
        if which != "fingerprint":
            os.utime(target, ns=(st.st_atime_ns, st.st_mtime_ns))
