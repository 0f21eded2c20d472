"""Study 8: the experiment itself -- a 4 x 4 mm bottom sample under a larger top.

The paper's experiment (Kaur et al., Langmuir 2026): a 4 x 4 mm bottom sample
(200 x 200 = 40,000 pillars at a = 20 um) slides under a larger top sample; the
friction stress is the mean shear stress over 1-3 mm of sliding, forces divided by
the 16 mm^2 sample area.  Here theta = 0, lambda = 1.006, h_c = 8 um, 1 mm PDMS
layers, FFT, the run file's solver: the built-in example ``experiment``
(fftpillar/examples/experiment.toml), with the default rod law.  Its inputs are
run folders under ``validation/runs/`` (not tracked), made from the repository's
root by::

    fftpillar run --example experiment -o validation/runs/experiment -q
    fftpillar run --example experiment-theta5 -o validation/runs/experiment-theta5 -q

(53.6 and 39.5 minutes, started side by side on 2 cores, with the rod law; 49 and
35 with the bending law; ``FFTPILLAR_EXPERIMENT_RUN``
names another folder for the first, and ``<that folder>-theta5`` is then used for
the second).  A third, optional folder, ``-dy10`` (made by ``fftpillar run
validation/cases/experiment-dy10.toml``), is the former beam-law check of a/5
against a/10 and a/100 on the experiment itself; its rows appear only when its law
is the law of the experiment run (with the bending law that check is study 12;
with the rod law it has not been made).
Every run read states its law (``contact.law`` of its ``summary.json``, or of its
run file) in the study's data and rows.  This study does not run those slides; it
reads the output folders, finished or not: ``summary.json`` when the run has ended, otherwise
``curve.csv`` and the snapshots of the run in progress (it then says so). Reported:
friction stress and std of tau over the 1-3 mm window (or what exists of it), mean
normal stress, wall time and seconds per increment, convergence counts, a tau(Y)
figure and a moire map. When the experiment's folder does not exist (a fresh clone),
the rows of the experiment run are taken from the committed results
(``validation/results/study_8.json``) and the report says so.

It also runs (and caches in ``results/study_8_dy.json``, keyed by the law) a step
study on a scaled copy of the experiment (a 1 x 1 mm, 50 x 50 bottom sample under a
top patch that covers it for the whole slide, same theta, lambda and 1 mm layers,
the default law, its bases on the 1 mm layers), slid 0.3 mm at dY = a/100, a/50, a/20, a/10, a/5, a/4, a/2,
friction stress and std over 0.1-0.3 mm.  (The experiment's own step is measured by
study 12, restarted from the experiment's snapshots.)  And it checks that the top patch of the
example covers the bottom sample for the whole 3 mm travel.

Usage (besides ``run_all.py --only 8``)::

    python validation/study_8_experiment.py [--quick] [--dy-only]
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

import fftpillar as fp
from fftpillar import config
from fftpillar import io as fio

import common
from common import A, H_C, H_P, LAM, R, Study, Timer, log, material, plt

RUN_DIR = Path(os.environ.get("FFTPILLAR_EXPERIMENT_RUN",
                              str(common.HERE / "runs" / "experiment")))
WINDOW = (1e-3, 3e-3)            # m, the experiments' averaging window [paper]
H_LAYER = 1e-3                   # m, sample thickness [paper: ~1 mm]

# step study: scaled experiment
DY_BOTTOM = 50                   # 1 mm sample
DY_TRAVEL = 0.3e-3               # m
DY_WINDOW = (0.1e-3, 0.3e-3)     # m
DY_DIVISORS = (100, 50, 20, 10, 5, 4, 2)
DY_TOL = 0.02                    # friction stress within 2 % of a/100


# ------------------------------------------------------------------ geometry
def bottom_extent(n, a=A):
    """(min, max) site coordinate of an n-site bottom patch side, m (centre site at 0)."""
    m0 = (n - 1) // 2
    return -m0 * a, (n - 1 - m0) * a


def covering_top(n_bottom, travel, *, margin=2.0, a=A, lam=LAM):
    """Smallest top patch (n_across, n_along) and offset that covers an n x n bottom
    sample, with ``margin`` spacings to spare, for drive Y in [0, travel] along +y.

    The centre top site sits at a bottom cell centre, (a/2, a/2 - j a), as in the
    default registry.  Returns ``(shape, offset)``.
    """
    a_t = lam * a
    lo, hi = bottom_extent(n_bottom, a)
    best = None
    for n in range(n_bottom, 3 * n_bottom + int(travel / a_t) + 10):
        m = (n - 1) // 2
        ok = [j for j in range(-2 * n, 2 * n)
              if (a / 2 - j * a) + (n - 1 - m) * a_t >= hi + margin * a
              and (a / 2 - j * a) - m * a_t + travel <= lo - margin * a]
        if ok:
            best = (n, ok[len(ok) // 2])
            break
    n_along, j = best
    n_across = next(n for n in range(n_bottom, 2 * n_bottom + 10)
                    if a / 2 - ((n - 1) // 2) * a_t <= lo - margin * a
                    and a / 2 + (n - 1 - (n - 1) // 2) * a_t >= hi + margin * a)
    return (n_across, n_along), (a / 2, a / 2 - j * a)


def coverage(iface, drive_values):
    """How well the top patch covers the bottom one over a slide (open interfaces).

    Returns the smallest margin, in bottom spacings, by which the top patch's
    bounding box (its extreme sites, at every drive value) exceeds the bottom
    patch's on each side: ``{"x_min", "x_max", "y_min", "y_max"}`` (negative: part
    of the bottom is uncovered at some Y), and the drive at the worst y margin.
    Valid for theta = 0 (axis-aligned lattices), where the bounding boxes are the
    patches.
    """
    a = iface.bottom.spacing
    xb = iface.bottom.positions
    xt = iface.top.positions
    e = np.asarray(iface.direction, float)
    out = {"x_min": np.inf, "x_max": np.inf, "y_min": np.inf, "y_max": np.inf}
    for y in drive_values:
        p = xt + y * e
        out["x_min"] = min(out["x_min"], (xb[:, 0].min() - p[:, 0].min()) / a)
        out["x_max"] = min(out["x_max"], (p[:, 0].max() - xb[:, 0].max()) / a)
        out["y_min"] = min(out["y_min"], (xb[:, 1].min() - p[:, 1].min()) / a)
        out["y_max"] = min(out["y_max"], (p[:, 1].max() - xb[:, 1].max()) / a)
    return {k: float(v) for k, v in out.items()}


def scaled_interface():
    shape, offset = covering_top(DY_BOTTOM, DY_TRAVEL)
    return fp.Interface.open(shape, (DY_BOTTOM, DY_BOTTOM), A, radius=R, height=H_P,
                             theta=0.0, lam=LAM, offset=offset)


def _key(y):
    """Drive value -> integer key (0.1 nm), to match drive values of two curves."""
    return int(round(float(y) * 1e10))


def _lookup(drive, values):
    return {_key(y): float(v) for y, v in zip(drive, values)}


# ---------------------------------------------------------------- step study
def dy_study(quick=False):
    """Friction stress and std vs dY on the scaled experiment (cached per dY)."""
    divisors = (20, 10, 5) if quick else DY_DIVISORS
    travel = 0.1e-3 if quick else DY_TRAVEL
    window = (0.05e-3, 0.1e-3) if quick else DY_WINDOW
    cache = common.RESULTS / "study_8_dy.json"
    done = json.loads(cache.read_text()) if cache.exists() else {}
    iface = scaled_interface()
    cov = coverage(iface, [0.0, travel])
    law = common.default_law(H_C, thickness=H_LAYER)
    out = []
    for d in divisors:
        # entries without a law in the key are the former beam-law study
        key = f"{DY_BOTTOM}|{travel}|{d}|{common.describe_law(law)}"
        if key in done:
            out.append(done[key])
            continue
        step = A / d
        with Timer() as t:
            res = fp.slide(iface, law, material(thickness=H_LAYER),
                           fp.Drive(travel=travel, step=step), mode="fft")
        sel = (res.drive >= window[0] - 1e-12) & (res.drive <= window[1] + 1e-12)
        tau = res.shear_stress[sel]
        rec = dict(divisor=d, step=step, travel=travel, window=list(window),
                   law=common.describe_law(law),
                   n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites,
                   increments=int(len(res.drive) - 1), mean=float(tau.mean()),
                   std=float(tau.std()), sigma_n=float(res.normal_stress[sel].mean()),
                   seconds=t.seconds,
                   iterations_per_increment=float(res.iterations[1:].mean()),
                   unconverged=int((~res.converged).sum()),
                   drive=res.drive.tolist(), tau=res.shear_stress.tolist())
        log(f"study 8 dY = a/{d}: {rec['increments']} increments, {t.seconds:.0f} s, "
            f"tau = {rec['mean']:.1f} +- {rec['std']:.1f} Pa")
        done[key] = rec
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_text(json.dumps(common._jsonable(done)))
        out.append(rec)
    return out, iface, cov


# ------------------------------------------- step check on the experiment itself
# fftpillar run --example experiment-theta5 -o <RUN_DIR>-theta5
RUN5_DIR = Path(os.environ.get("FFTPILLAR_EXPERIMENT_THETA5", str(RUN_DIR) + "-theta5"))
DY10_DIR = Path(os.environ.get("FFTPILLAR_EXPERIMENT_DY10", str(RUN_DIR) + "-dy10"))
FINE_PERIODS = 2  # periods a_t of the a/100 continuation


def experiment_fine_check(outdir=DY10_DIR):
    """Continue the experiment's dY = a/10 run (``experiment-dy10``: the same case at
    a/10, stopped at Y = 0.3 mm) at dY = a/100 for two top spacings a_t; cached in
    ``results/study_8_dy_experiment.json``.  Its mean over the second period is
    compared with the a/10 and a/5 curves over the same drive window."""
    cache = common.RESULTS / "study_8_dy_experiment.json"
    if cache.exists():
        return json.loads(cache.read_text())
    outdir = Path(outdir)
    if not (outdir / "run.toml").exists():
        return None
    ck = fio.read_checkpoint(outdir)
    spec = config.load(outdir / "run.toml")
    iface = spec.interface()
    model = spec.model(iface)
    y0 = float(ck.curve["drive"][-1])
    a_t = iface.top.spacing
    step = A / 100
    travel = round(FINE_PERIODS * a_t / step) * step
    state = fp.State(0, ck.u, ck.v, ck.f_top, ck.f_bottom)
    rows = []
    with Timer() as t:
        for inc in fp.islide(model, fp.Drive(travel=travel, step=step, start=y0),
                             spec.relaxation, state=state):
            rows.append((inc.drive, inc.shear_stress, inc.normal_stress, inc.iterations,
                         bool(inc.converged), inc.seconds))
    arr = np.array(rows, dtype=float)
    out = dict(law=run_law(None, spec), start=y0, step=step, travel=travel, a_t=a_t,
               seconds=t.seconds,
               drive=arr[:, 0].tolist(), tau=arr[:, 1].tolist(),
               sigma_n=arr[:, 2].tolist(), iterations=arr[:, 3].tolist(),
               converged=arr[:, 4].astype(bool).tolist(),
               seconds_per_increment=float(arr[:, 5].mean()))
    log(f"study 8 a/100 continuation: {len(rows)} increments, {t.seconds:.0f} s")
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(common._jsonable(out)))
    return out


def _period_mean(drive, tau, lo, hi):
    """Trapezoidal mean of tau over [lo, hi] (end values interpolated): insensitive to
    whether a window of one period holds n or n + 1 samples."""
    y, t = np.asarray(drive), np.asarray(tau)
    m = (y > lo) & (y < hi)
    yy = np.r_[lo, y[m], hi]
    tt = np.r_[np.interp(lo, y, t), t[m], np.interp(hi, y, t)]
    return float(np.trapezoid(tt, yy) / (hi - lo))


def _window_mean(drive, tau, lo, hi):
    drive, tau = np.asarray(drive), np.asarray(tau)
    sel = (drive >= lo - 1e-12) & (drive < hi - 1e-12)
    return (float(tau[sel].mean()), int(sel.sum())) if sel.any() else (float("nan"), 0)


# ------------------------------------------------------------ the run folder
def _committed_results():
    """The study's results as last saved (``results/study_8.json``), or None."""
    path = common.RESULTS / "study_8.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def read_run(outdir=RUN_DIR):
    """What exists of the experiment run: curve, summary (or None), snapshots."""
    outdir = Path(outdir)
    if not (outdir / "curve.csv").exists():
        return None
    curve = fio.read_curve(outdir / "curve.csv")
    summary = None
    if (outdir / "summary.json").exists():
        try:
            summary = fio.read_summary(outdir)
        except Exception:  # noqa: BLE001 - a summary being rewritten
            summary = None
    spec = config.load(outdir / "run.toml")
    return dict(outdir=outdir, curve=curve, summary=summary, spec=spec,
                law=run_law(summary, spec), mtime=(outdir / "curve.csv").stat().st_mtime)


