"""Study 15: the interface as a dislocation array against Frank-Bilby theory.

On periodic cells (no edges) at the paper's micro scale (a = 20 µm, R = 5 µm,
h_p = 16 µm, G = 0.67 MPa, 1 mm layers, the bending law at h_c = 8 µm, FFT):

1. **Spacing, character, Burgers vector.**  Pure twist θ = 1, 2, 5, 10° at λ = 1;
   pure mismatch λ = 1.006 and 1.023 at θ = 0; one mixed case (θ = 1°, λ = 1.0175,
   lines at ~45° to b), on the cells of ``CASES`` (1625 to 28224 sites a layer).
   Each cell is slid 1 a at dY = a/8 and analysed at its last snapshot
   (:func:`fftpillar.dislocations`): two families, spacing within 2 % of
   Frank-Bilby at the cell's realised (θ, λ) (and of the requested one), screw for
   twist, edge for mismatch, |b| = a.  The two spacing measures (line length, Fourier
   peak) are reported side by side.
2. **Core width.**  θ = 5° on a 2385-site cell (the 265-site cell x 3 x 3), the substrate
   softened with the pillars held at G = 0.67 MPa (so that only the substrate/pillar
   stiffness ratio changes): the rigid limit (u = v = 0), G = 67, 6.7, 0.67, 0.067,
   0.0067 MPa at h = 1 mm, and h = 0.1 and 10 mm at G = 0.67 MPa (FIRE, as
   everywhere here; where it stagnates, G = 0.0067 MPa, the library default).  Core
   width over spacing: 1/2 without localisation (uniform disregistry).
3. **Glide.**  From the snapshots of the slides of part 1: the motion of the lines per
   unit drive (the slope over the second half of the travel, after the layers'
   loading transient), against the Frank-Bilby magnification -(D/a_t)(e_t,k . e_s).

Slides are cached in ``results/study_15_partial.json`` keyed by case and library
commit.
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp

import common
from common import A, H_C, H_P, NU, R, Cache, Study, Timer, describe_law, log, plt

G = common.G
# The cells [choice, for ~25 min on a loaded 2-core machine]: for each (theta, lam)
# the smallest periodic cell whose realised Frank-Bilby spacing is within 0.6 % of
# the requested one (so that the 2 % check tests the measurement, not the cell),
# with at least one moire period along each lattice axis.  Sites (top + bottom) and
# realised-vs-requested spacing:
#   twist 1 deg   tol 2e-4        3250 + 3249    -0.52 %   (one moire cell)
#   twist 2 deg   tol 2e-4        1625 + 1625    -0.51 %   (one moire cell)
#   twist 5 deg   tol 1e-3 x 3    2385 + 2385    +0.42 %   (the done-when test's cell)
#   twist 10 deg  tol 3e-4        1746 + 1745    +0.02 %
#   lam 1.006     168 a_b = 167 a_t, 27889 + 28224  +0.20 %  (D = 168 a: one period
#                 is the smallest cell; find_supercell's tol 1e-4 cell is -1.6 % off)
#   lam 1.023     tol 1e-4        7569 + 7921    +0.05 %   (two periods: one period
#                 of 44/43 is -1.1 % off)
#   mixed 1 deg, 1.0175  tol 2e-4   1625 + 1682  +0.05 %
CASES = (("twist", 1.0, 1.0, {"tol": 2e-4}),
         ("twist", 2.0, 1.0, {"tol": 2e-4}),
         ("twist", 5.0, 1.0, {"tol": 1e-3, "repeat": 3}),
         ("twist", 10.0, 1.0, {"tol": 3e-4}),
         ("mismatch", 0.0, 1.006, {"supercell": ((168, 0), (167, 0))}),
         ("mismatch", 0.0, 1.023, {"tol": 1e-4}),
         ("mixed", 1.0, 1.0175, {"tol": 2e-4}))
TRAVEL = A
STEP = A / 8
SOFT = [(67e6, 1e-3), (6.7e6, 1e-3), (0.67e6, 1e-3), (0.067e6, 1e-3), (0.0067e6, 1e-3),
        (0.67e6, 1e-4), (0.67e6, 1e-2)]
CORE_TRAVEL = A
CORE_STEP = A / 10


def _dm():
    import importlib
    return importlib.import_module("fftpillar.dislocations")


def _slide(iface, *, G_sub=G, h=1e-3, travel=TRAVEL, step=STEP, relaxation=None):
    pillar = fp.Material(shear_modulus=G, poisson=NU)
    with Timer() as t:
        res = fp.slide(iface, common.bending_law(H_C),
                       fp.Material(shear_modulus=G_sub, poisson=NU, thickness=h),
                       fp.Drive(travel=travel, step=step),
                       relaxation=relaxation or common.fast_relaxation(), mode="fft",
                       snapshot_every=1, pillar_material=pillar)
    return res, t.seconds


def _family_record(f):
    return {"component": f.component, "character": f.character,
            "angle_deg": math.degrees(f.angle), "spacing": f.spacing,
            "spacing_fourier": f.spacing_fourier, "theory_spacing": f.theory.spacing,
            "theory_character": f.theory.character,
            "burgers": f.burgers.tolist(), "core_width": f.core_width,
            "core_fraction": f.core_fraction, "direction_spread_deg":
            math.degrees(f.direction_spread), "facets": len(f.facets)}


def _spacing_case(kind, theta_deg, lam, cell, cache, quick):
    key = Cache.key("spacing", kind, theta_deg, lam, sorted(cell.items()), TRAVEL, STEP,
                    quick)
    hit = cache.get(key)
    if hit:
        return hit
    iface = fp.Interface.periodic(A, radius=R, height=H_P, theta=math.radians(theta_deg),
                                  lam=lam, **cell)
    travel, step = (A / 2, A / 4) if quick else (TRAVEL, STEP)
    res, secs = _slide(iface, travel=travel, step=step)
    dm = _dm()
    r = fp.dislocations(res, interface=iface, glide=False)
    g = dm.track(res, interface=iface)
    half = g.drive >= g.drive[-1] / 2
    steady = [float(np.polyfit(g.drive[half], g.shift[k][half], 1)[0])
              if half.sum() >= 2 and np.all(np.isfinite(g.shift[k])) else math.nan
              for k in range(2)]
    rec = {"kind": kind, "theta_deg": theta_deg, "lam": lam,
           "theta_realised_deg": math.degrees(iface.theta), "lam_realised": iface.lam,
           "n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
           "seconds": secs, "converged": bool(res.all_converged),
           "families": [_family_record(f) for f in r.families],
           "requested_spacing": A * lam / math.sqrt(1 + lam**2 - 2 * lam * math.cos(
               math.radians(theta_deg))),
           "glide_steady": steady, "glide_all": g.velocity.tolist(),
           "glide_theory": [t.glide for t in g.theory],
           "glide_drive": g.drive.tolist(), "glide_shift": g.shift.tolist(),
           "singularities": r.singularities}
    cache.put(key, rec)
    log(f"study 15 {kind} θ={theta_deg}° λ={lam}: {iface.top.n_sites} top, {secs:.0f} s")
    return rec


def _core_iface(quick):
    return fp.Interface.periodic(A, radius=R, height=H_P, theta=math.radians(5.0),
                                 lam=1.0, tol=1e-3, repeat=2 if quick else 3)


def _core_case(G_sub, h, cache, quick):
    key = Cache.key("core", G_sub, h, CORE_TRAVEL, CORE_STEP, quick)
    hit = cache.get(key)
    if hit:
        return hit
    iface = _core_iface(quick)
    if G_sub is None:                               # the rigid limit: u = v = 0
        from fftpillar.sliding import SlideResult
        n, m = iface.top.n_sites, iface.bottom.n_sites
        z = np.zeros(1)
        res = SlideResult(drive=z, shear_stress=z, substrate_shear_stress=z,
                          normal_stress=z, n_contacts=z, iterations=z, residual=z,
                          converged=np.ones(1, bool), seconds=z, crossings=z, rejected=z,
                          messages=[""], snapshots={0: {"u": np.zeros((n, 2)),
                                                        "v": np.zeros((m, 2)),
                                                        "relative_shear": np.zeros(n)}})
        secs = 0.0
    else:
        res, secs = _slide(iface, G_sub=G_sub, h=h, travel=CORE_TRAVEL, step=CORE_STEP)
        solver = "fire"
        if not res.all_converged:
            # FIRE stagnates on the softest substrate (G = 0.0067 MPa: residual 1e-5
            # against ftol 9e-13 at the first increment); the library's default
            # (auto: Euler for a law that releases abruptly) converges there
            res, more = _slide(iface, G_sub=G_sub, h=h, travel=CORE_TRAVEL,
                               step=CORE_STEP, relaxation=fp.Relaxation())
            secs += more
            solver = "auto (Euler), after FIRE stagnated"
    r = fp.dislocations(res, interface=iface, glide=False)
    rec = {"G": G_sub, "h": h, "seconds": secs, "converged": bool(res.all_converged),
           "solver": None if G_sub is None else solver,
           "increments": int(len(res.drive)),
           "families": [_family_record(f) for f in r.families],
           "tau": float(res.shear_stress[-1])}
    cache.put(key, rec)
    log(f"study 15 core G={G_sub} h={h}: {secs:.0f} s")
    return rec


def run(quick=False) -> Study:
    st = Study("study_15", "Dislocation arrays: Frank-Bilby spacing, character, core "
                           "width and glide on periodic cells")
    st.law = describe_law(common.bending_law(H_C)) + " (pillars G = 0.67 MPa throughout)"
    cache = Cache("study_15_partial")
    cases = CASES[:3] if quick else CASES
    spacing = [_spacing_case(k, t, lam, cell, cache, quick) for k, t, lam, cell in cases]
    soft = SOFT[:2] if quick else SOFT
    core = [_core_case(None, None, cache, quick)] + [_core_case(g, h, cache, quick)
                                                     for g, h in soft]
    st.data = {"spacing": spacing, "core": core}
    _rows(st, st.data)
    st.text = interpret(st.data)
    _figures(st, st.data)
    st.data["slide_seconds"] = (sum(c["seconds"] for c in spacing)
                                + sum(c["seconds"] for c in core))
    return st


def _expected_character(kind):
    return {"twist": "screw", "mismatch": "edge", "mixed": "mixed"}[kind]


def _rows(st, data):
    for c in data["spacing"]:
        name = (f"θ = {c['theta_deg']:g}°, λ = {c['lam']:g} ({c['n_top']} + "
                f"{c['n_bottom']} sites)")
        fams = c["families"]
        want = _expected_character(c["kind"])
        ok_fam = len(fams) == 2 and all(f["character"] == want for f in fams)
        st.row(f"{name}: families and character", f"2, {want}",
               (", ".join(f"{f['character']} ({f['angle_deg']:.1f}° to b)" for f in fams)
                or "none") + ("" if c["converged"] else " (slide NOT converged)"),
               ok_fam and c["converged"])
        if not fams:
            continue
        err = max(abs(f["spacing"] / f["theory_spacing"] - 1) for f in fams)
        err_req = max(abs(f["spacing"] / c["requested_spacing"] - 1) for f in fams)
        err_f = max(abs(f["spacing_fourier"] / f["theory_spacing"] - 1) for f in fams)
        # the 2 %: against the cell's realised (theta, lam) and the requested
        # one (the cells are within 0.6 % of it, CASES)
        st.row(f"{name}: spacing vs Frank-Bilby D = {c['requested_spacing'] * 1e6:.4g} µm",
               "within 2 % (realised and requested θ, λ)",
               f"lines {100 * err:.3f} %, Fourier {100 * err_f:.3f} % (realised); "
               f"{100 * err_req:.3f} % (requested)", max(err, err_req) < 0.02)
        # b is a lattice vector from the circuits, averaged over segments that all
        # carry the same one: |b| = a to rounding (1e-6 leaves room for none)
        blen = max(abs(math.hypot(*f["burgers"]) / A - 1) for f in fams)
        st.row(f"{name}: |b|", "a = 20 µm", f"|b|/a - 1 = {blen:.1e}", blen < 1e-6)
    rigid = data["core"][0]
    for c in data["core"]:
        f1 = next((f for f in c["families"] if f["component"] == 1), None)
        f0 = next((f for f in c["families"] if f["component"] == 0), None)
        label = "rigid (u = v = 0)" if c["G"] is None else \
            f"G = {c['G'] / 1e6:g} MPa, h = {c['h'] * 1e3:g} mm"
        if f1 is None or f0 is None:
            st.row(f"core width, θ = 5°, {label}", "two families", "missing", False)
            continue
        ok = None
        expect = "w/D"
        if c is rigid:
            # rigid: the phases of a commensurate cell are evenly spaced, so the
            # half-circle count is 1/2 to their discreteness (a few / 2385 here);
            # 0.01 as in test_dislocations' rigid cells
            ok = abs(f1["core_fraction"] - 0.5) < 0.01 and abs(f0["core_fraction"] - 0.5) < 0.01
            expect = "1/2 (uniform disregistry)"
        note = ""
        if c["G"] is not None:
            note = (f" [{c.get('solver', 'fire')}]" if c.get("solver", "fire") != "fire"
                    else "")
            if not c["converged"]:
                note += " (slide NOT converged)"
                ok = False
        st.row(f"core width, θ = 5°, {label}", expect,
               f"b ∥ drive: {f1['core_fraction']:.3f} ({f1['core_width'] * 1e6:.1f} µm); "
               f"b ⊥ drive: {f0['core_fraction']:.3f}" + note, ok)
    g1 = [c for c in data["core"] if c["G"] is not None and c["h"] == 1e-3]
    g1.sort(key=lambda c: -c["G"])
    fr = [next(f for f in c["families"] if f["component"] == 1)["core_fraction"] for c in g1]
    # monotone to 0.01: same cell and pillars throughout, and one pillar crossing a
    # band edge moves the fraction by 1/2385 = 4e-4, so 0.01 allows ~24 of them
    # between neighbouring G; and by more than 0.1 over the sweep (a localisation,
    # not noise: the band edges would have to move by > 1 pillar row, a/D = 0.09)
    st.row("core narrows as the substrate softens (h = 1 mm, G from 67 to 0.0067 MPa)",
           "w/D decreasing", " → ".join(f"{x:.3f}" for x in fr),
           all(b <= a + 0.01 for a, b in zip(fr, fr[1:])) and fr[-1] < fr[0] - 0.1
           and all(c["converged"] for c in g1))
    for c in data["spacing"]:
        if not c["families"]:
            continue
        th = c["glide_theory"][1]
        v = c["glide_steady"][1]
        st.row(f"glide per unit drive, b ∥ drive, θ = {c['theta_deg']:g}°, "
               f"λ = {c['lam']:g}", f"Frank-Bilby {th:.3g}",
               f"{v:.3g} (ratio {v / th:.3f})" if th else f"{v:.3g}", None)


def interpret(data) -> str:
    sp = data["spacing"]
    worst = max((abs(f["spacing"] / f["theory_spacing"] - 1) for c in sp
                 for f in c["families"]), default=math.nan)
    core = data["core"]
    g1 = sorted([c for c in core if c["G"] is not None and c["h"] == 1e-3],
                key=lambda c: -c["G"])
    fr = [(c["G"], next(f for f in c["families"] if f["component"] == 1)["core_fraction"])
          for c in g1]
    # cores narrower than one pillar spacing: counted on the pillars, only bounded
    sharp = [(c["G"], f["core_width"]) for c in g1 for f in c["families"]
             if f["component"] == 1 and f["core_width"] < A]
    sharp_text = "".join(
        f" At G = {g / 1e6:g} MPa the core ({w * 1e6:.1f} µm) is narrower than one "
        f"pillar spacing a = {A * 1e6:g} µm: the slip is taken up across single bonds, "
        "and the measure, counted on the pillars, only bounds it." for g, w in sharp)
    hs = sorted([c for c in core if c["G"] == 0.67e6], key=lambda c: c["h"])
    D_core = core[0]["families"][0]["theory_spacing"]
    hf = [(c["h"], next(f for f in c["families"] if f["component"] == 1)["core_fraction"])
          for c in hs]
    ratios = [(c["theta_deg"], c["lam"], c["glide_steady"][1] / c["glide_theory"][1])
              for c in sp if c["families"] and c["glide_theory"][1]]
    # the Fourier peak is the dominant period of the pattern: a harmonic where the
    # relaxed lines are wavy (|q| / |q_FB| = sqrt(m^2 + n^2) for the (m, n) bin)
    harm = [(c, f) for c in sp for f in c["families"]
            if abs(f["spacing_fourier"] / f["theory_spacing"] - 1) > 0.02]
    if harm:
        fourier = ("The Fourier-peak spacing agrees with the line spacing except on "
                   + "; ".join(f"θ = {c['theta_deg']:g}°, λ = {c['lam']:g}, b along "
                               f"{'xy'[f['component']]} (|q|/|q_FB| = "
                               f"{f['theory_spacing'] / f['spacing_fourier']:.4f})"
                               for c, f in harm)
                   + ", where the relaxed lines are wavy along their length and the "
                   "peak is a harmonic of the moiré cell (√5 = 2.2361: the (2, 1) bin), "
                   "not the line spacing; the glide is read at the fundamental (the "
                   "winding of the phase), so it is not affected. ")
    else:
        fourier = "The line-length and Fourier-peak spacings agree on every cell. "
    return (
        "On every periodic cell the analysis finds the two families that Frank-Bilby "
        "theory predicts for two square lattices (one per bottom lattice axis), with "
        "the predicted character (screw for twist, edge for mismatch, mixed for the "
        f"mixed case) and |b| = a; the largest spacing error is {100 * worst:.3f} % "
        "against the realised (θ, λ) (on a periodic cell the number of lines is "
        "fixed by the two lattices, so this checks that every line is found once). "
        + fourier + "The relaxation does not change the spacing, but it localises the "
        "slip of the family whose Burgers vector lies along the drive: its core width "
        "over spacing falls from 1/2 (rigid: uniform disregistry) as the substrate "
        "softens against the pillars, "
        + ", ".join(f"{x:.3f} at G = {g / 1e6:g} MPa" for g, x in fr)
        + " (h = 1 mm)." + sharp_text + " With thickness at G = 0.67 MPa: "
        + ", ".join(f"{x:.3f} at h = {h * 1e3:g} mm" for h, x in hf)
        + f": the thickness barely matters, since at the moiré wavelength D = "
        f"{D_core * 1e6:.0f} µm every layer swept is thick (2πh/D = "
        + ", ".join(f"{2 * math.pi * h / D_core:.3g}" for h, _ in hf)
        + ", all above 1: each acts on the array as a half-space; h would matter "
        f"below ~D/2π = {D_core / (2 * math.pi) * 1e6:.0f} µm), so the core is set "
        "by G. The family with b across the drive stays near 1/2: the pillars are "
        "pushed along the drive, not across it. The core width is resolved to about "
        "one pillar spacing (it is counted on the top pillars). Glide: the lines of "
        "the family with b along the drive move by "
        + ", ".join(f"{r:.2f}" for _, _, r in ratios)
        + " of the rigid moiré magnification per unit drive over the second half of "
        "a slide of one spacing a (θ, λ in the order of the table); a ratio below 1 means the "
        "array lags the rigid moiré while pairs stick and the layers load (the "
        "transient of 1 mm layers is ~τh/G ≈ 10-15 µm of drive), above 1 that it "
        "catches up at releases; over a whole period a_t of steady sliding the ratio "
        "must average to 1, which so short a slide does not show.")


def _figures(st, data):
    sp = data["spacing"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for c in sp:
        for f in c["families"]:
            ax[0].plot(f["theory_spacing"] / A, f["spacing"] / A, "o",
                       color={"twist": "C0", "mismatch": "C3", "mixed": "C2"}[c["kind"]],
                       label=c["kind"])
            ax[0].plot(f["theory_spacing"] / A, f["spacing_fourier"] / A, "x", color="k")
    lim = [1, 300]
    ax[0].plot(lim, lim, "k:", lw=0.8)
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("Frank-Bilby spacing D / a")
    ax[0].set_ylabel("measured spacing / a (o lines, x Fourier)")
    h, l = ax[0].get_legend_handles_labels()
    keep = dict(zip(l, h))
    ax[0].legend(keep.values(), keep.keys(), fontsize="small")
    ax[0].set_title("spacing on relaxed periodic cells", fontsize=9)
    core = data["core"]
    for c in core:
        if c["G"] is None:
            continue
        f1 = next(f for f in c["families"] if f["component"] == 1)
        f0 = next(f for f in c["families"] if f["component"] == 0)
        ratio = c["G"] / G * (1e-3 / c["h"])
        ax[1].plot(ratio, f1["core_fraction"], "o", color="C3" if c["h"] == 1e-3 else "C1")
        ax[1].plot(ratio, f0["core_fraction"], "s", color="0.6", ms=4)
    ax[1].axhline(0.5, color="k", ls=":", lw=0.8, label="rigid limit 1/2")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("substrate stiffness (G / 0.67 MPa)(1 mm / h)")
    ax[1].set_ylabel("core width / spacing")
    ax[1].plot([], [], "o", color="C3", label="b ∥ drive, h = 1 mm (G swept)")
    ax[1].plot([], [], "o", color="C1", label="b ∥ drive, G = 0.67 MPa (h swept)")
    ax[1].plot([], [], "s", color="0.6", label="b ⊥ drive")
    ax[1].legend(fontsize="small")
    ax[1].set_title("core width at θ = 5° (pillars 0.67 MPa)", fontsize=9)
    st.figure(fig, "study15_spacing_core.png",
              "Left: measured line spacing against Frank-Bilby on relaxed periodic cells "
              "(twist, mismatch, mixed). Right: core width over spacing at θ = 5° as the "
              "substrate softens against the pillars (rigid limit 1/2).")
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for c in sp:
        if not c["families"]:
            continue
        D = c["families"][0]["theory_spacing"] / A
        ax.plot(D, abs(c["glide_steady"][1]), "o", color="C3")
        ax.plot(D, abs(c["glide_theory"][1]), "k_", ms=12)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("moiré magnification D / a")
    ax.set_ylabel("|glide| per unit drive, b ∥ drive")
    ax.plot([], [], "o", color="C3", label="measured (2nd half of a slide of a)")
    ax.plot([], [], "k_", label="Frank-Bilby (rigid)")
    ax.legend(fontsize="small")
    st.figure(fig, "study15_glide.png",
              "Glide of the family with b along the drive, per unit drive, against the "
              "moiré magnification D/a.")


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    s = run(quick=ap.parse_args().quick)
    for r in s.rows:
        print(r.verdict, r.check, "|", r.measured)
