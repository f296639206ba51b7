"""The LQ recursions every iterative solver runs, each one pure SX step mapped over the horizon:
the coupled feedback-Nash Riccati recursion (one player: time-varying LQR), the open-loop Nash
recursion, and hand-written C for their compiled pieces (rounding exactly like their SX)."""
