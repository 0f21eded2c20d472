"""Scale benchmark (issue 21): a periodic cell of about 10^6 sites, the default law.

For each size asked for, the cell ``Interface.periodic(20e-6, radius=5e-6,
height=16e-6, theta=radians(5), lam=1.006, min_sites=N, tol=1e-3)`` with the
default pair law (``RodLaw(h_c=8e-6)``, its bases on the 1 mm layers), 1 mm PDMS
layers, mode "fft", the default relaxation and threads.  Timed, in one process:

``interface_s``
    Building the interface (the supercell search), s.
``model_s``
    Building the :class:`fftpillar.Model` as a first run on this machine would: the
    substrate kernels computed and the FFT plans measured (``FFTW_MEASURE``, both
    transform layouts timed), both into an empty temporary cache (the kernel cache
    and wisdom file that ``fftpillar run`` keeps in ``$FFTPILLAR_CACHE``), and the
    rod law's pair table (read from ``$FFTPILLAR_CACHE`` when that is set and
    holds it, else computed; the record's ``cache`` says whether it was set), s.
``model_plans_s``
    Of ``model_s``, the time in planning the transforms (FFTW and the layout
    choice), s.
``rebuild_s``
    The same model built again, after the slide, in a new process from that cache:
    what a later run of the cell pays (kernels read, plans from the wisdom file;
    the interface's build not counted), s.
``first_s``, ``first_iterations``
    The equilibrium at Y = 0, relaxed from rest.
``increment_s``, ``iterations``
    Each of ``--increments`` increments of a/100 after it (their mean is
    ``per_increment_s``).
``rss_bytes``, ``bytes_per_site``
    The peak resident set of the process after the slide, and its excess over the
    peak after the imports (fftpillar's model and sliding, numpy, pyFFTW:
    ``baseline_bytes``) per site (top + bottom).
    A peak only grows, so each size after the first is measured against the
    larger of the baseline and the peaks before it: run one size per process
    (the default) for a clean number.

Usage::

    python benchmarks/bench_scale.py                      # 10^6 sites, 3 increments
    python benchmarks/bench_scale.py --sites 100000 --increments 5

Prints a table and writes benchmarks/results/scale.json (atomically).  The targets
of issue 21 at 10^6 sites: <= 2 s per increment, <= 600 B per site, a build of
<= 15 s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # before numpy

import fftpillar as fp  # noqa: E402
from fftpillar import io as fio  # noqa: E402
from fftpillar.fftsubstrate import FFTSubstrate  # noqa: E402
from fftpillar.model import Model  # noqa: E402
from fftpillar.sliding import collect, islide  # noqa: E402

from _common import machine_info  # noqa: E402

HERE = Path(__file__).resolve().parent
A, R, HP, H_C, THICKNESS = 20e-6, 5e-6, 16e-6, 8e-6, 1e-3   # m


def _peak() -> int:
    """Peak resident set of this process so far, bytes (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


class _PlanTimer:
    """Wall time spent in ``FFTSubstrate._plan`` while attached (planning)."""

    def __init__(self):
        self.seconds = 0.0
        self._real = FFTSubstrate._plan

    def __enter__(self):
        real, timer = self._real, self

        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return real(*args, **kwargs)
            finally:
                timer.seconds += time.perf_counter() - t

        FFTSubstrate._plan = timed
        return self

    def __exit__(self, *exc):
        FFTSubstrate._plan = self._real


_REBUILD = """
import json, math, sys, time
import fftpillar as fp
from fftpillar.model import Model
min_sites, opts = json.loads(sys.argv[1])
iface = fp.Interface.periodic({a!r}, radius={r!r}, height={hp!r},
                              theta=math.radians(5.0), lam=1.006,
                              min_sites=min_sites, tol=1e-3)
law = fp.RodLaw(h_c={h_c!r}, thickness={t!r}, cache_dir={cache!r})
t = time.perf_counter()
Model(iface, law, fp.Material(thickness={t!r}), mode="fft", substrate_options=opts)
print(time.perf_counter() - t)
"""


def _rebuild_elsewhere(min_sites: int, opts: dict) -> float:
    """Seconds of the same model's build in a new process from the cache ``opts``
    (its wisdom file and kernel folder): what a later run of the cell pays."""
    code = _REBUILD.format(a=A, r=R, hp=HP, h_c=H_C, t=THICKNESS,
                           cache=os.environ.get("FFTPILLAR_CACHE"))
    out = subprocess.run([sys.executable, "-c", code, json.dumps([min_sites, opts])],
                         check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def one(min_sites: int, increments: int, baseline: int) -> dict:
    """Build and slide one cell; the timings (s), iterations and memory (bytes)."""
    t0 = time.perf_counter()
    iface = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5.0),
                                  lam=1.006, min_sites=min_sites, tol=1e-3)
    t1 = time.perf_counter()
    law = fp.RodLaw(h_c=H_C, thickness=THICKNESS,
                    cache_dir=os.environ.get("FFTPILLAR_CACHE"))
    material = fp.Material(thickness=THICKNESS)
    with tempfile.TemporaryDirectory(prefix="fftpillar-scale-") as tmp:
        opts = {"wisdom_file": os.path.join(tmp, "wisdom.json"),
                "cache_dir": os.path.join(tmp, "kernels")}
        with _PlanTimer() as plans:
            model = Model(iface, law, material, mode="fft", substrate_options=opts)
        t2 = time.perf_counter()
        drive = fp.Drive(travel=increments * A / 100, step=A / 100)
        res = collect(islide(model, drive, fp.Relaxation()))
        sites = iface.top.n_sites + iface.bottom.n_sites
        peak = _peak()
        del model
        rebuild = _rebuild_elsewhere(min_sites, opts)
    secs = [float(s) for s in res.seconds]
    its = [int(i) for i in res.iterations]
    return {"min_sites": min_sites, "sites": sites, "n_top": iface.top.n_sites,
            "n_bottom": iface.bottom.n_sites, "interface_s": t1 - t0,
            "model_s": t2 - t1, "model_plans_s": plans.seconds, "rebuild_s": rebuild,
            "first_s": secs[0], "first_iterations": its[0],
            "increment_s": secs[1:], "iterations": its[1:],
            "per_increment_s": sum(secs[1:]) / max(1, len(secs) - 1),
            "ms_per_iteration": 1e3 * sum(secs[1:]) / max(1, sum(its[1:])),
            "all_converged": bool(res.converged.all()), "rss_bytes": peak,
            "bytes_per_site": (peak - baseline) / sites}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, nargs="+", default=[1_000_000],
                    help="min_sites of each cell (default 1000000)")
    ap.add_argument("--increments", type=int, default=3,
                    help="increments of a/100 after the first equilibrium (default 3)")
    ap.add_argument("--output", default=str(HERE / "results" / "scale.json"))
    args = ap.parse_args(argv)
    for name, value in (("sites", min(args.sites)), ("increments", args.increments)):
        if value < 1:
            raise ValueError(f"--{name}: got {value}; expected a positive integer")
    baseline = _peak()
    records = []
    for n in args.sites:
        rec = one(n, args.increments, max([baseline] + [r["rss_bytes"] for r in records]))
        records.append(rec)
        print(f"# min_sites {n}: {rec['sites']} sites done", file=sys.stderr, flush=True)
    header = ("sites", "interface_s", "model_s", "model_plans_s", "rebuild_s",
              "first_s", "per_increment_s",
              "ms_per_iteration", "bytes_per_site")
    print(" ".join(f"{h:>16}" for h in header))
    for r in records:
        print(" ".join(f"{r[h]:>16.4g}" if isinstance(r[h], float) else f"{r[h]:>16}"
                       for h in header))
    out = {"benchmark": "scale", "command": "python benchmarks/bench_scale.py "
           + " ".join(argv if argv is not None else sys.argv[1:]),
           "machine": machine_info(),
           # where the pair table came from, without the folder (no machine paths)
           "cache": "$FFTPILLAR_CACHE" if os.environ.get("FFTPILLAR_CACHE") else None,
           "baseline_bytes": baseline, "baseline_before_numpy_bytes": BASELINE,
           "law": fp.RodLaw(h_c=H_C, thickness=THICKNESS).summary(),
           "records": records, "loadavg_end": list(os.getloadavg())}
    path = Path(args.output)
    if path.parent == Path("."):
        path = HERE / "results" / path.name
    fio.write_json(path, out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
