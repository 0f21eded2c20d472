"""Shared pieces of the validation studies: paper parameters, rows, figures, timing.

Every study module ``validation/study_*.py`` exposes ``run(quick=False) -> Study``.
A :class:`Study` states the pair law it used (``Study.law``, one line, written to
its JSON and to the report), holds the table rows (what was checked, the expectation or
tolerance, the measured value, pass/fail), the figures it wrote under
``validation/figures/``, a short interpretation and the numbers behind it (written
as JSON under ``validation/results/``).  ``run_all.py`` only collects them.

Units are SI inside (m, N, Pa, rad); tables quote micrometres, kPa and degrees.
All randomness is seeded.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import fftpillar as fp  # noqa: E402
from fftpillar import relax as _relax  # noqa: E402

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"
RESULTS = HERE / "results"

# ----------------------------------------------------------- paper parameters
A = 20e-6          # bottom lattice spacing a, m  [paper]
R = 5e-6           # pillar radius, m              [paper]
H_P = 16e-6        # pillar height h_p, m          [paper]
H_C = 8e-6         # height of contact used when none is swept, m [our choice]
LAM = 1.006        # lattice mismatch of the paper's main series
G = 0.67e6         # shear modulus, Pa             [paper]
NU = 0.5           # Poisson's ratio               [paper]
SEED = 20260612    # every random draw in validation/ derives from this
# Drive increment of the default law's slides (studies 3, 4, 7): the largest step
# whose friction stress is within 2 % of the a/100 value at theta = 0, 5 and 15 deg
# on the paper's 41^2/57^2 patch (study 10, results/study_10.json).
STEP = A / 25
TRAVEL = 4 * A             # the paper-patch slides: Y in [0, 4a] ...
WINDOW = (A, 4 * A)        # ... averaged over Y in [a, 4a] (first spacing = run-in)


# ----------------------------------------------------------------- pair laws
def default_law(h_c=H_C, **options):
    """The pair law of every study that does not state another one.

    fftpillar's default law (:class:`fftpillar.RodLaw`, its own defaults: a
    half-space under the bases unless ``thickness`` is given) at height of contact
    ``h_c`` (m); ``options`` override its fields.  The one place in validation/ that
    makes the default law.
    """
    return fp.RodLaw(h_c=h_c, **options)


def bending_law(h_c=H_C, **options):
    """:class:`fftpillar.BendingLaw` at ``h_c`` (m), its own defaults; ``options``
    override its fields.

    The default law until the rod law replaced it; the studies that ran with it and
    were not rerun (1-6, 9, 11, 15), and those that test its formulas (2, 6, 13),
    name it through this function.
    """
    return fp.BendingLaw(h_c=h_c, **options)


def describe_law(law=None, *, vary=()) -> str:
    """One line naming a law and every parameter it runs with (``vary``: fields a
    study sweeps, printed as such instead of their value here)."""
    import dataclasses
    law = default_law() if law is None else law
    parts = []
    for f in dataclasses.fields(law):
        if f.name in vary:
            parts.append(f"{f.name} swept")
            continue
        v = getattr(law, f.name)
        if isinstance(v, np.ndarray):
            v = f"table {v.shape}"
        elif isinstance(v, float) and f.name in ("h_c", "lever_arm", "gap_length",
                                                 "delta_rel"):
            v = f"{v * 1e6:.3g} µm"
        elif isinstance(v, float):
            v = f"{v:.3g}"
        parts.append(f"{f.name}={v!r}" if isinstance(getattr(law, f.name), str)
                     else f"{f.name}={v}")
    return f"{type(law).__name__}({', '.join(parts)})"


def _git(*args) -> str:
    import subprocess
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except Exception:  # noqa: BLE001 - no git: say so
        return ""


def code_version() -> dict:
    """The checkout a study ran with: HEAD, the last commit that touched the
    library (fftpillar/), and whether the library had uncommitted edits."""
    return {"commit": _git("rev-parse", "--short", "HEAD") or "unknown",
            "library_commit": _git("log", "-1", "--format=%h", "--", "../fftpillar")
            or "unknown",
            "library_edited": bool(_git("status", "--porcelain", "--", "../fftpillar"))}


class Cache:
    """Per-slide numbers kept in ``results/<name>.json`` so that a study resumes.

    Keys should name everything the slide depends on; :meth:`key` adds the last
    library commit, so a change of the library invalidates old entries.
    """

    def __init__(self, name):
        self.path = RESULTS / f"{name}.json"
        self.data = json.loads(self.path.read_text()) if self.path.exists() else {}

    @staticmethod
    def key(*parts) -> str:
        v = code_version()
        lib = v["library_commit"] + ("+edits" if v["library_edited"] else "")
        return "|".join(str(p) for p in parts) + f"|lib {lib}"

    def get(self, key):
        return self.data.get(key)

    def put(self, key, value):
        self.data[key] = _jsonable(value)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        os.replace(tmp, self.path)


def material(thickness=math.inf, shear_modulus=G):
    """PDMS substrate (half-space by default)."""
    return fp.Material(shear_modulus=shear_modulus, poisson=NU, thickness=thickness)


def rng(offset=0):
    """A seeded generator (one stream per use site)."""
    return np.random.default_rng(SEED + offset)


# ------------------------------------------------------------ capabilities
def have_fft() -> bool:
    """True once fftpillar.fftsubstrate (mode='fft') is importable."""
    try:
        import fftpillar.fftsubstrate  # noqa: F401
    except Exception:  # noqa: BLE001 - absent or half-written module
        return False
    return True


def solvers() -> list:
    """Solver names available in this checkout."""
    return sorted(_relax.SOLVERS)


def fast_relaxation(*, dense=False, **kw) -> fp.Relaxation:
    """The fastest relaxation measured on this model.

    FIRE 2.0 in compliance form.  With the FFT operators, with the Fourier pair
    mass weighting (on the 41²/57² patch, θ = 5°: ~100 force evaluations per
    a/25 increment, vs ~350 for Euler); with dense operators without it (the
    weighting costs an eigen-decomposition and two dense products per call for
    about the same iteration count).  Falls back to Euler where FIRE is absent.
    """
    solver = "fire" if "fire" in _relax.SOLVERS else "euler"
    opts = dict(solver=solver, form="compliance")
    import inspect
    if "precondition" in inspect.signature(fp.Relaxation).parameters:
        opts["precondition"] = kw.pop("precondition", "none" if dense else "pair")
    opts.update(kw)
    return fp.Relaxation(**opts)


def describe_relaxation(relax=None) -> str:
    """One line naming the solver settings (default: :func:`fast_relaxation`)."""
    r = fast_relaxation() if relax is None else relax
    extra = ", ".join(f"{k}={v}" for k, v in sorted(r.options.items()))
    guard = getattr(r, "release_guard", None)
    return (f"{r.solver}, {r.form} form, precondition {r.precondition}, ftol "
            + ("default" if r.ftol is None else f"{r.ftol:.2g} N")
            + ("" if guard is None or r.solver != "fire" else
               f", release guard {'on' if guard else 'off'}")
            + (f", {extra}" if extra else ""))


def open_interface(n_top, n_bottom, *, theta=0.0, lam=LAM, travel=0.0, spacing=A,
                   radius=R, height=H_P, direction=(0.0, 1.0), shift=(0.0, 0.0)):
    """The paper's open set-up, top centre shifted back by half the travel.

    The registry offset is the default (a/2, a/2) minus an integer number of
    spacings along e_s, so that the top patch is centred over the bottom one in
    the middle of the slide (same registry as the default; edge effects symmetric).
    """
    e = np.asarray(direction, float) / np.hypot(*direction)
    back = spacing * round(0.5 * travel / spacing)
    off = np.array([spacing / 2, spacing / 2]) - back * e + np.asarray(shift, float)
    shape = lambda n: (n, n) if np.isscalar(n) else tuple(n)  # noqa: E731
    return fp.Interface.open(shape(n_top), shape(n_bottom), spacing, radius=radius,
                             height=height, theta=theta, lam=lam, offset=off,
                             direction=direction)


def slide_record(res, window, seconds=None, iface=None):
    """What a study keeps of one slide: :func:`steady_stats` over ``window`` plus
    convergence counts, cost and the curves (drive, tau, sigma_n; m, Pa)."""
    s = steady_stats(res, window)
    s.update(unconverged=int((~res.converged).sum()), increments=int(len(res.drive) - 1),
             iterations=float(res.iterations.mean()),
             iterations_max=int(res.iterations.max()),
             residual=float(res.residual.max()), seconds=seconds,
             drive=res.drive, tau=res.shear_stress, sigma_n_curve=res.normal_stress,
             contacts=res.n_contacts)
    if iface is not None:
        s.update(n_top=iface.top.n_sites, n_bottom=iface.bottom.n_sites)
    return s


def largest_jump(tau) -> float:
    """Largest change between successive samples over the range (max - min) of tau."""
    t = np.asarray(tau, float)
    rng_ = float(np.ptp(t))
    return float(np.abs(np.diff(t)).max() / rng_) if rng_ > 0 else 0.0


def steady_stats(res, window):
    """Mean, std and peak-to-peak of tau over a drive window (m), Pa."""
    sel = (res.drive >= window[0] - 1e-15) & (res.drive <= window[1] + 1e-15)
    t = res.shear_stress[sel]
    return {"mean": float(t.mean()), "std": float(t.std()),
            "ptp": float(np.ptp(t)), "n": int(sel.sum()),
            "sigma_n": float(res.normal_stress[sel].mean())}


# ------------------------------------------------------------------ records
@dataclass
class Row:
    """One line of a study table."""

    check: str
    expectation: str
    measured: str
    passed: bool | None  # None: informational (no pass/fail criterion)

    @property
    def verdict(self) -> str:
        return {True: "pass", False: "**FAIL**", None: "info"}[self.passed]


@dataclass
class Study:
    """What one study produced."""

    key: str
    title: str
    rows: list = field(default_factory=list)
    figures: list = field(default_factory=list)   # (relative path, caption)
    text: str = ""
    data: dict = field(default_factory=dict)
    seconds: float = 0.0
    notes: list = field(default_factory=list)
    law: str = ""          # the pair law(s) the study ran with, one line
    solver: str = ""       # the relaxation it ran with, one line

    def row(self, check, expectation, measured, passed):
        self.rows.append(Row(check, expectation, measured,
                             None if passed is None else bool(passed)))

    def figure(self, fig, name, caption, dpi=110):
        FIGURES.mkdir(parents=True, exist_ok=True)
        path = FIGURES / name
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        self.figures.append((f"figures/{name}", caption))

    def save(self):
        RESULTS.mkdir(parents=True, exist_ok=True)
        out = {"key": self.key, "title": self.title, "seconds": self.seconds,
               "rows": [r.__dict__ for r in self.rows], "figures": self.figures,
               "notes": self.notes, "law": self.law,
               "solver": self.solver or describe_relaxation(),
               "code": code_version(), "data": _jsonable(self.data)}
        tmp = RESULTS / f".{self.key}.json.tmp"
        tmp.write_text(json.dumps(out, indent=1))
        os.replace(tmp, RESULTS / f"{self.key}.json")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


class Timer:
    """``with Timer() as t: ...; t.seconds``."""

    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.t0


def log(msg):
    """Progress to stderr (the studies print nothing else)."""
    import sys
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def fmt(x, digits=3):
    """Compact float."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return str(x)
    return f"{x:.{digits}g}"


