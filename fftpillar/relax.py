"""Relaxation to equilibrium: iterative solvers on any force function.

The seam between physics and solver is one function ``force_fn(x) -> F``: ``x`` is
the state (an array of shape (n, 2), one row per node) and ``F`` the residual
(generalised) force on every node, same shape.  Equilibrium is ``F = 0``.  This
module imports no physics.

Convergence is tested on the max norm over nodes, ``max_n |F_n|`` (Euclidean norm
of each node's 2-vector), against an absolute tolerance ``ftol`` in the units of F.
Every solver returns a :class:`RelaxResult`; a solver that fails to converge says so
(``converged=False`` and a message), and a non-finite residual stops the iteration
at once with the iteration and the offending node named in the message.  A force
function may raise ``OverflowError`` for a state outside its range (the model's
pair search does so for absurd displacements): the solver stops, not converged,
with the error in the message and the last state it has a force for.

Solvers (:data:`SOLVERS`, all ``solver(force_fn, x0, *, step, ftol, max_iter,
precondition=None, ...) -> RelaxResult``):

``"euler"``
    The paper's overdamped forward Euler, the reference; with the Fourier mass
    weighting, the solver :class:`fftpillar.sliding.Relaxation` picks by default
    (``"auto"``) for laws that release abruptly, whose quasi-static path is the
    overdamped one.
``"fire"``
    FIRE 2.0 with optional mass weighting ``precondition``, per-node step clipping,
    and an optional release guard (``branch``): for forces that jump when a
    constraint engages or releases, steps that change the engaged set are
    rejected until the overdamped flow itself crosses, so that FIRE ends where
    Euler with the same mass weighting does, not on another branch.
    With the Fourier mass weighting of :meth:`fftpillar.model.Model.preconditioner`
    it is the default of :class:`fftpillar.sliding.Relaxation` for the beam law
    (which releases continuously): on the periodic theta = 5 deg cells of
    ``benchmarks/bench_relax.py`` (1 mm layers) it took 46-64 iterations per
    increment from 1e4 to 1.2e5 pillars against 570-740 for the paper's Euler in
    the stiffness form (11-12x fewer, 6x less time).

``"lbfgs"``
    Limited-memory BFGS on the force alone, with the same mass weighting as H0 and
    per-node step clipping as its trust region (no energy is needed, so friction is
    allowed).  Opt-in: ``benchmarks/bench_relax.py`` measured it faster than FIRE
    (see the README), but the validation suite has not been run with it yet.

``step`` means the same for every solver: ``1 / lambda_max`` of the
(mass-weighted) Jacobian of ``-F``, the stable overdamped step scale.  No solver
keeps state between calls: the result is a function of ``force_fn`` and ``x0``
only (deterministic, bit-identical on repetition).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["RelaxResult", "euler", "fire", "lbfgs", "node_norms", "SOLVERS",
           "DEFAULT_SOLVER"]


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
    out_of_range : bool
        True when the force function refused a state (``OverflowError``, e.g. the
        pair search beyond its range): ``x`` is then the last state it accepted,
        or the start state with ``residual = inf`` if it refused that one.
    crossings : int
        Accepted steps that changed the set of engaged constraints (FIRE with
        ``branch``; 0 otherwise).
    rejected : int
        Steps rejected because they changed that set before the overdamped flow
        would (FIRE with ``branch``; 0 otherwise).  They are counted in
        ``iterations`` (each cost a force evaluation).
    """

    x: np.ndarray
    force: np.ndarray
    residual: float
    iterations: int
    converged: bool
    message: str
    out_of_range: bool = False
    crossings: int = 0
    rejected: int = 0


def node_norms(F) -> np.ndarray:
    """Euclidean norm of each node's vector, shape (n,), for F of shape (n, 2)."""
    F = np.asarray(F)
    return np.sqrt(np.einsum("na,na->n", F, F))


def _dot(a, b) -> float:
    """Euclidean inner product of two (n, 2) arrays.

    ``einsum`` rather than ``np.vdot``: the BLAS ``ddot`` behind ``vdot`` may start
    threads, and on a busy machine one call then took milliseconds instead of
    microseconds (measured: 4 ms vs 15 us at n = 2e4).
    """
    return float(np.einsum("na,na->", a, b))


