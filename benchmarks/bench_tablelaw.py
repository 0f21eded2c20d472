"""Tabulated pair law benchmark: the cost of evaluating a single-pair table per pair.

For P pairs spread over and beyond a table (seeded), times

- ``compiled``: :func:`fftpillar._tableloops.interpolate`, the one loop the table
  laws call (engagement, P, N and slope together);
- ``numpy``: :func:`fftpillar.tablelaw.interpolate_reference`, the same arithmetic in
  numpy (the tests require equal bits);
- ``bending forces``: :meth:`fftpillar.laws.BendingLaw.forces`, the default law's
  force alone, for scale;
- ``table forces``: :meth:`fftpillar.tablelaw.TableLaw.forces` (the compiled loop
  plus the (P, 2) force assembly);

each the best of several repeats, in ns per pair.  The table is the bending law's
closed form on a 41 x 33 grid (the timing does not depend on the values).

Usage::

    python benchmarks/bench_tablelaw.py            # P = 1e4, 1e5, 1e6 (~20 s)
    python benchmarks/bench_tablelaw.py --quick    # P = 1e4, 1e5

Prints a table and writes benchmarks/results/tablelaw.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from fftpillar import _tableloops
from fftpillar import io as fio
from fftpillar import tablelaw
from fftpillar.laws import BendingLaw, Pillars, pair_geometry
from fftpillar.pairtable import PairTable
from _common import machine_info

R, HP, H_C = 5e-6, 16e-6, 8e-6
PILLARS = Pillars(R, HP, 0.67e6, 0.5)


def linear_table() -> PairTable:
    law = BendingLaw(h_c=H_C)
    k, d_rel = law.pair_stiffness(PILLARS), law.release_displacement(PILLARS)
    offsets = np.linspace(0.0, 2 * R * (1 - 1e-3), 41)
    fractions = np.linspace(0.0, 1.0, 33)
    release = np.minimum(d_rel, 2 * np.sqrt(4 * R * R - offsets**2))
    force = k * fractions[None, :] * release[:, None]
    return PairTable(h_c=H_C, radius=R, offsets=offsets, fractions=fractions,
                     release=release, force=force, normal=0.3 * force,
                     stick=np.ones(force.shape, bool))


def best(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="P = 1e4 and 1e5 only")
    args = ap.parse_args(argv)
    table = linear_table()
    law = tablelaw.TableLaw(h_c=H_C, table=table)
    bending = BendingLaw(h_c=H_C)
    rng = np.random.default_rng(1)
    rows = []
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    for n in sizes:
        rel = np.stack([rng.uniform(-2.2 * R, 2.2 * R, n),
                        rng.uniform(-4.4 * R, 4.4 * R, n)], axis=1)
        geom = pair_geometry(rel, PILLARS)
        out = [np.empty(n), np.empty(n), np.empty(n), np.empty(n, dtype=bool)]
        args_k = (geom.dx, geom.delta_y, geom.active, table.offsets, table.fractions,
                  table.release, table.force, table.normal, *out)
        _tableloops.interpolate(*args_k)                        # compile / load
        repeats = max(3, int(2e6 // n))
        t = {"compiled": best(lambda: _tableloops.interpolate(*args_k), repeats),
             "numpy": best(lambda: tablelaw.interpolate_reference(
                 table, geom.dx, geom.delta_y, geom.active), repeats),
             "bending forces": best(lambda: bending.forces(geom), repeats),
             "table forces": best(lambda: law.forces(geom), repeats)}
        row = {"pairs": n, **{k: v / n * 1e9 for k, v in t.items()},
               "engaged_fraction": float(out[3].mean())}
        rows.append(row)
    names = ["compiled", "numpy", "bending forces", "table forces"]
    print(f"{'pairs':>9} " + " ".join(f"{k + ' ns/pair':>22}" for k in names))
    for row in rows:
        print(f"{row['pairs']:9d} " + " ".join(f"{row[k]:22.2f}" for k in names))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                        "tablelaw.json")
    fio.write_json(path, {"machine": machine_info(), "rows": rows,
                          "units": "ns per pair, best of repeats"})
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
