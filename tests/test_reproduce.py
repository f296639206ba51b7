"""`intentdemo reproduce --quick` writes the report, every figure and a claims table whose
verdicts follow from the numbers next to them, with the paper's words and the by-construction
flags."""

import json
import re

from intentdemo.cli import main

FIELDS = {"id", "claim", "metric", "values", "holds", "figure", "notes", "paper_statement",
          "by_construction", "by_construction_reason", "companion"}


def test_reproduce_quick_writes_report_with_computed_verdicts(tmp_path):
    out = tmp_path / "report"
    assert main(["reproduce", "--quick", "--out", str(out)]) == 0
    report = json.loads((out / "claims.json").read_text())
    assert report["provenance"]["config_sha256"].keys() >= {"h2_lunar_lander", "h3_platooning"}
    claims = report["claims"]
    ids = [c["id"] for c in claims]
    assert {"H1", "H1-noise", "H1-time", "H2", "H3", "H3-noise", "H4", "H4-angle", "H4-belief",
            "H4-noise", "P1", "P2", "BM", "D2", "D2-cross", "D2-leak", "D2-sweep", "IS"} <= set(ids)
    for c in claims:
        assert set(c) == FIELDS and isinstance(c["holds"], bool) and isinstance(c["by_construction"], bool)
        assert c["paper_statement"].startswith("Sec. ") and "“" in c["paper_statement"], c["id"]
        assert bool(c["by_construction_reason"]) == c["by_construction"], c["id"]
        assert c["companion"] is None or c["companion"] in ids
    by = {c["id"]: c["values"] for c in claims}
    verdict = {c["id"]: c["holds"] for c in claims}
    flagged = {c["id"] for c in claims if c["by_construction"]}
    assert {"H3", "H4", "P1", "P2"} <= flagged and not flagged & {"H1", "H2", "H3-noise", "H4-noise", "H4-belief"}
    # each verdict re-derived from its own numbers
    assert verdict["H2"] == all(a < p for a, p in zip(by["H2"]["active"], by["H2"]["passive"]))
    assert verdict["P2"] == (by["P2"]["active"] < by["P2"]["complete"])
    for h3 in ("H3", "H3-noise"):
        assert set(by[h3]) == {"platooning", "lunar_lander"}           # both environments
        assert verdict[h3] == all(a < p for env in by[h3].values()
                                  for a, p in zip(env["active_mean"], env["passive_mean"]))
    for claim in ("H1", "H1-noise", "H3", "H3-noise"):      # the invalid points left out, counted
        for v in (by[claim].values() if claim.startswith("H3") else [by[claim]]):
            left_out = v["excluded_invalid_points"]
            assert left_out["count"] == len(left_out["diagnostics"]) <= left_out["of"]
    for env in by["H3"].values():   # the reason it holds by construction, measured
        f = env["feasible_point"]
        assert abs(f["J_demo(U_passive)"] - f["J_passive"]) <= 1e-9 * abs(f["J_passive"])
    h1 = by["H1"]
    assert verdict["H1"] == (all(a < p for a, p in zip(h1["active"], h1["passive"]))
                             and all(b <= a for a, b in zip(h1["active"], h1["active"][1:]))
                             and all(b > a for a, b in zip(h1["path_deviation_m"], h1["path_deviation_m"][1:])))
    d2 = by["D2-sweep"]         # the 2-D verdicts from their numbers
    assert verdict["D2-sweep"] == all(a < p for k, per in d2.items() if k.startswith("g_y")
                                      for a, p in per.values())
    assert verdict["D2-cross"] == all(e["active"]["max |θ̂_x − θ*_x| after the switch"]
                                      <= e["passive"]["max |θ̂_x − θ*_x| after the switch"]
                                      for e in by["D2-cross"].values())
    t = by["H1-time"]
    assert verdict["H1-time"] == (t["action_time_max_s"] < t["limit_s"]) and t["replan_time_median_s"] > 0
    info = by["IS"]           # the information structures: verdicts per pair from their numbers
    assert verdict["IS"] == all(all(v.values()) for k, v in info.items() if k.endswith(" holds"))
    pairs = ["feedback/feedback", "feedback/open_loop", "open_loop/feedback", "open_loop/open_loop"]
    assert list(info["H1 holds"]) == pairs
    for pair, s in info["H2 steps to θ* after t = 0 and the switch"].items():
        assert info["H2 holds"][pair] == all(a is not None and (p is None or a < p)
                                             for a, p in zip(s["active"], s["passive"]))
    regret = info["H3 player 1's mean regret per θ*"]
    for pair in pairs:
        assert info["H3 holds"][pair] == all(
            a < p for env in regret.values() for a, p in zip(env[pair]["active"], env[pair]["passive"]))
        assert set(info["solve times s (median)"]["platooning"][pair]) == {
            "game_s", "demonstration_s", "game_iterations"}
    belief = by["H4-belief"]
    assert verdict["H4-belief"] == (belief["θ*=0.3"]["active"] > belief["θ*=0.3"]["passive"]
                                    and belief["θ*=1.1"]["active"] < belief["θ*=1.1"]["passive"])
    s = belief["sensitivity"]
    assert s["p^R_y0"][0] == -2 and s["p^R_y0"][-1] == 2 and s["mirror_max_difference"] <= 1e-12
    assert s["slower at 0.3"] == [r > 1 for r in s["active/passive θ*=0.3"]]
    report = (out / "report.md").read_text()
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(figures) >= 9
    for fig in figures:
        assert (out / fig).stat().st_size > 5000, fig
    assert (out / "report.html").is_file()
    for c in claims:
        assert f"| {c['id']} |" in report and c["paper_statement"] in report
    # every hypothesis figure, re-drawn from the report folder: titled, labelled axes, models named
    import matplotlib.pyplot as plt
    from intentdemo.figures.reproduce import FIGURES
    for name, make in FIGURES.items():
        fig = make(out, by)
        for ax in fig.axes:
            assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel(), (name, ax.get_title())
        legends = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
        assert name == "h4_geometry" or any(t.startswith("active") for t in legends), name
        plt.close(fig)


