"""A sweep through a real Dask scheduler + worker (subprocesses on 127.0.0.1) gives the local table."""

import json
import subprocess
import sys
import time

import pytest

from intentdemo.cli import main
from intentdemo.studies.sweep import TIMING_COLUMNS, read_table

pytest.importorskip("distributed")

CONFIG = """
scenario: bimanual
models: [active, passive, complete]
noise: {sigma: {left: 0.02, right: 0.02}}
plots: false
sweep:
  grid:
    ratio: [0.5, 4.0]
    noise.seed: [0, 1, 2]
"""


@pytest.fixture
def cluster(tmp_path):
    """`dask scheduler` and `dask worker ADDRESS`, as the README starts them; yields the address."""
    dask = [sys.executable, "-m", "dask"]                     # the `dask` command of this Python
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                      "--scheduler-file", str(info), "--idle-timeout", "300s"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not info.is_file() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        procs.append(subprocess.Popen(dask + ["worker", address, "--nworkers", "1", "--nthreads", "1",
                                              "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_sweep_gives_the_same_table_as_the_local_pool(tmp_path, cluster):
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(CONFIG)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "local"), "--workers", "1"]) == 0
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "dask"), "--scheduler", cluster]) == 0
    local, remote = (read_table(tmp_path / d / "sweep.csv") for d in ("local", "dask"))
    assert len(local) == 6 * 3 and all(r["status"] == "ok" for r in remote)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]  # noqa: E731
    assert strip(remote) == strip(local)                       # identical numbers, as text
    assert {r["noise.seed"] for r in remote} == {"0", "1", "2"}
    assert len({r["cost.left"] for r in remote if r["model"] == "active"}) == 6   # points differ
    # the worker builds the Functions at its first point only: ρ is a constant of the demonstration
    built = [float(r["build_time_s"]) for r in remote if r["model"] == "active"]
    assert sum(b > 0 for b in built) == 1, built