def _check_finite_force(F, iteration):
    """None if all finite, else a message naming the iteration and the first bad node."""
    if np.isfinite(_dot(F, F)):  # one reduction instead of a mask on the hot path
        return None
    bad = ~np.isfinite(F).all(axis=1)
    if bad.any():
        node = int(np.flatnonzero(bad)[0])
        return (f"non-finite residual at iteration {iteration}, node {node} "
                f"({int(bad.sum())} node(s) affected)")
    return None


def _evaluate(force_fn, x, it, x_last=None, F_last=None):
    """``force_fn(x)``, or a not-converged RelaxResult if it raised OverflowError.

    A force function signals a state out of its range (e.g. displacements the pair
    search refuses) by raising ``OverflowError``; the solver then stops and returns
    the last state whose force it has (or ``x`` with a NaN force at the start).
    """
    try:
        return force_fn(x)
    except OverflowError as err:
        message = f"state out of range at iteration {it}: {err}"
        if F_last is None:
            return RelaxResult(x, np.full_like(x, np.nan), float("inf"), it, False,
                               message, out_of_range=True)
        residual = float(node_norms(F_last).max(initial=0.0))
        return RelaxResult(x_last, F_last, residual, it - 1, False, message,
                           out_of_range=True)


def _check_common(step, ftol, max_iter, max_move=None):
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step: got {step!r}; expected a positive finite step")
    if not (np.isfinite(ftol) and ftol > 0):
        raise ValueError(f"ftol: got {ftol!r}; expected a positive finite tolerance")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter: got {max_iter!r}; expected a non-negative integer")
    if max_move is not None and not (np.isfinite(max_move) and max_move > 0):
        raise ValueError(f"max_move: got {max_move!r}; expected a positive move or None")


def _not_converged(it, residual, ftol):
    return (f"not converged after {it} iterations "
            f"(residual {residual:.3e} > ftol {ftol:.3e})")


def _finished(x, F, it, ftol, max_iter):
    """The RelaxResult to return at iteration ``it``, or None to go on.

    Stops on a non-finite residual (naming the node), on convergence
    (``max|F| <= ftol``) and at the iteration cap.
    """
    bad = _check_finite_force(F, it)
    if bad:
        return RelaxResult(x, F, float("nan"), it, False, bad)
    residual = float(node_norms(F).max(initial=0.0))
    if residual <= ftol:
        return RelaxResult(x, F, residual, it, True, "converged")
    if it >= max_iter:
        return RelaxResult(x, F, residual, it, False, _not_converged(it, residual, ftol))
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
    _check_common(step, ftol, max_iter)
    x = np.array(x0, dtype=float, copy=True)
    it = 0
    F = _evaluate(force_fn, x, it)
    if isinstance(F, RelaxResult):
        return F
    while True:
        done = _finished(x, F, it, ftol, max_iter)
        if done is not None:
            return done
        x_next = x + step * (F if precondition is None else precondition(F))
        it += 1
        F_next = _evaluate(force_fn, x_next, it, x, F)
        if isinstance(F_next, RelaxResult):
            return F_next
        x, F = x_next, F_next


def _clip_per_node(dx, max_move):
    """Scale each node's move down to at most ``max_move`` (in place); never globally.

    Returns the boolean mask of the clipped nodes, or None when none was clipped.
    """
    norms = node_norms(dx)
    over = norms > max_move
    if over.any():
        dx[over] *= (max_move / norms[over])[:, None]
        return over
    return None


