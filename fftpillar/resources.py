"""Machine resources of a run: memory estimates and checks, threads.

Memory
------
Every operator estimates the memory it is about to allocate and refuses, with the
estimate and a suggestion, when the machine cannot hold it (rather than swapping):
:class:`~fftpillar.substrate.DenseSubstrate` and
:class:`~fftpillar.fftsubstrate.FFTSubstrate` call :func:`check_memory` before
their first large allocation, so every entry point (library, CLI, sweeps) is
covered.  :func:`estimate_run` adds up a whole run (both substrates, the solver's
per-node arrays, the pair search) for a check before anything is built.

The memory available is, in this order: the ``FFTPILLAR_MEMORY`` environment
variable (bytes, with an optional ``K``, ``M``, ``G``, ``T`` suffix, powers of
1024; ``off`` disables the checks), else the available memory psutil reports
(``MemAvailable`` of ``/proc/meminfo`` on Linux; macOS and Windows too).  The
estimates are upper bounds of the peak (they count the transient work arrays of
the factorisations and kernel builds), in bytes:

dense substrate, N sites, ``M = (2N)^2 * 8``
    ``2 M`` (matrix and its Cholesky factor) plus the build temporaries
    (``512 N * 160``); the eigen-decomposition of the mass weighting
    (:meth:`DenseSubstrate.precondition`, made on first use) adds ``4 M`` at its
    peak (eigenvectors ``M``, LAPACK's copy ``M`` and workspace ``2 M``) and is
    checked when it is made.
FFT substrate, real grid of ``P = M1 * M2`` points
    ``150 P`` persistent (input, spectrum and output buffers 48 P; the kernel, its
    inverse and their scaled lab-frame copies 48 P; one mass-weighting kernel
    12 P; the force and displacement arrays the direct plans still reference 32 P;
    a margin for FFTW's plans; measured 113 P open, 141 P periodic) plus ``48 P``
    and 64 MiB of build temporaries.
solver and pairs, ``n`` nodes of both layers
    ``320 n`` (some twenty (n, 2) float arrays of the solver and the residual)
    plus ``64 * 16 * n_top`` (the pair-search candidates, bounded by its chunks).

Threads
-------
:func:`resolve_threads` gives the number of threads a run may use: as given (the
``threads`` argument of :class:`~fftpillar.model.Model`, ``[substrate] threads`` of
a run file), else the ``FFTPILLAR_THREADS`` environment variable (a positive
integer), else the physical cores available to the process
(:func:`physical_cores`).  :class:`LayerRunner` runs the two layers' substrate
operators of one evaluation on two threads at once (each operator has its own
plans and buffers; pyFFTW's ``execute`` and the compiled passes release the GIL),
so that the result is bit for bit that of one thread: the arithmetic of each
layer is unchanged, only its timing.

BLAS threads
------------
:func:`blas_threads` limits the threads of the OpenBLAS libraries loaded in the
process (numpy's and scipy's own copies) inside a ``with`` block.  The dense
substrate runs its one-time factorisations under ``blas_threads(1)``: threaded
LAPACK (Cholesky, symmetric eigen-solver) gives results that differ in the last
bits between thread counts, and through the mass weighting of the relaxation
those bits reach the recorded curves.  Matrix-vector products (the hot path) are
bit-identical at any thread count (measured) and are not limited.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import numbers
import os
import threading
from concurrent.futures import ThreadPoolExecutor, wait

from ._memory import (MEMORY_ENV, MemoryLimitError, available_memory,
                      check_memory, format_bytes)

__all__ = ["MEMORY_ENV", "MemoryLimitError", "available_memory", "check_memory",
           "dense_substrate_bytes", "dense_eigen_bytes", "fft_substrate_bytes",
           "solver_bytes", "estimate_run", "estimate_shapes", "concurrent_runs", "format_bytes",
           "blas_threads", "THREADS_ENV", "physical_cores", "resolve_threads",
           "LayerRunner", "BALANCE_MIN_RATIO", "BALANCE_MIN_POINTS"]

# Build temporaries of the dense matrix: rows of 512 sites at a time, each entry
# with r (2), the block (4), its transpose copy (4), and rr/inv (2) doubles, twice.
_DENSE_CHUNK = 512
_DENSE_TEMP_PER_ENTRY = 160
# Per real grid point: input, spectrum and output buffers (16 B each), kernel,
# inverse and their scaled lab-frame copies (4 x 12 B), a preconditioner kernel
# (12 B), the last force and displacement arrays the periodic plans still reference
# (2 x 16 B), with a margin for FFTW's own plan storage.
_FFT_PERSISTENT_PER_POINT = 150
_FFT_TRANSIENT_PER_POINT = 48
_FFT_TRANSIENT_FIXED = 64 * 1024**2
_SOLVER_PER_NODE = 320
_PAIRS_PER_TOP = 64 * 16


# ------------------------------------------------------------------ estimates
def dense_substrate_bytes(n_sites: int) -> int:
    """Peak bytes of building a :class:`DenseSubstrate` (matrix, factor, temporaries)."""
    n = int(n_sites)
    matrix = (2 * n) ** 2 * 8
    temps = min(n, _DENSE_CHUNK) * n * _DENSE_TEMP_PER_ENTRY
    return 2 * matrix + temps


def dense_eigen_bytes(n_sites: int) -> int:
    """Peak extra bytes of the dense eigen-decomposition (mass weighting)."""
    return 4 * (2 * int(n_sites)) ** 2 * 8


def fft_substrate_bytes(fft_shape) -> int:
    """Peak bytes of building an :class:`FFTSubstrate` on a real grid ``fft_shape``."""
    points = 1
    for s in fft_shape:
        points *= int(s)
    return ((_FFT_PERSISTENT_PER_POINT + _FFT_TRANSIENT_PER_POINT) * points
            + _FFT_TRANSIENT_FIXED)


def solver_bytes(n_top: int, n_bottom: int) -> int:
    """Bytes of the solver's per-node arrays and of the pair search."""
    return _SOLVER_PER_NODE * (int(n_top) + int(n_bottom)) + _PAIRS_PER_TOP * int(n_top)


