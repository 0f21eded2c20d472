"""The interface as an array of dislocations: find, measure and follow them.

``fftpillar.dislocations`` is this module, and calling it calls
:func:`dislocations`: ``fftpillar.dislocations(source)`` finds the lines,
``fftpillar.dislocations.track(source)`` follows them, ``frank_bilby`` predicts
them.

Reads results only (an output folder, a :func:`fftpillar.load_run` result, or a
:class:`fftpillar.sliding.SlideResult` with its :class:`~fftpillar.lattice.Interface`);
it never runs the model.  Theory: :ref:`model-dislocations`.

Notes
-----
*Conventions.*  SI units (m, rad).  The bottom lattice (spacing ``a_b``,
axis-aligned in every interface fftpillar builds) is the reference lattice;
Burgers vectors are its lattice vectors.

*Disregistry.*  Top pillar ``i`` at its current position
``x_i = X_i + Y e_s + u_i`` has the reduced disregistry

    d_i = x_i - (X_cell + v_loc(x_i))   reduced into the cell [0, a_b)^2,

where ``X_cell`` is the bottom lattice site at the lower-left corner of the cell
that holds ``x_i`` and ``v_loc`` the bottom substrate displacement interpolated
bilinearly between that cell's four bottom pillars (so the offset is taken from
current positions, u and v included; with v uniform over a cell it is exactly
the offset from the nearest bottom pillar reduced to the cell).  The centre of
the reduced cell, ``(a_b/2, a_b/2)``, is the interdigitated registry (a top
pillar at a bottom cell centre, out of contact); its edges (``d_k = 0 = a_b``)
are where a top pillar crosses a row of bottom pillars.  The two phases are
``phi_k = 2 pi d_k / a_b`` (k = 0 along x, 1 along y).

*Where the lines are* [choice].  The lines of component k are where the
disregistry passes the core: the phase ``cut_k`` at the centre of the least
populated half of the phase circle (:func:`core_phase`; a localised array
lingers at its far-field registry and crosses the core quickly), or 0 when the
phases are uniform to :data:`UNIFORM_TOL` (no localisation).

*Lines.*  Along each bond ``l`` of the top lattice (neighbours i -> j) the phase
grows by ``w = 2 pi [(l - (v_j - v_i)) / a_b - E]_k``, taken from the current
positions (``E`` the bottom lattice step of the bond in registry), so narrow cores
across which neighbours slip by more than half a spacing are read right.  Where
the continuous phase passes the cut, ``s = rint((phi_i + w - phi_j) / 2 pi) != 0``
(both ends' own reduced phases), the bond crosses a dislocation line: mapped onto
the bottom lattice the bond closes with the failure ``s a_b e_k``, a Burgers
circuit.  The crossing point is where the phase passes the cut (linear
interpolation along the bond).  Inside each plaquette of the top lattice the
crossing points are joined into segments (two crossings: one segment; four: the
shorter pairing; an odd number: a phase singularity, a line end or a node,
counted in ``singularities``, its crossings joined to the plaquette centre).

*Families.*  Each segment is oriented so that its normal ``n = t x z`` (``t``
rotated by -90 degrees) points along the phase gradient; its Burgers vector from
the circuit is ``b = s sign(w) a_b e_k``: crossing the line along ``n`` the
unwrapped disregistry gains ``b`` and the reduced one loses it.  The segments of
one Burgers vector make one family (the moire of two square lattices has one per
bottom axis); its direction ``t`` is their (oriented) sum, and their direction
clusters (:func:`_cluster_directions`) are the facets of its lines, reported
beside it.  The ``character`` follows from the angle between ``t`` and ``b``:
"screw" below :data:`SCREW_ANGLE`, "edge" above :data:`EDGE_ANGLE`, "mixed"
between.

*Spacing.*  ``spacing`` is the searched area (the cell; an open patch's
plaquettes) over the family's line length projected on its direction (a family
of parallel lines of spacing D has a length A / D in an area A; zigzag facets
count by their projection); ``spacing_fourier`` is ``2 pi / |q|`` of the Fourier
peak ``q`` of ``exp(i phi_k)`` (mean removed) over the top lattice (periodic
cells: an exact bin of the supercell; open patches: zero-padded 4x, refined
parabolically).  The two are independent measures and are checked against each
other.  On an open patch of side W the line length is D-accurate to D / W only.
The Fourier peak is the dominant period of the pattern, which for strongly
relaxed, wavy lines can be a harmonic of the moire cell rather than the line
spacing (lines modulated along their length with period D / 2 peak at
``|q| = sqrt(5) 2 pi / D``; seen at lambda = 1.006 under sliding): the line-length
spacing is the spacing.

*Core width* [choice].  The width of the band about a line in which the central
half of the Burgers vector slips (the unwrapped disregistry within ``b/4`` of its
value at the line): ``core_width = f * spacing``, with ``f`` the fraction of the
top pillars whose phase lies within pi/2 of the cut.  On a rigid substrate the
disregistry grows uniformly (no localisation): ``f = 1/2`` and
``core_width = spacing / 2``.  For a periodic Peierls-Nabarro array of width
zeta it is ``(2 D / pi) arctan(tanh(pi zeta / D))``: ``2 zeta``, the usual PN
width, for ``zeta << D``.  It is counted on the top pillars, so it is resolved to
about one pillar spacing.  ``flag`` marks the pillars inside a core band (bit k
for component k).

*Glide.*  The position of a family's lines along ``n`` follows from the phase of
the Fourier amplitude ``A = sum_i exp(i phi_k,i) exp(-i q . x_i)`` at the
fundamental ``q``, the mean phase gradient from the bond increments
(:func:`_fundamental`: on a periodic cell the winding of the phase around the
cell, which no relaxation changes; not the Fourier peak, which can be a
harmonic): between two snapshots the lines move by ``-Delta arg(A) / |q|``
(unwrapped, so snapshots must be closer than half a spacing of line motion: a
drive step below a_t / 2).
``glide`` is the total motion over the drive (m per m), beside the Frank-Bilby
value (:func:`frank_bilby`), the moire magnification.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import io as fio
from .lattice import Layer, rotation, smith_normal_form

__all__ = ["SCREW_ANGLE", "EDGE_ANGLE", "FamilyTheory", "Family", "Dislocations",
           "Glide", "UNIFORM_TOL", "frank_bilby", "character", "core_phase", "disregistry",
           "dislocations", "track", "write_dislocations"]

#: Largest angle between line and Burgers vector called "screw", rad [choice].
SCREW_ANGLE = math.radians(15.0)
#: Smallest angle between line and Burgers vector called "edge", rad [choice].
EDGE_ANGLE = math.radians(75.0)
#: Localisation threshold of :func:`core_phase` [choice]: a core band must hold this
#: fraction of the pillars fewer than the band about phase 0 to move the lines off
#: phase 0 (the sampling noise of a uniform disregistry on ~1e3 pillars is ~1 %).
UNIFORM_TOL = 0.02
# Half width of a direction cluster of line segments, rad [choice].
_CLUSTER_HALF_WIDTH = math.radians(30.0)
# A direction cluster is a family when it holds at least this fraction of its
# component's projected line length [choice]: stray segments (kinks, nodes) are not.
_MIN_FAMILY_FRACTION = 0.2


def character(angle: float) -> str:
    """"screw", "edge" or "mixed" for the angle (rad, in [0, pi/2]) between line and b."""
    angle = float(angle)
    if angle <= SCREW_ANGLE:
        return "screw"
    if angle >= EDGE_ANGLE:
        return "edge"
    return "mixed"


# ------------------------------------------------------------------- theory
@dataclass(frozen=True)
class FamilyTheory:
    """Frank-Bilby prediction for one family of two square lattices.

    Attributes
    ----------
    component : int
        Bottom lattice axis k of the Burgers vector (0: x, 1: y).
    q : ndarray, shape (2,)
        Moire wavevector ``g_b,k - g_t,k``, rad/m (difference of the reciprocal
        lattice vectors).
    spacing : float
        ``2 pi / |q|``, m (inf when the lattices coincide).
    normal, direction : ndarray, shape (2,)
        ``q / |q|`` and the line sense ``t = z x n``.
    burgers : ndarray, shape (2,)
        ``a_b e_k``, m.
    angle : float
        Angle between line and Burgers vector, rad.
    character : str
    glide : float
        Motion of the lines along ``normal`` per unit drive (m/m) for a rigid
        top lattice: ``-(g_t,k . e_s) / |q|``, of magnitude up to D / a_t.
    """

    component: int
    q: np.ndarray
    spacing: float
    normal: np.ndarray
    direction: np.ndarray
    burgers: np.ndarray
    angle: float
    character: str
    glide: float


def frank_bilby(theta: float, lam: float, spacing: float, *,
                direction=(0.0, 1.0)) -> tuple:
    """Frank-Bilby dislocation families of a square lattice at (theta, lam) on another.

    Parameters
    ----------
    theta : float
        Misorientation of the top lattice, rad (use the realised value of a
        periodic cell, ``Interface.theta``).
    lam : float
        Mismatch a_t / a_b.
    spacing : float
        Bottom lattice spacing a_b, m.
    direction : array_like, shape (2,), keyword-only
        Sliding direction e_s (for the glide).

    Returns
    -------
    tuple of FamilyTheory
        One per bottom axis k = 0, 1 (empty when theta = 0 and lam = 1).  The
        spacing is ``a_b lam / sqrt(1 + lam^2 - 2 lam cos theta)`` for both:
        ``a / (2 sin(theta / 2))`` for a pure twist, ``a lam / |lam - 1|`` for a
        pure mismatch.
    """
    theta = float(theta)
    lam = float(lam)
    spacing = float(spacing)
    if not (math.isfinite(theta) and math.isfinite(lam) and lam > 0):
        raise ValueError(f"theta, lam: got {theta!r}, {lam!r}; expected finite numbers, "
                         "lam > 0")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: got {spacing!r} m; expected a positive number")
    e_s = np.asarray(direction, dtype=float)
    e_s = e_s / np.hypot(*e_s)
    R = rotation(theta)
    out = []
    for k in range(2):
        e = np.eye(2)[k]
        g_b = 2 * math.pi / spacing * e
        g_t = 2 * math.pi / (lam * spacing) * (R @ e)
        q = g_b - g_t
        qn = float(np.hypot(*q))
        if qn <= 1e-12 * np.hypot(*g_b):
            return ()
        n = q / qn
        t = np.array([-n[1], n[0]])
        angle = math.acos(min(1.0, abs(float(t @ e))))
        out.append(FamilyTheory(component=k, q=q, spacing=2 * math.pi / qn, normal=n,
                                direction=t, burgers=spacing * e, angle=angle,
                                character=character(angle),
                                glide=-float(g_t @ e_s) / qn))
    return tuple(out)


# ----------------------------------------------------------------- geometry
def _wrap(phase):
    """Phases into (-pi, pi]."""
    return phase - 2 * math.pi * np.round(phase / (2 * math.pi))


def _layer_from_positions(name, X, spacing, theta, cell):
    """A :class:`Layer` whose sites are the given reference positions, in their order.

    The integer lattice coordinates are recovered relative to site 0; a periodic
    layer gets its cell matrix from the physical cell vectors.
    """
    X = np.asarray(X, dtype=float)
    R = rotation(theta)
    f = ((X - X[0]) @ R) / spacing
    m = np.rint(f).astype(np.int64)
    # positions are a few float products of O(1) numbers: off-lattice by ~1e-12
    if not np.max(np.abs(f - m), initial=0.0) <= 1e-6:
        raise ValueError(f"{name}: the stored positions are not a square lattice of "
                         f"spacing {spacing!r} m at theta = {theta!r} rad")
    if cell is not None:
        Sf = (R.T @ np.asarray(cell, dtype=float)) / spacing
        S = np.rint(Sf).astype(np.int64)
        if not np.max(np.abs(Sf - S)) <= 1e-6:
            raise ValueError(f"{name}: the cell vectors are not lattice vectors")
        L, D, _ = smith_normal_form(S.tolist())
        L = np.asarray(L, dtype=np.int64)
        shape = (int(D[0][0]), int(D[1][1]))
        grid = (m @ L.T) % np.array(shape)
        return Layer(spacing=float(spacing), theta=float(theta), origin=X[0].copy(),
                     indices=m, grid_shape=shape, grid_index=grid, cell_matrix=S,
                     grid_matrix=L)
    lo = m.min(axis=0)
    shape = tuple(int(x) for x in m.max(axis=0) - lo + 1)
    return Layer(spacing=float(spacing), theta=float(theta), origin=X[0].copy(),
                 indices=m, grid_shape=shape, grid_index=m - lo, grid_origin=lo)


@dataclass(frozen=True)
class _Source:
    """What the analysis needs of a result: geometry and snapshots."""

    top: Layer
    bottom: Layer
    direction: np.ndarray
    radius: float
    theta: float
    lam: float
    periodic: bool
    index: np.ndarray        # (S,) increments of the snapshots
    drive: np.ndarray        # (S,) m
    snapshots: list          # [{"u", "v", "relative_shear"}]


def _from_fields(fields) -> _Source:
    if len(fields.get("snapshot_index", ())) == 0:
        raise ValueError("source: no snapshots stored (fields.npz is empty); expected a "
                         "run with snapshots ([output] snapshot_every)")
    periodic = bool(fields["periodic"])
    cell = np.asarray(fields["cell"], dtype=float) if periodic else None
    theta = float(fields["theta"])
    top = _layer_from_positions("top_positions", fields["top_positions"],
                                float(fields["top_spacing"]), theta, cell)
    bottom = _layer_from_positions("bottom_positions", fields["bottom_positions"],
                                   float(fields["bottom_spacing"]), 0.0, cell)
    snaps = [{k: fields[k][s] for k in ("u", "v", "relative_shear")}
             for s in range(len(fields["snapshot_index"]))]
    return _Source(top=top, bottom=bottom, direction=np.asarray(fields["direction"], float),
                   radius=float(fields["radius"]), theta=theta, lam=float(fields["lam"]),
                   periodic=periodic,
                   index=np.asarray(fields["snapshot_index"], dtype=np.int64),
                   drive=np.asarray(fields["snapshot_drive"], dtype=float), snapshots=snaps)


def _source(source, interface=None) -> _Source:
    """Normalise an OUTDIR, a load_run result or a SlideResult (+ interface)."""
    if isinstance(source, _Source):
        return source
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not (path / "fields.npz").is_file():
            raise ValueError(f"source: {str(path)!r} holds no fields.npz; expected a run's "
                             "output folder with snapshots")
        return _from_fields(fio.read_fields(path / "fields.npz"))
    fields = getattr(source, "fields", None)
    if fields:                                   # a load_run result
        return _from_fields(fields)
    snaps = getattr(source, "snapshots", None)
    if snaps is None:
        raise ValueError(f"source: got {type(source).__name__}; expected an output "
                         "folder, a load_run result or a SlideResult with snapshots")
    if not snaps:
        raise ValueError("source: the slide result holds no snapshots")
    if interface is None or not hasattr(interface, "top"):
        raise ValueError("interface: got None; a SlideResult does not carry its "
                         "geometry, expected the Interface it was slid on")
    drive = np.asarray(source.drive, dtype=float)
    index = np.array(sorted(snaps), dtype=np.int64)
    if index[-1] >= len(drive):
        raise ValueError(f"source: snapshot increment {index[-1]} beyond the "
                         f"{len(drive)} recorded drive values")
    return _Source(top=interface.top, bottom=interface.bottom,
                   direction=np.asarray(interface.direction, float),
                   radius=float(interface.radius), theta=float(interface.theta),
                   lam=float(interface.lam), periodic=bool(interface.is_periodic),
                   index=index, drive=drive[index], snapshots=[snaps[int(k)] for k in index])


def _area(src: _Source, n_plaquettes: int) -> float:
    """Area searched for lines, m^2: the cell, or the plaquettes of an open patch."""
    if src.periodic:
        return float(abs(np.linalg.det(src.top.cell_vectors)))
    return n_plaquettes * src.top.spacing ** 2


# -------------------------------------------------------------- disregistry
def disregistry(x_top, x_bottom, bottom: Layer):
    """Reduced disregistry of each top pillar against the (displaced) bottom lattice.

    Parameters
    ----------
    x_top : ndarray, shape (N, 2)
        Current top pillar positions ``X + Y e_s + u``, m.
    x_bottom : ndarray, shape (M, 2)
        Current bottom pillar positions ``X + v``, m (row j is site j of ``bottom``).
    bottom : Layer
        The bottom lattice.

    Returns
    -------
    ndarray, shape (N, 2)
        Fractional disregistry in [0, 1) along the bottom lattice axes (multiply
        by a_b for metres); NaN for top pillars outside an open bottom patch.
        (0.5, 0.5) is the interdigitated registry (module docstring).
    """
    return _disregistry(x_top, x_bottom, bottom)[0]


def _disregistry(x_top, x_bottom, bottom: Layer):
    """(:func:`disregistry`, v_loc (N, 2) m: the interpolated bottom displacement)."""
    x_top = np.asarray(x_top, dtype=float)
    v = np.asarray(bottom.minimum_image(np.asarray(x_bottom, float) - bottom.positions))
    vbar = v.mean(axis=0)
    f = bottom.to_lattice(x_top - vbar)
    m0 = np.floor(f).astype(np.int64)
    t = f - m0
    v_loc = np.zeros_like(x_top)
    wsum = np.zeros(len(x_top))
    for c1 in (0, 1):
        for c2 in (0, 1):
            site = bottom.site_index(m0 + np.array([c1, c2]))
            w = (t[:, 0] if c1 else 1 - t[:, 0]) * (t[:, 1] if c2 else 1 - t[:, 1])
            w = np.where(site >= 0, w, 0.0)
            v_loc += w[:, None] * v[np.maximum(site, 0)]
            wsum += w
    with np.errstate(invalid="ignore", divide="ignore"):
        v_loc = np.where(wsum[:, None] > 0, v_loc / wsum[:, None], np.nan)
    g = bottom.to_lattice(x_top - v_loc)
    return g - np.floor(g), v_loc


def core_phase(phi, *, bins: int = 720) -> tuple:
    """Where the lines are: the centre of the least populated half of the phase circle.

    The disregistry of a localised array lingers at its far-field registry and
    passes quickly through the core, so the core is the half circle of phases
    (the central half of the Burgers vector, b/4 either side of the line) that
    the fewest pillars hold.

    Parameters
    ----------
    phi : ndarray, shape (N,)
        Phases of one component, rad, in [0, 2 pi).
    bins : int, keyword-only
        Resolution of the search (even).

    Returns
    -------
    cut : float
        Phase at the lines, rad: the centre of that half circle, or 0 (a top
        pillar on a row of bottom pillars) when no half circle holds less than
        :data:`UNIFORM_TOL` below the one centred at 0 (no measurable
        localisation, e.g. a rigid substrate).
    fraction : float
        Fraction of the pillars in the half circle about ``cut`` (1/2 for a
        uniform disregistry).
    """
    phi = np.asarray(phi, dtype=float)
    if not phi.size:
        return 0.0, math.nan
    h, _ = np.histogram(np.mod(phi, 2 * math.pi), bins=bins, range=(0, 2 * math.pi))
    half = bins // 2
    c = np.concatenate([[0], np.cumsum(np.concatenate([h, h]))])
    # window of half the circle starting at bin b: bins b .. b + half - 1
    win = (c[half:half + bins] - c[:bins]) / phi.size
    start = int(np.argmin(win))
    at_zero = float(win[(bins - half // 2) % bins])          # centred at phase 0
    if at_zero - float(win[start]) < UNIFORM_TOL:
        return 0.0, at_zero
    cut = (start + half / 2) * 2 * math.pi / bins
    return float(np.mod(cut, 2 * math.pi)), float(win[start])


def _positions(src: _Source, s: int):
    snap = src.snapshots[s]
    x_top = src.top.positions + src.drive[s] * src.direction + np.asarray(snap["u"], float)
    x_bot = src.bottom.positions + np.asarray(snap["v"], float)
    return x_top, x_bot


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class Family:
    """One family of parallel dislocation lines.

    Attributes
    ----------
    component : int
        Bottom lattice axis of the Burgers vector (0: x, 1: y).
    direction : ndarray, shape (2,)
        Unit line sense t (mean of the segments).
    normal : ndarray, shape (2,)
        ``t x z``: the side towards which the unwrapped disregistry grows.
    burgers : ndarray, shape (2,)
        Burgers vector from the circuits (mean over the segments), m.
    angle : float
        Angle between line and Burgers vector, rad, in [0, pi/2].
    character : str
        "screw", "edge" or "mixed" (:func:`character`).
    spacing : float
        Mean line spacing from the line length, m.
    spacing_fourier : float
        ``2 pi / |q|`` of the Fourier peak of the disregistry phase, m: the
        dominant period of the pattern (a harmonic for strongly wavy lines,
        module docstring).
    core_width : float
        Core width (module docstring), m; ``spacing / 2`` without localisation.
    core_fraction : float
        Fraction of the top pillars inside the core band (``core_width / spacing``).
    core_phase : float
        Phase of the disregistry at the lines (the cut, :func:`core_phase`), rad.
    direction_spread : float
        Length-weighted rms angle of the segments about ``direction``, rad.
    facets : tuple of (float, float)
        Direction clusters of the segments (:func:`_cluster_directions`): the angle
        of each (rad, from +x) and its fraction of the line length; one facet for
        straight lines, two or more for zigzag ones.
    segments : ndarray, shape (S, 2, 2)
        The line segments (start, end), m, at current positions (periodic cells:
        each segment drawn where its plaquette lies, not reduced into the cell).
    theory : FamilyTheory or None
        Frank-Bilby prediction for this component at the result's (theta, lam).
    glide : float or None
        Motion of the lines along ``normal`` per unit drive over the snapshots up
        to this one (m/m); None with a single snapshot.
    """

    component: int
    direction: np.ndarray
    normal: np.ndarray
    burgers: np.ndarray
    angle: float
    character: str
    spacing: float
    spacing_fourier: float
    core_width: float
    core_fraction: float
    core_phase: float
    direction_spread: float
    facets: tuple
    segments: np.ndarray = field(repr=False)
    theory: FamilyTheory | None = None
    glide: float | None = None

    @property
    def spacing_ratio(self) -> float:
        """Measured / Frank-Bilby spacing (NaN without a theory)."""
        return self.spacing / self.theory.spacing if self.theory else math.nan

    @property
    def glide_ratio(self) -> float:
        """Measured / Frank-Bilby glide per unit drive (NaN when either is missing)."""
        if self.theory is None or self.glide is None or self.theory.glide == 0:
            return math.nan
        return self.glide / self.theory.glide

    def to_dict(self) -> dict:
        """JSON-able summary (segments left out)."""
        th = self.theory
        return {
            "component": self.component, "direction": self.direction.tolist(),
            "normal": self.normal.tolist(), "burgers_m": self.burgers.tolist(),
            "burgers_length_m": float(np.hypot(*self.burgers)),
            "angle_deg": math.degrees(self.angle), "character": self.character,
            "spacing_m": self.spacing, "spacing_fourier_m": self.spacing_fourier,
            "core_width_m": self.core_width, "core_fraction": self.core_fraction,
            "core_phase_rad": self.core_phase,
            "direction_spread_deg": math.degrees(self.direction_spread),
            "facets": [{"angle_deg": math.degrees(a), "length_fraction": w}
                       for a, w in self.facets],
            "n_segments": int(len(self.segments)), "glide": self.glide,
            "theory": None if th is None else {
                "spacing_m": th.spacing, "direction": th.direction.tolist(),
                "burgers_m": th.burgers.tolist(), "angle_deg": math.degrees(th.angle),
                "character": th.character, "glide": th.glide},
            "spacing_ratio": self.spacing_ratio, "glide_ratio": self.glide_ratio,
        }


@dataclass(frozen=True)
class Dislocations:
    """The dislocation array of one snapshot (:func:`dislocations`).

    Attributes
    ----------
    families : tuple of Family
    increment : int
        Increment of the snapshot.
    drive : float
        Y, m.
    theta, lam : float
        Realised misorientation (rad) and mismatch of the interface.
    spacing : float
        Bottom lattice spacing a_b, m.
    theory : tuple of FamilyTheory
        :func:`frank_bilby` at (theta, lam).
    positions : ndarray, shape (N, 2)
        Current top pillar positions, m.
    disregistry : ndarray, shape (N, 2)
        Reduced disregistry, m, in [0, a_b)^2 (NaN off an open bottom patch).
    flag : ndarray of int, shape (N,)
        Bit k set when the pillar is inside a core band of component k.
    singularities : int
        Plaquettes with an odd number of crossings (line ends, nodes).
    periodic : bool
    cell : ndarray, shape (2, 2), or None
        Cell vectors (columns), m.
    """

    families: tuple
    increment: int
    drive: float
    theta: float
    lam: float
    spacing: float
    theory: tuple
    positions: np.ndarray = field(repr=False)
    disregistry: np.ndarray = field(repr=False)
    flag: np.ndarray = field(repr=False)
    singularities: int = 0
    periodic: bool = True
    cell: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """JSON-able summary (``dislocations.json``)."""
        return {
            "increment": self.increment, "drive_m": self.drive,
            "theta_deg": math.degrees(self.theta), "lam": self.lam,
            "bottom_spacing_m": self.spacing, "periodic": self.periodic,
            "n_families": len(self.families), "singularities": self.singularities,
            "families": [f.to_dict() for f in self.families],
            "theory": [{"component": t.component, "spacing_m": t.spacing,
                        "direction": t.direction.tolist(),
                        "angle_deg": math.degrees(t.angle), "character": t.character,
                        "glide": t.glide} for t in self.theory],
            "units": {"lengths": "m", "angles": "deg", "glide": "m per m of drive"},
        }


# ---------------------------------------------------------------- detection
def _bonds(top: Layer):
    """Neighbour site of every site along each top axis, shape (N, 2); -1 if none."""
    m = top.indices
    return np.stack([top.site_index(m + np.array([1, 0])),
                     top.site_index(m + np.array([0, 1]))], axis=1)


def _bond_increments(x_top, v_loc, src: _Source, nb, valid, k):
    """Per top axis: (ok, j, l, w) of every bond i -> j = nb[i, axis].

    ``w = 2 pi [(l - (v_j - v_i)) / a_b - E]_k`` is the phase increment of
    component k along the bond, taken from the positions (``l`` the current bond
    vector (N, 2) m, ``v`` the interpolated bottom displacements, ``E`` the bottom
    lattice step that the bond makes in registry); ``ok`` marks existing bonds
    between valid pillars (w = 0 elsewhere).
    """
    top, bottom = src.top, src.bottom
    a_b = bottom.spacing
    Rb = bottom.rotation
    out = []
    for ax in range(2):
        j = nb[:, ax]
        ok = (j >= 0) & valid & valid[np.maximum(j, 0)]
        jj = np.maximum(j, 0)
        ref = top.spacing * (top.rotation @ np.eye(2)[ax])
        E = np.rint((ref @ Rb) / a_b)
        lv = np.asarray(top.minimum_image(x_top[jj] - x_top))
        dv = np.where(ok[:, None], v_loc[jj] - v_loc, 0.0)
        w = 2 * math.pi * ((((lv - dv) @ Rb) / a_b)[:, k] - E[k])
        out.append((ok, jj, np.where(ok[:, None], lv, 0.0), np.where(ok, w, 0.0)))
    return out


def _fundamental(increments):
    """Mean phase gradient q (lab frame, rad/m) of one component from its bond increments.

    The sums of the increments along each top axis over the sums of the bond
    vectors: ``q . sum(l_ax) = sum(w_ax)``.  On a periodic cell both sums close
    (u and v cancel), so q is the winding of the phase around the cell, the
    fundamental wavevector of the array whatever its relaxation (the lines may
    narrow, their number per cell cannot change); on an open patch it is the
    mean gradient.  The glide is read at this q (:func:`_glide_series`).
    """
    L = np.array([lv.sum(axis=0) for _, _, lv, _ in increments])
    W = np.array([w.sum() for _, _, _, w in increments])
    if not abs(np.linalg.det(L)) > 0:
        return np.zeros(2)
    return np.linalg.solve(L, W)


def _crossings(phi, increments):
    """Per bond (site, axis): slip s, interpolation t, bond vector l, sign of w.

    The phase increment along a bond is taken from the positions, not from the
    reduced phases (:func:`_bond_increments`), so a bond across which the
    disregistry changes by more than half a spacing (a narrow core) is still read
    right.  The slip is the number of times the phase passes the cut: the closure
    failure of the Burgers circuit along the bond (counted from both ends' reduced
    phases, ``rint((phi_i + w - phi_j) / 2 pi)``).
    """
    n = len(phi)
    s = np.zeros((n, 2), dtype=np.int64)
    t = np.zeros((n, 2))
    ell = np.zeros((n, 2, 2))
    sgn = np.zeros((n, 2))
    for ax, (ok, jj, lv, w) in enumerate(increments):
        # passes of the cut, counted from both ends' own reduced phases (so that a
        # pillar exactly on the cut is on one side of it, once)
        slip = np.where(ok, np.rint((phi + w - phi[jj]) / (2 * math.pi)), 0).astype(np.int64)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.where(w > 0, (2 * math.pi - phi) / w, -phi / w)
        s[:, ax] = slip
        t[:, ax] = np.clip(np.nan_to_num(frac), 0.0, 1.0)
        ell[:, ax] = lv
        sgn[:, ax] = np.sign(w)
    return s, t, ell, sgn


def _segments(s, t, ell, sgn, nb, x_top, a_b, k, valid=None):
    """Line segments of component k from the crossed bonds of every plaquette.

    Returns ``(start (S, 2), vector (S, 2), burgers (S, 2), grad (S, 2))``, the
    number of plaquettes with an odd number of crossings and the number of
    plaquettes searched.
    """
    k1, k2 = nb[:, 0], nb[:, 1]
    good = (k1 >= 0) & (k2 >= 0)
    sites = np.flatnonzero(good)
    k1, k2 = k1[sites], k2[sites]
    k12 = nb[k1, 1]
    keep = k12 >= 0
    sites, k1, k2 = sites[keep], k1[keep], k2[keep]
    if valid is not None:           # every corner must carry a disregistry
        keep = valid[sites] & valid[k1] & valid[k2] & valid[nb[k1, 1]]
        sites, k1, k2 = sites[keep], k1[keep], k2[keep]
    n_plaq = int(sites.size)
    # the four bonds: (site, axis) and where the bond starts relative to the site
    bond_site = np.stack([sites, k1, k2, sites], axis=1)
    bond_axis = np.array([0, 1, 0, 1])
    l1, l2 = ell[sites, 0], ell[sites, 1]
    start = np.stack([np.zeros_like(l1), l1, l2, np.zeros_like(l1)], axis=1)
    slip = s[bond_site, bond_axis]                       # (P, 4)
    crossed = slip != 0
    lvec = ell[bond_site, bond_axis]                     # (P, 4, 2)
    pts = start + t[bond_site, bond_axis][..., None] * lvec
    wsign = sgn[bond_site, bond_axis]
    grad = wsign[..., None] * lvec                       # towards growing phase
    count = crossed.sum(axis=1)
    e = np.eye(2)[k] * a_b
    out_a, out_v, out_b, out_g = [], [], [], []

    def emit(p, i, j):
        a = pts[p, i]
        v = pts[p, j] - a
        g = grad[p, i] + grad[p, j]
        out_a.append(x_top[sites[p]] + a)
        out_v.append(v)
        out_g.append(g)
        # b = s sign(w) a e_k: s passes of the cut, w > 0 along the normal n
        # along the phase gradient (the orientation below)
        bi = slip[p, i] * wsign[p, i]
        bj = slip[p, j] * wsign[p, j]
        out_b.append(0.5 * (bi + bj)[:, None] * e)

    two = np.flatnonzero(count == 2)
    if two.size:
        idx = np.argsort(~crossed[two], axis=1, kind="stable")[:, :2]
        emit(two, idx[:, 0], idx[:, 1])
    four = np.flatnonzero(count == 4)
    if four.size:
        def _d(i, j):
            return np.hypot(*(pts[four, j] - pts[four, i]).T)
        d01 = _d(0, 1) + _d(2, 3)
        d12 = _d(1, 2) + _d(3, 0)
        a = d01 <= d12
        for (i, j), sel in (((0, 1), a), ((2, 3), a), ((1, 2), ~a), ((3, 0), ~a)):
            p = four[sel]
            if p.size:
                emit(p, np.full(p.size, i), np.full(p.size, j))
    odd = np.flatnonzero(count % 2 == 1)
    if odd.size:
        centre = 0.5 * (l1[odd] + l2[odd])
        for i in range(4):
            p = odd[crossed[odd, i]]
            if p.size:
                a = pts[p, i]
                out_a.append(x_top[sites[p]] + a)
                out_v.append(centre[crossed[odd, i]] - a)
                out_g.append(grad[p, i])
                b = slip[p, i] * wsign[p, i]
                out_b.append(b[:, None] * e)
    if not out_a:
        z = np.zeros((0, 2))
        return z, z, z, z, int(odd.size), n_plaq
    A, V, B, G = (np.concatenate(x) for x in (out_a, out_v, out_b, out_g))
    # orient: t such that n = (t_y, -t_x) points along the phase gradient
    nrm = np.stack([V[:, 1], -V[:, 0]], axis=1)
    flip = np.einsum("ij,ij->i", nrm, G) < 0
    A = np.where(flip[:, None], A + V, A)
    V = np.where(flip[:, None], -V, V)
    return A, V, B, G, int(odd.size), n_plaq


def _cluster_directions(V):
    """Direction clusters of segments (as undirected lines): list of index arrays.

    Length-weighted histogram of the doubled angles (72 bins); the heaviest bin
    seeds a cluster of the segments within :data:`_CLUSTER_HALF_WIDTH` of its
    (three times refined) mean line direction; the rest is clustered again.
    Clusters below :data:`_MIN_FAMILY_FRACTION` of the total length are dropped.
    """
    length = np.hypot(V[:, 0], V[:, 1])
    ang2 = 2 * np.arctan2(V[:, 1], V[:, 0])
    left = np.flatnonzero(length > 0)
    total = float(length.sum())
    width = 2 * _CLUSTER_HALF_WIDTH
    clusters = []
    while left.size and total > 0:
        h, edges = np.histogram(_wrap(ang2[left]), bins=72, range=(-math.pi, math.pi),
                                weights=length[left])
        b = int(np.argmax(h))
        mean = 0.5 * (edges[b] + edges[b + 1])
        for _ in range(3):
            near = left[np.abs(_wrap(ang2[left] - mean)) <= width]
            if not near.size:
                break
            mean = math.atan2(np.sum(length[near] * np.sin(ang2[near])),
                              np.sum(length[near] * np.cos(ang2[near])))
        near = left[np.abs(_wrap(ang2[left] - mean)) <= width]
        if not near.size:
            break
        if length[near].sum() >= _MIN_FAMILY_FRACTION * total:
            clusters.append(near)
        left = np.setdiff1d(left, near, assume_unique=True)
        if length[left].sum() < _MIN_FAMILY_FRACTION * total:
            break
    return clusters


def _fourier(src: _Source, z):
    """Peak wavevector (lab frame, first Brillouin zone of the top lattice) of z."""
    top = src.top
    a_t = top.spacing
    Rt = top.rotation
    if top.is_periodic:
        F = np.fft.fft2(top.to_grid(z))
        k = top.grid_wavevectors(half=False)
        b = np.unravel_index(int(np.argmax(np.abs(F))), F.shape)
        q = Rt @ k[b]
    else:
        pad = 4
        shape = tuple(pad * n for n in top.grid_shape)
        F = np.fft.fft2(top.to_grid(z), s=shape)
        mag = np.abs(F)
        b = np.unravel_index(int(np.argmax(mag)), F.shape)
        frac = []
        for ax in range(2):            # parabolic refinement of the peak
            n = shape[ax]
            lo = list(b)
            hi = list(b)
            lo[ax] = (b[ax] - 1) % n
            hi[ax] = (b[ax] + 1) % n
            y0, y1, y2 = mag[tuple(lo)], mag[b], mag[tuple(hi)]
            den = y0 - 2 * y1 + y2
            dlt = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            j = b[ax] + dlt
            frac.append(((j + n / 2) % n - n / 2) / n)
        q = Rt @ (2 * math.pi / a_t * np.array(frac))
    # reduce into the first Brillouin zone of the top lattice
    m = np.rint((Rt.T @ q) * a_t / (2 * math.pi))
    return q - Rt @ (2 * math.pi / a_t * m)


def _phase_field(phi, valid):
    """``exp(i phi)`` minus its mean (the q = 0 term of a localised array), 0 off-patch."""
    z = np.where(valid, np.exp(1j * phi), 0.0)
    if valid.any():
        z = np.where(valid, z - z[valid].mean(), 0.0)
    return z


def _amplitude_phase(phi, x, q, valid):
    z = np.exp(1j * (phi[valid] - x[valid] @ q))
    return float(np.angle(z.sum()))


def _pick(src: _Source, increment) -> int:
    if increment is None or (isinstance(increment, (int, np.integer)) and increment < 0):
        k = -1 if increment is None else int(increment)
        if -k > len(src.index):
            raise ValueError(f"increment: got {increment!r}; only {len(src.index)} "
                             "snapshots are stored")
        return len(src.index) + k
    hit = np.flatnonzero(src.index == int(increment))
    if not hit.size:
        raise ValueError(f"increment: got {increment!r}; expected a stored snapshot "
                         f"({src.index.tolist()[:20]}) or a negative position")
    return int(hit[0])


def _phases(src: _Source, s: int, *, full: bool = False):
    x_top, x_bot = _positions(src, s)
    f, v_loc = _disregistry(x_top, x_bot, src.bottom)
    valid = np.all(np.isfinite(f), axis=1)
    phi = 2 * math.pi * np.where(valid[:, None], f, 0.0)
    if full:
        return x_top, phi, valid, f, np.where(valid[:, None], v_loc, 0.0)
    return x_top, phi, valid, f


def _family(k, A, V, B, area, q, cut, frac, theory, glide) -> Family:
    """Measure one family from its oriented segments (start A, vector V, Burgers B).

    One family per Burgers vector (the moire of two square lattices has one per
    bottom axis); the direction clusters of its segments are the facets of its
    lines (one for straight lines; zigzag lines have two or more).  ``area`` is
    the searched area (m^2), ``q`` the Fourier peak of the phase (rad/m), ``cut``
    and ``frac`` the core phase and band fraction (:func:`core_phase`).
    """
    qn = float(np.hypot(*q))
    length = np.hypot(V[:, 0], V[:, 1])
    total = float(length.sum())
    net = V.sum(axis=0)                      # segments are oriented: facets average
    tdir = net / max(float(np.hypot(*net)), 1e-300)
    proj = float(np.abs(V @ tdir).sum())
    spacing = area / proj if proj > 0 else math.inf
    dev = _wrap(np.arctan2(V[:, 1], V[:, 0]) - math.atan2(tdir[1], tdir[0]))
    spread = float(np.sqrt(np.sum(length * dev ** 2) / max(total, 1e-300)))
    burgers = (B * length[:, None]).sum(axis=0) / max(total, 1e-300)
    bn = float(np.hypot(*burgers))
    angle = math.acos(min(1.0, abs(float(tdir @ burgers)) / bn)) if bn else math.nan
    facets = []
    for members in _cluster_directions(V):
        fdir = V[members].sum(axis=0)
        facets.append((float(math.atan2(fdir[1], fdir[0])),
                       float(length[members].sum() / total)))
    return Family(
        component=k, direction=tdir, normal=np.array([tdir[1], -tdir[0]]),
        burgers=burgers, angle=angle, character=character(angle),
        spacing=spacing, spacing_fourier=2 * math.pi / qn if qn else math.inf,
        core_width=frac * spacing, core_fraction=frac, core_phase=cut,
        direction_spread=spread, facets=tuple(facets),
        segments=np.stack([A, A + V], axis=1), theory=theory, glide=glide)


def dislocations(source, increment: int = -1, *, interface=None,
                 glide: bool = True) -> Dislocations:
    """Find and measure the interfacial dislocations of one snapshot.

    Parameters
    ----------
    source : str, Path, RunResult or SlideResult
        An output folder with ``fields.npz``, a :func:`fftpillar.load_run`
        result, or a :class:`fftpillar.sliding.SlideResult` with snapshots (then
        ``interface`` is required).
    increment : int, optional
        Increment of the snapshot; negative values count snapshots from the end
        (default -1, the last).
    interface : Interface, keyword-only
        The geometry of a SlideResult.
    glide : bool, keyword-only
        Measure the glide over the earlier snapshots (default True; False leaves
        ``Family.glide`` None and reads only this snapshot).

    Returns
    -------
    Dislocations
        Families with direction, Burgers vector, character, spacing (two ways),
        core width, segments and the Frank-Bilby prediction beside them; the glide
        per unit drive over the snapshots up to this one.

    Raises
    ------
    ValueError
        When the source holds no snapshots or the increment is not stored.
    """
    src = _source(source, interface)
    s = _pick(src, increment)
    a_b = src.bottom.spacing
    x_top, phi, valid, f, v_loc = _phases(src, s, full=True)
    nb = _bonds(src.top)
    theory = frank_bilby(src.theta, src.lam, a_b, direction=src.direction)
    flag = np.zeros(len(phi), dtype=np.int64)
    families, n_odd = [], 0
    glides = _glides(src, s) if glide else {}
    for k in range(2):
        cut, frac = core_phase(phi[valid, k])
        shifted = np.mod(phi[:, k] - cut, 2 * math.pi)
        near = np.abs(_wrap(shifted)) < math.pi / 2
        flag |= np.where(valid & near, 1 << k, 0)
        inc = _bond_increments(x_top, v_loc, src, nb, valid, k)
        st, tt, ell, sgn = _crossings(shifted, inc)
        A, V, B, G, odd, n_plaq = _segments(st, tt, ell, sgn, nb, x_top, a_b, k, valid)
        # lines are found inside plaquettes: an open patch's area is theirs
        area = _area(src, n_plaq)
        n_odd += odd
        if not len(V):
            continue
        q = _fourier(src, _phase_field(phi[:, k], valid))
        th = next((t for t in theory if t.component == k), None)
        families.append(_family(k, A, V, B, area, q, cut, frac, th, glides.get(k)))
    return Dislocations(families=tuple(families), increment=int(src.index[s]),
                        drive=float(src.drive[s]), theta=src.theta, lam=src.lam,
                        spacing=a_b, theory=theory, positions=x_top,
                        disregistry=np.where(valid[:, None], f * a_b, np.nan), flag=flag,
                        singularities=n_odd, periodic=src.periodic,
                        cell=src.top.cell_vectors if src.periodic else None)


# -------------------------------------------------------------------- glide
@dataclass(frozen=True)
class Glide:
    """Motion of the dislocation lines over the snapshots of a slide (:func:`track`).

    Attributes
    ----------
    increment, drive : ndarray, shape (S,)
        Snapshot increments and drive values Y, m.
    shift : ndarray, shape (2, S)
        Position of the lines of component k along their normal, relative to the
        first snapshot, m (unwrapped between consecutive snapshots).
    normal : ndarray, shape (2, 2)
        Normal ``q / |q|`` of each component (rows), lab frame, with ``q`` the
        fundamental wavevector (mean phase gradient, :func:`_fundamental`).
    velocity : ndarray, shape (2,)
        Least-squares slope of ``shift`` against ``drive`` (m/m); NaN with one
        snapshot or when the component has no lines.
    theory : tuple of FamilyTheory
    """

    increment: np.ndarray
    drive: np.ndarray
    shift: np.ndarray
    normal: np.ndarray
    velocity: np.ndarray
    theory: tuple

    def to_dict(self) -> dict:
        """JSON-able summary."""
        return {"increment": self.increment.tolist(), "drive_m": self.drive.tolist(),
                "shift_m": self.shift.tolist(), "normal": self.normal.tolist(),
                "velocity": self.velocity.tolist(),
                "theory_velocity": [t.glide for t in self.theory]}


def _glide_series(src: _Source, upto: int):
    """(shift (2, S), normal (2, 2)) for snapshots 0..upto."""
    S = upto + 1
    shift = np.full((2, S), np.nan)
    normal = np.full((2, 2), np.nan)
    x_top, phi, valid, _, v_loc = _phases(src, upto, full=True)
    nb = _bonds(src.top)
    qs = []
    for k in range(2):
        q = _fundamental(_bond_increments(x_top, v_loc, src, nb, valid, k))
        qs.append(q)
        qn = float(np.hypot(*q))
        if qn > 0:
            normal[k] = q / qn
    phases = np.zeros((2, S))
    for s in range(S):
        x, ph, ok, _ = (x_top, phi, valid, None) if s == upto else _phases(src, s)
        for k in range(2):
            phases[k, s] = _amplitude_phase(ph[:, k], x, qs[k], ok)
    for k in range(2):
        qn = float(np.hypot(*qs[k]))
        if qn > 0:
            shift[k] = -np.unwrap(phases[k]) / qn
            shift[k] -= shift[k, 0]
    return shift, normal


def _slope(x, y):
    if len(x) < 2 or not np.all(np.isfinite(y)) or np.ptp(x) == 0:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


def _glides(src: _Source, s: int) -> dict:
    if s < 1:
        return {}
    shift, _ = _glide_series(src, s)
    out = {}
    for k in range(2):
        v = _slope(src.drive[: s + 1], shift[k])
        if math.isfinite(v):
            out[k] = v
    return out


def track(source, *, interface=None) -> Glide:
    """Glide of the dislocation lines over all snapshots of a slide.

    Parameters
    ----------
    source : str, Path, RunResult or SlideResult
        As for :func:`dislocations` (``interface`` with a SlideResult).

    Returns
    -------
    Glide
        Line positions along each family's normal vs the drive and their slope,
        the glide velocity per unit drive, beside the Frank-Bilby value.
    """
    src = _source(source, interface)
    last = len(src.index) - 1
    shift, normal = _glide_series(src, last)
    vel = np.array([_slope(src.drive, shift[k]) for k in range(2)])
    return Glide(increment=src.index.copy(), drive=src.drive.copy(), shift=shift,
                 normal=normal, velocity=vel,
                 theory=frank_bilby(src.theta, src.lam, src.bottom.spacing,
                                    direction=src.direction))


def write_dislocations(outdir, *, increment: int = -1,
                       result: Dislocations | None = None) -> Path:
    """``dislocations.json`` of an output folder (``fftpillar dislocations OUTDIR``).

    The JSON holds :meth:`Dislocations.to_dict` of the chosen snapshot and, with
    several snapshots, the glide series (:meth:`Glide.to_dict`).  The figure
    ``dislocations.png`` is :func:`fftpillar.plot.plot_dislocations`.  ``result``,
    if given, is :func:`dislocations` of that snapshot, computed already (the
    command passes the same one to the figure).

    Returns
    -------
    Path
        The file written.
    """
    outdir = Path(outdir)
    src = _source(outdir)
    doc = (dislocations(src, increment) if result is None else result).to_dict()
    if len(src.index) > 1:
        doc["glide"] = track(src).to_dict()
    path = outdir / "dislocations.json"
    fio.write_json(path, doc)
    return path


class _CallableModule(type(math)):
    """This module's type: ``fftpillar.dislocations(...)`` is :func:`dislocations`."""

    def __call__(self, source, increment: int = -1, **options) -> Dislocations:
        return dislocations(source, increment, **options)


import sys as _sys  # noqa: E402

_sys.modules[__name__].__class__ = _CallableModule