def fire(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
         precondition=None, dt0_factor: float = 0.3, dt_max_factor: float = 10.0,
         dt_min_factor: float = 0.02, n_delay: int = 20, f_inc: float = 1.1,
         f_dec: float = 0.5, alpha0: float = 0.25, f_alpha: float = 0.99,
         max_move: float | None = None, branch=None) -> RelaxResult:
    """FIRE 2.0 (fast inertial relaxation engine) with optional mass weighting.

    Damped dynamics ``x'' = P F(x)`` with unit (or mass-weighted, inverse mass P)
    masses, integrated by semi-implicit Euler, with the velocity mixed towards the
    force direction and restarted whenever the power turns negative
    (Bitzek et al., PRL 97, 170201 (2006); FIRE 2.0: Guenole et al., Comput. Mater.
    Sci. 175, 109584 (2020), Algorithm 2 with the half step back).  Per iteration::

        power = F . v
        power > 0:  after n_delay such steps dt <- min(f_inc dt, dt_max),
                    alpha <- f_alpha alpha
        power <= 0: dt <- max(f_dec dt, dt_min) (not during the first n_delay
                    iterations), alpha <- alpha0, x <- x - dt v / 2, v <- 0
        v <- v + dt g,  g = P F
        v <- (1 - alpha) v + alpha |v| g / |g|
        x <- x + dt v   (the move clipped per node to max_move)

    The mass weighting of Green's-function molecular dynamics is ``P = C`` (or
    ``[K(q) + k I]^-1`` in Fourier space); any symmetric positive P leaves the
    equilibrium unchanged.  The solver is deterministic: the same ``x0`` and
    ``force_fn`` give bit-identical iterates.

    Release guard (``branch``).  A force that jumps when a constraint engages or
    disengages (a pillar pair that releases abruptly, or re-engages on the
    released side) makes the problem multistable, and an inertial step can carry
    the state across the jump to another equilibrium than the one the overdamped
    flow ``x' = P F`` reaches from ``x0``.  With ``branch``, a step that changes
    the set of engaged constraints (loses or gains one) is rejected: the state
    stays, ``v <- 0``, ``alpha <- alpha0`` and ``dt <- max(f_dec dt, dt_min)``.
    A step that changes it although it was taken from rest (the first step, or
    the retry after a rejection) with ``dt <= dt_cross`` is accepted,
    ``dt_cross = max(dt_min, min(dt0, sqrt(step)))``: from rest one step is the
    forward-Euler step ``dt^2 P F`` from the accepted state with
    ``dt^2 <= step``, within the overdamped step scale (every mode of the
    linearised flow decays without overshoot), so the overdamped flow itself
    crosses.  After such a crossing ``dt`` returns to its value before the first
    rejection.  Guarding gains as well as losses matters: on a lattice slide with
    an abrupt release, guarding losses alone left FIRE 5e-3 (of the largest
    stress) off Euler where the drive step had carried pairs past their release
    and FIRE's inertia re-engaged them (tests/test_sliding.py).  Without
    ``branch``, or when no step changes the set, the iterates are bit-identical
    to the unguarded solver.

    Parameters
    ----------
    force_fn : callable
        ``force_fn(x) -> F``, arrays of shape (n, 2).
    x0 : ndarray, shape (n, 2)
        Starting state (warm start), not modified.
    step : float
        Overdamped step scale ``1 / lambda_max`` of the (preconditioned) Jacobian of
        ``-P F``, the same quantity as the Euler ``step``; the initial time step is
        ``dt0 = dt0_factor * sqrt(step)``.
    ftol : float
        Absolute tolerance on ``max_n |F_n|`` (the unpreconditioned residual).
    max_iter : int, optional
        Iteration cap (one force evaluation per iteration, plus the first).
    precondition : callable, optional
        Inverse mass ``P(F)``, symmetric positive (default identity).
    dt0_factor : float, optional
        dt0 * sqrt(lambda_max) (0.3, :ref:`model-relaxation`).
    dt_max_factor, dt_min_factor : float, optional
        dt_max = 10 dt0, dt_min = 0.02 dt0 (Guenole et al.).
    n_delay : int, optional
        N_delay, steps with positive power before dt may grow (20).
    f_inc, f_dec : float, optional
        Time-step growth and cut factors (1.1, 0.5).
    alpha0, f_alpha : float, optional
        alpha_start and its decay f_alpha (0.25, 0.99).
    max_move : float, optional
        Largest move of one node in one step, units of x (None: unlimited).
        Clipping is per node: one fast node never freezes the others.
    branch : callable, optional
        ``branch() -> ndarray of int``: the sorted, distinct labels of the
        constraints engaged at the state of the most recent ``force_fn`` call
        (e.g. the pillar pairs that carry force); it is called once after each
        force evaluation.  Turns the release guard on (None: off).

    Returns
    -------
    RelaxResult
        With the guard, ``crossings`` counts the accepted steps that changed the
        engaged set and ``rejected`` the rejected steps.
    """
    _check_common(step, ftol, max_iter, max_move)
    if branch is not None and not callable(branch):
        raise ValueError(f"branch: got {branch!r}; expected a callable or None")
    dt0, dt_max, dt_min = _fire_time_steps(step, dt0_factor, dt_max_factor,
                                           dt_min_factor)
    x = np.array(x0, dtype=float, copy=True)
    v = np.zeros_like(x)
    dt, alpha, n_pos = dt0, alpha0, 0
    it = 0
    crossings = rejected = 0
    dt_cross = max(dt_min, min(dt0, math.sqrt(step)))
    retry = False              # the last step was rejected (dt already cut)
    dt_before = None           # dt before the first rejection since a crossing
    F = _evaluate(force_fn, x, it)
    if isinstance(F, RelaxResult):
        return F
    engaged = None if branch is None else np.asarray(branch())

    def counted(result):
        if branch is None:
            return result
        return dataclasses.replace(result, crossings=crossings, rejected=rejected)

    while True:
        done = _finished(x, F, it, ftol, max_iter)
        if done is not None:
            return counted(done)
        x_next = x
        power = _dot(F, v)
        if power > 0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            n_pos = 0
            if it >= n_delay and not retry:
                dt = max(dt * f_dec, dt_min)
                alpha = alpha0
            if it > 0:
                back = (-0.5 * dt) * v
                if max_move is not None:
                    _clip_per_node(back, max_move)
                x_next = x + back
                v[:] = 0.0
        dx = _fire_move(F, v, dt, alpha, precondition, max_move)
        if x_next is x:
            x_next = x + dx
        else:
            x_next += dx
        # a pure forward-Euler step dt^2 P F from the accepted state: from rest,
        # without a half step back
        euler_step = retry or it == 0
        it += 1
        F_next = _evaluate(force_fn, x_next, it, x, F)
        if isinstance(F_next, RelaxResult):
            return counted(F_next)
        if branch is not None and np.isfinite(_dot(F_next, F_next)):
            engaged_next = np.asarray(branch())
            changed = not np.array_equal(engaged, engaged_next)
            if changed and not (euler_step and dt <= dt_cross):
                rejected += 1             # back to the accepted state, from rest
                v[:] = 0.0
                if dt_before is None:
                    dt_before = dt
                dt = max(dt * f_dec, dt_min)
                alpha, n_pos, retry = alpha0, 0, True
                continue
            if changed:
                crossings += 1
                if dt_before is not None:
                    dt = max(dt, dt_before)
                    dt_before = None
            engaged = engaged_next
        retry = False
        x, F = x_next, F_next


