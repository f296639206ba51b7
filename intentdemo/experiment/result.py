"""What an experiment returns: every interaction model's run, the metrics, the verdict of the
self-verification, and the two ways to keep it — results.json (:meth:`ExperimentResult.to_dict`,
docs/results.md) and the run folder with its figures (:meth:`ExperimentResult.save`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..figures.animation import animate as write_animation
from ..figures.run import plot_run
from ..games.equilibrium import GameSolution
from ..games.family import PolicyFamily
from ..io.provenance import provenance
from ..io.results import Results, json_safe, save_data
from ..io.runs import Run
from ..model.scenario import Scenario
from ..solvers.ilqr import ILQRResult
from . import verify
from .config import ExperimentConfig
from .verify import Diagnostic


@dataclass
class ExperimentResult:
    """One experiment: its config and scenario, the game solve, player 1's demonstration solve
    (None when no model teaches), the runs by model name, their metrics and diagnostics."""

    config: ExperimentConfig
    scenario: Scenario
    game: GameSolution
    demonstration: ILQRResult | None
    runs: dict[str, Run]
    metrics: dict
    timing: dict = field(default_factory=dict)
    families: list[PolicyFamily] | None = None  # the uncertain players' policy families
    diagnostics: list[Diagnostic] = field(default_factory=list)  # :mod:`.verify`
    fits: dict = field(default_factory=dict)  # learner fits (fit.models, active_inferred's re-plan)

    @property
    def valid(self) -> bool:
        return verify.valid(self.diagnostics)

    def to_dict(self) -> dict:
        """The content of results.json (docs/results.md)."""
        sc = self.scenario
        names = [p.name for p in sc.players]
        uncertain = [p.name for p in sc.players if p.uncertain]
        return {
            "scenario": {"name": sc.name, "source": sc.source, "description": sc.description,
                         "state_names": list(sc.state_names), "theta_names": list(sc.theta_names),
                         "players": names, "uncertain_players": uncertain,
                         "controls": {p.name: list(p.control_names) for p in sc.players},
                         "symbols": sc.symbols(), "dt": sc.dt, "horizon": sc.horizon,
                         "parameters": sc.parameters,
                         **({"constraints": [c.to_dict(names) for c in sc.constraints]}
                            if sc.constraints else {})},
            "config": json_safe(self.config.to_dict()),
            "provenance": provenance(self.config.to_dict()),
            "models": {m: r.to_dict() for m, r in self.runs.items()},
            "metrics": self.metrics,
            "solver": {"game": self.game_block(names),
                       "demonstration": None if self.demonstration is None else
                       {"status": self.demonstration.status,
                        "iterations": self.demonstration.iterations,
                        "cost": self.demonstration.cost, "reason": self.demonstration.reason,
                        **constraint_fields(self.demonstration, names[:1])}},
            "timing": self.timing,
            "valid": self.valid,
            "diagnostics": [d.to_dict() for d in self.diagnostics],
            **({"fits": json_safe(self.fits)} if self.fits else {}),
        }

    def game_block(self, names: list[str]) -> dict:
        """results.json's ``solver.game``: the solve's status, the escapes that led to its
        profile and, with several starts, the equilibria found (docs/results.md)."""
        res, found = self.game.result, self.game.search
        block = {"status": res.status, "iterations": res.iterations, "reason": res.reason,
                 **constraint_fields(res, names),
                 "escapes": [] if found is None else [e.to_dict(names) for e in found.escapes]}
        if found is not None and len(found.starts) > 1:
            block["equilibria"] = found.to_dict(names)
        return json_safe(block)

    def save_data(self, out: str | Path) -> Results:
        """config.yaml and results.json in ``out`` (:func:`intentdemo.io.results.save_data`)."""
        return save_data(self.to_dict(), self.runs, self.config, Path(out))

    def save(self, out: str | Path, *, animate: bool = False) -> Path:
        """Write what ``intentdemo run CONFIG --out DIR`` writes into ``out``: config.yaml,
        results.json, the plots (unless the config says ``plots: false``) and, with ``animate``,
        animation.gif."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        save_figures(self.save_data(out), out, plots=self.config.plots, animate=animate)
        return out


def constraint_fields(result, names: list[str]) -> dict:
    """What a constrained solve adds to its block of results.json (nothing without hard
    constraints): the outer iterations and, per constraint, its largest violation (and where),
    its active steps and each subject player's final penalty μ (the equilibrium is the AL one
    at these penalties, docs/constraints.md)."""
    if not getattr(result, "constraints", None):
        return {}
    return {"outer_iterations": result.outer_iterations, "max_violation": result.max_violation,
            "constraints": {c.name: {"max_violation": c.max_violation, "step": c.step,
                                     "component": c.component, "active_steps": c.active_steps,
                                     "penalty": {names[i]: mu for i, mu in
                                                 result.penalties[c.name].items()}}
                            for c in result.constraints}}


def save_figures(results: Results, out: Path, *, plots: bool, animate: bool) -> None:
    """The plots (``plots``) and animation.gif (``animate``) of saved results (none for a result
    without closed loops)."""
    if plots:
        plot_run(results, out)
    if animate and results.runs:
        write_animation(results, out / "animation.gif")
