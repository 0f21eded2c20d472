"""The tabulated pair laws (fftpillar.tablelaw), the normal-force balance as its own
component, h_c_range of every law, and the pair-table command.

The pair solver (fftpillar.pairmech) is replaced here by a stand-in module that
returns tables we know exactly: the linear bending law's closed form (P = k delta_y
up to delta_rel, N by the balance formula) on a grid.
"""

from __future__ import annotations

import json
import math
import sys
import types
import warnings

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import cli, config, contact, loadcontrol, tablelaw
from fftpillar.contact import (BeamLaw, BendingLaw, NormalBalance, Pillars, QuarticLaw,
                               RodLaw, TableLaw, pair_forces, pair_geometry)
from fftpillar.material import Material
from fftpillar.pairtable import PairTable

from cases import TINY_CORE

R, H = 5e-6, 16e-6
PILLARS = Pillars(R, H, 0.67e6, 0.5)
H_C = 8e-6
BENDING = BendingLaw(h_c=H_C)
K_PAIR = BENDING.pair_stiffness(PILLARS)
D_REL = BENDING.release_displacement(PILLARS)


def linear_table(h_c=H_C, n_offsets=41, n_fractions=33, mu=0.4, offsets=None):
    """The bending law's closed form on a grid: P = k delta_y up to the release
    min(delta_rel, 2 sqrt(4R^2 - dx^2)); N by the balance (2L = 2h_p - h_c).
    Uniform offsets up to 2R (1 - 1e-3), or the ``offsets`` given."""
    law = BendingLaw(h_c=h_c, mu=mu)
    k, d_rel = law.pair_stiffness(PILLARS), law.release_displacement(PILLARS)
    if offsets is None:
        offsets = np.linspace(0.0, 2 * R * (1 - 1e-3), n_offsets)
    fractions = np.linspace(0.0, 1.0, n_fractions)
    chord2 = 2 * np.sqrt(4 * R * R - offsets**2)
    release = np.minimum(d_rel, chord2)
    delta = fractions[None, :] * release[:, None]
    force = k * delta
    tan_a = delta / (2 * H - h_c)
    normal = force * (tan_a - mu) / (1 + mu * tan_a)
    return PairTable(h_c=h_c, radius=R, offsets=offsets, fractions=fractions,
                     release=release, force=force, normal=normal,
                     stick=np.ones(force.shape, bool),
                     parameters={"solver": "linear bending (test)", "mu": mu})


TABLE = linear_table()
TABLE_LAW = TableLaw(h_c=H_C, table=TABLE)


def geom_of(dx, delta_y, sense=1):
    """PairGeometry of pairs at lateral offset dx and shear displacement delta_y."""
    dx = np.asarray(dx, dtype=float)
    delta_y = np.asarray(delta_y, dtype=float)
    dy = sense * (delta_y - np.sqrt(np.maximum(4 * R * R - dx**2, 0.0)))
    rel = np.stack([dx, dy], axis=1)
    return pair_geometry(rel, PILLARS, (0.0, 1.0), sense)


def random_pairs(n=4000, seed=7):
    """Seeded pairs over and beyond the table (offsets up to 2.2R, negative dx,
    delta_y up to 1.2 times the largest release), plus grid nodes exactly."""
    rng = np.random.default_rng(seed)
    dx = rng.uniform(-2.2 * R, 2.2 * R, n)
    dy = rng.uniform(-4.4 * R, 4.4 * R, n)
    rel = np.stack([dx, dy], axis=1)
    nodes_dx = np.repeat(TABLE.offsets, 3)
    nodes_t = np.tile([0.0, 0.5, 1.0 - 1e-12], TABLE.offsets.size)
    nodes = np.stack([nodes_dx, nodes_t * np.repeat(TABLE.release, 3)
                      - np.sqrt(np.maximum(4 * R * R - nodes_dx**2, 0))], axis=1)
    return pair_geometry(np.concatenate([rel, nodes]), PILLARS)


