"""Study 3: the paper's misorientation series at lambda = 1.006.

41 x 41 top pillars (1681) over 57 x 57 bottom pillars (3249), a = 20 um, R = 5 um,
h_p = 16 um, beam law with h_c = 8 um, PDMS half-spaces (G = 0.67 MPa, nu = 0.5),
theta = 0, 5, 15, 30, 45 deg, sliding along +y.  tau(Y) over several spacings,
the steady-window mean (friction stress) and standard deviation (oscillation
amplitude), the effect of the drive increment, and moire maps before and during
sliding for theta = 0, 5, 15 deg.
"""

from __future__ import annotations

import math

import numpy as np

from common import (A, H_C, LAM, R, Study, Timer, moire_map, open_slide, plt, registry_map,
                    steady_stats)

THETAS = (0, 5, 15, 30, 45)
MAP_THETAS = (0, 5, 15)


def run(quick: bool = False) -> Study:
    st = Study("study_3", "θ series at λ = 1.006 (paper set-up)")
    if quick:
        n_t, n_b, travel, step, coarse, thetas = 14, 26, 2 * A, A / 25, A / 10, (0, 5, 15)
    else:
        n_t, n_b, travel, step, coarse, thetas = 41, 57, 4 * A, A / 100, A / 25, THETAS
    window = (A, travel)
    snap = int(round(A / 2 / step))
    curves, stats = {}, {}
    with Timer() as t_all:
        for th in thetas:
            res, iface, sec = open_slide(n_t, n_b, theta=math.radians(th), travel=travel,
                                         step=step, snapshot_every=snap,
                                         label="study 3")
            curves[th] = (res, iface)
            s = steady_stats(res, window)
            s.update(seconds=sec, unconverged=int((~res.converged).sum()),
                     iterations=float(res.iterations.mean()),
                     residual=float(res.residual.max()),
                     n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites)
            stats[th] = s
    st.data["stats"] = stats
    st.data["curves"] = {th: dict(drive=r.drive, tau=r.shear_stress, sigma_n=r.normal_stress,
                                  contacts=r.n_contacts) for th, (r, _) in curves.items()}
    # ---------------------------------------------------------- increment check
    step_check = {}
    for th in (0, 5):
        rc, _, _ = open_slide(n_t, n_b, theta=math.radians(th), travel=travel, step=coarse,
                              label="study 3 (coarse)")
        sc = steady_stats(rc, window)
        step_check[th] = dict(mean=sc["mean"], std=sc["std"], fine_mean=stats[th]["mean"],
                              fine_std=stats[th]["std"], drive=rc.drive,
                              tau=rc.shear_stress)
    st.data["step_check"] = step_check
    # ------------------------------------------------------- registry check (0 deg)
    # At theta = 0 the moire period (167 a) exceeds the patch: the result depends on
    # the registry offset, a [choice] (default: top pillars at bottom cell centres,
    # where the central columns just graze).  Shift the top lattice across e_s by R/2.
    rs, _, _ = open_slide(n_t, n_b, theta=0.0, travel=travel, step=coarse,
                          shift=(-R / 2, 0.0), label="study 3 (registry)")
    reg = steady_stats(rs, window)
    reg.update(drive=rs.drive, tau=rs.shear_stress)
    st.data["registry_shift"] = reg

    # ------------------------------------------------------------------- rows
    nt, nb = stats[0]["n_top"], stats[0]["n_bottom"]
    unconv = sum(s["unconverged"] for s in stats.values())
    n_inc = sum(len(curves[th][0].drive) for th in thetas)
    st.row(f"every increment relaxed ({len(thetas)} slides × {len(curves[0][0].drive)} "
           f"increments, ΔY = a/{round(A / step)}, FIRE, FFT)",
           "max nodal |F| ≤ ftol (1e-6 k_sii R) at every increment",
           f"{n_inc - unconv}/{n_inc} converged; worst residual "
           f"{max(s['residual'] for s in stats.values()):.1e} N", unconv == 0)
    for th in thetas:
        s = stats[th]
        st.row(f"θ = {th}°: friction stress (mean τ over Y ∈ [a, {travel / A:.0f}a]), "
               f"oscillation (std, peak-to-peak), mean normal stress",
               "informational (paper: no simulated values quoted)",
               f"τ̄ = {s['mean'] / 1e3:.3f} kPa, std = {s['std'] / 1e3:.3f} kPa, "
               f"ptp = {s['ptp'] / 1e3:.3f} kPa, σ̄_n = {s['sigma_n'] / 1e3:.3f} kPa",
               None)
    s0 = stats[0]["std"]
    fade = all(stats[th]["std"] < s0 for th in (5, 15))
    st.row("paper: periodic oscillation at 0° fades at 5° and 15°",
           "std(5°) < std(0°) and std(15°) < std(0°)",
           f"std ratios to 0°: 5° → {stats[5]['std'] / s0:.2f}, 15° → "
           f"{stats[15]['std'] / s0:.2f}", fade)
    worst_m = max(abs(c["mean"] / c["fine_mean"] - 1) for c in step_check.values())
    worst_s = max(abs(c["std"] - c["fine_std"]) / max(c["fine_std"], 1e-9)
                  for c in step_check.values())
    st.row(f"drive increment: ΔY = a/{round(A / coarse)} vs a/{round(A / step)} at "
           "θ = 0°, 5°", "friction stress within 2 %, std within 10 %",
           f"mean: {100 * worst_m:.2f} %, std: {100 * worst_s:.1f} %",
           worst_m <= 0.02 and worst_s <= 0.10)

    st.row("θ = 0° with the top lattice shifted by R/2 across e_s (offset "
           "(a/2 − R/2, a/2) instead of (a/2, a/2))",
           "informational: sensitivity of the 0° result to the registry [choice]",
           f"τ̄ = {reg['mean'] / 1e3:.3f} kPa (vs {stats[0]['mean'] / 1e3:.3f}), std = "
           f"{reg['std'] / 1e3:.3f} kPa (vs {stats[0]['std'] / 1e3:.3f}), std/τ̄ = "
           f"{reg['std'] / reg['mean']:.2f} (vs {stats[0]['std'] / stats[0]['mean']:.2f})",
           None)

    # ---------------------------------------------------------------- figures
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw=dict(width_ratios=[2.2, 1]))
    ax = axes[0]
    for th in thetas:
        r = curves[th][0]
        ax.plot(r.drive * 1e6, r.shear_stress / 1e3, lw=1, label=f"θ = {th}°")
    ax.axvspan(window[0] * 1e6, window[1] * 1e6, color="0.9", zorder=0,
               label="steady window")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"{nt} over {nb} pillars, λ = {LAM}, h_c = {H_C * 1e6:.0f} µm, "
                 f"ΔY = a/{round(A / step)}", fontsize=9)
    ax = axes[1]
    th_arr = np.array(thetas)
    ax.plot(th_arr, [stats[t]["std"] / 1e3 for t in thetas], "o-", label="std of τ")
    ax.plot(th_arr, [stats[t]["ptp"] / 1e3 / 4 for t in thetas], "s--",
            label="peak-to-peak / 4")
    ax.set_xlabel("θ (°)")
    ax.set_ylabel("oscillation (kPa)")
    ax2 = ax.twinx()
    ax2.plot(th_arr, [stats[t]["mean"] / 1e3 for t in thetas], "k^:", label="mean τ")
    ax2.set_ylabel("friction stress (kPa)")
    ax.legend(fontsize=7, loc="upper right")
    ax2.legend(fontsize=7, loc="center right")
    st.figure(fig, "study3_tau_theta.png", "τ(Y) for the paper's θ series (left) and "
              "the oscillation amplitude and friction stress over the steady window "
              "against θ (right).")

    fig, axes = plt.subplots(len(MAP_THETAS), 3, figsize=(11, 3.4 * len(MAP_THETAS)))
    for row, th in enumerate(MAP_THETAS):
        res, iface = curves[th]
        idx = sorted(res.snapshots)
        mid = min(idx, key=lambda i: abs(i - 0.6 * idx[-1]))
        e = iface.direction
        X = iface.top.positions
        ax = axes[row, 0]
        sc = moire_map(ax, X, registry_map(iface), s=3,
                       title=f"θ = {th}°: registry before sliding\n(distance to the "
                             "nearest bottom cell centre)")
        fig.colorbar(sc, ax=ax, label="µm", shrink=0.8)
        for col, (i, lab) in enumerate(((idx[0], "before sliding (Y = 0)"),
                                        (mid, f"during sliding, Y = "
                                              f"{res.drive[mid] * 1e6:.0f} µm")), start=1):
            snapd = res.snapshots[i]
            pos = X + res.drive[i] * e + snapd["u"]
            vmax = max(float(np.max(res.snapshots[j]["relative_shear"])) for j in idx)
            sc = moire_map(axes[row, col], pos, snapd["relative_shear"], vmax=vmax, s=3,
                           title=f"θ = {th}°: relative shear δ_y, {lab}")
            fig.colorbar(sc, ax=axes[row, col], label="µm", shrink=0.8)
    fig.tight_layout()
    st.figure(fig, "study3_moire_maps.png", "Moiré maps: top pillars coloured by "
              "relative shear displacement to their partner (black = largest along e_s, "
              "light red = less, 0 without partner); left column the geometric "
              "registry before sliding.", dpi=90)

    fig, ax = plt.subplots(figsize=(7, 3.2))
    for th, c in step_check.items():
        r = curves[th][0]
        ax.plot(r.drive * 1e6, r.shear_stress / 1e3, lw=1,
                label=f"θ = {th}°, ΔY = a/{round(A / step)}")
        ax.plot(np.asarray(c["drive"]) * 1e6, np.asarray(c["tau"]) / 1e3, ".", ms=3,
                label=f"θ = {th}°, ΔY = a/{round(A / coarse)}")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.plot(np.asarray(reg["drive"]) * 1e6, np.asarray(reg["tau"]) / 1e3, "k-", lw=0.8,
            label="θ = 0°, registry shifted by R/2")
    ax.legend(fontsize=7)
    st.figure(fig, "study3_step_check.png", "Effect of the drive increment, and of the "
              "registry offset at θ = 0°.")

    s5, s15 = stats[5]["std"] / s0, stats[15]["std"] / s0
    st.text = (
        f"With the beam law and compliant half-spaces the θ = 0° curve oscillates with "
        f"std {s0 / 1e3:.2f} kPa about a friction stress of {stats[0]['mean'] / 1e3:.2f} "
        f"kPa; at 5° and 15° the std is {s5:.2f} and {s15:.2f} of that"
        + (", so the paper's qualitative claim (the periodic oscillation of aligned "
           "lattices fades with misorientation) is reproduced. " if fade else
           ", so the paper's claim that the oscillation fades is NOT reproduced here. ")
        + "The oscillation at 0° comes from the whole top lattice meeting the bottom "
        "rows in phase (the moiré period at λ = 1.006, 167 a, exceeds the 41-pillar "
        "patch), while at 5° (moiré period 11.5 a) and beyond the contacts are spread "
        "over all phases of the cycle. Absolute stresses are those of our beam law at "
        "h_c = 8 µm, not of the paper's (unpublished) quartic fits, so only trends are "
        "comparable. The moiré maps show the expected patterns: a nearly uniform "
        "registry at 0°, square moiré cells of period ≈ 11.5 a at 5° and ≈ 3.8 a at 15°."
        )
    st.notes.append(f"all slides {t_all.seconds:.0f} s")
    return st


