"""Study 7: the theta x h_c table, and friction stress against normal stress, for the
default (rod) law and the bending law.

The paper compares simulated friction stress against normal stress with its
experiments (normal loads 0.075-0.4 N on 16 mm^2, i.e. 4.7-25 kPa; friction rises
with normal stress).  In the model the normal load is an output of the height
overlap h_c, so a sweep of h_c traces friction against normal stress.  Two laws:

* ``rod`` (the default, :class:`fftpillar.RodLaw`): the table of the geometrically
  exact pair solver (large-deflection rods with shear, bases tilting on the
  substrate, Coulomb stick/slip), N from the same equilibrium.  Its bases tilt on
  the slide's substrate (a half-space on the open patch, the 1 mm layer in the
  periodic cell).
* ``bending`` (the former default, :class:`fftpillar.BendingLaw`): linear
  Timoshenko cantilevers, N from the balance formula
  N = F (tan a - mu) / (1 + mu tan a), tan a = delta_y / 2L (the model document).

* The paper's patch (41 x 41 over 57 x 57, lambda = 1.006), each law,
  theta = 0, 5, 15, 30, 45 deg x h_c = 4, 8, 12, 16 um, Y in [0, 4a] at the
  converged step (study 10), friction stress, std and mean normal stress over
  Y in [a, 4a].
* At 0 deg the paper's patch holds a fraction of one moire cell (167 a) and is not
  size-converged (study 5), so the trend is also measured in the periodic
  commensurate cell (167/168, 27889 + 28224 pillars, 1 mm PDMS layers: no edges),
  h_c = 4, 8, 12, 16 um, Y in [0, 1.5a], averaged over [a, 1.5a], for the laws in
  ``PERIODIC_RUNS``.
* The check that matters for the normal load: per law and theta, sigma_n within the
  experiments' 4.7-25 kPa at EVERY h_c (a pass only if every point is inside).

Per-slide numbers are kept in ``results/study_7_partial.json`` so that an
interrupted run resumes.  Slides of either law are reused from that cache when
their key matches up to the library commit (``|lib ...``); the library commit that
computed each slide is recorded with it, and one slide of each law (``SPOT``) is
recomputed with the current library to show that the reuse is valid.
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp
from fftpillar import lattice

from common import (A, H_P, LAM, R, STEP, WINDOW, Cache, Study, Timer, bending_law,
                    default_law, describe_law, describe_relaxation, fast_relaxation,
                    log, material, open_slide, paper_slide, plt, steady_stats)

THETAS = (0, 5, 15, 30, 45)
HCS = (4e-6, 8e-6, 12e-6, 16e-6)
PERIODIC_HCS = (4e-6, 8e-6, 12e-6, 16e-6)
PERIODIC_TRAVEL = 1.5 * A  # tau(Y) is flat in the cell (no edges): [a, 1.5a] suffices
H_PERIODIC = 1e-3          # m, substrate thickness of the periodic cell
EXP_RANGE = (4.7e3, 25e3)  # Pa [paper]
LAW_NAMES = ("rod", "bending")      # "rod" is the default law
DEFAULT = LAW_NAMES[0]
# The periodic cells run per law (h_c, m): all four for both laws (bending 331-874 s
# each; rod 336-1621 s).  Before the rod law's table was closed at
# |dx| = 2R (fftpillar.tablelaw.close_table) its h_c = 12 um cell stalled at the first
# increment.  They resume through the partial cache.
PERIODIC_RUNS = {"rod": PERIODIC_HCS, "bending": PERIODIC_HCS}
# The cached slide of each law recomputed with the current library (theta deg, h_c m).
SPOT = (5, 8e-6)
# tau, std and sigma_n of the recomputed slide against the cached one: the slides
# converge every increment to ftol = 1e-6 k R, so two libraries that compute the
# same model agree far below this; 1e-4 is still 200x below the 2 % step error
# that the table tolerates (study 10).
SPOT_TOL = 1e-4


def make_law(name, h_c, *, thickness=math.inf):
    """The pair law ``name`` at ``h_c`` (m); ``thickness`` (m) is the substrate under
    the rod law's bases (the slide's substrate)."""
    if name == "rod":
        return default_law(h_c, thickness=thickness)
    if name == "bending":
        return bending_law(h_c)
    raise ValueError(f"name: got {name!r}; expected one of {LAW_NAMES}")


def _record(res, window, sec, **extra):
    s = steady_stats(res, window)
    eq = float(np.abs(res.shear_stress - res.substrate_shear_stress).max()
               / max(np.abs(res.shear_stress).max(), 1e-30))
    s.update(seconds=sec, equilibrium=eq, unconverged=int((~res.converged).sum()),
             increments=int(len(res.drive) - 1), iterations=float(res.iterations.mean()),
             finite=bool(np.isfinite(res.shear_stress).all()
                         and np.isfinite(res.normal_stress).all()),
             **extra)
    return s


def _lookup(cache, key, any_library):
    """(entry, library commit) for ``key``; with ``any_library`` also an entry whose
    key differs only in its ``|lib ...`` part.  (None, None) if absent."""
    stem, _, lib = key.rpartition("|lib ")
    got = cache.get(key)
    if got is not None:
        return got, lib
    if any_library:
        for k, v in cache.data.items():
            s, _, other = k.rpartition("|lib ")
            if s == stem:
                return v, other
    return None, None


def periodic_slide(law, h_c, *, travel, step):
    """theta = 0, the 167/168 commensurate cell on 1 mm layers (see study 5)."""
    sc = lattice.find_supercell(0.0, LAM, max_sites=200_000, tol=2e-5)
    iface = fp.Interface.periodic(A, radius=R, height=H_P, supercell=sc)
    with Timer() as t:
        res = fp.slide(iface, make_law(law, h_c, thickness=H_PERIODIC),
                       material(thickness=H_PERIODIC),
                       fp.Drive(travel=travel, step=step), relaxation=fast_relaxation(),
                       mode="fft")
    log(f"study 7 periodic {law} θ=0 h_c={h_c * 1e6:.0f}µm {iface.top.n_sites}/"
        f"{iface.bottom.n_sites}: {t.seconds:.0f} s, unconverged "
        f"{int((~res.converged).sum())}")
    return res, iface, t.seconds


def _open_points(cache, law, thetas, hcs, step, window, quick):
    pts = []
    for th in thetas:
        for h_c in hcs:
            key = cache.key("open", th, h_c, step, describe_law(make_law(law, h_c)),
                            "quick" if quick else "paper")
            s, lib = _lookup(cache, key, any_library=True)
            if s is None:
                if quick:
                    res, iface, sec = open_slide(14, 26, theta=math.radians(th),
                                                 travel=2 * A, step=step, h_c=h_c,
                                                 law=make_law(law, h_c),
                                                 label=f"study 7 {law}")
                else:
                    res, iface, sec = paper_slide(th, h_c, law=make_law(law, h_c),
                                                  label=f"study 7 {law}")
                s = _record(res, window, sec, theta=th, h_c=h_c, kind="open")
                cache.put(key, s)
                lib = key.rpartition("|lib ")[2]
            pts.append(dict(s, law=law, library=lib))
    return pts


def _periodic_points(cache, law, hcs, step):
    per = []
    for h_c in hcs:
        key = cache.key("periodic", 0, h_c, step,
                        describe_law(make_law(law, h_c, thickness=H_PERIODIC)))
        s, lib = _lookup(cache, key, any_library=True)
        if s is None:
            res, iface, sec = periodic_slide(law, h_c, travel=PERIODIC_TRAVEL, step=step)
            s = _record(res, (A, PERIODIC_TRAVEL), sec, theta=0, h_c=h_c, kind="periodic",
                        n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites,
                        lam_real=iface.supercell.lam)
            cache.put(key, s)
            lib = key.rpartition("|lib ")[2]
        per.append(dict(s, law=law, library=lib))
    return per


def _spot_check(cache, pts, step, law):
    """Recompute the cached slide SPOT of ``law`` with the current library."""
    th, h_c = SPOT
    old = next((p for p in pts if p["law"] == law and p["theta"] == th
                and p["h_c"] == h_c), None)
    if old is None:
        return None
    key = cache.key("spot", th, h_c, step, describe_law(make_law(law, h_c)),
                    describe_relaxation())
    s = cache.get(key)
    if s is None:
        # a fresh interface and law object: not the memoised slide of this process
        res, iface, sec = open_slide(41, 57, theta=math.radians(th), travel=4 * A,
                                     step=step, h_c=h_c, law=make_law(law, h_c),
                                     snapshot_every=0, label="study 7 spot check")
        s = _record(res, WINDOW, sec, theta=th, h_c=h_c, kind="spot")
        cache.put(key, s)
    diff = max(abs(s[q] - old[q]) / abs(old["mean"]) for q in ("mean", "std", "sigma_n"))
    return {"law": law, "theta": th, "h_c": h_c, "cached_library": old["library"],
            "library": key.rpartition("|lib ")[2], "new": s,
            "old": {q: old[q] for q in ("mean", "std", "sigma_n")}, "diff": diff}


def _inside(sig):
    sig = np.asarray(sig, dtype=float)
    return (sig >= EXP_RANGE[0]) & (sig <= EXP_RANGE[1])


def _sweep_rows(st, label, pp):
    """The two rows of one h_c sweep (one law, one theta or the periodic cell)."""
    pp = sorted(pp, key=lambda p: p["h_c"])
    sig = np.array([p["sigma_n"] for p in pp])
    tau = np.array([p["mean"] for p in pp])
    order = np.argsort(sig)
    rising = bool(np.all(np.diff(tau[order]) > 0))
    st.row(f"{label}: friction stress against σ̄_n over the h_c sweep",
           "paper/experiment: friction rises with normal stress (τ̄ increasing in "
           "σ̄_n)", f"σ̄_n = {sig.min() / 1e3:.2f} … {sig.max() / 1e3:.2f} kPa, "
           f"τ̄ = {tau[order][0] / 1e3:.2f} → {tau[order][-1] / 1e3:.2f} kPa, "
           f"{'monotonic' if rising else 'not monotonic'}", rising)
    inside = _inside(sig)
    st.row(f"{label}: σ̄_n within the experiments' range at every h_c",
           "paper/experiment: 4.7–25 kPa at every point (pass only if all are inside)",
           "; ".join(f"{p['h_c'] * 1e6:.0f} µm: {p['sigma_n'] / 1e3:.2f}"
                     + ("" if ok else " (outside)") for p, ok in zip(pp, inside))
           + f" kPa — {int(inside.sum())}/{len(pp)} inside", bool(inside.all()))


def run(quick: bool = False) -> Study:
    laws = " and ".join(describe_law(make_law(n, HCS[0]), vary=("h_c",))
                        for n in LAW_NAMES)
    st = Study("study_7", "θ × h_c table; friction stress vs normal stress (rod and "
               "bending laws)", law=laws)
    if quick:
        thetas, hcs, per_hcs, step = (0, 5), (4e-6, 12e-6), (), A / 25
        window = (A, 2 * A)
    else:
        thetas, hcs, per_hcs, step, window = THETAS, HCS, PERIODIC_HCS, STEP, WINDOW
    cache = Cache("study_7_partial")
    pts = []
    for law in LAW_NAMES:
        pts += _open_points(cache, law, thetas, hcs, step, window, quick)
    spots = [] if quick else [s for s in (_spot_check(cache, pts, step, n)
                                          for n in LAW_NAMES) if s is not None]
    per = []
    for law, law_hcs in PERIODIC_RUNS.items():
        per += _periodic_points(cache, law, [h for h in per_hcs if h in law_hcs], step)
    st.data.update(points=pts, periodic=per, step=step, window=window, laws=LAW_NAMES,
                   periodic_runs={n: sorted({p["h_c"] for p in per if p["law"] == n})
                                  for n in LAW_NAMES}, spots=spots, exp_range=EXP_RANGE)
    secs = sum(p["seconds"] for p in pts) + sum(p["seconds"] for p in per)
    st.data["slide_seconds"] = secs
    st.data["slide_seconds_by_law"] = {
        n: sum(p["seconds"] for p in pts + per if p["law"] == n) for n in LAW_NAMES}
    libs = {n: sorted({p["library"] for p in pts + per if p["law"] == n})
            for n in LAW_NAMES}
    st.data["libraries"] = libs
    st.notes.append(f"slides {secs:.0f} s in all (per-slide times from the run that "
                    "computed them); library commit that computed them: "
                    + "; ".join(f"{n}: {', '.join(v)}" for n, v in libs.items()))

    everything = pts + per
    unconv = sum(p["unconverged"] for p in everything)
    st.row(f"all increments converged ({len(everything)} slides)", "0 unconverged",
           f"{unconv}", unconv == 0)
    bad = [p for p in everything if p.get("finite") is False]
    st.row("τ(Y) and σ_n(Y) finite in every slide", "no NaN or inf",
           f"{len(bad)} slides with non-finite values", not bad)
    eq = max(p["equilibrium"] for p in everything)
    st.row("τ from the pair forces equals the force carried by the upper substrate "
           "(K u) at every increment", "max rel. diff ≤ 1e-3",
           f"{eq:.1e}", eq <= 1e-3)
    for spot in spots:
        st.row(f"reuse of the cached {spot['law']} slides (computed with library "
               f"{spot['cached_library']}): θ = {spot['theta']}°, h_c = "
               f"{spot['h_c'] * 1e6:.0f} µm recomputed with library {spot['library']}",
               f"τ̄, std and σ̄_n equal to {SPOT_TOL:.0e} of τ̄",
               f"max diff {spot['diff']:.1e} of τ̄ (τ̄ {spot['old']['mean'] / 1e3:.3f} → "
               f"{spot['new']['mean'] / 1e3:.3f} kPa, σ̄_n "
               f"{spot['old']['sigma_n'] / 1e3:.3f} → {spot['new']['sigma_n'] / 1e3:.3f} "
               f"kPa; {spot['new']['seconds']:.0f} s)", spot["diff"] <= SPOT_TOL)
    for law in LAW_NAMES:
        for th in thetas:
            pp = sorted((p for p in pts if p["law"] == law and p["theta"] == th),
                        key=lambda p: p["h_c"])
            st.row(f"{law} law, θ = {th}°: τ̄ / std / σ̄_n against h_c (paper's patch)",
                   "informational (the note's table)",
                   "; ".join(f"{p['h_c'] * 1e6:.0f} µm: {p['mean'] / 1e3:.2f} / "
                             f"{p['std'] / 1e3:.2f} / {p['sigma_n'] / 1e3:.2f}"
                             for p in pp) + " kPa", None)
    for law in LAW_NAMES:
        for th in thetas:
            pp = [p for p in pts if p["law"] == law and p["theta"] == th]
            if len(pp) >= 2:
                _sweep_rows(st, f"{law} law, θ = {th}°, paper's patch", pp)
        pp = sorted((p for p in per if p["law"] == law), key=lambda p: p["h_c"])
        if len(pp) >= 2 and len(pp) == len(per_hcs):
            _sweep_rows(st, f"{law} law, θ = 0°, periodic cell (no edges)", pp)
        elif pp:       # part of the sweep: no verdict on it
            st.row(f"{law} law, θ = 0°, periodic cell (no edges), h_c = "
                   + ", ".join(f"{p['h_c'] * 1e6:.0f}" for p in pp)
                   + " µm only (the other h_c not run: time)",
                   "informational: τ̄ / std / σ̄_n", "; ".join(
                       f"{p['h_c'] * 1e6:.0f} µm: {p['mean'] / 1e3:.2f} / "
                       f"{p['std'] / 1e3:.2f} / {p['sigma_n'] / 1e3:.2f} kPa ("
                       + ("inside" if _inside([p["sigma_n"]])[0] else "outside")
                       + f" 4.7–25 kPa; {p['seconds']:.0f} s)" for p in pp), None)
    _figure(st, pts, per, thetas)
    return st


def _figure(st, pts, per, thetas):
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    styles = {"bending": ("o-", "bending"), "rod": ("s--", "rod (default)")}
    ax = axes[0]
    ax.axvspan(EXP_RANGE[0] / 1e3, EXP_RANGE[1] / 1e3, color="0.9",
               label="experiments' σ_n range")
    for law in LAW_NAMES:
        mark, name = styles[law]
        for k, th in enumerate(thetas):
            pp = sorted((p for p in pts if p["law"] == law and p["theta"] == th),
                        key=lambda p: p["h_c"])
            ax.plot([p["sigma_n"] / 1e3 for p in pp], [p["mean"] / 1e3 for p in pp],
                    mark, color=f"C{k}", mfc="none" if law == "rod" else None, ms=4,
                    label=f"{name}, θ = {th}°")
            for p in pp:
                ax.annotate(f"{p['h_c'] * 1e6:.0f}", (p["sigma_n"] / 1e3,
                                                      p["mean"] / 1e3),
                            fontsize=6, xytext=(2, 2), textcoords="offset points")
        pp = sorted((p for p in per if p["law"] == law), key=lambda p: p["h_c"])
        if pp:
            ax.plot([p["sigma_n"] / 1e3 for p in pp], [p["mean"] / 1e3 for p in pp],
                    mark, color="k", mfc="none", lw=2, label=f"{name}, θ = 0°, periodic")
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("normal stress σ̄_n (kPa)  [labels: h_c in µm]")
    ax.set_ylabel("friction stress τ̄ (kPa)")
    ax = axes[1]
    ax.axhspan(EXP_RANGE[0] / 1e3, EXP_RANGE[1] / 1e3, color="0.9",
               label="experiments' σ_n range")
    for law in LAW_NAMES:
        mark, name = styles[law]
        for k, th in enumerate(thetas):
            pp = sorted((p for p in pts if p["law"] == law and p["theta"] == th),
                        key=lambda p: p["h_c"])
            ax.plot([p["h_c"] * 1e6 for p in pp], [p["sigma_n"] / 1e3 for p in pp],
                    mark, color=f"C{k}", mfc="none" if law == "rod" else None, ms=4,
                    label=f"{name}, θ = {th}°")
        pp = sorted((p for p in per if p["law"] == law), key=lambda p: p["h_c"])
        if pp:
            ax.plot([p["h_c"] * 1e6 for p in pp], [p["sigma_n"] / 1e3 for p in pp],
                    mark, color="k", mfc="none", lw=2, label=f"{name}, θ = 0°, periodic")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("h_c (µm)")
    ax.set_ylabel("mean normal stress σ̄_n (kPa)")
    fig.legend(*ax.get_legend_handles_labels(), loc="upper center", fontsize=7, ncol=4,
               bbox_to_anchor=(0.5, 0.0))
    st.figure(fig, "study7_friction_normal.png", "Friction stress against normal stress "
              "from the h_c sweep (left) and the normal stress against h_c (right), "
              "rod law (the default: open, dashed) and bending law (filled, solid); "
              "grey band: the experiments' normal-stress range, 4.7–25 kPa.")


def _cell(data, law, th, h):
    return next((q for q in data["points"] if q.get("law", "bending") == law
                 and q["theta"] == th and q["h_c"] == h), None)


def _grid(data, law, fmt):
    """A θ × h_c markdown table of ``fmt(point)`` for one law."""
    pts = [p for p in data["points"] if p.get("law", "bending") == law]
    hcs = sorted({p["h_c"] for p in pts})
    head = ("| θ | " + " | ".join(f"h_c = {h * 1e6:.0f} µm" for h in hcs) + " |\n|---|"
            + "---|" * len(hcs))
    rows = []
    for th in sorted({p["theta"] for p in pts}):
        cells = [(lambda p: "–" if p is None else fmt(p))(_cell(data, law, th, h))
                 for h in hcs]
        rows.append(f"| {th}° | " + " | ".join(cells) + " |")
    return head + "\n" + "\n".join(rows)


def table(data, law=DEFAULT) -> str:
    """The note's table for ``law``: τ̄, std/τ̄ and σ̄_n for every θ and h_c, with
    wall times."""
    return _grid(data, law, lambda p: f"{p['mean'] / 1e3:.2f} / "
                 f"{_ratio(p['std'] / p['mean'])} / {p['sigma_n'] / 1e3:.2f} "
                 f"({p['seconds']:.0f} s)")


def _ratio(r):
    """std/τ̄ with two decimals, three below 0.01."""
    return f"{r:.2f}" if r >= 0.01 else f"{r:.3f}"


def sigma_table(data, law=DEFAULT) -> str:
    """σ̄_n (kPa) for every θ and h_c; points outside 4.7–25 kPa in italics."""
    def fmt(p):
        v = f"{p['sigma_n'] / 1e3:.2f}"
        return v if _inside([p["sigma_n"]])[0] else f"*{v}*"
    return _grid(data, law, fmt)


def tau_table(data, law=DEFAULT) -> str:
    """τ̄ (kPa) for every θ and h_c."""
    return _grid(data, law, lambda p: f"{p['mean'] / 1e3:.2f}")


def interpret(data) -> str:
    laws = data.get("laws", ["bending"])
    w = data["window"]
    txt = (f"Paper's 41²/57² patch, Y ∈ [{w[0] / A:.0f}a, {w[1] / A:.0f}a], "
           f"ΔY = a/{round(A / data['step'])}, half-space substrates; the experiments' "
           "normal stress is 4.7–25 kPa.")
    for law in laws:
        pts = [p for p in data["points"] if p.get("law", "bending") == law]
        sig = np.array([p["sigma_n"] for p in pts])
        tau = np.array([p["mean"] for p in pts])
        n_in = int(_inside(sig).sum())
        txt += (f"\n\n**{law} law**{' (the default)' if law == DEFAULT else ''}. "
                "Mean normal stress σ̄_n (kPa; outside 4.7–25 kPa in italics):\n\n"
                + sigma_table(data, law) + "\n\nFriction stress τ̄ (kPa):\n\n"
                + tau_table(data, law) + "\n\nEach cell: τ̄ (kPa) / std/τ̄ / σ̄_n (kPa) "
                "(wall time of the slide):\n\n" + table(data, law) + "\n\n"
                f"Over the table σ̄_n spans {sig.min() / 1e3:.2f} … "
                f"{sig.max() / 1e3:.2f} kPa ({n_in} of {len(pts)} points inside "
                f"4.7–25 kPa) and τ̄ {tau.min() / 1e3:.2f} … {tau.max() / 1e3:.2f} kPa.")
        per = sorted((p for p in data.get("periodic", [])
                      if p.get("law", "bending") == law), key=lambda p: p["h_c"])
        if per:
            txt += (" θ = 0° periodic cell (" + f"{per[0]['n_top']} + "
                    f"{per[0]['n_bottom']} pillars, 1 mm layers, Y ∈ [a, "
                    f"{PERIODIC_TRAVEL / A:.1f}a]): "
                    + "; ".join(f"h_c = {p['h_c'] * 1e6:.0f} µm: τ̄ = "
                                f"{p['mean'] / 1e3:.2f} kPa, σ̄_n = "
                                f"{p['sigma_n'] / 1e3:.2f} kPa ({p['seconds']:.0f} s)"
                                for p in per) + ".")
            if len(per) < len({p["h_c"] for p in data["periodic"]}):
                txt += (" The other h_c of the periodic cell were not run with this law "
                        "(time).")
        elif data.get("periodic"):
            txt += " The θ = 0° periodic cells were not run with this law (time)."
    return txt