# ------------------------------------------------------- the normal balance
def test_normal_balance_is_the_old_formula_bit_for_bit():
    rng = np.random.default_rng(3)
    force = rng.normal(size=(500, 2)) * 1e-6
    delta_y = rng.uniform(0, 2e-5, 500)
    for balance, gap in ((NormalBalance(), 2 * H - H_C),
                         (NormalBalance(mu=0.3, gap_rule="cantilever"), (2 * H - H_C) / 1.5),
                         (NormalBalance(mu=0.0, gap_length=7e-6), 7e-6)):
        # the formula as main wrote it (laws.normal_force before the balance)
        magnitude = np.hypot(force[:, 0], force[:, 1])
        tan_a = delta_y / gap
        old = magnitude * (tan_a - balance.mu) / (1 + balance.mu * tan_a)
        assert balance.gap(PILLARS, H_C) == gap
        np.testing.assert_array_equal(balance.normal(force, delta_y, PILLARS, H_C), old)


def test_balance_laws_give_their_balance_normal_through_pair_forces():
    geom = random_pairs(600)
    quartic = QuarticLaw(h_c=2.4e-3 / 300, table=[[1.2, -0.002, 0.008, -0.004, 0.016],
                                                  [3.6, -0.004, 0.02, -0.012, 0.06]])
    for law in (BENDING, BendingLaw(h_c=6e-6, mu=0.2, gap_rule="cantilever"),
                BeamLaw(h_c=H_C, gap_length=2e-5), quartic):
        pf = pair_forces(law, geom.rel, PILLARS)
        expect = NormalBalance(law.mu, law.gap_length, law.gap_rule).normal(
            pf.force, pf.delta_y, PILLARS, law.h_c)
        np.testing.assert_array_equal(pf.normal, expect)
        assert law.balance == NormalBalance(law.mu, law.gap_length, law.gap_rule)


@pytest.mark.parametrize("kwargs, name", [({"mu": -0.1}, "mu"),
                                          ({"gap_length": 0.0}, "gap_length"),
                                          ({"gap_rule": "bent"}, "gap_rule")])
def test_normal_balance_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        NormalBalance(**kwargs)


def test_gap_length_of_a_law_without_a_balance_is_refused():
    with pytest.raises(ValueError, match="normal force is its own"):
        contact.gap_length(TABLE_LAW, PILLARS)


# ---------------------------------------------------------------- h_c_range
def test_h_c_range_of_every_law():
    lo_hi = (0.05 * H, H)
    for law in (BENDING, BeamLaw(h_c=H_C), RodLaw(h_c=H_C)):
        assert law.h_c_range(PILLARS) == lo_hi
        assert loadcontrol.h_c_bounds(law, PILLARS) == lo_hi
    table = [[1.2, -0.002, 0.008, -0.004, 0.016], [3.6, -0.004, 0.02, -0.012, 0.06]]
    q = QuarticLaw(h_c=2.4e-3 / 300, table=table)
    assert q.h_c_range(PILLARS) == (1.2e-3 / 300, 3.6e-3 / 300)
    # the normal table narrows the range to where both tables hold
    qn = QuarticLaw(h_c=2.4e-3 / 300, table=table,
                    normal_table=[[2.0, 0, 0, 0, 1.0], [4.0, 0, 0, 0, 1.0]])
    assert qn.h_c_range(PILLARS) == (2.0e-3 / 300, 3.6e-3 / 300)
    assert TABLE_LAW.h_c_range(PILLARS) == (H_C, H_C)
    with pytest.raises(ValueError, match="load control needs a range"):
        loadcontrol.h_c_bounds(TABLE_LAW, PILLARS)


# ------------------------------------------------------- table evaluation
def test_compiled_interpolation_equals_the_numpy_reference_bit_for_bit():
    geom = random_pairs()
    ref = tablelaw.interpolate_reference(TABLE, geom.dx, geom.delta_y, geom.active)
    pf = pair_forces(TABLE_LAW, geom.rel, PILLARS)
    np.testing.assert_array_equal(pf.engaged, ref[3])
    np.testing.assert_array_equal(-pf.force[:, 1], ref[0])
    np.testing.assert_array_equal(pf.normal, ref[1])
    np.testing.assert_array_equal(pf.stiffness, ref[2])
    assert np.all(pf.force[:, 0] == 0)                       # F_x = 0
    assert 0.2 < pf.engaged.mean() < 0.8                     # both branches exercised


