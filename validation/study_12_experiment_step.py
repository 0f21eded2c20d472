"""Study 12: drive-step convergence of the experiment itself (restarts from its snapshots).

The experiment example (fftpillar/examples/experiment.toml: a 4 x 4 mm bottom sample,
200 x 200 pillars, under a 203 x 354 top patch, lambda = 1.006, h_c = 8 um, the
law of its run file (the rod law; the bending law's windows, from the runs made
before the default changed, stay in the cache), 1 mm PDMS layers, FFT) slides 3 mm
at dY = a/5 and reports the
mean tau over Y in [1, 3] mm.  On the paper's 41^2/57^2 patch (study 10) a/5 is
+5.7 % off at theta = 0 (mostly sampling of the sawtooth) but -0.26 % at 5 deg; this
study measures the step on the experiment itself, where a full rerun at a/25 would
take ~4 h.

Method.  The finished a/5 runs (``validation/runs/experiment`` and
``validation/runs/experiment-theta5``, not tracked; study 8 says how to make them)
store u and v every 25 increments (0.1 mm).  In the compliance form the state of a
relaxation is the substrate force; at an equilibrium it equals the pair force at
(u, v), so a snapshot is restarted as ``State(u, v, f = F_pair(u, v; Y))``.  From
each snapshot Y_s the full experiment is slid ``SPAN`` = 10 a (0.2 mm) at dY = a/5,
a/10, a/25 (a/50 where time allowed) with the run file's own solver settings.
Checks and numbers:

- the restart: the a/5 window from the snapshot against the original curve.csv at the
  same drive values (it must agree to the solver tolerance, bounded here by
  n_top * ftol / area in stress);
- per step, the mean and std of tau over [Y_s + 2 a, Y_s + 10 a] (the first 2 a a
  transient after the change of step), and the difference of the mean against the
  finest step, split like study 10 into a sampling part (the finest curve read at the
  coarse drive values only) and a path part (tau at the shared drive values);
- the largest step whose window mean is within 2 % of the finest at every snapshot.

The windows are short (8 a), so they estimate the step error of the 1-3 mm mean, not
the mean itself: the step error is systematic (where the sawtooth is sampled and
where pairs release), the moire average over the window is the same for both steps.

Per-window numbers are kept in ``results/study_12_partial.json`` keyed by angle,
snapshot, step, span and the law of the run; each entry records the library commit
that computed it (entries are not invalidated by later library commits: an a/25
window costs 10-30 min; rerun with ``--force`` after a change of the physics).

``run_all.py --only 12`` computes the windows of ``PLAN`` that are not cached (hours
with nothing cached); one window per call::

    python validation/study_12_experiment_step.py --theta 0 --snap 1.5 --div 25
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np

import fftpillar as fp
from fftpillar import config
from fftpillar import io as fio

import common
from common import A, Study, Timer, code_version, log, plt

RUN_DIR = Path(os.environ.get("FFTPILLAR_EXPERIMENT_RUN",
                              str(common.HERE / "runs" / "experiment")))
RUN_DIRS = {0: RUN_DIR,
            5: Path(os.environ.get("FFTPILLAR_EXPERIMENT_THETA5",
                                   str(RUN_DIR) + "-theta5"))}
SPAN = 10 * A                    # m, length of each restarted window
TRANSIENT = 2 * A                # m, left out of each window's mean
DIVS = (5, 10, 25, 50)           # dY = a / div
TOL = 0.02                       # window mean within 2 % of the finest step
PARTIAL = "study_12_partial"
# The windows of the study: (theta in deg, Y_s in m, divisor, span in m), in the
# order they are computed when missing (theta = 0 first: the sawtooth is the
# critical case).  The last one, a/50 over 4 a only, checks the a/25 reference.
PLAN = ((0, 1.5e-3, 5, SPAN), (0, 1.5e-3, 10, SPAN), (0, 1.5e-3, 25, SPAN),
        (5, 1.5e-3, 5, SPAN), (5, 1.5e-3, 25, SPAN), (5, 1.5e-3, 10, SPAN),
        (0, 2.5e-3, 25, SPAN), (0, 2.5e-3, 5, SPAN), (0, 1.5e-3, 50, 4 * A))


# ----------------------------------------------------------------- restarts
def _cache():
    path = common.RESULTS / f"{PARTIAL}.json"
    return path, (json.loads(path.read_text()) if path.exists() else {})


def _put(key, rec):
    """Store one window (re-reading the file first: windows run in parallel processes)."""
    path, data = _cache()
    data[key] = common._jsonable(rec)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def law_of(outdir) -> str:
    """The law of a finished run as its summary.json records it (name and h_c)."""
    s = json.loads((Path(outdir) / "summary.json").read_text())
    c = s["contact"]
    return f"{c['law']} h_c={c['h_c'] * 1e6:.3g}um"


def window_key(theta, y0, div, law, span=SPAN) -> str:
    return f"theta {theta}|Y0 {y0 * 1e3:.4f} mm|a/{div}|span {span * 1e6:.4g} um|{law}"


def restart_state(model, u, v, y0, index=0):
    """The equilibrium of a snapshot (u, v at drive y0) as a State of the compliance
    form: the substrate forces are the pair forces at (u, v)."""
    c = model.contact(u, v, y0, sense=1)
    state = fp.State(index, u, v, c.force_top, c.force_bottom)
    return state, model.observables(c, c.force_top)


def snapshot(outdir, y0):
    """(index, drive, u, v) of the stored snapshot at drive y0 (within 1 nm)."""
    f = fio.read_fields(Path(outdir) / "fields.npz")
    drives = np.asarray(f["snapshot_drive"], float)
    k = int(np.argmin(np.abs(drives - y0)))
    if abs(drives[k] - y0) > 1e-9:
        raise ValueError(f"y0: got {y0!r} m; the snapshots of {outdir} are at "
                         f"{np.round(drives * 1e3, 4).tolist()} mm")
    return int(f["snapshot_index"][k]), float(drives[k]), np.array(f["u"][k]), \
        np.array(f["v"][k])


def run_window(theta, y0, div, span=SPAN):
    """Slide the experiment of angle ``theta`` (deg) from its snapshot at ``y0`` (m)
    over ``span`` at dY = a/div; returns the record cached under :func:`window_key`."""
    outdir = RUN_DIRS[theta]
    spec = config.load(outdir / "run.toml")
    model = spec.model()
    idx, y, u, v = snapshot(outdir, y0)
    state, obs0 = restart_state(model, u, v, y)
    drive = fp.Drive(travel=span, step=A / div, start=y)
    rows = [(y, obs0["shear_stress"], obs0["normal_stress"], 0, 0.0, True, 0.0)]
    with Timer() as t:
        for inc in fp.islide(model, drive, spec.relaxation, state=state):
            rows.append((inc.drive, inc.shear_stress, inc.normal_stress, inc.iterations,
                         inc.residual, bool(inc.converged), inc.seconds))
            if inc.index % 25 == 0:
                log(f"study 12 θ={theta}° Y0={y * 1e3:.2f} mm a/{div}: increment "
                    f"{inc.index}/{len(drive.values(A)) - 1}, τ = "
                    f"{inc.shear_stress / 1e3:.3f} kPa, {inc.iterations} it")
    arr = np.array(rows, dtype=float)
    ftol = model.default_ftol() if spec.relaxation.ftol is None else spec.relaxation.ftol
    rec = dict(theta=theta, start=y, snapshot_index=idx, div=div, step=A / div,
               span=span, seconds=t.seconds, increments=len(rows) - 1,
               drive=arr[:, 0], tau=arr[:, 1], sigma_n=arr[:, 2],
               iterations=arr[:, 3], residual_max=float(arr[1:, 4].max()),
               unconverged=int((arr[1:, 5] == 0).sum()),
               seconds_per_increment=float(arr[1:, 6].mean()), ftol=ftol,
               n_top=model.n_top, area=model.interface.area,
               law=law_of(outdir), solver=common.describe_relaxation(spec.relaxation),
               code=code_version())
    log(f"study 12 θ={theta}° Y0={y * 1e3:.2f} mm a/{div}: {rec['increments']} "
        f"increments, {t.seconds:.0f} s, unconverged {rec['unconverged']}")
    return rec


# ----------------------------------------------------------------- analysis
def _sel(drive, lo, hi):
    d = np.asarray(drive)
    return (d >= lo - 1e-12) & (d <= hi + 1e-12)


def restart_check(rec, outdir):
    """The a/5 window against the original run's curve at the same drive values."""
    curve = fio.read_curve(Path(outdir) / "curve.csv")
    ref = {int(round(y * 1e10)): t for y, t in zip(curve["drive"], curve["shear_stress"])}
    d, t = np.asarray(rec["drive"]), np.asarray(rec["tau"])
    keys = [int(round(y * 1e10)) for y in d]
    ok = [k in ref for k in keys]
    dt = np.array([t[i] - ref[k] for i, k in enumerate(keys) if ok[i]])
    bound = rec["n_top"] * rec["ftol"] / rec["area"]
    return dict(n=int(len(dt)), max_dtau=float(np.abs(dt).max()),
                max_dtau_first=float(abs(dt[1])) if len(dt) > 1 else float("nan"),
                bound=bound, tau_scale=float(np.abs(t).max()))


