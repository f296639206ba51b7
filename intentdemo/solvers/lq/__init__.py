"""The LQ recursions the iterative solvers run, each a pure step mapped over the horizon: the
coupled feedback-Nash Riccati recursion (one player: time-varying LQR), the open-loop Nash
recursion, the tangent of a converged fixed point (the exact θ-sensitivity), and hand-written C
for their compiled pieces (rounding exactly like their SX)."""