@pytest.mark.parametrize("grid", [
    np.linspace(0.0, 1.0, 201),                                   # the fractions
    2 * R * np.sin(0.5 * np.pi * np.arange(81) / 80),             # crowded to 2R
    np.array([0.0, 1e-9, 2e-9, 5e-6, 9.9e-6, 1e-5]),              # far from uniform
    np.array([0.0, 1.0]),                                         # one cell
])
def test_cell_lookup_is_the_sorted_search_whatever_the_guess(grid):
    # The compiled cell search tries the uniform-grid cell first and bisects when
    # that does not bracket the value: it must give numpy's searchsorted cell
    # (capped at K - 2) exactly, at the grid values, one ulp either side, between
    # them, below, above and for NaN (the callers' x >= grid[0] is not assumed).
    from fftpillar import _tableloops
    rng = np.random.default_rng(7)
    xs = np.concatenate([grid, np.nextafter(grid, -np.inf), np.nextafter(grid, np.inf),
                         rng.uniform(-0.1, 1.1, 2000) * grid[-1],
                         [-1.0, 0.0, 2 * grid[-1], np.inf, np.nan]])
    got = np.array([_tableloops.grid_cell(grid, x) for x in xs])
    want = np.clip(np.searchsorted(grid, xs, "right") - 1, 0, grid.size - 2)
    want[np.isnan(xs)] = 0                    # bisection's answer, as before
    assert np.array_equal(got, want)


@pytest.mark.parametrize("grid", [
    np.linspace(0.0, 1.0, 201),
    2 * R * np.sin(0.5 * np.pi * np.arange(81) / 80),             # crowded to 2R
    np.array([0.0, 1e-9, 2e-9, 5e-6, 9.9e-6, 1e-5]),              # far from uniform
    np.array([0.0, 1.0]),                                         # one cell
])
@pytest.mark.parametrize("most", [None, 4])
def test_offset_cell_from_buckets_is_the_sorted_search(grid, most, monkeypatch):
    # The offsets' cell from the bucket table (one bucket read and correction
    # steps) must be numpy's searchsorted cell capped at K - 2, exactly: at the
    # grid values, one ulp either side, between them, below and above; also with
    # far fewer buckets than offsets (most=4: many correction steps per value).
    from fftpillar import _tableloops
    if most is not None:
        monkeypatch.setattr(_tableloops, "BUCKETS_MAX", most)
    buckets = _tableloops.offset_buckets(grid)
    assert buckets.size == (min(4, buckets.size) if most else buckets.size)
    assert buckets.size & (buckets.size - 1) == 0            # a power of two
    if most is None:   # at least two buckets per smallest spacing
        assert buckets.size >= 2 * (grid[-1] - grid[0]) / np.diff(grid).min()
    scale = _tableloops.bucket_scale(grid, buckets)
    rng = np.random.default_rng(8)
    xs = np.concatenate([grid, np.nextafter(grid, -np.inf), np.nextafter(grid, np.inf),
                         rng.uniform(-0.1, 1.1, 2000) * grid[-1],
                         [-1.0, 0.0, 2 * grid[-1], np.inf]])
    got = np.array([_tableloops.offset_cell(grid, x, buckets, scale) for x in xs])
    want = np.clip(np.searchsorted(grid, xs, "right") - 1, 0, grid.size - 2)
    assert np.array_equal(got, want)


def test_offset_buckets_kept_on_the_table():
    table = linear_table(offsets=2 * R * (1 - 1e-3) * np.sin(
        0.5 * np.pi * np.arange(61) / 60))
    buckets = tablelaw.offset_buckets(table)
    assert tablelaw.offset_buckets(table) is buckets          # made once
    assert not buckets.flags.writeable
    from fftpillar import _tableloops
    assert np.array_equal(buckets, _tableloops.offset_buckets(table.offsets))