def _full(windows):
    """The windows of the full span (the shorter ones check the finest step only)."""
    return {k: w for k, w in windows.items() if w["span"] >= SPAN - 1e-12}


def fine_checks(windows):
    """Each short window (a finer step over less than SPAN) against the finest
    full-span window of its angle and snapshot, over the drive both cover after the
    transient: sample means, trapezoidal means and tau at the shared drive values."""
    out = {}
    full = _full(windows)
    for w in windows.values():
        base = [b for b in full.values() if b["theta"] == w["theta"]
                and abs(b["start"] - w["start"]) < 1e-12 and b["div"] < w["div"]
                and w["div"] % b["div"] == 0]
        if w["span"] >= SPAN - 1e-12 or not base:
            continue
        b = max(base, key=lambda r: r["div"])
        lo, hi = w["start"] + TRANSIENT, w["start"] + w["span"]
        dw, tw = np.asarray(w["drive"]), np.asarray(w["tau"])
        db, tb = np.asarray(b["drive"]), np.asarray(b["tau"])
        mw, mb = float(tw[_sel(dw, lo, hi)].mean()), float(tb[_sel(db, lo, hi)].mean())
        pw, pb = _period_mean(dw, tw, lo, hi), _period_mean(db, tb, lo, hi)
        sb = db <= w["start"] + w["span"] + 1e-12
        idx = np.rint((db[sb] - w["start"]) / (A / w["div"])).astype(int)
        out[f"{w['theta']}|{w['start'] * 1e3:.4f}|a/{w['div']}"] = dict(
            theta=w["theta"], start=w["start"], div=w["div"], ref_div=b["div"],
            window=[lo, hi], mean=mb, fine_mean=mw, dmean=mb / mw - 1, trap=pb,
            fine_trap=pw, dtrap=pb / pw - 1, seconds=w["seconds"],
            max_dtau=float(np.abs(tb[sb] - tw[idx]).max()))
    return out


