"""Study 10: convergence of the friction stress in the drive increment (default law).

A law that releases abruptly makes the quasi-static path hysteretic: where a pair
lets go depends on the drive values at which the relaxations are computed, so
the increment has to be established for each law and angle.  The paper's patch
(41 x 41 over 57 x 57, lambda = 1.006, a = 20 um, R = 5 um, h_p = 16 um), the
default pair law at h_c = 8 um, PDMS half-spaces, FFT, the default solver; Y in
[0, 4a], friction stress = mean tau over Y in [a, 4a], for dY = a/100, a/50,
a/25, a/10, a/5 at theta = 0, 5, 15 deg.

Each coarse run is compared with the finest one at the same angle in two ways:
the friction stress (what the studies use), and tau at the drive values both runs
share (the path: it differs only if the coarser step took another branch at a
release).  The difference of the window means splits into that path part and a
sampling part (the fine curve read at the coarse drive values only).  The
largest step whose friction stress is within 2 % of the finest one, at this
angle and at every finer step, is the converged step.

Per-slide numbers are kept in ``results/study_10_partial.json`` (keyed by the
library commit) so that an interrupted run resumes.
"""

from __future__ import annotations

import math

import numpy as np

from common import (A, H_C, STEP, TRAVEL, WINDOW, Cache, Study, default_law,
                    describe_law, open_slide, plt, slide_record)

THETAS = (0, 5, 15)
DIVS = (100, 50, 25, 10, 5)     # dY = a / div
TOL = 0.02                      # friction stress within 2 % of the finest step


def run(quick: bool = False) -> Study:
    law = default_law(H_C)
    st = Study("study_10", "Drive-step convergence of the friction stress (default law)",
               law=describe_law(law))
    if quick:
        n_t, n_b, travel, divs, thetas = 14, 26, 2 * A, (25, 10, 5), (0, 5)
    else:
        n_t, n_b, travel, divs, thetas = 41, 57, TRAVEL, DIVS, THETAS
    window = (A, travel) if quick else WINDOW
    cache = Cache("study_10_partial")
    runs = {}
    for th in thetas:
        for div in sorted(divs):            # coarse first: the cheap ones are kept
            key = cache.key("open", n_t, n_b, th, div, travel, describe_law(law))
            rec = cache.get(key)
            if rec is None:
                res, iface, sec = open_slide(n_t, n_b, theta=math.radians(th),
                                             travel=travel, step=A / div, law=law,
                                             label="study 10")
                rec = slide_record(res, window, sec, iface)
                cache.put(key, rec)
            runs[(th, div)] = rec
    st.data["runs"] = {f"{th}|{div}": r for (th, div), r in runs.items()}
    st.data["compare"] = compare(runs, window)
    st.data["window"] = window
    cmp_ = st.data["compare"]
    total = sum(r["seconds"] for r in runs.values())
    st.data["slide_seconds"] = total
    st.notes.append(f"slides {total:.0f} s in all (per-slide times from the run that "
                    "computed them)")

    unconv = sum(r["unconverged"] for r in runs.values())
    n_inc = sum(r["increments"] for r in runs.values())
    st.row(f"every increment relaxed ({len(runs)} slides, {n_inc} increments)",
           "0 unconverged", f"{unconv} unconverged", unconv == 0)
    for th in thetas:
        c = cmp_[str(th)]
        ref = c["ref_div"]
        for d in c["rows"]:
            if d["div"] == ref:
                continue
            st.row(f"θ = {th}°: ΔY = a/{d['div']} vs a/{ref}",
                   f"informational: converged if the friction stress is within "
                   f"{100 * TOL:.0f} % (std informational)",
                   f"τ̄ {d['mean'] / 1e3:.3f} vs {c['ref_mean'] / 1e3:.3f} kPa "
                   f"({100 * d['dmean']:+.2f} %; sampling {100 * d['dmean_sampling']:+.2f}"
                   f" %, path {100 * d['dmean_path']:+.2f} %); std {100 * d['dstd']:+.1f} %"
                   f"; max |Δτ| at shared Y = {d['max_dtau'] / 1e3:.3f} kPa; "
                   f"{d['seconds']:.0f} s — "
                   + ("converged" if abs(d["dmean"]) <= TOL else "NOT converged"),
                   None)
        st.row(f"θ = {th}°: largest step converged to {100 * TOL:.0f} %",
               "informational", f"ΔY = a/{c['converged_div']}" if c["converged_div"]
               else "none of the tested steps", None)

    used = round(A / STEP)
    ok = all(c["converged_div"] is not None and c["converged_div"] <= used
             for c in cmp_.values())
    st.row(f"the step of the default-law studies (common.STEP = a/{used}) is converged "
           f"to {100 * TOL:.0f} % at every θ tested", f"a/{used} no coarser than the "
           "largest converged step at each θ",
           ", ".join(f"{th}°: a/{c['converged_div']}" for th, c in cmp_.items()), ok)
    fig, axes = plt.subplots(1, len(thetas) + 1, figsize=(4.2 * (len(thetas) + 1), 3.6))
    for ax, th in zip(axes, thetas):
        for div in sorted(divs, reverse=True):
            r = runs[(th, div)]
            ax.plot(np.asarray(r["drive"]) * 1e6, np.asarray(r["tau"]) / 1e3,
                    "-" if div >= 50 else ".-", lw=0.8, ms=3, label=f"a/{div}")
        ax.axvspan(window[0] * 1e6, window[1] * 1e6, color="0.92", zorder=0)
        ax.set_title(f"θ = {th}°", fontsize=9)
        ax.set_xlabel("Y (µm)")
        ax.set_ylabel("τ (kPa)")
        ax.legend(fontsize=6)
    ax = axes[-1]
    for th in thetas:
        c = cmp_[str(th)]
        rows = [d for d in c["rows"] if d["div"] != c["ref_div"]]
        ax.semilogy([A / d["div"] * 1e6 for d in rows],
                    [max(abs(d["dmean"]), 1e-5) for d in rows], "o-", label=f"θ = {th}°")
    ax.axhline(TOL, color="k", ls="--", lw=0.8, label="2 %")
    ax.set_xlabel("ΔY (µm)")
    ax.set_ylabel("|τ̄(ΔY) / τ̄(finest) − 1|")
    ax.legend(fontsize=7)
    st.figure(fig, "study10_step.png", "τ(Y) at each drive increment (left panels; grey: "
              "the averaging window) and the relative change of the friction stress "
              "against the finest step (right).")
    return st