def test_bilinear_data_are_reproduced_exactly():
    # X(a, t) = c0 + c1 a + c2 t + c3 a t is bilinear, so the interpolation is exact
    # (up to rounding: ~10 float operations on O(1) values, tolerance 1e-13 of the
    # largest value) on a non-uniform grid.
    offsets = np.array([0.0, 1e-6, 2.5e-6, 4e-6, 6e-6])   # 2 chord >= release
    fractions = np.array([0.0, 0.1, 0.35, 0.6, 1.0])
    release = np.full(5, 1.2e-5)

    def bilinear(a, t, c):
        return c[0] + c[1] * a / R + c[2] * t + c[3] * (a / R) * t

    a, t = np.meshgrid(offsets, fractions, indexing="ij")
    cf, cn = (1e-6, 2e-6, 3e-6, 0.5e-6), (-1e-6, 0.5e-6, 2e-6, -3e-6)
    table = PairTable(h_c=H_C, radius=R, offsets=offsets, fractions=fractions,
                      release=release, force=bilinear(a, t, cf),
                      normal=bilinear(a, t, cn), stick=np.zeros((5, 5), bool))
    rng = np.random.default_rng(11)
    dx = rng.uniform(-6e-6, 6e-6, 3000)
    delta = rng.uniform(0, 1.2e-5 * (1 - 1e-9), 3000)
    geom = geom_of(dx, delta)
    law = TableLaw(h_c=H_C, table=table)
    on = geom.active
    assert on.mean() > 0.9
    pf = pair_forces(law, geom.rel, PILLARS)
    tt = geom.delta_y / 1.2e-5
    aa = np.abs(geom.dx)
    np.testing.assert_allclose(-pf.force[on, 1], bilinear(aa, tt, cf)[on], rtol=0,
                               atol=1e-13 * 6.5e-6)
    np.testing.assert_allclose(pf.normal[on], bilinear(aa, tt, cn)[on], rtol=0,
                               atol=1e-13 * 6.5e-6)
    # the slope along delta_y is (c2 + c3 a/R) / release, exactly
    np.testing.assert_allclose(pf.stiffness[on], np.abs(cf[2] + cf[3] * aa[on] / R) / 1.2e-5,
                               rtol=1e-12)
    # and the compiled loop is the reference, bit for bit, on this non-uniform grid
    ref = tablelaw.interpolate_reference(table, geom.dx, geom.delta_y, geom.active)
    np.testing.assert_array_equal(-pf.force[:, 1], ref[0])
    np.testing.assert_array_equal(pf.normal, ref[1])
    np.testing.assert_array_equal(pf.stiffness, ref[2])


def test_linear_table_reproduces_the_bending_law():
    # Rows whose release is delta_rel (2 sqrt(4R^2 - dx^2) > delta_rel): there the
    # engaged sets agree and P = k t r = k delta_y; relative rounding ~1e-15.
    geom = random_pairs()
    rows = 2 * np.sqrt(np.maximum(4 * R * R - geom.dx**2, 0)) > D_REL * 1.05
    inside = rows & (np.abs(geom.dx) <= TABLE.offsets[-1])
    away = np.abs(geom.delta_y - D_REL) > 1e-12 * D_REL
    sel = inside & away
    tab = pair_forces(TABLE_LAW, geom.rel, PILLARS)
    ben = pair_forces(BENDING, geom.rel, PILLARS)
    np.testing.assert_array_equal(tab.engaged[sel], ben.engaged[sel])
    np.testing.assert_allclose(tab.force[sel], ben.force[sel], rtol=0, atol=1e-14 * K_PAIR * D_REL)
    on = sel & tab.engaged
    np.testing.assert_allclose(tab.stiffness[on], K_PAIR, rtol=1e-12)
    # N: the balance's N is not bilinear in t; linear interpolation errs by at most
    # dt^2/8 max|d2N/dt2|, with d2N/dt2 = r^2 d2N/ddelta^2 (bounded on a fine grid)
    d = np.linspace(0, D_REL, 20001)
    g, mu = 2 * H - H_C, 0.4
    n_of = K_PAIR * d * (d / g - mu) / (1 + mu * d / g)
    second = np.max(np.abs(np.diff(n_of, 2))) / (d[1] - d[0])**2
    dt = TABLE.fractions[1] - TABLE.fractions[0]
    bound = 1.05 * dt**2 / 8 * D_REL**2 * second              # 5 %: the FD estimate
    assert np.max(np.abs(tab.normal[on] - ben.normal[on])) <= bound