def compare(windows):
    """Per (angle, snapshot): every step against the finest one (full-span windows)."""
    windows = _full(windows)
    out = {}
    for th, y0 in sorted({(w["theta"], w["start"]) for w in windows.values()}):
        recs = {w["div"]: w for w in windows.values()
                if w["theta"] == th and abs(w["start"] - y0) < 1e-12}
        ref_div = max(recs)
        ref = recs[ref_div]
        lo, hi = y0 + TRANSIENT, y0 + SPAN
        dr, tr = np.asarray(ref["drive"]), np.asarray(ref["tau"])
        sr = _sel(dr, lo, hi)
        ref_mean, ref_std = float(tr[sr].mean()), float(tr[sr].std())
        rows = []
        for div in sorted(recs):
            r = recs[div]
            d, t = np.asarray(r["drive"]), np.asarray(r["tau"])
            s = _sel(d, lo, hi)
            mean, std = float(t[s].mean()), float(t[s].std())
            shared = ref_div % div == 0
            if shared:
                idx = np.rint((d - y0) / (A / ref_div)).astype(int)
                shared = bool(np.allclose(dr[idx], d, rtol=0, atol=1e-12))
            samp = float(tr[idx][s].mean()) if shared else float("nan")
            rows.append(dict(div=div, mean=mean, std=std,
                             sigma_n=float(np.asarray(r["sigma_n"])[s].mean()),
                             n=int(s.sum()), seconds=r["seconds"],
                             iterations=float(np.asarray(r["iterations"])[1:].mean()),
                             unconverged=r["unconverged"], dmean=mean / ref_mean - 1,
                             dstd=std / ref_std - 1 if ref_std > 0 else float("nan"),
                             dmean_sampling=samp / ref_mean - 1,
                             dmean_path=(mean - samp) / ref_mean,
                             max_dtau=float(np.abs(t - tr[idx]).max()) if shared
                             else float("nan")))
        conv = None
        for row in sorted(rows, key=lambda x: -x["div"]):       # fine to coarse
            if abs(row["dmean"]) > TOL:
                break
            conv = row["div"]
        out[f"{th}|{y0 * 1e3:.4f}"] = dict(theta=th, start=y0, ref_div=ref_div,
                                           ref_mean=ref_mean, ref_std=ref_std,
                                           rows=rows, converged_div=conv)
    return out


