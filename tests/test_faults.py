"""Faults, with real processes and signals: Ctrl-C and SIGTERM, a full disk, concurrent runs into
one folder, existing and impossible --out folders, failing plots, killed sweeps, corrupt point
files, and Dask schedulers and workers that are unreachable or lost. Each case asserts the exit
code, words of the message, no traceback, and that nothing half-written is left."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from intentdemo.cli import main
from intentdemo.io.sweep_table import read_table

from conftest import BROKEN_GAME, TINY_GAME

CLI = [sys.executable, "-m", "intentdemo.cli"]

# A two-player scenario whose build announces itself (``started``), waits ``delay`` seconds, and
# 0.3 s more while the file ``hold`` exists: a run or a sweep point that is still busy when the
# test sends its signal or kills its cluster (removing ``hold`` makes a resume fast).
SLOW = '''
import time
from pathlib import Path
from intentdemo import GradientMLE, ScenarioBuilder
PARAMETERS = {"delay": 0.0, "started": "", "hold": "", "broken_draw": False}
def build(p):
    if p["started"]:
        Path(p["started"]).touch()
    time.sleep(p["delay"] + (0.3 if p["hold"] and Path(p["hold"]).exists() else 0.0))
    sc = ScenarioBuilder("slow", dt=0.1, horizon=6)
''' + TINY_GAME + '''def scene(ax, theta, p):
    ax.set(xlabel="x")
def bodies(x, p):
    return {"car": (x["x"], 0 * x["x"])}
def draw(ax, x, theta, estimates, p):
    if p["broken_draw"]:
        raise RuntimeError("the draw hook is broken")
    ax.plot([0, 1], [0, 1])
'''


def slow_config(tmp_path, name="cfg.yaml", **parameters):
    (tmp_path / "slow.py").write_text(SLOW)
    text = "scenario: slow.py\nrho2: 1.0\nplots: false\n"
    if parameters:
        text += "parameters: " + json.dumps(parameters) + "\n"
    path = tmp_path / name
    path.write_text(text)
    return path


def no_partial(parent: Path):
    """Nothing half-written beside or in ``parent``: no partial folders, no temporary files."""
    leftovers = [p for p in parent.rglob("*") if ".partial-" in p.name or ".tmp-" in p.name or ".old-" in p.name]
    assert leftovers == []


def wait_for(path: Path, proc, timeout=60):
    deadline = time.time() + timeout
    while not path.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert path.exists(), "the command did not get to the point the test waits for"


def finish(proc, timeout=60):
    out, err = proc.communicate(timeout=timeout)
    assert "Traceback" not in out + err, err
    return proc.returncode, err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_exits_130_and_keeps_the_previous_output(tmp_path, sig):
    started = tmp_path / "started"
    cfg = slow_config(tmp_path, delay=30.0, started=str(started))
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text('{"previous": true}')
    proc = subprocess.Popen(CLI + ["run", str(cfg), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    wait_for(started, proc)
    proc.send_signal(sig)
    code, err = finish(proc)
    assert code == 130 and err.strip() == "interrupted"
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    assert (out / "results.json").read_text() == '{"previous": true}'
    no_partial(tmp_path)


def test_full_disk_names_the_path_and_leaves_nothing(tmp_path):
    """A real full disk: a 32 KiB tmpfs in a private mount namespace (skipped where the system
    does not allow unprivileged namespaces)."""
    if shutil.which("unshare") is None or subprocess.run(
            ["unshare", "-rm", "true"], capture_output=True).returncode != 0:
        pytest.skip("no unprivileged mount namespaces here")
    disk = tmp_path / "disk"
    disk.mkdir()
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("scenario: lunar_lander\nplots: false\n")
    script = (f"mount -t tmpfs -o size=32k tmpfs {disk} && "
              f"{sys.executable} -m intentdemo.cli run {cfg} --out {disk}/out; "
              f"echo rc=$?; ls -A {disk}")
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr
    assert f"cannot write {disk}/out/results.json: no space left on the device" in proc.stderr
    lines = proc.stdout.split()
    assert lines[0] == "rc=1" and lines[1:] == []        # no results, no partial folder, no lock file


def test_concurrent_run_into_the_same_folder_is_refused(tmp_path, capsys):
    started = tmp_path / "started"
    cfg = slow_config(tmp_path, delay=2.0, started=str(started))
    out = tmp_path / "out"
    first = subprocess.Popen(CLI + ["run", str(cfg), "--out", str(out)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    wait_for(started, first)
    assert main(["run", str(slow_config(tmp_path, "other.yaml")), "--out", str(out)]) == 1
    assert "another intentdemo command is writing this folder" in capsys.readouterr().err
    code, _ = finish(first)
    assert code == 0
    data = json.loads((out / "results.json").read_text())
    assert data["scenario"]["parameters"]["delay"] == 2.0                  # the first run, whole
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "results.json"]
    no_partial(tmp_path)


def test_failed_run_replaces_the_previous_output_as_a_whole(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("results.json", "trajectory.png", "estimates.png"):
        (out / name).write_text("previous run")
    (tmp_path / "broken.py").write_text(BROKEN_GAME)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("scenario: broken.py\n")
    assert main(["run", str(cfg), "--out", str(out)]) == 1
    assert "the initial rollout is not finite" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["config.yaml", "error.txt"]
    no_partial(tmp_path)


@pytest.mark.parametrize("where", ["file", "under a file", "foreign folder", "current folder"])
def test_impossible_or_foreign_out_is_a_clear_error(tmp_path, capsys, where):
    (tmp_path / "f").write_text("not a folder")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    out = {"file": tmp_path / "f", "under a file": tmp_path / "f" / "sub",
           "foreign folder": tmp_path / "mine", "current folder": Path(".")}[where]
    cfg = slow_config(tmp_path)
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}" in err and "Traceback" not in err
    assert {"file": "is a file", "under a file": f"{tmp_path / 'f'} is a file",
            "foreign folder": "'thesis.tex', which intentdemo does not write",
            "current folder": "name the output folder itself"}[where] in err
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"
    assert (tmp_path / "f").read_text() == "not a folder"
    no_partial(tmp_path)


def test_failing_plots_keep_the_results_and_exit_nonzero(tmp_path, capsys):
    cfg = slow_config(tmp_path, broken_draw=True)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--animate"]) == 1
    err = capsys.readouterr().err
    assert "the plots failed (RuntimeError: the draw hook is broken)" in err and "are complete" in err
    assert json.loads((out / "results.json").read_text())["models"]["active"]["x"]
    assert "the draw hook is broken" in (out / "error.txt").read_text()
    no_partial(tmp_path)


# -- sweeps ----------------------------------------------------------------------------------------
def sweep_config(tmp_path, seeds=8, delay=0.0, hold=False, name="sweep.yaml"):
    """A sweep of ``seeds`` points of the slow scenario; ``hold``: each point takes 0.3 s while
    the file tmp_path/hold exists (the test creates it)."""
    (tmp_path / "slow.py").write_text(SLOW)
    path = tmp_path / name
    path.write_text("scenario: slow.py\nplots: false\nmodels: [active, passive]\n"
                    f"parameters: {{delay: {delay}, hold: '{tmp_path / 'hold' if hold else ''}'}}\n"
                    f"sweep: {{grid: {{ratio: [1.0], noise.seed: {list(range(seeds))}}}}}\n")
    (tmp_path / "hold").touch()
    return path


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_killed_sweep_takes_its_pool_workers_with_it(tmp_path):
    cfg = sweep_config(tmp_path, seeds=20, hold=True)
    out = tmp_path / "out"
    proc = subprocess.Popen(CLI + ["sweep", str(cfg), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not list((out / "points").glob("*.json")) and time.time() < deadline:
        time.sleep(0.05)
    workers = children(proc.pid)
    assert workers, "the pool has workers"
    proc.kill()                                        # SIGKILL of the main process only
    proc.wait()
    deadline = time.time() + 10
    while any(alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(alive(w) for w in workers)


def test_interrupted_sweep_keeps_finished_points_and_resumes(tmp_path):
    cfg = sweep_config(tmp_path, seeds=20, hold=True)
    out = tmp_path / "out"
    proc = subprocess.Popen(CLI + ["sweep", str(cfg), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while len(list((out / "points").glob("*.json"))) < 3 and time.time() < deadline:
        time.sleep(0.05)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGINT)
    code, err = finish(proc)
    assert code == 130 and "interrupted: the finished points are in" in err
    time.sleep(1.0)
    assert not any(alive(w) for w in workers)
    done = list((out / "points").glob("*.json"))
    assert 3 <= len(done) < 20
    no_partial(tmp_path)
    (tmp_path / "hold").unlink()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "2"]) == 0
    assert len(read_table(out / "sweep.csv")) == 40


def test_corrupt_point_files_are_recomputed_with_a_warning(tmp_path, capsys):
    cfg = sweep_config(tmp_path, seeds=3)
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    files = sorted((out / "points").glob("*.json"))
    files[0].write_text(files[0].read_text()[:100])                     # truncated
    files[1].write_bytes(b"\x00\xff garbage")                            # corrupt
    capsys.readouterr()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    for f in files[:2]:
        assert f"warning: point file {f} is corrupt" in err
    assert "(1 resumed" in err and all(r["status"] == "ok" for r in read_table(out / "sweep.csv"))


def test_concurrent_sweep_into_the_same_folder_is_refused(tmp_path, capsys):
    cfg = sweep_config(tmp_path, seeds=6, hold=True)
    out = tmp_path / "out"
    first = subprocess.Popen(CLI + ["sweep", str(cfg), "--out", str(out), "--workers", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(out / "points", first)
    assert main(["sweep", str(sweep_config(tmp_path, seeds=3, name="other.yaml")), "--out", str(out),
                 "--workers", "1"]) == 1
    assert "another intentdemo command is writing this folder" in capsys.readouterr().err
    assert finish(first)[0] == 0


# -- Dask ------------------------------------------------------------------------------------------
def start_cluster(tmp_path, workers=True):
    dask = [sys.executable, "-m", "dask"]
    info = tmp_path / "scheduler.json"
    procs = {"scheduler": subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                                   "--no-dashboard", "--scheduler-file", str(info)],
                                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)}
    deadline = time.time() + 60
    while not info.is_file() and time.time() < deadline:
        time.sleep(0.1)
    address = json.loads(info.read_text())["address"]
    procs["worker"] = subprocess.Popen(dask + ["worker", address, "--nworkers", "1", "--nthreads", "1",
                                               "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    from distributed import Client
    with Client(address, timeout="30s") as client:
        client.wait_for_workers(1, timeout=60)
    return address, procs


def stop(procs):
    for p in procs.values():
        if p.poll() is None:
            p.kill()
        p.wait()


def test_unreachable_scheduler_stops_within_the_timeout(tmp_path):
    pytest.importorskip("distributed")
    cfg = sweep_config(tmp_path, seeds=2)
    t0 = time.time()
    proc = subprocess.Popen(CLI + ["sweep", str(cfg), "--out", str(tmp_path / "out"), "--scheduler",
                                   "tcp://127.0.0.1:9", "--scheduler-timeout", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    code, err = finish(proc)
    assert code == 1 and "cannot connect to the Dask scheduler at tcp://127.0.0.1:9 within 2 s" in err
    assert time.time() - t0 < 30
    assert not list((tmp_path / "out" / "points").glob("*"))


@pytest.mark.parametrize("lost", ["scheduler", "worker"])
def test_lost_cluster_stops_keeps_points_and_resume_completes(tmp_path, lost):
    pytest.importorskip("distributed")
    cfg = sweep_config(tmp_path, seeds=8, hold=True)
    out = tmp_path / "out"
    address, procs = start_cluster(tmp_path)
    try:
        proc = subprocess.Popen(CLI + ["sweep", str(cfg), "--out", str(out), "--scheduler", address,
                                       "--scheduler-timeout", "2"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        while len(list((out / "points").glob("*.json"))) < 2 and time.time() < deadline:
            time.sleep(0.05)
        procs[lost].kill()
        t_lost = time.time()
        code, err = finish(proc, timeout=60)
        assert time.time() - t_lost < 25                       # bounded: the timeout plus teardown
    finally:
        stop(procs)
    what = {"scheduler": "lost the scheduler", "worker": "lost every worker"}[lost]
    assert code == 1 and f"{what} of the Dask cluster at {address}" in err
    assert "run the same command again" in err
    done = [p for p in (out / "points").glob("*.json") if not p.name.endswith(".error.json")]
    assert 2 <= len(done) < 8 and not list((out / "points").glob("*.error.json"))
    no_partial(tmp_path)
    (tmp_path / "hold").unlink()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0   # resume completes
    rows = read_table(out / "sweep.csv")
    assert len(rows) == 16 and all(r["status"] == "ok" for r in rows)


@pytest.mark.parametrize("argv, message", [
    (["--scheduler-timeout", "5"], "--scheduler-timeout applies to a Dask cluster"),
    (["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "inf"], "--scheduler-timeout must be a positive"),
    (["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0"], "--scheduler-timeout must be a positive"),
])
def test_bad_scheduler_timeout_is_refused(tmp_path, capsys, argv, message):
    assert main(["sweep", str(sweep_config(tmp_path)), "--out", str(tmp_path / "out")] + argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out" / "points").exists()
