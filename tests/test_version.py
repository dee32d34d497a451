"""The version has one source, pyproject.toml: the FMUs' modelDescriptions
carry it, no module writes it again, and a version change rebuilds the FMUs."""

import importlib.metadata
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from cosim.setup import fmus
from cosim.setup.scenario import tomllib
from shiftact import model_description

REPO = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]


def _described(path):
    with zipfile.ZipFile(path) as zf:
        return ElementTree.fromstring(zf.read("modelDescription.xml")).get("version")


def test_every_fmu_describes_the_pyproject_version(fmu_paths, native_fmu_paths):
    assert model_description.VERSION == VERSION
    for path in [*fmu_paths.values(), *native_fmu_paths.values()]:
        assert _described(path) == VERSION, path


def test_no_module_writes_the_version_again():
    literal = re.compile(r"""["']""" + re.escape(VERSION) + r"""["']""")
    for folder in ("cosim", "fmu_sources"):
        for path in (REPO / folder).rglob("*.py"):
            assert not literal.search(path.read_text()), path


def test_a_checkout_that_is_not_installed_reads_pyproject(monkeypatch):
    def not_installed(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", not_installed)
    assert model_description._version() == VERSION


def test_a_version_change_rebuilds_the_python_fmus(monkeypatch):
    before = fmus._inputs_hash("ShiftActuatorPlant")
    monkeypatch.setattr(model_description, "VERSION", VERSION + ".post1")
    assert fmus._inputs_hash("ShiftActuatorPlant") != before


def test_cosim_reads_the_version_through_its_one_reader():
    """shiftact.model_description reads the version (cosim.setup.version passes
    it on); a module asking the metadata itself would fail in a checkout that
    is not installed."""
    asks = re.compile(r"""version\(\s*(["']""" + re.escape(model_description.DISTRIBUTION)
                      + r"""["']|DISTRIBUTION)""")
    for path in (REPO / "cosim").rglob("*.py"):
        assert not asks.search(path.read_text()), path
    assert asks.search('importlib.metadata.version("shift-actuator-cosim")')   # not vacuous
    from cosim.setup.version import VERSION as seen
    assert seen == VERSION