def concurrent_runs(estimates, workers: int, available: int | None) -> int:
    """How many runs may go at once without overcommitting memory.

    The largest ``k <= workers`` such that the ``k`` largest estimates together fit
    in ``available`` (any ``k`` runs may coincide); ``workers`` when ``available``
    is None (checks disabled); 0 when not even the largest run fits alone.

    Parameters
    ----------
    estimates : sequence of int
        Estimated peak memory of each run, bytes.
    workers : int
        Requested number of simultaneous runs (>= 1).
    available : int or None
        Available memory, bytes (:func:`available_memory`).

    Returns
    -------
    int
    """
    if available is None or not len(estimates):
        return int(workers)
    largest = sorted((int(e) for e in estimates), reverse=True)
    k, total = 0, 0
    for e in largest[:int(workers)]:
        if total + e > available:
            break
        total += e
        k += 1
    return k


def estimate_run(interface, *, mode: str, precondition: str = "pair") -> dict:
    """Estimated peak memory of a whole run, bytes, by part.

    Parameters
    ----------
    interface : fftpillar.lattice.Interface
    mode : {"dense", "fft"}
    precondition : {"pair", "none"}
        The relaxation's mass weighting (dense mode: the eigen-decomposition).

    Returns
    -------
    dict
        ``{"top": ..., "bottom": ..., "solver": ..., "total": ...}`` in bytes.
    """
    return estimate_shapes((interface.top.n_sites, interface.top.grid_shape),
                           (interface.bottom.n_sites, interface.bottom.grid_shape),
                           periodic=interface.is_periodic, mode=mode,
                           precondition=precondition)


def _padded_shape(grid_shape) -> tuple:
    """The open FFT grid of a patch; 2 N per axis (a lower bound) beyond FFT sizes."""
    from .lattice import open_padded_shape
    try:
        return open_padded_shape(grid_shape)
    except ValueError:               # too large for any FFT: refused by the size alone
        return tuple(2 * int(n) for n in grid_shape)


def estimate_shapes(top, bottom, *, periodic: bool, mode: str,
                    precondition: str = "pair") -> dict:
    """Estimated peak memory of a whole run from its sizes alone, bytes, by part.

    The same numbers as :func:`estimate_run`, from the site counts and grid
    shapes only, so that a run can be refused before any lattice array is built
    (:meth:`fftpillar.config.RunSpec.memory_estimate`).

    Parameters
    ----------
    top, bottom : (int, (int, int))
        ``(n_sites, grid_shape)`` of each layer (``grid_shape``: the patch's index
        box, or the Smith-normal-form grid of a periodic cell).
    periodic : bool
    mode : {"dense", "fft"}
    precondition : {"pair", "none"}

    Returns
    -------
    dict
        ``{"top": ..., "bottom": ..., "solver": ..., "total": ...}`` in bytes
        (Python integers: exact however large).
    """
    out = {}
    for name, (n_sites, grid_shape) in (("top", top), ("bottom", bottom)):
        if mode == "dense":
            need = dense_substrate_bytes(n_sites)
            if precondition == "pair":
                need += dense_eigen_bytes(n_sites)
        else:
            if periodic:
                shape = tuple(int(g) for g in grid_shape)
            else:
                shape = _padded_shape(grid_shape)
            need = fft_substrate_bytes(shape)
        out[name] = int(need)
    out["solver"] = solver_bytes(top[0], bottom[0])
    out["total"] = out["top"] + out["bottom"] + out["solver"]
    return out


