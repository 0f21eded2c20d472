"""Study 7: friction stress vs normal stress from an h_c sweep (theta = 0, 5, 15 deg).

The paper compares simulated friction stress against normal stress with its
experiments (normal loads 0.075-0.4 N on 16 mm^2, i.e. 4.7-25 kPa; friction rises
with normal stress).  In the model the normal load is an output of the height
overlap h_c (MODEL 6: N = F (tan a - mu)/(1 + mu tan a), tan a = delta_y / 2L,
2L = 2 h_p - h_c), so a sweep of h_c traces friction against normal stress.
41 x 41 over 57 x 57, lambda = 1.006, beam law, PDMS half-spaces, Y in [a, 2a]
(tau(Y) is periodic with period a after the first spacing, study 3).
"""

from __future__ import annotations

import math

import numpy as np

from common import A, H_P, Study, Timer, open_slide, plt, steady_stats

HCS = (2e-6, 4e-6, 6e-6, 8e-6, 11e-6, 14e-6, 16e-6)
EXP_RANGE = (4.7e3, 25e3)  # Pa [paper]


def run(quick: bool = False) -> Study:
    st = Study("study_7", "Friction stress vs normal stress (h_c sweep)")
    if quick:
        n_t, n_b, hcs, thetas = 14, 26, (4e-6, 8e-6, 14e-6), (0, 5)
    else:
        n_t, n_b, hcs, thetas = 41, 57, HCS, (0, 5, 15)
    travel, step = 2 * A, A / 25
    window = (A, travel)
    pts = []
    with Timer():
        for th in thetas:
            for h_c in hcs:
                res, iface, sec = open_slide(n_t, n_b, theta=math.radians(th),
                                             travel=travel, step=step, h_c=h_c,
                                             label="study 7")
                s = steady_stats(res, window)
                # positive-part normal stress: pairs pushing apart only
                eq = float(np.abs(res.shear_stress - res.substrate_shear_stress).max()
                           / max(np.abs(res.shear_stress).max(), 1e-30))
                s.update(theta=th, h_c=h_c, seconds=sec, equilibrium=eq,
                         unconverged=int((~res.converged).sum()))
                pts.append(s)
    st.data["points"] = pts
    unconv = sum(p["unconverged"] for p in pts)
    st.row(f"all increments converged ({len(pts)} slides)", "0 unconverged",
           f"{unconv}", unconv == 0)
    eq = max(p["equilibrium"] for p in pts)
    # residual force per node <= ftol = 9e-11 N over ~1e3 nodes vs total ~1e-4 N
    st.row("τ from the pair forces equals the force carried by the upper substrate "
           "(K u) at every increment (MODEL 8)", "max rel. diff ≤ 1e-3",
           f"{eq:.1e}", eq <= 1e-3)
    for th in thetas:
        pp = [p for p in pts if p["theta"] == th]
        sig = np.array([p["sigma_n"] for p in pp])
        tau = np.array([p["mean"] for p in pp])
        inside = (sig >= EXP_RANGE[0]) & (sig <= EXP_RANGE[1])
        st.row(f"θ = {th}°: σ̄_n over h_c = {hcs[0] * 1e6:.0f}…{hcs[-1] * 1e6:.0f} µm",
               "paper/experiment: 4.7–25 kPa",
               f"{sig.min() / 1e3:.3f} … {sig.max() / 1e3:.3f} kPa "
               f"({int(inside.sum())}/{len(pp)} points inside)", bool(inside.any()))
        order = np.argsort(sig)
        rho = float(np.corrcoef(sig[order], tau[order])[0, 1]) if len(pp) > 2 else float("nan")
        st.row(f"θ = {th}°: friction stress τ̄ against σ̄_n",
               "paper/experiment: friction rises with normal stress (positive slope)",
               f"τ̄ = {tau.min() / 1e3:.3f} … {tau.max() / 1e3:.3f} kPa; "
               f"corr(σ̄_n, τ̄) = {rho:.2f}", rho > 0)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    ax.axvspan(EXP_RANGE[0] / 1e3, EXP_RANGE[1] / 1e3, color="0.9",
               label="experimental σ_n range")
    for th in thetas:
        pp = sorted((p for p in pts if p["theta"] == th), key=lambda p: p["h_c"])
        ax.plot([p["sigma_n"] / 1e3 for p in pp], [p["mean"] / 1e3 for p in pp], "o-",
                label=f"θ = {th}°")
        for p in pp:
            ax.annotate(f"{p['h_c'] * 1e6:.0f}", (p["sigma_n"] / 1e3, p["mean"] / 1e3),
                        fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlabel("normal stress σ̄_n (kPa)  [labels: h_c in µm]")
    ax.set_ylabel("friction stress τ̄ (kPa)")
    ax.legend(fontsize=7)
    ax = axes[1]
    for k, th in enumerate(thetas):
        pp = sorted((p for p in pts if p["theta"] == th), key=lambda p: p["h_c"])
        ax.plot([p["h_c"] * 1e6 for p in pp], [p["mean"] / 1e3 for p in pp], "o-",
                color=f"C{k}", label=f"τ̄, θ = {th}°")
        ax.plot([p["h_c"] * 1e6 for p in pp], [p["sigma_n"] / 1e3 for p in pp], "x--",
                color=f"C{k}", label=f"σ̄_n, θ = {th}°")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("h_c (µm)")
    ax.set_ylabel("stress (kPa)")
    ax.legend(fontsize=6, ncol=2)
    st.figure(fig, "study7_friction_normal.png", "Friction stress against normal stress "
              "from an h_c sweep (left; grey band: the experiments' normal-stress range) "
              "and both stresses against h_c (right).")
    return st


def interpret(data) -> str:
    pts = data["points"]
    sig = np.array([p["sigma_n"] for p in pts])
    tau = np.array([p["mean"] for p in pts])
    from common import k_pair
    hcs = sorted({p["h_c"] for p in pts})
    k_lo, k_hi = k_pair(hcs[0]), k_pair(hcs[-1])
    return (
        f"The h_c sweep gives normal stresses between {sig.min() / 1e3:.2f} and "
        f"{sig.max() / 1e3:.2f} kPa and friction stresses between {tau.min() / 1e3:.2f} "
        f"and {tau.max() / 1e3:.2f} kPa, far below the experiments' 4.7–25 kPa normal "
        "range (the paper reports model friction of the same order as its measured "
        "friction there). Three causes, in our reading: (i) the beam law is a linear "
        f"spring (k = {k_lo:.2f}–{k_hi:.2f} N/m over h_c = {hcs[0] * 1e6:.0f}–"
        f"{hcs[-1] * 1e6:.0f} µm) and, as a central force, pushes the pillars apart "
        "both before and after closest approach, returning most of the stored work "
        "as they slide off, whereas the paper's quartic law always resists sliding "
        "(F_y = −s P(δ_y) with P ≥ 0); so only Coulomb friction and "
        "snap-through dissipate; (ii) the normal force of the bending-angle balance, "
        "N = F (tan α − μ)/(1 + μ tan α) with tan α = δ_y/(2h_p − h_c), is negative "
        "(pillars pulled together) whenever δ_y < μ (2h_p − h_c), i.e. for most of each "
        "encounter at μ = 0.4, so the mean normal stress is small or negative; "
        "(iii) in the experiments the normal load is imposed and may include pillar tips "
        "pressing on the opposite substrate, which this one-way-coupled in-plane model "
        "does not represent. At 5° and 15° friction and normal stress grow together "
        "with h_c (a stiffer pair at a shorter lever arm carries more shear, and the "
        "shorter gap 2L raises tan α, so N turns positive for h_c ≳ 11 µm): the "
        "experimental trend, at normal stresses 6–30× below the experimental range. "
        "At 0° the normal stress stays negative and becomes *more* negative as h_c "
        "and the friction grow (only small-δ_y grazing contacts at this registry), so "
        "friction falls with normal stress there, against the experiments. The "
        "magnitudes are not comparable without the paper's quartic coefficients.")
