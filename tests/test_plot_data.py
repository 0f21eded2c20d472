"""The data the figures draw, read back from the matplotlib objects.

tests/test_plot.py checks file names and PNG bytes; here each figure handed to the
writer is captured (``plot._save`` replaced by a recorder, so nothing is parsed
from pixels of a file) and its lines, spans and image are compared with the run's
own files: curve.csv, summary.json, fields.npz and sweep.csv.
"""

import math
import re

import numpy as np
import pytest

from fftpillar import cli, plot, sweep
from fftpillar import io as fio

from cases import TINY_CORE

TINY = TINY_CORE.replace("travel = 4e-6", "travel = 2e-6") + "[output]\nsnapshot_every = 1\n"
_UNITS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "m": 1.0, "mm": 1e-3, "µm": 1e-6, "um": 1e-6}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("plotdata")
    (d / "tiny.toml").write_text(TINY)
    assert cli.main(["run", str(d / "tiny.toml"), "-o", str(d / "out"), "-q"]) == 0
    return d / "out"


@pytest.fixture
def figures(monkeypatch):
    """Figures passed to plot._save, keyed by file name (not written)."""
    got = {}
    monkeypatch.setattr(plot, "_save", lambda fig, path, dpi: got.__setitem__(path.name, fig))
    return got


def _unit(label):
    """SI value of the unit in an axis label such as 'shear stress (kPa)'."""
    return _UNITS[re.search(r"\(([^()]+)\)\s*$", label).group(1)]


def _x_range(patch):
    """Data x range of an axvspan (a Rectangle, or a Polygon in older matplotlib)."""
    if hasattr(patch, "get_width"):
        return patch.get_x(), patch.get_x() + patch.get_width()
    xy = np.asarray(patch.get_xy())
    return xy[:, 0].min(), xy[:, 0].max()


def test_curve_figure_draws_the_recorded_curves(run_dir, figures):
    plot.plot_curve(run_dir)
    fig = figures["shear_stress.png"]
    ax_tau, ax_sig = fig.axes[:2]
    curve = fio.read_curve(run_dir / "curve.csv")
    summary = fio.read_summary(run_dir)
    x_unit = _unit(ax_sig.get_xlabel())
    for ax, name in ((ax_tau, "shear_stress"), (ax_sig, "normal_stress")):
        line = ax.lines[0]
        y_unit = _unit(ax.get_ylabel())
        np.testing.assert_allclose(np.asarray(line.get_xdata()) * x_unit, curve["drive"],
                                   rtol=1e-12, atol=0)
        np.testing.assert_allclose(np.asarray(line.get_ydata()) * y_unit, curve[name],
                                   rtol=1e-12, atol=0)
    assert np.ptp(curve["shear_stress"]) > 0          # a curve, not a constant
    # the friction stress of summary.json as a horizontal line on the stress axes
    fs = summary["friction_stress"]
    y_unit = _unit(ax_tau.get_ylabel())
    hlines = [ln for ln in ax_tau.lines[1:] if np.ptp(np.asarray(ln.get_ydata())) == 0]
    assert any(math.isclose(ln.get_ydata()[0] * y_unit, fs, rel_tol=1e-12)
               for ln in hlines)
    # the steady window shaded on both axes, at the window of summary.json
    lo, hi = summary["steady_window"]
    for ax in (ax_tau, ax_sig):
        spans = [_x_range(p) for p in ax.patches]
        assert any(np.isclose(a * x_unit, lo, rtol=1e-12)
                   and np.isclose(b * x_unit, hi, rtol=1e-12) for a, b in spans), spans


