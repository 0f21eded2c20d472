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

Stagnation.  A relaxation whose best residual has not fallen by
:data:`STAGNATION_DROP` (0.1 %) in :data:`STAGNATION_WINDOW` (2,000) iterations
stops, not converged, with ``stagnated=True`` and a message starting "did not
converge: stagnated" (e.g. a substrate so stiff that the residual norm
overflows to inf while every component is finite: it can never reach ``ftol``,
and without this test each increment ran to ``max_iter``).  The window is far
above what converging runs need: the longest stretch without such a drop on the
small example was 8 iterations (Euler, L-BFGS) and 39 (FIRE without mass
weighting).  A run that converges is never stopped by it, so converged results
are bit-identical with and without the test; a run that crawls slower than 0.1 %
per 2,000 iterations would need over 10^6 iterations per e-fold and would end at
``max_iter`` (100,000) anyway.

Solvers (:data:`SOLVERS`, all ``solver(force_fn, x0, *, step, ftol, max_iter,
precondition=None, observers=(), ...) -> RelaxResult``):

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
    ``benchmarks/bench_relax.py`` (1 mm layers; committed results in
    ``benchmarks/results/relax.json``) it took 46, 76 and 64 iterations per
    increment at 10,665, 29,469 and 119,185 pillars against 594, 873 and 745 for
    the paper's Euler in the stiffness form (6.5x less time at 119,185).

``"lbfgs"``
    Limited-memory BFGS on the force alone, with the same mass weighting as H0 and
    per-node step clipping as its trust region (no energy is needed, so friction is
    allowed).  Opt-in: ``benchmarks/bench_relax.py`` measured it faster than FIRE
    (see the README), but the validation suite has not been run with it yet.

``step`` means the same for every solver: ``1 / lambda_max`` of the
(mass-weighted) Jacobian of ``-F``, the stable overdamped step scale.  No solver
keeps state between calls: the result is a function of ``force_fn`` and ``x0``
only (deterministic, bit-identical on repetition).

One loop, many solvers.  A private driver runs every solver: it evaluates the force
function (an ``OverflowError`` ends the run out of range), checks that the residual
is finite, tests convergence against ``ftol``, counts iterations against
``max_iter``, calls the observers and builds the :class:`RelaxResult`.  A solver is
a :class:`Solver`: a frozen dataclass of its parameters (the fields are its keyword
parameters with their literature defaults, validated on construction), an
``init(params, x, F) -> state`` and a ``step(state, x, F, evaluate) -> (x, F)`` that
makes one iteration with one force evaluation; the state is the solver's own small
dataclass.  :func:`euler`, :func:`fire` and :func:`lbfgs` are thin wrappers that
call their :class:`Solver`.  A Solver also declares which of the caller's options
it accepts (``max_move``, ``branch``) and the defaults the quasi-static driver
(:func:`fftpillar.sliding.relax_increment`) uses for it.

