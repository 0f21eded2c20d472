"""fftpillar.dislocations: the interface as a dislocation array.

Independent checks: the Frank-Bilby formulas in closed form; rigid lattices
(u = v = 0), where the disregistry is known exactly and every measured quantity
must equal the theory to rounding; a synthetic Peierls-Nabarro array, whose core
width has a closed form; the disregistry against a brute-force nearest-site
search; and relaxed periodic cells (the issue's "done when" cases).
"""

import importlib
import json
import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar.sliding import SlideResult

dm = importlib.import_module("fftpillar.dislocations")

A = 20e-6
R = 5e-6
H = 16e-6


def _result(iface, drives=(0.0,), u=None, v=None):
    """A SlideResult holding given fields (default rigid: u = v = 0) at each drive."""
    n, m = iface.top.n_sites, iface.bottom.n_sites
    u = np.zeros((n, 2)) if u is None else u
    v = np.zeros((m, 2)) if v is None else v
    snaps = {k: {"u": u, "v": v, "relative_shear": np.zeros(n)} for k in range(len(drives))}
    z = np.zeros(len(drives))
    return SlideResult(drive=np.array(drives, float), shear_stress=z,
                       substrate_shear_stress=z, normal_stress=z, n_contacts=z,
                       iterations=z, residual=z, converged=np.ones(len(drives), bool),
                       seconds=z, crossings=z, rejected=z, messages=[""] * len(drives),
                       snapshots=snaps)


def _periodic(theta_deg, lam, **kw):
    return fp.Interface.periodic(A, radius=R, height=H, theta=math.radians(theta_deg),
                                 lam=lam, **kw)


# ----------------------------------------------------------------- theory
@pytest.mark.parametrize("theta_deg", [1.0, 2.0, 5.0, 10.0])
def test_frank_bilby_twist(theta_deg):
    th = math.radians(theta_deg)
    fams = dm.frank_bilby(th, 1.0, A)
    assert len(fams) == 2
    for f in fams:
        # closed forms, a few float operations apart: 1e-12 relative
        assert f.spacing == pytest.approx(A / (2 * math.sin(th / 2)), rel=1e-12)
        assert f.angle == pytest.approx(th / 2, rel=1e-9)
        assert f.character == "screw"
        assert np.hypot(*f.burgers) == pytest.approx(A, rel=1e-15)
    # drive along +y: the family with b along y moves by D/a_t cos(theta) per unit
    # drive, the one with b along x by D/a_t sin(theta)
    D = A / (2 * math.sin(th / 2))
    assert fams[1].glide == pytest.approx(-D / A * math.cos(th), rel=1e-12)
    assert fams[0].glide == pytest.approx(-D / A * math.sin(th), rel=1e-12)


@pytest.mark.parametrize("lam", [1.006, 1.023, 0.98])
def test_frank_bilby_mismatch(lam):
    fams = dm.frank_bilby(0.0, lam, A)
    for f in fams:
        assert f.spacing == pytest.approx(A * lam / abs(lam - 1), rel=1e-9)
        assert f.character == "edge"
        assert f.angle == pytest.approx(math.pi / 2, abs=1e-12)


def test_frank_bilby_general_and_degenerate():
    th, lam = math.radians(3.0), 1.01
    for f in dm.frank_bilby(th, lam, A):
        # D = a lam / sqrt(1 + lam^2 - 2 lam cos theta), the moire period
        assert f.spacing == pytest.approx(A * lam / math.sqrt(1 + lam**2 - 2 * lam * math.cos(th)),
                                          rel=1e-12)
        assert math.cos(f.angle) == pytest.approx(
            math.sin(th) / math.sqrt(1 + lam**2 - 2 * lam * math.cos(th)), rel=1e-9)
    assert dm.frank_bilby(0.0, 1.0, A) == ()
    with pytest.raises(ValueError, match="spacing"):
        dm.frank_bilby(0.1, 1.0, -1.0)
    assert dm.character(math.radians(5)) == "screw"
    assert dm.character(math.radians(45)) == "mixed"
    assert dm.character(math.radians(89)) == "edge"


# --------------------------------------------------------- rigid lattices
RIGID = [(5.0, 1.0, dict(tol=1e-3, repeat=3), "screw"),
         (10.0, 1.0, dict(), "screw"),
         (0.0, 1.023, dict(), "edge"),
         (1.0, 1.0175, dict(), "mixed")]