def _fire_time_steps(step, dt0_factor, dt_max_factor, dt_min_factor) -> tuple:
    """FIRE's ``(dt0, dt_max, dt_min)`` from the overdamped step scale (validated)."""
    if not (np.isfinite(dt0_factor) and dt0_factor > 0):
        raise ValueError(f"dt0_factor: got {dt0_factor!r}; expected a positive number")
    if not 0 < dt_min_factor <= 1 <= dt_max_factor:
        raise ValueError(f"dt_min_factor, dt_max_factor: got {dt_min_factor!r}, "
                         f"{dt_max_factor!r}; expected 0 < dt_min <= 1 <= dt_max")
    dt0 = dt0_factor * float(np.sqrt(step))
    return dt0, dt_max_factor * dt0, dt_min_factor * dt0


def _fire_move(F, v, dt, alpha, precondition, max_move):
    """One FIRE velocity update and move: ``v`` (updated in place) and ``dx = dt v``.

    ``v <- v + dt g`` with ``g = P F``, mixed towards ``g``:
    ``v <- (1 - alpha) v + alpha |v| g / |g|``; the move is clipped per node to
    ``max_move`` and the clipped nodes' velocity is the move actually made.
    """
    g = F if precondition is None else precondition(F)
    v += dt * g
    g_norm = math.sqrt(_dot(g, g))
    if g_norm > 0:
        v_norm = math.sqrt(_dot(v, v))
        v *= 1.0 - alpha
        v += (alpha * v_norm / g_norm) * g
    dx = dt * v
    if max_move is not None:
        over = _clip_per_node(dx, max_move)
        if over is not None:
            # The velocity is the move actually made: an unclipped v would keep
            # growing and the next half step back (-dt v / 2) would be unbounded.
            v[over] = dx[over] / dt
    return dx


#: The solver of laws that release continuously (the beam law), chosen by
#: benchmarks/bench_relax.py; :class:`fftpillar.sliding.Relaxation`'s default
#: ``"auto"`` takes Euler for laws that release abruptly
#: (:func:`fftpillar.sliding.resolve_solver`).
DEFAULT_SOLVER = "fire"

