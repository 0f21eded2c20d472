"""Study 3: the paper's misorientation series at lambda = 1.006.

41 x 41 top pillars (1681) over 57 x 57 bottom pillars (3249), a = 20 um, R = 5 um,
h_p = 16 um, the bending law with h_c = 8 um, PDMS half-spaces (G = 0.67 MPa,
nu = 0.5), theta = 0, 5, 15, 30, 45 deg, sliding along +y over Y in [0, 4a] at the
converged drive increment of study 10.  tau(Y), the steady-window mean (friction
stress) and standard deviation (oscillation amplitude), the fading of the
oscillation with theta measured as std / mean, the effect of the registry offset at
0 deg, and moire maps before and during sliding for theta = 0, 5, 15 deg.
"""

from __future__ import annotations

import math

import numpy as np

from common import (A, H_C, LAM, R, STEP, TRAVEL, WINDOW, Study, Timer, bending_law,
                    describe_law, moire_map, open_slide, paper_slide, plt, registry_map,
                    steady_stats)

THETAS = (0, 5, 15, 30, 45)
MAP_THETAS = (0, 5, 15)


def run(quick: bool = False) -> Study:
    st = Study("study_3", "θ series at λ = 1.006 (paper set-up)",
               law=describe_law(bending_law(H_C)))
    if quick:
        n_t, n_b, travel, step, thetas = 14, 26, 2 * A, A / 25, (0, 5, 15)
        window = (A, travel)

        def slide(th, **kw):
            return open_slide(n_t, n_b, theta=math.radians(th), travel=travel,
                              step=step, snapshot_every=int(round(A / 2 / step)),
                              label="study 3", **kw)
    else:
        travel, step, thetas, window = TRAVEL, STEP, THETAS, WINDOW

        def slide(th, **kw):
            return paper_slide(th, label="study 3", **kw)
    curves, stats = {}, {}
    with Timer() as t_all:
        for th in thetas:
            res, iface, sec = slide(th, law=bending_law(H_C))
            curves[th] = (res, iface)
            s = steady_stats(res, window)
            s.update(seconds=sec, unconverged=int((~res.converged).sum()),
                     iterations=float(res.iterations.mean()),
                     residual=float(res.residual.max()),
                     n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites)
            stats[th] = s
    st.data["stats"] = stats
    st.data["step"] = step
    st.data["window"] = window
    st.data["curves"] = {th: dict(drive=r.drive, tau=r.shear_stress, sigma_n=r.normal_stress,
                                  contacts=r.n_contacts) for th, (r, _) in curves.items()}
    # ------------------------------------------------------- registry check (0 deg)
    # At theta = 0 the moire period (167 a) exceeds the patch: the result depends on
    # the registry offset, a [choice] (default: top pillars at bottom cell centres,
    # where the central columns just graze).  Shift the top lattice across e_s by R/2.
    rs, _, _ = slide(0, shift=(-R / 2, 0.0))
    reg = steady_stats(rs, window)
    reg.update(drive=rs.drive, tau=rs.shear_stress)
    st.data["registry_shift"] = reg

    # ------------------------------------------------------------------- rows
    nt, nb = stats[0]["n_top"], stats[0]["n_bottom"]
    unconv = sum(s["unconverged"] for s in stats.values())
    n_inc = sum(len(curves[th][0].drive) for th in thetas)
    st.row(f"every increment relaxed ({len(thetas)} slides × {len(curves[0][0].drive)} "
           f"increments, ΔY = a/{round(A / step)}, FFT)",
           "max nodal |F| ≤ ftol (the default) at every increment",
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
    rel = {th: stats[th]["std"] / stats[th]["mean"] for th in thetas}
    fade = rel[0] > rel[5] > rel[15]
    st.row("paper: the periodic oscillation at 0° fades at 5° and 15° (std/τ̄ over the "
           "steady window)", "std/τ̄ decreasing: 0° > 5° > 15°",
           ", ".join(f"{th}°: {rel[th]:.3f}" for th in thetas), fade)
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
    r0 = curves[0][0]
    ax.plot(r0.drive * 1e6, r0.shear_stress / 1e3, lw=1, label="θ = 0°, default registry")
    ax.plot(np.asarray(reg["drive"]) * 1e6, np.asarray(reg["tau"]) / 1e3, "k-", lw=0.8,
            label="θ = 0°, registry shifted by R/2")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.legend(fontsize=7)
    st.figure(fig, "study3_registry.png", "Effect of the registry offset at θ = 0°.")
    st.notes.append(f"all slides {t_all.seconds:.0f} s")
    return st

def interpret(data) -> str:
    st = {int(k): v for k, v in data["stats"].items()}
    reg = data["registry_shift"]
    rel = {t: st[t]["std"] / st[t]["mean"] for t in sorted(st)}
    big = ", ".join(f"{t}°: {st[t]['mean'] / 1e3:.2f} ± {st[t]['std'] / 1e3:.2f} "
                    f"(std/τ̄ {rel[t]:.3f}, σ̄_n {st[t]['sigma_n'] / 1e3:.2f})"
                    for t in sorted(st))
    fade = rel[0] > rel[5] > rel[15]
    return (
        f"Friction stress ± oscillation std over Y ∈ [a, "
        f"{data['window'][1] / A:.0f}a] at ΔY = "
        f"a/{round(A / data['step'])} (kPa): {big}. "
        + ("The oscillation fades with misorientation, as the paper reports: std/τ̄ "
           f"falls from {rel[0]:.2f} at 0° to {rel[5]:.3f} at 5° and {rel[15]:.3f} at "
           "15°. " if fade else
           f"std/τ̄ is {rel[0]:.2f} at 0°, {rel[5]:.2f} at 5° and {rel[15]:.2f} at 15°, "
           "so the paper's progressive fading is NOT reproduced on this patch. ")
        + "At 0° the moiré period at λ = 1.006 (167 a) exceeds the 41-pillar patch, "
        "so the whole patch meets the bottom rows nearly in phase; from 5° on "
        "(moiré period 11.5 a, 3.8 a at 15°) the encounters are spread over all phases "
        "of the cycle. The 0° value depends on the registry offset, a [choice]: "
        f"shifting the top lattice by R/2 across e_s gives {reg['mean'] / 1e3:.2f} ± "
        f"{reg['std'] / 1e3:.2f} kPa (std/τ̄ {reg['std'] / reg['mean']:.2f}). The "
        "moiré maps show a slowly varying registry at 0°, square moiré cells of "
        "≈ 11.5 a at 5° and ≈ 3.8 a at 15°, which persist while sliding. Absolute "
        "stresses are those of our bending law, not of the paper's quartic fits.")
