"""Release-guard benchmark (issue 11): the cost of keeping FIRE on the overdamped path.

The bending law (the default, h_c = 8 um) releases abruptly, so a slide is
multistable and an inertial solver can land on another branch than the overdamped
flow.  For each case this runs the same slide with

- ``fire``: the default solver, FIRE with the release guard (``release_guard=True``);
- ``fire-unguarded``: the same without the guard;
- ``euler-pair``: overdamped forward Euler with the same form and mass weighting,
  the flow whose steps the guard takes at a crossing (the reference);

and reports iterations and seconds per increment, the guard's crossings and
rejected steps per increment, and the largest deviation of tau(Y) from the
reference, relative to max |tau|.  Cases: open patches at theta = 5 deg,
lam = 1.006 (FFT mode, half-spaces) and periodic cells of
``bench_relax.py`` (1 mm layers) started from an Euler equilibrium at Y = 0; drive
step a / 25.

Usage::

    python benchmarks/bench_guard.py            # every case (~10 min on 2 cores)
    python benchmarks/bench_guard.py --quick    # the 14 x 14 patch only (< 1 min)

Prints a table and writes benchmarks/results/guard.json.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

import fftpillar as fp
from fftpillar import io as fio
from fftpillar.model import Model
from fftpillar.sliding import Drive, Relaxation, islide
from _common import machine_info

A = 20e-6  # m, bottom spacing
R = 5e-6  # m
HP = 16e-6  # m
H_C = 8e-6  # m
THETA_DEG = 5.0
LAM = 1.006
STEP = A / 25  # m

SOLVERS = {
    "euler-pair": dict(solver="euler"),
    "fire": dict(),
    "fire-unguarded": dict(release_guard=False),
}
REFERENCE = "euler-pair"

#: name -> (kind, shapes or supercell, increments)
CASES = {
    "open 14x14/26x26": ("open", ((14, 14), (26, 26)), 50),
    "open 24x24/40x40": ("open", ((24, 24), (40, 40)), 50),
    "open 41x41/57x57": ("open", ((41, 41), (57, 57)), 25),
    "periodic 10665": ("periodic", ((39, 62), (44, 58)), 8),
    "periodic 29469": ("periodic", ((82, 90), (89, 82)), 4),
}


def build(kind, geometry):
    law = fp.BendingLaw(h_c=H_C)
    if kind == "open":
        top, bottom = geometry
        iface = fp.Interface.open(top, bottom, A, radius=R, height=HP,
                                  theta=math.radians(THETA_DEG), lam=LAM)
        return Model(iface, law, fp.Material(), mode="fft"), None
    iface = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(THETA_DEG),
                                  lam=LAM, supercell=geometry, tol=1e-3)
    model = Model(iface, law, fp.Material(thickness=1e-3), mode="fft")
    rel = Relaxation(solver="euler", ftol=0.1 * model.default_ftol())
    start = list(islide(model, Drive(travel=0.0, step=STEP), rel))[-1]
    return model, start.state


def run(model, state, label, n_inc):
    drive = Drive(travel=n_inc * STEP, step=STEP)
    t0 = time.perf_counter()
    incs = list(islide(model, drive, Relaxation(**SOLVERS[label]), state=state))
    wall = time.perf_counter() - t0
    return {
        **SOLVERS[label], "solver": label,
        "sites": model.n_top + model.n_bottom, "increments": len(incs),
        "iterations_per_increment": float(np.mean([i.iterations for i in incs])),
        "seconds_per_increment": wall / len(incs),
        "crossings_per_increment": float(np.mean([i.crossings for i in incs])),
        "rejected_per_increment": float(np.mean([i.rejected for i in incs])),
        "all_converged": all(i.converged for i in incs),
        "shear_stress": [float(i.shear_stress) for i in incs],
    }


def table(records):
    lines = [f"{'case':18s} {'solver':15s} {'sites':>6s} {'inc':>4s} {'it/inc':>7s} "
             f"{'s/inc':>6s} {'cross':>6s} {'rej':>6s} {'dev':>8s}",
             "-" * 86]
    for r in records:
        lines.append(f"{r['case']:18s} {r['solver']:15s} {r['sites']:6d} "
                     f"{r['increments']:4d} {r['iterations_per_increment']:7.1f} "
                     f"{r['seconds_per_increment']:6.2f} "
                     f"{r['crossings_per_increment']:6.1f} "
                     f"{r['rejected_per_increment']:6.1f} {r['deviation']:8.1e}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the 14 x 14 patch only")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "guard.json"))
    args = ap.parse_args(argv)
    cases = ["open 14x14/26x26"] if args.quick else list(CASES)
    records = []
    t_start = time.perf_counter()
    for name in cases:
        kind, geometry, n_inc = CASES[name]
        model, state = build(kind, geometry)
        done = {}
        for label in SOLVERS:
            rec = run(model, state, label, n_inc)
            rec["case"] = name
            done[label] = rec
            print(f"# {name} {label}: {rec['iterations_per_increment']:.1f} it/inc, "
                  f"{rec['seconds_per_increment']:.2f} s/inc", file=sys.stderr, flush=True)
        ref = np.array(done[REFERENCE]["shear_stress"])
        for rec in done.values():
            tau = np.array(rec["shear_stress"])
            rec["deviation"] = float(np.abs(tau - ref).max() / np.abs(ref).max())
            records.append(rec)
    text = table(records)
    print(text)
    result = {
        "benchmark": "guard", "quick": args.quick,
        "command": "python benchmarks/bench_guard.py" + (" --quick" if args.quick else ""),
        "machine": machine_info(),
        "settings": {"spacing": A, "radius": R, "height": HP, "h_c": H_C,
                     "theta_deg": THETA_DEG, "lam": LAM, "step": STEP, "mode": "fft",
                     "law": "bending", "reference": REFERENCE},
        "total_seconds": time.perf_counter() - t_start,
        "records": records,
        "table": text,
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    fio.write_json(args.out, result)


if __name__ == "__main__":
    main()