def run_law(summary, spec) -> str:
    """The law a run used: ``contact.law`` and ``h_c`` of its summary.json (of its run
    file while it is in progress)."""
    c = (summary or {}).get("contact") or {}
    name = c.get("law") or spec.data.get("contact", {}).get("law", "beam")
    h_c = c.get("h_c", spec.law.h_c)
    return f"{name} (h_c = {h_c * 1e6:.3g} µm)"


def _snapshot(run, target):
    """(index, drive, relative_shear, u, v) of the stored snapshot nearest ``target``."""
    outdir = run["outdir"]
    if (outdir / "fields.npz").exists():
        f = fio.read_fields(outdir / "fields.npz")
        k = int(np.argmin(np.abs(np.asarray(f["snapshot_drive"]) - target)))
        return (int(f["snapshot_index"][k]), float(f["snapshot_drive"][k]),
                np.asarray(f["relative_shear"][k]), np.asarray(f["u"][k]),
                np.asarray(f["v"][k]))
    snaps = fio.read_snapshots(outdir)
    if not snaps:
        return None
    idx = min(snaps, key=lambda i: abs(snaps[i]["drive"] - target))
    s = snaps[idx]
    return idx, float(s["drive"]), np.asarray(s["relative_shear"]), np.asarray(s["u"]), \
        np.asarray(s["v"])


