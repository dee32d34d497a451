"""Build the native C twins of the FMUs into build/fmus/native/<Name>.fmu.

Each FMU is the shared FMI glue (fmu_sources/native/fmi2_glue.c), the model's
core (fmu_sources/native/<module>.c, where shiftact.<module> holds the
model's Interface) and the header generated from that Interface
(cosim.setup.native_header), cross-compiled with zig cc (PyPI ``ziglang``) for
linux64 (glibc 2.17: only libc and libm), win64 (Windows' Universal CRT only, no
mingw runtime: fmu_sources/platform/win64_crt.c) and darwin64
(x86_64, plus arm64 in one universal file when an llvm-lipo is installed).
Without ziglang the system ``cc`` builds linux64 only. The sources travel in
``sources/`` (listed in <SourceFiles>) for hosts that compile FMUs
themselves. A build is redone only when the hash of everything that goes into
the FMU (sources, modelDescription, documentation, toolchain) changes. The
binaries of every FMU to build compile in one pool (build_all), each target's
first one early, with progress on stderr (cosim.engine.progress); zig builds
the linux64 C runtime (glibc 2.17's stubs) once per machine and zig cache,
and no other: win64 and darwin64 link the system's own libraries.
"""

import glob
import hashlib
import html
import importlib.metadata
import importlib.util
import os
import platform as platform_mod
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from contextlib import ExitStack
from pathlib import Path
from typing import IO, Any, NamedTuple
from xml.etree.ElementTree import ElementTree, indent

from shiftact import model_description

from ..engine import files
from ..engine.progress import BEAT, Meter
from . import compilers, fmu_docs, native_header, prebuilt
from .fmus import BUILD_DIR, SOURCES, BuildError, damaged, make_dir, why, write_stamp
from .registry import PRESET_DIR

NATIVE = SOURCES / "native"
GLUE = "fmi2_glue.c"
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fvisibility=hidden", "-s", "-Wall", "-Wextra"]
# win64: -nostdlib, so that zig does not first build mingw-w64's static C runtime from source
# (60-90 s of one core in an empty zig cache, the longest part of a fresh machine's first
# build): the binaries import the Universal CRT's DLLs (part of Windows 10 and later; the
# maths CPython uses there too) and take their entry point, printf family and stack probe
# from WIN64_CRT. The import libraries zig makes from mingw's .def files (a second each);
# only the DLLs a binary calls end up among its imports.
WIN64_CRT = SOURCES / "platform" / "win64_crt.c"
WIN64_LINK = ["-D__USE_MINGW_ANSI_STDIO=0", str(WIN64_CRT), "-nostdlib"] + [
    f"-lapi-ms-win-crt-{part}-l1-1-0" for part in
    ("runtime", "stdio", "math", "heap", "string", "convert", "private", "environment",
     "filesystem", "time")] + ["-lkernel32"]
# what a program (not a DLL) adds: mainCRTStartup and a console
WIN64_EXE = ["-DCOSIM_WIN64_EXE", "-Wl,--entry=mainCRTStartup", "-Wl,--subsystem,console"]
# FMI 2.0 platform folder -> (zig targets, file suffix, extra link flags)
PLATFORMS = {
    "linux64": (["x86_64-linux-gnu.2.17"], ".so", ["-lm"]),
    "win64": (["x86_64-windows-gnu"], ".dll", WIN64_LINK),
    # the oldest macOS each slice supports: 10.13 for Intel, 11.0 (the first) for Apple silicon;
    # -nostdlib -lc: libSystem alone, without the compiler_rt zig would first build for each
    # slice (about 19 s of CPU apiece in an empty zig cache) and that no FMU calls: the
    # dylibs are the same bytes with or without it (compared for both slices)
    "darwin64": (["x86_64-macos.10.13", "aarch64-macos.11.0"], ".dylib", ["-nostdlib", "-lc"]),
}
# what a plain install lacks to build from the sources (pyproject.toml's build extra)
BUILD_HINT = "pip install 'shift-actuator-cosim[build]'"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def build_dir(base: str | Path | None = None) -> Path:
    return Path(base or BUILD_DIR) / "native"


def fmu_path(name: str, base: str | Path | None = None) -> Path:
    return build_dir(base) / f"{name}.fmu"


def available() -> list[str]:
    """Names of the FMUs that have a C core."""
    return sorted(name for name, (module, _) in native_header.interfaces().items()
                  if (NATIVE / f"{module}.c").is_file())


