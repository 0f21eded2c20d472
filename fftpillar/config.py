"""Run files: TOML <-> run specification (frozen dataclasses).

A run file is a TOML document whose tables map one-to-one onto the library's
parameter dataclasses; the keys of a table are the field names of its class.

=====================  ==========================================================
table                  maps onto
=====================  ==========================================================
``[geometry]``         :class:`Geometry` -> :meth:`Interface.open` / ``.periodic``
``[material]``         :class:`fftpillar.substrate.Material` (top substrate and
                       the pillars)
``[bottom_material]``  :class:`~fftpillar.substrate.Material` (optional; default
                       the same as ``[material]``)
``[pillar_material]``  :class:`~fftpillar.substrate.Material` (optional): the
                       pillars' G and nu, apart from the substrates (e.g. a
                       rigid-substrate limit: a huge ``[material]`` G with PDMS
                       pillars); default the same as ``[material]``
``[contact]``          ``law = <name>`` -> the class ``LAWS[name]``: ``"rod"``
                       :class:`fftpillar.tablelaw.RodLaw` (the default law of
                       the examples), ``"bending"``
                       :class:`fftpillar.laws.BendingLaw`, ``"beam"``
                       :class:`~fftpillar.laws.BeamLaw`,
                       ``"quartic"`` :class:`~fftpillar.laws.QuarticLaw`
                       (``table``: inline array of rows ``[h_c_mm, p1, p2, p3, p4]``
                       or the path of a CSV file, relative to the run file)
``[relaxation]``       :class:`fftpillar.sliding.Relaxation` (optional)
``[drive]``            :class:`fftpillar.sliding.Drive` (``normal_stress``, Pa:
                       load control instead of a fixed h_c, see
                       :mod:`fftpillar.loadcontrol`)
``[substrate]``        :class:`Substrate`: ``mode``, ``threads`` and ``options``
                       (optional)
``[output]``           :class:`Output`: snapshots, checkpoints, steady window
                       (optional)
=====================  ==========================================================

A top-level ``description`` string is allowed.  ``[geometry]``, ``[material]``,
``[contact]`` and ``[drive]`` are required.

Units are SI (m, N, Pa) everywhere, except angles, which are given in degrees
in keys ending in ``_deg`` (``theta_deg``) and converted to radians here.  TOML
writes a half-space as ``thickness = inf``.

Errors are one line, ``ValueError("<file>: [table] key: ...")``: unknown keys,
wrong types, missing required tables or keys, and values rejected by the
library's own validation (re-raised with the file and table prepended).  Numbers
must be TOML numbers (``"0.4"`` and ``true`` are refused); a UTF-8 byte-order
mark at the start of the file is ignored.

Files named in a run file
-------------------------
A run file may only make fftpillar *read* files, and only inside its own
folder: a path (the quartic ``table`` CSV) is resolved against the run file's
folder, and one that leads outside it (an absolute path elsewhere, ``..``, a
symbolic link out of it) is refused.  Error messages about such a file give
line numbers, never its content.  ``[substrate] options`` may not set
``wisdom_file`` or ``cache_dir`` in a run file: both are files fftpillar
*writes*; they are machine settings, chosen by ``$FFTPILLAR_CACHE`` (the
library's :class:`~fftpillar.fftsubstrate.FFTSubstrate` still takes them as
arguments).  So every file a run writes is in its output folder or the cache.

Checks before anything is built
-------------------------------
:meth:`RunSpec.sizes` gives the site counts and FFT grids of both layers from
the ``[geometry]`` table alone (no lattice array), so that
:meth:`RunSpec.memory_estimate` and :meth:`RunSpec.check_memory` can refuse a run
too large for the machine before any of it is built.  :meth:`RunSpec.warnings`
lists suspicious but valid values (an angle that looks like radians).

Also here: a small TOML writer for the data this module reads (:func:`dumps`) and
the fingerprints.  The built-in examples (:func:`example_names`,
:func:`example_path`) are :mod:`fftpillar.builtin`'s and the cache location
(:func:`cache_dir`: ``$FFTPILLAR_CACHE``, else the platform's user cache folder)
:mod:`fftpillar.paths`'s; both are re-exported here.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import inspect
import math
import os
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _inputs, contact
from .builtin import example_description, example_names, example_path
from .paths import CACHE_ENV, cache_dir, kernel_cache_dir, wisdom_path
from . import resources as machine
from ._validate import is_int, is_real, positive
from .lattice import (DEFAULT_MAX_SITES, SEARCH_BYTES_PER_SITE, AngleWarning, Interface,
                      find_supercell)
from .pairtable import PairTable
from .sliding import Drive, Relaxation
from .substrate import AUTO, SUBSTRATE_MODES, Material, choose_mode

__all__ = ["Geometry", "Substrate", "Output", "RunSpec", "load", "loads", "from_dict",
           "dumps", "fingerprint", "physics_fingerprint", "inline_tables", "example_names",
           "example_path",
           "example_description",
           "cache_dir", "kernel_cache_dir", "wisdom_path", "CACHE_ENV", "TABLES",
           "REQUIRED_TABLES", "LAWS"]

#: TOML ``[contact] law`` name -> law class: the one registry of the pair laws.
LAWS = contact.LAWS


#: Largest ``max_sites`` of a run file: its supercell search would take ~12 min
#: and ~21 GB (:func:`fftpillar.lattice.find_supercell`), and a cell that large
#: hundreds of GB.
MAX_SITES_LIMIT = 1_000_000_000


# ------------------------------------------------------------------ run tables
@dataclass(frozen=True)
class Geometry:
    """The ``[geometry]`` table: the two pillar lattices.

    Parameters
    ----------
    kind : {"open", "periodic"}
        Open patches (:meth:`Interface.open`, the paper's set-up) or one periodic
        supercell (:meth:`Interface.periodic`).
    spacing : float
        Bottom lattice spacing a_b, m.
    radius : float
        Pillar radius R, m.
    height : float
        Pillar height h_p, m.
    theta_deg : float, optional
        Misorientation of the top lattice, degrees (default 0; periodic: with
        ``supercell`` given, that cell's own angle).
    lam : float, optional
        Lattice mismatch a_top / a_bottom (default 1; periodic: see ``theta_deg``).
    offset : pair of float, optional
        Registry offset of the top lattice, m; default (a_b/2, a_b/2).
    direction : pair of float
        Sliding direction e_s (normalised by the library); default +y.
    top_shape : pair of int
        Open patches only (required there): sites (n1, n2) of the top patch.
    bottom_shape : pair of int
        Open patches only (required there): sites (n1, n2) of the bottom patch.
    max_sites : int, optional
        Periodic only: the largest cell searched, in sites (top + bottom, after
        ``repeat``); default :data:`fftpillar.supercell.DEFAULT_MAX_SITES` (see
        :func:`fftpillar.lattice.find_supercell`).
    tol : float, optional
        Periodic only: the largest relative strain of the cell, the misfit
        ``|w_b / w_t - lam exp(i theta)| / lam`` that the cell takes up by adjusting
        θ and λ; default :data:`fftpillar.supercell.DEFAULT_TOL`.
    repeat : int, optional
        Periodic only: the found cell repeated ``repeat`` times along each of its
        two vectors (``repeat**2`` times the sites); default 1.
    min_sites : int, optional
        Periodic only: ask for a size.  The cell with at least ``min_sites`` sites
        (top + bottom, after ``repeat``; at most ``max_sites``) within ``tol`` whose
        FFT grids transform fastest by the library's cost model, instead of the
        smallest cell (``Interface.periodic(..., min_sites=N)``); not with
        ``supercell``.
    supercell : pair of pairs of int, optional
        Periodic only: explicit Gaussian integers ``[[p_b, q_b], [p_t, q_t]]``.
    """

    kind: str = "open"
    spacing: float = 20e-6  # a_b, m
    radius: float = 5e-6  # R, m
    height: float = 16e-6  # h_p, m
    theta_deg: float | None = None  # degrees
    lam: float | None = None  # a_t / a_b
    offset: tuple[float, float] | None = None  # m
    direction: tuple[float, float] = (0.0, 1.0)
    top_shape: tuple[int, int] | None = None  # open only
    bottom_shape: tuple[int, int] | None = None  # open only
    max_sites: int | None = None  # periodic only
    min_sites: int | None = None  # periodic only
    tol: float | None = None  # periodic only
    repeat: int | None = None  # periodic only
    supercell: tuple[tuple[int, int], tuple[int, int]] | None = None  # periodic only

    _OPEN_ONLY = ("top_shape", "bottom_shape")
    _PERIODIC_ONLY = ("max_sites", "min_sites", "tol", "repeat", "supercell")
    _SEARCH = ("max_sites", "min_sites", "tol", "repeat")

    def __post_init__(self):
        if self.kind not in ("open", "periodic"):
            raise ValueError(f"kind: got {self.kind!r}; expected 'open' or 'periodic'")
        other = self._PERIODIC_ONLY if self.kind == "open" else self._OPEN_ONLY
        for name in other:
            if getattr(self, name) is not None:
                raise ValueError(f"{name}: applies to kind = "
                                 f"{'periodic' if self.kind == 'open' else 'open'!r} "
                                 f"only; got it with kind = {self.kind!r}")
        if self.kind == "open":
            for name in self._OPEN_ONLY:
                if getattr(self, name) is None:
                    raise ValueError(f"{name}: missing; required with kind = 'open' "
                                     "(two positive integers [n1, n2])")
                shape = getattr(self, name)
                if not all(_is_int(n) and n >= 1 for n in shape):
                    raise ValueError(f"{name}: got {list(shape)!r}; expected two positive "
                                     "integers [n1, n2] (sites of the patch)")
        for name in ("spacing", "radius", "height"):
            _positive(name, getattr(self, name), " m")
        if self.theta_deg is not None and not (_is_number(self.theta_deg)
                                               and math.isfinite(self.theta_deg)):
            raise ValueError(f"theta_deg: got {self.theta_deg!r}; expected a finite "
                             "angle in degrees")
        if self.lam is not None:
            _positive("lam", self.lam, "")
        for name in ("offset", "direction"):
            v = getattr(self, name)
            if v is not None and not all(_is_number(x) and math.isfinite(x) for x in v):
                raise ValueError(f"{name}: got {list(v)!r}; expected two finite numbers")
        for name in ("max_sites", "repeat"):
            v = getattr(self, name)
            if v is not None and not (_is_int(v) and v >= 1):
                raise ValueError(f"{name}: got {v!r}; expected a positive integer")
        if self.max_sites is not None and self.max_sites > MAX_SITES_LIMIT:
            raise ValueError(f"max_sites: got {self.max_sites!r}; expected at most "
                             f"{MAX_SITES_LIMIT:.0e} (the cell search alone takes ~0.7 us "
                             "and ~21 B per site)")
        self._check_min_sites()
        if self.tol is not None:
            _positive("tol", self.tol, "")
        spacings = [("bottom", self.spacing)]
        if self.kind == "open":
            spacings.append(("top", self.spacing * (1.0 if self.lam is None else self.lam)))
        for which, a in spacings:
            if not self.radius < a / 2:
                raise ValueError(f"radius: got {self.radius!r} m with a {which} spacing "
                                 f"of {a!r} m; expected R < a/2 (pillars of one lattice "
                                 "must not overlap)")

    def _check_min_sites(self):
        v = self.min_sites
        if v is None:
            return
        top = DEFAULT_MAX_SITES if self.max_sites is None else self.max_sites
        if not (_is_int(v) and 2 <= v <= top):
            raise ValueError(f"min_sites: got {v!r}; expected an integer in [2, "
                             f"max_sites = {top}] (sites of the cell, top + bottom)")
        if self.supercell is not None:
            raise ValueError(f"min_sites: got {v!r} with an explicit supercell; expected "
                             "one of the two (min_sites selects a cell)")

    def sizes(self) -> tuple:
        """Site counts and FFT grids of both layers, without building them.

        Returns
        -------
        top, bottom : (int, (int, int))
            ``(n_sites, grid_shape)`` of each layer: an open patch's index box, or
            the Smith-normal-form grid ``(d1, d2)`` of a periodic cell (``d1`` the
            gcd of the cell matrix's entries, ``d1 d2`` its determinant, the sites
            per cell).  Exact Python integers however large.  A periodic cell is
            found by :func:`fftpillar.lattice.find_supercell` (integer search only).

        Computed once per table (the supercell search of a large ``max_sites`` takes
        minutes) and kept: a prepare asks for the sizes several times (memory
        estimates before and after the geometry is built).
        """
        cached = self.__dict__.get("_sizes")
        if cached is None:
            cached = self._sizes()
            object.__setattr__(self, "_sizes", cached)    # frozen: a cache, not a field
        return cached

    def _sizes(self) -> tuple:
        if self.kind == "open":
            t, b = (tuple(int(n) for n in s) for s in (self.top_shape, self.bottom_shape))
            return (t[0] * t[1], t), (b[0] * b[1], b)
        if self.supercell is None:
            extra = {name: getattr(self, name) for name in self._SEARCH
                     if getattr(self, name) is not None}
            budget = extra.get("max_sites", DEFAULT_MAX_SITES) // extra.get("repeat", 1) ** 2
            machine.check_memory(
                SEARCH_BYTES_PER_SITE * budget,
                what=f"the supercell search up to max_sites = "
                     f"{extra.get('max_sites', DEFAULT_MAX_SITES)}",
                suggestion="use a smaller max_sites or a larger tol")
            sc = find_supercell(0.0 if self.theta is None else self.theta,
                                1.0 if self.lam is None else self.lam, **extra)
            cells = (sc.w_top, sc.w_bottom)
        else:
            r = 1 if self.repeat is None else int(self.repeat)
            wb, wt = self.supercell
            cells = ((r * wt[0], r * wt[1]), (r * wb[0], r * wb[1]))
        out = []
        for p, q in cells:
            p, q = int(p), int(q)
            det = p * p + q * q
            if det == 0:
                raise ValueError(f"supercell: got {[list(w) for w in self.supercell]!r};"
                                 " expected non-zero Gaussian integers")
            d1 = math.gcd(p, q)
            out.append((det, (d1, det // d1)))
        return tuple(out)

    @property
    def theta(self) -> float | None:
        """Requested misorientation, rad (None when not given)."""
        return None if self.theta_deg is None else math.radians(self.theta_deg)

    def build(self) -> Interface:
        """The :class:`~fftpillar.lattice.Interface` of this table.

        ``theta_deg`` is in degrees by its name, so the library's warning about a
        large angle in radians is not issued here (see :meth:`RunSpec.warnings`).
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AngleWarning)
            return self._build()

    def _build(self) -> Interface:
        common = dict(radius=self.radius, height=self.height, direction=self.direction,
                      offset=self.offset)
        if self.kind == "open":
            return Interface.open(self.top_shape, self.bottom_shape, self.spacing,
                                  theta=0.0 if self.theta is None else self.theta,
                                  lam=1.0 if self.lam is None else self.lam, **common)
        if not hasattr(Interface, "periodic") or not callable(Interface.periodic):
            raise ValueError("kind: 'periodic' needs Interface.periodic, which this "
                             "version of fftpillar.lattice does not provide")
        extra = {name: getattr(self, name) for name in self._SEARCH
                 if getattr(self, name) is not None}
        if self.supercell is not None:
            extra["supercell"] = tuple(tuple(w) for w in self.supercell)
        return Interface.periodic(self.spacing, theta=self.theta, lam=self.lam,
                                  **common, **extra)


@dataclass(frozen=True)
class Substrate:
    """The ``[substrate]`` table.

    Parameters
    ----------
    mode : str
        ``"auto"`` (the default) or a key of
        :data:`fftpillar.substrate.SUBSTRATE_MODES` (``"dense"``, ``"fft"``).  A
        run file's ``"auto"`` is replaced when the file is read by the mode the
        geometry's size asks for (:func:`fftpillar.substrate.choose_mode`):
        :class:`RunSpec` ``substrate.mode`` is never "auto".
    options : dict
        Keyword options of the substrate (FFT mode: e.g. ``threads``), passed to
        :func:`~fftpillar.substrate.make_substrate` as they are; the substrate
        validates them.  With ``"auto"``, used only if it takes FFT.
    threads : int, optional
        Threads of the run (:class:`~fftpillar.model.Model`'s ``threads``): default
        ``$FFTPILLAR_THREADS``, else the physical cores.  Bit for bit the same
        results at any value (the FFTW threads of each transform are
        ``options.threads``).
    """

    mode: str = AUTO
    options: dict = field(default_factory=dict)
    threads: int | None = None

    def __post_init__(self):
        if self.mode not in SUBSTRATE_MODES and self.mode != AUTO:
            raise ValueError(f"mode: got {self.mode!r}; expected one of "
                             f"{sorted(SUBSTRATE_MODES) + [AUTO]}")
        if not isinstance(self.options, dict):
            raise ValueError(f"options: got {self.options!r}; expected a table of options")
        if self.mode == "dense" and self.options:
            raise ValueError(f"options: {sorted(self.options)} apply to mode = 'fft' "
                             "only; got them with mode = 'dense'")
        if self.mode in ("fft", AUTO):
            _check_fft_options(self.options)
        if self.threads is not None and not (_is_int(self.threads) and self.threads >= 1):
            raise ValueError(f"threads: got {self.threads!r}; expected a positive integer")

    def resolve(self, geometry) -> "Substrate":
        """This table with ``"auto"`` replaced by the mode chosen for ``geometry``
        (a :class:`Geometry`; its sizes alone, nothing is built): FFT for a
        periodic cell or from :data:`fftpillar.substrate.AUTO_FFT_SITES` sites up;
        a geometry whose sizes cannot be computed takes FFT (its error comes when
        it is built)."""
        if self.mode != AUTO:
            return self
        try:
            (nt, _), (nb, _) = geometry.sizes()
            mode = choose_mode(nt + nb, periodic=geometry.kind == "periodic")
        except (ValueError, ArithmeticError, MemoryError):
            mode = "fft"
        return Substrate(mode=mode, options=dict(self.options) if mode == "fft" else {})


@dataclass(frozen=True)
class Output:
    """The ``[output]`` table: what a run stores besides the curve.

    Parameters
    ----------
    snapshot_every : int
        Store the fields (u, v, relative shear) of every k-th increment in
        ``fields.npz``; 0: only the last one.  Default 10.
    checkpoint_every : int
        Write a checkpoint every k increments (0: only when the run stops).
        Default 50.
    steady_window : pair of float, optional
        Drive window (Y_min, Y_max), m, over which the friction stress (the mean
        shear stress) and the mean normal stress are taken; default the second
        half of the travel [choice].
    """

    snapshot_every: int = 10
    checkpoint_every: int = 50
    steady_window: tuple[float, float] | None = None  # m

    def __post_init__(self):
        for name in ("snapshot_every", "checkpoint_every"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: got {getattr(self, name)!r}; expected an "
                                 "integer >= 0")
        w = self.steady_window
        if w is not None and not (math.isfinite(w[0]) and math.isfinite(w[1])
                                  and w[0] <= w[1]):
            raise ValueError(f"steady_window: got {list(w)!r}; expected finite "
                             "[Y_min, Y_max] with Y_min <= Y_max (m)")

    def window(self, drive: Drive) -> tuple[float, float]:
        """The steady window in m (the default resolved against ``drive``)."""
        if self.steady_window is not None:
            return tuple(float(x) for x in self.steady_window)
        return (drive.start + 0.5 * drive.travel, drive.start + drive.travel)


def _fft_option_names() -> list:
    from .fftsubstrate import FFTSubstrate  # pyfftw: imported only for fft runs
    params = inspect.signature(FFTSubstrate.__init__).parameters
    return [n for n, p in params.items() if p.kind is p.KEYWORD_ONLY and n != "radius"]


def _check_fft_options(options: dict) -> None:
    """Names and types of FFT substrate options (their ranges need the geometry
    and are checked by the substrate, which :func:`fftpillar.runner.prepare` builds
    before anything is written)."""
    names = _fft_option_names()
    for key, v in options.items():
        if key not in names:
            raise ValueError(f"options: got {key!r}; expected FFT substrate options "
                             f"{names}")
        if v is None:
            continue
        if key in ("threads", "cg_maxiter"):
            if not (_is_int(v) and v >= 1):
                raise ValueError(f"options: {key}: got {v!r}; expected a positive integer")
        elif key in ("k0_compliance", "eta", "cg_rtol"):
            _positive(f"options: {key}", v, "")
        elif key in ("planner_effort", "layout", "wisdom_file", "cache_dir"):
            if not isinstance(v, (str, os.PathLike)):
                raise ValueError(f"options: {key}: got {v!r}; expected a string")


#: Options of a run file's ``[substrate]`` table that name files fftpillar
#: writes; refused in run files (the cache is chosen by ``$FFTPILLAR_CACHE``).
WRITTEN_FILE_OPTIONS = ("wisdom_file", "cache_dir")


# The project's validators (fftpillar._validate).
_is_number, _is_int = is_real, is_int


def _positive(name, v, unit) -> None:
    positive(name, v, unit)


#: Range rules of solver options given in ``[relaxation] options`` (the solvers'
#: other checks run in :func:`_check_solver_options`).
_SOLVER_INT_OPTIONS = {"n_delay": 0, "memory": 1}


def _check_solver_options(relaxation) -> None:
    """Validate ``Relaxation.options`` by their types and the solver's own checks
    (:meth:`fftpillar.relax.Solver.check_options`)."""
    from .relax import SOLVERS
    for key, v in relaxation.options.items():
        if not _is_number(v):
            raise ValueError(f"options: {key}: got {v!r}; expected a number")
        if key in _SOLVER_INT_OPTIONS and not (_is_int(v) and v >= _SOLVER_INT_OPTIONS[key]):
            raise ValueError(f"options: {key}: got {v!r}; expected an integer >= "
                             f"{_SOLVER_INT_OPTIONS[key]}")
        if not math.isfinite(v):
            raise ValueError(f"options: {key}: got {v!r}; expected a finite number")
    if not relaxation.options:
        return
    try:
        SOLVERS[relaxation.solver].check_options(relaxation.options)
    except (ValueError, TypeError, ZeroDivisionError) as exc:
        raise ValueError(f"options: {_one_line(exc)}") from None


#: TOML table name -> class whose fields are its keys (contact: chosen by ``law``).
TABLES = {"geometry": Geometry, "material": Material, "bottom_material": Material,
          "pillar_material": Material, "contact": None, "relaxation": Relaxation, "drive": Drive,
          "substrate": Substrate, "output": Output}
REQUIRED_TABLES = ("geometry", "material", "contact", "drive")
_TOP_LEVEL_KEYS = ("description",)


@dataclass(frozen=True)
class RunSpec:
    """A parsed, validated run file.

    Attributes
    ----------
    geometry, material, bottom_material, law, relaxation, drive, substrate, output
        The tables as library objects (``bottom_material`` None when absent;
        ``law`` a pair law of :data:`LAWS`).
    description : str
        The top-level ``description``.
    source : str
        Where the run file came from (for messages).
    base_dir : Path or None
        Folder that relative paths in the file are resolved against.
    data : dict
        The parsed TOML (a deep copy; edit it and call :func:`from_dict` to derive
        a new case, :func:`dumps` to write it).
    """

    geometry: Geometry
    material: Material
    bottom_material: Material | None
    law: object
    relaxation: Relaxation
    drive: Drive
    substrate: Substrate
    output: Output
    pillar_material: Material | None = None
    description: str = ""
    source: str = "<string>"
    base_dir: Path | None = None
    data: dict = field(default_factory=dict, repr=False)

    def mode_note(self) -> str:
        """``"dense mode"`` / ``"fft mode"``, and when the run file left the mode to
        ``"auto"``, why: ``"fft mode, chosen for 872 sites"``."""
        text = f"{self.substrate.mode} mode"
        table = self.data.get("substrate", {})
        if isinstance(table, dict) and table.get("mode", AUTO) == AUTO:
            try:
                (nt, _), (nb, _) = self.geometry.sizes()
                text += f", chosen by mode = 'auto' for {nt + nb} sites"
            except (ValueError, ArithmeticError, MemoryError):
                text += ", chosen by mode = 'auto'"
        return text

    def interface(self) -> Interface:
        """Build the geometry (errors name the file and ``[geometry]``).

        Call :meth:`check_memory` first: building a patch too large for the
        machine fails with a one-line error here, after trying to allocate it.
        """
        try:
            return self.geometry.build()
        except ValueError as exc:
            raise ValueError(f"{self.source}: [geometry] {_one_line(exc)}") from None
        except MemoryError:
            (nt, _), (nb, _) = self.sizes()
            raise ValueError(f"{self.source}: [geometry] memory: the lattices of {nt} + "
                             f"{nb} sites do not fit in memory; use smaller patches or "
                             "a smaller cell") from None

    def sizes(self) -> tuple:
        """``((n_top, grid_top), (n_bottom, grid_bottom))`` from the geometry table
        alone (:meth:`Geometry.sizes`; errors name the file and ``[geometry]``)."""
        try:
            return self.geometry.sizes()
        except ValueError as exc:
            raise ValueError(f"{self.source}: [geometry] {_one_line(exc)}") from None

    def memory_estimate(self, interface: Interface | None = None) -> dict:
        """Estimated peak memory of this run, bytes by part.

        From the built ``interface`` (:func:`fftpillar.resources.estimate_run`) or,
        without one, from the sizes alone (:meth:`sizes`,
        :func:`fftpillar.resources.estimate_shapes`): the same numbers, before any
        lattice array exists.
        """
        if interface is not None:
            return machine.estimate_run(interface, mode=self.substrate.mode,
                                          precondition=self.relaxation.precondition)
        top, bottom = self.sizes()
        return machine.estimate_shapes(top, bottom, periodic=self.geometry.kind == "periodic",
                                         mode=self.substrate.mode,
                                         precondition=self.relaxation.precondition)

    def check_memory(self, estimate: dict | None = None) -> dict:
        """Refuse (one-line ``ValueError`` naming the file) a run whose memory
        estimate exceeds the memory available
        (:func:`fftpillar.resources.check_memory`); returns the estimate.

        Without ``estimate`` it is computed from the sizes alone, so nothing is built.
        """
        est = self.memory_estimate() if estimate is None else estimate
        (nt, _), (nb, _) = self.sizes()
        mode = self.substrate.mode
        try:
            machine.check_memory(
                est["total"],
                what=f"this run ({mode} mode, {nt} + {nb} sites)",
                suggestion=("use [substrate] mode = 'fft' (memory linear in the sites) "
                            "or smaller patches" if mode == "dense" else
                            "use smaller patches or a smaller cell (geometry.max_sites)"))
        except ValueError as exc:
            raise ValueError(f"{self.source}: {_one_line(exc)}") from None
        return est

    def warnings(self) -> list:
        """Messages about valid but suspicious values (an angle that looks like
        radians, or one beyond +-90 degrees); the command line prints them and
        records them in ``summary.json``."""
        out = []
        t = self.geometry.theta_deg
        if t is not None and t != 0 and abs(t) <= math.pi / 4:
            out.append(f"[geometry] theta_deg = {t!r} is in degrees; if it was meant in "
                       f"radians that is {math.degrees(t):.6g} degrees")
        elif t is not None and abs(t) > 90:
            out.append(f"[geometry] theta_deg = {t!r} lies beyond +-90 degrees (square "
                       f"lattices repeat every 90; is it in the right unit?)")
        return out

    def model(self, interface: Interface | None = None):
        """Build the :class:`~fftpillar.model.Model` of this run.

        The whole run's memory estimate (:meth:`memory_estimate`) is checked first
        (:func:`fftpillar.resources.check_memory`); errors, including a refusal for
        memory, are one-line ``ValueError`` naming the file.
        """
        from .model import Model
        if interface is None:
            self.check_memory()              # before any lattice array is built
            interface = self.interface()
        iface = interface
        self.check_memory(self.memory_estimate(iface))
        try:
            return Model(iface, self.law, self.material,
                         bottom_material=self.bottom_material,
                         pillar_material=self.pillar_material, mode=self.substrate.mode,
                         substrate_options=self.substrate_options() or None,
                         threads=self.substrate.threads)
        except ValueError as exc:
            raise ValueError(f"{self.source}: {_one_line(exc)}") from None

    def pillars(self):
        """The :class:`~fftpillar.pillars.Pillars` of this run: the geometry's R and
        h_p, ``[pillar_material]`` (default ``[material]``) G and nu."""
        m = self.material if self.pillar_material is None else self.pillar_material
        return contact.Pillars(radius=self.geometry.radius, height=self.geometry.height,
                               shear_modulus=m.shear_modulus, poisson=m.poisson)

    def substrate_options(self) -> dict:
        """Options for :func:`~fftpillar.substrate.make_substrate`.

        ``[substrate] options`` as given; in FFT mode ``cache_dir`` defaults to
        :func:`kernel_cache_dir` and ``wisdom_file`` to :func:`wisdom_path` (when
        caching is enabled).  The shared wisdom makes ``FFTW_MEASURE`` plans, and with
        them the results, the same in every run and resume on this machine.
        """
        opts = dict(self.substrate.options)
        if self.substrate.mode == "fft":
            kc, wp = kernel_cache_dir(), wisdom_path()
            if kc is not None and "cache_dir" not in opts:
                opts["cache_dir"] = str(kc)
            if wp is not None and "wisdom_file" not in opts:
                opts["wisdom_file"] = str(wp)
        return opts

    def referenced_files(self) -> list[Path]:
        """Files the run file refers to (a law's table files), resolved."""
        contact_table = self.data.get("contact", {})
        return [_resolve(contact_table[key], self.base_dir)
                for key in ("table", "normal_table")
                if isinstance(contact_table.get(key), str)]


# --------------------------------------------------------------------- parsing
def load(path) -> RunSpec:
    """Read and validate a run file.

    Parameters
    ----------
    path : str or Path
        The TOML file.  Relative paths inside it are resolved against its folder.

    Returns
    -------
    RunSpec
    """
    path = Path(path)
    try:
        raw = _inputs.read_bytes(path)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read run file ({exc.strerror})") from None
    return loads(raw, source=str(path), base_dir=path.resolve().parent)


def loads(text, *, source: str = "<string>", base_dir=None) -> RunSpec:
    """Parse and validate run-file text (str or bytes)."""
    if not isinstance(text, (str, bytes)):
        raise ValueError(f"{source}: text: got {type(text).__name__}; expected the "
                         "run file's text (str or bytes; config.load reads a path)")
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{source}: not UTF-8 text ({exc})") from None
    text = text.removeprefix("\ufeff")     # a byte-order mark some editors write
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: invalid TOML: {_one_line(exc)}") from None
    except RecursionError:           # tomllib recurses once per nesting level
        raise ValueError(f"{source}: invalid TOML: arrays or tables nested too deeply "
                         "for the parser (a run file needs two levels)") from None
    return from_dict(data, source=source, base_dir=base_dir)


def from_dict(data: dict, *, source: str = "<dict>", base_dir=None) -> RunSpec:
    """Validate a parsed run file (the dict ``tomllib`` returns) into a :class:`RunSpec`."""
    if not isinstance(data, dict):
        raise ValueError(f"{source}: data: got {type(data).__name__}; expected a dict "
                         "(the parsed run file, as tomllib.loads returns it)")
    data = copy.deepcopy(data)
    base_dir = None if base_dir is None else Path(base_dir)
    for key, value in data.items():
        if key in TABLES:
            if not isinstance(value, dict):
                raise ValueError(f"{source}: {key}: got {_tname(value)}; expected a "
                                 f"table [{key}]")
        elif key in _TOP_LEVEL_KEYS:
            if not isinstance(value, str):
                raise ValueError(f"{source}: {key}: got {_tname(value)}; expected a string")
        else:
            raise ValueError(f"{source}: {key}: unknown top-level key; expected tables "
                             f"{sorted(TABLES)} or {list(_TOP_LEVEL_KEYS)}")
    for name in REQUIRED_TABLES:
        if name not in data:
            raise ValueError(f"{source}: [{name}]: missing required table")

    def build(table, cls, values, exclude=()):
        kwargs = _fields_from_table(cls, values, source, table, exclude=exclude)
        try:
            return cls(**kwargs)
        except ValueError as exc:
            raise ValueError(f"{source}: [{table}] {_one_line(exc)}") from None
        except TypeError as exc:  # pragma: no cover - guarded by _fields_from_table
            raise ValueError(f"{source}: [{table}] {_one_line(exc)}") from None

    geometry = build("geometry", Geometry, data["geometry"])
    material = build("material", Material, data["material"])
    bottom = (build("bottom_material", Material, data["bottom_material"])
              if "bottom_material" in data else None)
    pillar = (build("pillar_material", Material, data["pillar_material"])
              if "pillar_material" in data else None)
    load_target = data["drive"].get("normal_stress") is not None
    law = _build_law(data["contact"], _LawContext(source, base_dir, material), build,
                     pillars=_pillars(geometry, pillar or material) if load_target
                     else None)
    relaxation = build("relaxation", Relaxation, data.get("relaxation", {}))
    drive = build("drive", Drive, data["drive"])
    substrate = build("substrate", Substrate, data.get("substrate", {})).resolve(geometry)
    for key in WRITTEN_FILE_OPTIONS:
        if key in substrate.options:
            raise ValueError(f"{source}: [substrate] options: {key}: a run file may not "
                             "name files fftpillar writes; the FFT cache and wisdom live "
                             f"in ${CACHE_ENV} (see fftpillar info)")
    try:
        _check_solver_options(relaxation)
    except ValueError as exc:
        raise ValueError(f"{source}: [relaxation] {_one_line(exc)}") from None
    output = build("output", Output, data.get("output", {}))
    spec = RunSpec(geometry=geometry, material=material, bottom_material=bottom, law=law,
                   relaxation=relaxation, drive=drive, substrate=substrate, output=output,
                   pillar_material=pillar, description=data.get("description", ""),
                   source=source, base_dir=base_dir, data=data)
    try:
        contact.check_law(law, spec.pillars())
    except ValueError as exc:
        raise ValueError(f"{source}: [contact] {_one_line(exc)}") from None
    return spec


class _LawContext:
    """What a law's run-file hook (``from_run_file``, see
    :class:`fftpillar.laws.PairLaw`) may use: the files next to the run file, the
    ``[material]`` table and the cache folder."""

    def __init__(self, source, base_dir, material):
        self.source, self.base_dir, self.material = source, base_dir, material
        self.cache_dir = kernel_cache_dir()

    def rows(self, key, value):
        """Inline rows, or the rows of a CSV file named relative to the run file."""
        return _read_table(value, self.source, self.base_dir, key)

    def path(self, key, value):
        """A file named relative to the run file (inside its folder)."""
        where = f"{self.source}: [contact] {key}"
        if not isinstance(value, str):
            raise ValueError(f"{where}: got {_tname(value)}; expected the path of a file")
        path = _resolve(value, self.base_dir)
        _check_inside(path, self.base_dir, where)
        return path


def _pillars(geometry, material):
    """The pillars of a run file (for the checks of its law), or None if the
    tables do not make valid pillars (their own checks then say why)."""
    try:
        return contact.Pillars(radius=geometry.radius, height=geometry.height,
                               shear_modulus=material.shear_modulus,
                               poisson=material.poisson)
    except (ValueError, TypeError, ArithmeticError):
        return None


def _build_law(values, context, build, pillars=None):
    """The ``[contact]`` law.  Under load control (``pillars`` given) h_c may be
    left out: the target replaces it, and the law starts from the middle of the h_c
    range load control searches (:func:`_start_at_mid_range`)."""
    source = context.source
    if pillars is not None and "h_c" not in values:
        law = _build_law({**values, "h_c": 0.5 * pillars.height}, context, build)
        return _start_at_mid_range(law, pillars)
    law = values.get("law")
    if law is None:
        raise ValueError(f"{source}: [contact] law: missing; expected one of {sorted(LAWS)}")
    if not isinstance(law, str) or law not in LAWS:
        raise ValueError(f"{source}: [contact] law: got {law!r}; expected one of "
                         f"{sorted(LAWS)}")
    cls = LAWS[law]
    values = {k: v for k, v in values.items() if k != "law"}
    hook = getattr(cls, "from_run_file", None)
    if hook is not None:
        try:
            values = hook(values, context)
        except ValueError as exc:
            text = _one_line(exc)
            if text.startswith(f"{source}:"):
                raise
            raise ValueError(f"{source}: [contact] {text}") from None
    return build("contact", cls, values)


def _start_at_mid_range(law, pillars):
    """``law`` at the middle of :func:`fftpillar.laws.h_c_range` (m), or as it
    is when the range cannot be computed (load control then names the problem)."""
    try:
        lo, hi = contact.h_c_range(law, pillars)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            return law
        return dataclasses.replace(law, h_c=0.5 * (lo + hi))
    except (ValueError, TypeError, ArithmeticError):
        return law


def _read_table(value, source, base_dir, key="table"):
    """Quartic table: inline rows, or a CSV path relative to the run file."""
    where = f"{source}: [contact] {key}"
    if isinstance(value, str):
        path = _resolve(value, base_dir)
        _check_inside(path, base_dir, where)
        try:
            text = _inputs.read_text(path)
        except OSError as exc:
            raise ValueError(f"{where}: cannot read {str(path)!r} ({exc.strerror})") from None
        rows = []
        for n, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            try:
                rows.append([float(x) for x in line.split(",")])
            except ValueError:
                if not rows:  # a header line
                    continue
                raise ValueError(f"{where}: {path.name} line {n}: expected 5 "
                                 "comma-separated numbers") from None
        value = rows
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise ValueError(f"{where}: got {_tname(value)}; expected an array of rows "
                         "[h_c_mm, p1, p2, p3, p4] or the path of a CSV file")
    for k, r in enumerate(value):
        for x in r:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise ValueError(f"{where}: row {k + 1}: got entry {_short(x)}; expected "
                                 "numbers")
        if len(r) != len(value[0]):
            raise ValueError(f"{where}: row {k + 1} has {len(r)} entries but row 1 has "
                             f"{len(value[0])}; expected rows [h_c_mm, p1, p2, p3, p4] of "
                             "equal length")
    return np.array(value, dtype=float)


def _check_inside(path: Path, base_dir, where: str) -> None:
    """A run file reads files inside its own folder only (see the module notes)."""
    base = Path("." if base_dir is None else base_dir).resolve()
    try:
        target = Path(path).resolve()
    except (RuntimeError, OSError) as exc:   # a symlink loop (RuntimeError in 3.11)
        raise ValueError(f"{where}: cannot read {str(path)!r} (a symbolic link loop: "
                         f"{' '.join(str(exc).split())})") from None
    if not target.is_relative_to(base):
        raise ValueError(f"{where}: got a path outside the run file's folder; expected a "
                         "file in that folder or below it (copy the table next to the "
                         "run file)")


def _resolve(path, base_dir) -> Path:
    try:
        p = Path(path).expanduser()
    except RuntimeError:          # "~nosuchuser/...": no such home directory
        raise ValueError(f"{path}: got a path starting with an unknown user's home "
                         "directory; expected an existing user or a plain path") from None
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p


# Checkers for the field annotations of the parameter dataclasses.
def _check_float(v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _check_int(v):
    if isinstance(v, bool) or not isinstance(v, int):
        return None
    return v


def _check_str(v):
    return v if isinstance(v, str) else None


def _check_bool(v):
    return v if isinstance(v, bool) else None


def _pair(check):
    def f(v):
        if not isinstance(v, list) or len(v) != 2:
            return None
        out = tuple(check(x) for x in v)
        return None if any(x is None for x in out) else out
    return f


def _check_dict(v):
    if not isinstance(v, dict):
        return None
    for x in v.values():
        if isinstance(x, (dict, list)):
            return None
    return dict(v)


_CHECKS = {
    "float": (_check_float, "a number"),
    "int": (_check_int, "an integer"),
    "str": (_check_str, "a string"),
    "bool": (_check_bool, "true or false"),
    "dict": (_check_dict, "a table of scalar options"),
    "tuple[float, float]": (_pair(_check_float), "an array of two numbers"),
    "tuple[int, int]": (_pair(_check_int), "an array of two integers"),
    "tuple[tuple[int, int], tuple[int, int]]": (
        _pair(_pair(_check_int)), "[[p_b, q_b], [p_t, q_t]] (integers)"),
    "np.ndarray": (lambda v: v if isinstance(v, np.ndarray) else None, "an array"),
    "PairTable": (lambda v: v if isinstance(v, PairTable) else None,
                  "the path of a pair-table file"),
}


def _fields_from_table(cls, values, source, table, *, exclude=()):
    """Keyword arguments for ``cls`` from a TOML table, type-checked by annotation."""
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and not
              f.name.startswith("_") and f.name not in exclude}
    out = {}
    for key, value in values.items():
        if key not in fields:
            extra = " and 'law'" if table == "contact" else ""
            raise ValueError(f"{source}: [{table}] {key}: unknown key; expected one of "
                             f"{sorted(fields)}{extra}")
        annotation = str(fields[key].type).replace("typing.", "")
        options = [a.strip() for a in annotation.split("|")]
        optional = "None" in options
        options = [a for a in options if a != "None"]
        assert len(options) == 1 and options[0] in _CHECKS, annotation
        check, expected = _CHECKS[options[0]]
        checked = check(value)
        if checked is None:
            hint = " (or omit it)" if optional else ""
            raise ValueError(f"{source}: [{table}] {key}: got {_tname(value)} "
                             f"{_short(value)}; expected {expected}{hint}")
        out[key] = checked
    for name, f in fields.items():
        if (name not in out and f.default is dataclasses.MISSING
                and f.default_factory is dataclasses.MISSING):
            raise ValueError(f"{source}: [{table}] {name}: missing required key")
    return out


def _tname(value) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string",
            list: "array", dict: "table"}.get(type(value), type(value).__name__)


