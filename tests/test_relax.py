"""Tests of the relaxation solvers on problems with known answers."""

import dataclasses
import inspect
import math

import numpy as np
import pytest

from fftpillar import relax
from fftpillar.relax import SOLVERS, euler, node_norms


def _quadratic(n=20, seed=0):
    """F(x) = -A (x - x*) with A symmetric positive definite, condition ~ 10."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((2 * n, 2 * n)))
    A = Q @ np.diag(np.linspace(1.0, 10.0, 2 * n)) @ Q.T
    xstar = rng.standard_normal((n, 2))

    def force(x):
        return -(A @ (x - xstar).reshape(-1)).reshape(-1, 2)

    return force, xstar, A


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_quadratic_minimum(name):
    force, xstar, A = _quadratic()
    res = SOLVERS[name](force, np.zeros_like(xstar), step=0.1, ftol=1e-10, max_iter=10_000)
    assert res.converged and res.residual <= 1e-10
    # |x - x*| <= |F| / lambda_min(A) = 1e-10 per component (lambda_min = 1).
    np.testing.assert_allclose(res.x, xstar, atol=2e-10)


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_iteration_cap_reports_not_converged(name):
    force, xstar, _ = _quadratic()
    res = SOLVERS[name](force, np.zeros_like(xstar), step=0.1, ftol=1e-10, max_iter=1)
    assert not res.converged
    assert res.iterations == 1
    assert "not converged" in res.message


def test_euler_rate_matches_theory():
    # Scalar-per-node decay F = -k x: Euler contracts by (1 - step*k) each iteration.
    k, step = 2.0, 0.1
    res = euler(lambda x: -k * x, np.ones((3, 2)), step=step, ftol=1e-8, max_iter=10_000)
    expected = int(np.ceil(np.log(1e-8 / (k * np.sqrt(2))) / np.log(1 - step * k)))
    assert res.iterations == expected


def test_non_finite_residual_stops_with_node():
    def force(x):
        F = -x.copy()
        F[3, 1] = np.nan
        return F
    res = euler(force, np.ones((5, 2)), step=0.1, ftol=1e-8)
    assert not res.converged and res.iterations == 0
    assert "node 3" in res.message and "iteration 0" in res.message


def test_bad_parameters():
    with pytest.raises(ValueError, match="step"):
        euler(lambda x: -x, np.ones((2, 2)), step=-1.0, ftol=1e-8)
    with pytest.raises(ValueError, match="ftol"):
        euler(lambda x: -x, np.ones((2, 2)), step=0.1, ftol=0.0)


def test_fire_beats_euler_on_an_ill_conditioned_quadratic():
    # condition number 1e4: Euler needs ~kappa ln(1/tol) iterations, FIRE far fewer
    # (measured 85219 vs 15208 at n = 30)
    rng = np.random.default_rng(1)
    n = 10
    Q, _ = np.linalg.qr(rng.standard_normal((2 * n, 2 * n)))
    A = Q @ np.diag(np.geomspace(1e-4, 1.0, 2 * n)) @ Q.T
    xstar = rng.standard_normal((n, 2))

    def force(x):
        return -(A @ (x - xstar).reshape(-1)).reshape(-1, 2)

    e = euler(force, np.zeros_like(xstar), step=1.0, ftol=1e-8, max_iter=500_000)
    f = SOLVERS["fire"](force, np.zeros_like(xstar), step=1.0, ftol=1e-8)
    assert e.converged and f.converged
    assert f.iterations * 4 < e.iterations


def test_fire_mass_weighting_by_the_inverse_removes_the_conditioning():
    # P = A^-1 makes every mode unit stiffness (lambda_max(P A) = 1, step 1): the
    # iteration count is that of the identity problem, below the unweighted one.
    force, xstar, A = _quadratic(seed=2)
    Ainv = np.linalg.inv(A)
    plain = SOLVERS["fire"](force, np.zeros_like(xstar), step=0.1, ftol=1e-10)
    res = SOLVERS["fire"](force, np.zeros_like(xstar), step=1.0, ftol=1e-10,
                          precondition=lambda F: (Ainv @ F.reshape(-1)).reshape(-1, 2))
    ident = SOLVERS["fire"](lambda x: -(x - xstar), np.zeros_like(xstar), step=1.0,
                            ftol=1e-10 / 10)  # |A^-1| <= 1: a tenth of the tolerance
    assert res.converged and res.iterations < plain.iterations
    assert res.iterations <= ident.iterations
    # |x - x*| <= |F| / lambda_min(A) = 1e-10 per node (lambda_min = 1)
    np.testing.assert_allclose(res.x, xstar, atol=2e-10)


def test_fire_clips_each_node_not_the_global_step():
    # One node with a huge force: its move is capped, the others move freely.
    F0 = np.full((4, 2), 1e-3)
    F0[2] = (1e3, 0.0)
    res_free = SOLVERS["fire"](lambda x: F0.copy(), np.zeros((4, 2)), step=1.0,
                               ftol=1e-12, max_iter=1)
    res_clip = SOLVERS["fire"](lambda x: F0.copy(), np.zeros((4, 2)), step=1.0,
                               ftol=1e-12, max_iter=1, max_move=0.01)
    assert np.linalg.norm(res_clip.x[2]) == pytest.approx(0.01)
    keep = [0, 1, 3]
    np.testing.assert_array_equal(res_clip.x[keep], res_free.x[keep])
    assert np.all(np.abs(res_free.x[keep]) > 0)


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_non_finite_residual_stops_every_solver(name):
    def force(x):
        F = -x.copy()
        if np.any(x != 1.0):
            F[1, 0] = np.inf
        return F
    res = SOLVERS[name](force, np.ones((3, 2)), step=0.1, ftol=1e-8)
    assert not res.converged and res.iterations == 1 and np.isnan(res.residual)
    assert "node 1" in res.message and "iteration 1" in res.message


def test_fire_bad_parameters():
    fire = SOLVERS["fire"]
    with pytest.raises(ValueError, match="dt0_factor"):
        fire(lambda x: -x, np.ones((2, 2)), step=0.1, ftol=1e-8, dt0_factor=0.0)
    with pytest.raises(ValueError, match="max_move"):
        fire(lambda x: -x, np.ones((2, 2)), step=0.1, ftol=1e-8, max_move=-1.0)
    with pytest.raises(ValueError, match="step"):
        fire(lambda x: -x, np.ones((2, 2)), step=0.0, ftol=1e-8)


def test_fire_moves_every_node_by_at_most_max_move_also_on_restarts():
    # A stiff non-convex force (a washboard) with a steep step scale: the unclipped
    # velocity would grow without bound, and the half step back of a restart used to
    # apply it unclipped (a jump of ~400 spacings on a fuzz case).  Each iteration is
    # a back step of <= max_move / 2 plus a move of <= max_move.
    rng = np.random.default_rng(3)
    x0 = rng.standard_normal((30, 2))
    seen = []

    def force(x):
        seen.append(x.copy())
        return -np.sin(50 * x) * 1e3 - 0.01 * x

    max_move = 1e-3
    res = SOLVERS["fire"](force, x0, step=1.0, ftol=1e-12, max_iter=300,
                          max_move=max_move)
    moves = [np.sqrt(((b - a) ** 2).sum(axis=1)).max() for a, b in zip(seen, seen[1:])]
    assert max(moves) <= 1.5 * max_move * (1 + 1e-12)
    assert res.iterations == len(seen) - 1


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_force_function_overflow_ends_the_relaxation_not_converged(name):
    # A force function refuses states out of its range with OverflowError: the
    # solver returns the last state it has a force for, with the reason.
    def force(x):
        if np.abs(x).max() > 5.0:
            raise OverflowError("state out of the pair-search range")
        return np.ones_like(x)              # pushes every node away forever

    res = SOLVERS[name](force, np.zeros((3, 2)), step=0.5, ftol=1e-8)
    assert not res.converged and "out of the pair-search range" in res.message
    assert np.abs(res.x).max() <= 5.0 and np.all(res.force == 1.0)
    assert res.residual == pytest.approx(np.sqrt(2)) and res.out_of_range
    res = SOLVERS[name](force, np.full((3, 2), 6.0), step=0.5, ftol=1e-8)
    assert not res.converged and res.iterations == 0 and res.residual == np.inf
    assert res.out_of_range


# ------------------------------------------------------------------ L-BFGS
def _ill_conditioned(n=30, cond=1e4, seed=3):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((2 * n, 2 * n)))
    A = Q @ np.diag(np.geomspace(1.0, cond, 2 * n)) @ Q.T
    xstar = rng.standard_normal((n, 2))
    return (lambda x: -(A @ (x - xstar).reshape(-1)).reshape(-1, 2)), xstar, A


def test_lbfgs_beats_fire_on_an_ill_conditioned_quadratic():
    # A quadratic is where quasi-Newton is exact in the limit: with 60 unknowns and
    # memory 8 it must still need far fewer force evaluations than FIRE (measured:
    # 1030 against 30881 iterations; Euler does not converge in 1e5), and reach the
    # same minimum.
    force, xstar, A = _ill_conditioned()
    step = 1.0 / np.linalg.eigvalsh(A).max()
    kw = dict(step=step, ftol=1e-8, max_iter=100_000)
    lb = SOLVERS["lbfgs"](force, np.zeros_like(xstar), **kw)
    fi = SOLVERS["fire"](force, np.zeros_like(xstar), **kw)
    assert lb.converged and fi.converged
    assert lb.iterations * 10 < fi.iterations          # measured 30x: margin 3
    # |x - x*| <= |F| / lambda_min = 1e-8 per node
    np.testing.assert_allclose(lb.x, xstar, atol=2e-8)


def test_lbfgs_with_the_exact_inverse_as_h0_converges_at_once():
    # H0 = step * P with P = A^-1 / step makes the first quasi-Newton step Newton's.
    force, xstar, A = _ill_conditioned(n=10, cond=1e3)
    Ainv = np.linalg.inv(A)
    step = 0.5
    res = SOLVERS["lbfgs"](force, np.zeros_like(xstar), step=step, ftol=1e-9,
                           precondition=lambda F: (Ainv @ F.reshape(-1)).reshape(-1, 2)
                           / step)
    assert res.converged and res.iterations == 1


def test_lbfgs_is_deterministic_clips_per_node_and_validates():
    force, xstar, A = _quadratic()
    kw = dict(step=0.1, ftol=1e-10, max_iter=500, max_move=0.05)
    a = SOLVERS["lbfgs"](force, np.zeros_like(xstar), **kw)
    b = SOLVERS["lbfgs"](force, np.zeros_like(xstar), **kw)
    assert a.converged and np.array_equal(a.x, b.x) and a.iterations == b.iterations
    # one clipped step moves no node by more than max_move
    one = SOLVERS["lbfgs"](force, np.zeros_like(xstar), step=10.0, ftol=1e-10,
                           max_iter=1, max_move=0.05)
    assert np.sqrt((one.x ** 2).sum(axis=1)).max() <= 0.05 * (1 + 1e-12)
    with pytest.raises(ValueError, match="memory"):
        SOLVERS["lbfgs"](force, np.zeros_like(xstar), step=0.1, ftol=1e-9, memory=0)
    with pytest.raises(ValueError, match="max_move"):
        SOLVERS["lbfgs"](force, np.zeros_like(xstar), step=0.1, ftol=1e-9, max_move=-1.0)


# ----------------------------------------------------------- release guard
class _Release:
    """One node (x component) on a substrate spring K towards X, plus a pair spring
    k that resists (F = -k x) while x < x_rel and releases abruptly (F = 0) beyond.

    Equilibria: engaged x_e = K X / (K + k) if x_e < x_rel; released X if X >= x_rel.
    ``branch()`` reports the pair (label 0) when the last state evaluated had it
    engaged, as the model's ``force_fn.engaged_keys`` does.
    """

    def __init__(self, x_rel, K=1.0, k=1.0, X=1.0):
        self.x_rel, self.K, self.k, self.X = x_rel, K, k, X
        self.last = None

    def __call__(self, x):
        on = x[0, 0] < self.x_rel
        self.last = np.array([0]) if on else np.empty(0, np.int64)
        F = -self.K * x
        F[0, 0] += self.K * self.X - (self.k * x[0, 0] if on else 0.0)
        return F

    def branch(self):
        return self.last


# The driver's FIRE parameters (SOLVERS["fire"].driver_defaults): large steps,
# little damping.
DRIVER = dict(dt0_factor=1.5, n_delay=5, alpha0=0.4)
STEP = 0.5  # 1 / lambda_max = 1 / (K + k)


def test_guarded_fire_keeps_the_engaged_branch_where_plain_fire_jumps():
    # Bistable: x_e = 0.5 < x_rel = 0.7 <= X = 1.  The overdamped flow from 0 rises
    # monotonically to x_e; FIRE's first passage overshoots x_e by one step, past
    # x_rel, and lands on the released equilibrium X (measured: 1.0).
    f = _Release(0.7)
    x0 = np.zeros((1, 2))
    ref = euler(f, x0, step=STEP, ftol=1e-10)
    plain = SOLVERS["fire"](f, x0, step=STEP, ftol=1e-10, **DRIVER)
    guarded = SOLVERS["fire"](f, x0, step=STEP, ftol=1e-10, branch=f.branch, **DRIVER)
    # |x - x_eq| <= ftol / (K + k) = 5e-11 on either branch
    assert ref.converged and ref.x[0, 0] == pytest.approx(0.5, abs=1e-10)
    assert plain.converged and plain.x[0, 0] == pytest.approx(1.0, abs=1e-10)
    assert guarded.converged and guarded.x[0, 0] == pytest.approx(0.5, abs=1e-10)
    assert guarded.rejected >= 1 and guarded.crossings == 0
    assert plain.rejected == plain.crossings == 0          # no guard, no counts


def test_guarded_fire_crosses_when_the_overdamped_flow_does():
    # x_rel = 0.4 < x_e = 0.5: no engaged equilibrium, the flow itself releases.
    # The guard must not hold the state at the release: it converges to X.
    f = _Release(0.4)
    res = SOLVERS["fire"](f, np.zeros((1, 2)), step=STEP, ftol=1e-10, branch=f.branch,
                          **DRIVER)
    assert res.converged and res.x[0, 0] == pytest.approx(1.0, abs=1e-10)
    assert res.crossings == 1 and res.rejected >= 1
    assert res.iterations < 300          # the rejections cost tens, not thousands


def test_guarded_fire_does_not_re_engage_on_the_released_side():
    # Start released at x = 2 (> X = 1 > x_rel = 0.9): the flow decreases
    # monotonically to X.  Plain FIRE overshoots below x_rel, where the pair force
    # jumps back on, and ends engaged at 0.5 (measured); gains are guarded too.
    f = _Release(0.9)
    x0 = np.array([[2.0, 0.0]])
    ref = euler(f, x0, step=STEP, ftol=1e-10)
    plain = SOLVERS["fire"](f, x0, step=STEP, ftol=1e-10, **DRIVER)
    guarded = SOLVERS["fire"](f, x0, step=STEP, ftol=1e-10, branch=f.branch, **DRIVER)
    assert ref.x[0, 0] == pytest.approx(1.0, abs=1e-10)
    assert plain.x[0, 0] == pytest.approx(0.5, abs=1e-10)
    assert guarded.converged and guarded.x[0, 0] == pytest.approx(1.0, abs=1e-10)
    assert guarded.rejected >= 1 and guarded.crossings == 0


def test_guarded_fire_is_bit_identical_when_the_branch_never_changes():
    force, xstar, _ = _quadratic()
    keys = np.array([3, 7, 11])
    a = SOLVERS["fire"](force, np.zeros_like(xstar), step=0.1, ftol=1e-10, **DRIVER)
    b = SOLVERS["fire"](force, np.zeros_like(xstar), step=0.1, ftol=1e-10,
                        branch=lambda: keys, **DRIVER)
    assert a.iterations == b.iterations and b.rejected == b.crossings == 0
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.force, b.force)


def test_guarded_fire_counts_rejections_as_iterations():
    # Every force evaluation is an iteration, rejected or not.
    f = _Release(0.7)
    calls = []

    def force(x):
        calls.append(1)
        return f(x)
    res = SOLVERS["fire"](force, np.zeros((1, 2)), step=STEP, ftol=1e-10,
                          branch=f.branch, **DRIVER)
    assert res.iterations == len(calls) - 1


def test_fire_branch_must_be_callable():
    with pytest.raises(ValueError, match="branch"):
        SOLVERS["fire"](lambda x: -x, np.ones((2, 2)), step=0.1, ftol=1e-8,
                        branch=[1, 2])


# ------------------------------------------------------- FIRE 2.0 by hand
def test_two_fire_steps_by_hand_on_a_one_node_quadratic():
    # F = -k (x - x*), k = (1, 40), from rest, step = 1 / 40.  Step 1 from rest:
    # power 0, no dt change (iteration 0 < N_delay), no half step back; v = dt F0 and
    # the mixing leaves it (|v| g/|g| = v), so x1 = x0 + dt^2 F0.  Step 2:
    # F1 = (1 - k dt^2) F0 per component.
    k, xstar, x0 = np.array([1.0, 40.0]), np.array([[0.3, -0.2]]), np.array([[1.0, 0.5]])
    step = 1.0 / 40.0

    def force(x):
        return -k * (x - xstar)
    F0 = force(x0)
    # literature defaults: dt = 0.3 sqrt(step), alpha = 0.25; at step 2 the power
    # dt F1.F0 > 0 (k dt^2 = 0.00225, 0.09 < 1), n_pos = 1 <= N_delay: dt, alpha
    # stay, v = dt (F0 + F1) mixed towards F1.
    dt, alpha = 0.3 * math.sqrt(step), 0.25
    x1 = x0 + dt * dt * F0
    F1 = force(x1)
    v = dt * (F0 + F1)
    v = (1 - alpha) * v + alpha * np.linalg.norm(v) * F1 / np.linalg.norm(F1)
    x2 = x1 + dt * v
    # the driver's defaults: dt = 1.5 sqrt(step): k dt^2 = 2.25 on the stiff axis, so
    # F1 reverses there and the power is negative at step 2: a restart, with the half
    # step back x1 - dt v / 2 (v = dt F0), then from rest v = dt F1.
    dtd = 1.5 * math.sqrt(step)
    x1d = x0 + dtd * dtd * F0
    F1d = force(x1d)
    assert float(np.sum(F1d * F0)) < 0
    x2d = x1d - 0.5 * dtd * dtd * F0 + dtd * dtd * F1d
    # The same operations up to their order: a few ulp on values of order 1.
    tol = dict(rtol=1e-13, atol=1e-15)
    for kw, (a, b) in (({}, (x1, x2)), (SOLVERS["fire"].driver_defaults, (x1d, x2d))):
        one = SOLVERS["fire"](force, x0, step=step, ftol=1e-300, max_iter=1, **kw)
        two = SOLVERS["fire"](force, x0, step=step, ftol=1e-300, max_iter=2, **kw)
        np.testing.assert_allclose(one.x, a, **tol)
        np.testing.assert_allclose(two.x, b, **tol)


# -------------------------------------------------- the loop and its seam
def _trace():
    seen = []

    def observer(it, x, F, residual):
        seen.append((it, x.copy(), F.copy(), residual))
    return seen, observer


def _same(a, b):
    assert (a.iterations, a.converged, a.message, a.out_of_range, a.crossings,
            a.rejected) == (b.iterations, b.converged, b.message, b.out_of_range,
                            b.crossings, b.rejected)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.residual, b.residual)


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_an_observer_sees_every_iteration_and_changes_nothing(name):
    force, xstar, _ = _quadratic()
    kw = dict(step=0.1, ftol=1e-10, max_iter=10_000)
    plain = SOLVERS[name](force, np.zeros_like(xstar), **kw)
    seen, observer = _trace()
    other, count = _trace()
    watched = SOLVERS[name](force, np.zeros_like(xstar), observers=[observer, count], **kw)
    _same(plain, watched)
    assert [s[0] for s in seen] == list(range(plain.iterations + 1))
    assert len(other) == len(seen)
    for _, x, F, residual in seen:                 # the pairs the solver kept
        np.testing.assert_array_equal(F, force(x))
        assert residual == node_norms(F).max()
    np.testing.assert_array_equal(seen[-1][1], plain.x)
    assert seen[-1][3] == plain.residual and seen[0][3] > 1.0   # |F(0)| ~ |A x*|


def test_an_observer_sees_the_kept_state_on_a_rejected_fire_step():
    # With the release guard, a rejected step is an iteration at the state FIRE
    # stays at: exactly `rejected` observed iterations repeat the previous state.
    f = _Release(0.7)
    seen, observer = _trace()
    res = SOLVERS["fire"](f, np.zeros((1, 2)), step=STEP, ftol=1e-10, branch=f.branch,
                          observers=[observer], **DRIVER)
    _same(res, SOLVERS["fire"](f, np.zeros((1, 2)), step=STEP, ftol=1e-10,
                               branch=f.branch, **DRIVER))
    assert [s[0] for s in seen] == list(range(res.iterations + 1))
    stays = sum(np.array_equal(a[1], b[1]) for a, b in zip(seen, seen[1:]))
    assert res.rejected >= 1 and stays == res.rejected


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_observers_on_runs_that_stop(name):
    def refusing(x):
        if np.abs(x).max() > 5.0:
            raise OverflowError("out of range")
        return np.ones_like(x)

    def non_finite(x):
        F = -x.copy()
        if np.any(x != 1.0):
            F[1, 0] = np.inf
        return F
    seen, observer = _trace()
    res = SOLVERS[name](refusing, np.zeros((3, 2)), step=0.5, ftol=1e-8,
                        observers=[observer])
    assert res.out_of_range and [s[0] for s in seen] == list(range(res.iterations + 1))
    seen, observer = _trace()
    res = SOLVERS[name](non_finite, np.ones((3, 2)), step=0.1, ftol=1e-8,
                        observers=[observer])
    assert [s[0] for s in seen] == [0, 1] and math.isnan(seen[-1][3])
    with pytest.raises(ValueError, match="observers"):
        SOLVERS[name](non_finite, np.ones((3, 2)), step=0.1, ftol=1e-8, observers=[1])


_CALLER = {"force_fn", "x0", "step", "ftol", "max_iter", "precondition", "observers"}


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_every_solver_declares_the_parameters_of_its_function(name):
    # The Solver (what the driver and Relaxation read) and the public function
    # (what users call) agree on the names and the literature defaults.
    solver, function = SOLVERS[name], getattr(relax, name)
    sig = inspect.signature(function).parameters
    own = {n: p.default for n, p in sig.items() if n not in _CALLER}
    declared = {f.name: f.default for f in dataclasses.fields(solver.parameters)
                if f.name not in ("step", "precondition")}
    assert own == declared
    assert set(solver.options) == set(own) - {"max_move", "branch"}
    assert solver.accepts("max_move") == ("max_move" in own) == \
        (solver.driver_max_move is not None)
    assert solver.accepts("branch") == (name == "fire")
    assert set(solver.driver_defaults) <= set(solver.options)


@pytest.mark.parametrize("name, options", [
    ("fire", dict(dt0_factor=0.5, dt_max_factor=5.0, dt_min_factor=0.05, n_delay=3,
                  f_inc=1.2, f_dec=0.4, alpha0=0.3, f_alpha=0.95, max_move=0.05)),
    ("lbfgs", dict(memory=2, max_move=0.05)),
])
def test_the_functions_forward_every_parameter_to_their_solver(name, options):
    force, xstar, A = _quadratic(seed=4)
    Ainv = np.linalg.inv(A)

    def P(F):
        return (Ainv @ F.reshape(-1)).reshape(-1, 2)
    kw = dict(step=0.5, ftol=1e-9, max_iter=2000, precondition=P)
    by_function = getattr(relax, name)(force, np.zeros_like(xstar), **kw, **options)
    by_solver = SOLVERS[name](force, np.zeros_like(xstar), **kw, **options)
    _same(by_function, by_solver)
    default = SOLVERS[name](force, np.zeros_like(xstar), **kw)
    assert by_function.converged and by_function.iterations != default.iterations


def test_solver_options_are_checked_without_a_relaxation():
    fire = SOLVERS["fire"]
    fire.check_options({"n_delay": 3, "alpha0": 0.3})
    with pytest.raises(ValueError, match="dt0_factor: got -1"):
        fire.check_options({"dt0_factor": -1.0})
    with pytest.raises(TypeError, match="'bogus'"):
        fire.check_options({"bogus": 1})
    with pytest.raises(TypeError, match="'max_move'"):
        SOLVERS["euler"].check_options({"max_move": 1.0})
    with pytest.raises(TypeError, match="'step'"):
        fire.check_options({"step": 1.0})
    with pytest.raises(ValueError, match="memory"):
        SOLVERS["lbfgs"].check_options({"memory": 0})


@dataclasses.dataclass(frozen=True)
class _HalfParams:
    step: float
    precondition: object = None


def _half_step(p, x, F, evaluate):
    x_next = x + 0.5 * p.step * F
    return x_next, evaluate(x_next)


def test_a_new_solver_is_an_init_step_pair_the_loop_runs():
    # Euler at half the step, written as a Solver: the driver supplies convergence,
    # the iteration count, the cap, observers and the out-of-range stop.
    half = relax.Solver("half", _HalfParams, lambda p, x, F: p, _half_step)
    k, step = 2.0, 0.1
    res = half(lambda x: -k * x, np.ones((3, 2)), step=step, ftol=1e-8)
    # |F_n| = k sqrt(2) (1 - step k / 2)^n, as in test_euler_rate_matches_theory
    expected = int(np.ceil(np.log(1e-8 / (k * np.sqrt(2))) / np.log(1 - step * k / 2)))
    assert res.converged and res.iterations == expected
    capped = half(lambda x: -k * x, np.ones((3, 2)), step=step, ftol=1e-8, max_iter=3)
    assert not capped.converged and capped.iterations == 3
    assert "not converged after 3 iterations" in capped.message

    def refusing(x):
        if np.abs(x).max() > 1.2:
            raise OverflowError("beyond 1.2")
        return np.ones_like(x)
    res = half(refusing, np.ones((3, 2)), step=1.0, ftol=1e-8)
    # moves of 0.5 per iteration: 1.0 -> 1.5 is refused at iteration 1
    assert res.out_of_range and res.iterations == 0 and "beyond 1.2" in res.message
    np.testing.assert_array_equal(res.x, np.ones((3, 2)))
    assert half.options == () and not half.accepts("max_move")
    with pytest.raises(TypeError, match="memory"):
        half(refusing, np.ones((3, 2)), step=1.0, ftol=1e-8, memory=3)


# ------------------------------------------------------------------ stagnation
@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_a_residual_norm_that_overflows_stagnates_instead_of_running_to_max_iter(name):
    # Every component is finite (1e200) but the node norm overflows to inf, as in
    # a substrate with shear_modulus = 1e300: the residual can never reach ftol.
    # On main this ran all 100,000 iterations; it must stop after the window.
    def force(x):
        return np.full_like(x, 1e200)

    res = SOLVERS[name](force, np.zeros((3, 2)), step=1e-3, ftol=1.0, max_iter=100_000)
    assert not res.converged and res.stagnated
    assert res.iterations == relax.STAGNATION_WINDOW
    assert res.message.startswith("did not converge: stagnated at iteration 2000")


def test_a_constant_residual_stagnates_and_a_slow_but_steady_one_does_not():
    # F(x) = -c x with Euler step 1 shrinks the residual by the factor (1 - c) per
    # iteration.  c = 4e-7: 0.1 % takes ln(1/0.999)/4e-7 = 2501 > 2000 iterations,
    # so it stagnates exactly at the window; c = 2e-3: converges (from 1 to 1e-3
    # in ln(1e3)/2e-3 = 3454 iterations, longer than the window) untouched.
    x0 = np.ones((2, 2)) / np.sqrt(2)
    slow = euler(lambda x: -4e-7 * x, x0 * 1e6, step=1.0, ftol=1e-3, max_iter=10_000)
    assert slow.stagnated and slow.iterations == relax.STAGNATION_WINDOW
    steady = euler(lambda x: -2e-3 * x, x0 * 500.0, step=1.0, ftol=1e-3,
                   max_iter=10_000)
    assert steady.converged and not steady.stagnated
    assert steady.iterations > relax.STAGNATION_WINDOW
    # bit-identical to the same iteration without the test (pure recurrence)
    x = x0 * 500.0
    for _ in range(steady.iterations):
        x = x + 1.0 * (-2e-3 * x)
    assert np.array_equal(steady.x, x)


@pytest.mark.slow
def test_a_stagnated_increment_stops_the_run_and_says_so(tmp_path, monkeypatch, capsys):
    # The hang: the small example with shear_modulus = 1e300 ran each
    # increment to max_iter = 100,000 (20 min).  (Dense: 4 s alone, 2 min under
    # load; with FFT the residual is NaN at once, a different stop.)  Now: stopped (exit 3) after the
    # window, and summary.json says why.
    import json
    from fftpillar import cli, config
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    text = config.example_path("small").read_text()
    assert "shear_modulus = 0.67e6" in text
    case = tmp_path / "stiff.toml"
    case.write_text(text.replace("shear_modulus = 0.67e6", "shear_modulus = 1e300"))
    status = cli.main(["run", str(case), "-o", str(tmp_path / "out"),
                       "--max-increments", "1"])
    assert status == 3
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "stopped"
    assert "did not converge: stagnated at iteration 2000" in summary["message"]
    shown = capsys.readouterr()
    assert "stagnated" in shown.out + shown.err
