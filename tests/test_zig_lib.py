"""zig's library folder shared by every installation of one ziglang version
(cosim.setup.zig_lib), so zig builds each target's C runtime once per
machine: made once, complete under its final name, found again by another
installation; the toolchain hands it to zig cc."""

import os

import pytest

from cosim.setup import native_fmus, zig_lib


def _package(folder, text):
    """A stand-in for a ziglang package's lib/ folder."""
    (folder / "libc" / "mingw").mkdir(parents=True)
    (folder / "libc" / "mingw" / "crt.c").write_text(text)
    (folder / "std.zig").write_text("std")
    return folder


@pytest.fixture
def two_installations(tmp_path, monkeypatch):
    """Two package folders of the same ziglang version; the first is installed."""
    first = _package(tmp_path / "venv1" / "lib", "crt of 1")
    second = _package(tmp_path / "venv2" / "lib", "crt of 2")
    monkeypatch.setattr(zig_lib, "package_lib", lambda: first)
    monkeypatch.setattr(zig_lib.importlib.metadata, "version", lambda name: "9.9.9")
    return first, second


def test_one_folder_per_version_made_once_and_found_by_another_installation(
        tmp_path, monkeypatch, two_installations):
    first, second = two_installations
    shared = zig_lib.stable_lib(tmp_path / "cache")
    assert shared == tmp_path / "cache" / "zig" / "9.9.9" / "lib"
    assert (shared / "libc" / "mingw" / "crt.c").read_text() == "crt of 1"
    # hard links where the file system allows: no second copy of zig's 200 MB
    assert os.stat(shared / "std.zig").st_ino == os.stat(first / "std.zig").st_ino
    assert [p.name for p in shared.parent.iterdir()] == ["lib"]   # no temporary left
    monkeypatch.setattr(zig_lib, "package_lib", lambda: second)   # a new venv, same version
    assert zig_lib.stable_lib(tmp_path / "cache") == shared
    assert (shared / "libc" / "mingw" / "crt.c").read_text() == "crt of 1"   # not remade


def test_an_unwritable_cache_leaves_zig_its_own_folder(tmp_path, two_installations):
    blocked = tmp_path / "cache"
    blocked.write_text("a file, not a folder")
    assert zig_lib.stable_lib(blocked) is None


def test_zig_cc_gets_the_shared_folder_unless_the_caller_set_one(monkeypatch):
    tc = native_fmus.toolchain()
    if not tc.zig:
        pytest.skip("ziglang is not installed")
    monkeypatch.delenv("ZIG_LIB_DIR", raising=False)
    assert tc.lib_dir is not None and tc.environment()["ZIG_LIB_DIR"] == str(tc.lib_dir)
    assert str(tc.lib_dir) in tc.identity            # its path is in the binaries' bytes
    monkeypatch.setenv("ZIG_LIB_DIR", "/elsewhere")
    assert tc.environment() is None                  # the caller's wins


def test_the_stepping_kernel_shares_the_linux64_fmus_runtime(tmp_path, monkeypatch):
    """On x86_64 Linux the kernel is compiled for the linux64 FMUs' target (glibc
    2.17), not zig's "native", so zig builds no runtime of its own for it."""
    import platform
    import sys

    from cosim.setup import kernel_build
    tc = native_fmus.toolchain()
    if not (tc.zig and sys.platform.startswith("linux") and platform.machine() == "x86_64"):
        pytest.skip("zig on x86_64 Linux only")
    targets = []
    real = tc.compile

    def spy(target, *args):
        targets.append(target)
        return real(target, *args)

    monkeypatch.setattr(tc, "compile", spy)
    assert kernel_build.library(base=tmp_path).is_file()
    assert targets == [native_fmus.PLATFORMS["linux64"][0][0]]
