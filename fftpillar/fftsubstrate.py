"""FFT substrate operators: the compliance as a convolution on the pillar lattice.

The same interface as :class:`~fftpillar.substrate.DenseSubstrate`
(``displacement(force)``, ``force(displacement)``, ``energy(displacement)``,
``max_compliance()``, ``max_stiffness()``), for the two domains of :ref:`model-substrate-modes`:

Open patch (``layer.is_periodic`` is False), :ref:`model-substrate-open`
    Zero-padded linear convolution on the patch's index box ``layer.grid_shape =
    (N1, N2)``, padded to even FFTW-friendly sizes ``M_i >= 2 N_i - 1`` (the fastest
    such grid, :func:`~fftpillar.fftgrid.open_padded_shape`); masked sites
    are grid points that carry no site (always zero).  The padded kernel is::

        Kpad[n mod M] = C(a n)           for n != 0, |n_i| <= N_i - 1,
        Kpad[0]       = c_self I         (punch self term, plus Delta_C(0) on a layer),

    with ``C`` the Cerruti kernel (half-space) or the bonded-layer kernel
    :func:`~fftpillar.greens.layer_real_space` (finite thickness), evaluated at the
    lattice vectors ``a n`` in the lattice's own frame.  The result equals the dense
    matrix-vector product to rounding (~1e-15 relative).
Periodic supercell (``layer.is_periodic``), :ref:`model-substrate-periodic` and :ref:`model-substrate-tilted`
    The lattice kernel ``K_hat(k)`` (:func:`~fftpillar.greens.lattice_kernel`, Ewald
    sums) on the supercell's Smith-normal-form grid, at the wavevectors
    ``layer.grid_wavevectors(half=True)``; ``u = irfft2(K_hat . rfft2(f))``.  Needs a
    finite thickness (the response of a periodic half-space to a net force is
    infinite); a half-space only with an explicit ``k0_compliance``.

DFT convention: ``F_hat[j] = sum_g f[g] exp(-2 pi i j.g / M)`` (``numpy.fft.rfft2``
on the last two axes); the inverse carries ``1/(M1 M2)``, folded here into the
stored kernel.  A lattice kernel is isotropic, ``C(Q r) = Q C(r) Q^T`` for a
rotation Q (:ref:`model-substrate-tilted`): the kernel is computed in the lattice's own frame
(:attr:`FFTSubstrate.kernel`) and, for a rotated lattice (``layer.theta``), turned
once into the lab frame per bin, ``R K_hat(k) R^T``, which equals rotating forces in
(``R^T f``) and displacements out (``R u``) without doing so at every application;
the grid never sees the rotation.

Arrays: forces (N, shape (N, 2)) and displacements (m, shape (N, 2)) in the site
order of ``layer.positions``, lab frame; compliances in m/N, stiffnesses in N/m,
energies in J.  Point forces: each pillar base is one node; the punch radius enters
only the self term.

Performance: real transforms of both components in one batched pyFFTW plan,
planned once per operator (``FFTW_MEASURE`` by default, see Determinism; optional
wisdom file, ``threads``); the 2 x 2 product per bin is one compiled pass, in
place on the spectrum (:mod:`fftpillar._loops`, numba).  Two layouts:

* open patches: forces are scattered into a zero-padded component-major buffer
  (2, M1, M2), transformed over axes (-2, -1), and displacements gathered back
  (compiled loops for the row-major box, numpy fancy indexing for masked patches);
* periodic cells (the sites fill the grid in row-major order) may also take the
  ``"direct"`` layout: the (N, 2) force array *is* the grid (M1, M2, 2) with
  interleaved components, so the forward plan reads it in place and the inverse
  plan writes straight into the new displacement array; both are planned on
  16-byte-aligned buffers so that numpy arrays can be bound to them (others are
  copied first).  This saves the two memory passes of scatter and gather
  (measured on a 1024 x 1024 cell on two threads: 1.74x -> 1.21x the bare
  transforms) but FFTW's strided transforms are slower on some grids, so the
  layout is chosen by timing both once per grid, like FFTW_MEASURE's plans, and
  remembered with them (``layout`` option, :meth:`FFTSubstrate._choose_layout`);
  grids of 2**18 points and more take the direct layout untimed (planning the
  split one cost more than the choice could save).

Structure: the options are one validated frozen record (:class:`FFTOptions`);
the plan-and-multiply core (buffers, batched plans, layouts, compiled passes) is
shared by both domains (``_Convolution``), which differ only in their grid,
kernel, inverse and checks (``_Open``, ``_Periodic``).  The kernel is built
vectorised, in chunks, and can be cached on disk (``cache_dir``), keyed by a hash
of every parameter it depends on and checked on load (:mod:`fftpillar._cache`,
which also keeps the FFTW wisdom; :func:`export_wisdom` and :func:`import_wisdom`
carry the plans of one process to another).

Determinism: ``FFTW_MEASURE`` (the default) picks plans by timing candidates, and
two plans of one transform may round differently in the last bits.  Within one
process FFTW remembers its plans (wisdom), so an operator rebuilt for the same grid
and thread count gets the same plan; across processes the same holds when they
share a ``wisdom_file`` (``fftpillar run`` uses ``config.wisdom_path()`` by
default): the first run times the candidates and stores its choice, later runs
import it.  Planning holds the wisdom file's lock from reading it to storing the
new plans (:func:`fftpillar._cache.planning`), so runs started together on a fresh
cache plan one after the other and the later ones take the first one's plans.
Plans differ between thread counts, so ``threads=1`` and ``threads=2``
agree only to rounding, which the relaxation carries into the curves (measured
and tested in tests/test_robustness.py).  ``FFTW_ESTIMATE`` plans are a function of
the grid shape alone: bit-identical between runs and between ``threads=1`` and 2
(measured on open grids 64^2 to 2048^2 and periodic cells of 1,609 to 1024^2
sites), but its transforms ran slower: median 1.22x,
up to 1.45x on 1024^2, and 22x on two threads for a 45 x 45 grid
(``python benchmarks/bench_planner.py``, benchmarks/results/planner.json).
Memory: the estimate of :func:`fftpillar.resources.fft_substrate_bytes` is checked before
the buffers are allocated.

The periodic dense reference of the tests (a brute-force real-space image sum of
the layer kernel, an independent route to the periodic operator) lives with the
tests, not in the package.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, fields

import numpy as np
import pyfftw

from . import _cache, _loops, greens, resources
from ._cache import LAYOUTS, export_wisdom, import_wisdom
from ._checks import (check_count, check_k_bar, check_layer, check_material,
                      check_positive, check_radius, largest_eigenvalue)
from ._vec import dot as _dot
from .lattice import Layer, open_padded_shape
from .material import Material, lattice_pair_components, self_compliance

__all__ = ["FFTSubstrate", "FFTOptions", "KernelOperator", "open_kernel_grid",
           "open_padded_shape", "export_wisdom", "import_wisdom", "PLANNER_EFFORTS",
           "LAYOUTS", "CGNotConverged"]

#: FFTW planner flags accepted by ``planner_effort``.
PLANNER_EFFORTS = ("FFTW_ESTIMATE", "FFTW_MEASURE", "FFTW_PATIENT", "FFTW_EXHAUSTIVE")

# LAYOUTS (from fftpillar._cache): ``"split"`` scatters the (N, 2) forces into a
# component-major (2, M1, M2) buffer and gathers the result back (open patches,
# always); ``"direct"`` transforms the (N, 2) arrays in place as an interleaved
# (M1, M2, 2) grid (periodic cells, when it measures faster).  The choices made
# in this process, by grid, threads and planner effort, are _cache.LAYOUT_CHOICES.

# Bump when the kernel construction changes: part of the cache key.
_KERNEL_VERSION = 1
# Grid points below which the transforms (and the per-bin product) run on one
# thread by default: 2**19, about 5e5 points.  Measured on the 2-core, shared
# development machine: below it a second thread saved at most 2x and, whenever the
# other core was busy, cost up to 20x (each transform waits for a descheduled
# worker).
_THREADS_MIN_POINTS = 1 << 19
#: Grid points of a periodic cell from which its layout is ``"direct"`` without
#: timing both (:meth:`FFTSubstrate._choose_layout`) [measured on the 10^6-site
#: cell's grids, one thread, each layout planned in a fresh process: planning the
#: split layout took 8.8 and 7.6 s against 1.3 and 5.5 s for the direct one, for
#: applications within 10 % of each other (88 x 5720: 6.1-7.9 ms split, 6.5 ms
#: direct; 2 x 254852: 14.0 against 13.5 ms), so that timing both cost most of a
#: first build (23 of 25 s) and picked by noise; the direct layout also won on
#: 1024 x 1024 (module docstring)].
_LAYOUT_TIMED_MAX_POINTS = 1 << 18


# ------------------------------------------------------------------ options
def _optional(check, name, value, *args):
    return None if value is None else check(name, value, *args)


def _check_path(name, value):
    if not isinstance(value, (str, os.PathLike)) or not os.fspath(value):
        raise ValueError(f"{name}: got {value!r}; expected a path (str or os.PathLike) "
                         "or None")
    return value


class CGNotConverged(ValueError, RuntimeError):
    """The stiffness form's conjugate-gradient solve did not reach ``cg_rtol`` in
    ``cg_maxiter`` iterations: the options cannot be met (a ``ValueError`` naming
    them, so that the command line reports one line; a ``RuntimeError`` as before)."""


@dataclass(frozen=True)
class FFTOptions:
    """Options of an :class:`FFTSubstrate`, validated on construction.

    Parameters
    ----------
    threads : int, optional
        FFTW threads of each transform (also used for the per-bin product).
        Default: 1 for grids below 2**19 points, else the default threads of a run
        (``$FFTPILLAR_THREADS``, else the physical cores,
        :func:`fftpillar.resources.resolve_threads`).  Distinct from the threads of
        a :class:`~fftpillar.model.Model`, which run the two layers' operators at
        once when each of them transforms on one thread (bit for bit the results
        of one thread; FFTW's own threads change its plans, and with them the last
        bits).
    planner_effort : str
        FFTW planner flag, one of :data:`PLANNER_EFFORTS`; default
        ``"FFTW_MEASURE"`` (plans chosen by timing; reproducible to the bit only
        with the same wisdom, see the module docstring).  ``"FFTW_ESTIMATE"`` plans
        without timing and is reproducible to the bit everywhere, at some speed.
    wisdom_file : str or path, optional
        JSON file of FFTW wisdom: imported before planning if it exists, merged
        and written back (atomically, locked) after.
    wisdom : dict, optional
        FFTW wisdom as exported by :func:`export_wisdom` (e.g. :attr:`FFTSubstrate.
        wisdom` stored in a checkpoint): installed in place of the process's
        wisdom before planning (:func:`import_wisdom`), so that the plans are the
        exported ones whatever ``wisdom_file`` holds; ``wisdom_file`` is then
        neither read nor written.
    cache_dir : str or path, optional
        Directory of cached spectral kernels (:mod:`fftpillar._cache`: one checked
        ``.npz`` per kernel, named by a SHA-256 hash of every parameter it depends
        on).  Default: no cache.
    k0_compliance : float, optional
        Periodic half-space only (required there, an error otherwise): the value of
        ``K_hat(k = 0)``, m/N, e.g. about ``h_r / (G a^2)`` for a regularising layer
        of thickness ``h_r``.  See :func:`greens.lattice_kernel`.
    eta : float, optional
        Periodic cells only: Ewald parameter of the lattice kernel, 1/m (default
        ``sqrt(pi)/a``).
    cg_rtol : float
        Open patches: relative residual ``|C f - u|_2 / |u|_2`` at which the
        conjugate-gradient solve of :meth:`FFTSubstrate.force` stops; default 1e-12.
    cg_maxiter : int, optional
        Open patches: iteration cap of that solve (default ``max(200, 2 N)``);
        exceeding it raises ``RuntimeError``.
    layout : {None, "direct", "split"}
        How forces reach the transforms (:data:`LAYOUTS`).  None (default): open
        patches split; periodic cells ``"direct"`` under ``FFTW_ESTIMATE`` or from
        2**18 grid points on, else whichever measured faster on this grid
        (remembered per process and in the wisdom file, so that it is the same in
        every run that shares the file).

    Notes
    -----
    The checks that depend on the layer (``eta``, ``k0_compliance`` and a
    ``"direct"`` layout on open patches) are made by :class:`FFTSubstrate`.
    """

    threads: int | None = None
    planner_effort: str = "FFTW_MEASURE"
    wisdom_file: str | os.PathLike | None = None
    wisdom: dict | None = None
    cache_dir: str | os.PathLike | None = None
    k0_compliance: float | None = None      # m/N
    eta: float | None = None                # 1/m
    cg_rtol: float = 1e-12
    cg_maxiter: int | None = None
    layout: str | None = None

    def __post_init__(self):
        if self.threads is not None:
            try:
                check_count("threads", self.threads)
            except ValueError:
                raise ValueError(f"threads: got {self.threads!r}; expected a positive "
                                 "integer or None") from None
        if self.planner_effort not in PLANNER_EFFORTS:
            raise ValueError(f"planner_effort: got {self.planner_effort!r}; expected "
                             f"one of {PLANNER_EFFORTS}")
        _optional(_check_path, "wisdom_file", self.wisdom_file)
        _optional(_check_path, "cache_dir", self.cache_dir)
        if self.wisdom is not None:
            try:
                _cache.check_wisdom(self.wisdom)
            except (ValueError, TypeError, AttributeError, UnicodeError) as exc:
                raise ValueError(f"wisdom: got {type(self.wisdom).__name__}; expected "
                                 f"the dict of export_wisdom() or None ({exc})") from None
        object.__setattr__(self, "k0_compliance", _optional(
            check_positive, "k0_compliance", self.k0_compliance, " m/N"))
        object.__setattr__(self, "eta", _optional(check_positive, "eta", self.eta, " 1/m"))
        object.__setattr__(self, "cg_rtol", check_positive("cg_rtol", self.cg_rtol))
        if self.cg_rtol < 1e-15:  # below double precision's reach: CG can never get there
            raise ValueError(f"cg_rtol: got {self.cg_rtol!r}; expected a relative "
                             "tolerance >= 1e-15 (double precision cannot go below)")
        _optional(check_count, "cg_maxiter", self.cg_maxiter)
        if self.layout is not None and self.layout not in LAYOUTS:
            raise ValueError(f"layout: got {self.layout!r}; expected None or one of "
                             f"{LAYOUTS}")


def _resolve_threads(threads, points):
    """The FFTW thread count: as given, else 1 below 2**19 points, else the run's
    default threads (:func:`fftpillar.resources.resolve_threads`: ``$FFTPILLAR_THREADS``
    or the physical cores)."""
    if threads is not None:
        return int(threads)
    if points < _THREADS_MIN_POINTS:
        return 1
    return resources.resolve_threads(None)


def _empty_16(shape):
    """Empty float64 array whose data start 16 bytes past a SIMD boundary.

    Planned on such a buffer, FFTW assumes only 16-byte alignment (what numpy's
    allocations give), so that arrays from callers can be passed to the plan.
    """
    n = int(np.prod(shape))
    align = max(int(pyfftw.simd_alignment), 16)
    raw = pyfftw.empty_aligned(n + align // 8, dtype=np.float64, n=align)
    off = 2 if align > 16 else 0                # 16 bytes = 2 doubles
    buf = raw[off:off + n].reshape(shape)
    assert buf.ctypes.data % 16 == 0
    return buf


# ------------------------------------------------------------------ kernels
def open_kernel_grid(grid_shape, fft_shape, spacing, material, radius):
    """The zero-padded real-space kernel ``Kpad`` of an open patch (:ref:`model-substrate-open`).

    Parameters
    ----------
    grid_shape : tuple of int
        Patch index box (N1, N2).
    fft_shape : tuple of int
        Padded shape (M1, M2), ``M_i >= 2 N_i - 1``.
    spacing : float
        Lattice spacing a, m.
    material : Material
        Substrate material.
    radius : float
        Pillar radius R, m.

    Returns
    -------
    ndarray, shape (3, M1, M2)
        Components xx, xy, yy of ``Kpad``, m/N, in the lattice frame.
    """
    (n1, n2), (m1, m2) = grid_shape, fft_shape
    if not (m1 >= 2 * n1 - 1 and m2 >= 2 * n2 - 1):
        raise ValueError(f"fft_shape: got {fft_shape}; expected M_i >= 2 N_i - 1 for "
                         f"grid_shape {grid_shape}")
    out = np.zeros((3, m1, m2))
    # first quadrant n1, n2 >= 0 (without the origin), then mirror: the xx, yy parts
    # are even in each component, the xy part odd in each.
    i1, i2 = np.meshgrid(np.arange(n1), np.arange(n2), indexing="ij")
    n = np.stack([i1.ravel(), i2.ravel()], axis=-1)[1:]
    xx, xy, yy = lattice_pair_components(n, spacing, material)
    quad = np.zeros((3, n1, n2))
    quad[0].flat[1:] = xx
    quad[1].flat[1:] = xy
    quad[2].flat[1:] = yy
    quad[0, 0, 0] = quad[2, 0, 0] = self_compliance(material, radius)
    r1 = (-np.arange(n1)) % m1                       # rows of -n1 (mod M1)
    r2 = (-np.arange(n2)) % m2
    c1 = np.arange(n1)
    c2 = np.arange(n2)
    flip = np.array([1.0, -1.0, 1.0])[:, None, None]  # xy is odd in n1 and in n2
    # (on the axes n1 = 0 or n2 = 0 the xy part is zero, so the overlaps agree)
    out[:, c1[:, None], c2[None, :]] = quad
    out[:, r1[:, None], c2[None, :]] = quad * flip
    out[:, c1[:, None], r2[None, :]] = quad * flip
    out[:, r1[:, None], r2[None, :]] = quad
    return out


def _sym_eigvals(xx, xy, yy):
    """Eigenvalues (lo, hi) of real symmetric 2 x 2 matrices given by components."""
    mean = 0.5 * (xx + yy)
    rad = np.hypot(0.5 * (xx - yy), xy)
    return mean - rad, mean + rad


def _sym_inverse(xx, xy, yy):
    """Inverse of real symmetric 2 x 2 matrices, as components (xx, xy, yy)."""
    det = xx * yy - xy * xy
    return yy / det, -xy / det, xx / det


def _rotate_sym(components, rot):
    """``R K R^T`` of symmetric 2 x 2 matrices given as (3, ...) components xx, xy, yy.

    ``rot = (cos theta, sin theta)`` of the rotation R from the lattice frame to the
    lab frame, or None (no rotation: the components are returned as an array).
    """
    xx, xy, yy = np.asarray(components, dtype=np.float64)
    if rot is None:
        return np.array([xx, xy, yy])
    c, s = rot
    cc, ss, cs = c * c, s * s, c * s
    return np.array([cc * xx - 2.0 * cs * xy + ss * yy,
                     cs * (xx - yy) + (cc - ss) * xy,
                     ss * xx + 2.0 * cs * xy + cc * yy])


# ------------------------------------------------------------------ the shared core
class _Convolution:
    """The plan-and-multiply core shared by open patches and periodic cells.

    Owns the buffers and the batched pyFFTW plans of one real grid ``fft_shape``
    (both force components in one transform each way), the site <-> grid maps,
    and the compiled passes (scatter, per-bin 2 x 2 product, gather) with their
    thread pool; :meth:`_apply` is ``u = irfft2(k . rfft2(f))`` for a kernel ``k``
    given per bin.  :class:`FFTSubstrate` adds the domain: its kernel, inverse and
    the interface.

    Parameters
    ----------
    layer : Layer
        The sites (``grid_index``, ``grid_shape``, ``n_sites``).
    fft_shape : tuple of int
        The real grid (M1, M2) (>= ``layer.grid_shape``).
    threads : int
    planner_effort : str
    layout : {None, "direct", "split"}
        As :class:`FFTOptions`; None chooses (see :meth:`_choose_layout`).
    """

    def _plan(self, layer, fft_shape, threads, planner_effort, layout):
        self.n_sites = layer.n_sites
        self.fft_shape = tuple(int(s) for s in fft_shape)
        self.threads = threads
        self.planner_effort = planner_effort
        m1, m2 = self.fft_shape
        gi = layer.grid_index
        n1, n2 = layer.grid_shape
        rowmajor = (self.n_sites == n1 * n2
                    and np.array_equal(gi[:, 0], np.arange(self.n_sites) // n2)
                    and np.array_equal(gi[:, 1], np.arange(self.n_sites) % n2))
        self._box = (int(n1), int(n2)) if rowmajor else None
        self._flat = None if rowmajor else (gi[:, 0] * m2 + gi[:, 1]).astype(np.intp)
        self._spec = pyfftw.empty_aligned((2, m1, m2 // 2 + 1), dtype=np.complex128)
        self._setup_threads()
        # Sites filling the whole grid in row-major order (every periodic cell) can
        # use either layout; open patches need the zero-padded split one.
        full = rowmajor and (int(n1), int(n2)) == (m1, m2)
        if layout == "direct" and not full:
            raise ValueError("layout: got 'direct' for sites that do not fill the FFT "
                             "grid in row-major order (open patches); expected None or "
                             "'split'")
        if layout is None and full:
            self.layout, plans = self._choose_layout()
        else:
            self.layout = layout or "split"
            plans = self._make_plans(self.layout)
        self._use(plans)

    def _make_plans(self, layout):
        """Buffers and batched plans of one layout (see :data:`LAYOUTS`), as a dict
        of the attributes :meth:`_use` installs."""
        m1, m2 = self.fft_shape
        flags = (self.planner_effort,)
        # The per-bin product runs in place on the spectrum, and c2r may destroy its
        # input: the forward transform rewrites the spectrum at every application.
        bflags = flags + ("FFTW_DESTROY_INPUT",)
        if layout == "direct":
            # grids (M1, M2, 2) -> spectra (2, M1, H): FFTW reads the interleaved
            # components itself.  Input and output are planned 16-byte aligned (what
            # numpy's allocations give), so that the caller's force array and a new
            # numpy array for the displacements can be bound to the plans.
            real, out = _empty_16((m1, m2, 2)), _empty_16((m1, m2, 2))
            spec, axes = self._spec.transpose(1, 2, 0), (0, 1)
        else:
            real = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
            out = pyfftw.empty_aligned((2, m1, m2), dtype=np.float64)
            spec, axes = self._spec, (-2, -1)
        # Planning may overwrite the arrays: plan first, zero afterwards.
        fwd = pyfftw.FFTW(real, spec, axes=axes, direction="FFTW_FORWARD", flags=flags,
                          threads=self.threads)
        bwd = pyfftw.FFTW(spec, out, axes=axes, direction="FFTW_BACKWARD", flags=bflags,
                          threads=self.threads)
        real[...] = 0.0
        direct = layout == "direct"
        return {"_direct": direct, "_real": real, "_out": out,
                "_spec_t": spec if direct else None, "_fwd": fwd, "_bwd": bwd,
                "_component": None}            # planned by _component_plans

    def _use(self, plans):
        """Install the buffers and plans of :meth:`_make_plans`."""
        for name, value in plans.items():
            setattr(self, name, value)

    def _layout_key(self):
        m1, m2 = self.fft_shape
        return f"{m1}x{m2} threads={self.threads} {self.planner_effort}"

    def _choose_layout(self):
        """Plans of the faster layout of a full row-major grid, chosen once per grid,
        threads and planner effort, and remembered like FFTW's own wisdom.

        ``FFTW_ESTIMATE`` takes ``"direct"`` without timing (reproducible anywhere).
        Otherwise the choice comes from this process's memory or the wisdom file
        (``_cache.LAYOUT_CHOICES``; a choice recorded there is kept, so that a
        resumed run plans as it did), or else, on grids of
        :data:`_LAYOUT_TIMED_MAX_POINTS` points and more, ``"direct"`` untimed
        (and recorded), or else both layouts are planned and their whole
        application (forward, product with a unit kernel, backward) is timed
        alternately, best of >= 5, and the faster is kept (measured: "direct" saves
        the scatter and gather passes and took 1024^2 from 1.74x to 1.21x the bare
        transforms, but lost on some power-of-two grids, e.g. 128^2, where FFTW's
        strided transforms were slower than the passes they save).

        Returns
        -------
        (str, dict)
            The layout and its plans (:meth:`_make_plans`).
        """
        if self.planner_effort == "FFTW_ESTIMATE":
            return "direct", self._make_plans("direct")
        key = self._layout_key()
        if key in _cache.LAYOUT_CHOICES:
            layout = _cache.LAYOUT_CHOICES[key]
            return layout, self._make_plans(layout)
        if math.prod(self.fft_shape) >= _LAYOUT_TIMED_MAX_POINTS:
            _cache.LAYOUT_CHOICES[key] = "direct"
            return "direct", self._make_plans("direct")
        f = np.random.default_rng(0).standard_normal((self.n_sites, 2))
        unit = np.zeros((3,) + self._spec.shape[1:])
        unit[0] = unit[2] = 1.0
        plans = {layout: self._make_plans(layout) for layout in LAYOUTS}
        best = dict.fromkeys(LAYOUTS, math.inf)
        start, reps = time.perf_counter(), 0
        while reps < 5 or (reps < 50 and time.perf_counter() - start < 0.2):
            for layout in LAYOUTS:
                t = time.perf_counter()
                self._use(plans[layout])
                self._forward(f)
                self._multiply(unit)
                self._backward()
                best[layout] = min(best[layout], time.perf_counter() - t)
            reps += 1
        layout = min(LAYOUTS, key=lambda name: best[name])
        _cache.LAYOUT_CHOICES[key] = layout
        return layout, plans[layout]

    def _setup_threads(self):
        """Row ranges of the compiled passes, and the thread pool that runs them.

        The per-bin product, scatter and gather are compiled loops over rows
        (:mod:`fftpillar._loops`) that release the GIL; with ``threads > 1`` on large
        grids the rows are split into one contiguous range per thread, so that they
        share the cores like the transforms do.  The split does not change the
        arithmetic (tested to the bit).
        """
        m1, width = self._spec.shape[1], 2 * self._spec.shape[2]
        nthreads = min(self.threads if m1 * width >= _THREADS_MIN_POINTS else 1, m1)

        def split(rows):
            bounds = np.linspace(0, rows, nthreads + 1).round().astype(int)
            return [(int(bounds[i]), int(bounds[i + 1])) for i in range(nthreads)]

        self._rows = split(m1)
        self._box_rows = None if self._box is None else split(self._box[0])
        self._spec_f = self._spec.view(np.float64)
        self._pool = None
        if nthreads > 1:
            from concurrent.futures import ThreadPoolExecutor
            self._pool = ThreadPoolExecutor(max_workers=nthreads - 1,
                                            thread_name_prefix="fftpillar-loop")

    def _run(self, loop, ranges, *args):
        """``loop(*args, r0, r1)`` over the row ranges, the first on this thread."""
        if self._pool is None:
            loop(*args, *ranges[0])
            return
        futures = [self._pool.submit(loop, *args, r0, r1) for r0, r1 in ranges[1:]]
        loop(*args, *ranges[0])
        for fut in futures:
            fut.result()

    # ------------------------------------------------------------------ hot path
    def _scatter(self, f):
        """Forces (N, 2), lab frame -> the planned input buffer (grid order)."""
        if self._box is not None:
            self._run(_loops.scatter_box, self._box_rows, f, self._real, self._box[1])
        else:
            self._scatter_flat(f, 0)
            self._scatter_flat(f, 1)

    def _scatter_flat(self, f, c):
        """Component ``c`` of forces (N, 2) into its plane of the input buffer, for
        sites that are not a row-major box (masked patches: numpy indexing)."""
        self._real[c].reshape(-1)[self._flat] = f[:, c]

    def _gather(self):
        """The planned output buffer -> new (N, 2) array, lab frame."""
        out = self._out
        u = np.empty((self.n_sites, 2))
        if self._box is not None:
            self._run(_loops.gather_box, self._box_rows, out, u, self._box[1])
        else:
            self._gather_flat(u)
        return u

    def _gather_flat(self, u):
        """The output buffer into ``u`` (N, 2), for sites that are not a row-major
        box (masked patches: numpy indexing)."""
        u[:, 0] = self._out[0].reshape(-1)[self._flat]
        u[:, 1] = self._out[1].reshape(-1)[self._flat]

    def _multiply(self, k):
        """spec = k . spec per bin, in place (k: (3, M1, H) components xx, xy, yy)."""
        self._run(_loops.multiply_rows, self._rows, k, self._spec_f, self._spec_f)

    def _forward(self, f):
        """Forces (N, 2), lab frame -> the spectrum buffer (both components)."""
        if self._direct:
            grid = f.reshape(self._real.shape)
            try:
                self._fwd.update_arrays(grid, self._spec_t)
            except ValueError:                 # misaligned or strided: copy first
                np.copyto(self._real, grid)
                self._fwd.update_arrays(self._real, self._spec_t)
        else:
            self._scatter(f)
        self._fwd.execute()

    def _backward(self):
        """The spectrum buffer -> new displacement array (N, 2), lab frame.

        Direct layout: the inverse transform writes straight into the new array;
        until the next application the plans keep references to the last input and
        output arrays (and never write to them again).
        """
        if self._direct:
            u = np.empty((self.n_sites, 2))
            try:
                self._bwd.update_arrays(self._spec_t, u.reshape(self._out.shape))
            except ValueError:                 # pragma: no cover - numpy gives 16 B
                self._bwd.update_arrays(self._spec_t, self._out)
                self._bwd.execute()
                u[...] = self._out.reshape(u.shape)
                return u
            self._bwd.execute()
            return u
        self._bwd.execute()
        return self._gather()

    def _check_field(self, name, x):
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.n_sites, 2):
            raise ValueError(f"{name}: got shape {x.shape}; expected ({self.n_sites}, 2)")
        return x

    def _apply(self, k, f):
        """``irfft2(k . rfft2(f))`` for forces f (N, 2) and a per-bin kernel k."""
        f = self._check_field("force", f)
        self._forward(f)
        self._multiply(k)
        return self._backward()

    # ------------------------------------------------- an application in halves
    @property
    def supports_halves(self) -> bool:
        """Whether an application can run as two halves on two threads
        (:meth:`KernelOperator.halves`): the split layout on one FFTW thread."""
        return self.layout == "split" and self.threads == 1

    def _component_plans(self):
        """``(forward, backward)``, one plan per force component on the batched
        plans' own buffers, or None where they do not give the batched plans' bits.

        Planned on first use and kept (with the planner effort of the batched
        plans).  A batched plan of FFTW transforms its two components one after
        the other with the plan of one, as a rule, but it need not: the
        component plans are run once on a seeded random field against the
        batched ones, forward and backward, and kept only if every output agrees
        to the bit (measured so on the experiment's grids (512, 768), (432,
        720), (400, 400)); else None, and the applications stay whole.
        """
        if self._component is not None:
            return self._component or None
        flags = (self.planner_effort,)
        # planning may overwrite the buffers: plan first, test, zero afterwards
        fwd = [pyfftw.FFTW(self._real[c], self._spec[c], axes=(0, 1),
                           direction="FFTW_FORWARD", flags=flags, threads=1)
               for c in (0, 1)]
        bwd = [pyfftw.FFTW(self._spec[c], self._out[c], axes=(0, 1),
                           direction="FFTW_BACKWARD",
                           flags=flags + ("FFTW_DESTROY_INPUT",), threads=1)
               for c in (0, 1)]
        field = np.random.default_rng(0).standard_normal(self._real.shape)
        self._real[...] = field
        self._fwd.execute()
        spec = self._spec.copy()
        self._bwd.execute()
        out = self._out.copy()
        self._real[...] = field
        for plan in fwd:
            plan.execute()
        same = np.array_equal(self._spec, spec)
        self._spec[...] = spec
        for plan in bwd:
            plan.execute()
        same = same and np.array_equal(self._out, out)
        self._real[...] = 0.0
        self._component = (fwd, bwd) if same else False
        return self._component or None

    def _halves(self, k, f):
        """:meth:`_apply` as stages of two independent halves, or None.

        Returns ``(stages, result)``: ``stages`` a list of pairs of calls without
        arguments, the two calls of a stage touching disjoint data (so that they
        may run at once, and the stages in order give the bits of :meth:`_apply`),
        and ``result()`` the displacements once every stage has run.  The stages:
        scatter and forward transform, one component each; the per-bin product,
        half of the rows each; the backward transforms, one component each; the
        gather, half of the rows each.  None where :attr:`supports_halves` is
        False or the component plans do not reproduce the batched ones.
        """
        f = self._check_field("force", f)
        plans = self._component_plans() if self.supports_halves else None
        if plans is None:
            return None
        fwd, bwd = plans
        real, spec_f, out, box = self._real, self._spec_f, self._out, self._box
        u = np.empty((self.n_sites, 2))
        m1 = spec_f.shape[1]

        def forward(c):
            def run():
                if box is not None:
                    _loops.scatter_component(f, real, box[1], c, 0, box[0])
                else:
                    self._scatter_flat(f, c)
                fwd[c].execute()
            return run

        def multiply(r0, r1):
            return lambda: _loops.multiply_rows(k, spec_f, spec_f, r0, r1)

        def gather():
            if box is not None:
                n1, n2 = box
                return (lambda: _loops.gather_box(out, u, n2, 0, n1 // 2),
                        lambda: _loops.gather_box(out, u, n2, n1 // 2, n1))
            # masked patches: one numpy gather
            return (lambda: self._gather_flat(u)), (lambda: None)

        stages = [(forward(0), forward(1)),
                  (multiply(0, m1 // 2), multiply(m1 // 2, m1)),
                  (bwd[0].execute, bwd[1].execute),
                  gather()]
        return stages, lambda: u

    def _transform_real(self, grids):
        """Real spectra of real, even grids (P, M1, M2) through the split plan.

        For the kernel build of open patches: each grid is transformed with the
        operator's own forward plan, two at a time; the imaginary parts (rounding
        only, the grids being even) are checked small and dropped.
        """
        out = np.empty((len(grids),) + self._spec.shape[1:])
        imag = 0.0
        for start in range(0, len(grids), 2):
            pair = grids[start:start + 2]
            for c, grid in enumerate(pair):
                self._real[c] = grid
            self._fwd.execute()
            for c in range(len(pair)):
                out[start + c] = self._spec[c].real
                imag = max(imag, np.abs(self._spec[c].imag).max())
        self._real[...] = 0.0
        # an even grid (n -> -n mod M) has a real DFT up to rounding
        assert imag <= 1e-9 * np.abs(out).max(), imag
        return out

    def bare_transforms(self):
        """Run the planned forward and backward transforms once, on the buffers.

        For benchmarks: the transform work of one operator application without
        scatter, multiply and gather (rfft2 and irfft2 of both components, one
        batched call each), on the operator's own internal buffers.  The operator
        stays usable: the r2c transform preserves its input and the c2r input is
        rewritten by every application.
        """
        if self._direct:                     # never write into a caller's array
            self._fwd.update_arrays(self._real, self._spec_t)
            self._bwd.update_arrays(self._spec_t, self._out)
        self._fwd.execute()
        self._bwd.execute()


class KernelOperator:
    """``f -> irfft2(k . rfft2(f))``: one FFT substrate's operator of one kernel.

    A callable, ``op(f)`` the displacements (or weighted forces), shape (N, 2),
    of forces f, shape (N, 2): what :meth:`FFTSubstrate.displacement` and
    :meth:`FFTSubstrate.precondition` compute, as an object that
    :class:`fftpillar.resources.LayerRunner` can also run in two halves on two
    threads (:meth:`halves`), with the same bits.  Made by
    :meth:`FFTSubstrate.displacement_operator` and
    :meth:`FFTSubstrate.precondition_operator`.
    """

    __slots__ = ("_conv", "_kernel")

    def __init__(self, conv, kernel):
        self._conv = conv
        self._kernel = kernel

    def __call__(self, f) -> np.ndarray:
        return self._conv._apply(self._kernel, f)

    def halves(self, f):
        """``(stages, result)`` of one application in halves, or None where the
        substrate cannot split it (:meth:`_Convolution._halves`)."""
        return self._conv._halves(self._kernel, f)


# ------------------------------------------------------------------ the two domains
class _Open:
    """Open patches: zero-padded linear convolution, CG for the stiffness (:ref:`model-substrate-open`)."""

    name = "open"

    @staticmethod
    def check(opts, layer, material):
        if opts.eta is not None:
            raise ValueError("eta: applies to periodic cells only; got "
                             f"{opts.eta!r} 1/m for an open patch")
        if opts.k0_compliance is not None:
            raise ValueError(f"k0_compliance: got {opts.k0_compliance!r} for an open "
                             "patch; expected None (it applies to periodic half-space "
                             "cells)")
        if not np.array_equal(layer.grid_matrix, np.eye(2)):
            raise ValueError("layer: open patch with a non-identity grid_matrix; expected "
                             "the patch's own index box (Layer.patch)")

    @staticmethod
    def fft_shape(layer):
        return open_padded_shape(layer.grid_shape)

    @staticmethod
    def build(sub):
        kpad = open_kernel_grid(sub.layer.grid_shape, sub.fft_shape, sub.layer.spacing,
                                sub.material, sub.radius)
        return sub._transform_real(kpad)

    @staticmethod
    def inverse(kernel, eig_min, eig_max):
        # circulant embedding, eigenvalues floored positive: the CG preconditioner
        # and the approximate mass weighting of open patches
        xx, xy, yy = kernel
        floor = 1e-3 * eig_max
        lo, _ = _sym_eigvals(xx, xy, yy)
        # shift each bin by the amount its smallest eigenvalue is below the floor
        shift = np.maximum(floor - lo, 0.0)
        return np.array(_sym_inverse(xx + shift, xy, yy + shift))


class _Periodic:
    """Periodic cells: the Ewald lattice kernel on the SNF grid (:ref:`model-substrate-periodic` and :ref:`model-substrate-tilted`)."""

    name = "periodic"

    @staticmethod
    def check(opts, layer, material):
        if material.half_space and opts.k0_compliance is None:
            raise ValueError(
                "k0_compliance: got None for a periodic cell on a half-space "
                "(thickness = inf); the response to a net force is infinite, so "
                "either give the material a finite thickness or supply the "
                "k = 0 compliance explicitly (m/N, ~h_r/(G a^2))")
        if not material.half_space and opts.k0_compliance is not None:
            raise ValueError(f"k0_compliance: got {opts.k0_compliance!r} with finite "
                             f"thickness {material.thickness!r} m; expected None (the "
                             "k = 0 value follows from the thickness)")

    @staticmethod
    def fft_shape(layer):
        return tuple(int(s) for s in layer.grid_shape)

    @staticmethod
    def build(sub):
        mat = sub.material
        k = sub.layer.grid_wavevectors(half=True)              # (d1, H, 2), own frame
        K = greens.lattice_kernel(k, sub.layer.spacing, mat.thickness, mat.shear_modulus,
                                  mat.poisson, sub.radius,
                                  k0_compliance=sub.k0_compliance, eta=sub.eta)
        return np.ascontiguousarray(np.stack([K[..., 0, 0], K[..., 0, 1], K[..., 1, 1]]))

    @staticmethod
    def inverse(kernel, eig_min, eig_max):
        if not eig_min > 0:
            raise ValueError(
                "layer, material: the periodic lattice kernel is not positive "
                f"definite (smallest eigenvalue {eig_min:.3e} m/N); check "
                "k0_compliance and the geometry")
        return np.array(_sym_inverse(*kernel))


# ------------------------------------------------------------------ FFT operator
class FFTSubstrate(_Convolution):
    """Compliance of one pillar layer as an FFT convolution on the lattice grid.

    Parameters
    ----------
    layer : Layer
        The pillar lattice: an open patch (:meth:`Layer.patch`, masks allowed) or a
        periodic supercell (:meth:`Layer.cell`).
    material : Material
        Substrate material.  Open patches: half-space or finite thickness.
        Periodic cells: finite thickness, or a half-space with ``k0_compliance``.
    radius : float
        Pillar radius R, m (self compliance ``(2 - nu)/(8 G R)``, plus the layer
        correction ``Delta_C(0)`` on a finite layer).
    threads, planner_effort, wisdom_file, wisdom, cache_dir, k0_compliance, eta, \
    cg_rtol, cg_maxiter, layout
        The fields of :class:`FFTOptions` (documented there, with the same
        defaults), validated into :attr:`options`; :meth:`from_options` takes the
        record itself.

    Attributes
    ----------
    layer, material, radius, n_sites
        As given; ``n_sites = layer.n_sites``.
    options : FFTOptions
        The options.
    periodic : bool
        ``layer.is_periodic``.
    threads, planner_effort, k0_compliance, eta, cg_rtol, cg_maxiter
        The options in effect (``threads`` and ``cg_maxiter`` resolved).
    fft_shape : tuple of int
        The real-space FFT grid (M1, M2): the padded box (open) or the
        Smith-normal-form grid (periodic).
    kernel : ndarray, shape (3, M1, M2 // 2 + 1)
        Spectral kernel components xx, xy, yy, m/N, lattice frame: the DFT of
        ``Kpad`` (open) or ``K_hat(k)`` (periodic); real (the real kernel is even).
    kernel_build_seconds : float
        Time spent building (or loading) the kernel, s, including its inverse.
    plan_seconds : float
        Time spent planning the transforms (and reading/writing wisdom, and timing
        the two layouts when a periodic grid is new to this process and file), s.
    layout : str
        ``"split"`` or ``"direct"`` (:data:`LAYOUTS`): how forces reach the
        transforms; open patches are always split, periodic cells take the faster.
    wisdom : dict
        The FFTW wisdom and layout choices of the process right after this
        operator planned (:func:`export_wisdom`): pass it back as the ``wisdom``
        option to plan identically in another process (e.g. on resuming a run).
    last_cg_iterations : int or None
        Open patches: iterations of the last :meth:`force` solve (diagnostic).

    Notes
    -----
    On an open patch only C is a convolution; :meth:`force` (``K u = C^-1 u``)
    solves ``C f = u`` by preconditioned conjugate gradients with the FFT matvec
    (preconditioner: the inverse of the padded circulant embedding, restricted to
    the sites), to ``cg_rtol``.  It serves the stiffness-form reference solver and
    energies; the compliance form (:ref:`model-relaxation`) needs only :meth:`displacement`.
    On a periodic cell both directions are exact per-bin 2 x 2 products.
    """

    mode = "fft"

    def __init__(self, layer: Layer, material: Material, *, radius: float,
                 threads: int | None = FFTOptions.threads,
                 planner_effort: str = FFTOptions.planner_effort,
                 wisdom_file=FFTOptions.wisdom_file, wisdom: dict | None = FFTOptions.wisdom,
                 cache_dir=FFTOptions.cache_dir,
                 k0_compliance: float | None = FFTOptions.k0_compliance,
                 eta: float | None = FFTOptions.eta, cg_rtol: float = FFTOptions.cg_rtol,
                 cg_maxiter: int | None = FFTOptions.cg_maxiter,
                 layout: str | None = FFTOptions.layout):
        t0 = time.perf_counter()
        self.layer = check_layer(layer)
        self.material = check_material(material)
        self.radius = check_radius(radius, layer)
        self.options = opts = FFTOptions(
            threads=threads, planner_effort=planner_effort, wisdom_file=wisdom_file,
            wisdom=wisdom, cache_dir=cache_dir, k0_compliance=k0_compliance, eta=eta,
            cg_rtol=cg_rtol, cg_maxiter=cg_maxiter, layout=layout)
        self.periodic = bool(layer.is_periodic)
        self._domain = domain = _Periodic if self.periodic else _Open
        domain.check(opts, layer, material)
        self.k0_compliance, self.eta, self.cg_rtol = opts.k0_compliance, opts.eta, \
            opts.cg_rtol
        self.cg_maxiter = (max(200, 2 * layer.n_sites) if opts.cg_maxiter is None
                           else int(opts.cg_maxiter))
        fft_shape = domain.fft_shape(layer)
        m1, m2 = fft_shape
        resources.check_memory(
            resources.fft_substrate_bytes(fft_shape),
            what=f"the FFT substrate of {layer.n_sites} sites on a {m1} x {m2} grid",
            suggestion="use a smaller patch or cell (geometry.max_sites) or a machine "
                       "with more memory")
        if opts.wisdom is not None:
            import_wisdom(opts.wisdom)
        # with a wisdom file: read, plan and store under its lock (_cache.planning)
        with _cache.planning(opts.wisdom_file if opts.wisdom is None else None):
            self._plan(layer, fft_shape, _resolve_threads(opts.threads, m1 * m2),
                       opts.planner_effort, opts.layout)
        self.wisdom = export_wisdom()
        self.plan_seconds = time.perf_counter() - t0
        t1 = time.perf_counter()
        self._install_kernel(self._load_or_build_kernel(opts.cache_dir))
        self.last_cg_iterations = None
        self.kernel_build_seconds = time.perf_counter() - t1

    @classmethod
    def from_options(cls, layer: Layer, material: Material, *, radius: float,
                     options: FFTOptions) -> "FFTSubstrate":
        """The operator of ``layer`` with an :class:`FFTOptions` record."""
        if not isinstance(options, FFTOptions):
            raise ValueError(f"options: got {type(options).__name__}; expected FFTOptions")
        return cls(layer, material, radius=radius,
                   **{f.name: getattr(options, f.name) for f in fields(FFTOptions)})

    # ------------------------------------------------------------------ building
    def _cache_key(self):
        lay = self.layer
        params = {
            "version": _KERNEL_VERSION,
            "domain": self._domain.name,
            "grid_shape": [int(s) for s in lay.grid_shape],
            "fft_shape": list(self.fft_shape),
            "grid_matrix": np.asarray(lay.grid_matrix).astype(int).tolist(),
            "spacing": repr(float(lay.spacing)),
            "shear_modulus": repr(float(self.material.shear_modulus)),
            "poisson": repr(float(self.material.poisson)),
            "thickness": repr(float(self.material.thickness)),
            "radius": repr(self.radius),
            "k0_compliance": repr(self.k0_compliance),
            "eta": repr(self.eta),
        }
        text = json.dumps(params, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def _load_or_build_kernel(self, cache_dir):
        m1, m2 = self.fft_shape
        shape = (3, m1, m2 // 2 + 1)
        if cache_dir is None:
            return self._domain.build(self)
        key = self._cache_key()
        kernel = _cache.load_kernel(cache_dir, key, shape)
        if kernel is None:
            kernel = self._domain.build(self)
            _cache.save_kernel(cache_dir, key, kernel)
        return kernel

    def _install_kernel(self, kernel):
        """The kernel, its eigenvalue range, and the lab-frame kernels of the hot path."""
        self.kernel = kernel
        self.kernel.flags.writeable = False
        lo, hi = _sym_eigvals(*kernel)
        self._eig_min = float(lo.min())
        self._eig_max = float(hi.max())
        inverse = self._domain.inverse(kernel, self._eig_min, self._eig_max)
        # The hot path works in the lab frame: the kernels are rotated once here,
        # R K R^T per bin (docs: model-substrate-tilted), instead of rotating every force and
        # displacement; the 1/(M1 M2) of the inverse transform is folded in.
        th = float(self.layer.theta)
        rot = None if th == 0.0 else (math.cos(th), math.sin(th))
        m1, m2 = self.fft_shape
        norm = 1.0 / (m1 * m2)
        self._inverse = _rotate_sym(inverse, rot)              # lab frame, unscaled
        self._k = np.ascontiguousarray(_rotate_sym(kernel, rot) * norm)
        self._kinv = np.ascontiguousarray(self._inverse * norm)
        self._precond_cache = (None, None)

    # ------------------------------------------------------------------ interface
    def displacement(self, force) -> np.ndarray:
        """Base displacements ``u = C f``, shape (N, 2), m, for forces (N, 2), N."""
        return self._apply(self._k, force)

    def displacement_operator(self) -> KernelOperator:
        """:meth:`displacement` as a :class:`KernelOperator` (which a
        :class:`~fftpillar.resources.LayerRunner` may run in halves)."""
        return KernelOperator(self, self._k)

    def force(self, displacement) -> np.ndarray:
        """Forces ``f = K u`` (N, shape (N, 2)) that produce displacements u (m).

        Periodic cells: exact, ``irfft2(K_hat^-1 . rfft2(u))``.  Open patches:
        preconditioned conjugate gradients on ``C f = u`` to the relative residual
        ``cg_rtol`` (:class:`CGNotConverged`, a ``RuntimeError`` and a
        ``ValueError`` naming ``cg_maxiter``, if ``cg_maxiter`` is exceeded).
        """
        u = self._check_field("displacement", displacement)
        if self.periodic:
            return self._apply(self._kinv, u)
        return self._cg(u)

    def _cg(self, b):
        """Preconditioned CG for C x = b (lab frame, (N, 2) arrays)."""
        bnorm = math.sqrt(_dot(b, b))
        if bnorm == 0.0:
            return np.zeros_like(b)
        tol = self.cg_rtol * bnorm
        x = self._apply(self._kinv, b)         # initial guess: circulant inverse
        r = b - self._apply(self._k, x)
        z = self._apply(self._kinv, r)
        p = z.copy()
        rz = _dot(r, z)
        for it in range(1, self.cg_maxiter + 1):
            if math.sqrt(_dot(r, r)) <= tol:
                self.last_cg_iterations = it - 1
                return x
            q = self._apply(self._k, p)
            alpha = rz / _dot(p, q)
            x += alpha * p
            r -= alpha * q
            z = self._apply(self._kinv, r)
            rz_new = _dot(r, z)
            p *= rz_new / rz
            p += z
            rz = rz_new
        if math.sqrt(_dot(r, r)) <= tol:
            self.last_cg_iterations = self.cg_maxiter
            return x
        raise CGNotConverged(
            f"cg_maxiter: the conjugate-gradient solve of C f = u did not reach "
            f"cg_rtol={self.cg_rtol:g} in {self.cg_maxiter} iterations (relative residual "
            f"{math.sqrt(_dot(r, r)) / bnorm:.3e})")

    def energy(self, displacement) -> float:
        """Elastic energy ``u.K.u / 2``, J, of displacements u (N, 2), m."""
        u = self._check_field("displacement", displacement)
        return 0.5 * _dot(u, self.force(u))

    def max_compliance(self) -> float:
        """Largest eigenvalue of C, m/N.

        Periodic: exact, the largest eigenvalue of ``K_hat`` over the bins.  Open:
        Lanczos on :meth:`displacement` (as the dense substrate).
        """
        if self.periodic:
            return self._eig_max
        return largest_eigenvalue(self.displacement, self.n_sites)

    def max_stiffness(self) -> float:
        """Largest eigenvalue of K = C^-1, N/m.

        Periodic: exact, ``1 / min eig K_hat``.  Open: Lanczos on :meth:`force`.
        """
        if self.periodic:
            return 1.0 / self._eig_min
        return largest_eigenvalue(self.force, self.n_sites)

    @property
    def precondition_inverts(self) -> bool:
        """Whether :meth:`precondition` is exactly ``[C^-1 + k_bar I]^-1`` (periodic cells).

        Then ``C (I - k_bar P) = P`` per bin, so the displacement of a
        compliance-form Euler move is the ``P F`` the mass weighting has already
        computed (:meth:`fftpillar.model.Model.force_function`).  False on open
        patches, whose mass weighting is an approximation.
        """
        return self.periodic

    def precondition(self, force, k_bar: float) -> np.ndarray:
        """Apply the Fourier mass-weighting ``P = [K + k_bar I]^-1`` (:ref:`model-relaxation`).

        Per bin ``P(k) = [K_hat(k)^-1 + k_bar I]^-1`` (2 x 2), which at ``k_bar = 0``
        is the compliance itself.  Periodic cells: exact.  Open patches: an
        approximation, the same formula on the padded circulant embedding of C
        (eigenvalues floored at 1e-3 of the largest) restricted to the sites; it is
        symmetric positive definite, which is all a preconditioner needs, but it is
        not ``[C^-1 + k_bar]^-1`` exactly.

        Parameters
        ----------
        force : ndarray, shape (N, 2)
            Residual forces, N.
        k_bar : float
            Mean active pair stiffness k_bar, N/m (>= 0).

        Returns
        -------
        ndarray, shape (N, 2)
            m.
        """
        return self._apply(self._precondition_kernel(k_bar), force)

    def precondition_operator(self, k_bar: float) -> KernelOperator:
        """``F -> precondition(F, k_bar)`` as a :class:`KernelOperator`."""
        return KernelOperator(self, self._precondition_kernel(k_bar))

    def _precondition_kernel(self, k_bar):
        """The lab-frame per-bin kernel of :meth:`precondition` (the last one kept)."""
        k_bar = check_k_bar(k_bar)
        key, kern = self._precond_cache
        if key != k_bar:
            m1, m2 = self.fft_shape
            inv = self._inverse
            kern = np.ascontiguousarray(np.array(_sym_inverse(
                inv[0] + k_bar, inv[1], inv[2] + k_bar)) / (m1 * m2))
            self._precond_cache = (k_bar, kern)
        return kern
