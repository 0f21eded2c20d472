"""Speed, second pass (issue 21): two contact paths, or this library against a
baseline copy, one process.

The issue's cell, ``Interface.periodic(20e-6, radius=5e-6, height=16e-6,
theta=radians(5), lam=1.006, min_sites=100_000, max_sites=160_000, tol=3e-4)``
(53,000 + 53,650 sites), the default law (``RodLaw(h_c=8e-6)``, ``--law``) and solver
(``Relaxation()``: Euler with the pair mass weighting, compliance form), 1 mm
layers, mode "fft", dY = a/100, from one equilibrium at Y = 0.  Both libraries
relax the same increments, alternating, ``--repeats`` times; the least wall time
of each is reported (the machine is shared: the minimum discards the slowed
repetitions).  Also timed, alternating: one Verlet build (``find_pairs`` at
2R + skin with ``max_spread``) at the equilibrium, and the floor of
``benchmarks/bench_relax.py`` (two bare batched rfft2 + irfft2 pairs on smooth
grids of the layers' sizes, the substrates' threads and planner effort).

The curves of the two must be identical (the speed work changes no result); the
script says so and records it.

Usage::

    python benchmarks/bench_speed.py                   # numpy path vs fused pass
    git archive main | tar -x -C /tmp/fftpillar-base     # a baseline checkout
    python benchmarks/bench_speed.py --baseline /tmp/fftpillar-base

Without ``--baseline`` the two are this library's contact paths on one model
(``Model.fused_contact`` False, the numpy reference, and True, the compiled pass
of :mod:`fftpillar._contactpass`), written to benchmarks/results/speed_fused.json;
``--cell small`` uses a 40,000-site cell of the same construction
(``min_sites=30_000, max_sites=50_000``) when the machine is too loaded for the
issue's.

``--cell experiment-theta5`` (or ``experiment``) takes a built-in example's model
instead (the 4 x 4 mm sample and its top patch, open patches, the example's law,
relaxation and step a/5): the per-iteration cost of the experiment, without its
whole slide.

Prints a table and writes benchmarks/results/speed.json: per library
``ms_per_search`` (best), ``ms_per_iteration`` (best), ``floor_ratio``,
``iterations``, ``full_searches_per_increment`` (``find_pairs`` calls that ran a
search, not the exact test on a Verlet list), ``parts_ms_per_iteration``
(transforms, search, contact, vector, glue; the least of each over ``--repeats``
extra runs with the timers of ``_common.Parts``, alternating; also as
``<part>_ms``), ``ms_per_contact_evaluation`` (best of ``--search-repeats``: one
call of the force function's contact part at the equilibrium, its Verlet list
built, no transform), and the speed-ups.
"""

from __future__ import annotations

import argparse
import copy
import functools
import importlib.util
import math
import os
import sys
import time

import numpy as np

import fftpillar as fp
from fftpillar import io as fio
from _common import PARTS, Parts, machine_info, results_path
from bench_relax import floor_times

A, R, HP, H_C, THICKNESS = 20e-6, 5e-6, 16e-6, 8e-6, 1e-3


