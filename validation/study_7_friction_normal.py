"""Study 7: the theta x h_c table, and friction stress against normal stress.

The paper compares simulated friction stress against normal stress with its
experiments (normal loads 0.075-0.4 N on 16 mm^2, i.e. 4.7-25 kPa; friction rises
with normal stress).  In the model the normal load is an output of the height
overlap h_c (the normal-force balance of the model document: N = F (tan a - mu) /
(1 + mu tan a), tan a = delta_y / 2L), so a sweep of h_c traces friction against
normal stress.

* The paper's patch (41 x 41 over 57 x 57, lambda = 1.006), the default law,
  theta = 0, 5, 15, 30, 45 deg x h_c = 4, 8, 12, 16 um, Y in [0, 4a] at the
  converged step (study 10), friction stress, std and mean normal stress over
  Y in [a, 4a] (the slides at h_c = 8 um are study 3's).
* At 0 deg the paper's patch holds a fraction of one moire cell (167 a) and is not
  size-converged (study 5), so the trend is also measured in the periodic
  commensurate cell (167/168, 27889 + 28224 pillars, 1 mm PDMS layers: no edges),
  h_c = 4, 8, 12, 16 um, Y in [0, 1.5a],
  averaged over [a, 1.5a].

Per-slide numbers are kept in ``results/study_7_partial.json`` so that an
interrupted run resumes.
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp
from fftpillar import lattice

from common import (A, H_P, LAM, R, STEP, TRAVEL, WINDOW, Cache, Study, Timer,
                    default_law, describe_law, fast_relaxation, log, material,
                    open_slide, paper_slide, plt, steady_stats)

THETAS = (0, 5, 15, 30, 45)
HCS = (4e-6, 8e-6, 12e-6, 16e-6)
PERIODIC_HCS = (4e-6, 8e-6, 12e-6, 16e-6)
PERIODIC_TRAVEL = 1.5 * A  # tau(Y) is flat in the cell (no edges): [a, 1.5a] suffices
H_PERIODIC = 1e-3          # m, substrate thickness of the periodic cell
EXP_RANGE = (4.7e3, 25e3)  # Pa [paper]


def _record(res, window, sec, **extra):
    s = steady_stats(res, window)
    eq = float(np.abs(res.shear_stress - res.substrate_shear_stress).max()
               / max(np.abs(res.shear_stress).max(), 1e-30))
    s.update(seconds=sec, equilibrium=eq, unconverged=int((~res.converged).sum()),
             increments=int(len(res.drive) - 1), iterations=float(res.iterations.mean()),
             **extra)
    return s


def periodic_slide(h_c, *, travel, step):
    """theta = 0, the 167/168 commensurate cell on 1 mm layers (see study 5)."""
    sc = lattice.find_supercell(0.0, LAM, max_sites=200_000, tol=2e-5)
    iface = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc)
    with Timer() as t:
        res = fp.slide(iface, default_law(h_c), material(thickness=H_PERIODIC),
                       fp.Drive(travel=travel, step=step), relaxation=fast_relaxation(),
                       mode="fft")
    log(f"study 7 periodic θ=0 h_c={h_c * 1e6:.0f}µm {iface.top.n_sites}/"
        f"{iface.bottom.n_sites}: {t.seconds:.0f} s, unconverged "
        f"{int((~res.converged).sum())}")
    return res, iface, t.seconds


def run(quick: bool = False) -> Study:
    st = Study("study_7", "θ × h_c table; friction stress vs normal stress",
               law=describe_law(default_law(), vary=("h_c",)))
    if quick:
        thetas, hcs, per_hcs, step = (0, 5), (4e-6, 12e-6), (), A / 25
        window = (A, 2 * A)
    else:
        thetas, hcs, per_hcs, step, window = THETAS, HCS, PERIODIC_HCS, STEP, WINDOW
    cache = Cache("study_7_partial")
    pts = []
    with Timer() as t_open:
        for th in thetas:
            for h_c in hcs:
                key = cache.key("open", th, h_c, step, describe_law(default_law(h_c)),
                                "quick" if quick else "paper")
                s = cache.get(key)
                if s is None:
                    if quick:
                        res, iface, sec = open_slide(14, 26, theta=math.radians(th),
                                                     travel=2 * A, step=step, h_c=h_c,
                                                     label="study 7")
                    else:
                        res, iface, sec = paper_slide(th, h_c, label="study 7")
                    s = _record(res, window, sec, theta=th, h_c=h_c, kind="open")
                    cache.put(key, s)
                pts.append(s)
    per = []
    with Timer() as t_per:
        for h_c in per_hcs:
            key = cache.key("periodic", 0, h_c, step, describe_law(default_law(h_c)))
            s = cache.get(key)
            if s is None:
                res, iface, sec = periodic_slide(h_c, travel=PERIODIC_TRAVEL, step=step)
                s = _record(res, (A, PERIODIC_TRAVEL), sec, theta=0, h_c=h_c, kind="periodic",
                            n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites,
                            lam_real=iface.supercell.lam)
                cache.put(key, s)
            per.append(s)
    st.data["points"] = pts
    st.data["periodic"] = per
    st.data["step"] = step
    st.data["window"] = window
    secs = sum(p["seconds"] for p in pts) + sum(p["seconds"] for p in per)
    st.data["slide_seconds"] = secs
    st.notes.append(f"slides {secs:.0f} s in all (per-slide times from the run that "
                    "computed them)")

    everything = pts + per
    unconv = sum(p["unconverged"] for p in everything)
    st.row(f"all increments converged ({len(everything)} slides)", "0 unconverged",
           f"{unconv}", unconv == 0)
    eq = max(p["equilibrium"] for p in everything)
    st.row("τ from the pair forces equals the force carried by the upper substrate "
           "(K u) at every increment", "max rel. diff ≤ 1e-3",
           f"{eq:.1e}", eq <= 1e-3)
    for th in thetas:
        pp = sorted((p for p in pts if p["theta"] == th), key=lambda p: p["h_c"])
        st.row(f"θ = {th}°: τ̄ / std / σ̄_n against h_c (paper's patch)",
               "informational (the note's table)",
               "; ".join(f"{p['h_c'] * 1e6:.0f} µm: {p['mean'] / 1e3:.2f} / "
                         f"{p['std'] / 1e3:.2f} / {p['sigma_n'] / 1e3:.2f}" for p in pp)
               + " kPa", None)
    for label, pp in [(f"θ = {th}°, paper's patch",
                       [p for p in pts if p["theta"] == th]) for th in thetas] + \
            ([("θ = 0°, periodic cell (no edges)", per)] if per else []):
        if len(pp) < 2:
            continue
        sig = np.array([p["sigma_n"] for p in pp])
        tau = np.array([p["mean"] for p in pp])
        order = np.argsort(sig)
        rising = bool(np.all(np.diff(tau[order]) > 0))
        inside = (sig >= EXP_RANGE[0]) & (sig <= EXP_RANGE[1])
        st.row(f"{label}: friction stress against σ̄_n over the h_c sweep",
               "paper/experiment: friction rises with normal stress (τ̄ increasing in "
               "σ̄_n)", f"σ̄_n = {sig.min() / 1e3:.2f} … {sig.max() / 1e3:.2f} kPa, "
               f"τ̄ = {tau[order][0] / 1e3:.2f} → {tau[order][-1] / 1e3:.2f} kPa, "
               f"{'monotonic' if rising else 'not monotonic'}", rising)
        st.row(f"{label}: σ̄_n against the experiments' range",
               "paper/experiment: 4.7–25 kPa",
               f"{sig.min() / 1e3:.2f} … {sig.max() / 1e3:.2f} kPa "
               f"({int(inside.sum())}/{len(pp)} points inside)", bool(inside.any()))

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
    if per:
        pp = sorted(per, key=lambda p: p["h_c"])
        ax.plot([p["sigma_n"] / 1e3 for p in pp], [p["mean"] / 1e3 for p in pp], "ks--",
                mfc="none", label="θ = 0°, periodic cell")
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
              "from the h_c sweep (left; grey band: the experiments' normal-stress range) "
              "and both stresses against h_c (right).")
    return st


def table(data) -> str:
    """The note's table: τ̄, std/τ̄ and σ̄_n for every θ and h_c, with wall times."""
    pts = data["points"]
    hcs = sorted({p["h_c"] for p in pts})
    head = ("| θ | " + " | ".join(f"h_c = {h * 1e6:.0f} µm" for h in hcs) + " |\n|---|"
            + "---|" * len(hcs))
    rows = []
    for th in sorted({p["theta"] for p in pts}):
        cells = []
        for h in hcs:
            p = next((q for q in pts if q["theta"] == th and q["h_c"] == h), None)
            cells.append("–" if p is None else
                         f"{p['mean'] / 1e3:.2f} / {p['std'] / p['mean']:.2f} / "
                         f"{p['sigma_n'] / 1e3:.2f} ({p['seconds']:.0f} s)")
        rows.append(f"| {th}° | " + " | ".join(cells) + " |")
    return head + "\n" + "\n".join(rows)


