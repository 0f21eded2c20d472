"""Study 5: size convergence of friction stress and oscillation amplitude.

The paper states that results converge at ~1700 top over ~3200 bottom pillars.
Tested at lambda = 1.006 for theta = 0 and 5 deg (the bending law, h_c = 8 um; the
saved results may predate it: the report names the law of the saved run):

* open patches on PDMS half-spaces (FFT mode), n x n top pillars over
  (ceil(1.1 n) + 6)^2 bottom pillars (the paper's 14/26 and 41/57 kept as they are),
  from 196 to >= 1e5 top pillars;
* periodic supercells on 1 mm PDMS layers (bonded to a rigid backing; a periodic
  half-space has no finite response to a net force), the primitive commensurate
  cell and integer repeats of it.

Friction stress = mean tau over Y in [a, 2a] (after the first spacing tau(Y) is
periodic with period a, study 3), oscillation = std over the same window, drive
increment a/25 (study 3 shows a/25 and a/100 agree).  Per-slide numbers are kept
in ``results/study_5_partial.json`` so that an interrupted run resumes.
"""

from __future__ import annotations

import json
import math

import numpy as np

import fftpillar as fp
from fftpillar import lattice

from common import (A, H_C, H_P, LAM, R, Study, Timer, bending_law, describe_law,
                    fast_relaxation, log, material, open_slide, plt, steady_stats)

H_PERIODIC = 1e-3  # m, substrate thickness of the periodic cells


def _bottom(n):
    """Bottom patch side: the paper's 26 and 57 for 14 and 41; otherwise just large
    enough that the rotated (<= 5 deg) top patch stays over it for a travel of 2a."""
    return 26 if n == 14 else (57 if n == 41 else int(math.ceil(1.1 * n)) + 6)


# Strain tolerance of the commensurate cell.  At theta = 0 the moire period
# a / (lam - 1) is set by the mismatch alone: tol = 1e-3 would give the 143/144
# cell (lam = 1.00699, period 144 a instead of 167 a), so 2e-5 (the 167/168 cell,
# lam = 1.005988).  At 5 deg, 1e-4 gives lam = 1.00594, theta = 5.0009 deg.
CELL_TOL = {0: 2e-5, 5: 1e-4}


def periodic_slide(theta, repeat, *, travel, step, h_c=H_C):
    tol = CELL_TOL.get(round(math.degrees(theta)), 1e-4)
    sc = lattice.find_supercell(theta, LAM, max_sites=200_000, tol=tol)
    iface = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc, repeat=repeat)
    with Timer() as t:
        res = fp.slide(iface, bending_law(h_c), material(thickness=H_PERIODIC),
                       fp.Drive(travel=travel, step=step),
                       relaxation=fast_relaxation(), mode="fft")
    log(f"study 5 periodic θ={math.degrees(theta):.1f} repeat={repeat} "
        f"{iface.top.n_sites}/{iface.bottom.n_sites}: {t.seconds:.0f} s")
    return res, iface, t.seconds


