"""Experiment-scale benchmark: seconds and iterations per increment vs the step dY.

The case is the built-in example ``experiment`` (fftpillar/examples/experiment.toml):
a 200 x 200 bottom sample (4 x 4 mm, 40,000 pillars) under a 203 x 354 top patch,
theta = 0, lambda = 1.006, beam law h_c = 8 um, FFT, 1 mm layers.  One model is built,
relaxed once at Y = 0, and every step size then slides ``--n`` increments from that
same equilibrium.  The steps are interleaved (one increment of each step in turn,
each step with its own model built from the same run file), so that a change in the
load of the shared machine during the run affects every step alike.  Reported per step: mean and median seconds per increment, mean
iterations per increment, convergence, and the implied wall time of the 3 mm slide
(increments x mean seconds; an extrapolation from the first increments of the slide).

Usage::

    python benchmarks/bench_experiment.py                # a/100, a/20, a/10, a/5 x 12 increments
    python benchmarks/bench_experiment.py --quick        # a/10, a/5 x 3 increments
    python benchmarks/bench_experiment.py --steps 100,20,10,5 --n 12

Prints a table and writes benchmarks/results/experiment.json (``--out`` to change).

Fixed against adaptive stepping (``--travel``): for each example of ``--examples``
(default the experiment at theta = 0 and 5 deg), slide from rest over a *partial
window* of ``--travel`` m (a full 3 mm slide takes 35-50 min per case), recorded at
the example's step (a/5), with the fixed step, with adaptive stepping
(``--adaptive`` settings, :mod:`fftpillar.stepping`) and with the fixed fine
reference step a/``--ref``.  The three slides of a case advance side by side (one
recorded value of each in turn, the fine one by its ``ref / 5`` increments), so a
change in the machine's load affects them alike.  Reported per slide:
relaxations, iterations, seconds, and against the reference read at the recorded
values the largest |tau - tau_ref| over max |tau_ref| and the error of the mean tau
over the window::

    python benchmarks/bench_experiment.py --travel 2e-4
    python benchmarks/bench_experiment.py --travel 2e-4 --examples experiment-theta5

writes benchmarks/results/experiment-adaptive.json (``--out`` to change).

Whole runs (``--runs``): the 3 mm slides themselves take 20-60 min each, so they are
run by ``fftpillar run --example experiment[-theta5] -o DIR`` and recorded
afterwards from their folders: wall and relaxation time, iterations per increment,
convergence, friction and normal stress, and a sha256 of the curves (drive, tau,
sigma_n, iterations), by which two runs are bit-identical or not::

    python benchmarks/bench_experiment.py --runs DIR1 DIR2 --labels "a,b"

writes benchmarks/results/experiment-runs.json (``--out`` to change).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from fftpillar import config
from fftpillar import io as fio
from fftpillar.sliding import Drive, islide
from _common import machine_info

HERE = Path(__file__).resolve().parent
TRAVEL = 3e-3  # m, the full slide whose wall time is extrapolated


def _loadavg():
    try:
        return list(os.getloadavg())
    except OSError:  # pragma: no cover
        return None


def _adaptive_settings(text: str) -> dict:
    """``criterion=events,event_fraction=0.05,max_substeps=8`` -> Drive keywords."""
    out = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        key, _, value = item.partition("=")
        out[key] = value if key == "criterion" else (
            int(value) if key == "max_substeps" else float(value))
    return out


def compare(args) -> int:
    """Fixed against adaptive stepping over a partial window (``--travel``)."""
    t_all = time.perf_counter()
    load0 = _loadavg()
    adaptive = _adaptive_settings(args.adaptive)
    records, lines = [], [
        "| case | stepping | records | relaxations | iterations | seconds | dev | dmean |",
        "|" + "---|" * 8]
    for name in [x.strip() for x in args.examples.split(",") if x.strip()]:
        spec = config.load(config.example_path(name))
        iface = spec.interface()
        a, step = iface.bottom.spacing, spec.drive.step
        per = int(round(step / (a / args.ref)))
        if per < 1 or not math.isclose(per * a / args.ref, step, rel_tol=1e-9):
            raise SystemExit(f"--ref {args.ref}: a/{args.ref} does not divide the "
                             f"step {step!r} m of {name}")
        runs = {"fixed": dict(step=step), "adaptive": dict(step=step, adaptive=True,
                                                           **adaptive),
                f"fixed a/{args.ref} (ref)": dict(step=a / args.ref)}
        gens, logs = {}, {}
        for label, kw in runs.items():
            gens[label] = islide(spec.model(iface), Drive(travel=args.travel, **kw),
                                 spec.relaxation)
            logs[label] = dict(drive=[], tau=[], iters=0, relax=0, secs=0.0, conv=True)
        n_rec = int(round(args.travel / step)) + 1
        t_case = time.perf_counter()
        for k in range(n_rec):       # side by side: one recorded value of each
            print(f"  {name}: recorded value {k}/{n_rec - 1}, "
                  f"{time.perf_counter() - t_case:.0f} s", flush=True)
            for label in runs:
                for _ in range(per if label.endswith("(ref)") and k else 1):
                    inc = next(gens[label])
                    lg = logs[label]
                    lg["drive"].append(inc.drive)
                    lg["tau"].append(inc.shear_stress)
                    lg["iters"] += int(inc.iterations)
                    lg["relax"] += int(inc.relaxations or 1)
                    lg["secs"] += inc.seconds
                    lg["conv"] &= bool(inc.converged)
        ref = logs[f"fixed a/{args.ref} (ref)"]
        tau_ref = np.asarray(ref["tau"])
        scale = float(np.abs(tau_ref).max())
        for label, lg in logs.items():
            d, tau = np.asarray(lg["drive"]), np.asarray(lg["tau"])
            j = np.rint((d - d[0]) / (a / args.ref)).astype(int)
            dev = float(np.abs(tau - tau_ref[j]).max() / scale)
            dmean = float(tau.mean() / tau_ref[j].mean() - 1)
            rec = dict(case=name, stepping=label, records=len(d), relaxations=lg["relax"],
                       iterations=lg["iters"], seconds=lg["secs"], dev=dev,
                       dmean=dmean, mean_tau=float(tau.mean()),
                       all_converged=lg["conv"], travel=args.travel, step=step,
                       adaptive=adaptive if label == "adaptive" else None)
            records.append(rec)
            lines.append(f"| {name} | {label} | {len(d)} | {lg['relax']} | {lg['iters']} "
                         f"| {lg['secs']:.0f} | {dev:.2e} | {100 * dmean:+.2f} % |")
            print(lines[-1], flush=True)
    table = "\n".join(lines)
    print(table)
    out = dict(benchmark="experiment-adaptive", command=" ".join(sys.argv),
               machine=machine_info(),
               settings=dict(travel=args.travel, reference_divisor=args.ref,
                             adaptive=adaptive,
                             note="a partial window from rest (the first "
                                  f"{args.travel * 1e3:g} mm), not the 1-3 mm steady "
                                  "window; dev = max |tau - tau_ref| / max |tau_ref| "
                                  "at the recorded values, dmean = mean tau over "
                                  "them against the reference read at the same "
                                  "values"),
               loadavg_start=load0, loadavg_end=_loadavg(),
               total_seconds=time.perf_counter() - t_all, records=records, table=table)
    target = args.out or str(HERE / "results" / "experiment-adaptive.json")
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    fio.write_json(target, out)
    print(f"wrote {target}")
    return 0


def _curve_digest(run) -> str:
    """sha256 of a run's drive, shear and normal stress and iterations (the bits)."""
    h = hashlib.sha256()
    for name in ("drive", "shear_stress", "normal_stress", "iterations"):
        h.update(np.ascontiguousarray(getattr(run, name)).tobytes())
    return h.hexdigest()