def run_info(outdir):
    """What the study needs of a finished run: its friction stress over its steady
    window, the window, its step and the top spacing (the period of tau at theta = 0)."""
    s = json.loads((Path(outdir) / "summary.json").read_text())
    spec = config.load(Path(outdir) / "run.toml")
    out = dict(friction_stress=s["friction_stress"], window=s["steady_window"],
               step=spec.drive.step, a_t=s["geometry"]["top_spacing"],
               theta_deg=s["geometry"]["theta_deg"], law=law_of(outdir),
               wall_seconds=s["timings"]["wall_seconds"])
    if out["theta_deg"] == 0:
        # the run's own curve over its window, folded into one period a_t
        curve = fio.read_curve(Path(outdir) / "curve.csv")
        sel = _sel(curve["drive"], *out["window"])
        d, t = np.asarray(curve["drive"])[sel], np.asarray(curve["shear_stress"])[sel]
        out.update(folded_phase=np.mod(d, out["a_t"]), folded_tau=t,
                   folded_mean=folded_mean(d, t, out["a_t"]))
    return out


def folded_mean(drive, tau, period, n=4000):
    """Mean over one period of tau(Y) folded into [0, period): samples sorted by
    phase, interpolated linearly (periodically) on a uniform grid of n phases."""
    ph = np.mod(np.asarray(drive), period)
    grid = (np.arange(n) + 0.5) * period / n
    return float(np.interp(grid, ph, np.asarray(tau), period=period).mean())


def _period_mean(drive, tau, lo, hi):
    """Trapezoidal mean of tau over [lo, hi] (end values interpolated)."""
    y, t = np.asarray(drive), np.asarray(tau)
    m = (y > lo) & (y < hi)
    yy = np.r_[lo, y[m], hi]
    tt = np.r_[np.interp(lo, y, t), t[m], np.interp(hi, y, t)]
    return float(np.trapezoid(tt, yy) / (hi - lo))


