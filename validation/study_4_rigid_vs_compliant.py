"""Study 4: rigid vs compliant substrates at theta = 0 (the paper's central claim).

Independent pillars (substrate modulus 1e6 G, pillars kept PDMS through
``pillar_material``) give the sawtooth of the paper's earlier model; compliant PDMS
half-spaces couple the pillars and smooth it.  Measured on the study-3 set-up
(41 x 41 over 57 x 57, lambda = 1.006, h_c = 8 um, the bending law) for the
default registry and for the top lattice shifted by R/2 across e_s (every top
column engaged), at dY = a/100 so that a jump between two increments is a release
and not the slope of the curve times a coarse step.  Sawtooth: the largest change
of tau between successive increments over the steady window, as a fraction of the
range of tau there (>= 0.5).  Smoothing: the ratios compliant / rigid of the
standard deviation, the peak-to-peak and the total variation per spacing of tau(Y).
"""

from __future__ import annotations

import numpy as np

from common import (A, G, H_C, R, TRAVEL, WINDOW, Study, Timer, bending_law,
                    describe_law, largest_jump, material, open_slide, pair_ftol, plt,
                    steady_stats)

SAWTOOTH = 0.5   # largest jump / range of the rigid curve [issue: >= 0.5]


def _window(res, window):
    sel = (res.drive >= window[0] - 1e-15) & (res.drive <= window[1] + 1e-15)
    return res.shear_stress[sel]


def _tv(res, window):
    t = _window(res, window)
    return float(np.abs(np.diff(t)).sum() / ((window[1] - window[0]) / A))


def run(quick: bool = False) -> Study:
    law = bending_law(H_C)
    st = Study("study_4", "Rigid vs compliant substrate at θ = 0", law=describe_law(law))
    if quick:
        n_t, n_b, travel, step = 14, 26, 2 * A, A / 25
        window = (A, travel)
    else:
        n_t, n_b, travel, step, window = 41, 57, TRAVEL, A / 100, WINDOW
    stiff = material(shear_modulus=1e6 * G)
    out = {}
    with Timer():
        for reg, shift in (("default registry", (0.0, 0.0)),
                           ("registry shifted R/2", (-R / 2, 0.0))):
            comp, iface, t_c = open_slide(n_t, n_b, theta=0.0, travel=travel, step=step,
                                          shift=shift, law=law, label="study 4 compliant")
            rig, _, t_r = open_slide(n_t, n_b, theta=0.0, travel=travel, step=step,
                                     shift=shift, mat=stiff, pillar_material=material(),
                                     ftol=pair_ftol(), law=law, label="study 4 rigid")
            sc, sr = steady_stats(comp, window), steady_stats(rig, window)
            d = dict(compliant=sc, rigid=sr, tv_c=_tv(comp, window), tv_r=_tv(rig, window),
                     drive=comp.drive, tau_c=comp.shear_stress, tau_r=rig.shear_stress,
                     jump_r=largest_jump(_window(rig, window)),
                     jump_c=largest_jump(_window(comp, window)),
                     seconds_c=t_c, seconds_r=t_r,
                     unconverged=int((~comp.converged).sum() + (~rig.converged).sum()))
            d["ratio_std"] = sc["std"] / sr["std"]
            d["ratio_ptp"] = sc["ptp"] / sr["ptp"]
            d["ratio_tv"] = d["tv_c"] / d["tv_r"]
            d["ratio_mean"] = sc["mean"] / sr["mean"]
            out[reg] = d
    st.data["cases"] = out
    st.data["step"] = step
    unconv = sum(d["unconverged"] for d in out.values())
    st.row(f"all increments converged ({2 * len(out)} slides, ΔY = a/{round(A / step)})",
           "0 unconverged", f"{unconv}", unconv == 0)
    for reg, d in out.items():
        st.row(f"{reg}: rigid substrates (G_sub = 10⁶ G): sawtooth — largest jump of τ "
               "between successive increments / range of τ, Y ∈ "
               f"[a, {window[1] / A:.0f}a]",
               f"≥ {SAWTOOTH} (paper's earlier model: a sawtooth)",
               f"{d['jump_r']:.2f} (compliant: {d['jump_c']:.2f})",
               d["jump_r"] >= SAWTOOTH)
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
        ax.set_title(f"θ = 0°, λ = 1.006, {n_t}² over {n_b}², {reg}, "
                     f"ΔY = a/{round(A / step)}", fontsize=9)
        ax.legend(fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("Y (µm)")
    st.figure(fig, "study4_rigid_vs_compliant.png", "τ(Y) at θ = 0° for rigid and "
              "compliant substrates (bending law).")
    return st


def interpret(data) -> str:
    out = data["cases"]
    d0, d1 = out["default registry"], out["registry shifted R/2"]
    saw = min(d0["jump_r"], d1["jump_r"]) >= SAWTOOTH
    jumps_up = min(d0["jump_c"], d1["jump_c"]) > max(d0["jump_r"], d1["jump_r"])
    return (
        "On rigid substrates (independent pillars) the θ = 0° curve has its largest "
        f"jump between increments (ΔY = a/{round(A / data['step'])}) equal to "
        f"{d0['jump_r']:.2f} (default registry) and {d1['jump_r']:.2f} (shifted "
        "registry) of its range"
        + (": a sawtooth, as in the paper's earlier model. " if saw else
           ", below the 0.5 of a sawtooth: every pair is a sawtooth of its own (linear "
           "load, abrupt release), but at λ = 1.006 the pairs of the 41 rows are "
           "shifted in phase by 0.006 a per row and have different lateral offsets "
           "across the columns, so their releases are spread over about a third of a "
           "spacing and add up to a smooth curve (study 11: with every pair in phase, "
           "λ = 1, the rigid curve is a sawtooth). ")
        + "On compliant substrates the std of τ is "
        f"{d0['ratio_std']:.2f} and {d1['ratio_std']:.2f} of the rigid value and the "
        f"total variation {d0['ratio_tv']:.2f} and {d1['ratio_tv']:.2f} (smaller, the "
        "direction of the paper's claim), but the largest jump is "
        f"{d0['jump_c']:.2f} and {d1['jump_c']:.2f} of the range"
        + (": the substrate synchronises the releases (a release loads the "
           "neighbouring pairs through the substrate, which then let go in the same "
           "increment), so here it is the compliant curve that has the abrupt drops, "
           "the reverse of the paper's 'sawtooth → smoother'. " if jumps_up else ". ")
        + f"Friction stress compliant / rigid: {d0['ratio_mean']:.2f} and "
        f"{d1['ratio_mean']:.2f}.")
