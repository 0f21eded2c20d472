"""Relaxation benchmark (issue 4): iterations and seconds per increment, peak memory.

Periodic cells near the theta = 5 deg, lam = 1.006 approximant, one distinct
commensurate cell per size (not repeats of one cell: a repeated cell started at rest
stays in the small cell's subspace and would make the iteration count trivially
size-independent), mode="fft", 1 mm bonded layers, beam law h_c = 8 um, dY = a/100,
default tolerance 1e-6 k_sii R.  Every solver starts from the same equilibrium at
Y = 0 and relaxes the same increments; the table reports their mean.

Cells: by default each size is asked for with ``Interface.periodic(...,
min_sites=size, tol=1e-3)``, which returns the cell of at least that many sites whose
Smith-normal-form grids transform fastest (issue 13); ``--cells legacy`` uses the
hand-picked cells of :data:`CELLS` instead (the smallest-strain cells near each
size, with grids such as (17, 3485) and (18, 3330) that transform 2 - 8x slower per
point than smooth ones).

Usage::

    python benchmarks/bench_relax.py            # full run (~15 min on 2 cores)
    python benchmarks/bench_relax.py --quick    # Euler and the default at ~1e4 (< 2 min)
    python benchmarks/bench_relax.py --floor    # the default at >= 1e5 sites, both
                                                # kinds of cell (~5 min)
    python benchmarks/bench_relax.py --floor --law bending --increments 5
                                                # the same with the default law

``--floor`` measures the default solver of the law (``"auto"``) and the same with
the fused compliance updates of :mod:`fftpillar.model` turned off
(``"auto-unfused"``), alternating, twice each; with ``--threads 1 2`` each of them
at every thread count of the model (:class:`fftpillar.model.Model` ``threads``: the
two layers' operators on two threads at once), alternating too.  The records then
also hold ``loadavg`` (1, 5, 15 min) when each was measured: the machine is shared,
and a second thread helps only when a core is free.

Prints a table and writes benchmarks/results/relax.json (``--out`` to change; a bare
file name goes into benchmarks/results/): one record per solver and size with
``solver``, ``sites`` (top + bottom pillars),
``iterations_per_increment``, ``seconds_per_increment``, ``seconds_per_iteration``
(wall time of the increments over their iterations), ``floor_seconds_per_iteration``
(one bare batched rfft2 + irfft2 of both components on a smooth grid with as many
points as each layer has sites, summed over the two layers, timed in the same run
with the substrates' threads and planner effort), ``floor_ratio`` (their ratio),
``grid_seconds`` (the same bare pair on the layers' own grids),
``applications_per_iteration`` (substrate operator applications, both layers: C,
its inverse and the mass weighting, per iteration), with ``--repeats``
``best_seconds_per_iteration`` and ``best_floor_ratio`` (the least time of one
increment over repetitions, the solvers alternating; column "best"), ``peak_bytes``
(tracemalloc peak of the relaxation, numpy and FFTW buffers included),
``parts_ms_per_iteration`` (the time of an iteration by part: transforms, search,
contact, vector, glue, measured by the wrappers of ``_common.Parts``; printed as a
second table) and ``searches_per_increment`` (``find_pairs`` calls that searched),
plus the realised cell, its grids and the run settings.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import resource
import sys
import time
import tracemalloc

import numpy as np
import pyfftw

import fftpillar as fp
from fftpillar import io as fio
from fftpillar import resources
from fftpillar.model import Model
from fftpillar.sliding import Drive, Relaxation, islide, resolve_solver
from _common import PARTS, Parts, machine_info, results_path, smooth_length

A = 20e-6  # m, bottom spacing
R = 5e-6  # m
HP = 16e-6  # m
H_C = 8e-6  # m
THICKNESS = 1e-3  # m
THETA = math.radians(5.0)
LAM = 1.006

#: Commensurate cells (w_bottom, w_top) near (5 deg, 1.006), strain <= 3e-4, chosen
#: for sizes near 1e4 .. 1e6 sites with FFT lengths free of large prime factors.
CELLS = {
    10_665: ((39, 62), (44, 58)),
    29_469: ((82, 90), (89, 82)),
    119_185: ((234, 72), (238, 51)),
    253_266: ((349, 75), (352, 44)),
    1_088_725: ((700, 240), (714, 177)),
}

#: label -> Relaxation.  "euler-stiffness" is the paper's scheme; "fire" the default;
#: "lbfgs" the opt-in quasi-Newton solver (fftpillar.relax.lbfgs).
SOLVERS = {
    "euler-stiffness": dict(solver="euler", form="stiffness", precondition="none"),
    "euler-compliance": dict(solver="euler", form="compliance", precondition="none"),
    "euler-compliance-pair": dict(solver="euler", form="compliance", precondition="pair"),
    "fire-stiffness": dict(solver="fire", form="stiffness", precondition="none"),
    "fire-compliance": dict(solver="fire", form="compliance", precondition="none"),
    "fire-stiffness-pair": dict(solver="fire", form="stiffness", precondition="pair"),
    "fire-compliance-pair": dict(solver="fire", form="compliance", precondition="pair"),
    "lbfgs-compliance-pair": dict(solver="lbfgs", form="compliance", precondition="pair"),
    "lbfgs-stiffness-pair": dict(solver="lbfgs", form="stiffness", precondition="pair"),
}
BEST = "fire-compliance-pair"
REFERENCE = "euler-stiffness"
#: The default Relaxation ("auto": Euler with the pair mass weighting for the laws
#: that release abruptly, rod and bending; FIRE for the beam law), and the same with
#: the fused compliance updates of fftpillar.model turned off (every state
#: transformed: two transform pairs per layer and iteration instead of one),
#: measured side by side in one run.
AUTO, UNFUSED = "auto", "auto-unfused"
SOLVERS[AUTO] = {}
SOLVERS[UNFUSED] = {}
#: Pair laws of ``--law``: the beam law of the committed records, the former default
#: (bending) and the default law (rod, its bases on the benchmark's 1 mm layers).
LAWS = {"beam": lambda: fp.BeamLaw(h_c=H_C), "bending": lambda: fp.BendingLaw(h_c=H_C),
        "rod": lambda: fp.RodLaw(h_c=H_C, thickness=THICKNESS)}


#: Strain tolerance of the min_sites cells [choice: that of the legacy cells' search;
#: the benchmark measures speed, and every cell is a (5 deg, 1.006) approximant].
MIN_SITES_TOL = 1e-3
#: Sizes of the min_sites cells, one per legacy size.
MIN_SITES = {10_665: 10_000, 29_469: 30_000, 119_185: 100_000, 253_266: 250_000,
             1_088_725: 1_000_000}


def build(sites, cells="min_sites", law="beam"):
    if cells == "legacy":
        wb, wt = CELLS[sites]
        iface = fp.Interface.periodic(A, radius=R, height=HP, theta=THETA, lam=LAM,
                                      supercell=(wb, wt), tol=1e-3)
    else:
        iface = fp.Interface.periodic(A, radius=R, height=HP, theta=THETA, lam=LAM,
                                      min_sites=MIN_SITES[sites], tol=MIN_SITES_TOL)
    model = Model(iface, LAWS[law](), fp.Material(thickness=THICKNESS), mode="fft")
    return model


def _pair_timer(shape, threads, effort):
    """A call running one planned batched rfft2 + irfft2 of a (2, d1, d2) array."""
    m1, m2 = shape
    real = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    spec = pyfftw.empty_aligned((2, m1, m2 // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=(effort,), threads=threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=(effort, "FFTW_DESTROY_INPUT"), threads=threads)
    real[...] = np.random.default_rng(0).standard_normal(real.shape)
    return lambda: (fwd.execute(), bwd.execute())


def floor_times(model, budget_s=0.5):
    """(floor, grid) seconds: the bare transform pair on smooth grids of the layers'
    sizes and on the layers' own grids, each summed over both layers; best of
    alternating repetitions (>= 5, about ``budget_s``), the substrates' threads and
    planner effort."""
    smooth, own = [], []
    for sub in (model.top_substrate, model.bottom_substrate):
        shape = (1, smooth_length(sub.n_sites))
        smooth.append(_pair_timer(shape, sub.threads, sub.planner_effort))
        own.append(sub.bare_transforms)
    best = [math.inf] * 4
    start, reps = time.perf_counter(), 0
    while reps < 5 or (time.perf_counter() - start < budget_s and reps < 1000):
        for k, fn in enumerate(smooth + own):
            t = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t)
        reps += 1
    return best[0] + best[1], best[2] + best[3]


def with_threads(model, threads):
    """The model with ``threads`` (its substrates shared), or the model itself when
    the library has no threads setting (an older version)."""
    if threads is None or not hasattr(model, "_layers"):
        return model
    if hasattr(model, "with_threads"):
        return model.with_threads(threads)
    m = copy.copy(model)
    m.threads = int(threads)
    m._layers = resources.LayerRunner.for_substrates(
        m.threads, (m.top_substrate, m.bottom_substrate))
    return m


def equilibrate(model):
    """The common starting equilibrium at Y = 0 (tighter than the default tolerance)."""
    rel = Relaxation(ftol=0.1 * model.default_ftol())
    return list(islide(model, Drive(travel=0.0, step=A / 100), rel))[-1]


def _slide(model, start, rel, n_inc, label):
    """The increments of one record, with the fused compliance updates off for
    :data:`UNFUSED` (an older library without them is left as it is)."""
    import fftpillar.model as model_module
    refresh = getattr(model_module, "REFRESH_EVERY", None)
    if label == UNFUSED and refresh is not None:
        model_module.REFRESH_EVERY = 0
    try:
        return list(islide(model, Drive(travel=n_inc * A / 100, step=A / 100), rel,
                           state=start.state))
    finally:
        if refresh is not None:
            model_module.REFRESH_EVERY = refresh


def run(model, start, label, n_inc, threads=None, **extra):
    model = with_threads(model, threads)
    rel = Relaxation(**SOLVERS[label], **extra)
    applications = [0, 0]            # one counter per layer: each on its own thread
    for k, sub in enumerate((model.top_substrate, model.bottom_substrate)):
        def counted(kern, f, _apply=sub._apply, _k=k):
            applications[_k] += 1
            return _apply(kern, f)
        sub._apply = counted
    parts = Parts().attach(fp, model)         # per-part timers (< 1 % overhead)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        incs = _slide(model, start, rel, n_inc, label)
    finally:
        parts.detach()
        for sub in (model.top_substrate, model.bottom_substrate):
            del sub._apply                      # the class's method again
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    floor, grid = floor_times(model)
    per_it = wall / max(1, sum(int(i.iterations) for i in incs))
    sc = model.interface.supercell
    return {
        **SOLVERS[label], **extra, "solver": label, "law": type(model.law).__name__,
        "resolved_solver": resolve_solver(rel, model),
        "sites": model.n_top + model.n_bottom, "n_top": model.n_top,
        "n_bottom": model.n_bottom,
        "theta_deg": math.degrees(model.interface.theta), "lam": model.interface.lam,
        "increments": len(incs),
        "iterations": [int(i.iterations) for i in incs],
        "iterations_per_increment": float(np.mean([i.iterations for i in incs])),
        "seconds_per_increment": wall / len(incs),
        "seconds_per_iteration": per_it,
        "floor_seconds_per_iteration": floor,
        "floor_ratio": per_it / floor,
        "applications_per_iteration": sum(applications) / max(
            1, sum(int(i.iterations) for i in incs)),
        "grid_seconds": grid,
        "w_bottom": list(sc.w_bottom), "w_top": list(sc.w_top), "strain": sc.strain,
        "grid_bottom": list(sc.grid_bottom), "grid_top": list(sc.grid_top),
        "fft_cost_model": sc.fft_cost,
        "threads": getattr(model, "threads", model.top_substrate.threads),
        "fftw_threads": model.top_substrate.threads,
        "layers_concurrent": bool(getattr(getattr(model, "_layers", None), "concurrent",
                                          False)),
        "loadavg": list(os.getloadavg()),
        "planner": model.top_substrate.planner_effort,
        "all_converged": all(i.converged for i in incs),
        "shear_stress_last": incs[-1].shear_stress,
        "peak_bytes": int(peak),
        "parts_ms_per_iteration": parts.per_iteration(
            wall, sum(int(i.iterations) for i in incs)),
        "searches_per_increment": parts.calls.get("search:find_pairs", 0) / len(incs),
    }


def best_of_repeats(model, start, labels, n_inc, repeats):
    """Per ``(label, threads)``, the least wall time of the same ``n_inc`` increments
    relaxed ``repeats`` times, alternating (so that every one sees the same machine
    load; the minimum discards the repetitions a busy machine slowed):
    ``{(label, threads): (seconds, iterations)}``.  The relaxation is deterministic,
    so every repetition does the same work."""
    best = {key: (math.inf, 0) for key in labels}
    for _ in range(repeats):
        for label, threads in labels:
            rel = Relaxation(**SOLVERS[label])
            t0 = time.perf_counter()
            incs = _slide(with_threads(model, threads), start, rel, n_inc, label)
            wall = time.perf_counter() - t0
            its = sum(int(i.iterations) for i in incs)
            if wall < best[label, threads][0]:
                best[label, threads] = (wall, its)
    return best


def slide_record(model, start, n_inc):
    rec = run(model, start, BEST, n_inc)
    rec["solver"] = BEST + " (slide)"
    rec["slide_seconds"] = rec["seconds_per_increment"] * rec["increments"]
    return rec


def table(records):
    head = (f"{'solver':28s} {'cells':>9s} {'thr':>3s} {'sites':>9s} {'inc':>4s} {'it/inc':>8s} "
            f"{'s/inc':>8s} {'ms/it':>7s} {'floor':>6s} {'grid':>6s} {'f.ratio':>7s} "
            f"{'ops/it':>6s} {'best':>6s} "
            f"{'peak MB':>8s} {'ratio':>6s}")
    lines = [head, "-" * len(head)]
    ref = {(r["cells"], r["sites"]): r["iterations_per_increment"] for r in records
           if r["solver"] == REFERENCE}
    for r in records:
        ratio = ref.get((r["cells"], r["sites"]))
        ratio = f"{ratio / r['iterations_per_increment']:6.1f}" if ratio else "     -"
        lines.append(f"{r['solver']:28s} {r['cells']:>9s} {r['threads']:3d} {r['sites']:9d} "
                     f"{r['increments']:4d} {r['iterations_per_increment']:8.1f} "
                     f"{r['seconds_per_increment']:8.2f} "
                     f"{r['seconds_per_iteration'] * 1e3:7.2f} "
                     f"{r['floor_seconds_per_iteration'] * 1e3:6.2f} "
                     f"{r['grid_seconds'] * 1e3:6.2f} {r['floor_ratio']:7.1f} "
                     f"{r['applications_per_iteration']:6.2f} "
                     f"{r.get('best_floor_ratio', math.nan):6.1f} "
                     f"{r['peak_bytes'] / 2**20:8.0f} {ratio}")
    lines += ["", f"{'ms per iteration by part':28s} {'cells':>9s} {'thr':>3s} {'sites':>9s} "
              + " ".join(f"{p:>10s}" for p in PARTS) + f" {'srch/inc':>8s}"]
    for r in records:
        parts = r.get("parts_ms_per_iteration", {})
        lines.append(f"{r['solver']:28s} {r['cells']:>9s} {r['threads']:3d} {r['sites']:9d} "
                     + " ".join(f"{parts.get(p, math.nan):10.2f}" for p in PARTS)
                     + f" {r.get('searches_per_increment', math.nan):8.1f}")
    return "\n".join(lines)


def _command(script, argv):
    """The command line, with the file arguments reduced to their names (the JSON
    is committed: no paths of the machine that ran it)."""
    args = list(argv if argv is not None else sys.argv[1:])
    for k in range(1, len(args)):
        if args[k - 1] in ('--out',):
            args[k] = os.path.basename(args[k])
    return " ".join(["python benchmarks/" + script] + args)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="Euler and the default solver at ~1e4 pillars only")
    ap.add_argument("--floor", action="store_true",
                    help="the default solver at >= 1e5 pillars, min_sites and legacy cells")
    ap.add_argument("--cells", choices=("min_sites", "legacy"), default="min_sites",
                    help="cells asked for by size (default) or the hand-picked ones")
    ap.add_argument("--law", choices=sorted(LAWS), default="beam",
                    help="pair law (default beam, that of the committed records; "
                         "rod is the library's default law, bending the former)")
    ap.add_argument("--increments", type=int, default=None,
                    help="increments per record of --floor (default 3)")
    ap.add_argument("--repeats", type=int, default=0,
                    help="--floor: also relax the first increment this many times per "
                         "solver, alternating, and report the least time per iteration "
                         "(best_seconds_per_iteration, best_floor_ratio)")
    ap.add_argument("--threads", type=int, nargs="+", default=None,
                    help="--floor: the model's threads to measure each solver at, "
                         "alternating (default: the library's default)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "relax.json"))
    args = ap.parse_args(argv)
    kinds = [args.cells]
    if args.quick:
        plan = [(10_665, [REFERENCE, BEST], 3)]
        slide_sites, slide_inc, skins = None, 0, []
    elif args.floor:
        # the default solver of the law, with and without the fused updates,
        # alternating (twice each) so that both see the same machine load
        plan = [(119_185, [UNFUSED, AUTO, UNFUSED, AUTO], args.increments or 3)]
        slide_sites, slide_inc, skins = None, 0, []
        kinds = ["min_sites", "legacy"]
    else:
        every = list(SOLVERS)
        fast = [s for s in SOLVERS if s.startswith(("fire", "lbfgs"))]
        plan = [(10_665, every, 5), (29_469, every, 3), (119_185, [REFERENCE] + fast, 2),
                (253_266, [BEST, "fire-stiffness", "lbfgs-stiffness-pair"], 2),
                (1_088_725, [BEST, "lbfgs-stiffness-pair"], 2)]
        slide_sites, slide_inc, skins = 119_185, 100, [0.0, 0.1 * R, 0.2 * R, 0.5 * R]
    records = []
    t_start = time.perf_counter()
    for (sites, labels, n_inc), cells in [(p, k) for p in plan for k in kinds]:
        t0 = time.perf_counter()
        model = build(sites, cells, args.law)
        start = equilibrate(model)
        print(f"# {cells} {model.n_top + model.n_bottom} sites: cell built and "
              f"equilibrated in {time.perf_counter() - t0:.1f} s ({start.iterations} "
              "iterations)", file=sys.stderr, flush=True)
        thread_counts = args.threads if args.floor and args.threads else [None]
        for label in labels:
            for threads in thread_counts:
                rec = run(model, start, label, n_inc, threads=threads)
                rec["cells"] = cells
                records.append(rec)
                print(f"# {label} threads={rec['threads']} {sites}: {rec['iterations']} "
                      f"{rec['seconds_per_increment']:.2f} s/inc", file=sys.stderr,
                      flush=True)
        if args.floor and args.repeats:
            keys = sorted({(label, t) for label in labels for t in thread_counts},
                          key=lambda k: (k[0], k[1] or 0))
            best = best_of_repeats(model, start, keys, 1, args.repeats)
            for rec in records:
                key = (rec["solver"], rec["threads"] if args.threads else None)
                if rec["cells"] == cells and key in best:
                    wall, its = best[key]
                    rec["best_seconds_per_iteration"] = wall / max(1, its)
                    rec["best_floor_ratio"] = wall / max(1, its) / \
                        rec["floor_seconds_per_iteration"]
                    rec["repeats"] = args.repeats
        if sites == slide_sites:
            for skin in skins:
                rec = run(model, start, BEST, 5, skin=skin)
                rec["cells"] = cells
                rec["solver"] = f"{BEST} skin={skin / R:.1f}R"
                records.append(rec)
                print(f"# skin {skin / R:.1f} R: {rec['seconds_per_increment']:.2f} s/inc",
                      file=sys.stderr, flush=True)
            rec = slide_record(model, start, slide_inc)
            rec["cells"] = cells
            records.append(rec)
            print(f"# slide of {slide_inc} increments: {rec['slide_seconds']:.0f} s",
                  file=sys.stderr, flush=True)
        del model, start
    text = table(records)
    print(text)
    result = {
        "benchmark": "relax", "quick": args.quick, "floor": args.floor,
        "command": _command("bench_relax.py", argv),
        "loadavg_end": list(os.getloadavg()),
        "machine": machine_info(),
        "settings": {"spacing": A, "radius": R, "height": HP, "h_c": H_C,
                     "thickness": THICKNESS, "theta_deg": 5.0, "lam": LAM,
                     "step": A / 100, "mode": "fft", "law": args.law},
        "max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "total_seconds": time.perf_counter() - t_start,
        "records": records,
        "table": text,
    }
    out = results_path(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fio.write_json(out, result)


if __name__ == "__main__":
    main()
