"""Shared fixtures: FMUs built once per session (the builder skips up-to-date ones)."""

import zipfile

import pytest

from cosim.setup import fmus


@pytest.fixture(scope="session")
def fmu_paths():
    return fmus.ensure(fmus.available())


@pytest.fixture(scope="session")
def native_paths():
    """{name: .fmu} of the native FMUs."""
    from cosim.setup import native_fmus
    return native_fmus.ensure()


@pytest.fixture(scope="session")
def native_unzipped(native_paths, tmp_path_factory):
    """{name: folder} of the native FMUs unzipped, for fmpy's FMU2Slave."""
    out = {}
    for name, path in native_paths.items():
        out[name] = tmp_path_factory.mktemp(f"native_{name}")
        with zipfile.ZipFile(path) as zf:
            zf.extractall(out[name])
    return out


@pytest.fixture
def libcosim_clock(monkeypatch):
    """Our master handed libcosim's integer-nanosecond clock: t_k = k*ns/1e9 and
    h_k = t_(k+1) - t_k, which differ from k*h and h in the last bits."""
    from cosim.engine import instance as fmu_instance
    do_step = fmu_instance.FmuInstance.do_step

    def on_ns_clock(self, t, h):
        ns, k = round(h * 1e9), round(t / h)
        t0, t1 = k * ns / 1e9, (k + 1) * ns / 1e9
        return do_step(self, t0, t1 - t0)

    monkeypatch.setattr(fmu_instance.FmuInstance, "do_step", on_ns_clock)
    # the master's fused per-step path calls the library directly: use the plain one
    monkeypatch.setattr(fmu_instance.FmuInstance, "stepper", fmu_instance.Component.stepper)


@pytest.fixture(scope="session")
def probe(tmp_path_factory):
    """A system file: the default loop plus a third-party FMU (tests/third_party/Probe.py,
    built with pythonfmu) whose output y turns NaN, inf or fails doStep at t_bad; the
    position-sensing loop with it is probe-position.toml next to it."""
    import subprocess
    import sys
    from pathlib import Path
    repo = Path(__file__).resolve().parents[1]
    folder = tmp_path_factory.mktemp("probe")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                           str(repo / "tests" / "third_party" / "Probe.py"), "-d", str(folder)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name, target in (("default", "probe"), ("position", "probe-position")):
        system = (repo / "cosim" / "systems" / f"{name}.toml").read_text()
        (folder / f"{target}.toml").write_text(
            system + f'\n[components.probe]\nfmu = "{folder / "Probe.fmu"}"\n')
    return folder / "probe.toml"