@pytest.mark.parametrize("theta_deg, lam, kw, kind", RIGID)
def test_rigid_lattices_equal_frank_bilby(theta_deg, lam, kw, kind):
    iface = _periodic(theta_deg, lam, **kw)
    r = fp.dislocations(_result(iface, (0.0, 2e-6, 4e-6)), interface=iface)
    assert len(r.families) == 2
    assert r.singularities == 0
    for f in r.families:
        th = f.theory
        # a linear disregistry: the interpolated crossings lie on straight lines and
        # the Fourier peak is an exact bin of the cell: agreement to rounding
        assert f.spacing == pytest.approx(th.spacing, rel=1e-9)
        assert f.spacing_fourier == pytest.approx(th.spacing, rel=1e-9)
        assert f.direction == pytest.approx(th.direction, abs=1e-9)
        assert f.burgers == pytest.approx(th.burgers, abs=1e-9 * A)
        assert f.character == kind == th.character
        assert f.direction_spread < 1e-9
        # no localisation: uniform phases, half the pillars in the core band
        # (1 % for the discreteness of the commensurate phases)
        assert f.core_fraction == pytest.approx(0.5, abs=0.01)
        assert f.core_width == pytest.approx(f.spacing / 2, rel=0.02)
        # rigid sliding: the lines move by the moire magnification
        assert f.glide == pytest.approx(th.glide, rel=1e-9, abs=1e-9)


def test_rigid_glide_track():
    iface = _periodic(5.0, 1.0, tol=1e-3, repeat=3)
    drives = np.linspace(0.0, 6e-6, 7)
    g = dm.track(_result(iface, drives), interface=iface)
    for k, th in enumerate(g.theory):
        assert g.shift[k] == pytest.approx(th.glide * drives, abs=1e-9 * A)
        assert g.velocity[k] == pytest.approx(th.glide, rel=1e-9)
        assert g.normal[k] == pytest.approx(th.normal, abs=1e-9)


def test_rigid_open_patch():
    # an open top patch over a larger bottom: edges, no exact Fourier bin
    th = math.radians(5.0)
    iface = fp.Interface.open((60, 60), (80, 80), A, radius=R, height=H, theta=th)
    r = fp.dislocations(_result(iface), interface=iface)
    assert len(r.families) == 2
    for f in r.families:
        assert f.character == "screw"
        # a patch of side W holds between floor and ceil of W/D lines per family,
        # so the line length per area is D-accurate only to D/W (here 0.19; 2.8 %
        # measured); the zero-padded Fourier peak is refined parabolically, 1 %
        D = A / (2 * math.sin(th / 2))
        assert f.spacing == pytest.approx(D, rel=D / (59 * A))
        assert f.spacing_fourier == pytest.approx(A / (2 * math.sin(th / 2)), rel=0.01)


def test_glide_of_wavy_lines_reads_the_fundamental():
    # Lines of b along y made wavy along their length (u_y = 0.35 a sin(4 pi x / L),
    # static): exp(i phi_y) then has Jacobi-Anger harmonics (2n, 1) of amplitude
    # J_n(2.2), so its Fourier peak is the (2, 1) bin, |q| = sqrt(5) |q_FB| (the
    # relaxed lambda = 1.006 cell of study 15 shows the same).  The drive shifts every
    # phase by the same g_t . e_s Y, so the lines glide by exactly the rigid moire
    # magnification; read at the Fourier peak it would come out sqrt(5) too small.
    iface = _periodic(0.0, 1.0 + 1 / 42, supercell=((43, 0), (42, 0)), repeat=2)
    L = A * iface.lam / (iface.lam - 1)
    x = iface.top.positions[:, 0]
    u = np.column_stack([np.zeros_like(x), 0.35 * A * np.sin(4 * math.pi * x / L)])
    drives = np.linspace(0.0, 4e-6, 5)
    res = _result(iface, drives, u=u)
    r = fp.dislocations(res, interface=iface)
    f1 = next(f for f in r.families if f.component == 1)
    # the case is the one meant: the Fourier peak is the harmonic, the lines are not
    assert f1.spacing_fourier == pytest.approx(f1.theory.spacing / math.sqrt(5), rel=1e-9)
    assert f1.spacing == pytest.approx(f1.theory.spacing, rel=1e-9)
    g = dm.track(res, interface=iface)
    # a uniform phase shift of every pillar: exact to rounding
    assert g.velocity[1] == pytest.approx(g.theory[1].glide, rel=1e-9)
    assert f1.glide == pytest.approx(f1.theory.glide, rel=1e-9)
    assert g.normal[1] == pytest.approx(f1.theory.normal, abs=1e-9)


