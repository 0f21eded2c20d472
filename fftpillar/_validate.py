"""The project's one set of scalar validators (a leaf module: no fftpillar imports).

Every public entry point validates its inputs early and raises ``ValueError``
with one line that names the parameter, the value and what was expected
(``"radius: got -1.0 m; expected a positive finite number"``).  The number
checks of the lattice, the Green's functions, the substrate operators, the pair
laws and the run-file reader are the functions here; modules keep their own
checks only where the rule is theirs (a 2 x 2 integer matrix, a supercell, a
force table).

A number is a real scalar that is not a bool: Python ``int`` and ``float``,
numpy scalars, 0-d arrays and anything else ``float()`` accepts, except ``str``,
``bytes``, ``None`` and bools (``True`` is not a length).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["is_real", "is_int", "finite", "positive", "nonnegative", "count",
           "poisson", "finite_array", "vectors"]


def is_real(value) -> bool:
    """True for a real scalar of a number type (numpy scalars count), not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def is_int(value) -> bool:
    """True for an integer (numpy integers count), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _number(name, value, unit, expected) -> float:
    """``float(value)``, or ``ValueError`` for bools, text, None and non-numbers."""
    if value is None or isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name}: got {value!r}{unit}; expected {expected}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: got {value!r}{unit}; expected {expected}") from None


def finite(name: str, value, unit: str = "") -> float:
    """A finite number as a float; ``unit`` (e.g. ``" m"``) follows the value."""
    v = _number(name, value, unit, "a finite number")
    if not math.isfinite(v):
        raise ValueError(f"{name}: got {value!r}{unit}; expected a finite number")
    return v


def positive(name: str, value, unit: str = "", *, allow_inf: bool = False) -> float:
    """A number > 0 as a float: finite, or also ``math.inf`` with ``allow_inf``."""
    expected = "a positive finite number" + (" or math.inf" if allow_inf else "")
    v = _number(name, value, unit, expected)
    if math.isnan(v) or (math.isinf(v) and not allow_inf) or not v > 0:
        raise ValueError(f"{name}: got {value!r}{unit}; expected {expected}")
    return v


def nonnegative(name: str, value, unit: str = "") -> float:
    """A finite number >= 0 as a float."""
    v = _number(name, value, unit, "a non-negative finite number")
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name}: got {value!r}{unit}; expected a non-negative finite "
                         "number")
    return v


def count(name: str, value) -> int:
    """A positive integer (not a bool) as an int."""
    if not is_int(value) or value < 1:
        raise ValueError(f"{name}: got {value!r}; expected a positive integer")
    return int(value)


def poisson(value) -> float:
    """Poisson's ratio: a number in (-1, 0.5], as a float (the one range check)."""
    v = _number("poisson", value, "", "a number in (-1, 0.5]")
    if not (-1.0 < v <= 0.5):
        raise ValueError(f"poisson: got {value!r}; expected a number in (-1, 0.5]")
    return v


def finite_array(name: str, value) -> np.ndarray:
    """Finite numbers (a scalar or an array of any shape) as a float ndarray."""
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise ValueError(f"{name}: got {value!r}; expected finite numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: got {value!r}; expected finite numbers") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got {value!r}; expected finite values")
    return arr


def vectors(name: str, value, n=None) -> np.ndarray:
    """Finite in-plane vectors as a float ndarray of shape (P, 2) (``(n, 2)`` if given).

    The pair search and the per-pillar sums take positions and forces through it
    (:mod:`fftpillar.contact`).
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(P, 2)"
        raise ValueError(f"{name}: got shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got non-finite values; expected finite coordinates")
    return arr
