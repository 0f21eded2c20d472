"""Figures of results: shear-stress curves, moire maps, animations, sweep plots.

The only module of fftpillar that imports matplotlib.  It reads results from an
output folder (``curve.csv``, ``fields.npz``, ``summary.json``; see
:mod:`fftpillar.io`) and never runs the model.  Figures are drawn on
:class:`matplotlib.figure.Figure` objects with the Agg canvas, so no pyplot
state and no global backend switch are involved.

Moire maps (:ref:`model-observables`): the top pillars at their current positions
``X + Y e_s + u``, coloured by the relative shear displacement to their
interacting partner (``relative_shear``, 0 when there is none): black is the
largest displacement along e_s, lighter red less.  Bottom pillars are drawn in
light grey underneath; periodic runs are shown reduced into one supercell.
Maps are rasterised with numpy (each pillar stamps a
disc of pixels into an image shown with ``imshow``), which stays fast at 10^6
pillars: the pixel size is chosen so that the image has about
:data:`TARGET_PIXELS` pixels along its long side, but at least
:data:`MIN_PIXELS_PER_SPACING` per lattice spacing (a pillar is a disc, not a
dot); the figure's dpi then grows with the lattice so that every image pixel is
at least one pixel of the file (up to :data:`MAX_MAP_DPI`, beyond which the image
is averaged, not subsampled): maps at experiment scale (7e4 pillars) are not
aliased.  Each map names θ and Y in its title and explains the grey bottom
pillars in a legend.
"""

from __future__ import annotations

import csv
import math
import zipfile
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.figure import Figure

from . import io as fio

__all__ = ["MOIRE_CMAP", "TARGET_PIXELS", "MIN_PIXELS_PER_SPACING", "MAX_MAP_DPI",
           "map_dpi", "rasterize", "plot_curve", "plot_moire",
           "plot_pair_tables", "animate_moire", "plot_run", "plot_sweep", "plot_fit",
           "EXPERIMENT_LOAD_RANGE", "plot_dislocations", "draw_dislocations"]

#: Light red (small relative shear) -> red -> black (largest), as in the paper.
MOIRE_CMAP = LinearSegmentedColormap.from_list(
    "fftpillar_moire", ["#fde0dd", "#fb6a4a", "#cb181d", "#67000d", "#000000"]
).with_extremes(bad="white")
#: Pixels along the long side of a moire map (at most; at least one per pillar).
TARGET_PIXELS = 900
#: Fewest image pixels per top lattice spacing (and never a pixel larger than R: a
#: pillar is a disc of radius >= 1 pixel).
MIN_PIXELS_PER_SPACING = 4
#: Most image pixels along a map's long side (memory: the RGBA image is 32 bytes a
#: pixel), whatever the fewest per spacing asks for.
MAX_IMAGE_PIXELS = 4000
#: Largest dpi a moire map is saved at (its image pixels are averaged beyond it).
MAX_MAP_DPI = 600
#: Fraction of the figure width (height) the map's axes take, about, for the dpi.
_AXES_FRACTION = (0.72, 0.82)
_BOTTOM_VALUE = -1.0  # marks bottom pillars in the raster
_BOTTOM_RGBA = (0.85, 0.85, 0.85, 1.0)


def _new_figure(width=6.4, height=4.8):
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def _length_unit(span: float):
    """(scale, label) for lengths of typical size ``span`` m."""
    return (1e3, "mm") if span >= 5e-3 else (1e6, "µm")