# ------------------------------------------------------------- disregistry
def test_disregistry_brute_force():
    rng = np.random.default_rng(7)
    iface = _periodic(5.0, 1.0, tol=1e-3, repeat=2)
    n, m = iface.top.n_sites, iface.bottom.n_sites
    x_top = iface.top.positions + rng.uniform(-0.1, 0.1, (n, 2)) * A
    shift = np.array([0.13, -0.31]) * A
    x_bot = iface.bottom.positions + shift            # uniform v: exact nearest-site offset
    f = dm.disregistry(x_top, x_bot, iface.bottom)
    # brute force: offset from the nearest displaced bottom pillar, reduced to [0, a)^2
    d = x_top[:, None, :] - x_bot[None, :, :]
    d = iface.bottom.minimum_image(d)
    j = np.argmin(np.hypot(d[..., 0], d[..., 1]), axis=1)
    ref = np.mod(d[np.arange(n), j] / A, 1.0)
    diff = np.abs(f - ref)
    assert np.max(np.minimum(diff, 1 - diff)) < 1e-9     # rounding of positions ~1e-15


# -------------------------------------------------------- Peierls-Nabarro
def _pn_staircase(x, L, zeta):
    """Periodic Peierls-Nabarro slip count: steps 0 -> 1 of width ~zeta at x = mL."""
    m = np.round(x / L)
    return m + 0.5 + np.arctan(np.tan(np.pi * (x / L - m)) / np.tanh(np.pi * zeta / L)) / np.pi


@pytest.mark.parametrize("zeta_a", [1.5, 3.0, 8.0])
def test_core_width_peierls_nabarro(zeta_a):
    iface = _periodic(0.0, 1.0 + 1 / 42, supercell=((43, 0), (42, 0)), repeat=2)
    L = A * iface.lam / (iface.lam - 1)                     # 43 a_b, two lines per cell
    x = iface.top.positions[:, 0]
    rigid = (x - x.min()) / L
    staircase = _pn_staircase(x - x.min() - 0.3 * L, L, zeta_a * A)
    # displace the top pillars across x so that their disregistry follows the PN array
    uu = (staircase - (rigid - 0.3)) * A
    uu -= uu.mean()
    u = np.column_stack([uu, np.zeros_like(uu)])
    r = fp.dislocations(_result(iface, u=u), interface=iface)
    f0 = next(f for f in r.families if f.component == 0)
    f1 = next(f for f in r.families if f.component == 1)
    exact = 2 * L / np.pi * math.atan(math.tanh(np.pi * zeta_a * A / L))   # -> 2 zeta
    # the band is counted on pillars a_t apart: +-1 pillar per line and cell side
    assert f0.core_width == pytest.approx(exact, abs=1.1 * A)
    assert f0.spacing == pytest.approx(L, rel=1e-6)
    assert f1.core_fraction == pytest.approx(0.5, abs=0.01)      # untouched: rigid


def test_core_width_narrows_with_zeta():
    iface = _periodic(0.0, 1.0 + 1 / 42, supercell=((43, 0), (42, 0)), repeat=2)
    L = A * iface.lam / (iface.lam - 1)
    x = iface.top.positions[:, 0]
    widths = []
    for zeta in (20.0, 5.0, 1.5):
        stair = _pn_staircase(x - x.min(), L, zeta * A)
        uu = (stair - (x - x.min()) / L) * A
        u = np.column_stack([uu - uu.mean(), np.zeros_like(uu)])
        r = fp.dislocations(_result(iface, u=u), interface=iface)
        widths.append(next(f for f in r.families if f.component == 0).core_width)
    assert widths[0] > widths[1] > widths[2]


# ------------------------------------------------ relaxed cells (done when)
def _slide(iface, **kw):
    law = fp.BendingLaw(h_c=8e-6)
    mat = fp.Material(shear_modulus=0.67e6, poisson=0.5, thickness=1e-3)
    return fp.slide(iface, law, mat, fp.Drive(travel=2e-6, step=1e-6), mode="fft",
                    snapshot_every=1, **kw)


def test_done_when_twist_5deg():
    iface = _periodic(5.0, 1.0, tol=1e-3, repeat=3)
    res = _slide(iface)
    assert res.all_converged
    r = fp.dislocations(res, interface=iface)
    assert [f.character for f in r.families] == ["screw", "screw"]
    target = A / (2 * math.sin(math.radians(2.5)))
    for f in r.families:
        assert abs(f.spacing / target - 1) < 0.02               # the 2 %
        assert abs(f.spacing_fourier / target - 1) < 0.02
        assert np.hypot(*f.burgers) == pytest.approx(A, rel=1e-9)
        assert f.glide is not None and math.isfinite(f.glide)