def compare(runs, window):
    """Per angle: each step against the finest one (mean, std, path, sampling)."""
    out = {}
    for th in sorted({t for t, _ in runs}):
        divs = sorted(d for t, d in runs if t == th)
        ref_div = divs[-1]
        ref = runs[(th, ref_div)]
        dr, tr = np.asarray(ref["drive"]), np.asarray(ref["tau"])
        rows = []
        for div in divs:
            r = runs[(th, div)]
            d, t = np.asarray(r["drive"]), np.asarray(r["tau"])
            idx = np.rint(d / (A / ref_div)).astype(int)
            ok = (ref_div % div == 0) and np.allclose(dr[idx], d, rtol=0, atol=1e-12)
            sel = (d >= window[0] - 1e-15) & (d <= window[1] + 1e-15)
            samp = float(tr[idx][sel].mean()) if ok else float("nan")
            rows.append(dict(
                div=div, mean=r["mean"], std=r["std"], sigma_n=r["sigma_n"],
                seconds=r["seconds"], iterations=r["iterations"],
                unconverged=r["unconverged"],
                dmean=r["mean"] / ref["mean"] - 1,
                dstd=r["std"] / ref["std"] - 1 if ref["std"] > 0 else float("nan"),
                dmean_sampling=samp / ref["mean"] - 1,
                dmean_path=(r["mean"] - samp) / ref["mean"],
                max_dtau=float(np.abs(t - tr[idx]).max()) if ok else float("nan")))
        conv = None
        for row in sorted(rows, key=lambda x: -x["div"]):   # fine to coarse
            if abs(row["dmean"]) > TOL:
                break
            conv = row["div"]
        out[str(th)] = dict(ref_div=ref_div, ref_mean=ref["mean"], ref_std=ref["std"],
                            rows=rows, converged_div=conv)
    return out


def interpret(data) -> str:
    cmp_ = data["compare"]
    lines = ["| θ | ΔY | τ̄ (kPa) | vs finest | of which path | std (kPa) | std vs "
             "finest | σ̄_n (kPa) | it/inc | time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    conv = []
    for th, c in cmp_.items():
        for d in sorted(c["rows"], key=lambda x: -x["div"]):
            lines.append(
                f"| {th}° | a/{d['div']} | {d['mean'] / 1e3:.3f} | "
                f"{100 * d['dmean']:+.2f} % | {100 * d['dmean_path']:+.2f} % | "
                f"{d['std'] / 1e3:.3f} | {100 * d['dstd']:+.1f} % | "
                f"{d['sigma_n'] / 1e3:.3f} | {d['iterations']:.0f} | "
                f"{d['seconds']:.0f} |")
        conv.append(f"{th}°: a/{c['converged_div']}" if c["converged_div"]
                    else f"{th}°: none")
    divs = [c["converged_div"] for c in cmp_.values()]
    common_div = max(divs) if all(divs) else None
    return ("Friction stress against the drive increment (finest step as reference; "
            "'path' is the part of the difference that comes from tau at the shared "
            "drive values, the rest is the sampling of the curve by the coarser step):"
            "\n\n" + "\n".join(lines) + "\n\nLargest step within 2 % of the finest: "
            + ", ".join(conv) + ("" if common_div is None else
                                 f". A step converged at every angle tested: a/{common_div}")
            + ".")