def run(quick: bool = False) -> Study:
    st = Study("study_5", "Size convergence", law=describe_law(bending_law(H_C)))
    travel, step = 2 * A, A / 25
    window = (A, travel)
    if quick:
        sizes = {0: (14, 29), 5: (14, 29)}
        reps = {0: (), 5: (1,)}
    else:
        # >= 1e5 pillars only at 0 deg: the 317^2 slide took 14 min on the shared
        # machine; at 5 deg (moire period 11.5 a) 161^2 already spans 14 moire periods
        sizes = {0: (14, 29, 41, 81, 161, 317), 5: (14, 29, 41, 81, 161)}
        reps = {0: (1, 2), 5: (1, 2)}
    rows = []
    import common
    part_file = common.RESULTS / "study_5_partial.json"
    done = json.loads(part_file.read_text()) if part_file.exists() else {}

    def keep(key, s):
        done[key] = s
        part_file.parent.mkdir(parents=True, exist_ok=True)
        part_file.write_text(json.dumps(common._jsonable(done), indent=1))
        rows.append(s)

    with Timer() as t_open:
        for th, ns in sizes.items():
            for n in ns:
                key = f"open|{th}|{n}|{travel}|{step}|{st.law}"
                if key in done:
                    rows.append(done[key])
                    continue
                res, iface, sec = open_slide(n, _bottom(n), theta=math.radians(th),
                                             travel=travel, step=step, law=bending_law(H_C),
                                             label="study 5")
                s = steady_stats(res, window)
                s.update(kind="open", theta=th, n_top=iface.top.n_sites,
                         n_bottom=iface.bottom.n_sites, seconds=sec,
                         unconverged=int((~res.converged).sum()))
                keep(key, s)
    with Timer() as t_per:
        for th, rr in reps.items():
            for rep in rr:
                key = f"periodic|{th}|{rep}|{travel}|{step}|{CELL_TOL.get(th)}|{st.law}"
                if key in done:
                    rows.append(done[key])
                    continue
                res, iface, sec = periodic_slide(math.radians(th), rep, travel=travel,
                                                 step=step)
                s = steady_stats(res, window)
                sc = iface.supercell
                s.update(kind="periodic", theta=th, n_top=iface.top.n_sites,
                         n_bottom=iface.bottom.n_sites, seconds=sec, repeat=rep,
                         theta_real=math.degrees(sc.theta), lam_real=sc.lam,
                         unconverged=int((~res.converged).sum()))
                keep(key, s)
    st.data["rows"] = rows
    st.data["law"] = st.law
    st.notes.append(f"open patches {t_open.seconds:.0f} s, periodic cells "
                    f"{t_per.seconds:.0f} s")

    unconv = sum(r["unconverged"] for r in rows)
    st.row(f"all increments converged ({len(rows)} slides)", "0 unconverged",
           f"{unconv} unconverged", unconv == 0)
    for th in sizes:
        op = sorted((r for r in rows if r["kind"] == "open" and r["theta"] == th),
                    key=lambda r: r["n_top"])
        ref = op[-1]
        p41 = [r for r in op if r["n_top"] == 1681]
        for r in op:
            pass
        if p41:
            r41 = p41[0]
            dm = r41["mean"] / ref["mean"] - 1
            ds = r41["std"] / ref["std"] - 1 if ref["std"] > 0 else float("nan")
            st.row(f"θ = {th}°, open: 1681/3249 vs largest ({ref['n_top']}/"
                   f"{ref['n_bottom']})", "paper: converged at ~1700/3200 — friction "
                   "stress within 5 %", f"friction stress {100 * dm:+.1f} %, std "
                   f"{100 * ds:+.0f} % ({r41['mean'] / 1e3:.3f} vs {ref['mean'] / 1e3:.3f}"
                   f" kPa)", abs(dm) <= 0.05)
        st.row(f"θ = {th}°, open: friction stress and std vs size",
               "informational", "; ".join(
                   f"{r['n_top']}: {r['mean'] / 1e3:.3f}±{r['std'] / 1e3:.3f}" for r in op)
               + " kPa", None)
        per = sorted((r for r in rows if r["kind"] == "periodic" and r["theta"] == th),
                     key=lambda r: r["n_top"])
        if per:
            st.row(f"θ = {th}°, periodic (h = 1 mm, realised θ = "
                   f"{per[0]['theta_real']:.3f}°, λ = {per[0]['lam_real']:.5f}): vs size",
                   "repeats of one cell give the same τ̄ per area (to 1 %)",
                   "; ".join(f"{r['n_top']}: {r['mean'] / 1e3:.4f}±{r['std'] / 1e3:.4f}"
                             for r in per) + " kPa",
                   (np.ptp([r["mean"] for r in per]) <= 0.01 * abs(per[-1]["mean"]))
                   if len(per) > 1 else None)
            st.row(f"θ = {th}°, largest open patch vs periodic cell",
                   "informational (open half-space patch has edges; periodic layer has "
                   "none, and is 1 mm thick)",
                   f"{ref['mean'] / 1e3:.3f} vs {per[-1]['mean'] / 1e3:.3f} kPa", None)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for th, col in zip(sizes, ("C0", "C1")):
        op = sorted((r for r in rows if r["kind"] == "open" and r["theta"] == th),
                    key=lambda r: r["n_top"])
        per = sorted((r for r in rows if r["kind"] == "periodic" and r["theta"] == th),
                     key=lambda r: r["n_top"])
        for ax, key in zip(axes, ("mean", "std")):
            ax.semilogx([r["n_top"] for r in op], [r[key] / 1e3 for r in op], "o-",
                        color=col, label=f"open, θ = {th}°")
            if per:
                ax.semilogx([r["n_top"] for r in per], [r[key] / 1e3 for r in per], "s--",
                            color=col, mfc="none", label=f"periodic h = 1 mm, θ = {th}°")
    for ax, lab in zip(axes, ("friction stress τ̄ (kPa)", "oscillation std(τ) (kPa)")):
        ax.axvline(1681, color="0.6", ls=":", lw=1)
        ax.text(1681, ax.get_ylim()[1], " paper: 1700/3200", fontsize=7, va="top")
        ax.set_xlabel("top pillars")
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    st.figure(fig, "study5_size_convergence.png", "Friction stress (left) and "
              "oscillation amplitude (right) against the number of top pillars, open "
              "patches (half-space) and periodic cells (1 mm layer), λ = 1.006.")
    return st


