"""Error types: each names what is wrong and where (file, key, player, step)."""


class IntentDemoError(Exception):
    """Base class of the toolbox's errors (the CLI prints these without a traceback)."""


class ScenarioError(IntentDemoError):
    """A scenario declaration or parameter is invalid."""


class ConfigError(IntentDemoError):
    """A YAML config is invalid (unknown key, wrong type, wrong dimension)."""


class SolverError(IntentDemoError):
    """A solver did not converge or produced non-finite numbers."""
