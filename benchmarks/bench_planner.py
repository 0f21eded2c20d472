"""Benchmark of FFTW's planner efforts on the substrate's transforms (issue 3).

Usage::

    python benchmarks/bench_planner.py [--quick] [--output PATH]

For each real grid (M1, M2) and thread count (1, 2), the batched pair of transforms
an :class:`~fftpillar.fftsubstrate.FFTSubstrate` applies (rfft2 and irfft2 of both
components, shape (2, M1, M2)) is planned with ``FFTW_ESTIMATE`` and with
``FFTW_MEASURE`` (wisdom forgotten before each plan) and both are timed side by side,
alternately, in one loop.  One record per grid and thread count: ``grid``,
``threads``, ``estimate_s``, ``measure_s``, ``measure_plan_s`` (planning time of
MEASURE, which the wisdom file saves on later runs), ``estimate_over_measure``.

Grids: the even padded boxes of open patches (64^2 to 1024^2), periodic L x L cells
(45^2, 89^2, 127^2: odd and prime sides), and the elongated Smith-normal-form grids of
tilted cells (1 x 1609, 3 x 219).  Writes ``benchmarks/results/planner.json``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pyfftw

from fftpillar import io as fio
from _common import machine_info

FULL_GRIDS = ((64, 64), (45, 45), (89, 89), (127, 127), (256, 256), (338, 338),
              (512, 512), (1024, 1024), (1, 1609), (3, 219))
QUICK_GRIDS = ((64, 64), (89, 89), (256, 256))


def _plan(shape, effort, threads):
    m1, m2 = shape
    real = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    spec = pyfftw.empty_aligned((2, m1, m2 // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    pyfftw.forget_wisdom()
    t = time.perf_counter()
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=(effort,), threads=threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=(effort, "FFTW_DESTROY_INPUT"), threads=threads)
    plan_s = time.perf_counter() - t
    real[...] = np.random.default_rng(0).standard_normal(real.shape)
    return (lambda: (fwd.execute(), bwd.execute())), plan_s


def bench_one(shape, threads, budget_s):
    est, _ = _plan(shape, "FFTW_ESTIMATE", threads)
    mea, plan_s = _plan(shape, "FFTW_MEASURE", threads)
    best = [np.inf, np.inf]
    start, reps = time.perf_counter(), 0
    while reps < 5 or (time.perf_counter() - start < budget_s and reps < 5000):
        for i, fn in enumerate((est, mea)):
            t = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t)
        reps += 1
    return {"grid": list(shape), "threads": threads, "estimate_s": best[0],
            "measure_s": best[1], "measure_plan_s": plan_s,
            "estimate_over_measure": best[0] / best[1], "reps": reps}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="three grids (< 20 s)")
    parser.add_argument("--output", default=os.path.join(os.path.dirname(__file__),
                                                         "results", "planner.json"))
    args = parser.parse_args(argv)
    grids = QUICK_GRIDS if args.quick else FULL_GRIDS
    budget = 0.3 if args.quick else 1.0
    t0 = time.perf_counter()
    header = (f"{'grid':>10s} {'threads':>7s} {'estimate_s':>11s} {'measure_s':>10s} "
              f"{'est/meas':>8s} {'plan_s':>7s}")
    print(header)
    print("-" * len(header))
    records = []
    for shape in grids:
        for threads in (1, 2):
            rec = bench_one(shape, threads, budget)
            records.append(rec)
            print(f"{'x'.join(map(str, shape)):>10s} {threads:7d} {rec['estimate_s']:11.3g} "
                  f"{rec['measure_s']:10.3g} {rec['estimate_over_measure']:8.2f} "
                  f"{rec['measure_plan_s']:7.2f}", flush=True)
    ratios = np.array([r["estimate_over_measure"] for r in records])
    total = time.perf_counter() - t0
    print(f"\nESTIMATE / MEASURE time: median {np.median(ratios):.2f}, "
          f"range {ratios.min():.2f}-{ratios.max():.2f}; total {total:.1f} s")
    out = {"command": "python benchmarks/bench_planner.py" + (" --quick" if args.quick
                                                                else ""),
           "quick": args.quick, "total_s": total,
           "machine": machine_info(),
           "records": records}
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    fio.write_json(args.output, out)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
