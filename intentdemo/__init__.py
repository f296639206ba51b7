"""intentdemo: strategic intent demonstration in general-sum dynamic games (CasADi).

Data flow: scenario → game solve (FNE policies over (x, θ)) → belief system
z = (x, θ̂, θ*) → demonstration solve (LQR / iLQR / NLP) → closed-loop simulation → metrics → plots.

One call: ``intentdemo.run(config, **overrides)`` (and ``compare``, ``sweep``; see :mod:`.api`).
"""

# the functions run/compare/sweep are bound after their modules are loaded (by .api), so
# intentdemo.compare and intentdemo.sweep are the functions; import the modules' contents with
# ``from intentdemo.sweep import …``
from .api import compare, run, sweep
from .experiment.config import ExperimentConfig
from .io.errors import ConfigError, IntentDemoError, ScenarioError, SolverError
from .model.estimators import GaussianBelief, GradientMLE
from .inference.learner_fit import fit
from .io.results import Results, load_results
from .model.scenario import Quantity, Scenario, ScenarioBuilder, load_scenario

__version__ = "0.2.0"

__all__ = ["ConfigError", "ExperimentConfig", "GaussianBelief", "GradientMLE", "IntentDemoError",
           "Quantity", "Results", "Scenario", "ScenarioBuilder", "ScenarioError", "SolverError",
           "compare", "fit", "load_results", "load_scenario", "run", "sweep", "__version__"]
