"""Output folders written atomically: a run never leaves anything that looks like a finished run.

A command writes into a temporary folder beside ``--out`` (``.<name>.partial-XXXX``, same file
system) and renames it to ``--out`` only when it is complete; an interrupted run, a full disk or
any other error removes it, so ``--out`` keeps its previous content. An existing ``--out`` is
replaced as a whole, if it holds only files intentdemo writes (:data:`OWN_FILES`); any other
folder is refused. While a command writes, it holds a lock (``.<name>.lock`` beside ``--out``,
removed when it ends), so a second command into the same folder stops at once with a clear
error instead of mixing files. Resumable folders (sweeps) are locked the same way but written in place.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
import tempfile
from fnmatch import fnmatch
from pathlib import Path

from .errors import ConfigError, IntentDemoError

OWN_FILES = ("config.yaml", "results.json", "results.npz", "comparison.json", "fit.json",
             "error.txt", "*.png", "*.pdf", "*.svg", "*.gif")


def _usable_parent(out: Path) -> Path:
    """``out``'s parent, created if missing; ConfigError if ``out`` is or lies under a file."""
    if out.name in ("", ".", ".."):
        raise ConfigError(f"--out {out}: name the output folder itself (e.g. runs/x), not {out}")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: is a file, not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        under = next(p for p in [out, *out.parents] if p.exists() and not p.is_dir())
        raise ConfigError(f"--out {out}: {under} is a file, not a folder") from None
    except OSError as exc:
        raise IntentDemoError(f"--out {out}: cannot create its parent folder: {exc.strerror}") from None
    return out.parent


@contextlib.contextmanager
def locked(out: Path):
    """Hold the lock of output folder ``out`` for the block (IntentDemoError if another
    intentdemo command holds it). The lock is released when the process ends, however it ends;
    the lock file is removed when the block ends (a process killed outright leaves it, empty
    and harmless: the next command takes it over)."""
    parent = _usable_parent(out)
    path = parent / f".{out.name}.lock"
    while True:
        try:
            handle = open(path, "a")
        except OSError as exc:
            raise IntentDemoError(f"--out {out}: cannot create a lock file beside it: {exc.strerror}") from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise IntentDemoError(f"--out {out}: another intentdemo command is writing this folder; "
                                  "wait for it to finish or choose another --out") from None
        if _same_file(handle, path):    # not a file the previous holder removed meanwhile
            break
        handle.close()
    try:
        yield
    finally:
        path.unlink(missing_ok=True)    # while locked: a waiting command then locks a new file
        handle.close()


def _same_file(handle, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(handle.fileno()), os.stat(path))
    except FileNotFoundError:
        return False


def _check_replaceable(out: Path) -> None:
    if not out.is_dir():
        return
    foreign = [p.name for p in out.iterdir() if not any(fnmatch(p.name, f) for f in OWN_FILES)
               or not p.is_file()]
    if foreign:
        raise ConfigError(f"--out {out}: the folder exists and holds '{foreign[0]}', which "
                          "intentdemo does not write; choose another --out or empty it")


@contextlib.contextmanager
def atomic_folder(out: Path):
    """Yield a temporary folder; when the block ends normally, it replaces ``out`` as a whole.

    When the block raises (an error, Ctrl-C), the temporary folder is removed and ``out`` is left
    as it was. An OSError while writing (a full disk, permissions) becomes one IntentDemoError
    naming the path as it would be in ``out``.
    """
    out = Path(out)
    with locked(out):
        _check_replaceable(out)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
        except OSError as exc:
            raise IntentDemoError(f"--out {out}: cannot create a folder beside it: "
                                  f"{exc.strerror}") from None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)                  # mkdtemp's 0700 → an ordinary folder
        try:
            yield tmp
            _replace(tmp, out)
        except OSError as exc:
            raise _write_error(exc, tmp, out) from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def _replace(tmp: Path, out: Path) -> None:
    """Move ``tmp`` to ``out``; an existing ``out`` is first moved aside, then removed."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        os.rename(out, old / out.name)
    os.rename(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _write_error(exc: OSError, tmp: Path, out: Path) -> IntentDemoError:
    where = exc.filename and str(exc.filename).replace(str(tmp), str(out), 1)
    reason = "no space left on the device" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
    return IntentDemoError(f"cannot write {where or out}: {reason} (nothing was written to {out})")


def write_text(path: Path, text: str) -> None:
    """Write a text file atomically (a half-written file never looks like a result)."""
    write_file(path, lambda handle: handle.write(text))


def write_file(path: Path, write, *, binary: bool = False) -> None:
    """Write ``path`` atomically: ``write(handle)`` fills a temporary file beside it, renamed to
    ``path`` when complete; an OSError names ``path``."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with tmp.open("wb" if binary else "w") as handle:
            write(handle)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
