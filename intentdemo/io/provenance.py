"""Where a result came from: the ``provenance`` block of every output JSON (results.json,
comparison.json, sweep points, claims.json).

``config_sha256`` hashes the *resolved* config (file + ``--set`` overrides + defaults, the
``config.yaml`` written beside the results) in canonical form, so two results with the same hash
were computed from the same settings; ``git_commit`` is the checkout's commit when intentdemo runs
from a source checkout (with ``git_dirty`` telling whether it had uncommitted changes), null for an
installed wheel.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import platform
import subprocess
from pathlib import Path

import casadi
import numpy as np

FORMAT_VERSION = 2  # 2: "provenance" replaces format 1's "versions"


def config_sha256(config: dict) -> str:
    """sha256 of a resolved config in canonical JSON (sorted keys, no whitespace)."""
    blob = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def ipopt_version() -> str | None:
    """The version of the Ipopt library bundled with CasADi (its ``GetIpoptVersion``)."""
    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt*")):
        try:
            major, minor, release = ctypes.c_int(), ctypes.c_int(), ctypes.c_int()
            ctypes.CDLL(str(lib)).GetIpoptVersion(ctypes.byref(major), ctypes.byref(minor),
                                                   ctypes.byref(release))
            return f"{major.value}.{minor.value}.{release.value}"
        except (OSError, AttributeError):
            continue
    return None


@functools.lru_cache(maxsize=1)
def git_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the source checkout intentdemo is imported from, or (None, None)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists() or not (root / "pyproject.toml").is_file():
        return None, None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit or None, bool(status.strip())


def provenance(config: dict | None) -> dict:
    """Versions, commit, platform and the resolved config's hash (``config``: its ``to_dict()``)."""
    from .. import __version__
    commit, dirty = git_state()
    return {"format": FORMAT_VERSION, "intentdemo": __version__, "git_commit": commit,
            "git_dirty": dirty,
            "config_sha256": None if config is None else config_sha256(config),
            "casadi": casadi.__version__, "ipopt": ipopt_version(), "numpy": np.__version__,
            "python": platform.python_version(), "platform": platform.platform()}