def lipo() -> str | None:
    """An llvm-lipo (or lipo) command, or None."""
    for name in ("llvm-lipo", "lipo"):
        if shutil.which(name):
            return shutil.which(name)
    found = sorted(glob.glob("/usr/bin/llvm-lipo-*"))
    return found[-1] if found else None


def _without_paths(platforms: Mapping[str, tuple]) -> dict[str, tuple]:
    """``platforms`` with the win64 header folder and runtime file named, not
    given by their (installation-dependent) paths."""
    names = {str(windows_headers()): "WINDOWS_HEADERS", str(WIN64_CRT): "WIN64_CRT"}
    return {p: (targets, suffix, [names.get(flag, flag) for flag in link])
            for p, (targets, suffix, link) in platforms.items()}


def windows_headers() -> Path:
    """mingw-w64's headers (the Windows and Universal CRT headers) in zig's
    library folder: ZIG_LIB_DIR's, else the ziglang package's."""
    lib = os.environ.get("ZIG_LIB_DIR")
    if not lib:
        spec = importlib.util.find_spec("ziglang")
        lib = str(Path(spec.origin).parent / "lib") if spec and spec.origin else ""
    return Path(lib) / "libc" / "include" / "any-windows-any"


class Toolchain:
    """zig cc from the ziglang package, else the system cc (linux64 only)."""

    def __init__(self) -> None:
        zig = compilers.zig()   # the one that cross-compiles (cosim.setup.compilers)
        if zig is not None:
            self.cc = zig
            # the package's version names its zig: no subprocess on every run's build check
            version: object = importlib.metadata.version("ziglang")
            self.zig = True
            self.platforms = dict(PLATFORMS)
            # -nostdlib drops zig's libc headers too: win64 names mingw's (its Windows headers)
            self.platforms["win64"] = PLATFORMS["win64"][:2] + (
                ["-isystem", str(windows_headers())] + WIN64_LINK,)
            self.lipo = lipo()
            if self.lipo is None:  # x86_64 only
                self.platforms["darwin64"] = (PLATFORMS["darwin64"][0][:1],) \
                    + PLATFORMS["darwin64"][1:]
            self.notice = None
        else:
            found = compilers.system()
            if found is None:
                raise BuildError(f"building native FMUs needs a C compiler: {BUILD_HINT}")
            cc = found[0]
            self.cc, self.zig, self.lipo = [cc], False, None
            version = subprocess.run([cc, "--version"], capture_output=True,
                                     text=True).stdout.splitlines()[:1]
            self.platforms = {"linux64": (["native"], ".so", ["-lm"])}
            self.notice = ("ziglang is not installed: native FMUs get a linux64 binary from "
                           f"{cc} only (for win64 and darwin64: {BUILD_HINT})")
        # the flags without the two paths they hold (the win64 headers' and runtime's: no
        # path enters a binary, and venvs and checkouts that share the user's FMU cache must
        # not rebuild each other's FMUs), and the win64 runtime's source by its content
        self.identity = repr((self.cc[-1], version, CFLAGS, _without_paths(self.platforms),
                              bool(self.lipo), hashlib.sha256(WIN64_CRT.read_bytes()).hexdigest()))
        self._cold_told = False

    def cold_cache_notice(self) -> str | None:
        """Once per toolchain: a warning when zig's global cache is empty, since zig
        then builds the C runtime of every target first (minutes, not seconds)."""
        if not self.zig or self._cold_told:
            return None
        self._cold_told = True
        cache = os.environ.get("ZIG_GLOBAL_CACHE_DIR") or os.path.join(
            os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "zig")
        if os.path.isdir(os.path.join(cache, "o")) and os.listdir(os.path.join(cache, "o")):
            return None
        runtimes = [p for p, (_, _, link) in self.platforms.items() if "-nostdlib" not in link]
        return (f"zig's cache ({cache}) is empty: zig first builds the C runtime of "
                f"{', '.join(runtimes)} (several seconds); later builds skip it")

    def compile(self, target: str, sources: Sequence[Path], include: Path, out: Path,
                link: list[str]) -> None:
        """Compile ``sources`` (in the folder ``include``) into ``out``.

        The compiler runs in ``include`` on relative names and a dylib is
        named ``@rpath/<file>``, so no path of this build enters the binary:
        two builds in different folders give the same bytes."""
        cmd = list(self.cc) + (["-target", target] if self.zig else ["-fPIC"])
        cmd += CFLAGS + ["-shared", "-I", ".", "-o", str(out)]
        if out.suffix == ".dylib":
            cmd.append(f"-Wl,-install_name,@rpath/{out.name}")
        cmd += [os.path.relpath(s, include) for s in sources] + link
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=include)
        if proc.returncode != 0 or not out.is_file():
            raise BuildError(f"compiling {out.name} for {target} failed:\n{proc.stderr.strip()}")
        if proc.stderr.strip():  # warnings
            print(f"{out.name} ({target}):\n{proc.stderr.strip()}", file=sys.stderr)

    def program_flags(self, target: str) -> list[str]:
        """What a zig cc build of a program (a C host, not a library) for
        ``target`` adds after its sources: for Windows, win64's runtime
        (WIN64_LINK) with a program's entry point; nothing elsewhere."""
        if not (self.zig and "windows" in target):
            return []
        return self.platforms["win64"][2] + WIN64_EXE

    def host_target(self) -> str:
        """The target of a binary for this machine (the stepping kernel): on
        x86_64 Linux the linux64 FMUs' own, so that zig builds that C runtime
        once for both instead of a second one for its "native"."""
        if self.zig and sys.platform.startswith("linux") and platform_mod.machine() == "x86_64":
            return PLATFORMS["linux64"][0][0]
        return "native"

    def merge(self, platform: str, name: str, parts: Sequence[Path], scratch: Path) -> Path:
        """One platform's binary from its compiled slices (one, or several
        joined by lipo into a universal file in ``scratch``)."""
        if len(parts) == 1:
            return parts[0]
        fat = Path(scratch) / f"{name}{self.platforms[platform][1]}"
        proc = subprocess.run([str(self.lipo), "-create", "-output", str(fat)]
                              + [str(p) for p in parts], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"{self.lipo} failed for {name}: {proc.stderr.strip()}")
        return fat


