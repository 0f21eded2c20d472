"""Relaxation benchmark (issue 4): iterations and seconds per increment, peak memory.

Periodic cells near the theta = 5 deg, lam = 1.006 approximant, one distinct
commensurate cell per size (not repeats of one cell: a repeated cell started at rest
stays in the small cell's subspace and would make the iteration count trivially
size-independent), mode="fft", 1 mm bonded layers, beam law h_c = 8 um, dY = a/100,
default tolerance 1e-6 k_sii R.  Every solver starts from the same equilibrium at
Y = 0 and relaxes the same increments; the table reports their mean.

Usage::

    python benchmarks/bench_relax.py            # full run (~15 min on 2 cores)
    python benchmarks/bench_relax.py --quick    # Euler and the default at ~1e4 (< 2 min)

Prints a table and writes benchmarks/results/relax.json: one record per solver and
size with ``solver``, ``sites`` (top + bottom pillars), ``iterations_per_increment``,
``seconds_per_increment``, ``peak_bytes`` (tracemalloc peak of the relaxation,
numpy and FFTW buffers included), plus the realised cell and the run settings.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import sys
import time
import tracemalloc

import numpy as np

import fftpillar as fp
from fftpillar import io as fio
from fftpillar.model import Model
from fftpillar.sliding import Drive, Relaxation, islide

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


def build(sites):
    wb, wt = CELLS[sites]
    iface = fp.Interface.periodic(A, radius=R, height=HP, theta=THETA, lam=LAM,
                                  supercell=(wb, wt), tol=1e-3)
    model = Model(iface, fp.BeamLaw(h_c=H_C), fp.Material(thickness=THICKNESS),
                  mode="fft")
    return model


def equilibrate(model):
    """The common starting equilibrium at Y = 0 (tighter than the default tolerance)."""
    rel = Relaxation(ftol=0.1 * model.default_ftol())
    return list(islide(model, Drive(travel=0.0, step=A / 100), rel))[-1]


def run(model, start, label, n_inc, **extra):
    rel = Relaxation(**SOLVERS[label], **extra)
    tracemalloc.start()
    t0 = time.perf_counter()
    incs = list(islide(model, Drive(travel=n_inc * A / 100, step=A / 100), rel,
                       state=start.state))
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        **SOLVERS[label], **extra, "solver": label,
        "sites": model.n_top + model.n_bottom, "n_top": model.n_top,
        "n_bottom": model.n_bottom,
        "theta_deg": math.degrees(model.interface.theta), "lam": model.interface.lam,
        "increments": len(incs),
        "iterations": [int(i.iterations) for i in incs],
        "iterations_per_increment": float(np.mean([i.iterations for i in incs])),
        "seconds_per_increment": wall / len(incs),
        "all_converged": all(i.converged for i in incs),
        "shear_stress_last": incs[-1].shear_stress,
        "peak_bytes": int(peak),
    }


def slide_record(model, start, n_inc):
    rec = run(model, start, BEST, n_inc)
    rec["solver"] = BEST + " (slide)"
    rec["slide_seconds"] = rec["seconds_per_increment"] * rec["increments"]
    return rec


def table(records):
    head = (f"{'solver':28s} {'sites':>9s} {'inc':>4s} {'it/inc':>8s} {'s/inc':>8s} "
            f"{'peak MB':>8s} {'ratio':>6s}")
    lines = [head, "-" * len(head)]
    ref = {r["sites"]: r["iterations_per_increment"] for r in records
           if r["solver"] == REFERENCE}
    for r in records:
        ratio = ref.get(r["sites"])
        ratio = f"{ratio / r['iterations_per_increment']:6.1f}" if ratio else "     -"
        lines.append(f"{r['solver']:28s} {r['sites']:9d} {r['increments']:4d} "
                     f"{r['iterations_per_increment']:8.1f} "
                     f"{r['seconds_per_increment']:8.2f} {r['peak_bytes'] / 2**20:8.0f} "
                     f"{ratio}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="Euler and the default solver at ~1e4 pillars only")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "relax.json"))
    args = ap.parse_args(argv)
    if args.quick:
        plan = [(10_665, [REFERENCE, BEST], 3)]
        slide_sites, slide_inc, skins = None, 0, []
    else:
        every = list(SOLVERS)
        fast = [s for s in SOLVERS if s.startswith(("fire", "lbfgs"))]
        plan = [(10_665, every, 5), (29_469, every, 3), (119_185, [REFERENCE] + fast, 2),
                (253_266, [BEST, "fire-stiffness", "lbfgs-stiffness-pair"], 2),
                (1_088_725, [BEST, "lbfgs-stiffness-pair"], 2)]
        slide_sites, slide_inc, skins = 119_185, 100, [0.0, 0.1 * R, 0.2 * R, 0.5 * R]
    records = []
    t_start = time.perf_counter()
    for sites, labels, n_inc in plan:
        t0 = time.perf_counter()
        model = build(sites)
        start = equilibrate(model)
        print(f"# {sites} sites: cell built and equilibrated in "
              f"{time.perf_counter() - t0:.1f} s ({start.iterations} iterations)",
              file=sys.stderr, flush=True)
        for label in labels:
            rec = run(model, start, label, n_inc)
            records.append(rec)
            print(f"# {label} {sites}: {rec['iterations']} "
                  f"{rec['seconds_per_increment']:.2f} s/inc", file=sys.stderr, flush=True)
        if sites == slide_sites:
            for skin in skins:
                rec = run(model, start, BEST, 5, skin=skin)
                rec["solver"] = f"{BEST} skin={skin / R:.1f}R"
                records.append(rec)
                print(f"# skin {skin / R:.1f} R: {rec['seconds_per_increment']:.2f} s/inc",
                      file=sys.stderr, flush=True)
            rec = slide_record(model, start, slide_inc)
            records.append(rec)
            print(f"# slide of {slide_inc} increments: {rec['slide_seconds']:.0f} s",
                  file=sys.stderr, flush=True)
        del model, start
    text = table(records)
    print(text)
    result = {
        "benchmark": "relax", "quick": args.quick,
        "command": "python benchmarks/bench_relax.py" + (" --quick" if args.quick else ""),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "platform": platform.platform()},
        "settings": {"spacing": A, "radius": R, "height": HP, "h_c": H_C,
                     "thickness": THICKNESS, "theta_deg": 5.0, "lam": LAM,
                     "step": A / 100, "mode": "fft", "law": "beam"},
        "max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        "total_seconds": time.perf_counter() - t_start,
        "records": records,
        "table": text,
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    fio.write_json(args.out, result)


if __name__ == "__main__":
    main()