# --------------------------------------------------------------- BLAS threads
_SET_NAMES = ("openblas_set_num_threads", "openblas_set_num_threads64_",
              "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_")
_GET_NAMES = ("openblas_get_num_threads", "openblas_get_num_threads64_",
              "scipy_openblas_get_num_threads", "scipy_openblas_get_num_threads64_")
_blas_cache = None


def _openblas_controls():
    """(get, set) ctypes functions of every OpenBLAS loaded in the process."""
    global _blas_cache
    if _blas_cache is not None:
        return _blas_cache
    # the libraries are loaded once numpy and scipy.linalg are imported
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    controls = []
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({line.split()[-1] for line in f
                            if "openblas" in line.rsplit("/", 1)[-1].lower()
                            and line.split()[-1].startswith("/")})
    except OSError:
        paths = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        get = next((getattr(lib, n) for n in _GET_NAMES if hasattr(lib, n)), None)
        set_ = next((getattr(lib, n) for n in _SET_NAMES if hasattr(lib, n)), None)
        if get is not None and set_ is not None:
            get.restype = ctypes.c_int
            set_.argtypes = [ctypes.c_int]
            controls.append((get, set_))
    _blas_cache = controls
    return controls


@contextlib.contextmanager
def blas_threads(n: int):
    """Limit the threads of the loaded OpenBLAS libraries to ``n`` inside the block.

    Best effort: a no-op for other BLAS implementations (set e.g.
    ``MKL_NUM_THREADS`` there).  Not thread-safe: the limit is process-wide.
    """
    controls = _openblas_controls()
    old = [get() for get, _ in controls]
    for _, set_ in controls:
        set_(int(n))
    try:
        yield
    finally:
        for (_, set_), k in zip(controls, old):
            set_(k)


# ------------------------------------------------------------------ run threads
#: Environment variable of the default thread count (a positive integer).
THREADS_ENV = "FFTPILLAR_THREADS"


def physical_cores() -> int:
    """Physical cores available to this process (>= 1).

    psutil's count of physical cores, bounded by the CPUs the process may run on
    (``os.sched_getaffinity``, where the platform has it); the logical count when
    psutil cannot tell.  Hyper-threads are not counted: two threads on one core
    share its floating-point units, and the transforms gain little from them.
    """
    try:
        allowed = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        allowed = os.cpu_count() or 1
    try:
        import psutil
        cores = psutil.cpu_count(logical=False)
    except ImportError:  # pragma: no cover - psutil is a dependency
        cores = None
    return max(1, min(allowed, cores or allowed))


def resolve_threads(threads=None) -> int:
    """The number of threads of a run: ``threads``, else ``$FFTPILLAR_THREADS``,
    else :func:`physical_cores`.

    Parameters
    ----------
    threads : int, optional
        A positive integer (``bool`` refused), or None for the default.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``threads`` or ``$FFTPILLAR_THREADS`` (named) is not a positive integer.
    """
    if threads is None:
        text = os.environ.get(THREADS_ENV, "").strip()
        if not text:
            return physical_cores()
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise ValueError(f"{THREADS_ENV}: got {text!r}; expected a positive integer "
                             "(the threads of a run) or unset")
        return value
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) \
            or threads < 1:
        raise ValueError(f"threads: got {threads!r}; expected a positive integer or None")
    return int(threads)


_pool_lock = threading.Lock()
_pool = None
_WORKER_PREFIX = "fftpillar-layer"


