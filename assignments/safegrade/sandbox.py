"""Start a student's notebook in a sandbox and talk to it (data only, with deadlines).

Three kinds, the best one the machine allows (``kind="auto"``):

``bwrap``
    Debian's bubblewrap: new PID, network, IPC and UTS namespaces (no network, only
    its own processes visible), a root file system made of read-only binds of the
    system, the Python installation, the venv and the ``aisac_teach`` package only
    (no repository, no tests, no instructor folders), a size-capped tmpfs as
    ``/tmp`` holding the copy of the notebook, ``--die-with-parent``. Started by
    root, the student's code runs as a fresh user id that owns nothing; started by
    another user, inside a user namespace.
``unshare``
    util-linux ``unshare``: PID and network namespaces (and a fresh user id when
    root) but NO file-system isolation: the student's code can read every file the
    grading user id can read (the masters with their tests and solutions included).
``rlimit``
    resource limits and killing by session (and by user id when root) only.

Every kind applies the same limits (:class:`Limits`): CPU time, address space,
process count, file size, open files, and a wall-time budget (the time the grader
spends waiting for the notebook's process) after which the whole tree is killed.
The grader never waits for a pipe without a deadline.
"""

from __future__ import annotations

import os
import random
import resource
import secrets
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from . import wire

KINDS = ("auto", "bwrap", "unshare", "rlimit")
HERE = Path(__file__).resolve().parent
RUNNER = HERE / "runner.py"
_SANDBOX_ROOT = "/opt/safegrade"  # where the runner and aisac_teach appear inside a bwrap sandbox
_WORK = "/tmp/work"


class SandboxUnavailable(RuntimeError):
    """The requested sandbox kind does not work on this machine."""


class SandboxGone(RuntimeError):
    """The student's process is no longer there (timed out, crashed or killed)."""


@dataclass
class Limits:
    """Limits of one submission's sandbox."""

    wall_s: float = 300.0  # waiting for the notebook's process: executing it plus answering all tests' calls
    cpu_s: float | None = None  # per process; default: 2 wall_s + 1 (_preexec says why)
    memory_mb: int = 2048  # address space per process (RLIMIT_AS)
    max_procs: int = 64  # processes and threads of the student's user id (RLIMIT_NPROC)
    file_mb: int = 64  # largest file the student may write (RLIMIT_FSIZE)
    tmpfs_mb: int = 256  # size of the sandbox's /tmp (bwrap)
    log_bytes: int = 1 << 20  # kept of the notebook's output

    def __post_init__(self):
        for name, lo, hi in (("wall_s", 1.0, 86400.0), ("memory_mb", 256, 1 << 20), ("max_procs", 4, 100_000),
                             ("file_mb", 1, 1 << 20), ("tmpfs_mb", 16, 1 << 20), ("log_bytes", 0, 1 << 30)):
            v = getattr(self, name)
            if not lo <= v <= hi:  # (NaN fails too)
                raise ValueError(f"Limits.{name} must be in [{lo:g}, {hi:g}], got {v!r}")
        if self.cpu_s is not None and not 1.0 <= self.cpu_s <= 86400.0:
            raise ValueError(f"Limits.cpu_s must be in [1, 86400] (or None for 2 wall_s + 1), got {self.cpu_s!r}")


WARNINGS = {
    "unshare": "WARNING: bubblewrap (bwrap) is not usable here; submissions run with PID and network namespaces "
               "but NO file-system isolation: a submission can read every file the grading user can read, the "
               "masters (tests, solutions) included. Install Debian's bubblewrap.",
    "rlimit": "WARNING: neither bubblewrap nor unshare is usable here; submissions run with resource limits only: "
              "a submission can read files, use the network and signal the grader's processes. "
              "Install Debian's bubblewrap.",
}


def _python_paths() -> list[str]:
    """Directories the venv's interpreter needs (outside /usr): base installation and venv."""
    out = []
    for p in (sys.base_prefix, sys.prefix, str(Path(sys.executable).resolve().parent.parent)):
        p = os.path.realpath(p)
        if not p.startswith("/usr/") and p not in out:
            out.append(p)
    return out


