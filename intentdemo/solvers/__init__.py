"""Numerical solvers, independent of scenarios: each works on an :class:`ILQProblem`.

* ``riccati``  — the coupled feedback-Nash Riccati recursion (N = 1: time-varying LQR);
* ``ilqgames`` — iterative LQ games (exact in one iteration for LQ games);
* ``ilqr``     — iterative LQR for one player (exact in one iteration for LQ problems);
* ``nlp``      — multiple-shooting NLP solved by Ipopt.
"""