def periodic_estimate(rec, info):
    """At theta = 0 the top lattice maps onto itself under a shift by a_t, so tau(Y) is
    periodic with period a_t once the start is forgotten.  From the finest window
    (after TRANSIENT): the means of its whole periods, their mean (the converged
    friction stress of any long window), and the a/5 run's sampling of that period
    over its whole steady window (the fine curve, folded into one period, read at
    the run's drive values)."""
    d, t = np.asarray(rec["drive"]), np.asarray(rec["tau"])
    a_t, lo = info["a_t"], rec["start"] + TRANSIENT
    n_per = int((d[-1] - lo + 1e-12) // a_t)
    means = [_period_mean(d, t, lo + k * a_t, lo + (k + 1) * a_t) for k in range(n_per)]
    sel = d >= lo - 1e-12
    ref = folded_mean(d[sel], t[sel], a_t)
    w0, w1 = info["window"]
    ys = w0 + info["step"] * np.arange(int(round((w1 - w0) / info["step"])) + 1)
    sampled = float(np.interp(np.mod(ys, a_t), np.mod(d[sel], a_t), t[sel],
                              period=a_t).mean())
    run_f = info.get("folded_mean", float("nan"))
    return dict(div=rec["div"], start=rec["start"], period_means=means, period_mean=ref,
                period_spread=float(np.ptp(means) / np.mean(means)),
                sampled_run_window=sampled, sampling=sampled / ref - 1,
                run_mean=info["friction_stress"], run_folded_mean=run_f,
                run_vs_period=info["friction_stress"] / ref - 1,
                run_sampling=info["friction_stress"] / run_f - 1,
                run_path=run_f / ref - 1)


def _committed() -> dict:
    """The ``data`` of the committed results/study_12.json ({} without one): what a
    fresh clone, without the run folders, reports."""
    old = common.RESULTS / "study_12.json"
    return json.loads(old.read_text())["data"] if old.exists() else {}


def _windows(quick):
    """Cached windows whose run law matches the runs present; where a run folder is
    absent (a fresh clone reads the committed numbers), those of the law that the
    committed results/study_12.json used at that angle (the cache holds the windows
    of every law the experiment ran with; all of them where nothing says which)."""
    _, data = _cache()
    have = {th: (d / "summary.json").exists() for th, d in RUN_DIRS.items()}
    committed = {w["theta"]: w["law"]
                 for w in _committed().get("windows", {}).values()}
    out = {}
    for key, w in data.items():
        th = w["theta"]
        if have.get(th):
            if not key.endswith(law_of(RUN_DIRS[th])):
                continue
        elif th in committed and w["law"] != committed[th]:
            continue
        out[key] = w
    return out, have


# -------------------------------------------------------------------- study
def compute_missing(plan=PLAN):
    """Run the windows of ``plan`` that are not cached (where their run folder exists)."""
    _, data = _cache()
    for th, y0, div, span in plan:
        outdir = RUN_DIRS[th]
        if not (outdir / "summary.json").exists():
            continue
        key = window_key(th, y0, div, law_of(outdir), span)
        if key not in data:
            _put(key, run_window(th, y0, div, span))


def run(quick: bool = False) -> Study:
    if not quick:                # quick: only what is cached (a window is 5-40 min)
        compute_missing()
    windows, have = _windows(quick)
    laws = sorted({w["law"] for w in windows.values()})
    st = Study("study_12", "Drive-step convergence of the experiment (restarts from its "
               "a/5 snapshots)",
               law="; ".join(f"the run's law: {x}" for x in laws) or "none cached",
               solver="; ".join(sorted({w["solver"] for w in windows.values()})).replace(
                   "auto,", "auto (Euler for a law that releases abruptly),"))
    if not windows:
        st.row("restarted windows", "cached in results/study_12_partial.json",
               "none: make the runs (study 8) and run this study's command line", None)
        return st
    if not all(have.values()):
        st.notes.append("run folders absent: numbers read from the committed "
                        "results/study_12_partial.json")
    cmp_ = compare(windows)
    st.data["compare"] = cmp_
    st.data["windows"] = {k: {f: w[f] for f in ("theta", "start", "div", "span", "seconds",
                                                 "increments", "unconverged",
                                                 "seconds_per_increment", "law", "code")}
                          for k, w in windows.items()}
    st.data["slide_seconds"] = sum(w["seconds"] for w in windows.values())
    st.data["span"], st.data["transient"] = SPAN, TRANSIENT
    checks = {}
    for key, w in windows.items():
        if w["div"] == 5 and have.get(w["theta"]):
            checks[f"{w['theta']}|{w['start'] * 1e3:.4f}"] = restart_check(
                w, RUN_DIRS[w["theta"]])
    if not all(have.values()):   # keep the committed restart checks
        for k, v in _committed().get("restart", {}).items():
            checks.setdefault(k, v)
    st.data["restart"] = checks
    infos = {str(th): run_info(d) for th, d in RUN_DIRS.items() if have[th]}
    if not all(have.values()):   # the committed numbers of the absent runs
        for k, v in _committed().get("runs", {}).items():
            infos.setdefault(k, v)
    st.data["runs"] = infos
    periodic = {}
    for key, c in cmp_.items():
        info = infos.get(str(c["theta"]))
        if c["theta"] == 0 and info is not None:
            fine = next(w for w in windows.values() if w["theta"] == 0
                        and abs(w["start"] - c["start"]) < 1e-12
                        and w["div"] == c["ref_div"])
            periodic[key] = periodic_estimate(fine, info)
    st.data["periodic"] = periodic
    st.data["fine"] = fine_checks(windows)
    _rows(st, windows, cmp_, checks)
    _fine_rows(st, st.data["fine"])
    _verdict_rows(st, cmp_, infos, periodic)
    _figure(st, windows, cmp_)
    if periodic:
        _folded_figure(st, windows, infos["0"], periodic)
    return st


def _pct(x, digits=2) -> str:
    """A relative difference in %, or 'n/a' (no shared drive values)."""
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.{digits}f} %"


def _rows(st, windows, cmp_, checks):
    unconv = sum(w["unconverged"] for w in windows.values())
    n_inc = sum(w["increments"] for w in windows.values())
    st.row(f"every increment relaxed ({len(windows)} windows, {n_inc} increments)",
           "0 unconverged", f"{unconv} unconverged", unconv == 0)
    for k, c in sorted(checks.items()):
        th, y0 = k.split("|")
        st.row(f"θ = {th}°, Y_s = {float(y0):.2f} mm: the a/5 restart reproduces the "
               f"original run ({c['n']} shared drive values)",
               f"max |Δτ| <= n_top ftol / area = {c['bound']:.3g} Pa",
               f"max |Δτ| = {c['max_dtau']:.3g} Pa (first increment "
               f"{c['max_dtau_first']:.3g} Pa; τ up to {c['tau_scale'] / 1e3:.1f} kPa)",
               c["max_dtau"] <= c["bound"])
    for key, c in sorted(cmp_.items()):
        th, y0 = c["theta"], c["start"]
        for d in c["rows"]:
            if d["div"] == c["ref_div"]:
                continue
            st.row(f"θ = {th}°, Y_s = {y0 * 1e3:.2f} mm: ΔY = a/{d['div']} vs "
                   f"a/{c['ref_div']}",
                   f"informational: converged if the window mean is within "
                   f"{100 * TOL:.0f} %",
                   f"τ̄ {d['mean'] / 1e3:.3f} vs {c['ref_mean'] / 1e3:.3f} kPa "
                   f"({_pct(d['dmean'])}; sampling {_pct(d['dmean_sampling'])}, path "
                   f"{_pct(d['dmean_path'])}); std {_pct(d['dstd'], 1)}; max |Δτ| at "
                   "shared Y = " + ("n/a" if not math.isfinite(d["max_dtau"]) else
                                    f"{d['max_dtau'] / 1e3:.3f} kPa")
                   + f"; {d['seconds']:.0f} s — "
                   + ("converged" if abs(d["dmean"]) <= TOL else "NOT converged"), None)


