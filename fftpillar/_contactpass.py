"""The residual's contact part of one evaluation in compiled passes (numba).

:func:`contact_pass` does, for :meth:`fftpillar.model.Model.force_function`, what
the numpy path does in several passes and temporaries: the Verlet list's rebuild
test, the base positions, the separations (minimum image), the pair geometry of
:func:`fftpillar.laws.pair_geometry`, the pair law's force, engaged flag and (when
asked) stiffness, the accumulation onto both layers and the subtraction of the
restoring force.  One loop over the sites (finiteness and the largest move since
the list was built), one over the candidate pairs (:func:`pair_forces`, which
writes one force per pair into a buffer the caller may keep) and one over the
pairs and the sites that sums them (:func:`fftpillar._pairloops.residual_into`,
the sums of the numpy path).  The pair loop may run
as two halves on two threads (``runner``): each pair's numbers depend on that
pair alone and the sums are made afterwards in the pairs' order, so one thread
and two give the same bits.

The laws (``kind``, with the parameters ``prm`` that
:func:`fftpillar.contact.fused_law` takes from a law object):

``BENDING`` (:class:`fftpillar.laws.BendingLaw`)
    ``prm = [k, delta_rel, stick_offset, contact]``.
``BEAM`` (:class:`fftpillar.laws.BeamLaw`)
    ``prm = [k, friction, friction_mu, eps^2]``.
``QUARTIC`` (:class:`fftpillar.laws.QuarticLaw`)
    ``prm = [1e3 alpha, p1, p2, p3, p4, lobe start, lobe end, cut-off rule,
    transverse rule, alpha^2, alpha, 4 p1, 3 p2, 2 p3]``.
``TABLE`` (:class:`fftpillar.tablelaw.RodLaw`, :class:`~fftpillar.tablelaw.TableLaw`)
    the table's arrays, looked up per pair as :func:`fftpillar._tableloops.lookup`
    does (written out in the loop: :data:`_INLINE`), the offsets' cell from their
    bucket table (:func:`fftpillar._tableloops.offset_buckets`).

The physics is that of :mod:`fftpillar.laws` and :mod:`fftpillar.tablelaw`, whose
vectorised definitions stay the reference: every number here is computed with the
same float64 operations in the same order (no fused multiply-add: numba does not
contract without ``fastmath``), so the residual, the engaged flags and the
stiffnesses are bit-identical to the numpy path (tested in
tests/test_contactpass.py, for every law, on open patches and periodic cells).
A pair surely beyond 2R (``d^2 > 4R^2 (1 + 1e-12)``) gets the force +0 without
its law: its force is +-0 under every law, and adding +0 where the reference adds
+-0 changes no sum (a sum that starts at +0 is never -0), so no bit changes;
``np.hypot`` itself is called only near ``d = 2R`` and by the beam law, whose
force uses d.  Two things of the reference cannot be
written so, and the caller keeps the numpy
path for them: the minimum image of a periodic cell with non-orthogonal cell
vectors (``layer.minimum_image``), and ``rel @ e_x``, ``rel @ e_s``, ``n @ e_s``
for a sliding direction off the axes, which numpy hands to BLAS (whose kernels
may use fused multiply-adds, machine by machine).  Along an axis (e_s with
components in {0, +-1}) each of these products is exact and so is their sum, so
``r0 e0 + r1 e1`` here is the BLAS result whatever its order or contraction.

The passes are compiled on first use, cached on disk and release the GIL
(:func:`contact_pass` itself is Python: it runs them).  Shapes are not checked
here: the caller owns the arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._pairloops import residual_into
from ._tableloops import bucket_scale, grid_cell, offset_cell

__all__ = ["contact_pass", "pair_forces", "SPLIT_MIN_PAIRS", "BENDING", "BEAM",
           "QUARTIC", "TABLE", "OK", "STALE", "NONFINITE"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)
#: The per-pair helpers are inlined into the pass by numba itself (``inline=
#: "always"``): as calls, LLVM kept them out of line and the per-pair call cost
#: more than the arithmetic (see :data:`fftpillar._tableloops._INLINE`).  The
#: table lookup is the exception, written out in :func:`pair_forces`: with
#: :func:`fftpillar._tableloops.lookup` (a function of six arrays returning a
#: tuple) inlined and its offsets' cell bisected, the loop over the 75,000
#: rod-law pairs of the 159,092-site cell took 3.4 ms; written out, with the
#: cell from the offsets' bucket table, 2.1 ms (the same bits).  Isolated, the
#: lookup with the bucket table took 5.4 ms inlined and 1.3 ms written out.
_INLINE = dict(_JIT, inline="always")

#: Law kinds of :func:`contact_pass`.
BENDING, BEAM, QUARTIC, TABLE = 0, 1, 2, 3
#: Return codes of :func:`contact_pass`: residual written; the Verlet list no
#: longer covers the state (nothing written); a base position is not finite
#: (nothing written).
OK, STALE, NONFINITE = 0, 1, 2


@numba.njit(**_INLINE)
def _maximum(a, b):  # pragma: no cover - compiled
    """``np.maximum(a, b)`` for non-NaN float64 (b returned on ties)."""
    return a if a > b else b


@numba.njit(**_INLINE)
def _contact_x(p, dx, four_rr):  # pragma: no cover - compiled
    """``P dx / sqrt(4R^2 - dx^2)``, 0 where the chord vanishes (laws._contact_x)."""
    chord = math.sqrt(_maximum(four_rr - dx * dx, 0.0))
    return p * dx / chord if chord > 0 else 0.0


@numba.njit(**_INLINE)
def _bending(prm, dx, delta_y, active, s, four_rr):  # pragma: no cover - compiled
    """``(F_y coefficient, F_x, engaged, stiffness)`` of BendingLaw."""
    on = active and delta_y < prm[1] and abs(dx) <= prm[2]
    p = prm[0] * delta_y if on else 0.0
    f_x = _contact_x(p, dx, four_rr) if prm[3] != 0.0 else 0.0
    return (-s) * p, f_x, on, prm[0] if on else 0.0


@numba.njit(**_INLINE)
def _beam(prm, r0, r1, dist, active, s, e_s, two_r):  # pragma: no cover - compiled
    """``(F_0, F_1, engaged, stiffness)`` of BeamLaw (force in cell coordinates)."""
    if dist > 0:
        n0 = r0 / dist
        n1 = r1 / dist
    else:
        n0 = (-s) * e_s[0]
        n1 = (-s) * e_s[1]
    push = prm[0] * (two_r - dist) if active else 0.0
    f0 = push * n0
    f1 = push * n1
    if prm[1] != 0.0 and prm[2] > 0:
        c = n0 * e_s[0] + n1 * e_s[1]
        t0 = s * (e_s[0] - c * n0)
        t1 = s * (e_s[1] - c * n1)
        scale = prm[2] * push / math.sqrt(t0 * t0 + t1 * t1 + prm[3])
        f0 = f0 - scale * t0
        f1 = f1 - scale * t1
    return f0, f1, active and dist < two_r, prm[0] if active else 0.0


@numba.njit(**_INLINE)
def _quartic(prm, dx, delta_y, active, s, radius, two_r,
             four_rr):  # pragma: no cover - compiled
    """``(F_y, F_x, engaged, stiffness)`` of QuarticLaw."""
    d_mm = prm[0] * delta_y
    ratio = ((prm[1] * d_mm + prm[2]) * d_mm + prm[3]) * d_mm + prm[4]
    on = active and d_mm > prm[5] and d_mm < prm[6] and ratio > 0
    rule = prm[7]
    if rule == 2.0:
        cut = two_r - abs(dx) > radius
    elif rule == 1.0:
        cut = abs(dx) > radius
    else:
        cut = False
    if not on:
        ratio = 0.0
    p = ratio * d_mm / prm[9]
    if prm[8] == 2.0:                                   # "ratio"
        sign = 1.0 if dx > 0 else (-1.0 if dx < 0 else 0.0)
        f_x = sign * ratio * (prm[0] * (two_r - abs(dx))) / prm[9]
        f_y = 0.0 if cut else (-s) * p
        keep = on
    else:
        if cut:
            p = 0.0
        f_y = (-s) * p
        f_x = _contact_x(p, dx, four_rr) if prm[8] == 1.0 else 0.0 * p
        keep = on and not cut
    slope = 0.0
    if keep:
        slope = abs(((prm[11] * d_mm + prm[12]) * d_mm + prm[13]) * d_mm
                    + prm[4]) * 1e3 / prm[10]
    return f_y, f_x, keep, slope


@numba.njit(**_JIT)
def _sites(x_top0, x_bot0, uv, ref_top, ref_bot, check):  # pragma: no cover
    """(all finite, largest squared move) of the positions ``x0 + uv``."""
    n_top = x_top0.shape[0]
    best = 0.0
    for n in range(n_top + x_bot0.shape[0]):
        if n < n_top:
            a0, a1 = x_top0[n, 0] + uv[n, 0], x_top0[n, 1] + uv[n, 1]
        else:
            a0 = x_bot0[n - n_top, 0] + uv[n, 0]
            a1 = x_bot0[n - n_top, 1] + uv[n, 1]
        if not (math.isfinite(a0) and math.isfinite(a1)):
            return False, 0.0
        if check:
            if n < n_top:
                d0, d1 = a0 - ref_top[n, 0], a1 - ref_top[n, 1]
            else:
                d0, d1 = a0 - ref_bot[n - n_top, 0], a1 - ref_bot[n - n_top, 1]
            s2 = d0 * d0 + d1 * d1
            if s2 > best:
                best = s2
    return True, best


#: Fewest candidate pairs for which :func:`contact_pass` splits the pairs between
#: two threads (with a concurrent ``runner``) [choice: below it the hand-over to
#: the worker, tens of microseconds, is a noticeable part of the pass].
SPLIT_MIN_PAIRS = 20_000


def contact_pass(kind, prm, offsets, buckets, fractions, release, table_force,
                 table_normal, x_top0, x_bot0, uv, restoring, i, j, ref_top, ref_bot,
                 half_skin, check, v, w, wrap, e_s, e_x, s, radius, out, engaged,
                 stiffness, want_stiffness, runner=None, scratch=None):
    """Residual ``[sum_j F_ij; -sum_i F_ij] - restoring`` of one state.

    Three compiled passes: the sites (finiteness and the Verlet test,
    :func:`_sites`), the pairs (:func:`pair_forces`: geometry, law, engaged flags
    and stiffnesses, one force per pair) and the sums (:func:`fftpillar._pairloops.residual_into`,
    in the pairs' order).  With a concurrent ``runner`` and at least
    :data:`SPLIT_MIN_PAIRS` pairs, the pairs are split in two halves run on two
    threads at once; each pair's force depends on that pair only and the sums run
    afterwards in one order, so the residual, flags and stiffnesses are the same
    bits on one thread or two (tested).

    Parameters
    ----------
    kind : int
        The law (module docstring); ``prm`` its parameters, ``offsets``,
        ``fractions``, ``release``, ``table_force``, ``table_normal`` its table
        and ``buckets`` the offsets' bucket table
        (:func:`fftpillar._tableloops.offset_buckets`) (any arrays of the right
        dimensions for the other laws, unread).
    x_top0 : ndarray, shape (N, 2)
        Top base positions at zero displacement, drive included, m.
    x_bot0 : ndarray, shape (M, 2)
        Bottom base positions at zero displacement, m.
    uv : ndarray, shape (N+M, 2)
        Base displacements, m; positions ``x0 + uv`` as the numpy path forms them.
    restoring : ndarray, shape (N+M, 2)
        Substrate force to subtract, N.
    i, j : ndarray of int64, shape (P,)
        The Verlet list's pairs.
    ref_top, ref_bot : ndarray, shapes (N, 2), (M, 2)
        Positions the list was built at, m (read when ``check``).
    half_skin : float
        Largest move the list covers, m: with ``check``, a larger one returns
        ``STALE`` (the test of ``_pairloops.max_moved``).
    v, w : ndarray, shape (4,)
        Cell vectors and their inverse (as ``_pairloops.separations``), read when
        ``wrap``.
    e_s, e_x : ndarray, shape (2,)
        Sliding direction and its -90 degree rotation (along an axis: module
        docstring).
    s : int
        Sliding sense.
    radius : float
        Pillar radius R, m.
    out : ndarray, shape (N+M, 2)
        Written: the residual, N.
    engaged : ndarray of bool, shape (P,)
        Written: the law's engaged flags.
    stiffness : ndarray, shape (P,) (or any when not ``want_stiffness``)
        Written when ``want_stiffness``: the law's pair stiffness, N/m, for the
        active pairs (``d <= 2R``), NaN for the others (so that the caller can
        take the mean over the active pairs, as ``Model.mean_pair_stiffness``).
    want_stiffness : bool
    runner : fftpillar.resources.LayerRunner, optional
        Runs two calls at once when ``runner.concurrent`` (default: one thread).
    scratch : ndarray, shape (P, 2), optional
        Buffer of the per-pair forces (N), reused where given; else allocated.

    Returns
    -------
    int
        ``OK``, ``STALE`` or ``NONFINITE``.
    """
    finite, best = _sites(x_top0, x_bot0, uv, ref_top, ref_bot, check)
    if not finite:
        return NONFINITE
    if check and math.sqrt(best) > half_skin:
        return STALE
    p = i.shape[0]
    force = scratch if scratch is not None and scratch.shape == (p, 2) else \
        np.empty((p, 2))
    args = (kind, prm, offsets, buckets, fractions, release, table_force, table_normal,
            x_top0, x_bot0, uv, i, j, v, w, wrap, e_s, e_x, s, radius, force,
            engaged, stiffness, want_stiffness)
    if runner is not None and runner.concurrent and p >= SPLIT_MIN_PAIRS:
        half = p // 2
        runner(lambda r: pair_forces(*args, *r), (0, half),
               lambda r: pair_forces(*args, *r), (half, p))
    else:
        pair_forces(*args, 0, p)
    residual_into(i, j, force, restoring, x_top0.shape[0], out)
    return OK


@numba.njit(**_JIT)
def pair_forces(kind, prm, offsets, buckets, fractions, release, table_force,
                table_normal, x_top0, x_bot0, uv, i, j, v, w, wrap, e_s, e_x, s,
                radius, force, engaged, stiffness, want_stiffness, k0,
                k1):  # pragma: no cover
    """The force on the top pillar of pairs ``k0 <= k < k1`` (in place).

    Writes ``force[k]`` (N; +0 for a pair surely beyond 2R, whose force is +-0
    under every law: adding +0 to a sum changes no bit), ``engaged[k]`` and,
    with ``want_stiffness``, ``stiffness[k]``; reads nothing another range
    writes.  Arguments as :func:`contact_pass`.
    """
    n_top = x_top0.shape[0]
    two_r = 2 * radius
    four_rr = 4 * radius * radius
    far2 = four_rr * (1 + 1e-12)
    near2 = four_rr * (1 - 1e-12)
    n_off = offsets.shape[0]
    scale = 0.0                           # buckets per metre of the offsets' span
    if kind == TABLE:
        scale = bucket_scale(offsets, buckets)
    for k in range(k0, k1):
        a, b = i[k], j[k]
        d0 = (x_top0[a, 0] + uv[a, 0]) - (x_bot0[b, 0] + uv[n_top + b, 0])
        d1 = (x_top0[a, 1] + uv[a, 1]) - (x_bot0[b, 1] + uv[n_top + b, 1])
        if wrap:
            m0 = np.rint(w[0] * d0 + w[1] * d1)
            m1 = np.rint(w[2] * d0 + w[3] * d1)
            r0 = d0 - (v[0] * m0 + v[1] * m1)
            r1 = d1 - (v[2] * m0 + v[3] * m1)
        else:
            r0, r1 = d0, d1
        # d <= 2R decided from d^2 where that is sure (the margins, 1e-12
        # relative, are far above the rounding of d^2 and of hypot), hypot (the
        # reference's np.hypot, same bits) near the edge and wherever d is used
        s2 = r0 * r0 + r1 * r1
        if s2 > far2:
            force[k, 0] = 0.0
            force[k, 1] = 0.0
            engaged[k] = False
            if want_stiffness:
                stiffness[k] = math.nan
            continue                      # inactive: every law's force is +-0
        if s2 < near2 and kind != BEAM:
            dist = 0.0                    # unused by these laws
            active = True
        else:
            dist = math.hypot(r0, r1)
            active = dist <= two_r
        dx = r0 * e_x[0] + r1 * e_x[1]
        dy = r0 * e_s[0] + r1 * e_s[1]
        delta_y = 0.0
        if active:
            delta_y = s * dy + math.sqrt(_maximum(four_rr - dx * dx, 0.0))
        delta_y = _maximum(delta_y, 0.0)
        if kind == BEAM:
            f0, f1, on, st = _beam(prm, r0, r1, dist, active, s, e_s, two_r)
        else:
            if kind == BENDING:
                fy, fx, on, st = _bending(prm, dx, delta_y, active, s, four_rr)
            elif kind == QUARTIC:
                fy, fx, on, st = _quartic(prm, dx, delta_y, active, s, radius, two_r,
                                          four_rr)
            else:
                # _tableloops.lookup written out (its P and slope; the same
                # operations, the same bits): inlined, it made the pair loop
                # 1.6 times slower (_INLINE)
                p, st, on = 0.0, 0.0, False
                a_off = abs(dx)
                if active and a_off <= offsets[n_off - 1]:
                    kc = offset_cell(offsets, a_off, buckets, scale)
                    u = (a_off - offsets[kc]) / (offsets[kc + 1] - offsets[kc])
                    r = release[kc] + u * (release[kc + 1] - release[kc])
                    if delta_y >= 0.0 and delta_y < r:
                        t = delta_y / r
                        mc = grid_cell(fractions, t)
                        dt = fractions[mc + 1] - fractions[mc]
                        v_frac = (t - fractions[mc]) / dt
                        lo = table_force[kc, mc] + u * (table_force[kc + 1, mc]
                                                        - table_force[kc, mc])
                        hi = table_force[kc, mc + 1] + u * (table_force[kc + 1, mc + 1]
                                                            - table_force[kc, mc + 1])
                        p = lo + v_frac * (hi - lo)
                        st = abs((hi - lo) / dt / r)
                        on = True
                fy, fx = (-s) * p, 0.0 * p
            f0 = fy * e_s[0] + fx * e_x[0]
            f1 = fy * e_s[1] + fx * e_x[1]
        force[k, 0] = f0
        force[k, 1] = f1
        engaged[k] = on
        if want_stiffness:
            stiffness[k] = st if active else math.nan