def _moire_figure(st, iface, snap, name):
    from fftpillar import plot as fplot
    idx, y, rel, u, v = snap
    x_top = iface.top.positions + y * np.asarray(iface.direction) + u
    x_bot = iface.bottom.positions + v
    lo = x_bot.min(axis=0) - 3 * A
    hi = x_bot.max(axis=0) + 3 * A
    # one pixel per pillar (discs of radius R at 200 pillars across would alias)
    pixel = iface.bottom.spacing
    extent = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
    img = fplot.rasterize(x_bot, np.full(len(x_bot), -1.0), pixel=pixel,
                          radius=0.4 * pixel, extent=extent)
    over = ((x_top[:, 0] >= lo[0]) & (x_top[:, 0] <= hi[0]) & (x_top[:, 1] >= lo[1])
            & (x_top[:, 1] <= hi[1]) & (rel > 0))
    img = fplot.rasterize(x_top[over], rel[over], pixel=pixel, radius=0.4 * pixel,
                          extent=extent, image=img)
    vmax = max(float(rel.max(initial=0.0)), 1e-300)
    rgba = fplot.MOIRE_CMAP(np.clip(np.nan_to_num(img, nan=0.0) / vmax, 0, 1))
    rgba[img == -1.0] = (0.85, 0.85, 0.85, 1.0)
    rgba[np.isnan(img)] = (1, 1, 1, 1)
    fig, ax = plt.subplots(figsize=(6.2, 5.4))
    ax.imshow(rgba, origin="lower", extent=[e * 1e3 for e in extent],
              interpolation="nearest")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    cb = fig.colorbar(ScalarMappable(norm=Normalize(0, vmax * 1e6),
                                     cmap=fplot.MOIRE_CMAP), ax=ax)
    cb.set_label("relative shear displacement (µm)")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"experiment, θ = 0, λ = 1.006: increment {idx}, Y = {y * 1e3:.3f} mm",
                 fontsize=9)
    st.figure(fig, name, dpi=150, caption=f"Moiré map over the 4 × 4 mm bottom sample at Y = "
              f"{y * 1e3:.3f} mm (top pillars over the sample coloured by their relative "
              "shear displacement to their partner, black = largest along e_s, light red = "
              "less; one pixel per pillar; grey: cells with no contacting top pillar).")