def _fine_rows(st, fine):
    for key, f in sorted(fine.items()):
        lo, hi = (np.asarray(f["window"]) - f["start"]) / A
        st.row(f"θ = {f['theta']}°, Y_s = {f['start'] * 1e3:.2f} mm: the reference step "
               f"a/{f['ref_div']} against a/{f['div']} over Y_s + {lo:.0f} a … Y_s + "
               f"{hi:.0f} a", f"mean within {100 * TOL:.0f} % (a/{f['ref_div']} the "
               "reference of this study)",
               f"{f['mean'] / 1e3:.3f} vs {f['fine_mean'] / 1e3:.3f} kPa "
               f"({_pct(f['dmean'])}; trapezoidal means {_pct(f['dtrap'])}); max |Δτ| "
               f"at shared Y = {f['max_dtau']:.3g} Pa; a/{f['div']}: {f['seconds']:.0f} s",
               abs(f["dmean"]) <= TOL)


def _verdict_rows(st, cmp_, infos, periodic):
    """Is the run's a/5 friction stress over 1-3 mm within TOL of the converged one?

    theta = 0: tau is periodic with period a_t, so the converged 1-3 mm mean is the
    mean over whole periods of the finest window, compared with the run's own 1-3 mm
    mean (all of the step error: path and sampling).  The window means of a/5 and
    the finest step are not used there: over 8 a the a/5 samples stay at nearly the
    same phases of the period (they drift by 0.006 a per period), unlike the 1-3 mm
    window's.  Other angles: the a/5 window mean against the finest step's.
    """
    for key, p in sorted(periodic.items()):
        st.row(f"θ = 0°, Y_s = {p['start'] * 1e3:.2f} mm: τ(Y) periodic with period a_t "
               f"(the {len(p['period_means'])} whole periods of the a/{p['div']} window "
               "after the transient)", "period means within 1 % of each other (the "
               "estimates below assume it)",
               f"spread {100 * p['period_spread']:.2f} % (means "
               f"{min(p['period_means']) / 1e3:.3f}–{max(p['period_means']) / 1e3:.3f} kPa)",
               p["period_spread"] <= 0.01)
        st.row(f"θ = 0°: the run's a/5 friction stress over 1–3 mm against the converged "
               f"one (the a/{p['div']} period mean from Y_s = {p['start'] * 1e3:.2f} mm)",
               f"within {100 * TOL:.0f} %",
               f"{p['run_mean'] / 1e3:.3f} vs {p['period_mean'] / 1e3:.3f} kPa "
               f"({100 * p['run_vs_period']:+.2f} %: the run's samples against its own "
               f"folded period mean {100 * p['run_sampling']:+.2f} %, that period mean "
               f"against the a/{p['div']} one {100 * p['run_path']:+.2f} %; the "
               f"a/{p['div']} period read at the run's 1–3 mm drive values: "
               f"{100 * p['sampling']:+.2f} %)",
               abs(p["run_vs_period"]) <= TOL)
    for th in sorted({c["theta"] for c in cmp_.values()} - {0}):
        cs = [c for c in cmp_.values() if c["theta"] == th]
        info = infos.get(str(th))
        ok = all(abs(next(d for d in c["rows"] if d["div"] == 5)["dmean"]) <= TOL
                 for c in cs if any(d["div"] == 5 for d in c["rows"]))
        extra = "" if info is None else (
            f"; the run's 1–3 mm mean {info['friction_stress'] / 1e3:.3f} kPa is "
            + ", ".join(f"{100 * (info['friction_stress'] / c['ref_mean'] - 1):+.2f} %"
                        for c in cs) + " off the finest window mean")
        st.row(f"θ = {th}°: the experiment's step a/5 converged to {100 * TOL:.0f} % "
               f"({len(cs)} snapshot(s))",
               f"a/5 window mean within {100 * TOL:.0f} % of the finest step's at every "
               "snapshot",
               "; ".join(f"Y_s = {c['start'] * 1e3:.2f} mm: a/5 "
                         f"{100 * next(d for d in c['rows'] if d['div'] == 5)['dmean']:+.2f}"
                         f" % vs a/{c['ref_div']}" for c in cs
                         if any(d["div"] == 5 for d in c["rows"])) + extra, ok)


