"""Shared fixtures. Every FMU of both flavours, and the stepping kernel, is
built (or found up to date) once, after collection and before the first
test, so that no test's time holds a build (CONTRIBUTING.md, "Test tiers");
under pytest-xdist the controller builds them before the workers start."""

import time
import zipfile

import pytest

from cosim.setup import fmus, native_fmus

_BUILT = pytest.StashKey[dict]()


def _build_both():
    """{flavour: {name: path} or the BuildError} of both flavours, every FMU
    (the builders skip what is up to date)."""
    built = {}
    for flavour, ensure in (("python", lambda: fmus.ensure(fmus.available())),
                            ("native", native_fmus.ensure)):
        try:
            built[flavour] = ensure()
        except fmus.BuildError as exc:
            built[flavour] = exc
    if isinstance(built["native"], dict):
        # the stepping kernel of the default flavour's runs too: a build (and its
        # progress line on stderr) inside a test would be that test's time and output
        from cosim.setup import kernel_build
        try:
            kernel_build.library()
        except fmus.BuildError:
            pass   # the kernel's tests report it
    return built


def _report_built(config, built, seconds):
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        counts = ", ".join(f"{len(v)} {k}" if isinstance(v, dict) else f"{k} failed"
                           for k, v in built.items())
        reporter.write_line(f"FMUs ({counts}) ready in {seconds:.1f} s")


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_setupnodes(config, specs):
    """Under pytest-xdist (``-n 2``) the controller builds, once, before any
    worker starts: the workers' collection hooks then find every FMU up to date
    instead of racing each other to build the same files."""
    if not config.option.collectonly:
        start = time.perf_counter()
        _report_built(config, _build_both(), time.perf_counter() - start)


def pytest_collection_finish(session):
    """Build both flavours for the selected tests; a build error is kept for
    the fixtures to report, so only the tests that need FMUs fail."""
    if session.config.option.collectonly or not session.items:
        return
    start = time.perf_counter()
    built = session.config.stash[_BUILT] = _build_both()
    _report_built(session.config, built, time.perf_counter() - start)


def _built(config, flavour, ensure):
    found = config.stash.get(_BUILT, {}).get(flavour)
    if found is None:          # a run without the collection hook (e.g. a plugin's own)
        found = ensure()
    if isinstance(found, Exception):
        pytest.fail(f"building the {flavour} FMUs failed: {found}", pytrace=False)
    return found


@pytest.fixture(scope="session")
def fmu_paths(pytestconfig):
    """{name: path} of the pythonfmu FMUs in build/fmus/."""
    return _built(pytestconfig, "python", lambda: fmus.ensure(fmus.available()))


@pytest.fixture(scope="session")
def native_fmu_paths(pytestconfig):
    """{name: path} of the native FMUs in build/fmus/native/."""
    return _built(pytestconfig, "native", native_fmus.ensure)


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