@pytest.mark.slow
def test_done_when_mismatch_1023():
    iface = _periodic(0.0, 1.023)                              # 7569 + 7921 sites
    res = _slide(iface)
    r = fp.dislocations(res, interface=iface)
    assert [f.character for f in r.families] == ["edge", "edge"]
    target = A * 1.023 / 0.023
    for f in r.families:
        assert abs(f.spacing / target - 1) < 0.02
        assert abs(f.spacing_fourier / target - 1) < 0.02


def test_softer_substrate_localises():
    # substrates softer than the pillars (pillar material fixed): the disregistry of
    # the family whose b lies along the drive localises; the rigid limit does not
    iface = _periodic(5.0, 1.0, tol=1e-3, repeat=3)
    pillar = fp.Material(shear_modulus=0.67e6, poisson=0.5)
    fractions = []
    for G in (67e6, 0.067e6):
        res = fp.slide(iface, fp.BendingLaw(h_c=8e-6),
                       fp.Material(shear_modulus=G, poisson=0.5, thickness=1e-3),
                       fp.Drive(travel=1e-6, step=1e-6), mode="fft", snapshot_every=1,
                       pillar_material=pillar)
        r = fp.dislocations(res, interface=iface, glide=False)
        fractions.append(next(f for f in r.families if f.component == 1).core_fraction)
    assert fractions[0] == pytest.approx(0.5, abs=0.02)       # stiff: uniform
    assert fractions[1] < 0.25                                # soft: 0.11 measured


# ------------------------------------------------------ sources and output
def test_sources_and_errors(tmp_path):
    iface = _periodic(5.0, 1.0, tol=1e-3, repeat=2)
    res = _result(iface, (0.0, 1e-6))
    with pytest.raises(ValueError, match="interface"):
        fp.dislocations(res)
    with pytest.raises(ValueError, match="increment"):
        fp.dislocations(res, 7, interface=iface)
    with pytest.raises(ValueError, match="source"):
        fp.dislocations(tmp_path)
    a = fp.dislocations(res, 1, interface=iface)
    b = fp.dislocations(res, -1, interface=iface)
    assert a.increment == b.increment == 1
    doc = json.loads(json.dumps(a.to_dict()))
    assert doc["n_families"] == 2 and doc["families"][0]["character"] == "screw"


def test_outdir_round_trip(tmp_path):
    """A run folder: the analysis from fields.npz equals the in-memory one."""
    from fftpillar.cli import main
    case = tmp_path / "p.toml"
    case.write_text(
        '[geometry]\nkind = "periodic"\nspacing = 20e-6\nradius = 5e-6\nheight = 16e-6\n'
        'theta_deg = 5.0\nlam = 1.0\ntol = 1e-3\nrepeat = 2\n'
        '[material]\nshear_modulus = 0.67e6\npoisson = 0.5\nthickness = 1e-3\n'
        '[contact]\nlaw = "bending"\nh_c = 8e-6\n'
        '[drive]\ntravel = 2e-6\nstep = 1e-6\n[substrate]\nmode = "fft"\n'
        '[output]\nsnapshot_every = 1\n')
    out = tmp_path / "run"
    assert main(["run", str(case), "-o", str(out), "-q"]) == 0
    assert main(["dislocations", str(out)]) == 0
    doc = json.loads((out / "dislocations.json").read_text())
    assert (out / "dislocations.png").stat().st_size > 0
    run = fp.load_run(out)
    r_dir = fp.dislocations(out)
    r_run = fp.dislocations(run)
    import dataclasses
    r_mem = fp.dislocations(dataclasses.replace(run, fields={}),
                            interface=run.spec.interface())
    for f1, f2 in zip(r_dir.families, r_run.families):
        assert f1.spacing == f2.spacing and f1.core_width == f2.core_width
    # the stored geometry rebuilt from positions gives the same numbers as the
    # Interface itself (same positions, same bonds): 1e-12 relative
    for f1, f2 in zip(r_dir.families, r_mem.families):
        assert f1.spacing == pytest.approx(f2.spacing, rel=1e-12)
    assert doc["families"][0]["spacing_m"] == pytest.approx(r_dir.families[0].spacing)
    assert "glide" in doc