def moire_map(ax, positions, values, *, vmax=None, s=6, title=None):
    """Top pillars coloured by relative shear: black = largest along e_s, light red = less.

    ``values`` in m (0 where no partner); the colour map runs from a light red
    (0) to black (vmax) as in the paper's maps.
    """
    from matplotlib.colors import LinearSegmentedColormap
    cmap = LinearSegmentedColormap.from_list("moire", ["#fde0dd", "#e34a33", "#67000d",
                                                       "#000000"])
    vmax = float(np.max(values)) if vmax is None else vmax
    vmax = vmax if vmax > 0 else 1.0
    sc = ax.scatter(positions[:, 0] * 1e3, positions[:, 1] * 1e3, c=np.asarray(values) * 1e6,
                    cmap=cmap, vmin=0.0, vmax=vmax * 1e6, s=s, marker="s", linewidths=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if title:
        ax.set_title(title, fontsize=9)
    return sc


# ------------------------------------------------------------------- slides
_MEMO = {}


def k_pair(h_c=H_C):
    """Timoshenko pair stiffness 1/(2 c_p), N/m (library formula; the beam law's
    stiffness and the default law's initial slope)."""
    from fftpillar import contact
    pil = contact.Pillars(radius=R, height=H_P, shear_modulus=G, poisson=NU)
    return 1.0 / (2.0 * contact.beam_compliance(fp.BeamLaw(h_c=h_c), pil))


def pair_ftol(h_c=H_C, factor=1e-6):
    """Force tolerance factor * k_pair * R, N (independent of the substrate modulus)."""
    return factor * k_pair(h_c) * R


def open_slide(n_top, n_bottom, *, theta, travel, step, h_c=H_C, lam=LAM, mat=None,
               pillar_material=None, snapshot_every=0, mode=None, ftol=None,
               direction=(0.0, 1.0), spacing=A, radius=R, height=H_P, shift=(0.0, 0.0),
               law=None, label=""):
    """A memoised open-patch slide with the validation defaults (FFT, FIRE).

    ``law`` is the pair law; None for :func:`default_law` at ``h_c`` (a law
    given explicitly carries its own h_c, and ``h_c`` is then ignored).
    Returns ``(SlideResult, Interface, seconds)``.  The same call twice in one
    process (e.g. study 3 and study 4 share the θ = 0 run) is computed once.
    """
    law = default_law(h_c) if law is None else law
    mat = material() if mat is None else mat
    mode = ("fft" if have_fft() else "dense") if mode is None else mode
    key = (n_top if np.isscalar(n_top) else tuple(n_top),
           n_bottom if np.isscalar(n_bottom) else tuple(n_bottom), round(theta, 12),
           travel, step, describe_law(law), lam, mat, pillar_material, snapshot_every,
           mode, ftol, tuple(direction), spacing, radius, height, tuple(shift))
    if key in _MEMO:
        return _MEMO[key]
    iface = open_interface(n_top, n_bottom, theta=theta, lam=lam, travel=travel,
                           spacing=spacing, radius=radius, height=height,
                           direction=direction, shift=shift)
    relax = fast_relaxation(dense=(mode == "dense"),
                            ftol=ftol)  # None: the library default 1e-6 k_sii R
    with Timer() as t:
        res = fp.slide(iface, law, mat,
                       fp.Drive(travel=travel, step=step), relaxation=relax, mode=mode,
                       pillar_material=pillar_material, snapshot_every=snapshot_every)
    log(f"{label} slide {iface.top.n_sites}/{iface.bottom.n_sites} "
        f"θ={math.degrees(theta):.1f}° {type(law).__name__} h_c={law.h_c * 1e6:.2g}µm "
        f"dY={step * 1e6:.3g}µm: "
        f"{t.seconds:.0f} s, {int(res.iterations.sum())} it, "
        f"unconverged {int((~res.converged).sum())}")
    _MEMO[key] = (res, iface, t.seconds)
    return _MEMO[key]


def paper_slide(theta_deg, h_c=H_C, *, law=None, step=None, label="", **kw):
    """The paper's 41²/57² patch slid over Y in [0, TRAVEL] at STEP with the default
    law (memoised through :func:`open_slide`; studies 3 and 7 share these runs).

    Snapshots every a/2 (study 3's moiré maps).  Returns what :func:`open_slide`
    returns.
    """
    step = STEP if step is None else step
    return open_slide(41, 57, theta=math.radians(theta_deg), travel=TRAVEL, step=step,
                      h_c=h_c, law=law, snapshot_every=max(1, int(round(A / 2 / step))),
                      label=label, **kw)


def registry_map(iface):
    """Geometric moiré before sliding: distance, m, of each top pillar (at Y = 0) to
    the nearest bottom cell centre, i.e. to perfect interdigitation."""
    xt = iface.top.positions
    a = iface.bottom.spacing
    frac = xt / a - 0.5
    d = (frac - np.round(frac)) * a
    return np.hypot(d[:, 0], d[:, 1])
