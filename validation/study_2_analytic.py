"""Study 2: analytic references.

* Layer kernel limits: h -> inf gives Cerruti ``(delta - nu qq)/(G q)``; q -> 0 gives
  simple shear ``h/G`` (docs: model-substrate-layer).
* A sinusoidal tangential force ``f_n = F0 cos(k.x_n) e`` on a periodic cell (1 mm
  layer): the FFT operator's response amplitude against the lattice kernel
  ``K_hat(k)`` (exact, any k; also on a rotated, tilted supercell), against an
  independent brute-force image sum (thin layer), and against the continuum
  ``C_hat(k)/a^2`` for ``k a << 1`` (difference O(k a)).
* Uniform force on a periodic layer: mean displacement ``F h/(G a^2) + O(1/(G a))``.
* One top pillar over one bottom pillar: two punch springs in series with the pair
  law.  Beam law: ``g = (2R - d0) / (1 + 2 c_self k)`` (head-on, and oblique without
  friction).  The bending law, head-on: ``delta_y = Y / (1 + 2 c_self k)``,
  force ``k delta_y`` until delta_y reaches the release displacement, then 0.
* Rigid substrates (G_sub -> inf, pillars kept): tau(Y) equals the sum of pair forces
  of the undisplaced lattices, computed here by brute force over all pairs with
  independent implementations of the bending law and of the beam law.
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp
from fftpillar import greens, lattice
from fftpillar.fftsubstrate import FFTSubstrate

from common import (A, G, H_C, H_P, LAM, NU, R, Study, Timer, bending_law, describe_law,
                    fast_relaxation, log, material, open_interface, plt)


# ------------------------------------------------------ independent beam law
def beam_k(h_c, *, h_p=H_P, radius=R, g=G, nu=NU):
    """Pair stiffness of two Timoshenko cantilevers in series (docs: model-pair-laws)."""
    ell = h_p - h_c / 2
    E = 2 * g * (1 + nu)
    c_p = ell**3 / (3 * E * math.pi * radius**4 / 4) + ell / (
        6 * (1 + nu) / (7 + 6 * nu) * g * math.pi * radius**2)
    return 1.0 / (2 * c_p)


def beam_force(rel, k, e_s, *, mu=0.4, eps=0.05, s=1, radius=R):
    """Force on the top pillar for separations rel (P, 2), beam law with Coulomb
    friction mu P along the regularised unit tangent t / sqrt(|t|^2 + eps^2)."""
    d = np.hypot(rel[:, 0], rel[:, 1])
    n = rel / d[:, None]
    push = np.where(d <= 2 * radius, k * (2 * radius - d), 0.0)
    t = s * (e_s[None, :] - (n @ e_s)[:, None] * n)
    norm = np.sqrt((t * t).sum(axis=1) + eps**2)
    return push[:, None] * n - (mu * push / norm)[:, None] * t


def bending_release(h_c, *, h_p=H_P, radius=R, g=G, nu=NU):
    """Release displacement of the bending law, m: the two cantilevers' load points
    drop by c_sh w^2 / l each (w = delta/2, c_sh = 0.6 f_b^2 + f_b f_s + 0.5 f_s^2,
    f_b, f_s the bending and shear shares of the Timoshenko compliance) and the
    contact is lost when the two drops use up h_c: delta_rel = 2 sqrt(h_c l / (2 c_sh))."""
    ell = h_p - h_c / 2
    E = 2 * g * (1 + nu)
    c_b = ell**3 / (3 * E * math.pi * radius**4 / 4)
    c_s = ell / (6 * (1 + nu) / (7 + 6 * nu) * g * math.pi * radius**2)
    f_b, f_s = c_b / (c_b + c_s), c_s / (c_b + c_s)
    c_sh = 0.6 * f_b**2 + f_b * f_s + 0.5 * f_s**2
    return 2 * math.sqrt(h_c * ell / (2 * c_sh))


def bending_force(rel, k, e_s, delta_rel, *, s=1, radius=R):
    """Force on the top pillar, bending law: -s k delta_y e_s while d <= 2R and
    delta_y = s dy + sqrt(4R^2 - dx^2) < delta_rel, else 0 (transverse zero)."""
    e_x = np.array([e_s[1], -e_s[0]])
    dx, dy = rel @ e_x, rel @ e_s
    d = np.hypot(rel[:, 0], rel[:, 1])
    delta = s * dy + np.sqrt(np.maximum(4 * radius**2 - dx**2, 0.0))
    on = (d <= 2 * radius) & (delta < delta_rel)
    return -(s * np.where(on, k * delta, 0.0))[:, None] * e_s[None, :]


def rigid_tau(iface, ys, k, force=None):
    """tau(Y) of independent pillars: all-pairs brute force, no relaxation.

    ``force(rel)`` gives the pair forces on the top pillars (default: beam law)."""
    force = (lambda rel: beam_force(rel, k, iface.direction)) if force is None else force
    e = iface.direction
    xt, xb = iface.top.positions, iface.bottom.positions
    out = []
    for y in ys:
        rel = (xt + y * e)[:, None, :] - xb[None, :, :]
        rel = rel.reshape(-1, 2)
        d = np.hypot(rel[:, 0], rel[:, 1])
        rel = rel[d <= 2 * R]
        f = force(rel) if len(rel) else np.zeros((0, 2))
        out.append(-float(f.sum(axis=0) @ e) / iface.area)
    return np.array(out)


def run(quick: bool = False) -> Study:
    st = Study("study_2", "Analytic references",
               law=f"{describe_law(bending_law(H_C))} and {describe_law(fp.BeamLaw(h_c=H_C))}"
                   " (each row names its law)")
    c_self = greens.punch_self_compliance(R, G, NU)
    h = 1e-3

    # ------------------------------------------------------------ layer limits
    s = np.logspace(-4, 2, 61)
    q = s / h
    CL, CT = greens.layer_compliance(q, h, G, NU)
    big = s >= 20
    e_inf = max(np.abs(CL[big] * G * q[big] / (1 - NU) - 1).max(),
                np.abs(CT[big] * G * q[big] - 1).max())
    small = s <= 1e-4 * 1.0001
    e_0 = max(np.abs(CL[small] * G / h - 1).max(), np.abs(CT[small] * G / h - 1).max())
    st.row("layer kernel, q h ≥ 20 vs Cerruti (1−ν)/(Gq), 1/(Gq)",
           "rel. diff ≤ 1e-14 (correction ~ e^{−2qh} < 1e-17)", f"{e_inf:.1e}",
           e_inf <= 1e-14)
    st.row("layer kernel, q h = 1e-4 vs simple shear h/G",
           "rel. diff ≤ 1e-7 (correction O((qh)²) = 1e-8)", f"{e_0:.1e}", e_0 <= 1e-7)

    # ------------------------------------------------- sinusoid on a periodic cell
    N = 128 if quick else 256
    mat = material(thickness=h)
    with Timer() as t_sin:
        lay = fp.Layer.cell((N, N), A)
        sub = FFTSubstrate(lay, mat, radius=R)
        X = lay.positions
        js = [1, 2, 4, 8, 16, 32, 64] if not quick else [1, 2, 4, 8, 32]
        sin_rows = []
        for j in js:
            for kind, jj in (("axis", (j, 0)), ("diag", (j, j))):
                kvec = 2 * math.pi * np.array(jj, float) / (N * A)
                khat = kvec / np.hypot(*kvec)
                for pol, e in (("L", khat), ("T", np.array([-khat[1], khat[0]]))):
                    F0 = 1e-6
                    f = F0 * np.cos(X @ kvec)[:, None] * e[None, :]
                    u = sub.displacement(f)
                    # amplitude: project on the same cosine wave, polarisation e
                    amp = 2 * float((u @ e) @ np.cos(X @ kvec)) / lay.n_sites / F0
                    K = greens.lattice_kernel(kvec[None], A, h, G, NU, R)[0]
                    Cc = greens.layer_tensor(kvec[None], h, G, NU)[0] / A**2
                    sin_rows.append(dict(ka=float(np.hypot(*kvec) * A), kind=kind, pol=pol,
                                         amp=amp, K=float(e @ K @ e),
                                         C=float(e @ Cc @ e)))
    st.data["sinusoid"] = sin_rows
    e_K = max(abs(r["amp"] / r["K"] - 1) for r in sin_rows)
    st.row(f"sinusoidal traction on a {N}×{N} periodic cell (h = 1 mm), L and T "
           f"polarisation, {len(js)} wavenumbers × 2 directions: amplitude vs K̂(k)",
           "rel. diff ≤ 1e-12", f"{e_K:.1e}", e_K <= 1e-12)
    # slope of |amp / (C/a^2) - 1| against k a at small k a
    ka = np.array([r["ka"] for r in sin_rows])
    dev = np.array([abs(r["amp"] / r["C"] - 1) for r in sin_rows])
    lo = ka <= 0.3
    slope = float(np.polyfit(np.log(ka[lo]), np.log(dev[lo]), 1)[0])
    kmin = ka.min()
    dmin = dev[ka == kmin].max()
    st.row("same amplitude vs continuum Ĉ(k)/a², k a ≪ 1",
           "difference → 0 like (k a)¹: log-log slope 1 ± 0.25 for k a ≤ 0.3; "
           "≤ 5 % at the smallest k a",
           f"slope {slope:.2f}; {100 * dmin:.2f} % at k a = {kmin:.3f}",
           abs(slope - 1) <= 0.25 and dmin <= 0.05)

    # rotated, tilted supercell: the wave must be cell-periodic
    sc = lattice.find_supercell(math.radians(5), 1.006, max_sites=20000, tol=1e-3)
    ifc = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc)
    top = ifc.top
    subt = FFTSubstrate(top, mat, radius=R)
    V = top.cell_vectors                       # columns, m
    B = 2 * math.pi * np.linalg.inv(V).T       # reciprocal cell vectors (columns)
    e_rot = 0.0
    for jj in ((1, 0), (0, 2), (3, -1), (5, 4)):
        kvec = B @ np.array(jj, float)
        khat = kvec / np.hypot(*kvec)
        for e in (khat, np.array([-khat[1], khat[0]])):
            f = 1e-6 * np.cos(top.positions @ kvec)[:, None] * e[None, :]
            u = subt.displacement(f)
            amp = 2 * float((u @ e) @ np.cos(top.positions @ kvec)) / top.n_sites / 1e-6
            Rm = top.rotation
            K = Rm @ greens.lattice_kernel((Rm.T @ kvec)[None], top.spacing, h, G, NU,
                                           R)[0] @ Rm.T
            e_rot = max(e_rot, abs(amp / float(e @ K @ e) - 1))
    st.row(f"same on the rotated top lattice of a tilted θ = {math.degrees(sc.theta):.2f}°,"
           f" λ = {sc.lam:.4f} supercell ({top.n_sites} sites, SNF grid "
           f"{top.grid_shape[0]}×{top.grid_shape[1]})", "rel. diff ≤ 1e-12",
           f"{e_rot:.1e}", e_rot <= 1e-12)

    # independent route: brute-force real-space image sum on a thin layer
    hb = 3 * A
    kb = 2 * math.pi * np.array([[1, 0], [3, 2], [8, 1], [0, 0]], float) / (16 * A)
    Kew = greens.lattice_kernel(kb, A, hb, G, NU, R)
    Kbf = greens.lattice_kernel_bruteforce(kb, A, hb, G, NU, R)
    e_bf = float(np.abs(Kew - Kbf).max() / np.abs(Kbf).max())
    st.row("lattice kernel K̂(k) (Ewald) vs brute-force real-space image sum, h = 3a, "
           "4 wavevectors incl. k = 0", "rel. diff ≤ 1e-12", f"{e_bf:.1e}", e_bf <= 1e-12)

    # ------------------------------------------------------------ uniform shear
    hs_list = [3, 10, 30, 100, 300, 1000]
    uni = []
    for ha in hs_list:
        m_ = material(thickness=ha * A)
        sub4 = FFTSubstrate(fp.Layer.cell((4, 4), A), m_, radius=R)
        F = 1e-6
        u = sub4.displacement(np.tile([F, 0.0], (16, 1)))
        ratio = float(u[:, 0].mean() / F)
        corr = (ratio - ha * A / (G * A**2)) * G * A
        uni.append(dict(h_over_a=ha, compliance=ratio, corr=corr,
                        rel=ratio * G * A**2 / (ha * A) - 1))
    st.data["uniform"] = uni
    corrs = np.array([r["corr"] for r in uni])
    spread = float(np.ptp(corrs) / abs(corrs.mean()))
    st.row("uniform force F per site on a periodic layer: mean u / F = h/(G a²) + c/(G a)"
           f", h/a = {hs_list[0]}…{hs_list[-1]}",
           "c independent of h (spread ≤ 1e-6 relative; the rest decays like e^{−2πh/a})",
           f"c = {corrs.mean():.5f}, spread {spread:.1e}; u G a²/(F h) − 1 = "
           f"{uni[0]['rel']:.3f} (h = 3a) … {uni[-1]['rel']:.1e} (h = 1000a)",
           spread <= 1e-6)

    # ---------------------------------------------------------- single pair
    k = beam_k(H_C)
    ftol = 1e-10 * k * R
    relax = fast_relaxation(dense=True, ftol=ftol)
    pair_rows = {}
    for name, off, law in (("head-on, with friction", (0.0, -2 * R),
                            fp.BeamLaw(h_c=H_C)),
                           ("oblique dx = R, frictionless", (R, -math.sqrt(3) * R),
                            fp.BeamLaw(h_c=H_C, friction=False))):
        ifc1 = fp.Interface.open((1, 1), (1, 1), A, radius=R, height=H_P, offset=off)
        res = fp.slide(ifc1, law, material(), fp.Drive(travel=1.2 * R, step=R / 10),
                       relaxation=relax)
        rel0 = np.array(off)[None, :] + res.drive[:, None] * np.array([0.0, 1.0])
        d0 = np.hypot(rel0[:, 0], rel0[:, 1])
        gap = np.maximum(2 * R - d0, 0) / (1 + 2 * c_self * k)
        # shear force on the top pillar along -e_s: k g (-n_y), n = rel/d (unchanged
        # direction: the base displacements are collinear with rel)
        expect = k * gap * (-rel0[:, 1] / d0)
        got = res.shear_stress * ifc1.area
        err = float(np.abs(got - expect).max() / np.abs(expect).max())
        pair_rows[name] = dict(drive=res.drive, got=got, expect=expect, err=err)
    e_p = max(r["err"] for r in pair_rows.values())
    st.row("beam law, one top over one bottom pillar: shear force vs series springs "
           "P = k(2R − d₀)/(1 + 2 c_self k), head-on (friction on) and oblique "
           "(frictionless), 13 drive values", "rel. diff ≤ 1e-8 (ftol 1e-10 k R)",
           f"{e_p:.1e}", e_p <= 1e-8)
    # bending law, head-on: delta = Y / (1 + 2 c k), force k delta until delta_rel
    d_rel = bending_release(H_C)
    ifc1 = fp.Interface.open((1, 1), (1, 1), A, radius=R, height=H_P, offset=(0.0, -2 * R))
    res = fp.slide(ifc1, bending_law(H_C), material(),
                   fp.Drive(travel=4.4 * R, step=R / 10), relaxation=relax)
    delta = res.drive / (1 + 2 * c_self * k)
    expect = np.where(delta < d_rel, k * delta, 0.0)
    got = res.shear_stress * ifc1.area
    e_b = float(np.abs(got - expect).max() / np.abs(expect).max())
    off_ = (np.abs(got) <= 1e-6 * np.abs(expect).max()) & (res.drive > 0)
    rel_at = float(res.drive[off_][0]) if off_.any() else float("nan")
    pair_rows["bending law, head-on"] = dict(drive=res.drive, got=got, expect=expect,
                                             err=e_b)
    st.data["single_pair"] = pair_rows
    st.data["bending_release"] = dict(delta_rel=d_rel, k=k, c_self=c_self,
                                      drive_release=rel_at)
    st.row(f"bending law, one top over one bottom pillar, head-on: shear force vs "
           f"k Y/(1 + 2 c_self k) up to the release δ_rel = {d_rel * 1e6:.2f} µm "
           f"(own formula), 0 after, {len(res.drive)} drive values to 4.4 R",
           "rel. diff ≤ 1e-8 (ftol 1e-10 k R); release at the predicted drive",
           f"{e_b:.1e}; force 0 from Y = {rel_at * 1e6:.1f} µm (predicted "
           f"{d_rel * (1 + 2 * c_self * k) * 1e6:.2f} µm, next drive value on the grid)",
           e_b <= 1e-8)

    # ------------------------------------------------------------- rigid limit
    n_t, n_b = (11, 19) if quick else (15, 27)
    ifr = open_interface(n_t, n_b, theta=math.radians(5), travel=A)
    stiff = material(shear_modulus=G * 1e6)
    drive = fp.Drive(travel=A, step=A / 25)
    with Timer() as t_rig:
        res_b = fp.slide(ifr, bending_law(H_C), stiff, drive,
                         relaxation=fast_relaxation(dense=True, ftol=1e-8 * k * R),
                         pillar_material=material())
        ref_b = rigid_tau(ifr, res_b.drive, k,
                          lambda rel: bending_force(rel, k, ifr.direction, d_rel))
        res = fp.slide(ifr, fp.BeamLaw(h_c=H_C), stiff, drive,
                       relaxation=fast_relaxation(dense=True, ftol=1e-8 * k * R),
                       pillar_material=material())
        ref = rigid_tau(ifr, res.drive, k)
        res_def = fp.slide(ifr, fp.BeamLaw(h_c=H_C), stiff, drive,
                           relaxation=fast_relaxation(dense=True),
                           pillar_material=material())
    e_r = float(np.abs(res.shear_stress - ref).max() / np.abs(ref).max())
    e_rb = float(np.abs(res_b.shear_stress - ref_b).max() / np.abs(ref_b).max())
    st.data["rigid"] = dict(drive=res.drive, tau=res.shear_stress, ref=ref, err=e_r,
                            tau_bending=res_b.shear_stress, ref_bending=ref_b,
                            err_bending=e_rb,
                            iterations_default_ftol=res_def.iterations)
    st.row(f"bending law, rigid substrates (G_sub = 10⁶ G, pillars PDMS), {n_t}² over "
           f"{n_b}², θ = 5°: τ(Y) vs brute-force sum of independent pair forces (own "
           "bending-law code)", "rel. diff ≤ 1e-5 (residual substrate compliance ~1e-6)",
           f"{e_rb:.1e}", e_rb <= 1e-5)
    # substrate compliance ~1e-6 of the PDMS one: tau differs by ~k c_sub ~ 1e-6
    st.row(f"beam law, rigid substrates (G_sub = 10⁶ G, pillars PDMS), {n_t}² over "
           f"{n_b}², θ = 5°: τ(Y) vs brute-force sum of independent pair forces (own "
           "beam-law code, Coulomb friction along the regularised unit tangent)",
           "rel. diff ≤ 1e-5 (residual substrate compliance ~1e-6)", f"{e_r:.1e}",
           e_r <= 1e-5)
    it0 = int(res_def.iterations.max())
    st.row("same with the default ftol (Model.default_ftol: 1e-6 R min(k_sii, "
           "20 k_pair); it was 1e-6 k_sii R of the *substrate*, see the notes)",
           "informational: relaxations take ≥ 1 iteration",
           f"max iterations per increment = {it0}"
           + (" — every increment 'converges' at the unrelaxed state (see bugs)"
              if it0 == 0 else ""), None)

    # ---------------------------------------------------------------- figures
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    ax = axes[0]
    ax.loglog(s, CL * G * q, label="G q C_L")
    ax.loglog(s, CT * G * q, label="G q C_T")
    ax.loglog(s, s, "k:", lw=0.8, label="q h (simple shear)")
    ax.axhline(1 - NU, color="C0", ls="--", lw=0.8)
    ax.axhline(1, color="C1", ls="--", lw=0.8, label="Cerruti limits")
    ax.set_xlabel("q h")
    ax.set_ylim(1e-4, 3)
    ax.legend(fontsize=7)
    ax.set_title("layer kernel limits", fontsize=9)
    ax = axes[1]
    for pol, mk in (("L", "o"), ("T", "s")):
        rr = [r for r in sin_rows if r["pol"] == pol]
        ax.loglog([r["ka"] for r in rr], [abs(r["amp"] / r["C"] - 1) for r in rr], mk,
                  label=f"|amp/(Ĉ/a²) − 1|, {pol}")
        ax.loglog([r["ka"] for r in rr],
                  [max(abs(r["amp"] / r["K"] - 1), 1e-17) for r in rr], mk, mfc="none",
                  label=f"|amp/K̂ − 1|, {pol}")
    kk = np.array([ka.min(), 0.3])
    ax.loglog(kk, dev[ka == ka.min()].max() * kk / kk[0], "k--", lw=0.8, label="∝ k a")
    ax.set_xlabel("k a")
    ax.legend(fontsize=6)
    ax.set_title(f"sinusoidal traction, {N}² cell, h = 1 mm", fontsize=9)
    ax = axes[2]
    ax.semilogx([r["h_over_a"] for r in uni], [r["rel"] for r in uni], "o-")
    ax.set_xlabel("h / a")
    ax.set_ylabel("⟨u⟩ G a² / (F h) − 1")
    ax.set_yscale("log")
    ax.set_title(f"uniform shear: correction c/(Ga), c = {corrs.mean():.3f}", fontsize=9)
    st.figure(fig, "study2_kernels.png", "Left: layer kernel between the simple-shear "
              "and Cerruti limits. Middle: response to a sinusoidal force wave on a "
              "periodic cell, relative to the lattice kernel (open symbols, rounding) and "
              "to the continuum kernel (filled, → 0 like k a). Right: uniform shear, "
              "relative excess over h/(G a²).")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    ax = axes[0]
    for name, r in pair_rows.items():
        ax.plot(r["drive"] * 1e6, r["expect"] * 1e6, "-", label=f"series springs, {name}")
        ax.plot(r["drive"] * 1e6, r["got"] * 1e6, "x", label="fftpillar")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("shear force (µN)")
    ax.legend(fontsize=7)
    ax.set_title("single pair", fontsize=9)
    ax = axes[1]
    ax.plot(res.drive * 1e6, ref / 1e3, "-", label="beam law: independent pillars "
            "(brute force)")
    ax.plot(res.drive * 1e6, res.shear_stress / 1e3, "x", label="beam law: fftpillar, "
            "G_sub = 10⁶ G")
    ax.plot(res_b.drive * 1e6, ref_b / 1e3, "-", label="bending law: brute force")
    ax.plot(res_b.drive * 1e6, res_b.shear_stress / 1e3, "+", label="bending law: "
            "fftpillar")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.legend(fontsize=7)
    ax.set_title(f"rigid-substrate limit, {n_t}² over {n_b}², θ = 5°", fontsize=9)
    st.figure(fig, "study2_pair_rigid.png", "Left: one pillar pair against the "
              "closed form. Right: rigid-substrate limit against a brute-force sum of "
              "pair forces.")
    st.text = (
        "The layer kernel has the right limits, and the periodic FFT operator applies "
        "exactly the lattice kernel K̂(k) (to rounding, also on a rotated, tilted "
        "supercell), which in turn matches an independent real-space image sum. The "
        "discrete lattice response approaches the continuum Ĉ(k)/a² with an error "
        f"∝ k a (slope {slope:.2f}): the lattice of point forces plus punch self terms "
        "is a consistent discretisation of the layer. The uniform-shear compliance is "
        f"h/(G a²) + {corrs.mean():.4f}/(G a) with a constant correction, as stated in "
        "the model specification states. The single-pair and rigid-limit checks use "
        "independent re-implementations of the bending law and of the beam "
        "law and agree to the solver tolerance; for the bending law the single pair "
        "also lets go at the predicted drive.")
    st.notes.append(f"sinusoid {t_sin.seconds:.0f} s, rigid limit {t_rig.seconds:.0f} s")
    return st