def test_release_edge_and_zero_outside():
    r0 = TABLE.release[0]
    geom = geom_of([0.0, 0.0, 0.0, 0.0, 2.05 * R, 0.0],
                   [r0 * (1 - 1e-12), r0, r0 * (1 + 1e-9), 0.0, 0.0, 0.5 * r0])
    pf = pair_forces(TABLE_LAW, geom.rel, PILLARS)
    assert list(pf.engaged) == [True, False, False, True, False, True]
    assert pf.force[0, 1] == pytest.approx(-K_PAIR * r0, rel=1e-11)
    for p in (1, 2, 4):
        assert pf.force[p, 1] == 0 and pf.normal[p] == 0 and pf.stiffness[p] == 0
    assert pf.force[3, 1] == 0          # incipient contact: P = 0
    # beyond the last tabulated offset (|dx| in (o_last, 2R]): not engaged
    g = geom_of([TABLE.offsets[-1] * (1 + 1e-6)], [1e-9])
    assert g.active[0] and not TABLE_LAW.engaged(g)[0]
    # the sense flips F_y only
    back = pair_forces(TABLE_LAW, geom_of([0.0], [0.5 * r0], sense=-1).rel, PILLARS,
                       sense=-1)
    assert back.force[0, 1] == -pf.force[5, 1] and back.normal[0] == pf.normal[5]


def test_stiffness_matches_finite_differences_and_the_bound():
    # a non-linear table: P = k delta (1 + delta / r)^2 at every offset
    t = TABLE
    P = t.force * (1 + t.fractions[None, :])**2
    table = PairTable(h_c=H_C, radius=R, offsets=t.offsets, fractions=t.fractions,
                      release=t.release, force=P, normal=t.normal, stick=t.stick)
    law = TableLaw(h_c=H_C, table=table)
    rng = np.random.default_rng(5)
    dx = rng.uniform(0, 1.5 * R, 300)
    dt = t.fractions[1] - t.fractions[0]                    # a uniform grid
    cell = np.floor(rng.uniform(0, 1, 300) / dt)
    frac = (np.minimum(cell, t.fractions.size - 2) + rng.uniform(0.1, 0.9, 300)) * dt
    r = np.interp(dx, t.offsets, t.release)                 # release is linear per cell
    h = 1e-3 * dt * r                                       # +-h stays inside the cell
    delta = frac * r
    up = pair_forces(law, geom_of(dx, delta + h).rel, PILLARS)
    dn = pair_forces(law, geom_of(dx, delta - h).rel, PILLARS)
    mid = pair_forces(law, geom_of(dx, delta).rel, PILLARS)
    assert mid.engaged.all()
    fd = (dn.force[:, 1] - up.force[:, 1]) / (2 * h)         # d P / d delta_y
    # P is linear in delta_y inside a cell: the central difference is exact up to
    # the rounding of P (1e-16 P / (1e-3 dt P) ~ 1e-11 relative); 1e-7 leaves margin
    np.testing.assert_allclose(mid.stiffness, np.abs(fd), rtol=1e-7)
    bound = law.stiffness_bound(PILLARS)
    assert np.all(mid.stiffness <= bound * (1 + 1e-12))
    assert bound == pytest.approx(tablelaw.slope_bound(table))
    assert TABLE_LAW.stiffness_bound(PILLARS) == pytest.approx(K_PAIR, rel=1e-12)


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="h_c"):
        TableLaw(h_c=9e-6, table=TABLE)
    with pytest.raises(ValueError, match="table"):
        TableLaw(h_c=H_C, table=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="radius"):
        TABLE_LAW.check(Pillars(4e-6, H, 0.67e6, 0.5))
    with pytest.raises(ValueError, match="h_c"):
        TableLaw(h_c=H_C, table=TABLE).check(Pillars(R, 7e-6, 0.67e6, 0.5))
    for kwargs, name in (({"n_offsets": 1}, "n_offsets"), ({"n_fractions": 2.5}, "n_fractions"),
                         ({"thickness": -1.0}, "thickness"), ({"mu": -0.1}, "mu"),
                         ({"h_c": 0.0}, "h_c"), ({"base_rotation": 1}, "base_rotation")):
        with pytest.raises(ValueError, match=name):
            RodLaw(**{"h_c": H_C, **kwargs})


