"""Continuous-time rates ẋ = r(x, u) turned into discrete maps x⁺ = f(x, u) (u held over dt)."""

from typing import Callable

import casadi as ca

from ..io.errors import ScenarioError


def discretize(rate: Callable, x: ca.SX, u: ca.SX, dt: float, method: str = "rk4",
               substeps: int = 1) -> ca.SX:
    """Symbolic x⁺ after ``substeps`` steps of ``method`` ('euler' or classical 'rk4') over dt;
    ``rate(x, u)`` returns ẋ (a Function, or a call of one with further inputs fixed)."""
    if method not in ("euler", "rk4"):
        raise ScenarioError(f"unknown discretisation '{method}' (use 'euler' or 'rk4')")
    if int(substeps) != substeps or substeps < 1:
        raise ScenarioError(f"substeps must be a positive integer, got {substeps!r}")
    h = dt / substeps
    xk = x
    for _ in range(int(substeps)):
        if method == "euler":
            xk = xk + h * rate(xk, u)
        else:
            k1 = rate(xk, u)
            k2 = rate(xk + h / 2 * k1, u)
            k3 = rate(xk + h / 2 * k2, u)
            k4 = rate(xk + h * k3, u)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return xk
