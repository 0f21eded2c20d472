"""Study 1: the FFT substrate equals the dense reference.

Checks
------
* Open patches (half-space and a 1 mm layer): ``max |u_fft - u_dense| / max |u_dense|``
  for seeded random forces, odd / even / mixed patch shapes up to 4,096 sites,
  axis-aligned and rotated lattices; and the CG inverse ``K (C f) = f``.
* A relaxed slide (a few increments) on the same open interface with both modes.
* Periodic cells: the FFT operator (Ewald lattice kernel on the Smith-normal-form
  grid) against the dense matrix built by a brute-force real-space image sum
  (``PeriodicDenseSubstrate`` of tests/periodic_dense.py), and a relaxed slide
  in the cell with both operators.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import fftpillar as fp
from fftpillar import lattice
from fftpillar.substrate import dense_compliance_matrix

# the periodic dense reference lives with the tests (it is not part of the package)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from periodic_dense import PeriodicDenseSubstrate  # noqa: E402

from common import (A, H_C, H_P, LAM, R, Study, Timer, bending_law, describe_law,  # noqa: E402
                    fast_relaxation, fmt, log,
                    material, open_interface, plt, rng)

# Both operators are sums of the same O(100..4096) terms in a different order:
# rounding alone gives ~1e-15..1e-14 relative; 1e-12 (docs: model-known-answers) leaves headroom.
OP_TOL = 1e-12


def _operator_case(shape, theta, mat, seed):
    layer = fp.Layer.patch(shape, A * LAM, theta, center=(A / 2, A / 2))
    sub = fp.make_substrate(layer, mat, radius=R, mode="fft")
    f = rng(seed).standard_normal((layer.n_sites, 2)) * 1e-6
    uf = sub.displacement(f)
    C = dense_compliance_matrix(layer.positions, mat, R)
    ud = (C @ f.reshape(-1)).reshape(-1, 2)
    del C
    err = float(np.abs(uf - ud).max() / np.abs(ud).max())
    back = sub.force(uf)
    rt = float(np.abs(back - f).max() / np.abs(f).max())
    return layer.n_sites, err, rt


def _slide_pair(iface, law, mat, drive, relax, *, modes=("dense", "fft"), swap=None):
    out = {}
    for mode in modes:
        model = fp.Model(iface, law, mat, mode=mode if mode != "pdense" else "fft")
        if mode == "pdense":
            swap(model)
        out[mode] = fp.collect(fp.islide(model, drive, relax))
    return out


def run(quick: bool = False) -> Study:
    st = Study("study_1", "Dense vs FFT substrate operators",
               law=describe_law(bending_law(H_C)) + " (the relaxed slides)")
    hs, layer1mm = material(), material(thickness=1e-3)
    # ---------------------------------------------------------- open operator
    cases = [((15, 15), 0.0), ((16, 16), 0.0), ((17, 24), math.radians(5)),
             ((41, 41), math.radians(30))]
    if not quick:
        cases += [((64, 64), 0.0), ((63, 65), math.radians(45)), ((64, 64), math.radians(5))]
    rows = []
    with Timer() as t_op:
        for k, (shape, th) in enumerate(cases):
            for mname, mat in (("half-space", hs), ("h = 1 mm", layer1mm)):
                if mname != "half-space" and shape[0] * shape[1] > 1700 and quick:
                    continue
                n, err, rt = _operator_case(shape, th, mat, 10 + k)
                rows.append(dict(shape=shape, theta_deg=math.degrees(th), material=mname,
                                 n=n, err=err, roundtrip=rt))
                log(f"study 1: op {shape} th={math.degrees(th):.0f} {mname}: {err:.2e} {rt:.2e}")
    st.data["operator"] = rows
    worst = max(rows, key=lambda r: r["err"])
    nmax = max(r["n"] for r in rows)
    st.row(f"open-patch operator C f, {len(rows)} cases (odd/even/mixed shapes, "
           f"θ = 0–45°, half-space and 1 mm layer, up to {nmax} sites), random seeded f",
           f"max rel. diff ≤ {OP_TOL:g}",
           f"{worst['err']:.1e} (worst: {worst['shape'][0]}×{worst['shape'][1]}, "
           f"θ = {worst['theta_deg']:.0f}°, {worst['material']})", worst["err"] <= OP_TOL)
    worst_rt = max(r["roundtrip"] for r in rows)
    # CG stops at |C f - u| <= 1e-12 |u|; f is then accurate to cond(C) * 1e-12.
    st.row("open-patch inverse K(C f) = f (FFT conjugate gradients)",
           "max rel. diff ≤ 1e-9 (cg_rtol 1e-12 × cond(C) ≲ 1e3)",
           f"{worst_rt:.1e}", worst_rt <= 1e-9)

    # ------------------------------------------------------------- open slide
    n_t, n_b = ((15, 27) if quick else (41, 57))
    ftol = 1e-9 * 8 * 0.67e6 * R / 1.5 * R  # 1e-9 k_sii R: far below the 1e-6 default
    relax = fast_relaxation(dense=True, ftol=ftol)
    law = bending_law(H_C)
    slide_rows = []
    with Timer() as t_sl:
        for th in (0.0, math.radians(5)):
            iface = open_interface(n_t, n_b, theta=th, travel=8 * A / 10)
            drive = fp.Drive(travel=8 * A / 20, step=A / 20, start=2 * A / 10)
            res = _slide_pair(iface, law, hs, drive, relax)
            d, f = res["dense"], res["fft"]
            scale = np.abs(d.shear_stress).max()
            err = float(np.abs(d.shear_stress - f.shear_stress).max() / scale)
            du = float(np.abs(d.final.u - f.final.u).max() / np.abs(d.final.u).max())
            slide_rows.append(dict(theta_deg=math.degrees(th), err_tau=err, err_u=du,
                                   tau_dense=d.shear_stress, tau_fft=f.shear_stress,
                                   drive=d.drive, conv=bool(d.all_converged and
                                                            f.all_converged)))
            log(f"study 1: slide th={math.degrees(th):.0f}: {err:.2e} {du:.2e}")
    st.data["open_slide"] = slide_rows
    e_tau = max(r["err_tau"] for r in slide_rows)
    e_u = max(r["err_u"] for r in slide_rows)
    conv = all(r["conv"] for r in slide_rows)
    # Each relaxation stops at max|F| <= ftol = 1e-9 k_sii R; the equilibria differ
    # by ~ftol / (pair stiffness * overlap) ~ 1e-7 relative: 1e-6 is the bound.
    st.row(f"relaxed slide, {n_t}² over {n_b}² open patches, θ = 0° and 5°, 9 "
           "increments of a/20, ftol = 1e-9 k_sii R", "max rel. diff of τ(Y) and of the "
           "final u ≤ 1e-6, all increments converged",
           f"τ: {e_tau:.1e}, u: {e_u:.1e}, converged: {conv}",
           e_tau <= 1e-6 and e_u <= 1e-6 and conv)

    # -------------------------------------------------------- periodic operator
    from fftpillar import fftsubstrate as fs
    h = 3 * A  # brute-force image sum needs a thin layer (cutoff 54 h)
    pmat = material(thickness=h)
    cells = [("θ = 0, λ = 1, 12×12", lattice.Supercell.from_gaussian((12, 0), (12, 0))),
             ("θ ≈ 5°, λ = 1", lattice.find_supercell(math.radians(5), 1.0,
                                                       max_sites=800, tol=2e-3))]
    if not quick:
        cells.append(("θ ≈ 15°, λ ≈ 1.006", lattice.find_supercell(
            math.radians(15), 1.006, max_sites=900, tol=5e-3)))
    prow = []
    with Timer() as t_per:
        for k, (name, sc) in enumerate(cells):
            iface = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc)
            for side, lay in (("top", iface.top), ("bottom", iface.bottom)):
                D = PeriodicDenseSubstrate(lay, pmat, radius=R)
                F = fs.FFTSubstrate(lay, pmat, radius=R)
                f = rng(50 + k).standard_normal((lay.n_sites, 2)) * 1e-6
                ud, uf = D.displacement(f), F.displacement(f)
                err = float(np.abs(ud - uf).max() / np.abs(ud).max())
                prow.append(dict(cell=name, side=side, n=lay.n_sites,
                                 theta_deg=math.degrees(sc.theta), lam=sc.lam, err=err))
                log(f"study 1: periodic {name} {side}: {err:.2e}")
    st.data["periodic_operator"] = prow
    worst = max(prow, key=lambda r: r["err"])
    st.row(f"periodic FFT operator vs brute-force image-sum dense matrix, "
           f"{len(cells)} cells × 2 layers (h = {h * 1e6:.0f} µm)",
           "max rel. diff ≤ 1e-12", f"{worst['err']:.1e} ({worst['cell']}, {worst['side']})",
           worst["err"] <= 1e-12)

    # ---------------------------------------------------------- periodic slide
    sc = cells[1][1]
    iface = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc)

    def swap(model):
        model.top_substrate = PeriodicDenseSubstrate(iface.top, pmat, radius=R)
        model.bottom_substrate = PeriodicDenseSubstrate(iface.bottom, pmat, radius=R)

    with Timer() as t_ps:
        drive = fp.Drive(travel=10 * A / 20, step=A / 20)
        res = _slide_pair(iface, law, pmat, drive, relax, modes=("fft", "pdense"),
                          swap=swap)
    p_f, p_d = res["fft"], res["pdense"]
    scale = np.abs(p_d.shear_stress).max()
    e_ps = float(np.abs(p_d.shear_stress - p_f.shear_stress).max() / scale)
    conv = bool(p_f.all_converged and p_d.all_converged)
    st.data["periodic_slide"] = dict(drive=p_f.drive, tau_fft=p_f.shear_stress,
                                     tau_dense=p_d.shear_stress, err=e_ps)
    st.row(f"relaxed slide in the θ ≈ 5° periodic cell ({iface.top.n_sites}+"
           f"{iface.bottom.n_sites} sites), FFT vs image-sum dense, 11 increments",
           "max rel. diff of τ(Y) ≤ 1e-6, converged", f"{e_ps:.1e}, converged: {conv}",
           e_ps <= 1e-6 and conv)

    # ----------------------------------------------------------------- figure
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    ax = axes[0]
    for mname, mk in (("half-space", "o"), ("h = 1 mm", "s")):
        rr = [r for r in rows if r["material"] == mname]
        ax.semilogy([r["n"] for r in rr], [max(r["err"], 1e-17) for r in rr], mk,
                    label=f"open, {mname}")
    ax.semilogy([r["n"] for r in prow], [max(r["err"], 1e-17) for r in prow], "^",
                label="periodic vs image sum")
    ax.axhline(OP_TOL, color="k", ls="--", lw=0.8, label="tolerance")
    ax.set_xlabel("sites per layer")
    ax.set_ylabel("max rel. difference of C f")
    ax.legend(fontsize=7)
    ax = axes[1]
    for r in slide_rows:
        ax.plot(np.asarray(r["drive"]) * 1e6, np.asarray(r["tau_dense"]) / 1e3, "-",
                label=f"dense θ={r['theta_deg']:.0f}°")
        ax.plot(np.asarray(r["drive"]) * 1e6, np.asarray(r["tau_fft"]) / 1e3, "x",
                label=f"fft θ={r['theta_deg']:.0f}°")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.legend(fontsize=7)
    ax.set_title("relaxed slide: dense (lines) vs FFT (crosses)", fontsize=9)
    st.figure(fig, "study1_dense_vs_fft.png", "Left: largest relative difference "
              "between FFT and dense operators against size (tolerance dashed). "
              "Right: τ(Y) of the same relaxed slide with both operators.")
    st.notes.append(f"operator checks {t_op.seconds:.0f} s, open slides {t_sl.seconds:.0f} s, "
                    f"periodic operators {t_per.seconds:.0f} s, periodic slide "
                    f"{t_ps.seconds:.0f} s")
    st.text = (
        "The FFT convolution on open patches reproduces the dense compliance matrix to "
        f"rounding (worst {max(r['err'] for r in rows):.1e}) for odd, even "
        "and mixed patch shapes, rotated lattices and both the half-space and a 1 mm "
        "layer; the periodic Ewald-kernel operator agrees with a completely independent "
        f"brute-force image sum to {max(r['err'] for r in prow):.1e}. Relaxed slides with "
        f"the two operators agree to {max(e_tau, e_ps):.1e} in τ "
        + ("(to rounding: the deterministic solver follows the same iterates with either "
           "operator)" if max(e_tau, e_ps) < 1e-12 else "(the level set by the force "
           "tolerance)")
        + ", so the choice of operator does not change any result below; the FFT mode "
        "is used for every large run.")
    return st
