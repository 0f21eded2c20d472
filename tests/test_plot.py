"""Figures: rasterised moire maps, curve and sweep plots, animation (Agg only)."""

import math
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
    t = time.perf_counter()
    img = plot.rasterize(g, vals, pixel=20e-6, radius=5e-6,
                         extent=(-10e-6, n * 20e-6 - 10e-6, -10e-6, n * 20e-6 - 10e-6))
    assert time.perf_counter() - t < 5.0  # ~0.1 s measured; generous for loaded CI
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