def interpret(data) -> str:
    rows = data["rows"]
    parts = []
    for th in sorted({r["theta"] for r in rows}):
        op = sorted((r for r in rows if r["kind"] == "open" and r["theta"] == th),
                    key=lambda r: r["n_top"])
        per = sorted((r for r in rows if r["kind"] == "periodic" and r["theta"] == th),
                     key=lambda r: r["n_top"])
        big = op[-1]
        r41 = next((r for r in op if r["n_top"] == 1681), op[0])
        n = np.array([r["n_top"] for r in op], float)
        sd = np.array([r["std"] for r in op])
        ok = n >= 800
        slope = float(np.polyfit(np.log(n[ok]), np.log(np.maximum(sd[ok], 1e-9)), 1)[0]) \
            if ok.sum() >= 2 else float("nan")
        txt = (f"At θ = {th}° the friction stress of the paper's 1681/3249 patch is "
               f"{r41['mean'] / 1e3:.3f} kPa against {big['mean'] / 1e3:.3f} kPa at "
               f"{big['n_top']} top pillars ({100 * (r41['mean'] / big['mean'] - 1):+.0f} %)"
               f"; the oscillation std falls from {r41['std'] / 1e3:.3f} to "
               f"{big['std'] / 1e3:.3f} kPa (log-log slope {slope:.2f} against N for "
               "N ≥ 800)")
        if per:
            txt += (f"; periodic cells (no edges, 1 mm layers) give "
                    f"{per[-1]['mean'] / 1e3:.3f} ± {per[-1]['std'] / 1e3:.4f} kPa")
        parts.append(txt + ".")
    old = ("" if data.get("law") else
           "**These numbers were computed with the beam law** (the former default, a "
           "central repulsion plus friction), not with the bending law: the "
           "study (about 15 min) was not rerun. What carries over is geometric — the "
           "moiré period against the patch size — not the magnitudes. ")
    return (old + " ".join(parts) + " At θ = 0 and λ = 1.006 the moiré period is 167 a, "
            "four times the 41-pillar patch: the paper's patch holds a fraction of one "
            "moiré cell, its contacts are the few columns that the accumulated mismatch "
            "pushes into overlap, and its friction stress keeps rising with size until "
            "the patch spans a moiré period or more, towards the periodic-cell value; "
            "the paper's statement that results converge at ~1700/3200 pillars does not "
            "hold at θ = 0 for this λ. At θ = 5° (moiré period 11.5 a) the mean is within "
            "~10 % at 1681/3249, but the oscillation amplitude is not converged: it "
            "falls steeply with patch size (moiré cells entering and leaving through the "
            "patch edges; at θ = 0 it is non-monotonic, set by the fractional number of "
            "167 a moiré periods across the patch). Periodic cells, which have no "
            "edges, show essentially no oscillation at either angle. The periodic "
            "oscillation of the paper's open-patch curves, at 0° as well as at 5°, is "
            "therefore a finite-size effect of the patch at λ = 1.006.")
