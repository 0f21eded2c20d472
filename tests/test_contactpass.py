"""Tests of fftpillar._contactpass: the fused contact pass against the numpy path.

The compiled pass claims the float64 operations of the numpy reference
(:func:`fftpillar.contact.pair_geometry`, the law's ``forces``, ``engaged`` and
``stiffness``, :func:`fftpillar.contact.assemble`) in the same order, so every
comparison here is bit for bit (``view(np.int64)``): any difference is a bug, not
rounding.  Every law and option of the registry is covered, at random seeded
pairs and at pairs placed a few ulps on either side of each of the law's edges
(d = 2R, the release, the stick offset, the lobe ends and cut-offs of the
quartic law, the table's last offset and release), on open patches and periodic
cells, in both senses and along both axes.
"""

import copy
import math
import warnings
import zlib

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import _contactpass, contact, tablelaw
from fftpillar.contact import (BeamLaw, BendingLaw, Pillars, QuarticLaw, RodLaw,
                               TableLaw)
from fftpillar.model import Model, _minimum_image_function, _wrap_parameters
from fftpillar.pairtable import PairTable

R, HP, A = 5e-6, 16e-6, 20e-6          # m
PILLARS = Pillars(radius=R, height=HP, shear_modulus=0.67e6, poisson=0.5)
H_C = 8e-6                              # m
# a SYNTHETIC quartic (not the paper's): P = c d (d - 3)(d - 5)(d + 1), d in mm; its
# first lobe (0, 3) mm is delta_y < 10 um at alpha = 300
QUARTIC_TABLE = np.array([[1.2, 0.01, -0.07, 0.07, 0.15],
                          [3.6, 0.03, -0.21, 0.21, 0.45]])
H_C_QUARTIC = 2.4e-3 / 300              # m, between the two rows


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _table(offsets=None):
    """A table with the shape of the bending law (P = k delta_y up to its release),
    N of the balance; offsets up to 0.999 * 2R (pairs beyond are not engaged),
    uniform or those given."""
    law = BendingLaw(h_c=H_C)
    k, d_rel = law.pair_stiffness(PILLARS), law.release_displacement(PILLARS)
    if offsets is None:
        offsets = np.linspace(0.0, 2 * R * (1 - 1e-3), 17)
    fractions = np.linspace(0.0, 1.0, 9) ** 1.5          # a non-uniform grid
    release = np.minimum(d_rel, 2 * np.sqrt(4 * R * R - offsets**2))
    force = k * fractions[None, :] * release[:, None] * (1 + 0.1 * offsets[:, None] / R)
    tan_a = fractions[None, :] * release[:, None] / (2 * HP - H_C)
    normal = force * (tan_a - 0.4) / (1 + 0.4 * tan_a)
    return PairTable(h_c=H_C, radius=R, offsets=offsets, fractions=fractions,
                     release=release, force=force, normal=normal,
                     stick=np.ones(force.shape, bool), parameters={"test": "fused"})


TABLE = _table()
# offsets crowded towards 2R, as the rod law's: the pass's bucket table of the
# offsets (_tableloops.offset_buckets) then needs its correction steps
CROWDED = _table(2 * R * (1 - 1e-3) * np.sin(0.5 * np.pi * np.arange(23) / 22))


