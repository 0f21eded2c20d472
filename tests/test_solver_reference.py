"""The solvers of fftpillar.relax against independent hand iterations.

FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584 (2020), Algorithm 2 with the
half step back and semi-implicit Euler) and the two-loop L-BFGS with restarts
(Nocedal, Math. Comp. 35, 773 (1980)) are written out again here from their papers, as
plain scalar loops over a few nodes, and every iterate of the library's solver is
compared with them: ``solver(..., max_iter=k).x`` is the k-th iterate, because a
solver stops at the cap after exactly k steps and keeps no state between calls.
"""

import math

import numpy as np
import pytest

from fftpillar.relax import fire, lbfgs

# Iterates agree to rounding: the same operations, possibly in another order and
# with other reductions (einsum vs a Python sum), i.e. relative errors of a few ulp
# per step that grow at most linearly over the <= 80 steps compared here.
RTOL, ATOL = 1e-11, 1e-14


def _fire_reference(force, x0, *, step, n_iter, dt0_factor=0.3, dt_max_factor=10.0,
                    dt_min_factor=0.02, n_delay=20, f_inc=1.1, f_dec=0.5,
                    alpha0=0.25, f_alpha=0.99, max_move=None):
    """FIRE 2.0 iterates x_0 .. x_n_iter and the count of velocity restarts."""
    dt0 = dt0_factor * math.sqrt(step)
    dt_max, dt_min = dt_max_factor * dt0, dt_min_factor * dt0
    x = [list(map(float, row)) for row in x0]
    v = [[0.0, 0.0] for _ in x]
    dt, alpha, n_pos, restarts = dt0, alpha0, 0, 0
    out = [np.array(x)]

    def clip(moves):
        for m in moves:
            norm = math.hypot(*m)
            if max_move is not None and norm > max_move:
                m[0] *= max_move / norm
                m[1] *= max_move / norm
        return moves

    for it in range(n_iter):
        F = force(np.array(x)).tolist()
        P = sum(F[n][a] * v[n][a] for n in range(len(x)) for a in (0, 1))
        if P > 0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            n_pos = 0
            if it >= n_delay:
                dt = max(dt * f_dec, dt_min)
                alpha = alpha0
            if it > 0:                       # half step back, then stop
                restarts += 1
                back = clip([[-0.5 * dt * c for c in vn] for vn in v])
                x = [[x[n][a] + back[n][a] for a in (0, 1)] for n in range(len(x))]
                v = [[0.0, 0.0] for _ in x]
        v = [[v[n][a] + dt * F[n][a] for a in (0, 1)] for n in range(len(x))]
        v_norm = math.sqrt(sum(c * c for vn in v for c in vn))
        f_norm = math.sqrt(sum(c * c for fn in F for c in fn))
        if f_norm > 0:
            v = [[(1 - alpha) * v[n][a] + alpha * v_norm * F[n][a] / f_norm
                  for a in (0, 1)] for n in range(len(x))]
        dx = [[dt * c for c in vn] for vn in v]
        if max_move is not None:
            for n, m in enumerate(dx):
                if math.hypot(*m) > max_move:
                    clip([m])
                    v[n] = [m[0] / dt, m[1] / dt]   # the velocity is the move made
        x = [[x[n][a] + dx[n][a] for a in (0, 1)] for n in range(len(x))]
        out.append(np.array(x))
    return out, restarts


def _one_node_quadratic():
    """F(x) = -diag(k) (x - x*) on one node, stiffnesses 1 and 40 (condition 40)."""
    k = np.array([1.0, 40.0])
    xstar = np.array([[0.3, -0.2]])
    return (lambda x: -k * (x - xstar)), xstar, 1.0 / k.max()


@pytest.mark.parametrize("params", [
    {},                                                  # the literature defaults
    {"dt0_factor": 1.5, "n_delay": 5, "alpha0": 0.4},    # FIRE's driver defaults
    {"n_delay": 3, "max_move": 0.02},                    # clipped moves and restarts
    {"n_delay": 2, "dt_min_factor": 0.6, "dt_max_factor": 1.2},  # dt at its bounds
])
def test_fire_follows_fire2_iterate_by_iterate(params):
    force, xstar, step = _one_node_quadratic()
    x0 = np.array([[1.0, 0.5]])
    n = 80
    ref, restarts = _fire_reference(force, x0, step=step, n_iter=n, **params)
    assert restarts >= 1             # the half step back is exercised on this case
    for k in (0, 1, 2, 5, 10, 20, 30, 40, 60, n):
        res = fire(force, x0, step=step, ftol=1e-300, max_iter=k, **params)
        assert res.iterations == k
        np.testing.assert_allclose(res.x, ref[k], rtol=RTOL, atol=ATOL, err_msg=f"k={k}")