def _interpreter() -> str:
    """The grader's interpreter by a path that exists inside the sandbox, which binds only real paths.

    Its folder resolved, its name kept: a venv reached through a symlink (``/tmp/clone/.venv ->
    /work/env``) is bound at ``/work/env``, where ``/tmp/clone`` is missing.  The name itself stays
    unresolved, since a venv's ``python`` is a symlink to the base interpreter, and Python finds its
    venv (``pyvenv.cfg``) from the path it was started by.
    """
    return os.path.join(os.path.realpath(os.path.dirname(sys.executable)), os.path.basename(sys.executable))


def _package_dir() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("aisac_teach")
    if spec is None or not spec.origin:
        raise SandboxUnavailable("aisac_teach is not importable by the grader")
    return Path(spec.origin).resolve().parent


def _ancestors_dirs(path: str, done: set) -> list[str]:
    """``--perms 0755 --dir`` for every ancestor of ``path`` (bwrap would create them 0700)."""
    args, parts = [], Path(path).parts[1:-1]
    for i in range(len(parts)):
        d = "/" + "/".join(parts[: i + 1])
        if d not in done:
            done.add(d)
            args += ["--perms", "0755", "--dir", d]
    return args


def bwrap_argv(limits: Limits, binds: list[tuple[str, str]], env: dict, as_root: bool,
               work_files: tuple = ()) -> list[str]:
    """The bubblewrap command line (without the command); ``work_files``: (host file, name) bound into the work dir."""
    a = ["bwrap", "--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts", "--unshare-cgroup-try",
         "--die-with-parent", "--new-session", "--hostname", "sandbox"]
    if as_root:  # the runner drops to a fresh uid itself; it needs these two capabilities for that only
        a += ["--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID"]
    else:
        a += ["--unshare-user"]
    a += ["--ro-bind", "/usr", "/usr"]
    for top in ("/bin", "/sbin", "/lib", "/lib32", "/lib64"):
        if os.path.islink(top):
            a += ["--symlink", os.readlink(top), top]
        elif os.path.isdir(top):
            a += ["--ro-bind", top, top]
    for f in ("/etc/ld.so.cache", "/etc/localtime", "/etc/nsswitch.conf"):
        if os.path.exists(f):
            a += ["--ro-bind", f, f]
    a += ["--proc", "/proc", "--dev", "/dev",
          "--size", str(limits.tmpfs_mb << 20), "--perms", "1777", "--tmpfs", "/tmp",
          "--perms", "0777", "--dir", _WORK]
    # the binds after the tmpfs, or it would hide those under /tmp (a venv or a clone there: the
    # interpreter was then missing and the probe found bwrap unusable)
    done = {"/usr", "/etc", "/tmp", _WORK}
    for src, dest in binds:
        a += _ancestors_dirs(dest, done) + ["--ro-bind", src, dest]
    for src, name in work_files:  # after the tmpfs, or it would hide them
        a += ["--ro-bind", src, f"{_WORK}/{name}"]
    a += ["--clearenv"]
    for k, v in env.items():
        a += ["--setenv", k, v]
    return a + ["--chdir", _WORK]


def _sandbox_env(token: str, home: str) -> dict:
    venv_bin = os.path.join(os.path.realpath(sys.prefix), "bin")
    return {
        "PATH": f"{venv_bin}:/usr/local/bin:/usr/bin:/bin", "HOME": home, "USER": "student", "LOGNAME": "student",
        "LANG": "C.UTF-8", "MPLBACKEND": "Agg", "MPLCONFIGDIR": "/tmp/.mpl", "IPYTHONDIR": "/tmp/.ipython",
        "XDG_CACHE_HOME": "/tmp/.cache", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1", "PYTHONUNBUFFERED": "1", "SAFEGRADE_TOKEN": token,
        # a label of the grading run (e.g. a CI job's), to find its processes: none may outlive the run
        "SAFEGRADE_TAG": os.environ.get("SAFEGRADE_TAG", ""),
    }


def _others_can_read(path) -> bool:
    """Every ancestor of ``path`` searchable and ``path`` readable by any user (a dropped uid needs that)."""
    p = Path(os.path.realpath(path))
    for d in [p, *p.parents]:
        try:
            mode = d.stat().st_mode
        except OSError:
            return False
        if not mode & 0o001 or (d == p and not mode & 0o004):
            return False
    return True