def _layer_pool():
    """The process's one worker thread for the second layer (made on first use)."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=_WORKER_PREFIX)
        return _pool


def _forget_pool_in_child():
    """A forked child has no copy of the worker thread: it makes its own."""
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_in_child)


#: Least ratio of the larger layer's FFT grid points to the smaller's for which
#: :meth:`LayerRunner.for_substrates` runs the applications in halves (``balanced``)
#: [choice: two layers of one size already share the two threads evenly, one
#: hand-over per application instead of four; on the experiment's grids at theta =
#: 5 deg a batched transform pair took 2.45 ms on 512 x 768 and 0.99 ms on 400 x
#: 400 (one thread), so one layer per thread left one thread idle 60 % of the
#: time; in halves the iteration went from 9.68 to 8.06 ms,
#: benchmarks/results/speed-experiment-theta5.json's command].
BALANCE_MIN_RATIO = 1.25
#: Fewest grid points of the larger layer for which the halves are used [choice:
#: below 2**16 points an application takes < 0.2 ms and the three extra
#: hand-overs, tens of microseconds each, would eat the gain].
BALANCE_MIN_POINTS = 1 << 16


class LayerRunner:
    """Apply one operator to each layer, on two threads when allowed.

    ``runner(op_a, x_a, op_b, x_b)`` returns ``(op_a(x_a), op_b(x_b))``.  With
    ``concurrent`` True, ``op_b`` is offered to the process's layer worker while
    this thread runs ``op_a``; whichever thread claims ``op_b`` first runs it: the
    worker, if it is scheduled before this thread is done with ``op_a``, else this
    thread itself (on a busy machine the worker may wait for a core for longer than
    a transform takes; this thread then does not wait for it, and the call costs
    what one thread costs).  The two operators must not share mutable state (two
    substrate operators do not: each has its own plans and buffers), so the
    results are those of the sequential calls, bit for bit, whichever thread ran
    each.  A call made from the worker itself (a nested use) runs sequentially.
    When ``op_a`` raises, a running ``op_b`` is waited for and ``op_a``'s exception
    propagates.

    With ``balanced`` also True, operators that offer ``halves(x)``
    (:class:`fftpillar.fftsubstrate.KernelOperator`) are run in halves instead:
    ``halves(x)`` gives ``(stages, result)``, a list of stages of two calls that
    touch disjoint data and the call that returns the output once they have run;
    stage by stage, one thread runs the first call of both operators and the
    other the second (as above: the worker if it comes in time), so that two
    layers of unequal size keep both threads busy.  The stages in order are the
    operator's own arithmetic, so the bits are again those of the sequential
    calls.  An operator without halves (or whose ``halves`` returns None) is run
    whole.

    Parameters
    ----------
    concurrent : bool
        Run the two operators at once.
    balanced : bool, optional
        Run operators that offer halves in halves (only with ``concurrent``).

    Attributes
    ----------
    offloaded : int
        Calls (or stages) whose second part the worker ran (diagnostic; the others
        ran here).
    """

    def __init__(self, concurrent: bool, balanced: bool = False):
        self.concurrent = bool(concurrent)
        self.balanced = self.concurrent and bool(balanced)
        self.offloaded = 0

    def __call__(self, op_a, x_a, op_b, x_b):
        if not self.concurrent or threading.current_thread().name.startswith(
                _WORKER_PREFIX):
            return op_a(x_a), op_b(x_b)
        if self.balanced:
            halves_a = getattr(op_a, "halves", None)
            halves_b = getattr(op_b, "halves", None)
            split_a = halves_a(x_a) if halves_a is not None else None
            split_b = halves_b(x_b) if split_a is not None and halves_b is not None \
                else None
            if split_b is not None and len(split_a[0]) == len(split_b[0]):
                for (a0, a1), (b0, b1) in zip(split_a[0], split_b[0]):
                    self._two(_both, (a0, b0), _both, (a1, b1))
                return split_a[1](), split_b[1]()
        return self._two(op_a, x_a, op_b, x_b)

    def _two(self, op_a, x_a, op_b, x_b):
        """``(op_a(x_a), op_b(x_b))``, ``op_b`` offered to the worker."""
        claim = threading.Lock()             # held by the thread that runs op_b
        box = {}

        def offered():
            if claim.acquire(blocking=False):
                try:
                    box["b"] = op_b(x_b)
                except BaseException as exc:  # re-raised on the calling thread
                    box["error"] = exc

        future = _layer_pool().submit(offered)
        try:
            a = op_a(x_a)
        except BaseException:
            if not claim.acquire(blocking=False):
                wait([future])               # never leave op_b running unseen
            raise
        if claim.acquire(blocking=False):    # not started: run it here
            return a, op_b(x_b)
        future.result()
        self.offloaded += 1
        if "error" in box:
            raise box["error"]
        return a, box["b"]

    @classmethod
    def for_substrates(cls, threads: int, substrates) -> "LayerRunner":
        """The runner of two substrates: concurrent when ``threads >= 2`` and each
        substrate runs its transforms on one thread (an FFT substrate with
        ``threads == 1``; a dense one, whose products are threaded BLAS, or an FFT
        substrate on several FFTW threads, already uses the cores); ``balanced``
        besides when both can run their applications in halves
        (``supports_halves``) and the larger grid has at least
        :data:`BALANCE_MIN_POINTS` points and :data:`BALANCE_MIN_RATIO` times the
        smaller's."""
        single = all(getattr(sub, "mode", None) == "fft"
                     and getattr(sub, "threads", None) == 1 for sub in substrates)
        return cls(int(threads) >= 2 and single, _unequal(substrates))


def _both(calls):
    """Run two calls without arguments, in order (a stage of two operators)."""
    calls[0]()
    calls[1]()


def _unequal(substrates) -> bool:
    """Whether two substrates that can run in halves have grids of unequal size
    (:meth:`LayerRunner.for_substrates`)."""
    if not all(getattr(sub, "supports_halves", False) for sub in substrates):
        return False
    points = sorted(math.prod(sub.fft_shape) for sub in substrates)
    return (points[-1] >= BALANCE_MIN_POINTS
            and points[-1] >= BALANCE_MIN_RATIO * points[0])