# -------------------------------------------------------------------- study
def run(quick: bool = False) -> Study:
    st = Study("study_8", "The experiment: 4 × 4 mm sample, 3 mm slide")
    laws = {}

    # 1. coverage of the example's geometry
    spec = config.load(config.example_path("experiment"))
    iface = spec.interface()
    ys = spec.drive.values(iface.bottom.spacing)
    cov = coverage(iface, ys[:: max(1, len(ys) // 200)].tolist() + [float(ys[-1])])
    st.data["coverage"] = cov
    st.data["example"] = dict(top=iface.top.n_sites, bottom=iface.bottom.n_sites,
                              area=iface.area, top_shape=spec.geometry.top_shape,
                              offset=spec.geometry.offset, step=spec.drive.step,
                              travel=spec.drive.travel,
                              thickness=spec.material.thickness)
    st.row("example 'experiment': the top patch covers the bottom sample for all Y in "
           "[0, 3 mm]", "every margin ≥ 2 a (top sites beyond the bottom's extreme sites)",
           ", ".join(f"{k} {v:.2f} a" for k, v in cov.items()),
           min(cov.values()) >= 2.0 - 1e-9)
    st.row("normalising area", "16 mm² (the bottom sample)", f"{iface.area * 1e6:.3f} mm²",
           abs(iface.area - 16e-6) < 1e-9)

    # 2. step study
    with Timer() as t_dy:
        recs, sc_iface, sc_cov = dy_study(quick)
    st.notes.append(f"step study {t_dy.seconds:.0f} s (cached per step in "
                    "results/study_8_dy.json)")
    ref = min(recs, key=lambda r: r["step"])
    dy_law = ref.get("law", "BeamLaw (not recorded: the former study)")
    laws["scaled step study"] = dy_law
    # with a law that releases abruptly the equilibrium at Y may depend on the path
    continuous = dy_law.startswith("BeamLaw")
    st.data["dy_case"] = dict(top=sc_iface.top.n_sites, bottom=sc_iface.bottom.n_sites,
                              coverage=sc_cov, law=dy_law)
    lut = _lookup(ref["drive"], ref["tau"])
    ex_div = round(A / spec.drive.step)          # the example's step, a / ex_div
    path_max = 0.0
    for r in recs:
        if r is ref:
            continue
        dm = r["mean"] / ref["mean"] - 1
        ds = r["std"] / ref["std"] - 1 if ref["std"] else float("nan")
        # split the difference: path (tau at the same Y values) and sampling (the
        # a/100 curve read at this step's Y values only)
        y, t = np.asarray(r["drive"]), np.asarray(r["tau"])
        w = (y >= r["window"][0] - 1e-12) & (y <= r["window"][1] + 1e-12)
        t_ref = np.array([lut.get(_key(v), np.nan) for v in y])
        path = float(np.nanmax(np.abs(t - t_ref)))
        path_max = max(path_max, path)
        samp = float(np.nanmean(t_ref[w]) / ref["mean"] - 1)
        r.update(path_max_abs=path, sampling_error=samp)
        st.row(f"scaled experiment ({r['n_top']} over {r['n_bottom']}, 1 mm sample, "
               f"Y ∈ {r['window'][0] * 1e3:.1f}–{r['window'][1] * 1e3:.1f} mm): "
               f"dY = a/{r['divisor']} vs a/{ref['divisor']}",
               f"friction stress within {100 * DY_TOL:.0f} % (std informational)"
               + ("" if r["divisor"] >= ex_div else
                  f"; informational: coarser than the example's a/{ex_div}")
               + ("; the experiment's own step: study 12" if r["divisor"] == ex_div
                  else ""),
               f"mean {100 * dm:+.2f} % (of which sampling {100 * samp:+.2f} %; τ at the "
               f"same Y differs by ≤ {path:.3f} Pa), std {100 * ds:+.1f} % "
               f"({r['mean']:.1f} vs {ref['mean']:.1f} Pa; "
               f"{r['iterations_per_increment']:.0f} it/inc, {r['unconverged']} "
               "unconverged)", abs(dm) <= DY_TOL if r["divisor"] >= ex_div else None)
    st.data["dy"] = [{k: v for k, v in r.items() if k not in ("drive", "tau")}
                     for r in recs]
    st.data["dy_path_max_abs"] = path_max
    st.row("scaled experiment: equilibrium independent of the path (every step vs "
           "a/100 at the drive values they share)",
           "|Δτ| ≤ 0.1 Pa (solver tolerance level)" if continuous else
           "informational: the default law releases abruptly, so the equilibrium at Y "
           "may depend on the step", f"max |Δτ| = {path_max:.3f} Pa",
           path_max <= 0.1 if continuous else None)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for r in sorted(recs, key=lambda r: r["step"]):
        ax.plot(np.asarray(r["drive"]) * 1e3, np.asarray(r["tau"]) / 1e3, lw=0.8,
                label=f"ΔY = a/{r['divisor']}: {r['mean'] / 1e3:.2f} ± "
                      f"{r['std'] / 1e3:.2f} kPa")
    ax.axvspan(*(np.asarray(ref["window"]) * 1e3), color="0.9", zorder=-1)
    ax.set_xlabel("drive Y (mm)")
    ax.set_ylabel("shear stress τ (kPa)")
    ax.legend(fontsize=7)
    ax.set_title(f"scaled experiment: {ref['n_top']} top over {ref['n_bottom']} bottom "
                 f"pillars, θ = 0, λ = 1.006, 1 mm layers, {dy_law.split('(')[0]}",
                 fontsize=9)
    st.figure(fig, "study8_dy.png", "Step study: τ(Y) of the scaled experiment (1 × 1 mm "
              "sample) at several drive increments; grey: the averaging window.")

    # 3. the run folder
    run_ = read_run()
    if run_ is None:
        prev = _committed_results()
        if prev is not None and prev.get("data", {}).get("run"):
            # a fresh clone: the experiment's rows as committed, said so
            n_now = len(st.rows)
            for r in prev["rows"][n_now:]:
                st.rows.append(common.Row(**r))
            for k in ("run", "run_theta5"):
                if k in prev["data"]:
                    st.data[k] = prev["data"][k]
            laws = {**prev["data"].get("laws", {"experiment run": "not recorded "
                                                "(the former beam-law run)"}), **laws}
            _record_laws(st, laws)
            st.figures += [tuple(f) for f in prev["figures"]
                           if tuple(f) not in st.figures]
            st.notes.append("experiment run folder not found: its rows are the "
                            "committed results (validation/results/study_8.json); "
                            "rerun them with `fftpillar run --example experiment -o "
                            "validation/runs/experiment` (and the other command "
                            "of the study's docstring)")
            return st
        st.row("experiment run", "output folder validation/runs/experiment (made by "
               "`fftpillar run --example experiment -o validation/runs/experiment`)",
               "not found (not started)", None)
        st.data["run"] = None
        _record_laws(st, laws)
        return st
    c, sm = run_["curve"], run_["summary"]
    laws["experiment run"] = run_["law"]
    n_done = len(c["drive"]) - 1
    n_plan = len(run_["spec"].drive.values(A)) - 1
    finished = sm is not None and sm.get("status") == "complete"
    status = sm.get("status") if sm is not None else "in progress"
    y_max = float(c["drive"][-1])
    secs = None
    if sm is not None and "timings" in sm:
        secs = sm["timings"].get("wall_seconds")
    sel = (c["drive"] >= WINDOW[0] - 1e-12) & (c["drive"] <= WINDOW[1] + 1e-12)
    rd = dict(law=run_["law"], status=status, finished=finished, increments_done=n_done,
              increments_planned=n_plan, drive_reached=y_max,
              unconverged=int(np.sum(~np.asarray(c["converged"], bool))),
              iterations_per_increment=float(np.mean(c["iterations"][1:]))
              if n_done else None, wall_seconds=secs, summary=sm)
    if secs is None:
        # run in progress: wall time since run.toml was written, to the last curve line
        t_start = (run_["outdir"] / "run.toml").stat().st_mtime
        rd["wall_seconds_so_far"] = run_["mtime"] - t_start
        secs_used = rd["wall_seconds_so_far"]
    else:
        secs_used = secs
    rd["seconds_per_increment"] = secs_used / n_done if n_done else None
    try:  # relaxation seconds of every increment, from the checkpoint
        ck = fio.read_checkpoint(run_["outdir"])
        rs = np.asarray(ck.curve["seconds"], float)[1:]
        if rs.size:
            rd["relax_seconds_per_increment"] = float(rs.mean())
            rd["checkpoint_index"] = int(ck.index)
    except ValueError:
        pass
    if rd["seconds_per_increment"]:
        rd["extrapolated_wall_seconds"] = rd["seconds_per_increment"] * n_plan
    if sel.any():
        rd["window_reached"] = [float(c["drive"][sel][0]), float(c["drive"][sel][-1])]
        rd["friction_stress"] = float(np.mean(c["shear_stress"][sel]))
        rd["tau_std"] = float(np.std(c["shear_stress"][sel]))
        rd["normal_stress"] = float(np.mean(c["normal_stress"][sel]))
    late = c["drive"] >= 0.1e-3
    if late.any():
        rd["tau_after_0.1mm"] = [float(np.mean(c["shear_stress"][late])),
                                 float(np.std(c["shear_stress"][late]))]
    # step checks on the experiment itself
    dy10 = read_run(DY10_DIR)
    if dy10 is not None and dy10["law"] != run_["law"]:
        st.notes.append(f"{DY10_DIR.name}: its law ({dy10['law']}) is not the "
                        f"experiment run's ({run_['law']}); not compared")
        dy10 = None
    if dy10 is not None:
        c10 = dy10["curve"]
        lo, hi = 0.1e-3, min(0.3e-3, float(c10["drive"][-1]), y_max)
        if hi > lo:
            m10, n10 = _window_mean(c10["drive"], c10["shear_stress"], lo, hi + 1e-9)
            m5, n5 = _window_mean(c["drive"], c["shear_stress"], lo, hi + 1e-9)
            l10 = _lookup(c10["drive"], c10["shear_stress"])
            same = [(t, l10[_key(y)]) for y, t in zip(c["drive"], c["shear_stress"])
                    if _key(y) in l10]
            dmax = max(abs(p - q) for p, q in same) if same else float("nan")
            rd["experiment_a10_vs_a5"] = dict(window=[lo, hi], a10=m10, a5=m5, n10=n10,
                                              n5=n5, shared=len(same), path_max_abs=dmax)
            st.row("experiment: equilibrium independent of the path (a/5 vs a/10 at the "
                   f"{len(same)} drive values they share, 0–{hi * 1e3:.1f} mm)",
                   "|Δτ| ≤ 0.1 Pa", f"max |Δτ| = {dmax:.3f} Pa", dmax <= 0.1)
            st.row(f"experiment: ΔY = a/5 vs a/10 over Y = {lo * 1e3:.1f}–{hi * 1e3:.1f} mm",
                   f"friction stress within {100 * DY_TOL:.0f} %",
                   f"{m5:.1f} vs {m10:.1f} Pa ({100 * (m5 / m10 - 1):+.2f} %)",
                   abs(m5 / m10 - 1) <= DY_TOL)
    fine = experiment_fine_check() if (common.RESULTS / "study_8_dy_experiment.json"
                                       ).exists() or not quick else None
    if fine is not None and fine.get("law", "beam (h_c = 8 µm)") != run_["law"]:
        # the cached continuation was made from the former beam-law run
        st.notes.append(f"the a/100 continuation in results/study_8_dy_experiment.json "
                        f"was made with {fine.get('law', 'the beam law')}, not the "
                        f"experiment run's {run_['law']}: not used (study 12 measures the "
                        "step of the bending-law experiment, not of the rod-law one)")
        fine = None
    if fine is not None:
        a_t = fine["a_t"]
        lo, hi = fine["start"] + a_t, fine["start"] + 2 * a_t
        m100, n100 = _window_mean(fine["drive"], fine["tau"], lo, hi)
        cmp = {"a/100": (m100, n100)}
        if dy10 is not None:
            cmp["a/10"] = _window_mean(dy10["curve"]["drive"],
                                       dy10["curve"]["shear_stress"], lo, hi)
        cmp["a/5"] = _window_mean(c["drive"], c["shear_stress"], lo, hi)
        lw = (0.1e-3, y_max)
        cmp["a/5, Y >= 0.1 mm"] = _window_mean(c["drive"], c["shear_stress"], *lw)
        rd["experiment_fine"] = dict(window=[lo, hi], means={k: v[0] for k, v in cmp.items()},
                                     samples={k: v[1] for k, v in cmp.items()},
                                     seconds=fine["seconds"],
                                     unconverged=int(np.sum(~np.asarray(fine["converged"]))))
        # periodicity (period a_t) and the sampling error of the coarse window mean
        y1, t1 = np.asarray(fine["drive"]), np.asarray(fine["tau"])
        m_p1 = _period_mean(y1, t1, fine["start"], fine["start"] + a_t)
        m_p2 = _period_mean(y1, t1, lo, hi)
        rd["experiment_fine"]["period_means"] = [m_p1, m_p2]
        rd["experiment_fine"]["period_means_plain"] = [
            _window_mean(y1, t1, fine["start"], fine["start"] + a_t)[0], m100]
        wsel = (c["drive"] >= WINDOW[0] - 1e-12) & (c["drive"] <= WINDOW[1] + 1e-12)
        ys5 = c["drive"][wsel] if wsel.any() else c["drive"][c["drive"] >= 0.1e-3]
        ref_y = np.arange(WINDOW[0], WINDOW[1] + 1e-12, spec.drive.step)
        est = {}
        for name, yv in (("run so far", ys5), ("full 1-3 mm window", ref_y)):
            if len(yv):
                ph = np.mod(yv - lo, a_t)
                est[name] = float(np.mean(np.interp(ph + lo, y1, t1)) / m_p2 - 1)
        rd["experiment_fine"]["a5_sampling_error"] = est
        st.row("experiment: τ(Y) periodic with period a_t = λa (two successive periods "
               "of the a/100 continuation, trapezoidal means)", "period means within 0.1 %",
               f"{m_p1:.2f} vs {m_p2:.2f} Pa ({100 * (m_p1 / m_p2 - 1):+.3f} %; plain sample "
               f"means {rd['experiment_fine']['period_means_plain'][0]:.1f} vs "
               f"{m100:.1f} Pa, 100 vs 101 samples)", abs(m_p1 / m_p2 - 1) <= 0.001)
        rd["experiment_period_friction_stress"] = m_p2
        st.row("experiment: friction stress from one period a_t at a/100 (τ periodic, "
               "equilibrium path-independent: the 1–3 mm mean must approach it)",
               "informational", f"{m_p2:.1f} Pa", None)
        st.row("experiment: sampling error of the a/5 window mean (the a/100 period "
               "read at the a/5 drive values, folded into one period)",
               f"full 1–3 mm window within {100 * DY_TOL:.0f} % (the run's window so far: "
               "informational)", "; ".join(
                   f"{k}: {100 * v:+.2f} %" for k, v in est.items()),
               abs(est.get("full 1-3 mm window", 0.0)) <= DY_TOL)
        st.row(f"experiment: a/100 continued from the a/10 state at "
               f"{fine['start'] * 1e3:.2f} mm; mean over one period a_t "
               f"({lo * 1e3:.4f}–{hi * 1e3:.4f} mm)",
               f"the a/5 run's mean over Y ≥ 0.1 mm within {100 * DY_TOL:.0f} % (means "
               "over the one period are informational: 5 or 10 samples are a coarse "
               "quadrature)",
               f"trapezoidal a/100 mean {m_p2:.1f} Pa; sample means: " + "; ".join(
                   f"{k}: {v[0]:.1f} Pa ({100 * (v[0] / m_p2 - 1):+.2f} %, {v[1]} samples)"
                   for k, v in cmp.items()),
               abs(cmp["a/5, Y >= 0.1 mm"][0] / m_p2 - 1) <= DY_TOL)
    st.data["run"] = {k: v for k, v in rd.items() if k != "summary"}
    st.data["run"]["summary_friction_stress"] = None if sm is None else sm.get(
        "friction_stress")
    what = ("finished" if finished else f"NOT finished ({status}): {n_done}/{n_plan} "
            f"increments, Y = {y_max * 1e3:.3f} mm of 3 mm") + f"; law {run_['law']}"
    dy_text = f"a/{A / run_['spec'].drive.step:.0f}"
    st.row(f"experiment run ({run_['spec'].geometry.bottom_shape[0]} × "
           f"{run_['spec'].geometry.bottom_shape[1]} under "
           f"{run_['spec'].geometry.top_shape[0]} × {run_['spec'].geometry.top_shape[1]}, "
           f"ΔY = {dy_text}, {n_plan} increments)",
           "complete", what, None)
    st.row("all recorded increments converged", "0 unconverged",
           f"{rd['unconverged']} unconverged of {n_done + 1}", rd["unconverged"] == 0)
    st.row("wall time and cost", "about an hour for 3 mm (goal)",
           (f"{secs_used / 60:.1f} min measured" + ("" if finished else " so far"))
           + (f", {rd['seconds_per_increment']:.2f} s/increment, "
              f"{rd['iterations_per_increment']:.1f} iterations/increment"
              + (f" (relaxation alone {rd['relax_seconds_per_increment']:.2f} s)"
                 if rd.get("relax_seconds_per_increment") else "")
              + ("" if finished else f"; 3 mm extrapolated: "
                 f"{rd['extrapolated_wall_seconds'] / 60:.0f} min")
              if n_done else ""), None)
    if sel.any():
        full = finished and rd["window_reached"][1] >= WINDOW[1] - 1e-9
        st.row("friction stress over 1–3 mm (τ̄ ± std, mean normal stress)",
               "the experiments' definition" + ("" if full else
                                                 " — window only partly reached"),
               f"{rd['friction_stress']:.1f} ± {rd['tau_std']:.1f} Pa, σ_n = "
               f"{rd['normal_stress']:.1f} Pa over Y = {rd['window_reached'][0] * 1e3:.2f}"
               f"–{rd['window_reached'][1] * 1e3:.2f} mm", None)
    elif late.any():
        st.row("friction stress over 1–3 mm", "the experiments' definition",
               f"window not reached; τ over Y ≥ 0.1 mm so far: "
               f"{rd['tau_after_0.1mm'][0]:.1f} ± {rd['tau_after_0.1mm'][1]:.1f} Pa", None)

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 3.8),
                                  gridspec_kw=dict(width_ratios=[2.2, 1]))
    ax.plot(c["drive"] * 1e3, c["shear_stress"], lw=0.5, label="τ")
    ax.plot(c["drive"] * 1e3, c["normal_stress"], lw=0.5, label="σ_n")
    ax.axvspan(WINDOW[0] * 1e3, WINDOW[1] * 1e3, color="0.92", zorder=-1)
    ax.set_xlim(0, 3)
    ax.set_xlabel("drive Y (mm)")
    ax.set_ylabel("stress (Pa)")
    ax.legend(fontsize=8, loc="center right")
    ax.set_title(f"experiment: 4 × 4 mm sample, θ = 0, λ = 1.006, ΔY = {dy_text}"
                 + ("" if finished else f" (in progress: {y_max * 1e3:.2f} mm)"),
                 fontsize=9)
    a_t = run_["spec"].interface().top.spacing
    ph = np.mod(c["drive"], a_t) * 1e6
    ax2.plot(ph, c["shear_stress"], ".", ms=2, color="C0", label=f"run ({dy_text}), folded")
    if fine is not None:
        yf, tf = np.asarray(fine["drive"]), np.asarray(fine["tau"])
        o = np.argsort(np.mod(yf, a_t))
        ax2.plot(np.mod(yf, a_t)[o] * 1e6, tf[o], "-", lw=0.8, color="k",
                 label="a/100 continuation")
    ax2.set_xlabel(f"Y mod a_t (µm), a_t = {a_t * 1e6:.2f} µm")
    ax2.set_ylabel("τ (Pa)")
    ax2.legend(fontsize=7)
    ax2.set_title("τ folded into one period", fontsize=9)
    st.figure(fig, "study8_tau.png", "Left: shear and normal stress of the experiment-"
              "scale slide against the drive (grey: the experiments' 1–3 mm window"
              + (")" if finished else f"; the run had reached {y_max * 1e3:.2f} mm)")
              + f"; the slow beating is the {dy_text} sampling of a curve of period "
              "a_t. Right: the same samples folded into one period a_t, with the a/100 "
              "continuation.")
    # the theta = 5 deg copy, if it was run (the experiment-theta5 example)
    r5 = read_run(RUN5_DIR)
    if r5 is not None:
        c5, sm5 = r5["curve"], r5["summary"]
        n5 = len(c5["drive"]) - 1
        n5_plan = len(r5["spec"].drive.values(A)) - 1
        fin5 = sm5 is not None and sm5.get("status") == "complete"
        t5 = (sm5["timings"]["wall_seconds"] if fin5 else
              r5["mtime"] - (r5["outdir"] / "run.toml").stat().st_mtime)
        w5 = (c5["drive"] >= WINDOW[0] - 1e-12) & (c5["drive"] <= WINDOW[1] + 1e-12)
        if not w5.any():
            w5 = c5["drive"] >= 0.1e-3
        laws["θ = 5° run"] = r5["law"]
        d5 = dict(law=r5["law"], finished=fin5, increments_done=n5,
                  increments_planned=n5_plan,
                  drive_reached=float(c5["drive"][-1]), wall_seconds=t5,
                  seconds_per_increment=t5 / n5 if n5 else None,
                  unconverged=int(np.sum(~np.asarray(c5["converged"], bool))),
                  top_shape=r5["spec"].geometry.top_shape)
        if w5.any():
            d5.update(window_reached=[float(c5["drive"][w5][0]), float(c5["drive"][w5][-1])],
                      friction_stress=float(np.mean(c5["shear_stress"][w5])),
                      tau_std=float(np.std(c5["shear_stress"][w5])),
                      normal_stress=float(np.mean(c5["normal_stress"][w5])))
        st.data["run_theta5"] = d5
        st.row(f"θ = 5° copy ({r5['spec'].geometry.top_shape[0]} × "
               f"{r5['spec'].geometry.top_shape[1]} top, ΔY = a/"
               f"{A / r5['spec'].drive.step:.0f})", "informational (if time allowed)",
               ("finished" if fin5 else f"NOT finished: {n5}/{n5_plan} increments, "
                f"Y = {d5['drive_reached'] * 1e3:.2f} mm") + f"; law {r5['law']}"
               + (f"; {d5['seconds_per_increment']:.2f} s/increment, "
                  f"{d5['unconverged']} unconverged" if n5 else "")
               + (f"; τ = {d5['friction_stress']:.1f} ± {d5['tau_std']:.1f} Pa, σ_n = "
                  f"{d5['normal_stress']:.1f} Pa over Y = {d5['window_reached'][0] * 1e3:.2f}"
                  f"–{d5['window_reached'][1] * 1e3:.2f} mm" if w5.any() else ""), None)
        fig, ax = plt.subplots(figsize=(8, 3.4))
        ax.plot(c["drive"] * 1e3, c["shear_stress"], lw=0.4, color="0.6", label="θ = 0")
        ax.plot(c5["drive"] * 1e3, c5["shear_stress"], lw=0.8, color="C3", label="θ = 5°")
        ax.plot(c5["drive"] * 1e3, c5["normal_stress"], lw=0.8, color="C1",
                label="σ_n, θ = 5°")
        ax.axvspan(WINDOW[0] * 1e3, WINDOW[1] * 1e3, color="0.92", zorder=-1)
        ax.set_xlim(0, 3)
        ax.set_xlabel("drive Y (mm)")
        ax.set_ylabel("stress (Pa)")
        ax.legend(fontsize=8)
        st.figure(fig, "study8_tau_theta5.png", "Shear stress of the experiment at θ = 5° "
                  "(red; normal stress orange) and θ = 0 (grey), ΔY = a/5"
                  + ("." if fin5 else f"; the θ = 5° run had reached "
                     f"{d5['drive_reached'] * 1e3:.2f} mm."))
    target = 2e-3 if y_max >= 2e-3 else y_max
    snap = _snapshot(run_, target)
    if snap is not None:
        _moire_figure(st, run_["spec"].interface(), snap, "study8_moire.png")
    _record_laws(st, laws)
    return st


def _record_laws(st, laws):
    """The law of every run the study read, in its data and its one-line law."""
    st.data["laws"] = laws
    st.law = "; ".join(f"{k}: {v}" for k, v in laws.items())


def interpret(data) -> str:
    parts = []
    dy = data.get("dy") or []
    if dy:
        ref = min(dy, key=lambda r: r["step"])
        dy_law = ref.get("law", "BeamLaw (the former study)")
        parts.append(f"Step study on the scaled experiment ({dy_law}; friction stress "
                     "over 0.1–0.3 mm): " + "; ".join(
                         f"a/{r['divisor']}: {r['mean']:.1f} Pa "
                         f"({100 * (r['mean'] / ref['mean'] - 1):+.1f} %, sampling "
                         f"{100 * r.get('sampling_error', float('nan')):+.1f} %)"
                         for r in sorted(dy, key=lambda r: r["step"])) + ".")
        pm = max((r.get("path_max_abs", 0.0) for r in dy), default=0.0)
        if dy_law.startswith("BeamLaw"):
            parts.append(f"At every drive value two step sizes share, τ agrees to "
                         f"{pm:.2f} Pa (solver tolerance): with the beam law at θ = 0 "
                         "the equilibrium at Y does not depend on the path taken to it, "
                         "so the step only decides how densely the periodic curve τ(Y) "
                         "is sampled, and the differences above are quadrature errors "
                         "of the window mean.")
        else:
            parts.append(f"At the drive values two step sizes share, τ differs by up to "
                         f"{pm:.1f} Pa: the law releases abruptly, so where a pair lets "
                         "go can depend on the step (the 'sampling' part of each "
                         "difference is the a/100 curve read at the coarse drive values "
                         "only, the rest is the path). The experiment's own step is "
                         "measured by study 12.")
    rd = data.get("run")
    if rd:
        if rd.get("experiment_a10_vs_a5"):
            e = rd["experiment_a10_vs_a5"]
            parts.append(f"On the experiment itself a/5 and a/10 agree to "
                         f"{e['path_max_abs']:.2f} Pa at the {e['shared']} shared drive "
                         "values.")
        if rd.get("experiment_fine"):
            f = rd["experiment_fine"]
            pmn = f.get("period_means")
            if pmn:
                parts.append(f"Two successive periods a_t of an a/100 continuation give "
                             f"{pmn[0]:.1f} and {pmn[1]:.1f} Pa.")
            est = f.get("a5_sampling_error") or {}
            if est:
                parts.append("Read at the a/5 drive values of the window, that period "
                             "gives a mean off by " + ", ".join(
                                 f"{100 * v:+.2f} % ({k})" for k, v in est.items()) + ".")
        if rd.get("finished"):
            parts.append(f"The 3 mm slide finished: {rd['increments_done']} increments in "
                         f"{(rd.get('wall_seconds') or 0) / 60:.0f} min; friction stress "
                         f"{rd.get('friction_stress', float('nan')):.1f} ± "
                         f"{rd.get('tau_std', float('nan')):.1f} Pa over 1–3 mm.")
        else:
            parts.append(f"The 3 mm slide had not finished when this study ran: "
                         f"{rd['increments_done']}/{rd['increments_planned']} increments "
                         f"(Y = {rd['drive_reached'] * 1e3:.2f} mm); resumable with "
                         "`fftpillar run --resume validation/runs/experiment`.")
    parts.append("At θ = 0 the top lattice is invariant under a shift by its own spacing "
                 "a_t = λa and the top patch covers the bottom sample throughout, so τ(Y) "
                 "repeats with period a_t (top pillars off the sample carry no force): the "
                 "1–3 mm window holds ~100 copies of one period, and one finely sampled "
                 "period gives the friction stress at a fraction of the cost.")
    return " ".join(parts)


if __name__ == "__main__":
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--dy-only", action="store_true")
    ap.add_argument("--fine", action="store_true",
                    help="only the a/100 continuation of the experiment-dy10 run")
    args = ap.parse_args()
    if args.quick:  # as run_all.py --quick: never overwrite the full results
        common.RESULTS = common.HERE / "results_quick"
        common.FIGURES = common.HERE / "figures_quick"
    if args.fine:
        out = experiment_fine_check()
        print(None if out is None else {k: v for k, v in out.items()
                                        if not isinstance(v, list)})
    elif args.dy_only:
        recs, iface, cov = dy_study(args.quick)
        print(f"{iface.top.n_sites} top / {iface.bottom.n_sites} bottom, coverage {cov}")
        for r in recs:
            print(r["divisor"], r["increments"], f"{r['mean']:.2f} {r['std']:.2f} "
                  f"{r['seconds']:.0f}s {r['iterations_per_increment']:.1f}it "
                  f"unconv {r['unconverged']}")
    else:
        t0 = time.perf_counter()
        st = run(quick=args.quick)
        st.seconds = time.perf_counter() - t0
        st.save()
        for r in st.rows:
            print(r.verdict, "|", r.check, "|", r.measured)