# One fixed timestamp for every entry: a zip records each entry's time, and a
# build's time must not make two builds of the same sources differ.
ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_zip(target: IO[bytes], entries: Mapping[str, bytes], mode: int = 0o644) -> None:
    """Write ``entries`` ({name: bytes}, in their order) as a deflated zip whose
    bytes depend on the names and contents alone (a fixed time, every entry
    ``mode``: the FMUs' 0o644 as published; the bundle marks its entries
    regular files too, stat.S_IFREG, so that unzip and zipinfo see files), to
    an open binary file (cosim.engine.files.replacing's)."""
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            info = zipfile.ZipInfo(name, ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = mode << 16
            zf.writestr(info, data)


def _local_includes(text, known):
    return [n for n in _INCLUDE.findall(text) if n in known]


def source_files(name: str) -> tuple[dict[str, bytes], list[str], str, Any]:
    """{file name: bytes} of everything in the FMU's sources/, and the .c files to compile."""
    module, itf = native_header.interfaces()[name]
    core = f"{module}.c"
    if not (NATIVE / core).is_file():
        raise BuildError(f"no C core for {name}: {NATIVE / core} is missing")
    generated = {f"{name}_vars.h": b"", "model_vars.h": f'#include "{name}_vars.h"\n'.encode()}
    on_disk = {p.name: p for p in NATIVE.iterdir() if p.suffix in (".c", ".h")}
    files, todo = {}, [GLUE, core]
    while todo:
        fname = todo.pop()
        if fname in files:
            continue
        if fname in generated:
            files[fname] = generated[fname]
            continue
        files[fname] = on_disk[fname].read_bytes()
        todo += _local_includes(files[fname].decode(), set(on_disk) | set(generated))
    # The token is the hash of every other byte, so equal sources give one GUID.
    files[f"{name}_vars.h"] = b""
    fixed = [files[f] for f in sorted(files)] + [native_header.render(itf, "").encode()]
    guid = model_description.content_guid(itf, fixed)
    files[f"{name}_vars.h"] = native_header.render(itf, guid).encode()
    return files, [GLUE, core], guid, itf


def hosts_section(platforms: Mapping[str, str]) -> str:
    """The documentation's section on hosts, for the native flavour (HTML)."""
    e = html.escape
    items = {
        "linux64": "<code>binaries/linux64</code>: x86_64, needs only libc and libm of glibc "
                   "2.17 or newer (every Linux distribution still in service)",
        "win64": "<code>binaries/win64</code>: x86_64 Windows, needs only KERNEL32 and the "
                 "Universal CRT (part of Windows 10 and later; Windows 7 and 8.1 need the "
                 "Universal C Runtime update; no MSVC or MinGW runtime)",
        "darwin64": "<code>binaries/darwin64</code>: macOS " + e(platforms.get("darwin64", "")),
    }
    listed = "".join(f"<li>{items[p]}</li>" for p in platforms)
    return f"""<h2 id="hosts">Loading this FMU</h2>
<p>This is the native C twin of the pythonfmu FMU of the same name: same variables, value
references, units, ranges and results (bit for bit on the same machine). It needs no Python
and nothing in the host's environment (no <code>LD_PRELOAD</code>, no <code>PYTHONHOME</code>):
any FMI 2.0 co-simulation host loads it.</p>
<ul>{listed}</ul>
<p>Other platforms: <code>sources/</code> holds the C99 sources (the shared FMI glue, the model core
and the generated <code>*_vars.h</code>); compile the files listed in the modelDescription's
<code>&lt;SourceFiles&gt;</code> with <code>-I sources</code> into a shared library (link libm on
Unix), e.g. with fmpy's <code>fmpy.build.build_platform_binary</code>.</p>
<p>Errors are reported the FMI way: fmi2Error with a logged message naming the variable and its
valid range; resource locations of every FMI 2.0 form are accepted (the model needs no
resources); FMU states can be saved, restored and serialized.</p>
"""


def _describe(name, itf, guid, cfiles):
    root = model_description.build(itf, guid, flavour="native", source_files=cfiles)
    indent(root)
    tree = ElementTree(root)
    with tempfile.TemporaryFile() as fh:
        tree.write(fh, encoding="UTF-8", xml_declaration=True)
        fh.seek(0)
        return fh.read()


class Plan(NamedTuple):
    """What building one native FMU takes: its file, the digest of its inputs,
    why it must be (re)built (None: it is up to date) and its contents."""
    name: str
    target: Path
    digest: str
    damage: str | None
    files: dict[str, bytes]
    cfiles: list[str]
    xml: bytes
    docs: bytes


def platform_labels(tc: "Toolchain") -> dict[str, str]:
    """{platform: what its binary covers} for the documentation's hosts section:
    all a build's documentation takes from its toolchain."""
    darwin = ("x86_64 (macOS 10.13 or newer) and arm64 (macOS 11 or newer) in one universal "
              "file" if tc.lipo else "x86_64 only (macOS 10.13 or newer)")
    return {p: darwin if p == "darwin64" else "" for p in tc.platforms}


class Rendered(NamedTuple):
    """Everything of one native FMU but its binaries: its sources, the .c files
    to compile, its modelDescription and its documentation."""
    files: dict[str, bytes]
    cfiles: list[str]
    xml: bytes
    docs: bytes

    def hashed(self, prefix: bytes = b"") -> str:
        """The sha256 of ``prefix`` (a toolchain's identity) and every part."""
        inputs = hashlib.sha256(prefix)
        for part in [self.xml, self.docs] + [self.files[f] for f in sorted(self.files)] \
                + sorted(self.files):
            inputs.update(part if isinstance(part, bytes) else part.encode())
        return inputs.hexdigest()


def render(name: str, labels: Mapping[str, str]) -> Rendered:
    """Render the FMU's sources, modelDescription and documentation (a few ms)
    for binaries of the platforms ``labels`` names (platform_labels)."""
    files, cfiles, guid, itf = source_files(name)
    xml = _describe(name, itf, guid, cfiles)
    docs = fmu_docs.render(name, hosts_section(labels)).encode()
    return Rendered(files, cfiles, xml, docs)


def content(name: str, labels: Mapping[str, str]) -> str:
    """The digest of the FMU's content but its binaries (render), which no
    toolchain enters: what a prebuilt FMU is checked against (cosim.setup.prebuilt)."""
    return render(name, labels).hashed()


def plan(name: str, force: bool = False, base: str | Path | None = None,
         toolchain: "Toolchain | None" = None) -> Plan:
    """Render and hash everything that goes into the FMU (a few ms): the Plan."""
    tc = toolchain or Toolchain()
    files, cfiles, xml, docs = rendered = render(name, platform_labels(tc))
    digest = rendered.hashed(tc.identity.encode())
    target = fmu_path(name, base)
    damage = "forced" if force else damaged(name, target, digest)
    return Plan(name, target, digest, damage, files, cfiles, xml, docs)


def build(name: str, force: bool = False, base: str | Path | None = None, quiet: bool = False,
          toolchain: "Toolchain | None" = None) -> tuple[Path, bool]:
    """Build one native FMU unless it is up to date; returns (path, rebuilt)."""
    tc = toolchain or Toolchain()
    todo = plan(name, force, base, tc)
    if todo.damage is None:
        return todo.target, False
    build_all([todo], tc, quiet)
    return todo.target, True


def build_many(names: Iterable[str], force: bool = False, base: str | Path | None = None,
               toolchain: "Toolchain | None" = None) -> dict[str, tuple[Path, bool]]:
    """{name: (path, rebuilt)}: build every named FMU that is missing, stale or
    damaged (all with ``force``), their binaries in one pool (build_all)."""
    tc = toolchain or Toolchain()
    plans = [plan(n, force, base, tc) for n in names]
    stale = [todo for todo in plans if todo.damage is not None]
    build_all(stale, tc)
    return {todo.name: (todo.target, todo.damage is not None) for todo in plans}


def _jobs(plans: Sequence[Plan], tc: Toolchain) -> list[tuple[Plan, str, str]]:
    """(plan, platform, zig target) of every binary to compile, in the order
    that keeps a cold zig cache busy: the first FMU on every target (each
    target's first compilation builds that target's C runtime, one long job
    apiece, side by side), then the rest target by target, the quickest
    runtime first, so the workers do not queue behind the one still
    building."""
    slices = [(p, t) for p in tc.platforms for t in tc.platforms[p][0]]
    first = [(plans[0], p, t) for p, t in slices]
    quick_first = sorted(slices, key=lambda pt: RUNTIME_ORDER.index(pt[0]))
    return first + [(todo, p, t) for p, t in quick_first for todo in plans[1:]]


# the platforms by the time zig takes to build their C runtime: darwin64 and win64 link
# -nostdlib (none), linux64 builds glibc 2.17's stubs (several seconds in an empty cache)
RUNTIME_ORDER = ("darwin64", "win64", "linux64")


def build_all(plans: Sequence[Plan], toolchain: "Toolchain | None" = None,
              quiet: bool = False) -> None:
    """Build the FMUs of ``plans``: every binary of every one of them (FMU x
    target) in one pool, then each FMU's zip, written under a temporary name
    and renamed into place. A Meter shows the binaries done (cosim.engine.progress)."""
    if not plans:
        return
    tc = toolchain or Toolchain()
    say = (lambda text: None) if quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    say(f"building {len(plans)} native FMU{'s' if len(plans) > 1 else ''} for "
        f"{', '.join(tc.platforms)}: " + ", ".join(f"{p.name}{why(p.damage or '')}"
                                                   for p in plans))
    for notice in filter(None, (tc.notice, tc.cold_cache_notice())):
        say(f"notice: {notice}")
    with ExitStack() as stack:
        scratch = {}
        for todo in plans:
            make_dir(todo.target.parent)
            scratch[todo.name] = Path(stack.enter_context(
                tempfile.TemporaryDirectory(dir=todo.target.parent)))
            files.mkdir(scratch[todo.name] / "sources")
            for fname, data in todo.files.items():
                files.write_bytes(scratch[todo.name] / "sources" / fname, data)
        jobs = _jobs(plans, tc)
        meter = Meter("native FMUs", len(jobs), "binaries", enabled=not quiet, beat=BEAT)
        parts: dict[tuple[str, str], list[Path]] = {}
        with ThreadPoolExecutor(max_workers=len({t for _, _, t in jobs})) as pool, meter:
            running = {pool.submit(_compile, tc, scratch[job[0].name], *job): job for job in jobs}
            try:
                for done in as_completed(running):
                    todo, platform, _ = running[done]
                    parts.setdefault((todo.name, platform), []).append(done.result())
                    meter.update()
            except BaseException:
                for job in running:   # the queued ones: a failed build stops now
                    job.cancel()
                raise
        for todo in plans:
            _package(todo, tc, scratch[todo.name], parts)


def _compile(tc: Toolchain, scratch: Path, todo: Plan, platform: str, target: str) -> Path:
    """One binary of ``todo`` for ``target``, compiled in ``scratch``."""
    src = scratch / "sources"
    out = scratch / platform / target / f"{todo.name}{PLATFORMS[platform][1]}"
    files.mkdir(out.parent)
    tc.compile(target, [src / f for f in todo.cfiles], src, out, tc.platforms[platform][2])
    return out


def _package(todo: Plan, tc: Toolchain, scratch: Path, parts) -> None:
    """The FMU's zip from its compiled binaries, renamed into place, and its stamp."""
    entries = {"modelDescription.xml": todo.xml}
    for platform, (targets, suffix, _) in tc.platforms.items():
        # the slices in the targets' order (lipo's output follows its inputs)
        slices = sorted(parts[todo.name, platform], key=lambda out: targets.index(out.parent.name))
        binary = tc.merge(platform, todo.name, slices, scratch / platform)
        entries[f"binaries/{platform}/{todo.name}{suffix}"] = binary.read_bytes()
    entries.update((f"sources/{f}", todo.files[f]) for f in sorted(todo.files))
    entries["documentation/index.html"] = todo.docs
    with files.replacing(todo.target) as fh:
        write_zip(fh, entries)
    write_stamp(todo.target, todo.digest)


_TOOLCHAIN: list[Toolchain] = []   # this process's Toolchain


def toolchain() -> Toolchain:
    """The Toolchain, found once per process (reading the package metadata and
    looking for lipo cost more than a short run with native FMUs)."""
    if not _TOOLCHAIN:
        _TOOLCHAIN.append(Toolchain())
    return _TOOLCHAIN[0]


def _checked(target):
    return Path(target).with_suffix(".fmu.checked")


def _stat(path):
    st = os.stat(path)
    return path, st.st_size, st.st_mtime_ns, st.st_ino


def _inputs_seen(tc):
    """The size, time and inode of every file a native build reads (the FMU
    sources, the modules that render its modelDescription and documentation,
    the preset files whose values the documentation lists) and the toolchain:
    what _seen fingerprints."""
    seen = [tc.identity]
    for folder, dirs, names in os.walk(SOURCES):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        seen += [_stat(os.path.join(folder, n)) for n in sorted(names)]
    rendering = [*Path(__file__).parent.glob("*.py"), *PRESET_DIR.glob("*.toml")]
    return seen + [_stat(str(p)) for p in sorted(rendering)]


def _seen(inputs, target):
    """The fingerprint of the inputs, the FMU and its stamp: equal to the one
    recorded after a full check, nothing has changed since. None: one is gone."""
    try:
        files = [_stat(str(target)), _stat(str(Path(target).with_suffix(".fmu.sha256")))]
    except OSError:
        return None
    return hashlib.sha256(repr(inputs + files).encode()).hexdigest()


def _record_checked(target, inputs):
    seen = _seen(inputs, target)
    if seen is None:
        return
    files.write_text(_checked(target), seen + "\n")


def ensure(names: Iterable[str] | None = None,
           base: str | Path | None = None) -> dict[str, Path]:
    """Paths of the named native FMUs (default: all), building any missing or
    stale. The full check (rendering and hashing every input, hashing the FMU:
    about 5 ms an FMU) is skipped while the fingerprint of the files' times
    and sizes (_seen) equals the one recorded after the last check. Without
    ``base``, an installed wheel's prebuilt FMUs (cosim.setup.prebuilt) are
    taken while they match the installed sources: nothing to build, no
    compiler needed."""
    names = list(names or available())
    out: dict[str, Path] = {}
    if base is None:
        out = prebuilt.fmus(names, content)
        names = [n for n in names if n not in out]
        if not names:
            return out
    tc = toolchain()
    try:
        inputs = _inputs_seen(tc)
    except OSError:
        inputs = None
    checked, stale = [], []
    for n in names:
        target = out[n] = fmu_path(n, base)
        try:
            recorded = _checked(target).read_text().strip()
        except OSError:
            recorded = None
        if inputs is None or recorded is None or recorded != _seen(inputs, target):
            todo = plan(n, base=base, toolchain=tc)
            checked.append(target)
            if todo.damage is not None:
                stale.append(todo)
    build_all(stale, tc)   # one pool for all: each target's runtime is built once, early
    if inputs is not None:
        for target in checked:
            _record_checked(target, inputs)
    return out
