"""Means over a drive window: the project's one selection of "the increments in it".

A leaf module (no fftpillar imports).  The window ``(Y_min, Y_max)``, m, is
closed, and its edges are widened by 1e-12 relative so that drive values
accumulated in floating point on an edge count.  Used by the run summary's
friction stress and mean normal stress (:func:`fftpillar.runner.steady_means`)
and by load control (:func:`fftpillar.loadcontrol.mean_over`), and by
:meth:`fftpillar.sliding.SlideResult.friction_stress`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["in_window", "window_mean"]


def in_window(drive_values, window) -> np.ndarray:
    """Mask of the increments whose drive lies in ``window``, shape (n,).

    Parameters
    ----------
    drive_values : array_like, shape (n,)
        Drive Y of each increment, m.
    window : pair of float
        (Y_min, Y_max), m.
    """
    y = np.asarray(drive_values, dtype=float)
    lo, hi = window
    return (y >= lo - 1e-12 * abs(lo)) & (y <= hi + 1e-12 * abs(hi))


def window_mean(drive_values, values, window) -> float:
    """Mean of ``values`` (shape (n,)) over the increments in ``window``; NaN if none."""
    sel = in_window(drive_values, window)
    if not sel.any():
        return math.nan
    return float(np.mean(np.asarray(values, dtype=float)[sel]))
