"""What every solver returns, and the one convention every solver is called by.

Every solver is called as ``solve_…(problem, x0, *, params=None, init=None, options=None)``:

* ``problem`` — what to solve (an :class:`ILQProblem`; for the NLP its :class:`DemonstrationNLP`);
* ``x0`` — the initial state (x̃₀ for the game, z̄₀ for the demonstration);
* ``params`` — the per-step parameters p_t, (T, n_p) (default zeros: none);
* ``init`` — the initial guess (iLQ solvers: nominal controls U (T, m) or a previous result;
  the NLP: an ``InitialGuess``, default the cold start);
* ``options`` — the solver's options dataclass (default its defaults).

One failure policy: invalid input and numerical breakdown (a non-finite rollout, singular gains,
a NaN in a scenario expression) raise :class:`~intentdemo.errors.SolverError` naming the problem
and where; a solve that ran but did not converge returns its result with ``converged = False``
and a ``reason``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..io.errors import SolverError


@dataclass(kw_only=True)
class SolverResult:
    """The fields every solver's result has (each solver adds its own: gains, multipliers, …)."""

    X: np.ndarray            #: states (T+1, n) of the returned solution
    U: np.ndarray            #: controls (T, m)
    cost: float | np.ndarray  #: total cost: a number (one player) or one per player (N,)
    converged: bool          #: the solver's own convergence test passed
    status: str              #: short status ('converged', 'iteration limit', Ipopt's status, …)
    reason: str              #: why the solver stopped, in words, with the numbers
    iterations: int          #: iterations done
    time_s: float            #: wall time of the solve
    history: list = field(default_factory=list)  #: one dict per iteration


def initial_controls(init, T: int, m: int, where: str) -> np.ndarray:
    """The nominal controls of an iLQ solver's ``init``: None (zeros), an array or a result."""
    if init is None:
        return np.zeros((T, m))
    U = np.asarray(init.U if isinstance(init, SolverResult) else init, float)
    if U.size != T * m or not np.all(np.isfinite(U)):
        raise SolverError(f"{where}: init must be {T}×{m} finite controls, got shape {U.shape}")
    return U.reshape(T, m)