def _laws():
    """Every law and option: name -> law."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)     # the no-equilibrium rules
        laws = {
            "bending": BendingLaw(h_c=H_C),
            "bending-stick": BendingLaw(h_c=H_C, release="stick", friction_mu=0.6),
            "bending-both": BendingLaw(h_c=H_C, release="both"),
            "bending-contact": BendingLaw(h_c=H_C, transverse="contact",
                                          allow_no_equilibrium=True),
            "beam": BeamLaw(h_c=H_C),
            "beam-frictionless": BeamLaw(h_c=H_C, friction=False),
            "quartic": QuarticLaw(h_c=H_C_QUARTIC, table=QUARTIC_TABLE),
            "table": TableLaw(h_c=H_C, table=TABLE),
            "table-crowded": TableLaw(h_c=H_C, table=CROWDED),
        }
        for cut in ("never", "offset_gt_radius", "overlap_gt_radius"):
            for side in ("zero", "contact", "ratio"):
                laws[f"quartic-{cut}-{side}"] = QuarticLaw(
                    h_c=H_C_QUARTIC, table=QUARTIC_TABLE, cutoff_rule=cut,
                    transverse=side, allow_no_equilibrium=side != "zero")
    return laws


LAWS = _laws()


def _edges(law):
    """(offsets |dx|, shear displacements delta_y) where the law switches, m."""
    offsets = [0.0, 0.5 * R, R, math.sqrt(2) * R, 1.9 * R, 2 * R]
    deltas = [0.0, 1e-9, 0.5 * R, 2 * R, 4 * R]
    if isinstance(law, BendingLaw):
        offsets.append(min(law.stick_offset(PILLARS), 2 * R))
        deltas.append(min(law.release_displacement(PILLARS), 4 * R))
    elif isinstance(law, QuarticLaw):
        deltas += [x / (1e3 * law.alpha) for x in law.lobe if math.isfinite(x)]
    elif isinstance(law, TableLaw):
        offsets += [float(o) for o in law.table.offsets[1:]]      # every cell edge
        deltas += [float(r) for r in law.table.release[::4]]
    return offsets, deltas


def _edge_pairs(law, sense, e_s, rng):
    """Separations rel (P, 2) a few ulps either side of the law's edges, and random
    ones; along the axis e_s (e_x = e_s rotated by -90 degrees)."""
    offsets, deltas = _edges(law)
    e_x = np.array([e_s[1], -e_s[0]])
    rel = []
    for a in offsets:
        for d in deltas:
            for sign in (1.0, -1.0):
                dx = sign * a
                chord = math.sqrt(max(4 * R * R - dx * dx, 0.0))
                dy = sense * (d - chord)
                for ulps in range(-3, 4):
                    x = np.nextafter(dx, math.copysign(math.inf, ulps)) if ulps else dx
                    y = dy
                    for _ in range(abs(ulps)):
                        y = np.nextafter(y, math.copysign(math.inf, ulps))
                    rel.append(x * e_x + y * e_s)
    # d = 2R exactly on the axes
    rel += [2 * R * e_s, -2 * R * e_s, 2 * R * e_x, np.zeros(2)]
    rel += list(rng.uniform(-2.2 * R, 2.2 * R, (400, 2)))
    return np.array(rel)


def _reference(law, rel, i, j, n_top, n_bot, restoring, e_s, sense):
    geom = contact.pair_geometry(rel, PILLARS, e_s, sense)
    force = np.asarray(law.forces(geom), dtype=float)
    f_top, f_bot = contact.assemble(i, j, force, n_top, n_bot)
    out = np.concatenate([f_top, f_bot], axis=0) - restoring
    # the pass gives NaN as the stiffness of inactive pairs (d > 2R)
    k = np.where(geom.active, np.asarray(law.stiffness(geom)), np.nan)
    return out, np.asarray(law.engaged(geom)), k


def _run(law, x_top0, x_bot0, uv, restoring, i, j, e_s, sense, wrap=None):
    fl = contact.fused_law(law, PILLARS)
    v, w, periodic = wrap if wrap is not None else (np.zeros(4), np.zeros(4), False)
    out = np.empty_like(restoring)
    on = np.empty(i.shape[0], dtype=bool)
    k = np.empty(i.shape[0])
    e_s = np.ascontiguousarray(e_s, dtype=float)
    status = _contactpass.contact_pass(
        fl.kind, fl.prm, fl.offsets, fl.buckets, fl.fractions, fl.release, fl.force,
        fl.normal, x_top0, x_bot0, uv, restoring, i, j, x_top0, x_bot0, 0.0, False, v,
        w, periodic, e_s, np.array([e_s[1], -e_s[0]]), sense, R, out, on, k, True)
    assert status == _contactpass.OK
    return out, on, k


PERIODIC = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                 lam=1.006, tol=1e-3, max_sites=3000).bottom


@pytest.mark.parametrize("name", sorted(LAWS))
@pytest.mark.parametrize("sense", [1, -1])
@pytest.mark.parametrize("e_s", [(0.0, 1.0), (-1.0, 0.0)])
@pytest.mark.parametrize("periodic", [False, True])
def test_pass_bit_identical_at_the_edges(name, sense, e_s, periodic):
    law = LAWS[name]
    rng = np.random.default_rng(zlib.crc32(repr((name, sense, e_s, periodic)).encode()))
    e_s = np.array(e_s)
    rel = _edge_pairs(law, sense, e_s, rng)
    p = rel.shape[0]
    # the top pillars all at 0 and the bottom ones at -rel: the pass forms
    # (0 + 0) - (-rel + 0) = rel exactly; several pairs per top pillar, one per
    # bottom pillar, in a random order.  Periodic: the bottom pillars moved by
    # -2..2 cell vectors each, and the reference wraps with the numpy minimum
    # image of the force function (model._minimum_image_function, same
    # arithmetic); the edges are then crossed to within the shifts' rounding
    n_top = 37
    i = rng.integers(0, n_top, p).astype(np.int64)
    j = rng.permutation(p).astype(np.int64)
    x_top0 = np.zeros((n_top, 2))
    x_bot0 = np.empty((p, 2))
    x_bot0[j] = -rel
    wrap = None
    if periodic:
        V = np.asarray(PERIODIC.cell_vectors, dtype=float)
        x_bot0 += rng.integers(-2, 3, (p, 2)) @ V.T
        rel = _minimum_image_function(PERIODIC)(x_top0[i] - x_bot0[j])
        wrap = _wrap_parameters(PERIODIC)
    uv = np.zeros((n_top + p, 2))
    restoring = rng.standard_normal((n_top + p, 2)) * 1e-6
    restoring[::3] = 0.0
    want, on_want, k_want = _reference(law, rel, i, j, n_top, p, restoring, e_s, sense)
    got, on, k = _run(law, x_top0, x_bot0, uv, restoring, i, j, e_s, sense, wrap)
    np.testing.assert_array_equal(_bits(got), _bits(want))
    np.testing.assert_array_equal(on, on_want)
    np.testing.assert_array_equal(_bits(k), _bits(k_want))
    # the edges are really crossed: some pairs engaged, some not, among the edge
    # pairs (the law carries force on one side of each switch)
    assert 0 < on.sum() < p


def test_rod_law_takes_its_table(monkeypatch):
    # RodLaw's table comes from the pair solver; here a given one, so that the
    # pass is checked on the law's own lookup of it (law.table(pillars))
    monkeypatch.setattr(tablelaw, "rod_table", lambda *a, **k: TABLE)
    law = RodLaw(h_c=H_C)
    fl = contact.fused_law(law, PILLARS)
    # the law's own table: the solver's, closed at |dx| = 2R (tablelaw.close_table)
    assert fl.kind == _contactpass.TABLE and fl.release is law.table(PILLARS).release
    assert fl.release.size == TABLE.release.size + 1 and fl.release[-1] == 0.0
    rng = np.random.default_rng(4)
    rel = _edge_pairs(law, 1, np.array([0.0, 1.0]), rng)
    p = rel.shape[0]
    i, j = np.zeros(p, np.int64), np.arange(p, dtype=np.int64)
    restoring = np.zeros((1 + p, 2))
    want, on_want, _ = _reference(law, rel, i, j, 1, p, restoring, (0.0, 1.0), 1)
    got, on, _ = _run(law, np.zeros((1, 2)), -rel, np.zeros((1 + p, 2)), restoring,
                      i, j, (0.0, 1.0), 1)
    np.testing.assert_array_equal(_bits(got), _bits(want))
    np.testing.assert_array_equal(on, on_want)


@pytest.mark.parametrize("name", ["bending", "beam", "quartic", "table"])
def test_pass_split_between_two_threads_gives_the_bits_of_one(monkeypatch, name):
    # The pairs split in two halves (contact_pass with a concurrent runner): every
    # pair's force depends on that pair alone and the sums run afterwards in one
    # order, so the residual, flags and stiffnesses must be the same bits, not
    # merely close.  A recording runner checks that the split happened (and on
    # which ranges); the process's real two-thread runner is then run as well.
    from fftpillar import resources
    law = LAWS[name]
    fl = contact.fused_law(law, PILLARS)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    e_s = np.array([0.0, 1.0])
    rel = _edge_pairs(law, 1, e_s, rng)
    p = rel.shape[0]
    n_top = 41
    i = np.sort(rng.integers(0, n_top, p)).astype(np.int64)
    j = rng.permutation(p).astype(np.int64)
    x_top0, x_bot0 = np.zeros((n_top, 2)), np.empty((p, 2))
    x_bot0[j] = -rel
    uv = rng.standard_normal((n_top + p, 2)) * 1e-9
    restoring = rng.standard_normal((n_top + p, 2)) * 1e-6

    class Recording:
        concurrent = True
        ranges = []

        def __call__(self, op_a, x_a, op_b, x_b):
            self.ranges += [x_a, x_b]
            return op_a(x_a), op_b(x_b)

    def run(runner):
        out, on, k = np.empty_like(restoring), np.empty(p, bool), np.empty(p)
        status = _contactpass.contact_pass(
            fl.kind, fl.prm, fl.offsets, fl.buckets, fl.fractions, fl.release, fl.force,
            fl.normal, x_top0, x_bot0, uv, restoring, i, j, x_top0, x_bot0, 0.0,
            False, np.zeros(4), np.zeros(4), False, e_s, np.array([1.0, 0.0]), 1, R,
            out, on, k, True, runner=runner)
        assert status == _contactpass.OK
        return _bits(out), on, _bits(k)

    want = run(None)
    monkeypatch.setattr(_contactpass, "SPLIT_MIN_PAIRS", 2)
    rec = Recording()
    for got in (run(rec), run(resources.LayerRunner(True))):
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)
    assert rec.ranges == [(0, p // 2), (p // 2, p)]
    assert 0 < want[1].sum() < p                  # engaged and free pairs alike


def test_pass_reports_stale_lists_and_non_finite_states():
    law = LAWS["bending"]
    fl = contact.fused_law(law, PILLARS)
    x_top0, x_bot0 = np.zeros((2, 2)), np.ones((3, 2)) * R
    i, j = np.array([0, 1], np.int64), np.array([0, 2], np.int64)
    out, on, e_s = np.empty((5, 2)), np.empty(2, bool), np.array([0.0, 1.0])

    def status(uv, half_skin):
        return _contactpass.contact_pass(
            fl.kind, fl.prm, fl.offsets, fl.buckets, fl.fractions, fl.release, fl.force,
            fl.normal, x_top0, x_bot0, uv, np.zeros((5, 2)), i, j, x_top0, x_bot0,
            half_skin, True, np.zeros(4), np.zeros(4), False, e_s,
            np.array([1.0, 0.0]), 1, R, out, on, np.empty(0), False)

    uv = np.zeros((5, 2))
    uv[4] = (0.3 * R, 0.4 * R)                         # moved by 0.5 R exactly
    assert status(uv, 0.5 * R) == _contactpass.OK
    assert status(uv, np.nextafter(0.5 * R, 0.0)) == _contactpass.STALE
    uv[1, 0] = np.nan
    assert status(uv, 0.5 * R) == _contactpass.NONFINITE


def _model(kind, law):
    if kind == "periodic":
        iface = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                      lam=1.006, tol=1e-3, max_sites=3000)
        return Model(iface, law, fp.Material(shear_modulus=0.67e6, poisson=0.5,
                                             thickness=1e-3), mode="fft")
    iface = fp.Interface.open((9, 11), (13, 15), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    return Model(iface, law, fp.Material(shear_modulus=0.67e6, poisson=0.5,
                                         thickness=1e-3), mode="fft")


MODEL_LAWS = ["bending", "bending-both", "bending-contact", "beam", "quartic",
              "quartic-offset_gt_radius-ratio", "table"]


@pytest.mark.parametrize("kind", ["open", "periodic"])
@pytest.mark.parametrize("name", MODEL_LAWS)
def test_force_function_fused_equals_numpy_path(kind, name):
    # a sequence of random states of growing size, so that the Verlet list is
    # reused, found stale and rebuilt; the residual, the engaged keys and the
    # counts of both paths must agree bit for bit at every call
    model = _model(kind, LAWS[name])
    rng = np.random.default_rng(len(name) + (kind == "open"))
    for form, sense in (("compliance", 1), ("stiffness", -1)):
        y = 0.3 * A
        fns = [model.force_function(y, form=form, sense=sense, fused=flag)
               for flag in (True, False)]
        base = rng.standard_normal((model.n_top + model.n_bottom, 2))
        contacts = 0
        for scale in (0.0, 0.02, 0.021, 0.15, 0.16, 0.5):
            uv = scale * R * base
            x = model.stiffness(uv) if form == "compliance" else uv
            got, want = (fn(x) for fn in fns)
            np.testing.assert_array_equal(_bits(got), _bits(want))
            keys = [fn.engaged_keys() for fn in fns]
            np.testing.assert_array_equal(keys[0], keys[1])
            contacts += keys[0].size
        assert fns[0].stats == fns[1].stats
        assert fns[0].stats["builds"] >= 2           # the list was rebuilt
        assert contacts > 0


@pytest.mark.parametrize("kind", ["open", "periodic"])
@pytest.mark.parametrize("name", ["bending", "beam", "quartic", "table"])
def test_mean_pair_stiffness_fused_equals_numpy_path(kind, name):
    # k_bar from the compiled pass (the stiffness "where asked") against the
    # reference's pair_forces on Model.contact's pairs
    model = _model(kind, LAWS[name])
    reference = copy.copy(model)
    reference.fused_contact = False
    rng = np.random.default_rng(3)
    y = 0.3 * A
    u = 0.1 * R * rng.standard_normal((model.n_top, 2))
    v = 0.1 * R * rng.standard_normal((model.n_bottom, 2))
    cands = model.candidates(u, v, y)
    from fftpillar.model import _fused_stiffness
    k = _fused_stiffness(model, u, v, y, 1, cands)
    assert k is not None and k.size > 0            # the pass was used
    for sense in (1, -1):
        got = model.mean_pair_stiffness(u, v, y, sense=sense, candidates=cands)
        want = reference.mean_pair_stiffness(u, v, y, sense=sense, candidates=cands)
        assert _bits(np.array([got]))[0] == _bits(np.array([want]))[0]
        assert got > 0


def test_force_function_non_finite_state_as_numpy_path():
    model = _model("open", LAWS["bending"])
    # the compliance form (C x of an infinite force is NaN on the whole layer)
    fns = [model.force_function(0.0, fused=flag) for flag in (True, False)]
    x = np.zeros((model.n_top + model.n_bottom, 2))
    for fn in fns:
        fn(x)                                   # a first list
    x[3, 1] = np.inf
    got, want = (fn(x) for fn in fns)
    np.testing.assert_array_equal(_bits(got), _bits(want))
    assert np.isnan(got[3]).all() and fns[0].engaged_keys().size == 0


def test_off_axis_direction_uses_the_numpy_path():
    # rel @ e_x goes to BLAS off the axes: the pass is not used there, so the
    # two paths agree (trivially) instead of differing by BLAS's rounding
    iface = fp.Interface.open((5, 5), (7, 7), A, radius=R, height=HP,
                              direction=(0.6, 0.8))
    model = Model(iface, LAWS["bending"], fp.Material(shear_modulus=0.67e6,
                                                      poisson=0.5))
    from fftpillar.model import _fused_setup
    assert _fused_setup(model, np.asarray(iface.direction), 1) is None
    on_axis = _model("open", LAWS["bending"])
    assert _fused_setup(on_axis, np.asarray(on_axis.interface.direction), 1) is not None


@pytest.mark.parametrize("kind, name", [("periodic", "bending"), ("open", "beam")])
def test_slides_identical_with_either_path(kind, name):
    # end to end, with the solvers the slide picks (Euler and its fused compliance
    # updates on the periodic cell, FIRE for the beam law) and the k_bar of the
    # mass weighting: the curves and iterations of both paths, bit for bit
    from fftpillar import sliding
    model = _model(kind, LAWS[name])
    reference = copy.copy(model)
    reference.fused_contact = False
    drive = sliding.Drive(travel=3 * A / 50, step=A / 50)
    curves = []
    for m in (model, reference):
        incs = list(sliding.islide(m, drive))
        curves.append(np.array([[i.shear_stress, i.normal_stress, i.residual,
                                 i.iterations] for i in incs]))
        assert all(i.converged for i in incs)
    np.testing.assert_array_equal(_bits(curves[0]), _bits(curves[1]))
    assert np.any(curves[0][:, 0] != 0)
