"""Calibration of the FFT cost model that ranks periodic cells (issue 13, item 2).

Usage::

    python benchmarks/bench_fftcost.py [--quick] [--cells] [--rounds K] [--output PATH]
    python benchmarks/bench_fftcost.py --refit benchmarks/results/fftcost.json [--cells]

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

``--cells`` adds two checks, measured in the same run and fitted on too: the
ranking of periodic cells (:func:`cells`: each cell's two grids, measured against
the model, and per strain tolerance the measured time of the model's cheapest cell
against the measured fastest), and the padding of open patches
(:func:`open_grids`: the old rule's grid against the model's cheapest candidates
and the grid :func:`fftpillar.fftgrid.open_padded_shape` chooses); their records
also go to ``fftcost-cells.json`` beside the output.  ``--rounds K`` times every
grid K times in turn and keeps the best (the machine is shared).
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


def planned_pair(shape, threads=1):
    """A call running one planned (``FFTW_MEASURE``) rfft2 + irfft2 of a (2, d1, d2)
    array."""
    m1, m2 = shape
    real = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    spec = pyfftw.empty_aligned((2, m1, m2 // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
    flags = ("FFTW_MEASURE",)
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=flags, threads=threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=flags + ("FFTW_DESTROY_INPUT",), threads=threads)
    real[...] = np.random.default_rng(0).standard_normal(real.shape)
    return lambda: (fwd.execute(), bwd.execute())


def time_pair(shape, budget_s, threads=1, pair=None):
    """Best time, s, of one planned rfft2 + irfft2 of a (2, d1, d2) array."""
    pair = planned_pair(shape, threads) if pair is None else pair
    best, start, reps = np.inf, time.perf_counter(), 0
    while reps < 5 or (time.perf_counter() - start < budget_s and reps < 2000):
        t = time.perf_counter()
        pair()
        best = min(best, time.perf_counter() - t)
        reps += 1
    return best


#: Cells of the ranking check (``--cells``): the commensurate cells near
#: (5 deg, 1.006) of 100k .. 160k sites (top + bottom) within each strain tolerance,
#: the CELL_CHEAPEST cheapest by the model and every CELL_STRIDE-th after them up to
#: rank CELL_DEPTH (the cells a min_sites search chooses among).
CELL_THETA, CELL_LAM = np.radians(5.0), 1.006
CELL_SITES = (100_000, 160_000)
CELL_TOLS = (3e-4, 1e-3)
CELL_CHEAPEST, CELL_STRIDE, CELL_DEPTH = 12, 4, 40


def cells():
    """``[(tol, total, grid_bottom, grid_top), ...]`` of the ranking check."""
    import cmath
    from fftpillar.supercell import _candidate_cells, _snf_square_grid
    z = CELL_LAM * cmath.exp(1j * CELL_THETA)
    lo, hi = CELL_SITES
    n_lo, n_hi = int(lo / (1 + CELL_LAM**2)) - 200, int(hi / (1 + CELL_LAM**2)) + 200
    out = []
    for tol in CELL_TOLS:
        p, q, pb, qb, nt, nb, total, strain = _candidate_cells(z, CELL_LAM, n_lo, n_hi)
        seen, found = set(), []
        for i in np.flatnonzero((total >= lo) & (total <= hi) & (strain <= tol)):
            gb = _snf_square_grid(int(pb[i]), int(qb[i]))
            gt = _snf_square_grid(int(p[i]), int(q[i]))
            key = tuple(sorted((gb, gt)))
            if key not in seen:              # mirror cells: the same two grids
                seen.add(key)
                found.append((fft_cost(gb) + fft_cost(gt), int(total[i]), gb, gt))
        found.sort()
        keep = found[:CELL_CHEAPEST] + found[CELL_CHEAPEST:CELL_DEPTH:CELL_STRIDE]
        out += [(tol, total_, gb, gt) for _, total_, gb, gt in keep]
    return out


#: Open patches of the padding check (``--cells``): the built-in examples' and the
#: experiment's patches and a few squares; for each, the grid of the old rule
#: (5-smooth, even) and the OPEN_PICKS fastest by the model among the grids the
#: padding rule considers (:func:`fftpillar.fftgrid.open_padded_candidates`).
OPEN_PATCHES = ((14, 14), (26, 26), (41, 41), (57, 57), (200, 200), (233, 369),
                (100, 100), (150, 150), (300, 300))
OPEN_PICKS = 3


def open_grids():
    """``[(patch, old_grid, [candidate grids by model cost])]`` of the padding check."""
    import itertools

    from fftpillar.fftgrid import open_padded_candidates, smooth_padded_shape
    out = []
    for patch in OPEN_PATCHES:
        grids_ = sorted(itertools.product(*open_padded_candidates(patch)), key=fft_cost)
        old = smooth_padded_shape(patch)
        picks = []
        for g in grids_:                 # transposes are modelled alike: one of each
            if len(picks) < OPEN_PICKS and sorted(g) not in [sorted(h) for h in picks]:
                picks.append(g)
        out.append((patch, old, picks))
    return out


def open_table(open_list, seconds):
    """Records and table of the padding check: per patch, the measured time of the
    old rule's grid, of the model's picks, and of the grid :func:`open_padded_shape`
    chooses."""
    from fftpillar.fftgrid import open_padded_shape
    recs, lines = [], []
    head = f"{'patch':>12s} {'grid':>12s} {'meas ms':>8s} {'model ms':>8s} {'vs old':>7s}"
    lines += [head, "-" * len(head)]
    for patch, old, picks in open_list:
        chosen = open_padded_shape(patch)
        for g in dict.fromkeys([old] + picks + [chosen]):
            r = {"patch": list(patch), "grid": list(g), "measured_s": float(seconds[g]),
                 "model_s": float(fft_cost(g)),
                 "measured_over_old": float(seconds[g] / seconds[old]),
                 "old_rule": g == old, "chosen": g == chosen}
            recs.append(r)
            tag = (" old" if g == old else "") + (" chosen" if g == chosen else "")
            lines.append(f"{str(patch):>12s} {str(g):>12s} {r['measured_s'] * 1e3:8.3f} "
                         f"{r['model_s'] * 1e3:8.3f} {r['measured_over_old']:7.2f}{tag}")
    return recs, "\n".join(lines)


def _command(script, argv):
    """The command line, with the file arguments reduced to their names (the JSON
    is committed: no paths of the machine that ran it)."""
    args = list(argv if argv is not None else sys.argv[1:])
    for k in range(1, len(args)):
        if args[k - 1] in ('--output', '--refit'):
            args[k] = os.path.basename(args[k])
    return " ".join(["python benchmarks/" + script] + args)


def measure(shapes, budget, rounds):
    """``{shape: seconds}``: the best of ``rounds`` rounds over all shapes in turn
    (a busy machine slows some rounds; the minimum keeps the unhindered one)."""
    best = dict.fromkeys(shapes, np.inf)
    for k in range(rounds):
        for shape in (shapes if k % 2 == 0 else shapes[::-1]):
            best[shape] = min(best[shape], time_pair(shape, budget))
            npts = shape[0] * shape[1]
            print(f"# round {k + 1}/{rounds} {shape}: {best[shape] * 1e3:.3f} ms, "
                  f"{best[shape] / npts * 1e9:.2f} ns/point", file=sys.stderr, flush=True)
    return best


def cell_table(cell_list, seconds):
    """Records and table of the ranking check: each cell's measured transform time
    (both grids) against the model's (:func:`fft_cost`), and per tolerance the
    measured time of the model's cheapest cell against the measured fastest."""
    recs = []
    for tol, total, gb, gt in cell_list:
        t = seconds[gb] + seconds[gt]
        m = fft_cost(gb) + fft_cost(gt)
        recs.append({"tol": tol, "sites": total, "grid_bottom": list(gb),
                     "grid_top": list(gt), "measured_s": float(t), "model_s": float(m),
                     "model_over_measured": float(m / t)})
    head = (f"{'tol':>7s} {'sites':>7s} {'grid_bottom':>14s} {'grid_top':>14s} "
            f"{'meas ms':>8s} {'model ms':>8s} {'ratio':>6s}")
    lines = [head, "-" * len(head)]
    for r in recs:
        lines.append(f"{r['tol']:7.0e} {r['sites']:7d} {str(tuple(r['grid_bottom'])):>14s} "
                     f"{str(tuple(r['grid_top'])):>14s} {r['measured_s'] * 1e3:8.3f} "
                     f"{r['model_s'] * 1e3:8.3f} {r['model_over_measured']:6.2f}")
    ratios = np.array([r["model_over_measured"] for r in recs])
    summary = {"max_relative_error": float(np.abs(ratios - 1).max()),
               "within_20_percent": int(np.sum(np.abs(ratios - 1) <= 0.2)),
               "cells": len(recs), "picks": {}}
    lines.append(f"model / measured: {ratios.min():.2f} .. {ratios.max():.2f}; "
                 f"{summary['within_20_percent']} of {len(recs)} cells within 20 %")
    for tol in sorted({r["tol"] for r in recs}):
        sub = [r for r in recs if r["tol"] == tol]
        pick = min(sub, key=lambda r: r["model_s"])
        fastest = min(sub, key=lambda r: r["measured_s"])
        summary["picks"][str(tol)] = {
            "model_pick_sites": pick["sites"], "model_pick_measured_s": pick["measured_s"],
            "fastest_sites": fastest["sites"], "fastest_measured_s": fastest["measured_s"],
            "pick_over_fastest": pick["measured_s"] / fastest["measured_s"]}
        lines.append(f"tol {tol:g}: the model's pick ({pick['sites']} sites) measures "
                     f"{pick['measured_s'] / fastest['measured_s']:.2f}x the fastest "
                     f"({fastest['sites']} sites)")
    return recs, summary, "\n".join(lines)


