"""Relaxation to equilibrium: iterative solvers on any force function.

The seam between physics and solver is one function ``force_fn(x) -> F``: ``x`` is
the state (an array of shape (n, 2), one row per node) and ``F`` the residual
(generalised) force on every node, same shape.  Equilibrium is ``F = 0``.  This
module imports no physics.

Convergence is tested on the max norm over nodes, ``max_n |F_n|`` (Euclidean norm
of each node's 2-vector), against an absolute tolerance ``ftol`` in the units of F.
Every solver returns a :class:`RelaxResult`; a solver that fails to converge says so
(``converged=False`` and a message), and a non-finite residual stops the iteration
at once with the iteration and the offending node named in the message.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RelaxResult", "euler", "node_norms", "SOLVERS"]


@dataclass(frozen=True)
class RelaxResult:
    """Outcome of one relaxation.

    Attributes
    ----------
    x : ndarray, shape (n, 2)
        Final state.
    force : ndarray, shape (n, 2)
        Residual force at ``x``.
    residual : float
        ``max_n |force_n|``, units of F.
    iterations : int
        Iterations taken (force evaluations minus one).
    converged : bool
        True when ``residual <= ftol``.
    message : str
        Why the solver stopped.
    """

    x: np.ndarray
    force: np.ndarray
    residual: float
    iterations: int
    converged: bool
    message: str


def node_norms(F) -> np.ndarray:
    """Euclidean norm of each node's vector, shape (n,), for F of shape (n, 2)."""
    F = np.asarray(F)
    return np.sqrt(np.einsum("na,na->n", F, F))


def _check_finite_force(F, iteration):
    """None if all finite, else a message naming the iteration and the first bad node."""
    bad = ~np.isfinite(F).all(axis=1)
    if bad.any():
        node = int(np.flatnonzero(bad)[0])
        return (f"non-finite residual at iteration {iteration}, node {node} "
                f"({int(bad.sum())} node(s) affected)")
    return None


def euler(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
          precondition=None) -> RelaxResult:
    """Overdamped forward Euler: ``x <- x + step * P(F(x))`` until ``max|F| <= ftol``.

    This is the paper's relaxation (eta dx/dt = F, integrated with a fixed time
    step; ``step = dt / eta``).  It is stable when ``step`` is below
    ``2 / lambda_max`` of the Jacobian of ``-P F``; callers derive it from the
    stiffnesses.

    Parameters
    ----------
    force_fn : callable
        ``force_fn(x) -> F``, arrays of shape (n, 2).
    x0 : ndarray, shape (n, 2)
        Starting state (warm start), not modified.
    step : float
        Mobility times time step, units of x per unit of F.
    ftol : float
        Absolute tolerance on ``max_n |F_n|``, units of F.
    max_iter : int, optional
        Iteration cap (>= 0).  With ``max_iter`` iterations the solver evaluates
        the force ``max_iter + 1`` times.
    precondition : callable, optional
        ``P(F)``, a symmetric positive operator (default identity).

    Returns
    -------
    RelaxResult
    """
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step: got {step!r}; expected a positive finite step")
    if not (np.isfinite(ftol) and ftol > 0):
        raise ValueError(f"ftol: got {ftol!r}; expected a positive finite tolerance")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter: got {max_iter!r}; expected a non-negative integer")
    x = np.array(x0, dtype=float, copy=True)
    it = 0
    while True:
        F = force_fn(x)
        bad = _check_finite_force(F, it)
        if bad:
            return RelaxResult(x, F, float("nan"), it, False, bad)
        residual = float(node_norms(F).max(initial=0.0))
        if residual <= ftol:
            return RelaxResult(x, F, residual, it, True, "converged")
        if it >= max_iter:
            return RelaxResult(x, F, residual, it, False,
                               f"not converged after {it} iterations "
                               f"(residual {residual:.3e} > ftol {ftol:.3e})")
        x += step * (F if precondition is None else precondition(F))
        it += 1


SOLVERS = {"euler": euler}
