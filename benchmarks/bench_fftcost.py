"""Calibration of the FFT cost model that ranks periodic cells (issue 13, item 2).

Usage::

    python benchmarks/bench_fftcost.py [--quick] [--output PATH]
    python benchmarks/bench_fftcost.py --refit benchmarks/results/fftcost.json

The periodic search of :func:`fftpillar.supercell.find_supercell` with ``min_sites``
ranks commensurate cells by a modelled cost of the transforms on their
Smith-normal-form grids (:func:`fftpillar.fftgrid.fft_cost`): per grid point,

    t / (d1 d2) = c0 + sum over the prime factors p of d1 d2 (with multiplicity) of w(p)

(seconds per point of one batched rfft2 + irfft2 of both components, the pair an
:class:`~fftpillar.fftsubstrate.FFTSubstrate` application runs).  This script
measures that pair with pyfftw (``FFTW_MEASURE``, one thread, the substrate's split
layout) on a set of grids whose lengths are products of one prime ``p`` with powers
of 2 (and a few mixed ones), fits ``c0`` and ``w(p)`` by non-negative least squares,
fits (relative errors) the large-prime law ``w(p) = min(slope * p, cap)`` (slope on
the primes 17 .. 53, cap the median up to 127; the weights of the larger primes,
Rader-type transforms, are printed for ``FFT_HUGE_PRIME_WEIGHT``, which is set
above their median because odd prime lengths were measured up to 660 ns per
point), and prints the table.  The fitted
values are the constants ``FFT_C0``, ``FFT_PRIME_WEIGHTS``,
``FFT_LARGE_PRIME_SLOPE`` and ``FFT_LARGE_PRIME_CAP`` of ``fftpillar/fftgrid.py`` (copied by hand; the model only
ranks cells, so a calibration that is off by tens of per cent changes little).
Writes ``benchmarks/results/fftcost.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import pyfftw
from scipy.optimize import nnls

from fftpillar import io as fio
from fftpillar.fftgrid import fft_cost
from _common import machine_info

SMALL = (2, 3, 5, 7, 11, 13)
LARGE = (17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 61, 71, 83, 101, 109, 127)
QUICK_LARGE = (17, 37, 53, 101)
MID_PRIME = 53             # largest prime of the linear law w = slope * p
POINTS = 1 << 15           # ~32k points per grid: in cache-ish, well above overheads


def _factor(n):
    out = {}
    p = 2
    while p * p <= n:
        while n % p == 0:
            out[p] = out.get(p, 0) + 1
            n //= p
        p += 1
    if n > 1:
        out[n] = out.get(n, 0) + 1
    return out


def grids(large):
    """Test grids (d1, d2): one odd prime times powers of two, some mixed, some 2-D."""
    out = []
    for p in SMALL + tuple(large):
        k = max(0, int(round(np.log2(POINTS / p))))
        out.append((1, p * 2 ** k))
        if p > 2:
            out.append((1, p * p * 2 ** max(0, k - int(round(np.log2(p))))))
            out.append((p, 2 ** k))
    out += [(1, 3 * 5 * 7 * 2 ** 8), (1, 3 ** 4 * 5 * 2 ** 6), (15, 2205), (17, 3485),
            (18, 3330), (1, 11 * 13 * 2 ** 8), (24, 1440), (35, 1000)]
    # Rader-type lengths (prime factors far above 127), for FFT_HUGE_PRIME_WEIGHT
    out += [(1, 1009 * 32), (1, 4099 * 8), (1, 10007 * 4), (1, 25169), (1, 2 * 25169),
            (1, 2 * 63713)]
    return sorted(set(out))


def time_pair(shape, budget_s, threads=1):
    """Best time, s, of one planned rfft2 + irfft2 of a (2, d1, d2) array."""
    m1, m2 = shape
    real = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    spec = pyfftw.empty_aligned((2, m1, m2 // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    flags = ("FFTW_MEASURE",)
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=flags, threads=threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=flags + ("FFTW_DESTROY_INPUT",), threads=threads)
    real[...] = np.random.default_rng(0).standard_normal(real.shape)
    best, start, reps = np.inf, time.perf_counter(), 0
    while reps < 5 or (time.perf_counter() - start < budget_s and reps < 2000):
        t = time.perf_counter()
        fwd.execute()
        bwd.execute()
        best = min(best, time.perf_counter() - t)
        reps += 1
    return best


def _command(script, argv):
    """The command line, with the file arguments reduced to their names (the JSON
    is committed: no paths of the machine that ran it)."""
    args = list(argv if argv is not None else sys.argv[1:])
    for k in range(1, len(args)):
        if args[k - 1] in ('--output', '--refit'):
            args[k] = os.path.basename(args[k])
    return " ".join(["python benchmarks/" + script] + args)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer primes, shorter timing")
    ap.add_argument("--output", default=os.path.join(os.path.dirname(__file__), "results",
                                                     "fftcost.json"))
    ap.add_argument("--refit", metavar="JSON",
                    help="no timing: refit the measurements stored in an earlier "
                         "run's JSON (its records' measured_s_per_point)")
    args = ap.parse_args(argv)
    large = QUICK_LARGE if args.quick else LARGE
    budget = 0.05 if args.quick else 0.2
    if args.refit:
        with open(args.refit) as fh:
            old = json.load(fh)
        measured = {tuple(r["grid"]): r["measured_s_per_point"] for r in old["records"]}
        shapes = sorted(measured)
        machine = old["machine"]
    else:
        shapes = grids(large)
        machine = machine_info()
    primes = sorted({p for s in shapes for n in s for p in _factor(n)})
    rows, times = [], []
    for shape in shapes:
        npts = shape[0] * shape[1]
        if args.refit:
            t = measured[shape] * npts
        else:
            t = time_pair(shape, budget)
            print(f"# {shape}: {t * 1e3:.3f} ms, {t / npts * 1e9:.2f} ns/point",
                  file=sys.stderr, flush=True)
        fac = _factor(npts)
        rows.append([1.0] + [float(fac.get(p, 0)) for p in primes])
        times.append(t / npts)
    A, b = np.array(rows), np.array(times)
    # relative least squares: every grid counts alike, smooth (fast) ones included
    coef, _ = nnls(A / b[:, None], np.ones_like(b))
    c0, w = coef[0], dict(zip(primes, coef[1:]))
    # large primes: generic butterflies, w ~ slope * p, up to p ~ 53; beyond, FFTW's
    # other algorithms keep the cost near a plateau (the cap)
    mid = np.array([p for p in primes if 13 < p <= MID_PRIME], dtype=float)
    wmid = np.array([w[int(p)] for p in mid])
    slope = float(mid @ wmid / (mid @ mid)) if mid.size else float("nan")
    top = [w[p] for p in primes if MID_PRIME < p <= 127]
    cap = float(np.median(top)) if top else float("nan")
    huge = [w[p] for p in primes if p > 127]
    fitted = A @ coef
    records = []
    for shape, t, f in zip(shapes, b, fitted):
        model = fft_cost(shape) / (shape[0] * shape[1])
        records.append({"grid": list(shape), "measured_s_per_point": float(t),
                        "fit_s_per_point": float(f),
                        "model_s_per_point": float(model)})
    head = f"{'grid':>14s} {'measured':>9s} {'fit':>9s} {'model':>9s}   (ns per point)"
    lines = [head, "-" * len(head)]
    for r in records:
        lines.append(f"{str(tuple(r['grid'])):>14s} {r['measured_s_per_point'] * 1e9:9.2f} "
                     f"{r['fit_s_per_point'] * 1e9:9.2f} {r['model_s_per_point'] * 1e9:9.2f}")
    lines.append(f"c0 = {c0 * 1e9:.3f} ns; w(p) ns: " + ", ".join(
        f"{p}: {w[p] * 1e9:.3f}" for p in primes) + f"; slope(13 < p <= {MID_PRIME}) = "
        f"{slope * 1e9:.4f} ns; cap({MID_PRIME} < p <= 127) = {cap * 1e9:.2f} ns" + (
        f"; p > 127: {min(huge) * 1e9:.0f} .. {max(huge) * 1e9:.0f} ns" if huge else ""))
    text = "\n".join(lines)
    print(text)
    fio.write_json(args.output, {
        "benchmark": "fftcost", "quick": args.quick,
        "command": _command("bench_fftcost.py", argv),
        "measured_by": old.get("command", "") if args.refit else "this run",
        "machine": machine,
        "threads": 1, "planner": "FFTW_MEASURE",
        "c0_s_per_point": float(c0),
        "prime_weights_s_per_point": {str(p): float(w[p]) for p in primes},
        "large_prime_slope_s_per_point": slope,
        "large_prime_cap_s_per_point": cap,
        "huge_prime_weights_s_per_point": [float(x) for x in huge],
        "records": records, "table": text,
    })


if __name__ == "__main__":
    main()
