"""Study 4: rigid vs compliant substrates at theta = 0 (the paper's central claim).

Independent pillars (substrate modulus 1e6 G, pillars kept PDMS through
``pillar_material``) give the sawtooth of the paper's earlier model; compliant PDMS
half-spaces couple the pillars and smooth it.  Measured on the study-3 set-up
(41 x 41 over 57 x 57, lambda = 1.006, h_c = 8 um) for the default registry and for
the top lattice shifted by R/2 across e_s (every top column engaged).  Smoothing is
quantified over the steady window by the ratios compliant / rigid of the standard
deviation, the peak-to-peak and the total variation per spacing of tau(Y).
"""

from __future__ import annotations

import numpy as np

from common import (A, G, R, Study, Timer, material, open_slide, pair_ftol, plt,
                    steady_stats)


def _tv(res, window):
    sel = (res.drive >= window[0] - 1e-15) & (res.drive <= window[1] + 1e-15)
    t = res.shear_stress[sel]
    return float(np.abs(np.diff(t)).sum() / ((window[1] - window[0]) / A))


def run(quick: bool = False) -> Study:
    st = Study("study_4", "Rigid vs compliant substrate at θ = 0")
    if quick:
        n_t, n_b, travel, step = 14, 26, 2 * A, A / 25
    else:
        n_t, n_b, travel, step = 41, 57, 4 * A, A / 100
    window = (A, travel)
    stiff = material(shear_modulus=1e6 * G)
    out = {}
    with Timer():
        for reg, shift in (("default registry", (0.0, 0.0)),
                           ("registry shifted R/2", (-R / 2, 0.0))):
            comp, iface, _ = open_slide(n_t, n_b, theta=0.0, travel=travel, step=step,
                                        shift=shift, label="study 4 compliant")
            rig, _, _ = open_slide(n_t, n_b, theta=0.0, travel=travel, step=step,
                                   shift=shift, mat=stiff, pillar_material=material(),
                                   ftol=pair_ftol(), label="study 4 rigid")
            sc, sr = steady_stats(comp, window), steady_stats(rig, window)
            d = dict(compliant=sc, rigid=sr, tv_c=_tv(comp, window), tv_r=_tv(rig, window),
                     drive=comp.drive, tau_c=comp.shear_stress, tau_r=rig.shear_stress,
                     conv=bool(comp.all_converged and rig.all_converged))
            d["ratio_std"] = sc["std"] / sr["std"]
            d["ratio_ptp"] = sc["ptp"] / sr["ptp"]
            d["ratio_tv"] = d["tv_c"] / d["tv_r"]
            d["ratio_mean"] = sc["mean"] / sr["mean"]
            out[reg] = d
    st.data["cases"] = out
    for reg, d in out.items():
        st.row(f"{reg}: smoothing of τ(Y), compliant / rigid over Y ∈ [a, "
               f"{travel / A:.0f}a]", "std and total-variation ratios < 1 (paper: "
               "sawtooth → smoother curve)",
               f"std {d['ratio_std']:.2f}, ptp {d['ratio_ptp']:.2f}, TV {d['ratio_tv']:.2f}",
               d["ratio_std"] < 1 and d["ratio_tv"] < 1)
        st.row(f"{reg}: friction stress, compliant / rigid", "informational",
               f"{d['compliant']['mean'] / 1e3:.3f} / {d['rigid']['mean'] / 1e3:.3f} kPa "
               f"= {d['ratio_mean']:.2f}", None)
    fig, axes = plt.subplots(len(out), 1, figsize=(9, 3.2 * len(out)), sharex=True)
    for ax, (reg, d) in zip(np.atleast_1d(axes), out.items()):
        ax.plot(d["drive"] * 1e6, d["tau_r"] / 1e3, "C3-", lw=0.9,
                label="rigid substrate (independent pillars)")
        ax.plot(d["drive"] * 1e6, d["tau_c"] / 1e3, "C0-", lw=1.2,
                label="compliant PDMS half-spaces")
        ax.set_ylabel("τ (kPa)")
        ax.set_title(f"θ = 0°, λ = 1.006, {n_t}² over {n_b}², {reg}", fontsize=9)
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("Y (µm)")
    st.figure(fig, "study4_rigid_vs_compliant.png", "τ(Y) at θ = 0° for rigid and "
              "compliant substrates.")
    return st


def interpret(data) -> str:
    out = data["cases"]
    d0, d1 = out["default registry"], out["registry shifted R/2"]
    jump = []
    for d in (d0, d1):
        tr = np.asarray(d["tau_r"])
        jump.append(float(np.abs(np.diff(tr)).max() / np.ptp(tr)))
    return (
        "Coupling the pillars through compliant substrates smooths the response: the "
        f"std of τ drops to {d0['ratio_std']:.2f} (default registry) and "
        f"{d1['ratio_std']:.2f} (shifted registry) of the independent-pillar value, the "
        f"total variation to {d0['ratio_tv']:.2f} and {d1['ratio_tv']:.2f}, and the "
        f"friction stress by the factors {d0['ratio_mean']:.2f} and "
        f"{d1['ratio_mean']:.2f} (substrate compliance in series with the pillars lowers "
        "the force at a given drive). This reproduces the direction of the paper's "
        "central claim. The shape differs: with the beam law the independent-pillar "
        "curve is not a sawtooth but a train of smooth bumps (largest jump between "
        f"increments {100 * max(jump):.1f} % of its range), because a central "
        "repulsion k(2R − d) goes to zero continuously as a pair separates. The "
        "paper's sawtooth comes from its quartic law, whose F_y is cut off abruptly "
        "(δ_x > R, or past the lobe of P); with the beam law the smoothing by the "
        "substrate is mainly a reduction of amplitude and a lag of the release, not "
        "the removal of jumps.")