def lbfgs(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
          precondition=None, memory: int = 8,
          max_move: float | None = None) -> RelaxResult:
    """Limited-memory BFGS on the force alone (no energy, no line search).

    The quasi-Newton direction ``d = H F`` from the two-loop recursion over the last
    ``memory`` pairs ``s = x_{k+1} - x_k``, ``y = F_k - F_{k+1}`` (Nocedal, Math. Comp.
    35, 773 (1980); Liu & Nocedal, Math. Prog. 45, 503 (1989)), with the initial
    inverse Hessian ``H0 = gamma * step * P`` (``P`` the mass weighting, identity by
    default; ``gamma = s.y / y.H0 y`` of the newest pair).  The step ``x <- x + d`` is
    taken whole, clipped per node to ``max_move`` (the trust region that stands in
    for a line search, as in ASE's force-based LBFGS), and a pair is kept only if
    ``s.y > 0``.  When ``d`` is not a descent direction (``F.d <= 0``) the memory is
    dropped and the step restarts from ``step * P F``, the overdamped Euler step.
    With ``s.y > 0`` kept and a mass weighting whose symmetric part is positive,
    ``F.d = q.H0 q + sum_i rho_i (s_i.q_i)^2 >= 0`` (q, q_i the vectors of the first
    loop) whatever the force, friction and contacts included, so the restart is a
    guard against rounding and against an indefinite P (tests/test_solver_reference.py
    reaches it with one).  The solver
    is deterministic: the same ``x0`` and ``force_fn`` give bit-identical iterates.

    Parameters
    ----------
    force_fn : callable
        ``force_fn(x) -> F``, arrays of shape (n, 2).
    x0 : ndarray, shape (n, 2)
        Starting state (warm start), not modified.
    step : float
        Overdamped step scale ``1 / lambda_max`` of the (preconditioned) Jacobian of
        ``-P F`` (as for Euler): the first step and every restart are Euler steps.
    ftol : float
        Absolute tolerance on ``max_n |F_n|`` (the unpreconditioned residual).
    max_iter : int, optional
        Iteration cap (one force evaluation per iteration, plus the first).
    precondition : callable, optional
        Mass weighting ``P(F)``, symmetric positive (default identity).
    memory : int, optional
        Correction pairs kept (8).
    max_move : float, optional
        Largest move of one node in one step, units of x (None: unlimited); per node.

    Returns
    -------
    RelaxResult
    """
    _check_common(step, ftol, max_iter, max_move)
    if isinstance(memory, bool) or not isinstance(memory, int) or memory < 1:
        raise ValueError(f"memory: got {memory!r}; expected a positive integer")

    def h0(g):
        return step * (g if precondition is None else precondition(g))

    x = np.array(x0, dtype=float, copy=True)
    it = 0
    F = _evaluate(force_fn, x, it)
    if isinstance(F, RelaxResult):
        return F
    pairs = []                                # (s, y, 1 / s.y), oldest first
    gamma = 1.0
    while True:
        done = _finished(x, F, it, ftol, max_iter)
        if done is not None:
            return done
        q = F.copy()
        coef = []
        for s, y, rho in reversed(pairs):
            a = rho * _dot(s, q)
            coef.append(a)
            q -= a * y
        d = h0(q)
        d *= gamma
        for (s, y, rho), a in zip(pairs, reversed(coef)):
            d += (a - rho * _dot(y, d)) * s
        if not _dot(F, d) > 0:                # not a descent direction: restart
            pairs, gamma = [], 1.0
            d = h0(F)
        if max_move is not None:
            _clip_per_node(d, max_move)
        x_next = x + d
        it += 1
        F_next = _evaluate(force_fn, x_next, it, x, F)
        if isinstance(F_next, RelaxResult):
            return F_next
        y = F - F_next
        sy = _dot(d, y)
        if sy > 1e-12 * math.sqrt(_dot(d, d) * _dot(y, y)):
            pairs.append((d, y, 1.0 / sy))
            if len(pairs) > memory:
                pairs.pop(0)
            gamma = sy / _dot(y, h0(y))
        x, F = x_next, F_next


SOLVERS = {"euler": euler, "fire": fire, "lbfgs": lbfgs}