def interpret(data) -> str:
    st = {int(k): v for k, v in data["stats"].items()}
    s0 = st[0]["std"]
    reg = data["registry_shift"]
    sc = data["step_check"]
    dm = max(abs(c["mean"] / c["fine_mean"] - 1) for c in sc.values())
    big = ", ".join(f"{t}°: {st[t]['mean'] / 1e3:.2f} ± {st[t]['std'] / 1e3:.2f}"
                    for t in sorted(st))
    return (
        f"Friction stress ± oscillation std over Y ∈ [a, 4a] (kPa): {big}. The 0° curve "
        "is a train of bumps with period a (τ returns to ≈ 0 between them: at the "
        "default registry the central columns only graze, and contact comes from the "
        "λ mismatch accumulated towards the patch edges). From 15° on the curves are "
        "smooth (std " + ", ".join(f"{st[t]['std'] / s0:.2f}" for t in sorted(st) if t >= 15)
        + " of the 0° value), as the paper reports; but at 5° "
        f"the oscillation is as large as at 0° (ratio {st[5]['std'] / s0:.2f}), so the "
        "paper's 'fades at 5°' is not reproduced on its own 1681/3249 patch. Study 5 "
        "shows why: the 5° oscillation is a finite-patch effect (3.6 moiré cells of "
        "11.5 a across the patch; the non-integer number of cells crossing the edges "
        "modulates τ with period a) that decays with patch size and is absent in "
        "periodic cells. The mean friction stress is nearly independent of θ for "
        f"θ ≥ 5° ({min(st[t]['mean'] for t in st if t >= 5) / 1e3:.2f}–"
        f"{max(st[t]['mean'] for t in st if t >= 5) / 1e3:.2f}"
        f" kPa) and much lower at 0° ({st[0]['mean'] / 1e3:.2f} kPa), where it "
        "depends on the registry offset, a [choice]: shifting the top lattice by R/2 "
        f"across e_s gives {reg['mean'] / 1e3:.2f} ± {reg['std'] / 1e3:.2f} kPa. "
        f"ΔY = a/25 reproduces a/100 to {100 * dm:.1f} % in the mean, so a/25 is used "
        "in studies 5 and 7. The moiré maps show the expected patterns: a slowly "
        "varying registry at 0° (167 a moiré period, larger than the patch), square "
        "moiré cells of ≈ 11.5 a at 5° and ≈ 3.8 a at 15°, which persist while sliding. "
        "Absolute stresses are those of our beam law at h_c = 8 µm, not of the paper's "
        "quartic fits; negative mean normal stresses are discussed in study 7.")