# --------------------------------------------------------------- rasterising
def rasterize(points, values, *, pixel: float, radius: float, extent, image=None):
    """Stamp discs of ``values`` at ``points`` into a pixel image.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Disc centres, m (rows with a non-finite coordinate are skipped).
    values : ndarray, shape (N,)
        Value of each disc.
    pixel : float
        Pixel size, m.
    radius : float
        Disc radius, m (at least the centre pixel is set).
    extent : tuple of float
        (x_min, x_max, y_min, y_max) of the image, m.
    image : ndarray, optional
        Image to draw into (default a new one filled with NaN).

    Returns
    -------
    ndarray, shape (ny, nx)
        ``image[iy, ix]``, row 0 at y_min (use ``origin="lower"``).
    """
    x0, x1, y0, y1 = extent
    nx = max(1, int(math.ceil((x1 - x0) / pixel)))
    ny = max(1, int(math.ceil((y1 - y0) / pixel)))
    if image is None:
        image = np.full((ny, nx), np.nan)
    r_px = radius / pixel
    n = int(math.floor(r_px))
    d = np.arange(-n, n + 1)
    dx, dy = np.meshgrid(d, d)
    keep = dx**2 + dy**2 <= max(r_px, 0.5) ** 2
    dx, dy = dx[keep], dy[keep]
    pts = np.asarray(points, dtype=float)
    values = np.broadcast_to(np.asarray(values, dtype=float), pts.shape[:1])
    finite = np.isfinite(pts).all(axis=1)      # a non-finite centre is not drawn
    pts, values = pts[finite], values[finite]
    ix = np.floor((pts[:, 0] - x0) / pixel).astype(np.int64)[:, None] + dx[None, :]
    iy = np.floor((pts[:, 1] - y0) / pixel).astype(np.int64)[:, None] + dy[None, :]
    vals = np.broadcast_to(values[:, None], ix.shape)
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    image[iy[inside], ix[inside]] = vals[inside]
    return image


# What a damaged or foreign output file raises when it is read or used: each is
# reported as one ValueError that names the file (issue 23: tracebacks before).
_DAMAGE = (zipfile.BadZipFile, EOFError, KeyError, IndexError, AttributeError, TypeError,
           ValueError)
_MOIRE_KEYS = ("direction", "top_positions", "bottom_positions", "radius", "cell",
               "periodic", "snapshot_index", "snapshot_drive", "u", "v",
               "relative_shear", "top_spacing")


def _damaged(path, exc) -> ValueError:
    return ValueError(_damage_message(path, exc))


def _damage_message(path, exc) -> str:
    """One line naming a damaged output file, and how to rebuild it."""
    what = " ".join(str(exc).split()) or type(exc).__name__
    what = what.removeprefix(f"{path}: ")
    return (f"{path}: damaged or not written by fftpillar ({what}); fftpillar run "
            f"--resume {Path(path).parent} rewrites it from the run's checkpoint")


def _read_curve(path):
    try:
        return fio.read_curve(path)
    except OSError:
        raise
    except _DAMAGE as exc:
        raise _damaged(path, exc) from None


def _read_fields(path):
    try:
        fields = fio.read_fields(path)
        missing = [k for k in _MOIRE_KEYS if k not in fields]
        if missing:
            raise KeyError(f"no {', '.join(missing)}")
        return fields
    except OSError:
        raise
    except _DAMAGE as exc:
        raise _damaged(path, exc) from None


def _frames(fields, path):
    try:
        return _moire_frames(fields)
    except _DAMAGE as exc:
        raise _damaged(path, exc) from None


def _into_cell(x, cell):
    """Reduce points (N, 2) into the parallelogram of the cell vectors (columns)."""
    frac = x @ np.linalg.inv(cell).T
    return x - np.floor(frac) @ cell.T