def _short(value) -> str:
    s = repr(value)
    return s if len(s) <= 40 else s[:37] + "..."


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


# --------------------------------------------------------------------- writing
def dumps(data: dict) -> str:
    """TOML text of a run-file dict (scalars, arrays, tables, one level of sub-tables).

    ``loads(dumps(d))`` gives back ``d`` (floats are written with ``repr``, which
    round-trips exactly).
    """
    lines = []
    for key, value in data.items():
        if not isinstance(value, dict):
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append("")
            lines.append(f"[{_key(key)}]")
            for k, v in value.items():
                lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(k: str) -> str:
    if k and all(c.isalnum() or c in "_-" for c in k):
        return k
    return _value(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(x.item() if isinstance(x, np.generic) else x)
                               for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, np.generic):
        return _value(v.item())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def inline_tables(run_bytes: bytes, *, source: str = "<string>", base_dir=None) -> bytes:
    """The run file ``run_bytes`` with its quartic CSV tables written inline.

    A run file whose ``[contact]`` law is ``"quartic"`` and whose ``table`` (or
    ``normal_table``) names a CSV file relative to the file is written again
    (:func:`dumps`, under a comment naming the CSV files) with the rows in place
    of the paths, so that it runs wherever it is copied (issue 23: a copied
    ``OUTDIR/run.toml`` failed on its relative CSV path).  Any other run file,
    or one that does not parse, comes back unchanged (errors are reported when
    it is loaded).  Inline tables stay inline: applying this twice gives the
    same bytes.

    Parameters
    ----------
    run_bytes : bytes
        The run file's bytes (UTF-8 TOML).
    source : str
        For messages.
    base_dir : path, optional
        The folder relative paths are resolved against.

    Returns
    -------
    bytes
    """
    try:
        text = run_bytes.decode("utf-8").removeprefix("\ufeff")
        data = tomllib.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError, AttributeError):
        return run_bytes
    table = data.get("contact")
    if not isinstance(table, dict) or table.get("law") != "quartic":
        return run_bytes
    names = []
    for key in ("table", "normal_table"):
        if isinstance(table.get(key), str):
            try:
                rows = _read_table(table[key], source, base_dir, key)
            except ValueError:
                return run_bytes
            names.append(f"{key} = {table[key]!r}")
            table[key] = rows.tolist()
    if not names:
        return run_bytes
    head = (f"# {source}, with its quartic table written inline (was "
            f"{', '.join(names)}) so that this copy runs anywhere\n")
    return (head + dumps(data)).encode()


def physics_fingerprint(spec: "RunSpec") -> str:
    """SHA-256 of everything in a run file except its ``[relaxation]`` table and
    ``[substrate] threads`` (hex).

    Computed from the parsed data (so comments and layout do not count) and the
    files it refers to.  A run that stopped on a failed increment may be resumed
    with a changed ``[relaxation]`` table as long as this fingerprint is unchanged
    (``fftpillar run --resume``).
    """
    data = {k: v for k, v in spec.data.items() if k not in ("relaxation", "description")}
    if "threads" in data.get("substrate", {}):  # bit for bit the same results at any
        data["substrate"] = {k: v for k, v in data["substrate"].items() if k != "threads"}
    return fingerprint(dumps(data).encode(), spec.referenced_files())


def fingerprint(run_bytes: bytes, extra_files=()) -> str:
    """SHA-256 of a run file's bytes and of the files it refers to (hex)."""
    h = hashlib.sha256(run_bytes)
    for p in extra_files:
        h.update(b"\0" + str(Path(p).name).encode() + b"\0")
        try:
            h.update(Path(p).read_bytes())
        except OSError:
            h.update(b"<missing>")
    return h.hexdigest()
