"""Vector reductions shared by the solvers and the operator checks (a leaf module)."""

from __future__ import annotations

import numpy as np

__all__ = ["dot"]


def dot(a, b) -> float:
    """Euclidean inner product of two arrays of the same shape, e.g. (N, 2).

    ``einsum`` rather than ``np.vdot``: the BLAS ``ddot`` behind ``vdot`` may start
    threads, and on a busy 2-core machine one call then took milliseconds instead
    of microseconds (measured: 4 ms vs 15 us at n = 2e4).
    """
    return float(np.einsum("na,na->", a, b))
