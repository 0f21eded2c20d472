"""Adaptive drive stepping against fixed steps: cost and error vs a fine fixed path.

Cases (default law, h_c = 8 um, PDMS half-spaces, FFT, the default solver):
open 14 x 14 over 26 x 26 and 41 x 41 over 57 x 57 patches at theta = 0 and 5 deg
(lambda = 1.006), and a
periodic cell at theta = 0, lambda = 1.05 (400 + 441 pillars, 1 mm layers).  Each slides 2a,
recorded every a/5; the reference is the fixed a/100 path.  Per configuration:
relaxations, iterations and seconds of the whole slide, the largest |tau - tau_ref|
at the recorded values over max |tau_ref| (``dev``), and the error of the mean tau
over [a/2, 2a] at the recorded values against the reference read at the same
values (``dmean``, the path part of the friction-stress error, without sampling).

Usage::

    python benchmarks/bench_stepping.py            # all cases
    python benchmarks/bench_stepping.py --quick    # the open theta = 0 case only

Prints a table and writes benchmarks/results/stepping.json (``--out`` to change).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import fftpillar as fp
from fftpillar import io as fio
from fftpillar.model import Model
from fftpillar.sliding import Drive, collect, islide
from _common import machine_info

HERE = Path(__file__).resolve().parent
A = 20e-6
REF_DIV = 100

CONFIGS = [
    ("fixed a/5", dict(step=A / 5)),
    ("fixed a/25", dict(step=A / 25)),
    ("events 0, max 16", dict(step=A / 5, adaptive=True, criterion="events",
                              event_fraction=0.0, max_substeps=16)),
    ("events 0.01, max 16", dict(step=A / 5, adaptive=True, criterion="events",
                                 event_fraction=0.01, max_substeps=16)),
    ("events 0, max 64", dict(step=A / 5, adaptive=True, criterion="events",
                              event_fraction=0.0, max_substeps=64)),
    ("events 0.02, max 16", dict(step=A / 5, adaptive=True, criterion="events",
                                 event_fraction=0.02, max_substeps=16)),
    ("events 0.05, max 16", dict(step=A / 5, adaptive=True, criterion="events",
                                 event_fraction=0.05, max_substeps=16)),
    ("doubling 0.01, max 16", dict(step=A / 5, adaptive=True, criterion="doubling",
                                   tol=0.01, max_substeps=16)),
    ("doubling 0.002, max 64", dict(step=A / 5, adaptive=True, criterion="doubling",
                                    tol=0.002, max_substeps=64)),
]


def cases(quick):
    law = fp.BendingLaw(h_c=8e-6)
    geo = dict(radius=5e-6, height=16e-6)
    out = [("open 14^2/26^2, 0 deg",
            lambda: fp.Interface.open((14, 14), (26, 26), A, theta=0.0, lam=1.006, **geo))]
    if not quick:
        out += [("open 14^2/26^2, 5 deg",
                 lambda: fp.Interface.open((14, 14), (26, 26), A, theta=math.radians(5),
                                           lam=1.006, **geo)),
                ("open 41^2/57^2, 0 deg",
                 lambda: fp.Interface.open((41, 41), (57, 57), A, theta=0.0, lam=1.006,
                                           **geo)),
                ("open 41^2/57^2, 5 deg",
                 lambda: fp.Interface.open((41, 41), (57, 57), A, theta=math.radians(5),
                                           lam=1.006, **geo)),
                ("periodic 400+441, 0 deg",
                 lambda: fp.Interface.periodic(A, theta=0.0, lam=1.05, tol=1e-3,
                                               max_sites=3000, **geo))]
    return [(name, make, law) for name, make in out]


def measure(model, travel, **kw):
    t = time.perf_counter()
    res = collect(islide(model, Drive(travel=travel, **kw)))
    sec = time.perf_counter() - t
    relax = (int(res.relaxations.sum()) if res.relaxations is not None
             else len(res.drive))
    return res, sec, relax


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--case", default=None, help="only the cases whose name has this")
    p.add_argument("--out", default=str(HERE / "results" / "stepping.json"))
    args = p.parse_args(argv)
    travel = 2 * A
    records, lines = [], ["| case | stepping | relaxations | iterations | s | dev | "
                          "dmean |", "|" + "---|" * 7]
    for name, make, law in cases(args.quick):
        if args.case and args.case not in name:
            continue
        iface = make()
        mat = fp.Material(thickness=1e-3) if iface.periodic else fp.Material()
        model = Model(iface, law, mat, mode="fft")
        ref, ref_s, ref_n = measure(model, travel, step=A / REF_DIV)
        scale = float(np.abs(ref.shear_stress).max())
        rows = [("fixed a/100 (ref)", ref, ref_s, ref_n)]
        for label, kw in CONFIGS:
            rows.append((label, *measure(model, travel, **kw)))
        for label, res, sec, n_relax in rows:
            j = np.rint((res.drive - res.drive[0]) / (A / REF_DIV)).astype(int)
            tau_ref = ref.shear_stress[j]
            sel = res.drive >= A / 2 - 1e-12
            dev = float(np.abs(res.shear_stress - tau_ref).max() / scale)
            dmean = float(res.shear_stress[sel].mean() / tau_ref[sel].mean() - 1)
            rec = dict(case=name, stepping=label, relaxations=n_relax,
                       iterations=int(res.iterations.sum()), seconds=sec, dev=dev,
                       dmean=dmean, all_converged=res.all_converged,
                       n_top=model.n_top, n_bottom=model.n_bottom)
            records.append(rec)
            line = (f"| {name} | {label} | {n_relax} | {rec['iterations']} | {sec:.1f} | "
                    f"{dev:.2e} | {100 * dmean:+.2f} % |")
            lines.append(line)
            print(line, flush=True)
    table = "\n".join(lines)
    print(table)
    out = dict(benchmark="stepping", quick=args.quick, command=" ".join(sys.argv),
               machine=machine_info(),
               settings=dict(travel=travel, record_step=A / 5, reference_step=A / REF_DIV,
                             h_c=8e-6, law="bending", mode="fft"),
               records=records, table=table)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fio.write_json(args.out, out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
