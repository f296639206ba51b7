"""The disk cache of compiled C: compiler runs that land atomically, locked across processes,
waited for or run in the background.

A :class:`Job` is one compiler run, a C source (or object files to link) into a target file of
the cache (``$INTENTDEMO_CACHE``, default ``~/.cache/intentdemo``). :func:`run_jobs` runs the
jobs whose target is missing, each in its own compiler process (in parallel), and returns
when every target exists:

* **Atomic.** The compiler writes into ``tmp/`` of the cache and a shell renames the file into
  place when it succeeded: a reader sees no file or the whole file. The rename is the shell's,
  not this process's, so a compile this process started lands even if the process ends first
  (a command that exits, a pool worker that is shut down): no compiler work is thrown away.
* **Locked across processes.** A target is compiled under an exclusive ``flock`` of
  ``locks/<target>.lock``, held by the compiling shell until it is done (inherited, so it
  outlives this process too). A second process (a Dask or pool worker, another command) that
  needs a target being compiled waits until the file appears (polling the lock), instead of
  compiling the same source at the same time; if the first compile died without its file, the
  waiter compiles it. A forked child closes its copies of the parent's lock descriptors.

:func:`in_background` queues a task (such as a library's :func:`run_jobs`) on one daemon thread
of this process and returns a Future; a process never waits for it at exit.
"""

from __future__ import annotations

import fcntl
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

from .errors import SolverError


class Job(NamedTuple):
    """One compiler run: ``source`` (C text; None: only ``inputs``, e.g. objects to link) with
    ``flags`` into ``target``."""

    name: str
    source: str | None
    target: Path
    flags: tuple
    inputs: tuple = ()


def cache_dir() -> Path:
    """``$INTENTDEMO_CACHE``, default ``~/.cache/intentdemo``."""
    return Path(os.environ.get("INTENTDEMO_CACHE", Path.home() / ".cache" / "intentdemo"))


def compiler() -> str:
    """The C compiler: ``$CC``, default gcc."""
    return os.environ.get("CC", "gcc")


def compiler_available() -> bool:
    """Whether the C compiler (``$CC``, default gcc) is on PATH."""
    return shutil.which(compiler()) is not None


#: The shell of a job: run the compiler into a temporary file (its messages into another: a pipe
#: to this process could break when it exits), rename it into place when it succeeded, remove
#: the temporary files (the messages only on success), exit with the compiler's status.
_LAND = ('o=$1; t=$2; s=$3; e=$4; shift 4; "$@" 2>"$e" && mv -f "$o" "$t"; r=$?; rm -f "$o"; '
         '[ -z "$s" ] || rm -f "$s"; [ $r -ne 0 ] || rm -f "$e"; exit $r')


def run_jobs(jobs: Sequence[Job]) -> None:
    """Make every job's target (in parallel, one compiler process each), compiling only those
    neither in the cache nor being compiled by another process (whose result it waits for).
    Raises a SolverError with the compiler's message when a compile fails."""
    missing = [job for job in jobs if not job.target.is_file()]
    if not missing:
        return
    if not compiler_available():
        raise SolverError(f"jit=True needs a C compiler: '{compiler()}' is not on PATH (set $CC, "
                          "or use the default jit=False, which needs none)")
    mine, theirs = [], []
    for job in missing:
        fd = _lock(job.target)
        if fd is None:
            theirs.append(job)
        elif job.target.is_file():            # finished by another process meanwhile
            _release(fd)
        else:
            mine.append((job, fd))
    try:
        running = [(job, _start(job, fd)) for job, fd in mine]
        for job, proc in running:
            _finish(job, proc)
    finally:
        for _, fd in mine:
            _release(fd)
    for job in theirs:                  # being compiled elsewhere: wait for it, else compile it
        while not job.target.is_file():
            fd = _lock(job.target)
            if fd is None:
                time.sleep(POLL_SECONDS)
                continue
            try:
                if not job.target.is_file():
                    _finish(job, _start(job, fd))
            finally:
                _release(fd)


#: how often a process waiting for another's compile looks for its file
POLL_SECONDS = 0.05
_held: set[int] = set()                 # lock descriptors this process holds


def _lock(target: Path) -> int | None:
    """An open descriptor holding the exclusive lock of ``target``, or None if another
    process (or thread) holds it."""
    folder = cache_dir() / "locks"
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / f"{target.name}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    _held.add(fd)
    return fd


def _release(fd: int) -> None:
    _held.discard(fd)
    os.close(fd)


def _close_inherited() -> None:
    """In a forked child: close the copies of the parent's lock descriptors (the parent
    keeps its locks; the child must not hold them for its whole life)."""
    for fd in list(_held):
        os.close(fd)
    _held.clear()


os.register_at_fork(after_in_child=_close_inherited)


def _start(job: Job, lock: int) -> subprocess.Popen:
    """The job's compiler in a shell that lands its file (:data:`_LAND`) and holds ``lock``."""
    tmp = cache_dir() / "tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    source = ""
    if job.source is not None:
        fd, source = tempfile.mkstemp(prefix=f"{job.name}_", suffix=".c", dir=tmp)
        with os.fdopen(fd, "w") as f:
            f.write(job.source)
    out, messages = (_temporary(tmp, job.name, suffix) for suffix in (job.target.suffix, ".err"))
    command = [compiler(), *job.flags, *([source] if source else []), *map(str, job.inputs),
               "-o", out, "-lm"]
    proc = subprocess.Popen(["sh", "-c", _LAND, "sh", out, str(job.target), source, messages,
                             *command], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            pass_fds=(lock,))
    proc.messages = Path(messages)
    return proc


def _temporary(folder: Path, name: str, suffix: str) -> str:
    fd, path = tempfile.mkstemp(prefix=f"{name}_", suffix=suffix, dir=folder)
    os.close(fd)
    return path


def _finish(job: Job, proc: subprocess.Popen) -> None:
    proc.wait()
    if proc.returncode != 0 or not job.target.is_file():
        try:
            err = proc.messages.read_text(errors="replace")
        except OSError:
            err = ""
        proc.messages.unlink(missing_ok=True)
        raise SolverError(f"compiling {job.name} with {compiler()} failed:\n{err[-2000:]}")


# -- the background thread ---------------------------------------------------------------------------
_tasks: queue.SimpleQueue = queue.SimpleQueue()
_requested: dict[str, Future] = {}
_requested_lock = threading.Lock()
_worker: list[threading.Thread] = []


def in_background(key: str, task: Callable[[], object]) -> Future:
    """``task()`` on this process's background thread (one task at a time, in the order
    queued; a task queued again under the same ``key`` is not run twice): its Future. The
    thread is a daemon: the process never waits for it at exit."""
    with _requested_lock:
        future = _requested.get(key)
        if future is None:
            future = _requested[key] = Future()
            _tasks.put((task, future))
            if not _worker or not _worker[0].is_alive():
                _worker[:] = [threading.Thread(target=_serve, name="intentdemo-compile",
                                               daemon=True)]
                _worker[0].start()
    return future


def _serve() -> None:
    while True:
        task, future = _tasks.get()
        try:
            future.set_result(task())
        except BaseException as exc:  # noqa: BLE001 — the caller sees it through the Future
            future.set_exception(exc)


def forget_background() -> None:
    """Forget finished background tasks (so that a task of the same key runs again, e.g. into
    another cache folder)."""
    with _requested_lock:
        for key in [k for k, f in _requested.items() if f.done()]:
            del _requested[key]
