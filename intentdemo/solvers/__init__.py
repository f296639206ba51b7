"""Numerical solvers, independent of scenarios: each works on an :class:`ILQProblem`, is called
as ``solve_…(problem, x0, *, params=None, init=None, options=None)`` and returns a
:class:`~.result.SolverResult` (see :mod:`.result` for the convention and the failure policy).

* ``result``   — the result base and the calling convention;
* ``riccati``  — the coupled feedback-Nash Riccati recursion (N = 1: time-varying LQR);
* ``open_loop`` — the coupled open-loop Nash recursion (its equilibrium as a feedback realisation);
* ``ilqgames`` — iterative LQ games, feedback or open-loop Nash (exact in one iteration for LQ
  games);
* ``nash_check``, ``open_loop_check`` — whether a solution is a feedback / open-loop Nash
  equilibrium (best responses, first- and second-order conditions);
* ``ilqr``     — iterative LQR for one player (exact in one iteration for LQ problems);
* ``nlp``      — multiple-shooting NLP solved by Ipopt (``solve_nlp``);
* ``constraints`` — hard constraints g ≤ 0 / = 0 of a problem and their augmented-Lagrangian
  terms;
* ``augmented_lagrangian`` — the AL outer loop around iLQGames and iLQR
  (``solve_constrained_ilqgames``, ``solve_constrained_ilqr``).
"""
