"""The processes that run an FMU's code out of this one (``cosim check``'s
probes, ``cross-check --import``'s runs), bounded whatever the FMU does.

- Their stdout and stderr go to files in the check's scratch folder, never to
  pipes: a helper process the FMU forks inherits them, and a file has no
  reader to block (a pipe's reader waits for every holder to close it).
- Each starts a new session (its own process group) and is killed as a group
  once it ends or overruns, helpers that stayed in the group with it.
- ``adopt()`` makes this process the subreaper of its descendants (Linux
  prctl), so a helper that left the group with setsid() is re-parented here
  when its parent dies, and ``reap()`` kills it.
- ``preexec`` caps the address space (RLIMIT_AS) and the size of any file
  the child writes (RLIMIT_FSIZE: an FMU printing in a loop cannot fill the
  disk), writes no core file, and asks for SIGKILL when this process dies
  (PR_SET_PDEATHSIG): nothing outlives the command. A lower limit the user
  set (ulimit) stays.
"""

import ctypes
import os
import signal
import subprocess
import time
from pathlib import Path

from ..engine import files

try:
    import resource
except ImportError:  # not POSIX: the CLI still starts; cosim check needs a linux64 binary
    resource = None  # type: ignore[assignment]

PR_SET_PDEATHSIG, PR_SET_CHILD_SUBREAPER = 1, 36
POLL = 0.05          # seconds between looks at a running child
FILE_SIZE = 1 << 30  # bytes of any one file a child writes (its log included)
LOG_LIMIT = 4 << 20  # bytes of a child's stdout, and of its stderr, that are read back


def _prctl(option, value):
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(option, value, 0, 0, 0)
    except (OSError, AttributeError):     # not Linux: the group kill still bounds it
        return -1


def _lower(kind, value):
    """Set the limit ``kind`` to ``value`` or below: a lower one the user set
    stays, as only root may raise a hard limit."""
    soft, hard = resource.getrlimit(kind)
    hard = value if hard == resource.RLIM_INFINITY else min(value, hard)
    soft = hard if soft == resource.RLIM_INFINITY else min(soft, hard)
    resource.setrlimit(kind, (soft, hard))


def preexec(memory=None):
    """The function a child runs before exec: the address-space cap (bytes, or
    None for none), the file-size cap, no core file and death with this
    process. (It runs between fork and exec: it imports nothing.)"""
    def limit():
        _prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        _lower(resource.RLIMIT_FSIZE, FILE_SIZE)
        _lower(resource.RLIMIT_CORE, 0)
        if memory:
            _lower(resource.RLIMIT_AS, memory)
    return limit


_ADOPTING: list[bool] = []   # [True] once adopt() took this process's orphans


def adopt():
    """Become the subreaper of every process this one starts (idempotent):
    for a command that starts no other processes of its own (cosim check)."""
    if not _ADOPTING and _prctl(PR_SET_CHILD_SUBREAPER, 1) == 0:
        _ADOPTING.append(True)


def _children():
    """PIDs whose parent is this process, from /proc (Linux; empty elsewhere)."""
    me, found = os.getpid(), []
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return found
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        # "pid (comm) state ppid ...": comm may hold spaces and parentheses
        fields = stat[stat.rfind(")") + 2:].split()
        if len(fields) > 1 and int(fields[1]) == me:
            found.append(pid)
    return found


def reap(keep=()):
    """Kill and collect the adopted orphans (every child process but ``keep``):
    the helpers an FMU left behind. Returns how many; nothing without adopt()
    (then every child of this process is someone else's)."""
    killed = 0
    if not _ADOPTING:
        return killed
    for pid in _children():
        if pid in keep:
            continue
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            killed += 1
        except (ProcessLookupError, ChildProcessError):
            pass
    return killed


def kill_group(pgid):
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


class Child:
    """One bounded process: ``argv`` with stdout and stderr in files under
    ``folder`` (``name``.out, ``name``.err), its own session, ``memory`` bytes
    of address space at most; ``pass_fds``: descriptors it inherits (its
    report channel)."""

    def __init__(self, argv, folder, name, env=None, memory=None, pass_fds=()):
        folder = Path(folder)
        self.out_path, self.err_path = folder / f"{name}.out", folder / f"{name}.err"
        with files.scratch_open(self.out_path) as out, files.scratch_open(self.err_path) as err:
            self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out,
                                         stderr=err, env=env, start_new_session=True,
                                         pass_fds=pass_fds, preexec_fn=preexec(memory))
        self.started = time.monotonic()

    def poll(self, wait=POLL):
        """The exit code, or None while it runs (after waiting ``wait`` s)."""
        try:
            return self.proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        """Kill its group (helpers that stayed in it too) and collect it."""
        kill_group(self.proc.pid)
        self.proc.kill()
        self.proc.wait()

    def end(self, limit=LOG_LIMIT):
        """After it exited or was killed: its group's stragglers killed, and
        the first ``limit`` bytes (-1: all) of what it printed (stdout, stderr)."""
        kill_group(self.proc.pid)
        printed = []
        for path in (self.out_path, self.err_path):
            with open(path, "rb") as fh:
                printed.append(fh.read(limit))
        return tuple(printed)


def run(argv, folder, name, timeout, env=None, memory=None):
    """(returncode or None after ``timeout`` s, stdout, stderr) of a bounded
    process: what subprocess.run(capture_output=True) gives, without waiting
    on a pipe a helper holds or past the limit."""
    child = Child(argv, folder, name, env=env, memory=memory)
    try:
        code = child.poll(timeout)
        if code is None:
            child.kill()
        # all of it (FILE_SIZE bounds it): the C host's rows are its stdout
        return (code, *(data.decode("utf-8", "replace") for data in child.end(limit=-1)))
    finally:
        if child.proc.returncode is None:
            child.kill()
