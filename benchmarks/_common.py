"""What the benchmark scripts share: the machine record of their JSON, and the
smooth FFT lengths of the floor they compare against.

Imported by the scripts of this folder as ``from _common import ...`` (a script's
own folder is first on ``sys.path`` when it runs as ``python benchmarks/<name>.py``).
"""

from __future__ import annotations

import os
import platform

import numpy as np
import pyfftw

__all__ = ["machine_info", "smooth_length"]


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
