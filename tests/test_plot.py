"""Figures: rasterised moire maps, curve and sweep plots, animation (Agg only)."""

import math
import shutil
import time

import numpy as np
import pytest

from fftpillar import cli, plot, sweep
from fftpillar import io as fio

from cases import TINY_CORE

PNG = b"\x89PNG\r\n\x1a\n"

# the shared tiny case (tests/cases.py), half the travel, a snapshot every increment
TINY = TINY_CORE.replace("travel = 4e-6", "travel = 2e-6") + "[output]\nsnapshot_every = 1\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("plot")
    (d / "tiny.toml").write_text(TINY)
    assert cli.main(["run", str(d / "tiny.toml"), "-o", str(d / "out"), "-q"]) == 0
    return d / "out"


def test_rasterize_stamps_discs_and_leaves_background_nan():
    img = plot.rasterize(np.array([[5.0, 5.0]]), np.array([2.0]), pixel=0.1, radius=1.0,
                         extent=(0.0, 10.0, 0.0, 10.0))
    assert img.shape == (100, 100)
    filled = np.isfinite(img)
    assert np.all(img[filled] == 2.0)
    # disc of radius 10 pixels: area pi r^2 to within the pixelation of its rim
    assert abs(filled.sum() - math.pi * 100) < 2 * math.pi * 10
    assert filled[50, 50] and not filled[0, 0]
    # a pillar smaller than a pixel still sets its pixel
    img = plot.rasterize(np.array([[0.55, 0.25]]), np.array([1.0]), pixel=1.0, radius=0.1,
                         extent=(0.0, 3.0, 0.0, 2.0))
    assert np.isfinite(img).sum() == 1 and img[0, 0] == 1.0


def test_rasterize_is_fast_at_a_million_pillars():
    n = 1000
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) * 20e-6
    vals = np.random.default_rng(0).random(n * n)
    # one vectorised call for a million pillars (~0.1 s measured); the speed is
    # not asserted (no wall-clock assertion in the suite, issue 22)
    img = plot.rasterize(g, vals, pixel=20e-6, radius=5e-6,
                         extent=(-10e-6, n * 20e-6 - 10e-6, -10e-6, n * 20e-6 - 10e-6))
    assert np.isfinite(img).sum() == n * n


def test_plot_run_writes_pngs(run_dir):
    files = plot.plot_run(run_dir, increments=[0, -1], animate=False, dpi=60)
    names = sorted(p.name for p in files["written"])
    assert names == ["dislocations.png", "moire_000000.png", "moire_000004.png",
                     "shear_stress.png"]
    for p in files["written"]:
        assert p.read_bytes()[:8] == PNG


def test_plot_command_and_animation(run_dir, capsys):
    assert cli.main(["plot", str(run_dir), "--dpi", "50", "--animate"]) == 0
    out = capsys.readouterr().out
    assert "shear_stress.png" in out
    from matplotlib import animation
    if animation.writers.is_available("pillow"):
        assert (run_dir / "moire.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert cli.main(["plot", str(run_dir.parent)]) == 1  # not a run folder


def test_plot_increments_beyond_any_int64_take_the_nearest_snapshot(run_dir, capsys):
    # issue 23: OverflowError traceback on main (numpy cannot hold the number)
    huge = "99999999999999999999"
    assert cli.main(["plot", str(run_dir), "--dpi", "40", "--increments",
                     f"{huge},-{huge}"]) == 0
    out = capsys.readouterr().out
    assert "moire_000004.png" in out and "moire_000000.png" in out


def test_plot_reads_results_only(run_dir):
    """Plotting does not touch the results (it only reads them)."""
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()
              if p.suffix in (".csv", ".npz", ".json")}
    plot.plot_curve(run_dir, dpi=50)
    after = {p.name: p.read_bytes() for p in run_dir.iterdir()
             if p.suffix in (".csv", ".npz", ".json")}
    assert before == after


def test_plot_sweep(tmp_path):
    rows = [{"case": f"c{k}", "theta_deg": th, "lam": 1.006, "h_c": hc,
             "friction_stress": 1e3 * th + hc * 1e8, "mean_normal_stress": hc * 1e9,
             "n_increments": 3, "n_not_converged": 0, "status": "complete"}
            for k, (th, hc) in enumerate([(0.0, 6e-6), (0.0, 8e-6), (5.0, 6e-6), (5.0, 8e-6)])]
    rows.append(dict(rows[0], case="x", friction_stress=None))  # n/a rows are skipped
    fio.write_text(tmp_path / "sweep.csv", sweep.sweep_csv(rows))
    path = plot.plot_sweep(tmp_path, dpi=50)
    assert path.read_bytes()[:8] == PNG


def test_moire_colour_map_runs_light_red_to_black():
    lo, hi = plot.MOIRE_CMAP(0.0), plot.MOIRE_CMAP(1.0)
    assert hi[:3] == (0.0, 0.0, 0.0)
    assert lo[0] > 0.9 and lo[1] < lo[0]  # light red


