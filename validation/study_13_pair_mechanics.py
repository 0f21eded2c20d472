"""Study 13: the single-pair mechanics (fftpillar.pairmech) against references and the
bending law.

Checks of the exact pillar (pure bending against the elliptic-integral elastica,
small loads against the linear compliance with shear and base tilt), of the pair
solver (mu = 0: drive work = stored energy), and the comparison with the bending
law at h_c = 4, 8, 12, 16 um, head-on (dx = 0) and at dx = R: release, peak force,
the force ratio at the bending law's release, the contact face angle against the
chord angle of the normal balance, and N(delta_y) with mu = 0.4.  Then the table
that a tabulated law reads (pair_table): its build time and how well bilinear
interpolation on it reproduces pair_path.  Micro-scale paper geometry, half-space
substrate.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special

import fftpillar as fp
from fftpillar import laws, pairmech as pm
from fftpillar.pillars import Pillars

from common import G, H_P, NU, R, Study, Timer, describe_law, fmt, log, material, plt

HCS = (4e-6, 8e-6, 12e-6, 16e-6)
MU = 0.4


def _pillars():
    return Pillars(radius=R, height=H_P, shear_modulus=G, poisson=NU)


def _elastica(alpha):
    """Tip-loaded elastica (y_l/l, z_l/l) from elliptic integrals, alpha^2 = P l^2/EI."""
    def eq(phi_l):
        m = (1 + math.sin(phi_l)) / 2
        return (special.ellipk(m) - special.ellipkinc(math.asin(1 / math.sqrt(2 * m)), m)
                - alpha)
    phi_l = optimize.brentq(eq, 1e-14, math.pi / 2 - 1e-14, xtol=1e-15, rtol=1e-15)
    m = (1 + math.sin(phi_l)) / 2
    t0 = math.asin(1 / math.sqrt(2 * m))
    return (1 - 2 * (special.ellipe(m) - special.ellipeinc(t0, m)) / alpha,
            math.sqrt(2 * math.sin(phi_l)) / alpha)


def _bilinear(tab, dx, d):
    off = tab.offsets
    k = int(np.clip(np.searchsorted(off, dx) - 1, 0, off.size - 2))
    w = (dx - off[k]) / (off[k + 1] - off[k])
    rel = (1 - w) * tab.release[k] + w * tab.release[k + 1]
    t = np.clip(d / rel, 0, 1)

    def f(a):
        return ((1 - w) * np.interp(t, tab.fractions, a[k])
                + w * np.interp(t, tab.fractions, a[k + 1]))
    return f(tab.force), f(tab.normal), rel


def run(quick: bool = False) -> Study:
    pil = _pillars()
    mat = material()
    sec = pm.section_constants(pil)
    st = Study("study_13", "Single-pair mechanics: exact pillars on tilting bases",
               law="fftpillar.pairmech.pair_path (the symmetric pair solver, mu = 0.4 "
                   "unless stated), compared with "
                   + describe_law(fp.BendingLaw(h_c=8e-6), vary=("h_c",)))
    data = {}

    # ---------------------------------------------------------- the cantilever
    ell = 12e-6
    errs = []
    for w_lin in np.linspace(0.05, 1.5, 8 if quick else 30):
        P = 3 * sec["EI"] * w_lin / ell**2
        r = pm.cantilever(P, ell, pil, mat, shear=False, base_rotation=False,
                          extension=False)
        y, z = _elastica(math.sqrt(P * ell**2 / sec["EI"]))
        errs.append(max(abs(r.deflection / ell - y) / y,
                        abs((ell - r.shortening) / ell - z) / z))
    data["elastica_max_rel_error"] = max(errs)
    st.row("pure bending, rigid base: load-point deflection and height vs the "
           "elliptic-integral elastica, linear w/l = 0.05 ... 1.5 (exact w/l up to 0.75)",
           "relative error < 1e-6", fmt(max(errs)), max(errs) < 1e-6)

    c_r = pm.base_rotation_compliance(mat, R)
    P = 1e-9
    lin = ell**3 / (3 * sec["EI"]) + ell / sec["GAs"] + c_r * ell**2
    r = pm.cantilever(P, ell, pil, mat)
    e_small = abs(r.deflection / P / lin - 1)
    data["small_load_rel_error"] = e_small
    data["compliance_terms"] = dict(bending=ell**3 / (3 * sec["EI"]),
                                    shear=ell / sec["GAs"], base=c_r * ell**2)
    st.row("small load (1 nN at l = 12 µm): compliance vs l³/(3EI) + l/(κ_s GA) "
           "+ 3(1−ν)l²/(8GR³)", "relative error < 1e-3", fmt(e_small), e_small < 1e-3)
    t = data["compliance_terms"]
    st.row("compliance terms at l = 12 µm (bending / shear / base tilt)", "informational",
           f"{t['bending']:.3g} / {t['shear']:.3g} / {t['base']:.3g} m/N "
           f"(base tilt {t['base'] / t['bending']:.2f}× bending)", None)

    # ---------------------------------------------------------- energy at mu=0
    e_max = 0.0
    for h_c in HCS:
        p0 = pm.pair_path(pil, mat, h_c, 0.0, mu=0.0, n_path=400)
        e_max = max(e_max, float(np.max(np.abs(p0.work - p0.energy)) / p0.energy[-1]))
    data["energy_max_rel_error"] = e_max
    st.row("μ = 0, dx = 0, h_c = 4–16 µm: drive work ∫P dδ_y vs stored energy of both "
           "pillars and bases, along the path", "< 1e-5 of U at release (trapezoid "
           "error of the work, ~(2c/400)²)", fmt(e_max), e_max < 1e-5)

    # ------------------------------------------------ pairs and the bending law
    rows = {}
    paths = {}
    for h_c in HCS:
        law = fp.BendingLaw(h_c=h_c)
        k_lin = law.pair_stiffness(pil)
        d_lin = law.release_displacement(pil)
        for dx in (0.0, R):
            p = pm.pair_path(pil, mat, h_c, dx, mu=MU)
            tip = pm.pair_path(pil, mat, h_c, dx, mu=MU, max_delta=8 * R)
            paths[(h_c, dx)] = p
            i_pk = int(np.argmax(p.force))
            slope = p.force[1] / p.delta_y[1]
            rec = dict(release=p.release, reason=p.reason, tip_release=tip.release,
                       tip_reason=tip.reason, peak_P=float(p.force.max()),
                       peak_at=float(p.delta_y[i_pk]), peak_N=float(p.normal.max()),
                       min_N=float(p.normal.min()), P_release=float(p.force[-1]),
                       N_release=float(p.normal[-1]), slope=float(slope),
                       stick_fraction=float(p.stick[1:].mean()),
                       face_angle_release=float(p.face_angle[-1]),
                       chord_angle_release=float(p.chord_angle[-1]),
                       tip_peak_N=float(tip.normal.max()),
                       tip_mean_N=float(np.trapezoid(tip.normal, tip.delta_y)
                                        / tip.release))
            if dx == 0.0:
                d_cmp = min(d_lin, p.release)
                P_ex = float(np.interp(d_cmp, p.delta_y, p.force))
                rec.update(k_lin=k_lin, delta_rel_lin=d_lin, peak_lin=k_lin * d_lin,
                           ratio_at_lin_release=k_lin * d_cmp / P_ex, at=d_cmp)
            rows[(h_c, dx)] = rec
            log(f"study 13 h_c={h_c * 1e6:.0f} dx={dx * 1e6:.0f}: release "
                f"{p.release * 1e6:.2f} ({p.reason}), tip {tip.release * 1e6:.2f} µm, "
                f"peak P {rec['peak_P'] * 1e6:.3f} µN, peak N {rec['peak_N'] * 1e6:.3f}")
    data["pairs"] = {f"{h * 1e6:.0f}um|dx={dx / R:.0f}R": v for (h, dx), v in rows.items()}

    for h_c in HCS:
        a, b = rows[(h_c, 0.0)], rows[(h_c, R)]
        st.row(f"h_c = {h_c * 1e6:.0f} µm, dx = 0 / R: release in the pair search (reason); "
               "the contact's slide off the tip", "informational",
               f"{a['release'] * 1e6:.2f} ({a['reason']}) / {b['release'] * 1e6:.2f} µm "
               f"({b['reason']}); tip at {a['tip_release'] * 1e6:.2f} / "
               f"{b['tip_release'] * 1e6:.2f} µm", None)
        st.row(f"h_c = {h_c * 1e6:.0f} µm, dx = 0 / R: peak P, peak N (μ = 0.4)",
               "P ≥ 0; N > 0 (the contact pushes the arrays apart)",
               f"P {a['peak_P'] * 1e6:.3f} / {b['peak_P'] * 1e6:.3f} µN, N "
               f"{a['peak_N'] * 1e6:.3f} / {b['peak_N'] * 1e6:.3f} µN, min N "
               f"{a['min_N'] * 1e6:.3g} / {b['min_N'] * 1e6:.3g} µN",
               a["min_N"] >= 0 and b["min_N"] >= 0)
        st.row(f"h_c = {h_c * 1e6:.0f} µm, dx = 0: bending law vs exact — initial "
               "slope, release, peak force, linear/exact force at the bending law's "
               "release", "informational",
               f"k {a['k_lin']:.3f} vs {a['slope']:.3f} N/m; δ_rel {a['delta_rel_lin'] * 1e6:.2f}"
               f" vs {a['release'] * 1e6:.2f} µm; peak {a['peak_lin'] * 1e6:.3f} vs "
               f"{a['peak_P'] * 1e6:.3f} µN; ratio {a['ratio_at_lin_release']:.3f} at "
               f"δ = {a['at'] * 1e6:.2f} µm", None)
        st.row(f"h_c = {h_c * 1e6:.0f} µm, dx = 0: face angle vs chord angle "
               "atan(δ_y/(2h_p − h_c)) at release", "informational",
               f"{math.degrees(a['face_angle_release']):.1f}° vs "
               f"{math.degrees(a['chord_angle_release']):.1f}° (tan ratio "
               f"{math.tan(a['face_angle_release']) / math.tan(a['chord_angle_release']):.2f})",
               None)

    # ------------------------------------------------------------------- table
    times, errs = {}, {}
    for h_c in (HCS[:2] if quick else HCS):
        with Timer() as tm:
            tab = pm.pair_table(pil, mat, h_c, mu=MU)
        times[h_c] = tm.seconds
        K = tab.offsets.size
        e = dict(early=0.0, late=0.0, edge=0.0, edge_table=0.0)
        fmax = tab.force.max()
        us = (np.arange(K - 1) + 0.5) / (K - 1) * tab.parameters["top"]
        for u in us[::(8 if quick else 2)]:
            dx = 2 * R * math.sin(0.5 * math.pi * u)
            p = pm.pair_path(pil, mat, h_c, dx, mu=MU, n_steps=tab.parameters["n_steps"])
            F, N, rel = _bilinear(tab, dx, p.delta_y)
            sel = p.delta_y <= min(rel, p.release)
            err = np.maximum(np.abs(F - p.force), np.abs(N - p.normal))[sel]
            t = (p.delta_y / p.release)[sel]
            if u <= 0.9:
                e["early"] = max(e["early"], float(err[t < 0.85].max() / p.force.max()))
                e["late"] = max(e["late"], float(err[t >= 0.85].max() / p.force.max()))
            else:
                e["edge"] = max(e["edge"], float(err.max() / p.force.max()))
                e["edge_table"] = max(e["edge_table"], float(err.max() / fmax))
        errs[h_c] = e
    key = lambda h: f"{h * 1e6:.0f}um"  # noqa: E731
    data["table"] = dict(seconds={key(h): v for h, v in times.items()},
                         errors={key(h): v for h, v in errs.items()},
                         grid=[tab.offsets.size, tab.fractions.size])
    st.row(f"pair_table build time, default grid {tab.offsets.size}×{tab.fractions.size}, "
           "per h_c", "seconds (< 30 s)", ", ".join(f"{v:.2f} s" for v in times.values()),
           max(times.values()) < 30)
    st.row("bilinear interpolation on the table vs pair_path (F and N) at mid-cell "
           "offsets |dx| ≤ 2R sin(0.45π), fractions t < 0.85, relative to the path's "
           "peak P, per h_c", "≲ 1e-3 (< 1.5e-3)",
           ", ".join(fmt(v["early"]) for v in errs.values()),
           max(v["early"] for v in errs.values()) < 1.5e-3)
    st.row("the same for t ≥ 0.85 (the late stick → slip kink of N(δ_y) moves with dx; "
           "first-order in the offset spacing)", "≲ 1e-3",
           ", ".join(fmt(v["late"]) for v in errs.values()),
           max(v["late"] for v in errs.values()) < 1.5e-3)
    st.row("the same for 2R sin(0.45π) < |dx| < 2R (the release 2√(4R²−dx²) varies "
           "like a square root there), relative to the path's peak / the table's peak",
           "informational", ", ".join(f"{fmt(v['edge'])} / {fmt(v['edge_table'])}"
                                      for v in errs.values()), None)

    # ------------------------------------------------------------------ figure
    fig, axes = plt.subplots(2, 4, figsize=(14, 6), sharex="col")
    for j, h_c in enumerate(HCS):
        law = fp.BendingLaw(h_c=h_c)
        k_lin, d_lin = law.pair_stiffness(pil), law.release_displacement(pil)
        for dx, ls in ((0.0, "-"), (R, "--")):
            p = paths[(h_c, dx)]
            axes[0, j].plot(p.delta_y * 1e6, p.force * 1e6, "C0", ls=ls,
                            label=f"exact, dx = {dx / R:.0f}R")
            axes[1, j].plot(p.delta_y * 1e6, p.normal * 1e6, "C0", ls=ls,
                            label=f"exact, dx = {dx / R:.0f}R")
        d = np.linspace(0, d_lin, 100)
        gap = laws.gap_length(law, pil)
        axes[0, j].plot(d * 1e6, k_lin * d * 1e6, "C1:", label="bending law, dx = 0")
        axes[1, j].plot(d * 1e6, laws.normal_force(np.c_[k_lin * d, 0 * d], d, gap, MU)
                        * 1e6, "C1:", label="bending law, dx = 0")
        axes[0, j].set_title(f"h_c = {h_c * 1e6:.0f} µm", fontsize=9)
        axes[1, j].set_xlabel("δ_y (µm)")
        axes[1, j].axhline(0, color="k", lw=0.5)
    axes[0, 0].set_ylabel("in-plane force P (µN)")
    axes[1, 0].set_ylabel("normal force N (µN)")
    axes[0, 0].legend(fontsize=7)
    st.figure(fig, "study13_pair_mechanics.png",
              "Exact pair mechanics (μ = 0.4, half-space bases): in-plane force P "
              "(top) and normal force N (bottom, > 0 pushes the arrays apart) along "
              "δ_y per h_c, head-on (solid) and at dx = R (dashed), up to δ_y = "
              "2√(4R²−dx²) where the bases are 2R apart; dotted: the bending law "
              "(Timoshenko k δ_y, its normal balance with 2L = 2h_p − h_c).")
    st.data = data
    return st


def interpret(data) -> str:
    pr = data["pairs"]
    parts = []
    for h in ("4", "8", "12", "16"):
        a, b = pr[f"{h}um|dx=0R"], pr[f"{h}um|dx=1R"]
        parts.append(f"h_c = {h} µm: peak P {a['peak_P'] * 1e6:.2f} / {b['peak_P'] * 1e6:.2f} "
                     f"µN, peak N {a['peak_N'] * 1e6:.2f} / {b['peak_N'] * 1e6:.2f} µN "
                     f"(dx = 0 / R), tip release {a['tip_release'] * 1e6:.1f} / "
                     f"{b['tip_release'] * 1e6:.1f} µm")
    tab = data["table"]
    return (
        "The exact pillar reproduces the elastica and the linear compliance with shear "
        "and base tilt, and the frictionless pair conserves energy, so the solver is "
        "sound. Against the bending law: the exact pair is 11-13 % softer at the "
        "start (the base tilt, which the bending law leaves out, outweighs the "
        "stiffening of the contact's face offset and friction), its force saturates "
        "as the pillars bend, and its normal force is positive throughout (the "
        "contact face is 1.6-2 times steeper than the chord angle at release, and "
        "the early slip, with the contact moving towards the bases, pushes the "
        "arrays apart). In no case does the contact reach the tip before the bases "
        "are 2R apart (delta_y = 2 sqrt(4R^2 - dx^2)): the pillars stay in contact "
        "far beyond, so the pair-search cut-off of a slide, not the mechanics, ends "
        "the encounter unless the search radius grows. " + "; ".join(parts) + ". "
        f"Table: {tab['grid'][0]}×{tab['grid'][1]} built in "
        + ", ".join(f"{v:.1f}" for v in tab["seconds"].values()) + " s per h_c.")
