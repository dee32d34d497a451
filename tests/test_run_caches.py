"""What a study's worker keeps from run to run (cosim.setup.system's parsed
system files, cosim.engine.instance's file keys and variable tables) is kept
per version of the file it came from: a changed file is read again."""

import os

import pytest

from cosim.engine import instance
from cosim.setup import system

SYSTEM = (system.SYSTEM_DIR / "default.toml").read_text()   # the shipped loop
LINE = '    ["plant.a", "controller.a"],\n'                     # one of its connections


def _touch_later(path):
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))


def test_a_system_file_is_parsed_once_per_version(tmp_path, monkeypatch):
    monkeypatch.setattr(system, "_PARSED", {})   # the shipped file may be known already
    path = tmp_path / "system.toml"
    path.write_text(SYSTEM)
    reads = []
    real = system.read_toml
    monkeypatch.setattr(system, "read_toml", lambda *a: reads.append(a) or real(*a))
    first = system.load(path)
    second = system.load(path)
    assert len(reads) == 1
    assert first.connections == second.connections and first.components == second.components
    assert LINE in SYSTEM
    path.write_text(SYSTEM.replace(LINE, ""))
    _touch_later(path)
    third = system.load(path)
    assert len(reads) == 2
    assert ("plant.a", "controller.a") in first.connections
    assert ("plant.a", "controller.a") not in third.connections


def test_a_system_file_is_known_by_its_bytes_not_its_name_or_time(tmp_path, monkeypatch):
    """A same-size rewrite that keeps the file's mtime, and another folder's file
    of the same relative name, size and mtime, are each parsed for what they say;
    a caller changing what load() built changes nothing for the next caller."""
    one, two = tmp_path / "a", tmp_path / "b"
    one.mkdir()
    two.mkdir()
    plain = SYSTEM.replace(LINE, "")
    swapped = plain.replace('"plant.x", "controller.x"', '"plant.v", "controller.x"')
    assert len(swapped) == len(plain)
    (one / "s.toml").write_text(plain)
    (two / "s.toml").write_text(swapped)
    st = (one / "s.toml").stat()
    os.utime(two / "s.toml", ns=(st.st_atime_ns, st.st_mtime_ns))
    monkeypatch.chdir(one)
    first = system.load(system.Path("s.toml"))
    monkeypatch.chdir(two)
    second = system.load(system.Path("s.toml"))
    assert ("plant.x", "controller.x") in first.connections
    assert ("plant.v", "controller.x") in second.connections
    (two / "s.toml").write_text(plain)                   # same size, same time again
    os.utime(two / "s.toml", ns=(st.st_atime_ns, st.st_mtime_ns))
    assert ("plant.x", "controller.x") in system.load(system.Path("s.toml")).connections
    data = system._parsed(two / "s.toml")
    data["components"].clear()                           # a caller's change
    assert system._parsed(two / "s.toml")["components"]


def test_a_broken_system_file_is_refused_every_time(tmp_path):
    path = tmp_path / "system.toml"
    path.write_text("connections = [\n")
    for _ in range(2):   # nothing cached from a failure
        with pytest.raises(system.SystemDescriptionError, match="invalid TOML"):
            system.load(path)
    with pytest.raises(system.SystemDescriptionError, match="not found"):
        system.load(tmp_path / "missing.toml")


def test_an_fmu_file_key_follows_the_file_not_the_name(tmp_path):
    path = tmp_path / "a.fmu"
    path.write_bytes(b"one")
    key = instance._file_key(path)
    assert instance._file_key(str(path)) == key
    link = tmp_path / "b.fmu"
    link.symlink_to(path)
    assert instance._file_key(link)[1:] == key[1:]      # the same file by another name,
    assert instance._file_key(link)[0] != key[0]        # kept apart by that name
    _touch_later(path)
    assert instance._file_key(path) != key              # a new version
    replaced = tmp_path / "new.fmu"
    replaced.write_bytes(b"one")
    os.replace(replaced, path)
    assert instance._file_key(path)[2] != key[2]        # another file (inode) under the name
    for bad in (tmp_path / "missing.fmu", tmp_path):
        with pytest.raises(instance.FmuError, match="FMU file not found"):
            instance._file_key(bad)


class _Var:
    def __init__(self, name, causality):
        self.name, self.causality = name, causality


class _Description:
    modelName = "Probe"

    def __init__(self, variables):
        self.modelVariables = variables


def test_lookup_finds_the_first_variable_of_a_name_and_names_a_near_miss():
    first, second = _Var("x", "output"), _Var("x", "parameter")
    md = _Description([first, _Var("u", "input"), second])
    assert instance.lookup("plant", md, "x") is first
    assert instance.lookup("plant", md, "u", ["input"]).name == "u"
    with pytest.raises(instance.FmuError, match="did you mean 'u'"):
        instance.lookup("plant", md, "uu")
    with pytest.raises(instance.FmuError, match="causality 'input', expected output"):
        instance.lookup("plant", md, "u", ["output"])
    other = _Description([_Var("y", "output")])       # its own table
    assert instance.lookup("plant", other, "y").name == "y"
    with pytest.raises(instance.FmuError, match="no variable 'x'"):
        instance.lookup("plant", other, "x")