def fallback_runs_as_root(kind: str) -> bool:
    """True if a ``kind`` session started by root cannot drop to a fresh uid (Python or the package unreadable)."""
    if kind == "bwrap" or os.geteuid() != 0:
        return False
    return not all(_others_can_read(p) for p in [*_python_paths(), _package_dir(), HERE])


def _fresh_uid() -> int:
    """A user id no process on this machine has (and no file should have)."""
    used = set()
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/status") as f:
                    for line in f:
                        if line.startswith("Uid:"):
                            used.update(int(x) for x in line.split()[1:])
                            break
            except OSError:
                pass
    while True:
        uid = random.randrange(2_000_000_000, 2_100_000_000)
        if uid not in used:
            return uid


def _count_procs_of(uid: int) -> int:
    """Processes and threads (what RLIMIT_NPROC counts) of ``uid`` now."""
    n = 0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/status") as f:
                fields = dict(line.split(":", 1) for line in f if ":" in line)
            if int(fields["Uid"].split()[0]) == uid:
                n += int(fields["Threads"])
        except (OSError, ValueError, KeyError):
            pass
    return n


def kill_uid(uid: int) -> None:
    """SIGKILL every process of ``uid`` (root only): a child drops to ``uid`` and calls kill(-1)."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - child
        try:
            os.setgroups([])
            os.setgid(uid)
            os.setuid(uid)
            os.kill(-1, signal.SIGKILL)
        except BaseException:
            pass
        os._exit(0)
    os.waitpid(pid, 0)


_PROBED: dict[str, str | None] = {}


def probe(kind: str) -> str | None:
    """None if ``kind`` works here, else the reason it does not."""
    if kind in _PROBED:
        return _PROBED[kind]
    reason = None
    try:
        if kind == "bwrap":
            if shutil.which("bwrap") is None:
                reason = "bwrap is not installed (Debian package bubblewrap)"
            else:
                binds = [(p, p) for p in _python_paths()]
                argv = bwrap_argv(Limits(), binds, {"PATH": "/usr/bin:/bin"}, os.geteuid() == 0)
                r = subprocess.run(argv + [_interpreter(), "-c", "print(42)"], capture_output=True, text=True,
                                   timeout=30)
                if r.returncode != 0 or r.stdout.strip() != "42":
                    reason = f"bwrap failed: {(r.stderr or r.stdout).strip()[:300]}"
        elif kind == "unshare":
            if shutil.which("unshare") is None:
                reason = "unshare is not installed (util-linux)"
            else:
                r = subprocess.run(_unshare_prefix() + ["true"], capture_output=True, text=True, timeout=30)
                if r.returncode != 0:
                    reason = f"unshare failed: {r.stderr.strip()[:300]}"
        elif kind != "rlimit":
            raise ValueError(f"sandbox kind must be one of {', '.join(KINDS)}, got {kind!r}")
    except (OSError, subprocess.SubprocessError) as exc:
        reason = f"{type(exc).__name__}: {exc}"
    _PROBED[kind] = reason
    return reason


def _unshare_prefix() -> list[str]:
    a = ["unshare", "--pid", "--net", "--ipc", "--uts", "--fork", "--kill-child", "--mount-proc"]
    return a if os.geteuid() == 0 else a[:1] + ["--user", "--map-root-user"] + a[1:]


def choose(kind: str = "auto") -> tuple[str, str | None]:
    """(the kind to use, a warning to print or None). ``SandboxUnavailable`` if an explicit kind fails."""
    if kind not in KINDS:
        raise ValueError(f"sandbox kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if kind != "auto":
        reason = probe(kind)
        if reason:
            raise SandboxUnavailable(f"sandbox {kind!r} does not work here: {reason}")
        return kind, WARNINGS.get(kind)
    for k in ("bwrap", "unshare"):
        reason = probe(k)
        if reason is None:
            return k, WARNINGS.get(k)
        why = reason
    return "rlimit", WARNINGS["rlimit"] + f" (bwrap: {probe('bwrap')}; unshare: {why})"


class Session:
    """One submission's sandboxed process: started at construction, ended by :meth:`close`."""

    def __init__(self, notebook: Path, kind: str, limits: Limits, nb_name: str = "submission.ipynb",
                 tmp_parent: Path | None = None):
        self.kind, self.limits = kind, limits
        self.token = secrets.token_hex(8)
        self.started = time.monotonic()
        # the student's time budget: spent while the grader waits for the notebook's process (executing the
        # notebook, answering the tests' calls), not while the grader computes its own references
        self.waited = 0.0
        self.state = "running"  # running | timed out | ended
        self.stopped = False  # ended by a signal (a limit, or killed)
        self.reason = ""
        self.tmp = Path(tempfile.mkdtemp(prefix="safegrade-", dir=tmp_parent))
        os.chmod(self.tmp, 0o755)
        copy = self.tmp / nb_name
        shutil.copyfile(notebook, copy)
        os.chmod(copy, 0o644)
        as_root = os.geteuid() == 0
        # a fresh uid needs to read Python and the package: inside bwrap the binds make them reachable; in the
        # fallbacks they must be readable by any user (a Python under /root is not)
        self.uid = None
        self.note = ""
        if as_root:
            if fallback_runs_as_root(kind):
                self.note = "runs as root: Python or the package is not readable by another user id"
            else:
                self.uid = _fresh_uid()
        uid_args = ["--uid", str(self.uid)] if self.uid is not None else []
        # RLIMIT_NPROC counts per user id: exact for a fresh uid; for the grading user, what it runs now plus
        # the allowance (counted here, not in the forked child, where walking /proc is not safe with threads)
        self._nproc = limits.max_procs if self.uid is not None else _count_procs_of(os.getuid()) + limits.max_procs
        if kind == "bwrap":
            pkg = _package_dir()
            binds = [(p, p) for p in _python_paths()]
            binds += [(str(pkg), f"{_SANDBOX_ROOT}/aisac_teach"), (str(HERE), f"{_SANDBOX_ROOT}/safegrade")]
            env = _sandbox_env(self.token, _WORK) | {"PYTHONPATH": _SANDBOX_ROOT}
            argv = bwrap_argv(limits, binds, env, as_root, ((str(copy), nb_name),)) + [
                _interpreter(), "-s", "-B", f"{_SANDBOX_ROOT}/safegrade/runner.py", f"{_WORK}/{nb_name}", *uid_args]
            cwd, popen_env = None, None
        else:
            work = self.tmp / "work"
            work.mkdir()
            os.chmod(work, 0o777)
            (work / nb_name).write_bytes(copy.read_bytes())
            env = _sandbox_env(self.token, str(work)) | {"PYTHONPATH": str(_package_dir().parent),
                                                        "MPLCONFIGDIR": str(work / ".mpl"),
                                                        "IPYTHONDIR": str(work / ".ipython"),
                                                        "XDG_CACHE_HOME": str(work / ".cache")}
            prefix = _unshare_prefix() if kind == "unshare" else []
            argv = prefix + [sys.executable, "-s", "-B", str(RUNNER), str(work / nb_name), *uid_args]
            cwd, popen_env = str(work), env
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True, preexec_fn=self._preexec, cwd=cwd, env=popen_env,
                                     close_fds=True)
        self._in, self._out = self.proc.stdin.fileno(), self.proc.stdout.fileno()
        os.set_blocking(self._in, False)
        self._log = bytearray()
        self._log_dropped = 0
        self._stop = threading.Event()
        self._drain = threading.Thread(target=self._drain_log, daemon=True)
        self._drain.start()

    # -- limits, applied in the child before exec (inherited by everything it starts) --
    def _preexec(self):  # pragma: no cover - runs in the child
        lim = self.limits
        # A backstop that must not end a notebook before the wall budget does: the grader's own
        # reference computations (the master's context) run beside the notebook and are not charged
        # to the budget, so a looping notebook spent wall_s + 1 s of CPU time before the budget ran
        # out (a3_trajectories on a slow machine: "stopped by SIGXCPU", not "timed out"). Twice the
        # budget leaves the grader as long again.
        cpu = int(lim.cpu_s) + 1 if lim.cpu_s else 2 * int(lim.wall_s) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        mem = lim.memory_mb << 20
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        fsz = lim.file_mb << 20
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsz, fsz))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))
        resource.setrlimit(resource.RLIMIT_NPROC, (self._nproc, self._nproc))

    def _drain_log(self):
        fd = self.proc.stderr.fileno()
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([fd], [], [], 0.2)
                if not r:
                    continue
                chunk = os.read(fd, 65536)
            except (OSError, ValueError):
                return
            if not chunk:
                return
            room = self.limits.log_bytes - len(self._log)
            self._log += chunk[: max(room, 0)]
            self._log_dropped += max(len(chunk) - max(room, 0), 0)

    @property
    def log(self) -> str:
        text = self._log.decode("utf-8", "replace")
        if self._log_dropped:
            text += f"\n[... {self._log_dropped} more bytes of output dropped]"
        return text

    # -- protocol --
    def _fail(self, exc: Exception):
        if isinstance(exc, wire.Timeout):
            self.state, self.reason = "timed out", f"timed out after {self.limits.wall_s:g} s"
        elif self.state == "running":
            self.state = "ended"
            rc = self.proc.poll()
            if rc is None:
                try:
                    rc = self.proc.wait(timeout=2)
                except subprocess.TimeoutExpired:
                    rc = None
            self.reason = _describe_exit(rc, exc)
            self.stopped = self.reason.startswith("the notebook's process was stopped")
        self.kill()
        raise SandboxGone(self.reason) from None

    @property
    def left_s(self) -> float:
        return self.limits.wall_s - self.waited

    def _timed(self, fn, *args):
        t0 = time.monotonic()
        try:
            return fn(*args, t0 + self.left_s)
        finally:
            self.waited += time.monotonic() - t0

    def receive(self):
        if self.state != "running":
            raise SandboxGone(self.reason)
        try:
            frame = self._timed(wire.read_frame, self._out)
            return wire.decode(frame, make_fn=self.make_fn)
        except (wire.Timeout, wire.Closed, wire.WireError) as exc:
            self._fail(exc)

    def request(self, msg: dict, fn_name_of=None):
        if self.state != "running":
            raise SandboxGone(self.reason)
        payload = wire.encode(msg, fn_name_of=fn_name_of)  # WireError here: the test sent something not data
        try:
            self._timed(wire.write_frame, self._in, payload)
        except (wire.Timeout, wire.Closed) as exc:
            self._fail(exc)
        return self.receive()

    make_fn = None  # set by the grader: how a student function named in a reply is represented

    def abandon(self, reason: str):
        """End the sandbox because of the grader's side (e.g. a test ran too long): later calls fail with ``reason``."""
        if self.state == "running":
            self.state, self.reason = "timed out", reason
        self.kill()

    # -- ending --
    def kill(self):
        """End the whole tree now: the session (process group), the PID namespace, the fresh uid."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if self.uid is not None:
            kill_uid(self.uid)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass

    def close(self):
        if self.state == "running" and self.proc.poll() is None:
            try:
                wire.write_frame(self._in, wire.encode({"op": "bye"}), time.monotonic() + 0.5)
            except (wire.Timeout, wire.Closed):
                pass
        self.kill()
        if self.state == "running":
            self.state = "ended"
        self._stop.set()
        self._drain.join(timeout=2)
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                f.close()
            except OSError:
                pass
        shutil.rmtree(self.tmp, ignore_errors=True)


def _describe_exit(rc, exc) -> str:
    if isinstance(exc, wire.WireError):
        return f"sent a message that is not data ({exc})"
    if rc is None:
        return "stopped answering"
    if rc < 0:
        sig = -rc
    elif rc > 128:
        sig = rc - 128  # bwrap reports the child's signal as 128 + n
    else:
        return f"the notebook's process exited with status {rc}"
    name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else str(sig)
    why = {"SIGXCPU": "CPU time limit", "SIGKILL": "killed (memory, CPU or process limit, or by itself)",
           "SIGXFSZ": "file size limit", "SIGSEGV": "segmentation fault"}.get(name, "")
    return f"the notebook's process was stopped by {name}" + (f" ({why})" if why else "")