def _moire_frames(fields):
    """Positions, values and a common extent/pixel for all snapshots."""
    e_s = fields["direction"]
    top, bot = fields["top_positions"], fields["bottom_positions"]
    radius = float(fields["radius"])
    cell = fields["cell"]
    wrap = bool(fields["periodic"]) and np.all(np.isfinite(cell))
    frames = []
    for k, idx in enumerate(fields["snapshot_index"]):
        y = float(fields["snapshot_drive"][k])
        x_top = top + y * e_s + fields["u"][k]
        x_bot = bot + fields["v"][k]
        if wrap:  # periodic: show both lattices reduced into one supercell
            x_top, x_bot = _into_cell(x_top, cell), _into_cell(x_bot, cell)
        frames.append((int(idx), y, x_top, x_bot, fields["relative_shear"][k]))
    allpts = np.concatenate([np.concatenate([f[2] for f in frames]),
                             np.concatenate([f[3] for f in frames])])
    allpts = allpts[np.isfinite(allpts).all(axis=1)]   # a run stopped on a NaN
    if len(allpts) == 0:
        raise ValueError("no finite pillar position in any snapshot")
    lo, hi = allpts.min(axis=0) - radius, allpts.max(axis=0) + radius
    span = float(np.max(hi - lo))
    a_t = float(fields["top_spacing"])
    fewest = max(MIN_PIXELS_PER_SPACING, math.ceil(a_t / radius))   # pixel <= R
    spacings = max(span / a_t, 1.0)
    per_spacing = int(np.clip(round(TARGET_PIXELS / spacings), fewest, max(24, fewest)))
    per_spacing = max(1, min(per_spacing, int(MAX_IMAGE_PIXELS / spacings)))
    pixel = a_t / per_spacing
    extent = (float(lo[0]), float(lo[0] + math.ceil((hi[0] - lo[0]) / pixel) * pixel),
              float(lo[1]), float(lo[1] + math.ceil((hi[1] - lo[1]) / pixel) * pixel))
    vmax = max(float(np.max(fields["relative_shear"], initial=0.0)), 1e-300)
    return frames, extent, pixel, radius, vmax


def map_dpi(extent, pixel: float, dpi: int, size=(6.4, 5.4)) -> int:
    """The dpi to save a moire map at: at least ``dpi``, and enough that each image
    pixel is a pixel of the file (its axes take about :data:`_AXES_FRACTION` of
    the figure ``size``, inches), at most :data:`MAX_MAP_DPI`."""
    nx = math.ceil((extent[1] - extent[0]) / pixel)
    ny = math.ceil((extent[3] - extent[2]) / pixel)
    need = max(nx / (size[0] * _AXES_FRACTION[0]), ny / (size[1] * _AXES_FRACTION[1]))
    return int(min(max(int(dpi), math.ceil(need)), max(MAX_MAP_DPI, int(dpi))))


def _draw_moire(fig, frame, extent, pixel, radius, vmax, unit, *, theta=None,
                file_dpi=None):
    idx, y, x_top, x_bot, rel = frame
    img = rasterize(x_bot, np.full(len(x_bot), _BOTTOM_VALUE), pixel=pixel,
                    radius=radius, extent=extent)
    img = rasterize(x_top, rel, pixel=pixel, radius=radius, extent=extent, image=img)
    scale, label = unit
    rgba = MOIRE_CMAP(np.clip(np.nan_to_num(img, nan=0.0) / vmax, 0.0, 1.0))
    rgba[img == _BOTTOM_VALUE] = _BOTTOM_RGBA
    rgba[np.isnan(img)] = (1.0, 1.0, 1.0, 1.0)
    ax = fig.add_subplot(1, 1, 1)
    ext = [e * scale for e in extent]
    w, h = fig.get_size_inches()
    fits = file_dpi is not None and map_dpi(extent, pixel, 1, (w, h)) <= file_dpi
    # one file pixel per image pixel: nearest; more image than file: averaged
    ax.imshow(rgba, origin="lower", extent=ext,
              interpolation="nearest" if fits else "antialiased")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    sm = ScalarMappable(norm=Normalize(0.0, vmax * scale), cmap=MOIRE_CMAP)
    cb = fig.colorbar(sm, ax=ax)
    cb.set_label(f"relative shear displacement ({label})")
    ax.set_xlabel(f"x ({label})")
    ax.set_ylabel(f"y ({label})")
    angle = "" if theta is None else f"θ = {math.degrees(theta):.4g}°, "
    ax.set_title(f"{angle}Y = {y * scale:.4g} {label} (increment {idx})")
    ax.set_aspect("equal")
    from matplotlib.patches import Patch
    ax.legend(handles=[Patch(facecolor=_BOTTOM_RGBA, edgecolor="0.6",
                             label="bottom pillars"),
                       Patch(facecolor=MOIRE_CMAP(0.7), edgecolor="0.6",
                             label="top pillars (colour: relative shear)")],
              loc="upper right", fontsize="x-small", framealpha=0.85)
    return ax


