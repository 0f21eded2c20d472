"""Benchmark of the substrate operators (issue 3): dense matvec vs FFT, FFT alone.

Usage::

    python benchmarks/bench_substrate.py [--quick] [--output PATH] [--threads N]
    python benchmarks/bench_substrate.py --slides   # the grids slides run on (~2 min)

For each domain (open patch on a half-space; periodic L x L cell on a 1 mm layer)
and size, one record with:

``domain``, ``sites``, ``grid``
    Domain, number of sites N of the layer, real-space FFT grid (padded for open).
``dense_s``
    One dense matvec ``C @ f`` (2N x 2N matrix, BLAS), s; null above 4,096 sites.
    Open: :func:`fftpillar.substrate.dense_compliance_matrix`; periodic: the
    brute-force image-sum matrix of a thin (h = a) layer,
    ``periodic_dense_matrix`` of tests/periodic_dense.py (only its timing is used).
``fft_s``
    One ``FFTSubstrate.displacement(f)``: (scatter,) batched rfft2, 2 x 2 product
    per bin, batched irfft2 (, gather), s.
``bare_fft_s``
    The transforms alone: one batched rfft2 and one batched irfft2 of both
    components (= two rfft2 + two irfft2 of the grid) in the plain
    component-major layout (2, M1, M2), planned apart from the operator with the
    same planner and threads, s.  The target is checked against this one.
``separate_fft_s``
    The same as four single-grid transforms, s: the issue's wording of the
    baseline ("two rfft2 and two irfft2"), reported beside it (``fft/4sep``).
``own_plans_s``, ``layout``
    The operator's own planned transforms alone (``bare_transforms``), s, and its
    layout: ``"direct"`` (the transforms read and write the (N, 2) arrays as an
    interleaved grid, no scatter or gather; periodic cells where it measured
    faster) or ``"split"`` (component-major buffers; open patches always).
``stages_s``
    The stages of ``fft_s`` timed one after the other in one chain (forward with
    the scatter, product, backward with the gather), minimum over repetitions, s:
    where the time above the bare transforms goes.
``kernel_build_s``, ``plan_s``
    Kernel construction (Ewald sums or padded point kernel, its transform and
    inverse), and FFTW planning, s.
``peak_bytes``
    Peak of traced Python/numpy allocations (``tracemalloc``) while building the
    operator: kernel, buffers and temporaries.  FFTW's internal plan memory is not
    traced.

Timings are the minimum over repetitions, with the operator and the bare
transforms interleaved in one loop so that both see the same machine load.  The
targets checked at the end (the model document / issue 3): FFT >= 100x faster than the dense
matvec at 4,096 sites; ``fft_s <= 1.5 bare_fft_s``; the 1024 x 1024 periodic kernel
built in < 60 s.  Writes ``benchmarks/results/substrate.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc

import numpy as np

from fftpillar import io as fio
from fftpillar.fftsubstrate import FFTSubstrate
from fftpillar.lattice import Layer
from fftpillar.substrate import Material, dense_compliance_matrix

# the periodic dense reference lives with the tests (it is not part of the package)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from periodic_dense import periodic_dense_matrix  # noqa: E402
from _common import machine_info, smooth_length  # noqa: E402

A = 20e-6  # m
R = 5e-6  # m
OPEN_MAT = Material(shear_modulus=0.67e6, poisson=0.5)                   # half-space
PERIODIC_MAT = Material(shear_modulus=0.67e6, poisson=0.5, thickness=1e-3)  # 1 mm
THIN_MAT = Material(shear_modulus=0.67e6, poisson=0.5, thickness=A)       # dense ref

FULL_SIDES = (32, 45, 64, 128, 256, 512, 1024)
QUICK_SIDES = (32, 64, 256)
DENSE_MAX_SITES = 4096
DEFAULT_OUTPUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                              "substrate.json")


def _min_time(fn, reps):
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _interleaved(fns, budget_s, max_reps=2000, min_reps=5):
    """Minimum time of each callable, run alternately until the budget is spent."""
    best = [np.inf] * len(fns)
    start = time.perf_counter()
    reps = 0
    while reps < min_reps or (time.perf_counter() - start < budget_s and reps < max_reps):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t)
        reps += 1
    return best, reps


def _stages(op, f, reps):
    """Minimum time of each stage of ``op.displacement(f)``, run as a chain (so each
    stage sees the caches the previous one left, as in the operator), s: forward
    (scatter and rfft2), product, backward (irfft2 and gather)."""
    names = ("forward", "product", "backward")
    best = dict.fromkeys(names, np.inf)
    for _ in range(reps):
        t = [time.perf_counter()]
        op._forward(f)
        t.append(time.perf_counter())
        op._multiply(op._k)
        t.append(time.perf_counter())
        op._backward()
        t.append(time.perf_counter())
        for name, a, b in zip(names, t, t[1:]):
            best[name] = min(best[name], b - a)
    return best


def _plain_transforms(op, batched):
    """rfft2 and irfft2 of both components of the operator's grid, planned apart
    from it (same planner effort and threads) in the plain component-major layout:
    one batched (2, M1, M2) pair, or four single-grid transforms (the issue's
    wording, "two rfft2 and two irfft2").  The baseline of ``fft/bare``, whatever
    layout the operator itself uses."""
    import pyfftw
    m1, m2 = op.fft_shape
    lead = (2,) if batched else ()
    real = pyfftw.empty_aligned(lead + (m1, m2), dtype=np.float64)
    spec = pyfftw.empty_aligned(lead + (m1, m2 // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned(lead + (m1, m2), dtype=np.float64)
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=(op.planner_effort,),
                      threads=op.threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=(op.planner_effort, "FFTW_DESTROY_INPUT"), threads=op.threads)
    real[...] = np.random.default_rng(1).standard_normal(real.shape)

    def pair():
        fwd.execute()
        bwd.execute()

    def four():
        pair()
        pair()
    return pair if batched else four


def bench_one(domain, side, *, threads, budget_s, wisdom):
    layer = Layer.cell((side, side), A) if domain == "periodic" else Layer.patch(
        (side, side), A)
    mat = PERIODIC_MAT if domain == "periodic" else OPEN_MAT
    tracemalloc.start()
    tracemalloc.reset_peak()
    op = FFTSubstrate(layer, mat, radius=R, threads=threads, wisdom_file=wisdom)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rng = np.random.default_rng(0)
    f = rng.standard_normal((layer.n_sites, 2))
    op.displacement(f)                                   # warm up
    (fft_s, bare_s, sep_s, own_s), reps = _interleaved(
        [lambda: op.displacement(f), _plain_transforms(op, batched=True),
         _plain_transforms(op, batched=False), op.bare_transforms], budget_s)
    stages = _stages(op, f, reps=min(reps, 200))
    rec = {"domain": domain, "sites": layer.n_sites, "grid": list(op.fft_shape),
           "threads": op.threads, "planner": op.planner_effort, "dense_s": None,
           "fft_s": fft_s, "bare_fft_s": bare_s, "separate_fft_s": sep_s,
           "own_plans_s": own_s, "layout": op.layout,
           "kernel_build_s": op.kernel_build_seconds, "plan_s": op.plan_seconds,
           "peak_bytes": int(peak), "reps": reps, "stages_s": stages,
           "dense_rel_err": None}
    if layer.n_sites <= DENSE_MAX_SITES:
        if domain == "open":
            M = dense_compliance_matrix(layer.positions, mat, R)
            u_ref = M @ f.reshape(-1)
            rec["dense_rel_err"] = float(np.abs(op.displacement(f).reshape(-1) - u_ref).max()
                                         / np.abs(u_ref).max())
        else:
            M = periodic_dense_matrix(layer, THIN_MAT, R)
        x = f.reshape(-1)
        M @ x
        rec["dense_s"] = _min_time(lambda: M @ x, 5 if layer.n_sites > 2000 else 20)
        del M
    return rec


#: ``--slides``: the grids the slides run on.  Built-in examples (their own layers and
#: materials), and the periodic cells that ``Interface.periodic(..., min_sites=N)``
#: gives near (5 deg, 1.006) at tol 1e-3 (bench_relax.py's cells).
SLIDE_EXAMPLES = ("small", "paper-theta5", "periodic", "experiment")
SLIDE_MIN_SITES = (10_000, 100_000, 1_000_000)


def _slide_cases():
    """(case, layer name, Layer, Material) of every layer the slides run on."""
    import math

    import fftpillar as fp
    from fftpillar import config
    for name in SLIDE_EXAMPLES:
        spec = config.load(config.example_path(name))
        iface = spec.interface()
        bottom_mat = spec.bottom_material or spec.material
        yield name, "top", iface.top, spec.material
        yield name, "bottom", iface.bottom, bottom_mat
    for n in SLIDE_MIN_SITES:
        iface = fp.Interface.periodic(A, radius=R, height=16e-6, theta=math.radians(5),
                                      lam=1.006, tol=1e-3, min_sites=n)
        for which in ("top", "bottom"):
            yield f"min_sites={n}", which, getattr(iface, which), PERIODIC_MAT


def _smooth_pair(n, threads, effort):
    """One batched rfft2 + irfft2 of both components on the smooth (1, n') grid,
    n' >= n (bench_relax.py's floor of one layer)."""
    import pyfftw
    m = smooth_length(n)
    real = pyfftw.empty_aligned((2, 1, m), dtype=np.float64)
    spec = pyfftw.empty_aligned((2, 1, m // 2 + 1), dtype=np.complex128)
    out = pyfftw.empty_aligned((2, 1, m), dtype=np.float64)
    fwd = pyfftw.FFTW(real, spec, axes=(-2, -1), flags=(effort,), threads=threads)
    bwd = pyfftw.FFTW(spec, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                      flags=(effort, "FFTW_DESTROY_INPUT"), threads=threads)
    real[...] = np.random.default_rng(1).standard_normal(real.shape)
    return lambda: (fwd.execute(), bwd.execute())


def bench_slides(*, threads, budget_s):
    """One record per layer of :func:`_slide_cases`: its grid, operator and
    transform times (as :func:`bench_one`, without the dense matvec)."""
    records = []
    for case, which, layer, mat in _slide_cases():
        op = FFTSubstrate(layer, mat, radius=R, threads=threads)
        f = np.random.default_rng(0).standard_normal((layer.n_sites, 2))
        op.displacement(f)
        (fft_s, bare_s, own_s, smooth_s), reps = _interleaved(
            [lambda: op.displacement(f), _plain_transforms(op, batched=True),
             op.bare_transforms, _smooth_pair(layer.n_sites, op.threads,
                                              op.planner_effort)], budget_s)
        rec = {"case": case, "layer": which,
               "domain": "periodic" if layer.is_periodic else "open",
               "sites": layer.n_sites, "grid": list(op.fft_shape),
               "threads": op.threads, "planner": op.planner_effort, "layout": op.layout,
               "fft_s": fft_s, "bare_fft_s": bare_s, "own_plans_s": own_s,
               "smooth_fft_s": smooth_s, "bare_over_smooth": bare_s / smooth_s,
               "fft_over_bare": fft_s / bare_s, "ns_per_point": 1e9 * bare_s / (
                   op.fft_shape[0] * op.fft_shape[1]), "reps": reps}
        records.append(rec)
        print(f"{case:17s} {which:6s} {rec['domain']:8s} {rec['sites']:8d} "
              f"{'x'.join(map(str, rec['grid'])):>11s} {fft_s * 1e3:8.3f} "
              f"{bare_s * 1e3:8.3f} {fft_s / bare_s:6.2f} {smooth_s * 1e3:8.3f} "
              f"{bare_s / smooth_s:6.2f} {rec['ns_per_point']:6.1f} "
              f"{op.layout:>7s}", flush=True)
        del op
    return records


def _slides_main(args):
    t_start = time.perf_counter()
    print(f"{'case':17s} {'layer':6s} {'domain':8s} {'sites':>8s} {'grid':>11s} "
          f"{'fft_ms':>8s} {'bare_ms':>8s} {'ratio':>6s} {'smooth':>8s} {'b/smth':>6s} "
          f"{'ns/pt':>6s} {'layout':>7s}")
    records = bench_slides(threads=args.threads, budget_s=0.5 if args.quick else 1.0)
    out = {"command": "python benchmarks/bench_substrate.py --slides",
           "total_s": time.perf_counter() - t_start,
           "machine": machine_info(),
           "note": "the layers the built-in examples and the min_sites cells of "
                   "bench_relax.py slide on: one operator application (fft_s) and "
                   "one batched rfft2 + irfft2 of both components on the same grid "
                   "(bare_fft_s) and on a smooth (1, n') grid with n' >= the sites "
                   "(smooth_fft_s, bench_relax.py's floor of one layer), minimum over "
                   "interleaved repetitions",
           "records": records}
    path = args.output
    if path == DEFAULT_OUTPUT:
        path = os.path.join(os.path.dirname(path), "substrate-slides.json")
    fio.write_json(path, out)
    print(f"wrote {path}")


def _fmt(x, unit="s"):
    if x is None:
        return "-"
    if unit == "s":
        return f"{x:.3g}"
    return f"{x / 2**20:.1f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small subset (< 1 min)")
    parser.add_argument("--output", default=DEFAULT_OUTPUT,
                        help="JSON file (default results/substrate.json, or "
                             "results/substrate-slides.json with --slides)")
    parser.add_argument("--threads", type=int, default=None,
                        help="FFTW threads (default: the operator's default)")
    parser.add_argument("--slides", action="store_true",
                        help="the grids the slides run on: the built-in examples' "
                             "layers and the min_sites cells of bench_relax.py")
    args = parser.parse_args(argv)
    if args.slides:
        return _slides_main(args)
    sides = QUICK_SIDES if args.quick else FULL_SIDES
    budget = 0.5 if args.quick else 2.0
    wisdom = None
    records = []
    t_start = time.perf_counter()
    header = (f"{'domain':9s} {'sites':>8s} {'grid':>11s} {'dense_s':>9s} {'fft_s':>9s} "
              f"{'bare_s':>9s} {'fft/bare':>8s} {'fft/4sep':>8s} {'dense/fft':>9s} "
              f"{'kernel_s':>8s} {'plan_s':>7s} {'peak_MiB':>8s} {'layout':>7s}")
    print(header)
    print("-" * len(header))
    for domain in ("open", "periodic"):
        for side in sides:
            rec = bench_one(domain, side, threads=args.threads, budget_s=budget,
                            wisdom=wisdom)
            records.append(rec)
            ratio = rec["fft_s"] / rec["bare_fft_s"]
            ratio4 = rec["fft_s"] / rec["separate_fft_s"]
            speed = None if rec["dense_s"] is None else rec["dense_s"] / rec["fft_s"]
            print(f"{rec['domain']:9s} {rec['sites']:8d} "
                  f"{'x'.join(map(str, rec['grid'])):>11s} {_fmt(rec['dense_s']):>9s} "
                  f"{_fmt(rec['fft_s']):>9s} {_fmt(rec['bare_fft_s']):>9s} "
                  f"{ratio:8.2f} {ratio4:8.2f} "
                  f"{('-' if speed is None else f'{speed:.0f}'):>9s} "
                  f"{rec['kernel_build_s']:8.2f} {rec['plan_s']:7.2f} "
                  f"{_fmt(rec['peak_bytes'], 'MiB'):>8s} {rec['layout']:>7s}", flush=True)
    # targets
    checks = []
    for rec in records:
        if rec["sites"] == 4096 and rec["dense_s"] is not None:
            checks.append((f"{rec['domain']} 4096 sites: dense/fft >= 100",
                           rec["dense_s"] / rec["fft_s"] >= 100,
                           f"{rec['dense_s'] / rec['fft_s']:.0f}x"))
        checks.append((f"{rec['domain']} {rec['sites']} sites: fft/bare <= 1.5",
                       rec["fft_s"] <= 1.5 * rec["bare_fft_s"],
                       f"{rec['fft_s'] / rec['bare_fft_s']:.2f} (batched transforms; "
                       f"{rec['fft_s'] / rec['separate_fft_s']:.2f} of four separate)"))
        if rec["domain"] == "periodic" and rec["sites"] == 1024 ** 2:
            checks.append(("periodic 1024x1024 kernel < 60 s", rec["kernel_build_s"] < 60,
                           f"{rec['kernel_build_s']:.1f} s"))
    print()
    for name, ok, value in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {name}: {value}")
    total = time.perf_counter() - t_start
    print(f"\ntotal {total:.1f} s")
    out = {"command": "python benchmarks/bench_substrate.py" + (" --quick" if args.quick
                                                                  else ""),
           "quick": args.quick, "total_s": total,
           "machine": machine_info(),
           "memory_note": "peak_bytes: tracemalloc peak of Python/numpy allocations while "
                          "building the operator; FFTW plan memory not traced",
           "dense_note": "open: dense_compliance_matrix (half-space); periodic: "
                         "periodic_dense_matrix of a thin (h = a) layer, timing only",
           "targets": [{"name": n, "pass": bool(ok), "value": v} for n, ok, v in checks],
           "records": records}
    os.makedirs(os.path.dirname(os.path.abspath(args.output)), exist_ok=True)
    fio.write_json(args.output, out)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
