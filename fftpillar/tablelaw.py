"""Tabulated pair laws: a single-pair table (:class:`~fftpillar.pairtable.PairTable`)
evaluated in a slide.

Conventions
-----------
SI units: m, N, N/m.  The per-pair geometry is :class:`fftpillar.laws.PairGeometry`
(``dx`` across the sliding direction, ``delta_y = s dy + sqrt(4R^2 - dx^2)``, the
sense ``s``); every force is the force ON THE TOP pillar.

Evaluation (the model document, section on pair laws, "Tabulated laws")
------------------------------------------------------------------------
A pair is engaged while ``d <= 2R``, ``|dx|`` lies within the table's offsets and
``0 <= delta_y < delta_rel(|dx|)``, ``delta_rel`` interpolated linearly in ``|dx|``
between the table's rows.  Where engaged,

    F_y = -s P(|dx|, t),   F_x = 0,   N = N(|dx|, t),   t = delta_y / delta_rel(|dx|),

P and N bilinear in (|dx|, t) on the table's grid (:mod:`fftpillar._tableloops`,
compiled; :func:`interpolate_reference`, numpy, is the same arithmetic); elsewhere
all are 0.  F_x = 0 is the planar reduction of the pair solver (the rods bend in
the plane of sliding only); it is also the "zero" transverse rule of
:class:`fftpillar.laws.BendingLaw`, the one rule with equilibria on compliant
substrates (it pushes a pair only along e_s, back into the engaged region at every
release).  The normal force comes from the table, not from the balance formula.
The stiffness of a pair is ``|dP/d delta_y|`` in its cell; the bound for explicit
steps is the largest slope over the table (:func:`slope_bound`).  The force drops to
0 at the release, so ``abrupt_release = True``.

Laws
----
:class:`RodLaw` (``"rod"``)
    The table of the geometrically exact pair solver
    (:func:`fftpillar.pairmech.pair_table`), built on first use for the pillars it
    meets and cached on disk (:func:`rod_table`); evaluated with the row
    ``|dx| = 2R`` appended (:func:`close_table`: P, N and the release fall to 0 at
    the grazing offset instead of jumping there).
:class:`TableLaw` (``"table"``)
    A table given as data: a :class:`PairTable`, or in a run file the ``.npz``
    file that ``fftpillar pair-table`` writes (:func:`write_pair_table`).

Files
-----
A table file is an ``.npz`` of float64 arrays (``h_c``, ``radius``, ``offsets``,
``fractions``, ``release``, ``force``, ``normal``, ``stick`` as 0/1 and
``parameters``, the UTF-8 bytes of its JSON), with a SHA-256 checksum over them
(:func:`fftpillar._cache.write_arrays`); a file that fails it is refused.  The
disk cache of :class:`RodLaw` uses the same machinery as the FFT kernels
(``pairtable-<key>.npz`` next to the kernels, ``key`` the SHA-256 of every
parameter of the table); a damaged cache file is reported with a RuntimeWarning
naming it and rebuilt.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _cache, _tableloops
from ._validate import nonnegative, positive
from .material import Material
from .pairtable import PairTable
from .pillars import H_C_MIN_FRACTION, Pillars, check_h_c

__all__ = ["RodLaw", "TableLaw", "interpolate_reference", "offset_buckets",
           "slope_bound", "rod_table", "close_table", "table_key", "write_pair_table",
           "read_pair_table", "table_summary", "TABLE_FORMAT"]

#: Format tag of table files and cache keys (bumped when the layout changes).
TABLE_FORMAT = "fftpillar-pairtable-1"
_ARRAYS = ("h_c", "radius", "offsets", "fractions", "release", "force", "normal",
           "stick", "parameters")


# ------------------------------------------------------------- evaluation
def interpolate_reference(table: PairTable, dx, delta_y, active):
    """The numpy reference of the compiled interpolation (same arithmetic, same bits).

    Parameters
    ----------
    table : PairTable
    dx, delta_y : array_like, shape (P,)
        Lateral offset (m, any sign) and shear displacement (m) of each pair.
    active : array_like of bool, shape (P,)
        ``d <= 2R``.

    Returns
    -------
    force, normal, slope : ndarray, shape (P,)
        P (N), N (N) and ``|dP/d delta_y|`` (N/m); 0 where not engaged.
    engaged : ndarray of bool, shape (P,)
    """
    o, f, rel = table.offsets, table.fractions, table.release
    a = np.abs(np.asarray(dx, dtype=float))
    d = np.asarray(delta_y, dtype=float)
    inside = np.asarray(active, dtype=bool) & (a <= o[-1])
    ac = np.where(inside, a, 0.0)
    k = np.clip(np.searchsorted(o, ac, side="right") - 1, 0, o.size - 2)
    u = (ac - o[k]) / (o[k + 1] - o[k])
    r = rel[k] + u * (rel[k + 1] - rel[k])
    on = inside & (d >= 0.0) & (d < r)
    t = np.divide(d, r, out=np.zeros_like(d), where=on)
    m = np.clip(np.searchsorted(f, t, side="right") - 1, 0, f.size - 2)
    dt = f[m + 1] - f[m]
    v = (t - f[m]) / dt

    def bilinear(x):
        lo = x[k, m] + u * (x[k + 1, m] - x[k, m])
        hi = x[k, m + 1] + u * (x[k + 1, m + 1] - x[k, m + 1])
        return lo, hi

    lo, hi = bilinear(table.force)
    force = np.where(on, lo + v * (hi - lo), 0.0)
    r_safe = np.where(on, r, 1.0)
    slope = np.where(on, np.abs((hi - lo) / dt / r_safe), 0.0)
    lo, hi = bilinear(table.normal)
    normal = np.where(on, lo + v * (hi - lo), 0.0)
    return force, normal, slope, on


def _evaluate(table: PairTable, geom):
    """(P, N, slope, engaged) of the pairs of ``geom`` (compiled kernel)."""
    n = geom.dx.shape[0]
    p, nf, k = np.empty(n), np.empty(n), np.empty(n)
    on = np.empty(n, dtype=bool)
    _tableloops.interpolate(np.ascontiguousarray(geom.dx, dtype=float),
                            np.ascontiguousarray(geom.delta_y, dtype=float),
                            np.ascontiguousarray(geom.active, dtype=bool),
                            table.offsets, table.fractions, table.release,
                            table.force, table.normal, p, nf, k, on)
    return p, nf, k, on


def offset_buckets(table: PairTable) -> np.ndarray:
    """The bucket table of ``table``'s offsets (:func:`fftpillar._tableloops.
    offset_buckets`), made on first use and kept on the (immutable) table."""
    buckets = table.__dict__.get("_offset_buckets")
    if buckets is None:
        buckets = _tableloops.offset_buckets(table.offsets)
        buckets.setflags(write=False)
        object.__setattr__(table, "_offset_buckets", buckets)
    return buckets


def slope_bound(table: PairTable) -> float:
    """Largest ``|dP/d delta_y|`` over the table, N/m.

    In the cell (k, m) the slope is ``|A + B u| / (dt (r_k + (r_{k+1} - r_k) u))``, a
    ratio of two linear functions of ``u``, monotone on [0, 1]; its maximum is at a
    row: ``max |P[k, m+1] - P[k, m]| / (dt_m r_k)`` over the rows with ``r_k > 0``.
    (A row with ``r_k = 0`` never engages; with its force 0 there, as the solver
    writes it, the slope of the cell beside it tends to the other row's value.)
    """
    rows = table.release > 0
    if not np.any(rows):
        return 0.0
    dP = np.abs(np.diff(table.force[rows], axis=1))
    dt = np.diff(table.fractions)
    return float(np.max(dP / dt[None, :] / table.release[rows][:, None]))


def close_table(table: PairTable) -> PairTable:
    """``table`` with the row ``|dx| = 2R`` appended (release 0, P = N = 0, slip),
    unless its last offset is already 2R.

    At ``|dx| = 2R`` the pillars only graze: no force and no engagement.  A table
    whose offsets stop below 2R (the pair solver's stop just below it,
    :func:`fftpillar.pairmech.table_offsets`) would otherwise drop its last row's
    force to 0 at once where ``|dx|`` passes the last offset, a jump in the lateral
    offset that a relaxation cannot settle; with the row the force, the normal force
    and the release fall linearly to 0 over the last interval.
    """
    two_r = 2.0 * table.radius
    if table.offsets[-1] >= two_r:
        return table
    zeros = np.zeros((1, table.fractions.size))
    return dataclasses.replace(
        table, offsets=np.append(table.offsets, two_r),
        release=np.append(table.release, 0.0),
        force=np.vstack([table.force, zeros]), normal=np.vstack([table.normal, zeros]),
        stick=np.vstack([table.stick, zeros.astype(bool)]))


def _forces(p, geom):
    return (-geom.s * p)[:, None] * geom.e_s + (0.0 * p)[:, None] * geom.e_x


# ------------------------------------------------------------------ files
def _plain(value):
    """numpy scalars and arrays in a table's parameters as plain JSON values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"parameters: got {type(value).__name__}; expected JSON-able values")


def _arrays(table: PairTable) -> dict:
    text = json.dumps(table.parameters, sort_keys=True, default=_plain).encode("utf-8")
    return {"h_c": np.array(table.h_c), "radius": np.array(table.radius),
            "offsets": table.offsets, "fractions": table.fractions,
            "release": table.release, "force": table.force, "normal": table.normal,
            "stick": table.stick.astype(np.float64),
            "parameters": np.frombuffer(text, dtype=np.uint8).astype(np.float64)}


def _table(arrays: dict) -> PairTable:
    text = bytes(np.asarray(arrays["parameters"], dtype=np.uint8)).decode("utf-8")
    return PairTable(h_c=float(arrays["h_c"]), radius=float(arrays["radius"]),
                     offsets=arrays["offsets"], fractions=arrays["fractions"],
                     release=arrays["release"], force=arrays["force"],
                     normal=arrays["normal"], stick=arrays["stick"] != 0,
                     parameters=json.loads(text))


def write_pair_table(path, table: PairTable) -> Path:
    """Write ``table`` to the ``.npz`` file ``path`` with its checksum (atomic).

    Parameters
    ----------
    path : str or Path
    table : PairTable
        Its ``parameters`` must be JSON-able.
    """
    if not isinstance(table, PairTable):
        raise ValueError(f"table: got {type(table).__name__}; expected PairTable")
    return _cache.write_arrays(path, TABLE_FORMAT, _arrays(table))


def read_pair_table(path) -> PairTable:
    """The :class:`PairTable` of a file written by :func:`write_pair_table`.

    Raises
    ------
    ValueError
        Naming the file: unreadable, not a table file, or its checksum fails.
    """
    path = Path(path)
    got = _cache.read_arrays(path, TABLE_FORMAT, dict.fromkeys(_ARRAYS))
    if isinstance(got, str):
        if "key mismatch" in got:
            got = f"not a pair-table file ({TABLE_FORMAT})"
        raise ValueError(f"table: {path}: {got}; expected a file written by "
                         "fftpillar pair-table (or tablelaw.write_pair_table)")
    try:
        return _table(got)
    except (ValueError, UnicodeError) as exc:
        raise ValueError(f"table: {path}: {exc}") from None


def table_summary(table: PairTable) -> dict:
    """JSON-able summary of a table: grid, release per offset (m), largest P and the
    range of N (N), the parameters."""
    return {"h_c": table.h_c, "radius": table.radius,
            "shape": list(table.shape), "offsets": table.offsets.tolist(),
            "release": table.release.tolist(),
            "max_force": float(table.force.max()),
            "normal_range": [float(table.normal.min()), float(table.normal.max())],
            "stick_fraction": float(table.stick.mean()),
            "max_slope": slope_bound(table), "parameters": table.parameters}


# ------------------------------------------------------------- rod tables
def _solver():
    """:mod:`fftpillar.pairmech`, imported on first need (the only import of it)."""
    from . import pairmech
    return pairmech


def table_key(pillars: Pillars, material: Material, h_c: float, *, mu: float,
              n_offsets, n_fractions, base_rotation=True, solver_version=None) -> str:
    """SHA-256 (hex) of every parameter a rod table depends on."""
    record = {"format": TABLE_FORMAT, "solver": "fftpillar.pairmech.pair_table",
              "solver_version": solver_version,
              "pillars": [repr(float(getattr(pillars, f.name)))
                          for f in dataclasses.fields(pillars)],
              "material": [repr(float(getattr(material, f.name)))
                           for f in dataclasses.fields(material)],
              "h_c": repr(float(h_c)), "mu": repr(float(mu)),
              "n_offsets": n_offsets, "n_fractions": n_fractions,
              "base_rotation": bool(base_rotation)}
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


@functools.lru_cache(maxsize=64)
def rod_table(pillars: Pillars, material: Material, h_c: float, *, mu: float = 0.4,
              n_offsets=None, n_fractions=None, base_rotation=True,
              cache_dir=None) -> PairTable:
    """The pair solver's table for these parameters: from memory, the disk cache, or
    :func:`fftpillar.pairmech.pair_table` (then written to the cache).

    Parameters
    ----------
    pillars : Pillars
    material : Material
        The substrate under the pillar bases (their base rotation).
    h_c : float
        Height of contact, m.
    mu : float, keyword-only
        Coulomb coefficient of the pillar contact in the solver.
    n_offsets, n_fractions : int or None, keyword-only
        Grid sizes (None: the solver's defaults).
    base_rotation : bool, keyword-only
        Whether the bases rotate on the substrate (False: rigidly clamped).
    cache_dir : str or None, keyword-only
        Folder of the disk cache (None: no disk cache).

    Warns
    -----
    RuntimeWarning
        A cache file that fails its checks (named), which is then rebuilt.
    """
    solver = _solver()
    version = getattr(solver, "__version__", getattr(solver, "VERSION", None))
    key = table_key(pillars, material, h_c, mu=mu, n_offsets=n_offsets,
                    n_fractions=n_fractions, base_rotation=base_rotation,
                    solver_version=version)
    if cache_dir is not None:
        got = _cache.load_arrays(cache_dir, "pairtable", key, dict.fromkeys(_ARRAYS),
                                 what="the pair table", stacklevel=5)
        if got is not None:
            return _table(got)
    kwargs = {"mu": mu}
    if n_offsets is not None:
        kwargs["n_offsets"] = n_offsets
    if n_fractions is not None:
        kwargs["n_fractions"] = n_fractions
    if not base_rotation:                  # passed only when not the solver's default
        kwargs["base_rotation"] = False
    table = solver.pair_table(pillars, material, h_c, **kwargs)
    if not isinstance(table, PairTable):
        raise TypeError(f"fftpillar.pairmech.pair_table returned "
                        f"{type(table).__name__}; expected PairTable")
    if cache_dir is not None:
        Path(cache_dir).mkdir(parents=True, exist_ok=True)
        _cache.save_arrays(cache_dir, "pairtable", key, _arrays(table))
    return table


def _optional_count(name, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 2:
        raise ValueError(f"{name}: got {value!r}; expected an integer >= 2 or None "
                         "(the solver's default)")
    return int(value)


# ------------------------------------------------------------------- laws
@dataclass(frozen=True, eq=False)
class RodLaw:
    """The pair solver's table as a pair law [ours]: large-deflection rods with shear,
    base rotation on the substrate, Coulomb contact (stick and slip), and the normal
    force of the same equilibrium.

    On first use with given pillars the law gets its table from :func:`rod_table`
    (memory, the disk cache, or :func:`fftpillar.pairmech.pair_table`); it is then
    evaluated as the module docstring says (F_x = 0, N from the table).

    Parameters
    ----------
    h_c : float
        Height of contact, m, in (0, h_p].
    mu : float, optional
        Coulomb coefficient of the pillar contact in the pair solver (0.4, the
        paper's FE value).  Not a normal-balance coefficient: N is the solver's.
    n_offsets : int or None, optional
        Rows of the table: offsets ``|dx|`` from 0 to just below 2R, crowded towards
        2R (None: the solver's default, 81; :func:`fftpillar.pairmech.pair_table`).
    n_fractions : int or None, optional
        Columns of the table: fractions ``delta_y / delta_rel`` of the path to the
        release, uniform in [0, 1] (None: the solver's default, 201).
    thickness : float, optional
        Thickness of the substrate under the bases, m (``inf``: a half-space), for
        their base rotation; the substrate's G and nu are the pillars'.  A run file
        that omits it takes ``[material] thickness``.
    base_rotation : bool, optional
        Whether the bases rotate on the substrate (default True; False clamps them
        rigidly, the classical cantilever).
    cache_dir : str or None, optional
        Disk cache of the tables (None: none).  Not a run-file key: a run file
        uses the kernels' cache (``$FFTPILLAR_CACHE``).  Not in :meth:`summary`.
    """

    #: Not a field: the force drops to 0 at the release (see PairLaw).
    abrupt_release = True

    h_c: float                          # height of contact, m, in (0, h_p]
    mu: float = 0.4                     # Coulomb coefficient of the pair contact
    n_offsets: int | None = None        # |dx| grid size; None -> solver default
    n_fractions: int | None = None      # t grid size; None -> solver default
    thickness: float = math.inf         # substrate thickness under the bases, m
    base_rotation: bool = True          # bases rotate on the substrate
    cache_dir: str | None = None        # disk cache folder; None -> no disk cache

    def __post_init__(self):
        object.__setattr__(self, "h_c", positive("h_c", self.h_c, " m"))
        object.__setattr__(self, "mu", nonnegative("mu", self.mu))
        for name in ("n_offsets", "n_fractions"):
            object.__setattr__(self, name, _optional_count(name, getattr(self, name)))
        t = self.thickness
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0:
            raise ValueError(f"thickness: got {t!r}; expected a positive thickness, m, "
                             "or inf for a half-space")
        object.__setattr__(self, "thickness", float(t))
        if not isinstance(self.base_rotation, (bool, np.bool_)):
            raise ValueError(f"base_rotation: got {self.base_rotation!r}; expected True "
                             "or False")
        object.__setattr__(self, "base_rotation", bool(self.base_rotation))
        if self.cache_dir is not None and not isinstance(self.cache_dir, (str, Path)):
            raise ValueError(f"cache_dir: got {self.cache_dir!r}; expected a folder "
                             "path or None")
        # the table of each Pillars met (expensive and fixed; dataclasses.replace
        # gives a new law with an empty memo)
        object.__setattr__(self, "_memo", {})

    @classmethod
    def from_run_file(cls, values: dict, context) -> dict:
        """Run-file keys -> keyword values: ``cache_dir`` is refused (the cache is the
        kernels', ``context.cache_dir``), ``thickness`` defaults to the material's."""
        if "cache_dir" in values:
            raise ValueError("cache_dir: a run file may not name files fftpillar "
                             "writes; the table cache is $FFTPILLAR_CACHE")
        values = dict(values)
        values.setdefault("thickness", context.material.thickness)
        if context.cache_dir is not None:
            values["cache_dir"] = str(context.cache_dir)
        return values

    def material(self, pillars: Pillars) -> Material:
        """The substrate of the base rotation: the pillars' G and nu, ``thickness``."""
        return Material(shear_modulus=pillars.shear_modulus, poisson=pillars.poisson,
                        thickness=self.thickness)

    def table(self, pillars: Pillars) -> PairTable:
        """The table of these pillars (:func:`rod_table`, once per Pillars), closed
        at ``|dx| = 2R`` (:func:`close_table`)."""
        got = self._memo.get(pillars)
        if got is None:
            self.check(pillars)
            got = rod_table(pillars, self.material(pillars), self.h_c, mu=self.mu,
                            n_offsets=self.n_offsets, n_fractions=self.n_fractions,
                            base_rotation=self.base_rotation,
                            cache_dir=None if self.cache_dir is None
                            else str(self.cache_dir))
            got = close_table(got)          # the solver's offsets stop below 2R
            self._memo[pillars] = got
        return got

    def check(self, pillars: Pillars) -> None:
        """Raise ValueError unless h_c lies in (0, h_p] (does not build the table)."""
        check_h_c(self.h_c, pillars)

    def h_c_range(self, pillars: Pillars) -> tuple:
        """``(H_C_MIN_FRACTION h_p, h_p)``, m: a table is built for each h_c."""
        return H_C_MIN_FRACTION * pillars.height, pillars.height

    def engaged(self, geom) -> np.ndarray:
        """True where ``0 <= delta_y < delta_rel(|dx|)`` (and d <= 2R), shape (P,)."""
        return _evaluate(self.table(geom.pillars), geom)[3]

    def forces(self, geom) -> np.ndarray:
        """Force on the top pillar, ``-s P e_s``, N, shape (P, 2)."""
        return _forces(_evaluate(self.table(geom.pillars), geom)[0], geom)

    def normal_forces(self, geom, force) -> np.ndarray:
        """N of each pair from the table, N, shape (P,); 0 where not engaged."""
        return _evaluate(self.table(geom.pillars), geom)[1]

    def stiffness(self, geom) -> np.ndarray:
        """``|dP/d delta_y|`` from the table where engaged, else 0, N/m, shape (P,)."""
        return _evaluate(self.table(geom.pillars), geom)[2]

    def stiffness_bound(self, pillars: Pillars) -> float:
        """Largest slope over the table, N/m (:func:`slope_bound`)."""
        return slope_bound(self.table(pillars))

    def summary(self) -> dict:
        """``{"law": "rod", <every parameter but cache_dir>}`` (JSON-able)."""
        out = {"law": "rod"}
        for f in dataclasses.fields(self):
            if f.name != "cache_dir":
                out[f.name] = getattr(self, f.name)
        return out


@dataclass(frozen=True, eq=False)
class TableLaw:
    """A single-pair table given as data, as a pair law [data].

    The table may come from any source (measurements, another solver, a table
    ``fftpillar pair-table`` wrote); it is evaluated as the module docstring says
    (F_x = 0, N from the table).  One table holds one h_c, so load control, which
    searches h_c, needs :class:`RodLaw` (or a quartic fit) instead.

    Parameters
    ----------
    h_c : float
        Height of contact, m: the table's own (to 1e-12 relative).
    table : PairTable
        The table; in a run file the path of its ``.npz`` file (relative to the run
        file, inside its folder), read by :func:`read_pair_table`.
    """

    #: Not a field: the force drops to 0 at the release (see PairLaw).
    abrupt_release = True

    h_c: float            # height of contact, m: the table's
    table: PairTable      # the single-pair table (run file: an .npz path)

    def __post_init__(self):
        object.__setattr__(self, "h_c", positive("h_c", self.h_c, " m"))
        if not isinstance(self.table, PairTable):
            raise ValueError(f"table: got {type(self.table).__name__}; expected a "
                             "PairTable (run file: the path of an .npz table file)")
        if not abs(self.h_c - self.table.h_c) <= 1e-12 * self.table.h_c:
            raise ValueError(f"h_c: got {self.h_c!r} m; expected the table's h_c, "
                             f"{self.table.h_c!r} m")

    @classmethod
    def from_run_file(cls, values: dict, context) -> dict:
        """Run-file keys -> keyword values: ``table`` (a path) is read as a table file."""
        values = dict(values)
        if "table" in values:
            values["table"] = read_pair_table(context.path("table", values["table"]))
        return values

    def check(self, pillars: Pillars) -> None:
        """Raise ValueError unless h_c lies in (0, h_p] and the table's R is the
        pillars' (to 1e-12 relative)."""
        check_h_c(self.h_c, pillars)
        if not abs(self.table.radius - pillars.radius) <= 1e-12 * pillars.radius:
            raise ValueError(f"table: got a table for R = {self.table.radius!r} m; "
                             f"expected the pillars' radius {pillars.radius!r} m")

    def h_c_range(self, pillars: Pillars) -> tuple:
        """``(h_c, h_c)``, m: one table, one height of contact."""
        return self.h_c, self.h_c

    def engaged(self, geom) -> np.ndarray:
        """True where ``0 <= delta_y < delta_rel(|dx|)`` (and d <= 2R), shape (P,)."""
        return _evaluate(self.table, geom)[3]

    def forces(self, geom) -> np.ndarray:
        """Force on the top pillar, ``-s P e_s``, N, shape (P, 2)."""
        return _forces(_evaluate(self.table, geom)[0], geom)

    def normal_forces(self, geom, force) -> np.ndarray:
        """N of each pair from the table, N, shape (P,); 0 where not engaged."""
        return _evaluate(self.table, geom)[1]

    def stiffness(self, geom) -> np.ndarray:
        """``|dP/d delta_y|`` from the table where engaged, else 0, N/m, shape (P,)."""
        return _evaluate(self.table, geom)[2]

    def stiffness_bound(self, pillars: Pillars) -> float:
        """Largest slope over the table, N/m (:func:`slope_bound`)."""
        self.check(pillars)
        return slope_bound(self.table)

    def summary(self) -> dict:
        """``{"law": "table", "h_c": ..., "table": {shape, sha256, parameters}}``."""
        digest = _cache.checksum(TABLE_FORMAT, *_arrays(self.table).values())
        return {"law": "table", "h_c": self.h_c,
                "table": {"shape": list(self.table.shape), "sha256": digest,
                          "parameters": self.table.parameters}}