def _lbfgs_reference(force, x0, *, step, n_iter, memory, P=None):
    """L-BFGS iterates and restart count, textbook two-loop, H0 = gamma step P."""
    P = np.eye(np.size(x0)) if P is None else P
    x = np.asarray(x0, float).ravel().copy()
    F = force(x.reshape(-1, 2)).ravel()
    S, Y, gamma, restarts = [], [], 1.0, 0
    out = [x.reshape(-1, 2).copy()]
    for _ in range(n_iter):
        q = F.copy()
        a = []
        for s, y in zip(reversed(S), reversed(Y)):
            ai = (s @ q) / (s @ y)
            a.append(ai)
            q = q - ai * y
        d = gamma * step * (P @ q)
        for (s, y), ai in zip(zip(S, Y), reversed(a)):
            d = d + (ai - (y @ d) / (s @ y)) * s
        if F @ d <= 0:                       # not a descent direction: restart
            restarts += bool(S)              # (with no pair, d is the Euler step anyway)
            S, Y, gamma = [], [], 1.0
            d = step * (P @ F)
        x = x + d
        F_new = force(x.reshape(-1, 2)).ravel()
        y = F - F_new
        if d @ y > 1e-12 * np.linalg.norm(d) * np.linalg.norm(y):
            S, Y = (S + [d])[-memory:], (Y + [y])[-memory:]
            gamma = (d @ y) / (step * (y @ (P @ y)))
        F = F_new
        out.append(x.reshape(-1, 2).copy())
    return out, restarts


def _rotational(n=3, spin=2.5, seed=1):
    """A linear force with a strong antisymmetric (non-gradient) part, like friction."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((2 * n, 2 * n)))
    A = Q @ np.diag(np.linspace(1.0, 6.0, 2 * n)) @ Q.T
    W = rng.standard_normal((2 * n, 2 * n))
    M = A + spin * (W - W.T) / 2
    xstar = rng.standard_normal((n, 2))
    return lambda x: -(M @ (x - xstar).reshape(-1)).reshape(-1, 2), xstar, A


@pytest.mark.parametrize("memory", [1, 2, 5])
def test_lbfgs_follows_the_two_loop_recursion_with_its_memory(memory):
    # A gradient force (spin 0): no restart, so the iterates test the two loops
    # and the memory alone.  memory=1 and memory=5 give different iterates from the
    # third step on, so a solver ignoring `memory` fails one of these cases.
    force, xstar, A = _rotational(n=4, spin=0.0)
    x0 = np.zeros_like(xstar)
    step = 1.0 / 6.0
    n = 12
    ref, restarts = _lbfgs_reference(force, x0, step=step, n_iter=n, memory=memory)
    assert restarts == 0
    other, _ = _lbfgs_reference(force, x0, step=step, n_iter=n, memory=memory % 5 + 1)
    assert np.abs(other[n] - ref[n]).max() > 1e-6      # the memory matters here
    for k in range(n + 1):
        res = lbfgs(force, x0, step=step, ftol=1e-300, max_iter=k, memory=memory)
        np.testing.assert_allclose(res.x, ref[k], rtol=RTOL, atol=ATOL, err_msg=f"k={k}")


def test_lbfgs_restarts_when_the_direction_is_not_descent():
    # With a mass weighting P whose symmetric part is positive (semi)definite, the
    # two-loop direction is always descent: F.H F = (W F).H0 (W F) + sum rho (s.F)^2
    # >= 0 for the BFGS update with s.y > 0 (which the solver enforces).  The restart
    # is therefore a guard, reached only through an indefinite P (or rounding); this
    # P = diag(1, -0.05) on one node reaches it 14 times in 30 steps, with the residual
    # still O(0.1).  There the step must be the Euler step step * P F.
    B = np.diag([1.0, -0.05])
    k = np.array([1.0, 2.0])

    def force(x):
        return -k * x

    def precondition(F):
        return F @ B.T

    x0, step, n = np.array([[1.0, 1.0]]), 0.2, 30
    ref, restarts = _lbfgs_reference(force, x0, step=step, n_iter=n, memory=8, P=B)
    assert restarts >= 10
    euler_steps = [j for j in range(1, n) if np.allclose(
        ref[j + 1] - ref[j], step * precondition(force(ref[j])), rtol=1e-12, atol=0)]
    assert euler_steps and min(np.abs(force(ref[j])).max() for j in euler_steps) > 1e-2
    for j in range(n + 1):
        res = lbfgs(force, x0, step=step, ftol=1e-300, max_iter=j, memory=8,
                    precondition=precondition)
        np.testing.assert_allclose(res.x, ref[j], rtol=RTOL, atol=ATOL, err_msg=f"j={j}")