def interpret(data) -> str:
    pts = data["points"]
    per = data.get("periodic", [])
    sig = np.array([p["sigma_n"] for p in pts])
    tau = np.array([p["mean"] for p in pts])
    txt = (f"Each cell: τ̄ (kPa) / std/τ̄ / σ̄_n (kPa) (wall time of the slide), "
           f"Y ∈ [{data['window'][0] / A:.0f}a, {data['window'][1] / A:.0f}a], "
           f"ΔY = a/{round(A / data['step'])}, paper's 41²/57² patch:\n\n"
           + table(data) + "\n\n"
           f"Over the table the normal stress spans {sig.min() / 1e3:.2f} … "
           f"{sig.max() / 1e3:.2f} kPa and the friction stress {tau.min() / 1e3:.2f} … "
           f"{tau.max() / 1e3:.2f} kPa, against the experiments' 4.7–25 kPa normal "
           "stress.")
    if per:
        pp = sorted(per, key=lambda p: p["h_c"])
        txt += (" θ = 0° periodic cell (" + f"{pp[0]['n_top']} + {pp[0]['n_bottom']}"
                f" pillars, 1 mm layers, Y ∈ [a, {PERIODIC_TRAVEL / A:.1f}a]): "
                + "; ".join(f"h_c = {p['h_c'] * 1e6:.0f} µm: τ̄ = {p['mean'] / 1e3:.2f} "
                            f"kPa, σ̄_n = {p['sigma_n'] / 1e3:.2f} kPa ({p['seconds']:.0f} s)"
                            for p in pp) + ".")
    return txt