Observers.  ``observers`` is a sequence of callables ``observer(iteration, x, F,
residual)``, called by the driver once per iteration, ``iteration = 0, 1, ...,
result.iterations``, with the state the solver keeps after it (for a step the FIRE
release guard rejected, the state it stays at) and its ``max_n |F_n|`` (NaN if
non-finite), including the last one.  They must not modify ``x`` or ``F``; the
result does not depend on them (ASE's ``attach``; progress reporting, traces).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from . import _vec
from ._vec import dot as _dot

__all__ = ["RelaxResult", "Solver", "euler", "fire", "lbfgs", "node_norms", "SOLVERS",
           "DEFAULT_SOLVER", "STAGNATION_WINDOW", "STAGNATION_DROP"]

#: Iterations without a drop of the best residual by STAGNATION_DROP after which a
#: relaxation stops as stagnated (see the module docstring).
STAGNATION_WINDOW = 2000
#: The relative drop of the best residual that counts as progress.
STAGNATION_DROP = 1e-3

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
    stagnated : bool
        True when the solver stopped because its best residual had not fallen by
        :data:`STAGNATION_DROP` in :data:`STAGNATION_WINDOW` iterations (then
        ``converged`` is False and ``message`` starts "did not converge:
        stagnated").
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
    stagnated: bool = False


def node_norms(F) -> np.ndarray:
    """Euclidean norm of each node's vector, shape (n,), for F of shape (n, 2)."""
    F = np.asarray(F)
    return np.sqrt(np.einsum("na,na->n", F, F))


def _residual(F, iteration):
    """``(max_n |F_n|, message)``: the message names the iteration and the first
    non-finite node (the residual is then NaN), else it is None.

    One compiled pass (:func:`fftpillar._vec.max_norm`) for float64 (n, 2) arrays,
    bit-identical to the numpy reference that other arrays still take.
    """
    if isinstance(F, np.ndarray) and F.dtype == np.float64 and F.ndim == 2 \
            and F.shape[1] == 2:
        residual, bad, first = _vec.max_norm(F)
        if not bad:
            return residual, None
        return residual, (f"non-finite residual at iteration {iteration}, node {first} "
                          f"({bad} node(s) affected)")
    bad = _check_finite_force(F, iteration)
    return (float("nan") if bad else float(node_norms(F).max(initial=0.0))), bad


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


def _check_common(step, ftol, max_iter):
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step: got {step!r}; expected a positive finite step")
    if not (np.isfinite(ftol) and ftol > 0):
        raise ValueError(f"ftol: got {ftol!r}; expected a positive finite tolerance")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter: got {max_iter!r}; expected a non-negative integer")


def _check_max_move(max_move):
    if max_move is not None and not (np.isfinite(max_move) and max_move > 0):
        raise ValueError(f"max_move: got {max_move!r}; expected a positive move or None")


def _check_observers(observers) -> tuple:
    observers = tuple(observers)
    for ob in observers:
        if not callable(ob):
            raise ValueError(f"observers: got {ob!r} among them; expected callables "
                             "observer(iteration, x, F, residual)")
    return observers


#: Keyword parameters a caller of a solver sets for the problem at hand, not as
#: tuning (``step`` and ``precondition`` every solver takes; ``max_move`` and
#: ``branch`` those whose parameters have them).
CALL_PARAMETERS = ("step", "precondition", "max_move", "branch")

#: Fields of a solver's state that are reported in its RelaxResult when present.
_COUNTERS = ("crossings", "rejected")


@dataclass(frozen=True)
class Solver:
    """One relaxation method as the driver loop runs it.

    Calling a Solver relaxes: ``solver(force_fn, x0, *, step, ftol, max_iter=100_000,
    precondition=None, observers=(), **parameters) -> RelaxResult``, the same as its
    function (:func:`euler`, :func:`fire`, :func:`lbfgs`), whose docstrings describe
    the parameters.

    Parameters
    ----------
    name : str
        Key in :data:`SOLVERS`.
    parameters : type
        Frozen dataclass of the solver's keyword parameters: ``step``,
        ``precondition`` and its own, with their literature defaults; it validates
        them on construction (``ValueError`` naming the parameter).
    init : callable
        ``init(params, x, F) -> state``: the solver's state at the start state ``x``
        after its first force evaluation ``F``.
    step : callable
        ``step(state, x, F, evaluate) -> (x, F)``: one iteration from the kept state
        ``(x, F)``, with exactly one force evaluation ``evaluate(x_trial)``;
        returns the state to keep (the trial, or ``(x, F)`` itself when the solver
        rejects it) and updates ``state`` in place.  State fields named
        ``crossings`` or ``rejected`` are reported in the :class:`RelaxResult`.
    driver_defaults : mapping
        Values of the solver's options that the quasi-static driver
        (:func:`fftpillar.sliding.relax_increment`) uses instead of the literature
        defaults; ``Relaxation.options`` override them.
    driver_max_move : float or None
        That driver's default ``max_move``, a fraction of its length scale (the
        pillar radius R); None for a solver without ``max_move``.
    """

    name: str
    parameters: type
    init: Callable
    step: Callable
    driver_defaults: Mapping = field(default_factory=dict)
    driver_max_move: float | None = None

    def __post_init__(self):
        assert set(self.driver_defaults) <= set(self.options), self.name
        assert (self.driver_max_move is None) != self.accepts("max_move"), self.name

    @property
    def options(self) -> tuple:
        """Names of the tuning parameters (all but :data:`CALL_PARAMETERS`)."""
        return tuple(f.name for f in fields(self.parameters)
                     if f.name not in CALL_PARAMETERS)

    def accepts(self, name: str) -> bool:
        """Whether ``name`` is a keyword parameter of this solver (e.g. ``"branch"``)."""
        return name not in ("step", "precondition") and \
            name in {f.name for f in fields(self.parameters)}

    def check_options(self, options: Mapping) -> None:
        """Validate tuning parameters as a call would, without relaxing anything.

        Raises ``TypeError`` for a name the solver does not take and
        ``ValueError`` (naming it) for a value out of its range.
        """
        self._params(1.0, None, options)

    def _params(self, step, precondition, options):
        for name in options:
            if not self.accepts(name):
                raise TypeError(f"{self.name}: got an unexpected keyword argument "
                                f"{name!r}")
        return self.parameters(step=step, precondition=precondition, **options)

    def __call__(self, force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
                 precondition=None, observers=(), **options) -> RelaxResult:
        _check_common(step, ftol, max_iter)
        params = self._params(step, precondition, options)
        return _drive(self, params, force_fn, x0, ftol, max_iter,
                      _check_observers(observers))


class _Refused(Exception):
    """The force function refused a state (it raised OverflowError, the cause)."""


def _evaluator(force_fn):
    """``force_fn`` with its ``OverflowError`` turned into :class:`_Refused`."""
    def evaluate(x):
        try:
            return force_fn(x)
        except OverflowError as err:
            raise _Refused(str(err)) from err
    return evaluate


def _not_converged(it, residual, ftol):
    return (f"not converged after {it} iterations "
            f"(residual {residual:.3e} > ftol {ftol:.3e})")


def _stagnated(it, residual, ftol, best):
    return (f"did not converge: stagnated at iteration {it} (the best residual "
            f"{best:.3e} has not fallen by {STAGNATION_DROP:.1%} in "
            f"{STAGNATION_WINDOW} iterations; residual {residual:.3e} > ftol "
            f"{ftol:.3e})")


def _result(state, x, F, residual, it, converged, message, out_of_range=False,
            stagnated=False):
    counters = {k: getattr(state, k) for k in _COUNTERS if hasattr(state, k)}
    return RelaxResult(x, F, residual, it, converged, message,
                       out_of_range=out_of_range, stagnated=stagnated, **counters)


def _drive(solver, params, force_fn, x0, ftol, max_iter, observers) -> RelaxResult:
    """The one solver loop: evaluation, stop tests, observers and the result.

    Stops on a refused state (``OverflowError``: the last state with a force, or
    the start with ``residual = inf``), on a non-finite residual (naming the
    node), on convergence (``max|F| <= ftol``), at the iteration cap, and on
    stagnation (no drop of the best residual by STAGNATION_DROP in
    STAGNATION_WINDOW iterations).
    """
    evaluate = _evaluator(force_fn)
    x = np.array(x0, dtype=float, copy=True)
    try:
        F = evaluate(x)
    except _Refused as err:
        return RelaxResult(x, np.full_like(x, np.nan), float("inf"), 0, False,
                           f"state out of range at iteration 0: {err}",
                           out_of_range=True)
    state = solver.init(params, x, F)
    it = 0
    best, best_it = math.inf, 0
    while True:
        residual, bad = _residual(F, it)
        for observe in observers:
            observe(it, x, F, residual)
        if bad:
            return _result(state, x, F, residual, it, False, bad)
        if residual <= ftol:
            return _result(state, x, F, residual, it, True, "converged")
        if it >= max_iter:
            return _result(state, x, F, residual, it, False,
                           _not_converged(it, residual, ftol))
        if residual < best * (1.0 - STAGNATION_DROP):
            best, best_it = residual, it
        elif it - best_it >= STAGNATION_WINDOW:
            return _result(state, x, F, residual, it, False,
                           _stagnated(it, residual, ftol, best), stagnated=True)
        it += 1
        try:
            x, F = solver.step(state, x, F, evaluate)
        except _Refused as err:
            return _result(state, x, F, residual, it - 1, False,
                           f"state out of range at iteration {it}: {err}",
                           out_of_range=True)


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


# ------------------------------------------------------------------ Euler
@dataclass(frozen=True)
class _EulerParams:
    """Parameters of :func:`euler` (its state too: Euler keeps nothing else)."""

    step: float
    precondition: Callable | None = None


def _euler_init(p: _EulerParams, x, F) -> _EulerParams:
    return p


def _euler_step(p: _EulerParams, x, F, evaluate):
    """``x <- x + step P(F)``."""
    x_next = _vec.add_scaled(x, p.step, F if p.precondition is None else p.precondition(F))
    return x_next, evaluate(x_next)


def euler(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
          precondition=None, observers=()) -> RelaxResult:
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
    observers : sequence of callable, optional
        ``observer(iteration, x, F, residual)`` once per iteration (see the module
        docstring); they do not change the result.

    Returns
    -------
    RelaxResult
    """
    return EULER(force_fn, x0, step=step, ftol=ftol, max_iter=max_iter,
                 precondition=precondition, observers=observers)


# ------------------------------------------------------------------- FIRE
@dataclass(frozen=True)
class _FireParams:
    """Parameters of :func:`fire` (the paper's symbols there), validated."""

    step: float
    precondition: Callable | None = None
    dt0_factor: float = 0.3
    dt_max_factor: float = 10.0
    dt_min_factor: float = 0.02
    n_delay: int = 20
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha0: float = 0.25
    f_alpha: float = 0.99
    max_move: float | None = None
    branch: Callable | None = None

    def __post_init__(self):
        _check_max_move(self.max_move)
        if self.branch is not None and not callable(self.branch):
            raise ValueError(f"branch: got {self.branch!r}; expected a callable or None")
        if not (np.isfinite(self.dt0_factor) and self.dt0_factor > 0):
            raise ValueError(f"dt0_factor: got {self.dt0_factor!r}; expected a positive "
                             "number")
        if not 0 < self.dt_min_factor <= 1 <= self.dt_max_factor:
            raise ValueError(f"dt_min_factor, dt_max_factor: got {self.dt_min_factor!r}, "
                             f"{self.dt_max_factor!r}; expected 0 < dt_min <= 1 <= dt_max")


@dataclass
class _FireState:
    """FIRE's state between iterations (updated in place by :func:`_fire_step`)."""

    p: _FireParams
    dt_max: float
    dt_min: float
    dt_cross: float            # longest step from rest the guard lets cross
    v: np.ndarray              # velocity, shape (n, 2)
    dt: float
    alpha: float
    engaged: np.ndarray | None  # labels engaged at the kept state (guard only)
    n_pos: int = 0             # steps with positive power since the last restart
    it: int = 0                # iterations taken (rejected ones included)
    retry: bool = False        # the last step was rejected (dt already cut)
    dt_before: float | None = None  # dt before the first rejection since a crossing
    crossings: int = 0
    rejected: int = 0


def _fire_init(p: _FireParams, x, F) -> _FireState:
    dt0 = p.dt0_factor * float(np.sqrt(p.step))
    dt_min = p.dt_min_factor * dt0
    return _FireState(p, dt_max=p.dt_max_factor * dt0, dt_min=dt_min,
                      dt_cross=max(dt_min, min(dt0, math.sqrt(p.step))),
                      v=np.zeros_like(x), dt=dt0, alpha=p.alpha0,
                      engaged=None if p.branch is None else np.asarray(p.branch()))


def _fire_step(s: _FireState, x, F, evaluate):
    """One FIRE 2.0 iteration (the scheme in :func:`fire`), guarded with ``branch``."""
    p = s.p
    x_next = x
    power = _dot(F, s.v)
    if power > 0:
        s.n_pos += 1
        if s.n_pos > p.n_delay:
            s.dt = min(s.dt * p.f_inc, s.dt_max)
            s.alpha *= p.f_alpha
    else:
        s.n_pos = 0
        if s.it >= p.n_delay and not s.retry:
            s.dt = max(s.dt * p.f_dec, s.dt_min)
            s.alpha = p.alpha0
        if s.it > 0:
            back = (-0.5 * s.dt) * s.v
            if p.max_move is not None:
                _clip_per_node(back, p.max_move)
            x_next = x + back
            s.v[:] = 0.0
    dx = _fire_move(F, s.v, s.dt, s.alpha, p.precondition, p.max_move)
    if x_next is x:
        x_next = x + dx
    else:
        x_next += dx
    # a pure forward-Euler step dt^2 P F from the accepted state: from rest,
    # without a half step back
    euler_step = s.retry or s.it == 0
    s.it += 1
    F_next = evaluate(x_next)
    if p.branch is not None and np.isfinite(_dot(F_next, F_next)) \
            and _fire_rejects(s, euler_step):
        return x, F
    s.retry = False
    return x_next, F_next


def _fire_rejects(s: _FireState, euler_step: bool) -> bool:
    """The release guard after a step: True (and FIRE restarted) to reject it.

    A step that changed the engaged set is rejected unless it was a forward-Euler
    step from rest no longer than ``dt_cross``; an accepted change is a crossing.
    """
    p = s.p
    engaged_next = np.asarray(p.branch())
    changed = not np.array_equal(s.engaged, engaged_next)
    if changed and not (euler_step and s.dt <= s.dt_cross):
        s.rejected += 1                   # back to the accepted state, from rest
        s.v[:] = 0.0
        if s.dt_before is None:
            s.dt_before = s.dt
        s.dt = max(s.dt * p.f_dec, s.dt_min)
        s.alpha, s.n_pos, s.retry = p.alpha0, 0, True
        return True
    if changed:
        s.crossings += 1
        if s.dt_before is not None:
            s.dt = max(s.dt, s.dt_before)
            s.dt_before = None
    s.engaged = engaged_next
    return False


def fire(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
         precondition=None, dt0_factor: float = 0.3, dt_max_factor: float = 10.0,
         dt_min_factor: float = 0.02, n_delay: int = 20, f_inc: float = 1.1,
         f_dec: float = 0.5, alpha0: float = 0.25, f_alpha: float = 0.99,
         max_move: float | None = None, branch=None, observers=()) -> RelaxResult:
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
    observers : sequence of callable, optional
        ``observer(iteration, x, F, residual)`` once per iteration (see the module
        docstring); they do not change the result.

    Returns
    -------
    RelaxResult
        With the guard, ``crossings`` counts the accepted steps that changed the
        engaged set and ``rejected`` the rejected steps.
    """
    return FIRE(force_fn, x0, step=step, ftol=ftol, max_iter=max_iter,
                precondition=precondition, dt0_factor=dt0_factor,
                dt_max_factor=dt_max_factor, dt_min_factor=dt_min_factor,
                n_delay=n_delay, f_inc=f_inc, f_dec=f_dec, alpha0=alpha0,
                f_alpha=f_alpha, max_move=max_move, branch=branch,
                observers=observers)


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


# ----------------------------------------------------------------- L-BFGS
@dataclass(frozen=True)
class _LbfgsParams:
    """Parameters of :func:`lbfgs`, validated."""

    step: float
    precondition: Callable | None = None
    memory: int = 8
    max_move: float | None = None

    def __post_init__(self):
        _check_max_move(self.max_move)
        m = self.memory
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise ValueError(f"memory: got {m!r}; expected a positive integer")

    def h0(self, g):
        """The initial inverse Hessian without its scale: ``step * P(g)``."""
        return self.step * (g if self.precondition is None else self.precondition(g))


@dataclass
class _LbfgsState:
    """L-BFGS's memory between iterations (updated in place by :func:`_lbfgs_step`)."""

    p: _LbfgsParams
    pairs: list = field(default_factory=list)   # (s, y, 1 / s.y), oldest first
    gamma: float = 1.0                          # scale of H0, s.y / y.H0 y


def _lbfgs_init(p: _LbfgsParams, x, F) -> _LbfgsState:
    return _LbfgsState(p)


def _lbfgs_step(s: _LbfgsState, x, F, evaluate):
    """One L-BFGS iteration: the two-loop direction, a restart if not descending."""
    p = s.p
    q = F.copy()
    coef = []
    for sk, y, rho in reversed(s.pairs):
        a = rho * _dot(sk, q)
        coef.append(a)
        q -= a * y
    d = p.h0(q)
    d *= s.gamma
    for (sk, y, rho), a in zip(s.pairs, reversed(coef)):
        d += (a - rho * _dot(y, d)) * sk
    if not _dot(F, d) > 0:                # not a descent direction: restart
        s.pairs, s.gamma = [], 1.0
        d = p.h0(F)
    if p.max_move is not None:
        _clip_per_node(d, p.max_move)
    x_next = x + d
    F_next = evaluate(x_next)
    y = F - F_next
    sy = _dot(d, y)
    if sy > 1e-12 * math.sqrt(_dot(d, d) * _dot(y, y)):
        s.pairs.append((d, y, 1.0 / sy))
        if len(s.pairs) > p.memory:
            s.pairs.pop(0)
        s.gamma = sy / _dot(y, p.h0(y))
    return x_next, F_next


def lbfgs(force_fn, x0, *, step, ftol: float, max_iter: int = 100_000,
          precondition=None, memory: int = 8,
          max_move: float | None = None, observers=()) -> RelaxResult:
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
    observers : sequence of callable, optional
        ``observer(iteration, x, F, residual)`` once per iteration (see the module
        docstring); they do not change the result.

    Returns
    -------
    RelaxResult
    """
    return LBFGS(force_fn, x0, step=step, ftol=ftol, max_iter=max_iter,
                 precondition=precondition, memory=memory, max_move=max_move,
                 observers=observers)


# --------------------------------------------------------------- registry
#: Overdamped forward Euler (:func:`euler`).
EULER = Solver("euler", _EulerParams, _euler_init, _euler_step)

#: FIRE 2.0 (:func:`fire`).  Its driver defaults [choice, measured by
#: benchmarks/bench_relax.py on the theta = 5 deg, lam ~ 1.006 periodic cells with the
#: Fourier mass weighting, where they took ~45 instead of ~100 iterations per
#: increment with the literature values dt0 = 0.3 sqrt(step), N_delay = 20,
#: alpha0 = 0.25; the mass weighting makes the system well conditioned, so more
#: damping pays] and a step cap of R / 10.
FIRE = Solver("fire", _FireParams, _fire_init, _fire_step,
              driver_defaults={"dt0_factor": 1.5, "n_delay": 5, "alpha0": 0.4},
              driver_max_move=0.1)

#: Force-based L-BFGS (:func:`lbfgs`); the driver's step cap R / 20 is its trust
#: region (at R / 10 it left the overdamped branch of a multistable quartic case,
#: tests/test_sliding.py).
LBFGS = Solver("lbfgs", _LbfgsParams, _lbfgs_init, _lbfgs_step, driver_max_move=0.05)

#: The solvers by name.
SOLVERS = {"euler": EULER, "fire": FIRE, "lbfgs": LBFGS}

#: The solver of laws that release continuously (the beam law), chosen by
#: benchmarks/bench_relax.py; :class:`fftpillar.sliding.Relaxation`'s default
#: ``"auto"`` takes Euler for laws that release abruptly
#: (:func:`fftpillar.sliding.resolve_solver`).
DEFAULT_SOLVER = "fire"
