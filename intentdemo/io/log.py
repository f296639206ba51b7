"""Logging: every solver reports through :mod:`logging`, under the logger ``intentdemo``.

* DEBUG — each solver's iteration table (``intentdemo.ilqgames``, ``intentdemo.ilqr``,
  ``intentdemo.box_ilqr``, ``intentdemo.nlp``, ``intentdemo.augmented_lagrangian``): a header, then one fixed-width row per
  iteration, the header repeated every :data:`REPEAT` rows (in the style of crocoddyl's
  ``CallbackVerbose``);
* INFO — one line per solve: the problem, why the solver stopped and its wall time;
* WARNING and above — problems worth a look.

A solver's ``verbose: true`` option shows its own table (its logger at DEBUG, and a stderr
handler if nothing else would print it). The CLI's ``-v`` shows the INFO lines, ``-vv`` every
table, ``-q`` only errors; from Python, ``intentdemo.io.log.configure(logging.DEBUG)`` (or any
``logging`` configuration of the ``intentdemo`` logger) does the same.
"""

from __future__ import annotations

import logging
import sys

LOGGER = "intentdemo"
REPEAT = 10                     #: rows between two headers
logger = logging.getLogger(LOGGER)
logger.addHandler(logging.NullHandler())


def configure(level: int = logging.INFO) -> int:
    """Show the ``intentdemo`` records of ``level`` and above on stderr (message only); returns
    the previous level of the ``intentdemo`` logger (to restore it)."""
    previous = logger.level
    logger.setLevel(level)
    _stderr_handler()
    return previous


class _Stderr(logging.StreamHandler):
    """A handler writing to whatever ``sys.stderr`` is when a record comes (a redirect, a test's
    capture), not to the stream of the moment it was made."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def _stderr_handler() -> None:
    if not any(isinstance(h, _Stderr) for h in logger.handlers):
        handler = _Stderr()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)


def solver_logger(name: str, verbose: bool = False) -> logging.Logger:
    """The logger ``intentdemo.<name>``; ``verbose`` puts it at DEBUG and makes sure something
    prints it (a stderr handler unless a real handler is configured above it)."""
    log = logging.getLogger(f"{LOGGER}.{name}")
    if verbose:
        log.setLevel(logging.DEBUG)
        if not _has_real_handler(log):
            _stderr_handler()
    return log


def _has_real_handler(log: logging.Logger) -> bool:
    while log is not None:
        if any(not isinstance(h, logging.NullHandler) for h in log.handlers):
            return True
        log = log.parent if log.propagate else None
    return False


class IterationTable:
    """Fixed-width iteration rows at DEBUG: ``columns`` = [(title, width, format)], e.g.
    ("iter", 5, "d"), ("cost", 14, ".7e"); the header before the first row and every
    :data:`REPEAT` rows."""

    def __init__(self, log: logging.Logger, title: str, columns: list[tuple[str, int, str]]):
        self.log, self.title, self.columns, self.rows = log, title, columns, 0
        self.enabled = log.isEnabledFor(logging.DEBUG)

    def header(self) -> str:
        return "".join(f"{name:>{width}}" for name, width, _ in self.columns)

    def format(self, values) -> str:
        return "".join(f"{v:>{w}{f}}" for v, (_, w, f) in zip(values, self.columns))

    def row(self, *values) -> None:
        if not self.enabled:
            return
        if self.rows == 0:
            self.log.debug(self.title)
        if self.rows % REPEAT == 0:
            self.log.debug(self.header())
        self.log.debug(self.format(values))
        self.rows += 1


def summary(log: logging.Logger, name: str, reason: str, time_s: float) -> None:
    """The INFO line of one solve."""
    log.info("%s: %s (%.1f ms)", name, reason, 1e3 * time_s)