def load_baseline(path):
    """The package at ``path``/fftpillar imported as ``fftpillar_base``."""
    init = os.path.join(path, "fftpillar", "__init__.py")
    if not os.path.isfile(init):
        raise SystemExit(f"--baseline: no fftpillar/__init__.py under {path!r}")
    spec = importlib.util.spec_from_file_location(
        "fftpillar_base", init, submodule_search_locations=[os.path.dirname(init)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fftpillar_base"] = mod
    spec.loader.exec_module(mod)
    return mod


#: ``(min_sites, max_sites)`` of the cells of ``--cell``.
CELLS = {"issue": (100_000, 160_000), "small": (30_000, 50_000)}


#: Pair laws of ``--law``: the default law (rod, its bases on the 1 mm layers) and
#: the former default of the issue's measurements (bending).
LAWS = {"rod": lambda lib: lib.RodLaw(h_c=H_C, thickness=THICKNESS),
        "bending": lambda lib: lib.BendingLaw(h_c=H_C)}


#: Built-in examples of ``--cell``: the model of the example's run file (its own
#: law, relaxation and drive step; ``--law`` does not apply), open patches.
EXAMPLES = ("experiment", "experiment-theta5")


@functools.lru_cache(maxsize=None)
def _example(lib, cell):
    """The run file of example ``cell`` as ``lib`` reads it (read once)."""
    config = importlib.import_module(f"{lib.__name__}.config")
    return config.load(config.example_path(cell))


def step_of(cell):
    """Drive step of the slides, m: a/100, or the example's own."""
    return _example(fp, cell).drive.step if cell in EXAMPLES else A / 100


def relaxation_of(lib, cell):
    """The slides' Relaxation: the default, or the example's own."""
    if cell in EXAMPLES:
        return _example(lib, cell).relaxation
    return importlib.import_module(f"{lib.__name__}.sliding").Relaxation()


def build(lib, cell="issue", law="rod"):
    if cell in EXAMPLES:
        spec = _example(lib, cell)
        return spec.model(spec.interface())
    lo, hi = CELLS[cell]
    iface = lib.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                   lam=1.006, min_sites=lo, max_sites=hi, tol=3e-4)
    return lib.Model(iface, LAWS[law](lib), lib.Material(thickness=THICKNESS),
                     mode="fft")


def slide(lib, model, start, n_inc, cell="issue"):
    sliding = importlib.import_module(f"{lib.__name__}.sliding")
    state = sliding.State(start.index, start.u, start.v, start.f_top, start.f_bottom)
    step = step_of(cell)
    drive = sliding.Drive(travel=n_inc * step, step=step)
    relaxation = relaxation_of(lib, cell)
    t0 = time.perf_counter()
    incs = list(sliding.islide(model, drive, relaxation, state=state))
    return time.perf_counter() - t0, incs


def search_call(lib, model, start):
    contact = importlib.import_module(f"{lib.__name__}.contact")
    mm = importlib.import_module(f"{lib.__name__}.model")
    x_top = model._x_top + start.u
    x_bot = model._x_bottom + start.v
    cut = 2 * R + mm.DEFAULT_SKIN * R
    spread = mm.MAX_SPREAD * A
    return lambda: contact.find_pairs(x_top, x_bot, model.interface.bottom, cut,
                                      max_spread=spread)


class _GivenFields:
    """A residual form whose state is the displacement and whose restoring force is
    given (zero): the force function then runs its contact part only, which is
    what ``evaluation_call`` times."""

    name = "given"

    def __init__(self, restoring):
        self.restoring = restoring

    def fields(self, model, x, *, compliance=None):
        return x, self.restoring

    def state(self, model, equilibrium):
        raise NotImplementedError("timing only")

    plain_step = weighting = state_move = state


def evaluation_call(model, start):
    """One evaluation of the force function's contact part at the equilibrium
    (Verlet list built, no transform): the numpy path or the fused pass, as the
    model's ``fused_contact`` says."""
    uv = model.stack(start.u, start.v)
    ff = model.force_function(0.0, form=_GivenFields(np.zeros_like(uv)))
    ff(uv)
    return lambda: ff(uv)


def best_of(calls, repeats):
    best = [math.inf] * len(calls)
    out = [None] * len(calls)
    for _ in range(repeats):
        for k, fn in enumerate(calls):
            t = time.perf_counter()
            out[k] = fn()
            best[k] = min(best[k], time.perf_counter() - t)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None,
                    help="a checkout of the library to compare with (its fftpillar/); "
                    "without it, the numpy contact path against the fused pass")
    ap.add_argument("--cell", choices=sorted(CELLS) + list(EXAMPLES), default="issue")
    ap.add_argument("--law", choices=sorted(LAWS), default="rod",
                    help="pair law (default: rod, the library's default)")
    ap.add_argument("--increments", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--search-repeats", type=int, default=15)
    ap.add_argument("--out", default=None,
                    help="default benchmarks/results/speed.json (with --baseline) or "
                    "speed_fused.json")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = os.path.join(os.path.dirname(__file__), "results",
                                "speed.json" if args.baseline else "speed_fused.json")
    if args.baseline is None:
        m = build(fp, args.cell, args.law)
        reference = copy.copy(m)             # the substrates shared
        reference.fused_contact = False
        libs = {"numpy": fp, "fused": fp}
        models = {"numpy": reference, "fused": m}
    else:
        base = load_baseline(args.baseline)
        libs = {"baseline": base, "library": fp}
        models = {"library": build(fp, args.cell, args.law)}
        # the same FFTW plans and transform layouts for both (FFTW_MEASURE and the
        # layout choice time candidates; two choices may round differently)
        importlib.import_module("fftpillar_base.fftsubstrate").import_wisdom(
            importlib.import_module("fftpillar.fftsubstrate").export_wisdom())
        models["baseline"] = build(base, args.cell, args.law)
        m = models["library"]
    t0 = time.perf_counter()
    sliding = importlib.import_module("fftpillar.sliding")
    start = list(sliding.islide(m, sliding.Drive(travel=0.0, step=A / 100),
                                sliding.Relaxation(ftol=0.1 * m.default_ftol())))[-1].state
    print(f"# {m.n_top} + {m.n_bottom} sites, grids {m.interface.top.grid_shape} "
          f"{m.interface.bottom.grid_shape}; equilibrium in "
          f"{time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)

    names = list(libs)
    for n in names:                      # warm-up: numba compilation, first plans
        slide(libs[n], models[n], start, 1, args.cell)
    t_search, found = best_of([search_call(libs[n], models[n], start) for n in names],
                              args.search_repeats)
    same_pairs = all(np.array_equal(a, b) for a, b in zip(found[0], found[1]))
    t_eval, evaluated = best_of([evaluation_call(models[n], start) for n in names],
                                args.search_repeats)
    same_eval = np.array_equal(evaluated[0].view(np.int64), evaluated[1].view(np.int64))

    best = {n: math.inf for n in names}
    incs = {}
    for rep in range(args.repeats):
        for n in names:
            wall, got = slide(libs[n], models[n], start, args.increments, args.cell)
            best[n] = min(best[n], wall)
            incs[n] = got
            print(f"# {n} repetition {rep}: {wall:.2f} s, "
                  f"{[i.iterations for i in got]} iterations", file=sys.stderr, flush=True)
    curves = {n: np.array([[i.shear_stress, i.normal_stress, i.residual, i.iterations]
                           for i in incs[n]]) for n in names}
    same_curves = np.array_equal(curves[names[0]].view(np.int64),
                                 curves[names[1]].view(np.int64))
    floor, grid = floor_times(m)

    # the parts: one timed run per library and repetition, alternating; the least
    # time of each part over the repetitions (as the walls above)
    per_part = {n: dict.fromkeys(PARTS, math.inf) for n in names}
    calls_of = {}
    for rep in range(args.repeats):
        for n in names:
            parts = Parts().attach(libs[n], models[n])
            try:
                wall, got = slide(libs[n], models[n], start, args.increments, args.cell)
            finally:
                parts.detach()
            its = sum(int(i.iterations) for i in got)
            for p, ms in parts.per_iteration(wall, its).items():
                per_part[n][p] = min(per_part[n][p], ms)
            calls_of[n] = dict(parts.calls)
    records = {}
    for k, n in enumerate(names):
        full = calls_of[n].get("search:find_pairs", 0)         # full searches
        records[n] = {
            "library": n,
            "ms_per_search": 1e3 * t_search[k],
            "pairs": int(found[k][0].size),
            "ms_per_contact_evaluation": 1e3 * t_eval[k],
            "iterations": [int(i.iterations) for i in incs[n]],
            "ms_per_iteration": 1e3 * best[n] / sum(int(i.iterations) for i in incs[n]),
            "floor_ratio": best[n] / sum(int(i.iterations) for i in incs[n]) / floor,
            "find_pairs_calls_per_increment": full / len(incs[n]),
            "parts_ms_per_iteration": per_part[n],
            **{f"{p}_ms": per_part[n][p] for p in PARTS},
            "parts_calls": calls_of[n],
        }
    b, c = records[names[0]], records[names[1]]
    result = {
        "benchmark": "speed", "command": "python benchmarks/bench_speed.py "
        + " ".join(a for a in (argv if argv is not None else sys.argv[1:])
                   if not os.path.isabs(a)),
        "machine": machine_info(), "loadavg_end": list(os.getloadavg()),
        "cell": {"n_top": m.n_top, "n_bottom": m.n_bottom,
                 "grid_top": list(m.interface.top.grid_shape),
                 "grid_bottom": list(m.interface.bottom.grid_shape)},
        "cell_name": args.cell,
        "law": "the example's" if args.cell in EXAMPLES else args.law,
        "compared": names, "increments": args.increments, "repeats": args.repeats,
        "floor_ms": 1e3 * floor, "grid_ms": 1e3 * grid,
        "identical_pairs": bool(same_pairs), "identical_curves": bool(same_curves),
        "identical_contact_residual": bool(same_eval),
        "records": list(records.values()),
        "search_speedup": b["ms_per_search"] / c["ms_per_search"],
        "iteration_speedup": b["ms_per_iteration"] / c["ms_per_iteration"],
        "contact_speedup": b["contact_ms"] / c["contact_ms"],
        "contact_evaluation_speedup": (b["ms_per_contact_evaluation"]
                                       / c["ms_per_contact_evaluation"]),
    }
    head = f"{'':10s} {'ms/search':>10s} {'ms/eval':>8s} {'ms/it':>8s} {'ratio':>6s} " \
        f"{'fp/inc':>7s} " \
        + " ".join(f"{p:>10s}" for p in PARTS)
    lines = [head, "-" * len(head)]
    for n, r in records.items():
        lines.append(f"{n:10s} {r['ms_per_search']:10.2f} "
                     f"{r['ms_per_contact_evaluation']:8.2f} {r['ms_per_iteration']:8.2f} "
                     f"{r['floor_ratio']:6.1f} {r['find_pairs_calls_per_increment']:7.1f} "
                     + " ".join(f"{r['parts_ms_per_iteration'][p]:10.2f}" for p in PARTS))
    lines.append(f"floor {1e3 * floor:.2f} ms (own grids {1e3 * grid:.2f} ms); search "
                 f"x{result['search_speedup']:.2f}, iteration "
                 f"x{result['iteration_speedup']:.2f}, contact "
                 f"x{result['contact_speedup']:.2f} (one evaluation "
                 f"x{result['contact_evaluation_speedup']:.2f}); pairs identical: {same_pairs}, "
                 f"curves identical: {same_curves}")
    text = "\n".join(lines)
    print(text)
    result["table"] = text
    out = results_path(args.out)
    fio.write_json(out, result)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
