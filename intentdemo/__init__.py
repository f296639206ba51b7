"""intentdemo: strategic intent demonstration in general-sum dynamic games (CasADi).

Data flow: scenario → game solve (FNE policies over (x, θ)) → belief system
z = (x, θ̂, θ*) → demonstration solve (LQR / iLQR / NLP) → closed-loop simulation → metrics → plots.

One call: ``intentdemo.run(config, **overrides)`` (and ``compare``, ``sweep``; see :mod:`.api`).
"""

from .api import compare, fit, run, sweep
from .experiment.config import ExperimentConfig
from .io.errors import ConfigError, IntentDemoError, ScenarioError, SolverError
from .io.provenance import __version__
from .io.results import Results, load_results
from .model.estimators import GaussianBelief, GradientMLE
from .model.scenario import Quantity, Scenario, ScenarioBuilder, load_scenario

__all__ = ["ConfigError", "ExperimentConfig", "GaussianBelief", "GradientMLE", "IntentDemoError",
           "Quantity", "Results", "Scenario", "ScenarioBuilder", "ScenarioError", "SolverError",
           "compare", "fit", "load_results", "load_scenario", "run", "sweep", "__version__"]