def test_invalid_sweep_points_are_excluded_from_a_claim_and_counted(monkeypatch, tmp_path):
    """A point whose result is not valid (here: not a local Nash equilibrium) enters no claim's
    statistics, and the claim says how many points it left out and why; with it averaged in, the
    verdict would flip."""
    from intentdemo.studies import reproduce
    from intentdemo.io.sweep_table import valid_rows

    def row(point, theta, model, regret, valid="True", codes=""):
        return {"point": point, "model": model, "parameters.theta": theta, "regret.human": regret,
                "valid": valid, "diagnostics": codes}
    rows = [row(0, 0.1, "active", 1.0), row(0, 0.1, "passive", 2.0),
            row(1, 0.1, "active", 1.5), row(1, 0.1, "passive", 2.5),
            row(2, 0.1, "active", 50.0, "False", "not_local_nash"),
            row(2, 0.1, "passive", 0.0, "False", "not_local_nash;solver_not_converged")]
    kept, excluded = valid_rows(rows)
    assert excluded == {2: "not_local_nash;solver_not_converged"} and {r["point"] for r in kept} == {0, 1}
    monkeypatch.setattr(reproduce, "draw", lambda *a, **k: None)
    values, holds, _, notes = reproduce._regret_claim(
        tmp_path, {"platooning": (kept, tmp_path / "h3_platooning_regret", excluded)}, noise=False)
    v = values["platooning"]
    assert holds and v["active_mean"] == [1.25] and v["passive_mean"] == [2.25]
    assert v["samples_per_theta"] == [2]                  # rows per θ*, after the exclusion
    assert v["excluded_invalid_points"] == {"count": 1, "of": 3, "diagnostics": {
        "point 2": "not_local_nash;solver_not_converged"}}
    assert "1 of 3 sweep points excluded" in notes[0] and "not_local_nash" in notes[0]
    everything = reproduce._regret_claim(                  # the same points, nothing left out
        tmp_path, {"platooning": (rows, tmp_path / "h3_platooning_regret", {})}, noise=False)
    assert not everything[1]
