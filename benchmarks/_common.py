"""What the benchmark scripts share: the machine record of their JSON, the
smooth FFT lengths of the floor they compare against, and the per-part timer of
the relaxation (:class:`Parts`).

Imported by the scripts of this folder as ``from _common import ...`` (a script's
own folder is first on ``sys.path`` when it runs as ``python benchmarks/<name>.py``).
"""

from __future__ import annotations

import os
import platform
import time
from collections import defaultdict

import numpy as np
import pyfftw

__all__ = ["machine_info", "smooth_length", "results_path", "Parts", "PARTS"]

#: The parts of one relaxation iteration that :class:`Parts` times.
PARTS = ("transforms", "search", "contact", "vector", "glue")


def results_path(out: str) -> str:
    """Where a script writes its ``--out``: a bare file name goes into this
    folder's ``results/`` (as the commands the README and the records quote, e.g.
    ``--out relax-floor-rod.json``); a path with a folder is used as given."""
    if os.path.dirname(out):
        return out
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", out)


def machine_info() -> dict:
    """The machine a benchmark ran on, for its JSON: cpus, versions, platform and the
    load average (1, 5, 15 min) when this is called (the machine is shared: the load
    says how much the timings mean)."""
    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "pyfftw": pyfftw.__version__,
            "platform": platform.platform(), "load_average": list(os.getloadavg())}


def smooth_length(n: int) -> int:
    """Smallest 5-smooth integer >= n (factors 2, 3, 5 only): the length of the smooth
    grid whose transforms are the floor of a layer of n sites."""
    m = n
    while True:
        k = m
        for p in (2, 3, 5):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


class Parts:
    """Wall time of a relaxation by part, measured by wrapping the library's calls.

    ``attach(fp, model)`` replaces, until ``detach()``, the calls each part is made
    of with timed wrappers (exclusive time: a call's time excludes the wrapped
    calls it makes):

    ``transforms``
        the substrate operator applications (scatter, FFTW, 2 x 2 product, gather:
        ``FFTSubstrate._apply`` of both layers; the model's ``LayerRunner`` calls
        when the two layers run on two threads);
    ``search``
        ``contact.find_pairs`` (the cell list, or the exact test on a Verlet list);
    ``contact``
        the pair geometry, the law's forces and engaged flags, ``pair_forces``,
        the compiled passes of :mod:`fftpillar._pairloops` (Verlet check,
        separations, accumulation and restoring force) and the fused pass of
        :mod:`fftpillar._contactpass` (all of these in one call);
    ``vector``
        the solver's and the mass weighting's vector passes that are calls
        (:mod:`fftpillar._vec`, the driver's norm and finiteness test, the fused
        direction and update of :mod:`fftpillar._loops`); an inline numpy
        expression (e.g. an older library's Euler update) counts as glue;
    ``glue``
        the rest of the wall time (``total - sum``): Python, positions, inline
        numpy, solver bookkeeping.

    Each wrapper costs ~1 us a call (~20 calls an iteration): < 1 % of an
    iteration of 10^5 sites.  Works on any version of the package that has the
    names (a missing one is skipped), so that two versions can be compared.
    """

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)            # "part:name" -> calls
        self._stack = []
        self._undo = []

    def _wrap(self, owner, name, part):
        real = getattr(owner, name, None)
        if real is None:
            return
        had = name in vars(owner)
        previous = vars(owner).get(name)
        stack, seconds, calls = self._stack, self.seconds, self.calls
        key = f"{part}:{name}"

        def timed(*args, **kwargs):
            # find_pairs on a Verlet list only applies the exact test: counted apart
            calls[key if kwargs.get("candidates") is None else key + "(candidates)"] += 1
            stack.append(0.0)
            t = time.perf_counter()
            try:
                return real(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t
                inner = stack.pop()
                seconds[part] += dt - inner
                if stack:
                    stack[-1] += dt

        setattr(owner, name, timed)
        self._undo.append((owner, name, had, previous))

    def attach(self, fp, model):
        """Wrap the calls of package ``fp`` (fftpillar or another version of it)
        that ``model`` (a Model of that package) runs."""
        import importlib
        mod = {n: importlib.import_module(f"{fp.__name__}.{n}")
               for n in ("contact", "relax", "_pairloops", "_loops", "_vec")}
        try:
            mod["_contactpass"] = importlib.import_module(f"{fp.__name__}._contactpass")
        except ImportError:                  # a version without the fused pass
            pass
        if getattr(getattr(model, "_layers", None), "concurrent", False):
            # the layers' operators on two threads: timed as one call (the stack of
            # exclusive times is this thread's)
            self._wrap(model, "_layers", "transforms")
        else:
            for sub in (model.top_substrate, model.bottom_substrate):
                self._wrap(sub, "_apply", "transforms")
        self._wrap(mod["contact"], "find_pairs", "search")
        for name in ("pair_geometry", "pair_forces"):
            self._wrap(mod["contact"], name, "contact")
        for name in ("forces", "engaged"):
            self._wrap(type(model.law), name, "contact")
        for name in ("max_moved", "separations", "residual"):
            self._wrap(mod["_pairloops"], name, "contact")
        if "_contactpass" in mod:
            self._wrap(mod["_contactpass"], "contact_pass", "contact")
        for name in ("pair_direction", "linear_update"):
            self._wrap(mod["_loops"], name, "vector")
        for name in ("max_norm", "add_scaled"):
            self._wrap(mod["_vec"], name, "vector")
        for name in ("_dot", "node_norms", "_check_finite_force", "_clip_per_node"):
            self._wrap(mod["relax"], name, "vector")
        return self

    def detach(self):
        """Undo :meth:`attach` (last wrapped first)."""
        for owner, name, had, previous in reversed(self._undo):
            if had:
                setattr(owner, name, previous)
            else:
                delattr(owner, name)     # inherited: the class's (or base's) again
        self._undo.clear()

    def per_iteration(self, wall: float, iterations: int) -> dict:
        """``{part: ms per iteration}`` with ``glue = wall - sum`` of the others."""
        n = max(1, iterations)
        out = {p: 1e3 * self.seconds.get(p, 0.0) / n for p in PARTS if p != "glue"}
        out["glue"] = 1e3 * wall / n - sum(out.values())
        return out
