"""The memory estimate that refuses a run before anything is built, checked against the memory
a real run takes; compact storage (results.npz) of large runs, read back exactly."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from intentdemo.cli import main
from intentdemo.io.errors import IntentDemoError
from intentdemo.io.resources import RecentCache, estimate_bytes
from intentdemo.io.results import load_results
from intentdemo.model.scenario import load_scenario

PEAK = """
import json, sys
from intentdemo.experiment.config import ExperimentConfig
from intentdemo.experiment.pipeline import run_experiment
def peak():      # this process's peak resident memory (VmHWM: unlike ru_maxrss, not inherited)
    line = next(l for l in open("/proc/self/status") if l.startswith("VmHWM:"))
    return 1024 * int(line.split()[1])
before = peak()
text = json.dumps(run_experiment(ExperimentConfig(scenario="lunar_lander", rho2=1.0, plots=False,
                                                  parameters={"horizon": int(sys.argv[1])})).to_dict())
print(peak() - before)
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc/self/status")
def test_estimate_bounds_the_measured_peak_memory():
    """A lunar-lander run of T = 6000 steps (and its results as JSON): the estimate is within a
    factor 1.5 below and 2 above the peak resident memory the run adds (measured: 140 MB against
    an estimate of 166 MB; at T = 20000, 458 MB against 554 MB; the peak varies by about 30 %
    with the machine's load and the allocator). The estimate predicts the memory, to refuse a
    run that cannot fit; it is not a bound to the byte."""
    measured = int(subprocess.run([sys.executable, "-c", PEAK, "6000"], capture_output=True, text=True,
                                  check=True, timeout=300).stdout)
    estimated = estimate_bytes(load_scenario("lunar_lander", {"horizon": 6000}), models=3, nlp=False)
    assert measured / 1.5 <= estimated <= 2 * measured, (measured, estimated)


def test_compact_storage_reads_back_the_same_runs(tmp_path, capsys):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("scenario: lunar_lander\nrho2: 4.0\nplots: false\nparameters: {horizon: 12}\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "json")]) == 0
    assert main(["run", str(cfg), "--out", str(tmp_path / "npz"), "--set", "resources.compact_above_mib=0"]) == 0
    assert not (tmp_path / "json" / "results.npz").exists()
    text = (tmp_path / "npz" / "results.json").read_text()
    assert json.loads(text)["arrays"] == "results.npz" and '"npz": "models/active/x"' in text
    a, b = load_results(tmp_path / "json"), load_results(tmp_path / "npz")
    for model in a.runs:
        for key in ("x", "u", "means", "theta_true", "stage_cost"):
            assert np.array_equal(getattr(a.runs[model], key), getattr(b.runs[model], key)), (model, key)
    (tmp_path / "npz" / "results.npz").unlink()
    with pytest.raises(IntentDemoError, match=r"its arrays are in .*results.npz, which cannot be read"):
        load_results(tmp_path / "npz")


def test_recent_cache_drops_the_least_recently_used_entry():
    """Beyond its size the entry used longest ago goes; a read counts as a use."""
    cache = RecentCache(2)
    cache.put("a", 1)
    assert cache.setdefault("b", 2) == 2 and cache.setdefault("b", 3) == 2   # b kept, not replaced
    assert cache.get("a") == 1                         # a used after b
    cache.put("c", 3)                                  # b, the least recently used, goes
    assert cache.get("b") is None and cache.get("a") == 1 and cache.get("c") == 3
    cache.clear()
    assert cache.get("a", "none") == "none"