def _damage(run_dir, tmp_path, name, change):
    out = tmp_path / "damaged"
    shutil.copytree(run_dir, out)
    change(out / name)
    return out


@pytest.mark.parametrize("name, change, why", [
    ("fields.npz", lambda p: p.write_bytes(p.read_bytes()[:300]), "File is not a zip"),
    ("fields.npz", lambda p: p.write_bytes(b""), "No data left"),
    ("fields.npz", lambda p: np.savez(p, **{k: v for k, v in np.load(p).items()
                                           if k != "bottom_positions"}),
     "no bottom_positions"),
    ("curve.csv", lambda p: p.write_text("\n".join(p.read_text().splitlines()[:3]
                                                   + ["0.1,2"]) + "\n"),
     "has 2 values for"),
    ("curve.csv", lambda p: p.write_text("index,drive_m,shear_stress_Pa,\n"),
     "no column substrate_shear_stress"),      # a header cut short: KeyError before
])
def test_plot_and_load_run_name_the_damaged_file(run_dir, tmp_path, capsys, name, change,
                                                 why):
    # issue 23: BadZipFile, EOFError, KeyError tracebacks on main
    from fftpillar import runner
    out = _damage(run_dir, tmp_path, name, change)
    assert cli.main(["plot", str(out), "--dpi", "40"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{out / name}: damaged or not written by fftpillar" in err and why in err
    if name != "fields.npz" or why != "no bottom_positions":   # load_run needs less
        with pytest.raises(ValueError, match="damaged or not written by fftpillar"):
            runner.load_run(out)


def test_a_summary_that_is_not_an_object_is_named_and_plot_goes_without_it(run_dir,
                                                                           tmp_path):
    from fftpillar import runner
    out = _damage(run_dir, tmp_path, "summary.json", lambda p: p.write_text("[1, 2]"))
    assert cli.main(["plot", str(out), "--dpi", "40"]) == 0    # AttributeError on main
    with pytest.raises(ValueError, match=r"summary.json: damaged .*JSON list"):
        runner.load_run(out)


def test_moire_maps_of_a_run_stopped_on_a_nan_draw_the_finite_pillars(run_dir, tmp_path):
    # issue 23: "cannot convert float NaN to integer" on main
    def nan_snapshot(p):
        fields = dict(np.load(p))
        fields["u"] = fields["u"].copy()
        fields["u"][-1, 0, 0] = np.nan
        np.savez(p, **fields)
    out = _damage(run_dir, tmp_path, "fields.npz", nan_snapshot)
    files = plot.plot_moire(out, increments=[-1], dpi=40)
    assert len(files) == 1 and files[0].read_bytes()[:8] == PNG


def test_map_titles_name_theta_and_y_and_the_legend_the_bottom_pillars(run_dir):
    fields = fio.read_fields(run_dir / "fields.npz")
    frames, extent, pixel, radius, vmax = plot._moire_frames(fields)
    fig = plot._new_figure(6.4, 5.4)
    ax = plot._draw_moire(fig, frames[-1], extent, pixel, radius, vmax, (1e6, "µm"),
                          theta=plot._theta(fields), file_dpi=150)
    title = ax.get_title()
    assert title.startswith("θ = 5°, Y = 2 µm"), title
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == "bottom pillars" and "top pillars" in labels[1]


def test_experiment_scale_maps_are_not_aliased(tmp_path):
    """issue 23: at the experiment's 203 x 354 over 200 x 200 pillars a map had ~1
    pixel per pillar (R = 0.75 image pixel) and 1062 image pixels shown in 960 file
    pixels (aliased).  Now a pillar is a disc of radius >= 1 image pixel, and the
    file has at least one pixel per image pixel."""
    import fftpillar as fp
    iface = fp.Interface.open((203, 354), (200, 200), 20e-6, radius=5e-6,
                              height=16e-6, lam=1.006)
    n, m = iface.top.n_sites, iface.bottom.n_sites
    snap = {0: {"drive": 0.0, "u": np.zeros((n, 2)), "v": np.zeros((m, 2)),
                "relative_shear": np.linspace(0.0, 1e-5, n)}}
    fio.write_fields(tmp_path / "fields.npz", snap, iface, seconds=[0.0],
                     messages=["converged"], metadata={"status": "complete"})
    fields = fio.read_fields(tmp_path / "fields.npz")
    frames, extent, pixel, radius, vmax = plot._moire_frames(fields)
    assert radius / pixel >= 1.0
    nx = math.ceil((extent[1] - extent[0]) / pixel)
    dpi = plot.map_dpi(extent, pixel, 150)
    assert dpi > 150 and 6.4 * 0.72 * dpi >= nx
    path, = plot.plot_moire(tmp_path, dpi=150)
    from PIL import Image
    with Image.open(path) as im:
        width = im.size[0]
    assert width >= nx                       # every image pixel is in the file
    assert plot.map_dpi((0.0, 1.0, 0.0, 1.0), 1e-6, 150) == plot.MAX_MAP_DPI  # capped
    assert plot.map_dpi((0.0, 1e-4, 0.0, 1e-4), 1e-6, 150) == 150           # small map