def _figure(st, windows, cmp_):
    keys = sorted(cmp_)
    fig, axes = plt.subplots(1, len(keys) + 1, figsize=(4.4 * (len(keys) + 1), 3.6),
                             squeeze=False)
    axes = axes[0]
    for ax, key in zip(axes, keys):
        c = cmp_[key]
        for w in sorted((w for w in windows.values() if w["theta"] == c["theta"]
                         and abs(w["start"] - c["start"]) < 1e-12),
                        key=lambda w: -w["div"]):
            ax.plot((np.asarray(w["drive"]) - c["start"]) * 1e6,
                    np.asarray(w["tau"]) / 1e3, "-" if w["div"] >= 25 else ".-",
                    lw=0.8, ms=3, label=f"a/{w['div']}")
        ax.axvspan(TRANSIENT * 1e6, SPAN * 1e6, color="0.92", zorder=0)
        ax.set_title(f"θ = {c['theta']}°, from Y_s = {c['start'] * 1e3:.2f} mm",
                     fontsize=9)
        ax.set_xlabel("Y − Y_s (µm)")
        ax.set_ylabel("τ (kPa)")
        ax.legend(fontsize=6)
    ax = axes[-1]
    for key in keys:
        c = cmp_[key]
        rows = [d for d in c["rows"] if d["div"] != c["ref_div"]]
        ax.semilogy([A / d["div"] * 1e6 for d in rows],
                    [max(abs(d["dmean"]), 1e-5) for d in rows], "o-",
                    label=f"θ = {c['theta']}°, {c['start'] * 1e3:.2f} mm")
    ax.axhline(TOL, color="k", ls="--", lw=0.8, label="2 %")
    ax.set_xlabel("ΔY (µm)")
    ax.set_ylabel("|τ̄(ΔY) / τ̄(finest) − 1|")
    ax.legend(fontsize=7)
    fig.tight_layout()
    st.figure(fig, "study12_experiment_step.png",
              "The experiment restarted from its a/5 snapshots: τ over each 10 a window "
              "at every step (grey: the part averaged, after a 2 a transient), and the "
              "relative change of the window mean against the finest step (right).")


def _folded_figure(st, windows, info, periodic):
    a_t = info["a_t"]
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    ph, t = np.asarray(info["folded_phase"]), np.asarray(info["folded_tau"])
    ax.plot(ph * 1e6, t / 1e3, ".", ms=2, color="0.5",
            label=f"the run (a/5), {info['window'][0] * 1e3:.0f}–"
                  f"{info['window'][1] * 1e3:.0f} mm")
    for key, p in sorted(periodic.items()):
        for w in windows.values():
            if w["theta"] == 0 and abs(w["start"] - p["start"]) < 1e-12 and \
                    w["div"] in (5, p["div"]):
                d, tw = np.asarray(w["drive"]), np.asarray(w["tau"])
                sel = d >= w["start"] + TRANSIENT - 1e-12
                o = np.argsort(np.mod(d[sel], a_t))
                ax.plot(np.mod(d[sel], a_t)[o] * 1e6, tw[sel][o] / 1e3,
                        "-" if w["div"] != 5 else "x", lw=0.8, ms=4,
                        label=f"restart a/{w['div']} from {w['start'] * 1e3:.2f} mm")
    ax.set_xlabel(f"Y mod a_t (µm), a_t = {a_t * 1e6:.2f} µm")
    ax.set_ylabel("τ (kPa)")
    ax.legend(fontsize=7)
    ax.set_title("θ = 0: τ folded into one period of the top lattice", fontsize=9)
    st.figure(fig, "study12_folded.png",
              "θ = 0: the a/5 run's τ over 1–3 mm (grey) and the restarted windows "
              "after their transient, folded into one period a_t = λa (τ is periodic "
              "with it); the run's 500 drive values cover the period at drifting "
              "phases, the 8 a windows do not.")


