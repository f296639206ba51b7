"""`intentdemo reproduce --quick` writes the report, every figure and a claims table whose
verdicts follow from the numbers next to them."""

import json
import re

from intentdemo.cli import main


def test_reproduce_quick_writes_report_with_computed_verdicts(tmp_path):
    out = tmp_path / "report"
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    report = json.loads((out / "claims.json").read_text())
    assert report["provenance"]["config_sha256"].keys() >= {"h2_lunar_lander", "h3_platooning"}
    claims = report["claims"]
    ids = [c["id"] for c in claims]
    assert {"H1", "H2", "H3", "H4", "P1", "P2"} <= set(ids)
    for c in claims:
        assert set(c) == {"id", "claim", "metric", "values", "holds"} and isinstance(c["holds"], bool)
    by = {c["id"]: c["values"] for c in claims}
    verdict = {c["id"]: c["holds"] for c in claims}
    # each verdict re-derived from its own numbers
    assert verdict["H2"] == all(a < p for a, p in zip(by["H2"]["active"], by["H2"]["passive"]))
    assert verdict["P2"] == (by["P2"]["active"] < by["P2"]["complete"])
    assert verdict["H3"] == all(a < p for a, p in zip(by["H3"]["active"], by["H3"]["passive"]))
    h1 = by["H1"]
    assert verdict["H1"] == (all(a < p for a, p in zip(h1["active"], h1["passive"]))
                             and all(b <= a for a, b in zip(h1["active"], h1["active"][1:]))
                             and all(b > a for a, b in zip(h1["path_deviation_m"], h1["path_deviation_m"][1:])))
    report = (out / "report.md").read_text()
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(figures) >= 6
    for fig in figures:
        assert (out / fig).stat().st_size > 5000, fig
    assert (out / "report.html").is_file()
    for c in claims:
        assert f"| {c['id']} |" in report