def fit(shapes, seconds):
    """Relative non-negative least squares of ``t / n = c0 + sum w(p)`` and the
    large-prime law: ``(c0, w, slope, cap, huge, fitted per point)``."""
    primes = sorted({p for s in shapes for n in s for p in _factor(n)})
    rows, times = [], []
    for shape in shapes:
        npts = shape[0] * shape[1]
        fac = _factor(npts)
        rows.append([1.0] + [float(fac.get(p, 0)) for p in primes])
        times.append(seconds[shape] / npts)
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
    return c0, w, slope, cap, huge, A @ coef


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer primes, shorter timing")
    ap.add_argument("--cells", action="store_true",
                    help="also measure the grids of the ranking check (cells of 100k .. "
                         "160k sites, see CELL_SITES) and fit on them too")
    ap.add_argument("--calibration", metavar="JSON",
                    help="take the calibration grids' times from an earlier run's JSON "
                         "(its records) instead of timing them; time only the --cells "
                         "grids")
    ap.add_argument("--budget", type=float, default=None,
                    help="seconds of timing per grid and round (default 0.2, --quick 0.05)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="time every grid this many times, in turn (best of)")
    ap.add_argument("--output", default=os.path.join(os.path.dirname(__file__), "results",
                                                     "fftcost.json"))
    ap.add_argument("--refit", metavar="JSON",
                    help="no timing: refit the measurements stored in an earlier "
                         "run's JSON (its records' measured_s_per_point)")
    args = ap.parse_args(argv)
    large = QUICK_LARGE if args.quick else LARGE
    budget = args.budget or (0.05 if args.quick else 0.2)
    cell_list = cells() if args.cells else []
    open_list = open_grids() if args.cells else []
    extra = {g for c in cell_list for g in c[2:]} | {
        g for _, old, picks in open_list for g in [old] + picks}
    if args.refit:
        with open(args.refit) as fh:
            old = json.load(fh)
        seconds = {tuple(r["grid"]): r["measured_s_per_point"] * r["grid"][0] * r["grid"][1]
                   for r in old["records"]}
        shapes = sorted(seconds)
        machine = old["machine"]
        if not extra <= set(seconds):
            raise SystemExit(f"--refit {args.refit}: it has no measurements of the grids "
                             f"{sorted(extra - set(seconds))[:4]}...")
    else:
        machine = machine_info()
        seconds = {}
        if args.calibration:
            with open(args.calibration) as fh:
                old = json.load(fh)
            seconds = {tuple(r["grid"]): r["measured_s_per_point"] * r["grid"][0]
                       * r["grid"][1] for r in old["records"]}
            machine = {"calibration": old.get("machine"), "cells": machine}
            timed = sorted(extra - set(seconds))
        else:
            timed = sorted(set(grids(large)) | extra)
        seconds.update(measure(timed, budget, args.rounds))
        shapes = sorted(seconds)
    c0, w, slope, cap, huge, fitted = fit(shapes, seconds)
    primes = sorted(w)
    records = []
    for shape, f in zip(shapes, fitted):
        npts = shape[0] * shape[1]
        records.append({"grid": list(shape), "measured_s_per_point": float(seconds[shape] / npts),
                        "fit_s_per_point": float(f),
                        "model_s_per_point": float(fft_cost(shape) / npts)})
    head = f"{'grid':>14s} {'measured':>9s} {'fit':>9s} {'model':>9s}   (ns per point)"
    lines = [head, "-" * len(head)]
    for r in records:
        lines.append(f"{str(tuple(r['grid'])):>14s} {r['measured_s_per_point'] * 1e9:9.2f} "
                     f"{r['fit_s_per_point'] * 1e9:9.2f} {r['model_s_per_point'] * 1e9:9.2f}")
    lines.append(f"c0 = {c0 * 1e9:.3f} ns; w(p) ns: " + ", ".join(
        f"{p}: {w[p] * 1e9:.3f}" for p in primes) + f"; slope(13 < p <= {MID_PRIME}) = "
        f"{slope * 1e9:.4f} ns; cap({MID_PRIME} < p <= 127) = {cap * 1e9:.2f} ns" + (
        f"; p > 127: {min(huge) * 1e9:.0f} .. {max(huge) * 1e9:.0f} ns" if huge else ""))
    ranking = {}
    if cell_list:
        cell_recs, summary, cell_text = cell_table(cell_list, seconds)
        lines += ["", cell_text]
        open_recs, open_text = open_table(open_list, seconds)
        lines += ["", open_text]
        ranking = {"cell_records": cell_recs, "ranking": summary, "open_records": open_recs}
    text = "\n".join(lines)
    print(text)
    fio.write_json(args.output, {
        "benchmark": "fftcost", "quick": args.quick,
        "command": _command("bench_fftcost.py", argv),
        "measured_by": (old.get("command", "") if args.refit else
                        f"this run, calibration grids from {old.get('command', '')}"
                        if args.calibration else "this run"),
        "machine": machine, "loadavg_end": list(os.getloadavg()),
        "threads": 1, "planner": "FFTW_MEASURE",
        "c0_s_per_point": float(c0),
        "prime_weights_s_per_point": {str(p): float(w[p]) for p in primes},
        "large_prime_slope_s_per_point": slope,
        "large_prime_cap_s_per_point": cap,
        "huge_prime_weights_s_per_point": [float(x) for x in huge],
        "records": records, **ranking, "table": text,
    })
    if cell_list:
        # the checks' records as a table of their own (the docs render "records")
        stem, ext = os.path.splitext(args.output)
        rows = [{"kind": "cell", "tol": r["tol"], "sites": r["sites"],
                 "grids": f"{tuple(r['grid_bottom'])} + {tuple(r['grid_top'])}",
                 "measured_ms": 1e3 * r["measured_s"], "model_ms": 1e3 * r["model_s"],
                 "model_over_measured": r["model_over_measured"]} for r in cell_recs]
        rows += [{"kind": "open" + (" old rule" if r["old_rule"] else "")
                  + (" chosen" if r["chosen"] else ""), "patch": r["patch"],
                  "grids": str(tuple(r["grid"])), "measured_ms": 1e3 * r["measured_s"],
                  "model_ms": 1e3 * r["model_s"], "measured_over_old": r["measured_over_old"]}
                 for r in open_recs]
        fio.write_json(stem + "-cells" + ext, {
            "benchmark": "fftcost-cells", "command": _command("bench_fftcost.py", argv),
            "measured_by": old.get("command", "") if args.refit else "this run",
            "machine": machine, "ranking": summary, "records": rows})


if __name__ == "__main__":
    main()