# ----------------------------------------------------------- files, cache
def test_table_file_round_trip_and_damage(tmp_path):
    path = tablelaw.write_pair_table(tmp_path / "t.npz", TABLE)
    back = tablelaw.read_pair_table(path)
    for name in ("offsets", "fractions", "release", "force", "normal", "stick"):
        np.testing.assert_array_equal(getattr(back, name), getattr(TABLE, name))
    assert (back.h_c, back.radius, back.parameters) == (TABLE.h_c, TABLE.radius,
                                                        TABLE.parameters)
    # numpy values in the parameters are written as plain JSON
    t = PairTable(h_c=H_C, radius=R, offsets=TABLE.offsets, fractions=TABLE.fractions,
                  release=TABLE.release, force=TABLE.force, normal=TABLE.normal,
                  stick=TABLE.stick, parameters={"mu": np.float64(0.4),
                                                 "grid": np.array([41, 33])})
    again = tablelaw.read_pair_table(tablelaw.write_pair_table(tmp_path / "np.npz", t))
    assert again.parameters == {"mu": 0.4, "grid": [41, 33]}
    data = dict(np.load(path))
    data["force"] = data["force"] * (1 + 1e-12)
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(ValueError, match="bad.npz.*checksum"):
        tablelaw.read_pair_table(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        tablelaw.read_pair_table(tmp_path / "junk.npz")


@pytest.fixture
def fake_solver(monkeypatch):
    """fftpillar.pairmech replaced by a stand-in returning the linear table."""
    calls = []

    def pair_table(pillars, material, h_c, *, mu=0.4, n_offsets=None, n_fractions=None,
                   base_rotation=True):
        calls.append((pillars, material, h_c, mu, n_offsets, n_fractions, base_rotation))
        return linear_table(h_c, n_offsets or 41, n_fractions or 33, mu)

    module = types.ModuleType("fftpillar.pairmech")
    module.pair_table = pair_table
    module.__version__ = "test-1"
    # the attribute first: reading its old value may import the real solver (the
    # package's lazy __getattr__), and with the stand-in already in sys.modules it
    # would record and later restore the stand-in, leaking it into later tests
    monkeypatch.setattr(fp, "pairmech", module, raising=False)   # `from . import
    # pairmech` reads the attribute
    monkeypatch.setitem(sys.modules, "fftpillar.pairmech", module)
    tablelaw.rod_table.cache_clear()
    yield calls
    tablelaw.rod_table.cache_clear()


def test_rod_law_builds_caches_and_rebuilds_a_damaged_table(fake_solver, tmp_path):
    law = RodLaw(h_c=H_C, cache_dir=str(tmp_path))
    geom = random_pairs(500)
    first = pair_forces(law, geom.rel, PILLARS)
    assert len(fake_solver) == 1                               # built once (memory)
    material = fake_solver[0][1]
    assert material == Material(0.67e6, 0.5, math.inf)          # the pillars' G, nu
    files = sorted(tmp_path.glob("pairtable-*.npz"))
    assert len(files) == 1
    # the same as the TableLaw of the solver's table closed at 2R, bit for bit
    closed = TableLaw(h_c=H_C, table=tablelaw.close_table(TABLE))
    np.testing.assert_array_equal(first.force, pair_forces(closed, geom.rel,
                                                           PILLARS).force)
    tablelaw.rod_table.cache_clear()                           # a new process: disk hit
    again = pair_forces(RodLaw(h_c=H_C, cache_dir=str(tmp_path)), geom.rel, PILLARS)
    assert len(fake_solver) == 1
    np.testing.assert_array_equal(again.normal, first.normal)
    # another parameter, another key
    RodLaw(h_c=H_C, mu=0.3, cache_dir=str(tmp_path)).table(PILLARS)
    assert len(fake_solver) == 2 and len(list(tmp_path.glob("pairtable-*.npz"))) == 2
    # a damaged file is named in a RuntimeWarning and rebuilt
    data = dict(np.load(files[0]))
    data["normal"] = data["normal"] + 1e-9
    with open(files[0], "wb") as fh:
        np.savez(fh, **data)
    tablelaw.rod_table.cache_clear()
    with pytest.warns(RuntimeWarning, match=files[0].name):
        RodLaw(h_c=H_C, cache_dir=str(tmp_path)).table(PILLARS)
    assert len(fake_solver) == 3
    tablelaw.rod_table.cache_clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)         # valid again
        RodLaw(h_c=H_C, cache_dir=str(tmp_path)).table(PILLARS)
    assert len(fake_solver) == 3
    assert law.summary() == {"law": "rod", "h_c": H_C, "mu": 0.4, "n_offsets": None,
                             "n_fractions": None, "thickness": math.inf,
                             "base_rotation": True}