def interpret(data) -> str:
    cmp_ = data["compare"]
    lines = ["| θ | Y_s (mm) | ΔY | τ̄ (kPa) | vs finest | sampling | path | std (kPa) "
             "| σ̄_n (kPa) | it/inc | time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(cmp_):
        c = cmp_[key]
        for d in sorted(c["rows"], key=lambda x: -x["div"]):
            lines.append(
                f"| {c['theta']}° | {c['start'] * 1e3:.2f} | a/{d['div']} | "
                f"{d['mean'] / 1e3:.3f} | {_pct(d['dmean'])} | "
                f"{_pct(d['dmean_sampling'])} | {_pct(d['dmean_path'])} | "
                f"{d['std'] / 1e3:.3f} | {d['sigma_n'] / 1e3:.3f} | "
                f"{d['iterations']:.0f} | {d['seconds']:.0f} |")
    conv = [f"θ = {c['theta']}°, Y_s = {c['start'] * 1e3:.2f} mm: "
            + (f"a/{c['converged_div']}" if c["converged_div"] else "none")
            for _, c in sorted(cmp_.items())]
    return ("The full experiment restarted from snapshots of its a/5 run and slid "
            f"{data['span'] * 1e6:.0f} µm at each step; window mean over the last "
            f"{(data['span'] - data['transient']) * 1e6:.0f} µm against the finest "
            "step ('sampling': the finest curve read at the coarse drive values; "
            "'path': the rest, from tau at the shared drive values):\n\n"
            + "\n".join(lines) + "\n\nLargest step within 2 % of the finest: "
            + "; ".join(conv) + "." + _interpret_runs(data))


def _interpret_runs(data) -> str:
    out = []
    for key, f in sorted(data.get("fine", {}).items()):
        out.append(f" The reference step a/{f['ref_div']} against a/{f['div']} (θ = "
                   f"{f['theta']}°, from {f['start'] * 1e3:.2f} mm, over the "
                   f"{(f['window'][1] - f['window'][0]) * 1e6:.0f} µm after the "
                   f"transient): {_pct(f['dmean'])} (trapezoidal means "
                   f"{_pct(f['dtrap'])}; τ at the shared drive values within "
                   f"{f['max_dtau']:.3g} Pa).")
    periodic = sorted(data.get("periodic", {}).values(), key=lambda p: p["start"])
    if periodic:
        out.append(" At θ = 0 τ(Y) repeats with the top spacing a_t = λa (whole periods "
                   "of the finest windows agree to " + ", ".join(
                       f"{100 * p['period_spread']:.2f} %" for p in periodic)
                   + "), so an 8 a window samples the period at nearly fixed phases and "
                   "its a/5 mean is not the 1–3 mm window's, whose a/5 drive values drift "
                   "through every phase (a_t − 5 ΔY = 0.12 µm per period). The converged "
                   "friction stress is the period mean of the finest window.")
    for p in periodic:
        out.append(f" From {p['start'] * 1e3:.2f} mm: a/{p['div']} period mean "
                   f"{p['period_mean'] / 1e3:.3f} kPa against the run's a/5 value over "
                   f"1–3 mm, {p['run_mean'] / 1e3:.3f} kPa ({_pct(p['run_vs_period'])}: "
                   f"{_pct(p['run_sampling'])} the run's sampling of its own period, "
                   f"folded mean {p['run_folded_mean'] / 1e3:.3f} kPa; "
                   f"{_pct(p['run_path'])} the path; the a/{p['div']} period read at "
                   f"the run's drive values alone: {_pct(p['sampling'])}).")
    for th, info in sorted(data.get("runs", {}).items()):
        if th == "0":
            continue
        cs = [c for c in data["compare"].values() if str(c["theta"]) == th]
        if cs:
            out.append(f" At θ = {th}° the run's a/5 friction stress over 1–3 mm, "
                       f"{info['friction_stress'] / 1e3:.3f} kPa, is "
                       + ", ".join(f"{100 * (info['friction_stress'] / c['ref_mean'] - 1):+.2f}"
                                   f" % off the a/{c['ref_div']} window mean from "
                                   f"{c['start'] * 1e3:.2f} mm" for c in cs) + ".")
    return "".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description="one restarted window of study 12")
    ap.add_argument("--theta", type=int, choices=sorted(RUN_DIRS), required=True)
    ap.add_argument("--snap", type=float, required=True, help="Y_s, mm")
    ap.add_argument("--div", type=int, required=True, help="dY = a / DIV")
    ap.add_argument("--span", type=float, default=SPAN / A, help="window length, a")
    ap.add_argument("--force", action="store_true", help="recompute a cached window")
    args = ap.parse_args(argv)
    y0, span = args.snap * 1e-3, args.span * A
    key = window_key(args.theta, y0, args.div, law_of(RUN_DIRS[args.theta]), span)
    if key in _cache()[1] and not args.force:
        log(f"cached: {key}")
        return 0
    _put(key, run_window(args.theta, y0, args.div, span))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