def test_moire_map_colours_each_top_pillar_by_its_relative_shear(run_dir, figures):
    paths = plot.plot_moire(run_dir, increments=[-1])
    fields = fio.read_fields(run_dir / "fields.npz")
    k = len(fields["snapshot_index"]) - 1
    fig = figures[paths[0].name]
    ax = fig.axes[0]
    im = ax.images[0]
    rgba = np.asarray(im.get_array())
    x0, x1, y0, y1 = im.get_extent()
    unit = _unit(ax.get_xlabel())
    ny, nx = rgba.shape[:2]
    # the top pillars at X + Y e_s + u (independently of plot's frame builder)
    y = float(fields["snapshot_drive"][k])
    pts = (fields["top_positions"] + y * fields["direction"] + fields["u"][k]) / unit
    ix = np.floor((pts[:, 0] - x0) / (x1 - x0) * nx).astype(int)
    iy = np.floor((pts[:, 1] - y0) / (y1 - y0) * ny).astype(int)
    rel = fields["relative_shear"][k]
    assert rel.max() > 0                         # some pillars are sheared
    vmax = float(np.max(fields["relative_shear"]))
    want = plot.MOIRE_CMAP(np.clip(rel / vmax, 0, 1))
    np.testing.assert_allclose(rgba[iy, ix], want, atol=1e-12)
    # every pixel whose centre lies well inside a disc (or well outside all) has the
    # colour of that disc: top pillars over bottom ones (light grey), white between.
    # "Well": 1.5 pixels from any rim, where the stamping convention decides.  (A
    # misplaced disc shows from ~1.5 pixels on, e.g. the drive Y left out: 2.4 px;
    # the base displacements u of this run are below a pixel and do not show.)
    px = (x1 - x0) / nx
    cx = x0 + (np.arange(nx) + 0.5) * px
    cy = y0 + (np.arange(ny) + 0.5) * px
    P = np.stack(np.meshgrid(cx, cy), -1).reshape(-1, 2)            # (ny nx, 2)
    rad = float(fields["radius"]) / unit
    bot = (fields["bottom_positions"] + fields["v"][k]) / unit
    d_top = np.hypot(*(P[:, None, :] - pts[None]).transpose(2, 0, 1))  # (pix, N)
    d_bot = np.hypot(*(P[:, None, :] - bot[None]).transpose(2, 0, 1))
    flat = rgba.reshape(-1, 4)
    margin = 1.5 * px
    in_top = d_top.min(axis=1) < rad - margin
    out_top = d_top.min(axis=1) > rad + margin
    in_bot = out_top & (d_bot.min(axis=1) < rad - margin)
    empty = out_top & (d_bot.min(axis=1) > rad + margin)
    assert in_top.sum() > 100 and in_bot.sum() > 100 and empty.sum() > 100
    np.testing.assert_allclose(flat[in_top], want[d_top[in_top].argmin(axis=1)], atol=1e-12)
    assert np.abs(flat[in_bot] - (0.85, 0.85, 0.85, 1.0)).max() < 1e-12
    assert np.abs(flat[empty] - 1.0).max() < 1e-12
    # the colour bar spans 0 .. the largest relative shear of the run
    cb_axes = [a for a in fig.axes if a is not ax][0]
    lo, hi = sorted(cb_axes.get_ylim())
    assert lo == 0.0 and math.isclose(hi * unit, vmax, rel_tol=1e-12)


def test_sweep_figure_draws_one_line_per_angle(tmp_path, figures):
    rows = [{"case": f"c{k}", "theta_deg": th, "lam": 1.006, "h_c": hc,
             "friction_stress": 1e3 * th + hc * 1e8, "mean_normal_stress": hc * 1e9,
             "n_increments": 3, "n_not_converged": 0, "status": "complete"}
            for k, (th, hc) in enumerate([(0.0, 8e-6), (0.0, 6e-6), (5.0, 6e-6),
                                          (5.0, 8e-6), (5.0, 7e-6)])]
    rows.append(dict(rows[0], case="x", friction_stress=None))  # n/a: not drawn
    fio.write_text(tmp_path / "sweep.csv", sweep.sweep_csv(rows))
    plot.plot_sweep(tmp_path)
    ax = figures["friction_vs_normal.png"].axes[0]
    xu, yu = _unit(ax.get_xlabel()), _unit(ax.get_ylabel())
    drawn = sorted((tuple(np.asarray(ln.get_xdata()) * xu),
                    tuple(np.asarray(ln.get_ydata()) * yu)) for ln in ax.lines)
    want = []
    for th in (0.0, 5.0):
        pts = sorted((r["mean_normal_stress"], r["friction_stress"]) for r in rows[:5]
                     if r["theta_deg"] == th)
        want.append(tuple(map(tuple, np.array(pts).T)))
    want.sort()
    assert len(drawn) == 2
    for (dx, dy), (wx, wy) in zip(drawn, want):
        np.testing.assert_allclose(dx, wx, rtol=1e-12)
        np.testing.assert_allclose(dy, wy, rtol=1e-12)