def test_rod_law_force_is_continuous_where_the_solver_offsets_end(fake_solver):
    """Regression: the solver's offsets stop just below 2R (here 2R (1 - 1e-3)); the
    rod law's force used to drop from its last row's value to 0 where |dx| passed the
    last offset, and a periodic theta = 0 cell at h_c = 12 um then stagnated at its
    first increment (validation study 7).  Closed at 2R it falls linearly to 0."""
    law = RodLaw(h_c=H_C)
    table = law.table(PILLARS)
    assert table.offsets[-1] == 2 * R and table.release[-1] == 0
    assert np.all(table.force[-1] == 0) and np.all(table.normal[-1] == 0)
    np.testing.assert_array_equal(table.force[:-1], TABLE.force)   # the rest as built
    last = TABLE.offsets[-1]
    t = 0.5
    eps = 1e-7 * R
    dx = np.array([last - eps, last + eps, 2 * R - eps])
    rel_release = np.interp(dx, table.offsets, table.release)
    geom = geom_of(dx, t * rel_release)
    p = -law.forces(geom)[:, 1]
    # across the last offset the force changes by 2 eps times its dx-slope over the
    # closing interval, P_last / (2R - last): 1e-4 P_last here, bounded by 1e-3
    p_last = np.interp(t, TABLE.fractions, TABLE.force[-1])
    assert p_last > 0
    assert abs(p[0] - p[1]) <= 1e-3 * p_last
    assert 0 < p[2] <= 1e-2 * p_last                       # -> 0 at grazing
    assert np.all(law.engaged(geom))
    # a closed table is returned as it is
    assert tablelaw.close_table(table) is table


def test_rod_law_without_disk_cache_and_at_another_thickness(fake_solver):
    RodLaw(h_c=H_C, thickness=4e-5).table(PILLARS)
    assert fake_solver[-1][1].thickness == 4e-5
    assert fake_solver[-1][2:] == (H_C, 0.4, None, None, True)
    RodLaw(h_c=H_C, base_rotation=False).table(PILLARS)       # another key
    assert len(fake_solver) == 2 and fake_solver[-1][-1] is False


# -------------------------------------------------------------- run files
# the tiny case of tests/cases.py with room for [material] keys and its own [contact]
RUN = (TINY_CORE.replace("poisson = 0.5\n", "poisson = 0.5\n{material}\n")
       .replace('law = "beam"\nh_c = 8e-6\n', "{contact}\n"))
assert "{material}" in RUN and "{contact}" in RUN