def read_runs(args) -> int:
    """Record finished runs of the experiment examples (``--runs``)."""
    from fftpillar.runner import load_run
    records, lines = [], [
        "| run | label | sites | wall s | relax s | it/inc | not conv. | tau 1-3 mm "
        "| sigma_n | curve sha256 |", "|" + "---|" * 10]
    labels = args.labels.split(",") if args.labels else []
    for k, folder in enumerate(args.runs):
        run = load_run(folder)
        summary = run.summary
        geom, t = summary["geometry"], summary["timings"]
        rec = {"run": Path(folder).name, "label": labels[k] if k < len(labels) else "",
               "status": summary["status"], "theta_deg": geom["theta_deg"],
               "n_top": geom["n_top"], "n_bottom": geom["n_bottom"],
               "law": summary["contact"]["law"], "increments": summary["n_increments"],
               "n_not_converged": summary["n_not_converged"],
               "wall_seconds": t["wall_seconds"], "relax_seconds": t["relax_seconds"],
               "build_seconds": t["build_seconds"], "sessions": t["sessions"],
               "iterations_per_increment": float(np.mean(run.iterations)),
               "friction_stress": summary["friction_stress"],
               "mean_normal_stress": summary["mean_normal_stress"],
               "curve_sha256": _curve_digest(run)}
        records.append(rec)
        cells = (rec["run"], rec["label"], rec["n_top"] + rec["n_bottom"],
                 f"{rec['wall_seconds']:.1f}", f"{rec['relax_seconds']:.1f}",
                 f"{rec['iterations_per_increment']:.1f}", rec["n_not_converged"],
                 f"{rec['friction_stress']:.2f}", f"{rec['mean_normal_stress']:.2f}",
                 rec["curve_sha256"][:12])
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    text = "\n".join(lines)
    print(text)
    target = Path(args.out or HERE / "results" / "experiment-runs.json")
    fio.write_json(target, {"benchmark": "experiment-runs", "command":
                            "python benchmarks/bench_experiment.py --runs ...",
                            "machine": machine_info(), "records": records,
                            "table": text})
    print(f"wrote {target}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", nargs="+", default=None, metavar="DIR",
                   help="record these finished run folders (wall time, iterations, "
                        "friction, the curves' sha256) instead of sliding")
    p.add_argument("--labels", default="",
                   help="with --runs: comma-separated labels, one per folder")
    p.add_argument("--travel", type=float, default=None,
                   help="compare fixed and adaptive stepping over this partial window, m")
    p.add_argument("--examples", default="experiment,experiment-theta5",
                   help="with --travel: comma-separated example names")
    p.add_argument("--ref", type=int, default=25,
                   help="with --travel: the reference step is a/REF")
    p.add_argument("--adaptive", default="criterion=events,event_fraction=0.1,"
                   "max_substeps=8", help="with --travel: the adaptive Drive settings")
    p.add_argument("--steps", default="100,20,10,5",
                   help="comma-separated divisors d of the spacing: dY = a/d")
    p.add_argument("--n", type=int, default=12, help="increments per step")
    p.add_argument("--quick", action="store_true", help="a/10 and a/5, 3 increments")
    p.add_argument("--example", default="experiment")
    p.add_argument("--out", default=None,
                   help="JSON file (default results/experiment.json, or "
                        "results/experiment-adaptive.json with --travel)")
    args = p.parse_args(argv)
    if args.runs:
        return read_runs(args)
    if args.travel is not None:
        return compare(args)
    args.out = args.out or str(HERE / "results" / "experiment.json")
    if args.quick:
        args.steps, args.n = "10,5", 3
    divisors = [int(x) for x in args.steps.split(",") if x.strip()]

    t_all = time.perf_counter()
    load0 = _loadavg()
    spec = config.load(config.example_path(args.example))
    iface = spec.interface()
    a = iface.bottom.spacing
    t = time.perf_counter()
    model = spec.model(iface)
    build_s = time.perf_counter() - t
    relax = spec.relaxation
    t = time.perf_counter()
    first = next(islide(model, Drive(travel=0.0), relax))
    initial_s = time.perf_counter() - t
    state0 = first.state
    print(f"{args.example}: {iface.top.n_sites} top + {iface.bottom.n_sites} bottom "
          f"sites, model build {build_s:.1f} s, Y = 0 equilibrium {initial_s:.1f} s "
          f"({first.iterations} iterations, converged {first.converged})", flush=True)

    gens, logs = {}, {}
    for d in divisors:
        step = a / d
        m = model if d == divisors[0] else spec.model(iface)
        gens[d] = islide(m, Drive(travel=args.n * step, step=step), relax, state=state0)
        logs[d] = dict(secs=[], iters=[], conv=[], tau=[])
    t_loop = time.perf_counter()
    for _ in range(args.n):  # round robin: one increment of every step in turn
        for d in divisors:
            inc = next(gens[d])
            lg = logs[d]
            lg["secs"].append(inc.seconds)
            lg["iters"].append(inc.iterations)
            lg["conv"].append(bool(inc.converged))
            lg["tau"].append(inc.shear_stress)
    loop_s = time.perf_counter() - t_loop
    records = []
    for d in divisors:
        step = a / d
        lg = logs[d]
        secs, iters, conv, tau = lg["secs"], lg["iters"], lg["conv"], lg["tau"]
        n_total = int(round(TRAVEL / step))
        rec = dict(step_divisor=d, step_m=step, increments=len(secs),
                   seconds_per_increment=float(np.mean(secs)),
                   seconds_per_increment_median=float(np.median(secs)),
                   iterations_per_increment=float(np.mean(iters)),
                   iterations_max=int(np.max(iters)),
                   seconds_per_iteration=float(np.sum(secs) / max(1, np.sum(iters))),
                   n_converged=int(np.sum(conv)),
                   shear_stress_first_last=[float(tau[0]), float(tau[-1])],
                   increments_for_3mm=n_total,
                   extrapolated_hours_for_3mm=n_total * float(np.mean(secs)) / 3600)
        records.append(rec)
        print(f"  dY = a/{d}: {rec['seconds_per_increment']:.2f} s/inc, "
              f"{rec['iterations_per_increment']:.1f} it/inc, "
              f"{rec['n_converged']}/{len(secs)} converged, 3 mm ~ "
              f"{rec['extrapolated_hours_for_3mm']:.1f} h", flush=True)

    head = ("| dY | increments | s / increment | iterations / increment | "
            "s / iteration | converged | increments for 3 mm | 3 mm (h, extrapolated) |")
    lines = [head, "|" + "---|" * 8]
    for r in records:
        lines.append(f"| a/{r['step_divisor']} | {r['increments']} | "
                     f"{r['seconds_per_increment']:.2f} | {r['iterations_per_increment']:.1f} | "
                     f"{r['seconds_per_iteration']:.3f} | {r['n_converged']}/{r['increments']} | "
                     f"{r['increments_for_3mm']} | {r['extrapolated_hours_for_3mm']:.2f} |")
    table = "\n".join(lines)
    print(table)
    out = dict(benchmark="experiment", quick=args.quick, command=" ".join(sys.argv),
               example=args.example,
               machine=machine_info(),
               settings=dict(top_sites=iface.top.n_sites, bottom_sites=iface.bottom.n_sites,
                             thickness=spec.material.thickness, h_c=spec.law.h_c,
                             spacing=a, n_per_step=args.n,
                             note="every step slides from the same Y = 0 equilibrium; "
                                  "3 mm times are increments x mean s/increment of the "
                                  "first increments (extrapolated)"),
               model_build_seconds=build_s, interleaved_loop_seconds=loop_s,
               loadavg_start=load0, initial_equilibrium_seconds=initial_s,
               initial_iterations=int(first.iterations),
               max_rss_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
               total_seconds=time.perf_counter() - t_all, records=records, table=table,
               loadavg_end=_loadavg())
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fio.write_json(args.out, out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
