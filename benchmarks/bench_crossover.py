"""The dense / FFT crossover behind ``[substrate] mode = "auto"`` (issue 23).

Usage::

    python benchmarks/bench_crossover.py [--quick] [--output PATH] [--increments K]

For open patches of the paper's small case (a = 20 um, R = 5 um, h_p = 16 um, PDMS
G = 0.67 MPa on half-spaces, theta = 5 deg, lambda = 1.006, bending law at
h_c = 8 um, the default relaxation) of growing size, k x k top over about
1.86 k x 1.86 k bottom pillars (the small example is k = 14), the same short
slide runs in both modes:

``build_s``
    Building the model (:class:`fftpillar.Model`): dense matrices and their
    Cholesky factors; FFT planning (``FFTW_MEASURE``, a fresh wisdom file and
    kernel cache, as in a first run) and kernels, s.
``slide_s``, ``per_increment_s``
    The slide of ``--increments`` increments of 0.5 um after the start (the
    dense eigen-decomposition of the mass weighting is made in its first
    increment and counted there), s, and its mean per increment.
``run21_s``
    ``build_s + 21 * per_increment_s``: a run as long as the small example's.

Both modes first slide a 2 x 2 over 4 x 4 case once, untimed (numba compiles its
loops on first use).  The crossover printed at the end is the smallest total number of sites
(top + bottom) from which FFT is faster on ``run21_s``, and every larger size
measured agrees.  Writes ``benchmarks/results/crossover.json`` (atomically).
The machine is shared: the record holds the load average, and the dense
products run on one BLAS thread (:class:`fftpillar.substrate.MatrixSubstrate`).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import fftpillar as fp
from fftpillar import io as fio
from fftpillar import sliding

from _common import machine_info

HERE = Path(__file__).resolve().parent
SIZES = ((3, 6), (5, 9), (7, 13), (10, 18), (14, 26))
QUICK = ((3, 6), (7, 13), (14, 26))


def one(top, bottom, mode, increments, cache) -> dict:
    """Build and slide one case in one mode; the timings (s)."""
    a = 20e-6
    iface = fp.Interface.open((top, top), (bottom, bottom), a, radius=5e-6, height=16e-6,
                              theta=math.radians(5.0), lam=1.006)
    law = fp.BendingLaw(h_c=8e-6)
    opts = None
    if mode == "fft":
        opts = {"cache_dir": str(cache), "wisdom_file": str(cache / "wisdom.json")}
    t0 = time.perf_counter()
    model = fp.Model(iface, law, fp.Material(), mode=mode, substrate_options=opts)
    t1 = time.perf_counter()
    drive = fp.Drive(travel=increments * 0.5e-6, step=0.5e-6)
    result = sliding.collect(sliding.islide(model, drive, fp.Relaxation()))
    t2 = time.perf_counter()
    n = len(result.drive)
    return {"build_s": t1 - t0, "slide_s": t2 - t1, "increments": n,
            "per_increment_s": (t2 - t1) / n, "friction_pa": float(result.shear_stress[-1]),
            "run21_s": (t1 - t0) + 21 * (t2 - t1) / n}


def crossover(records) -> int | None:
    """Smallest total sites from which FFT wins ``run21_s`` at every larger size."""
    best = None
    for rec in sorted(records, key=lambda r: r["sites"], reverse=True):
        if rec["fft"]["run21_s"] < rec["dense"]["run21_s"]:
            best = rec["sites"]
        else:
            break
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="three sizes only")
    ap.add_argument("--increments", type=int, default=4,
                    help="increments slid after the start (default 4)")
    ap.add_argument("--output", default=str(HERE / "results" / "crossover.json"))
    args = ap.parse_args(argv)
    start = time.perf_counter()
    records = []
    print(f"{'top':>5} {'bottom':>6} {'sites':>6} | {'dense build':>11} {'per inc':>9} "
          f"{'21 inc':>8} | {'fft build':>9} {'per inc':>9} {'21 inc':>8} | faster")
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("dense", "fft"):          # warm up: numba compiles on first use
            one(2, 4, mode, 1, Path(tmp))
        for top, bottom in (QUICK if args.quick else SIZES):
            rec = {"top": [top, top], "bottom": [bottom, bottom],
                   "sites": top * top + bottom * bottom}
            for mode in ("dense", "fft"):
                rec[mode] = one(top, bottom, mode, args.increments, Path(tmp))
            d, f = rec["dense"], rec["fft"]
            rec["faster"] = "fft" if f["run21_s"] < d["run21_s"] else "dense"
            rec["relative_difference"] = abs(f["friction_pa"] - d["friction_pa"]) / max(
                abs(d["friction_pa"]), 1e-300)
            records.append(rec)
            print(f"{top:>5} {bottom:>6} {rec['sites']:>6} | {d['build_s']:>10.3f}s "
                  f"{d['per_increment_s']:>8.4f}s {d['run21_s']:>7.2f}s | "
                  f"{f['build_s']:>8.3f}s {f['per_increment_s']:>8.4f}s "
                  f"{f['run21_s']:>7.2f}s | {rec['faster']}", flush=True)
    cross = crossover(records)
    print(f"crossover: FFT faster from {cross} sites (top + bottom) up" if cross else
          "crossover: dense faster at every size measured")
    out = {"command": "python benchmarks/bench_crossover.py" + (" --quick" * args.quick),
           "increments": args.increments, "total_s": time.perf_counter() - start,
           "machine": machine_info(), "crossover_sites": cross, "records": records}
    path = Path(args.output)
    path.parent.mkdir(parents=True, exist_ok=True)
    fio.write_json(path, out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