def _theta(fields):
    try:
        theta = float(fields["theta"])
    except (KeyError, TypeError, ValueError):
        return None
    return theta if math.isfinite(theta) else None


# ------------------------------------------------------------------- figures
def plot_curve(outdir, *, dpi: int = 150) -> Path:
    """``shear_stress.png``: shear and normal stress vs drive, steady window shaded."""
    outdir = Path(outdir)
    curve = _read_curve(outdir / "curve.csv")
    try:
        summary = fio.read_summary(outdir)
    except (OSError, ValueError):
        summary = {}
    if not isinstance(summary, dict):      # foreign JSON: the figure goes without it
        summary = {}
    y = curve["drive"]
    scale, label = _length_unit(float(np.max(np.abs(y), initial=0.0)) or 1e-6)
    fig = _new_figure(6.4, 6.0)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    ax1.plot(y * scale, curve["shear_stress"] / 1e3, "-", color="C3", lw=1.2)
    ax2.plot(y * scale, curve["normal_stress"] / 1e3, "-", color="C0", lw=1.2)
    bad = ~curve["converged"]
    if bad.any():
        ax1.plot(y[bad] * scale, curve["shear_stress"][bad] / 1e3, "kx",
                 label="not converged")
        ax1.legend(loc="best", fontsize="small")
    window = summary.get("steady_window")
    fs = summary.get("friction_stress")
    if window:
        for ax in (ax1, ax2):
            ax.axvspan(window[0] * scale, window[1] * scale, color="0.9", zorder=0)
    if fs is not None:
        ax1.axhline(fs / 1e3, color="k", ls="--", lw=0.8,
                    label=f"friction stress {fs / 1e3:.4g} kPa")
        ax1.legend(loc="best", fontsize="small")
    ax1.set_ylabel("shear stress (kPa)")
    ax2.set_ylabel("normal stress (kPa)")
    ax2.set_xlabel(f"displacement Y ({label})")
    g = summary.get("geometry", {})
    if g:
        ax1.set_title(f"θ = {g.get('theta_deg', 0):.4g}°, λ = {g.get('lam', 1):.5g}, "
                      f"{g.get('n_top')} over {g.get('n_bottom')} pillars, "
                      f"{summary.get('mode')}", fontsize="medium")
    fig.tight_layout()
    path = outdir / "shear_stress.png"
    _save(fig, path, dpi)
    return path


def _save(fig, path: Path, dpi: int) -> None:
    # atomic: render to memory, then write
    import io as _io
    buf = _io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip("."), dpi=dpi)
    fio.write_bytes(path, buf.getvalue())


def _select(indices, wanted):
    """Snapshot positions nearest to the wanted increments (negative: from the end)."""
    indices = np.asarray(indices)
    last = int(indices[-1])
    out = []
    for w in wanted:
        target = last + 1 + w if w < 0 else w
        target = min(max(target, 0), last)   # nearest stays the same; no int overflow
        k = int(np.argmin(np.abs(indices - target)))
        if k not in out:
            out.append(k)
    return out


