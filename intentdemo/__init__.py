"""intentdemo: strategic intent demonstration in general-sum dynamic games (CasADi).

Data flow: scenario → game solve (FNE policies over (x, θ)) → belief system
z = (x, θ̂, θ*) → demonstration solve (LQR / iLQR / NLP) → closed-loop simulation → metrics → plots.
"""

from .errors import ConfigError, IntentDemoError, ScenarioError, SolverError
from .estimators import GaussianBelief, GradientMLE
from .results import Results, load_results
from .scenario import Quantity, Scenario, ScenarioBuilder, load_scenario

__version__ = "0.2.0"

__all__ = ["ConfigError", "GaussianBelief", "GradientMLE", "IntentDemoError", "Quantity", "Results",
           "Scenario", "ScenarioBuilder", "ScenarioError", "SolverError", "load_results",
           "load_scenario", "__version__"]