def test_run_file_table_and_rod_laws(tmp_path, monkeypatch, fake_solver):
    tablelaw.write_pair_table(tmp_path / "pt.npz", TABLE)
    p = tmp_path / "case.toml"
    p.write_text(RUN.format(material="", contact='law = "table"\nh_c = 8e-6\n'
                                                 'table = "pt.npz"'))
    spec = config.load(p)
    assert isinstance(spec.law, TableLaw)
    np.testing.assert_array_equal(spec.law.table.force, TABLE.force)
    assert spec.referenced_files() == [tmp_path / "pt.npz"]
    monkeypatch.setenv("FFTPILLAR_CACHE", str(tmp_path / "cache"))
    p.write_text(RUN.format(material="thickness = 4e-5",
                            contact='law = "rod"\nh_c = 8e-6\nn_offsets = 9'))
    spec = config.load(p)
    assert isinstance(spec.law, RodLaw) and spec.law.thickness == 4e-5
    assert spec.law.n_offsets == 9
    assert spec.law.cache_dir == str(config.kernel_cache_dir())
    p.write_text(RUN.format(material="", contact='law = "rod"\nh_c = 8e-6\n'
                                                 'cache_dir = "x"'))
    with pytest.raises(ValueError, match=r"\[contact\] cache_dir"):
        config.load(p)
    p.write_text(RUN.format(material="", contact='law = "table"\nh_c = 8e-6\n'
                                                 'table = "../pt.npz"'))
    with pytest.raises(ValueError, match="outside the run file's folder"):
        config.load(p)


def test_a_slide_with_the_table_law(fake_solver):
    # Integration: the table law through a Model and a dense slide (3 increments),
    # its normal stress from the table's N (not the balance).
    iface = fp.Interface.open((2, 2), (4, 4), 20e-6, radius=R, height=H,
                              theta=math.radians(5), lam=1.006, offset=(6e-6, 4e-6))
    res = fp.slide(iface, TABLE_LAW, fp.Material(), fp.Drive(travel=3e-6, step=1e-6))
    assert np.all(res.converged) and np.any(res.shear_stress != 0)
    assert np.any(res.normal_stress != 0)


# ---------------------------------------------------------- the command
def test_pair_table_command(fake_solver, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("FFTPILLAR_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    assert cli.main(["pair-table", "-o", str(out), "--h-c", "4e-6,8e-6",
                     "--n-offsets", "9"]) == 0
    report = json.loads((out / "pairtable.json").read_text())
    assert [e["h_c"] for e in report["tables"]] == [4e-6, 8e-6]
    assert report["units"]["force"] == "N"
    for e in report["tables"]:
        table = tablelaw.read_pair_table(out / e["file"])
        assert table.shape == (10, 33)      # the solver's 9 offsets and |dx| = 2R
        assert e["max_force"] == float(table.force.max())
    assert (out / "pairtable.png").stat().st_size > 1000
    assert "pairtable.json" in capsys.readouterr().out
    assert len(list((tmp_path / "cache" / "kernels").glob("pairtable-*.npz"))) == 2
    assert cli.main(["pair-table", "-o", str(out), "--h-c", "x"]) == 1
    assert "--h-c" in capsys.readouterr().err
    # from a run file: its pillars, material and h_c
    case = tmp_path / "case.toml"
    case.write_text(RUN.format(material="thickness = 4e-5",
                               contact='law = "bending"\nh_c = 6e-6'))
    out2 = tmp_path / "out2"
    assert cli.main(["pair-table", str(case), "-o", str(out2), "-q"]) == 0
    assert capsys.readouterr().out == ""
    report = json.loads((out2 / "pairtable.json").read_text())
    assert [e["h_c"] for e in report["tables"]] == [6e-6]
    assert report["material"]["thickness"] == 4e-5
    assert fake_solver[-1][1].thickness == 4e-5


def test_the_stand_in_solver_is_gone_after_its_tests():
    # Runs after the tests that use fake_solver (file order): the real solver is
    # back both as the package attribute and in sys.modules (a leaked stand-in made
    # a later rod-law run in the same session build the test's linear table: the
    # mm-5x5 example failed with "math domain error" after this file)
    assert getattr(fp.pairmech, "__file__", None) is not None
    assert sys.modules.get("fftpillar.pairmech") in (None, fp.pairmech)