def plot_moire(outdir, increments=None, *, dpi: int = 150) -> list[Path]:
    """``moire_<increment>.png`` for chosen increments (default first, middle, last).

    Parameters
    ----------
    outdir : Path
        Output folder of a run.
    increments : list of int, optional
        Increments to draw; the nearest stored snapshot is used; negative values
        count from the end (-1 the last increment).
    """
    outdir = Path(outdir)
    fields = _read_fields(outdir / "fields.npz")
    if len(fields["snapshot_index"]) == 0:
        return []
    frames, extent, pixel, radius, vmax = _frames(fields, outdir / "fields.npz")
    n = len(frames)
    picks = _select(fields["snapshot_index"], increments) if increments else sorted(
        {0, n // 2, n - 1})
    unit = _length_unit(max(extent[1] - extent[0], extent[3] - extent[2]))
    paths = []
    file_dpi = map_dpi(extent, pixel, dpi)
    for k in picks:
        fig = _new_figure(6.4, 5.4)
        _draw_moire(fig, frames[k], extent, pixel, radius, vmax, unit,
                    theta=_theta(fields), file_dpi=file_dpi)
        fig.tight_layout()
        path = outdir / f"moire_{frames[k][0]:06d}.png"
        _save(fig, path, file_dpi)
        paths.append(path)
    return paths


def animate_moire(outdir, *, dpi: int = 100, fps: int = 8) -> Path | None:
    """``moire.gif`` over all snapshots, with matplotlib's pillow writer.

    Returns None when the writer is not available.
    """
    from matplotlib import animation
    if not animation.writers.is_available("pillow"):
        return None
    outdir = Path(outdir)
    fields = _read_fields(outdir / "fields.npz")
    if len(fields["snapshot_index"]) == 0:
        return None
    frames, extent, pixel, radius, vmax = _frames(fields, outdir / "fields.npz")
    unit = _length_unit(max(extent[1] - extent[0], extent[3] - extent[2]))
    fig = _new_figure(6.4, 5.4)
    path = outdir / "moire.gif"
    tmp = outdir / ".moire.gif.tmp.gif"
    writer = animation.PillowWriter(fps=fps)
    with writer.saving(fig, str(tmp), dpi):      # at the given dpi: averaged if need be
        for frame in frames:
            fig.clear()
            _draw_moire(fig, frame, extent, pixel, radius, vmax, unit,
                        theta=_theta(fields), file_dpi=dpi)
            writer.grab_frame()
    fio.write_bytes(path, tmp.read_bytes())
    tmp.unlink()
    return path


def plot_run(outdir, *, increments=None, animate: bool = False, dpi: int = 150) -> dict:
    """All figures of a run folder; returns ``{"written": [paths], "notes": [str]}``."""
    outdir = Path(outdir)
    written, notes = [plot_curve(outdir, dpi=dpi)], []
    if (outdir / "fields.npz").exists():
        written += plot_moire(outdir, increments, dpi=dpi)
        if animate:
            gif = animate_moire(outdir)
            if gif is None:
                notes.append("no animation: matplotlib's pillow writer is not available")
            else:
                written.append(gif)
        try:
            written.append(plot_dislocations(outdir, dpi=dpi))
        except ValueError as exc:            # no snapshots stored
            notes.append(f"no dislocation map: {exc}")
    else:
        notes.append("no fields.npz: moire maps skipped")
    return {"written": written, "notes": notes}


# -------------------------------------------------------------- dislocations
_FAMILY_COLORS = ("#2166ac", "#1b7837", "#762a83", "#e08214")


def draw_dislocations(ax, result, *, scale: float = 1.0, unit: str = "m", cell=None,
                      arrows: int = 3):
    """Draw the lines and Burgers vectors of a :class:`fftpillar.dislocations.Dislocations`.

    Parameters
    ----------
    ax : matplotlib Axes
        Axes in units of ``1 / scale`` m (e.g. ``scale = 1e6`` for µm).
    result : Dislocations
    scale : float, keyword-only
        Axes units per metre.
    unit : str, keyword-only
        Name of the axes unit, for the legend.
    cell : ndarray, shape (2, 2), keyword-only
        Reduce the segments into this cell (columns, m), as the moire map does.
    arrows : int, keyword-only
        Burgers-vector arrows per family (drawn at a fixed length on the figure;
        the legend gives b in the axes' units).
    """
    from matplotlib.collections import LineCollection
    for c, fam in enumerate(result.families):
        seg = np.array(fam.segments, dtype=float)
        if cell is not None and len(seg):
            start = _into_cell(seg[:, 0], cell)
            seg = np.stack([start, start + (seg[:, 1] - seg[:, 0])], axis=1)
        color = _FAMILY_COLORS[c % len(_FAMILY_COLORS)]
        b = fam.burgers * scale
        label = (f"{fam.character}, b = ({b[0]:.3g}, {b[1]:.3g}) {unit}, "
                 f"D = {fam.spacing * scale:.4g} {unit}")
        if fam.theory is not None:
            label += f" (Frank-Bilby {fam.theory.spacing * scale:.4g})"
        ax.add_collection(LineCollection(seg * scale, colors=color, linewidths=1.2,
                                         label=label))
        if len(seg) and arrows:
            mids = 0.5 * (seg[:, 0] + seg[:, 1]) * scale
            picks = mids[np.linspace(0, len(mids) - 1, arrows).astype(int)]
            bhat = fam.burgers / max(float(np.hypot(*fam.burgers)), 1e-300)
            ax.quiver(picks[:, 0], picks[:, 1], np.full(len(picks), bhat[0]),
                      np.full(len(picks), bhat[1]), color=color, angles="xy",
                      scale_units="width", scale=20, width=0.006, zorder=5)
    if result.families:
        ax.legend(loc="upper right", fontsize="x-small", framealpha=0.85)


def plot_dislocations(outdir, result=None, *, increment: int = -1, dpi: int = 150) -> Path:
    """``dislocations.png``: the moire map with the detected lines and Burgers vectors.

    Parameters
    ----------
    outdir : Path
        Output folder of a run with snapshots.
    result : Dislocations, optional
        Precomputed analysis of the snapshot (default: computed here with
        :func:`fftpillar.dislocations.dislocations`).
    increment : int, keyword-only
        Snapshot to draw (as for :func:`fftpillar.dislocations.dislocations`).

    Raises
    ------
    ValueError
        When the run stored no snapshots.
    """
    from .dislocations import dislocations
    outdir = Path(outdir)
    fields = fio.read_fields(outdir / "fields.npz")
    if len(fields["snapshot_index"]) == 0:
        raise ValueError(f"{outdir}: fields.npz holds no snapshots")
    if result is None:
        result = dislocations(outdir, increment, glide=False)
    frames, extent, pixel, radius, vmax = _moire_frames(fields)
    k = int(np.flatnonzero(fields["snapshot_index"] == result.increment)[0])
    unit = _length_unit(max(extent[1] - extent[0], extent[3] - extent[2]))
    fig = _new_figure(7.0, 6.0)
    file_dpi = map_dpi(extent, pixel, dpi, (7.0, 6.0))
    ax = _draw_moire(fig, frames[k], extent, pixel, radius, vmax, unit,
                     theta=_theta(fields), file_dpi=file_dpi)
    cell = fields["cell"] if bool(fields["periodic"]) else None
    draw_dislocations(ax, result, scale=unit[0], unit=unit[1], cell=cell)
    ax.set_xlim(extent[0] * unit[0], extent[1] * unit[0])
    ax.set_ylim(extent[2] * unit[0], extent[3] * unit[0])
    fams = ", ".join(f"{f.character} D/D_FB = {f.spacing_ratio:.4f}"
                     for f in result.families) or "no dislocation lines found"
    theta = _theta(fields)
    angle = "" if theta is None else f"θ = {math.degrees(theta):.4g}°, "
    ax.set_title(f"{angle}Y = {result.drive * unit[0]:.4g} {unit[1]} (increment "
                 f"{result.increment}): {fams}", fontsize="small")
    fig.tight_layout()
    path = outdir / "dislocations.png"
    _save(fig, path, file_dpi)
    return path


#: The experiments' normal-stress range (0.075-0.4 N on a 16 mm^2 sample), Pa.
EXPERIMENT_LOAD_RANGE = (4.7e3, 25e3)


def plot_sweep(outdir, *, dpi: int = 150) -> Path:
    """``friction_vs_normal.png`` from ``sweep.csv``: friction vs normal stress.

    One line per theta (line style per lambda), points in order of normal stress,
    each labelled with its h_c (µm) where the label overlaps no other label or
    point (:func:`_place_labels`); the experiments' load range
    (:data:`EXPERIMENT_LOAD_RANGE`, 4.7-25 kPa) shaded.  Rows without a friction
    or normal stress (not finished, refused) are left out.  Stresses in kPa.
    """
    outdir = Path(outdir)
    with open(outdir / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    groups = {}
    for r in rows:
        if not r.get("friction_stress") or not r.get("mean_normal_stress"):
            continue
        key = (float(r["theta_deg"]), float(r["lam"]))
        h = r.get("h_c") or "nan"
        groups.setdefault(key, []).append((float(r["mean_normal_stress"]),
                                           float(r["friction_stress"]), float(h)))
    lams = sorted({k[1] for k in groups})
    thetas = sorted({k[0] for k in groups})
    styles = ["-", "--", ":", "-."]
    fig = _new_figure(7.0, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    lo, hi = EXPERIMENT_LOAD_RANGE
    ax.axvspan(lo / 1e3, hi / 1e3, color="0.92", zorder=0,
               label=f"experiments' loads ({lo / 1e3:g}-{hi / 1e3:g} kPa)")
    labels = []
    for (theta, lam), pts in sorted(groups.items()):
        pts.sort()
        x, y, h = np.array(pts).T
        color = f"C{thetas.index(theta) % 10}"
        label = f"θ = {theta:g}°" + (f", λ = {lam:g}" if len(lams) > 1 else "")
        ax.plot(x / 1e3, y / 1e3, marker="o", ls=styles[lams.index(lam) % 4],
                color=color, label=label)
        for xi, yi, hi_ in zip(x, y, h):
            text = f"{hi_ * 1e6:.3g} µm" if math.isfinite(hi_) else "h_c ?"
            labels.append((text, xi / 1e3, yi / 1e3, color))
    xs = [p[0] for pts in groups.values() for p in pts]
    ys = [p[1] for pts in groups.values() for p in pts]
    ax.set_xlim(min(0.0, min(xs, default=0.0) / 1e3 * 1.05),
                max(hi, max(xs, default=0.0)) / 1e3 * 1.05)
    if ys and min(ys) > 0:
        ax.set_ylim(0.0, max(ys) / 1e3 * 1.1)
    refused = [r["case"] for r in rows if r.get("status") == "refused"]
    if refused:
        ax.text(0.01, 0.01, f"{len(refused)} of {len(rows)} cases refused: load target "
                "out of the law's reach", transform=ax.transAxes, fontsize=7,
                color="0.3", va="bottom")
    ax.set_xlabel("normal stress (kPa)")
    ax.set_ylabel("friction stress (kPa)")
    ax.legend(loc="best", fontsize="small")
    ax.set_title("friction vs normal stress (means over the steady window; "
                 "labels: h_c)", fontsize="medium")
    fig.tight_layout()
    _place_labels(fig, ax, labels)
    path = outdir / "friction_vs_normal.png"
    _save(fig, path, dpi)
    return path


#: Where :func:`_place_labels` tries a point's label, in order: offsets (points)
#: and horizontal alignment.
_LABEL_SPOTS = ((4, 3, "left"), (4, -9, "left"), (-4, 3, "right"), (-4, -9, "right"),
                (4, 10, "left"), (4, -16, "left"), (-4, 10, "right"), (-4, -16, "right"))


def _place_labels(fig, ax, labels) -> None:
    """Annotate points without overlaps (issue 23: the h_c labels of two lines at
    the same load overlapped): each label ``(text, x, y, color)`` goes to the
    first of :data:`_LABEL_SPOTS` where its box meets no label placed before and
    no point, else to the first spot."""
    renderer = fig.canvas.get_renderer()
    points = [ax.transData.transform((x, y)) for _, x, y, _ in labels]
    placed = []
    for text, x, y, color in labels:
        for k, (dx, dy, ha) in enumerate(_LABEL_SPOTS):
            ann = ax.annotate(text, (x, y), fontsize=6, xytext=(dx, dy),
                              textcoords="offset points", color=color, ha=ha)
            box = ann.get_window_extent(renderer)
            free = (not any(box.overlaps(b) for b in placed) and
                    not any(box.x0 - 2 <= px <= box.x1 + 2
                            and box.y0 - 2 <= py <= box.y1 + 2 for px, py in points))
            if free or k == len(_LABEL_SPOTS) - 1:
                if not free:
                    ann.remove()
                    dx, dy, ha = _LABEL_SPOTS[0]
                    ann = ax.annotate(text, (x, y), fontsize=6, xytext=(dx, dy),
                                      textcoords="offset points", color=color, ha=ha)
                    box = ann.get_window_extent(renderer)
                placed.append(box)
                break
            ann.remove()


def plot_fit(outdir, *, dpi: int = 150) -> Path:
    """``fit.png`` from ``fit.json`` (``fftpillar fit-law``): data and fit per h_c.

    One panel for the shear force, and one for the normal force when it was fitted;
    measured points as markers, the fitted quartic as a line over the measured
    range, its first lobe's end marked where it falls inside the data.
    """
    import json
    outdir = Path(outdir)
    report = json.loads((outdir / "fit.json").read_text())
    pts = report["points"]
    panels = [k for k in ("force", "normal_force") if k in report]
    fig = _new_figure(6.4, 3.6 * len(panels))
    h_all = np.asarray(pts["h_c_mm"], dtype=float)
    d_all = np.asarray(pts["delta_mm"], dtype=float)
    for p, key in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, p + 1)
        column = report[key]["column"]
        y_all = np.asarray(pts[column], dtype=float)
        for k, row in enumerate(report[key]["fits"]):
            hc = row["h_c_mm"]
            sel = h_all == hc
            color = f"C{k % 10}"
            ax.plot(d_all[sel], y_all[sel], "o", ms=3, color=color, alpha=0.6)
            d = np.linspace(0.0, row["delta_max_mm"], 300)
            p1, p2, p3, p4 = row["coefficients"]
            ax.plot(d, (((p1 * d + p2) * d + p3) * d + p4) * d, "-", color=color,
                    label=f"h_c = {hc:g} mm (R² = {row['r_squared']:.4f})")
            end = row["lobe_mm"][1]
            if end is not None and end < row["delta_max_mm"]:
                ax.axvline(end, color=color, ls=":", lw=0.8)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("shear displacement δ (mm)")
        ax.set_ylabel(("shear force P" if key == "force" else "normal force") + " (N)")
        ax.legend(loc="best", fontsize="small")
    fig.axes[0].set_title("quartic fits through the origin, per height of contact",
                          fontsize="medium")
    fig.tight_layout()
    path = outdir / "fit.png"
    _save(fig, path, dpi)
    return path


def plot_pair_tables(outdir, *, dpi: int = 150) -> Path:
    """``pairtable.png`` from ``pairtable.json`` and its tables (``fftpillar
    pair-table``): P(delta_y) and N(delta_y) per h_c, head-on (|dx| = 0) solid and at
    the offset nearest R dashed; delta_y in um, forces in uN.
    """
    import json
    outdir = Path(outdir)
    report = json.loads((outdir / "pairtable.json").read_text())
    fig = _new_figure(6.4, 7.2)
    ax_p, ax_n = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for k, entry in enumerate(report["tables"]):
        with np.load(outdir / entry["file"], allow_pickle=False) as z:
            offsets, fractions = z["offsets"], z["fractions"]
            release, force, normal = z["release"], z["force"], z["normal"]
            radius = float(z["radius"])
        color = f"C{k % 10}"
        rows = [(0, "-", "|dx| = 0")]
        near = int(np.argmin(np.abs(offsets - radius)))
        if near != 0:
            rows.append((near, "--", f"|dx| = {offsets[near] * 1e6:.3g} µm"))
        for row, style, what in rows:
            d = fractions * release[row] * 1e6
            label = f"h_c = {entry['h_c'] * 1e6:.3g} µm, {what}"
            ax_p.plot(d, force[row] * 1e6, style, color=color, label=label)
            ax_n.plot(d, normal[row] * 1e6, style, color=color, label=label)
    for ax, what in ((ax_p, "in-plane force P (µN)"), (ax_n, "normal force N (µN)")):
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("shear displacement δ_y (µm)")
        ax.set_ylabel(what)
    ax_p.legend(loc="best", fontsize="x-small")
    ax_p.set_title("single pillar pair: force and normal force up to the release",
                   fontsize="medium")
    fig.tight_layout()
    path = outdir / "pairtable.png"
    _save(fig, path, dpi)
    return path
