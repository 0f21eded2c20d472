"""The drive-window mean (fftpillar._window), the one selection behind the run
summary's friction stress and load control's mean normal stress."""

import math

import numpy as np

from fftpillar import _window, loadcontrol, runner


def test_window_is_closed_and_its_edges_tolerate_rounding():
    # drive values accumulated as 0.1 * k are off their decimal value by up to
    # ~1e-16 relative; the edges are widened by 1e-12 relative, far above that and
    # far below any drive step (>= 1e-9 relative in practice)
    y = np.cumsum(np.full(10, 0.1)) - 0.1          # 0, 0.1, ..., 0.9 (rounded)
    assert y[3] != 0.3 and abs(y[3] - 0.3) < 1e-15
    assert _window.in_window(y, (0.3, 0.6)).tolist() == [False] * 3 + [True] * 4 + [False] * 3
    assert not _window.in_window([0.3 * (1 - 1e-9)], (0.3, 0.6))[0]
    values = np.arange(10.0) ** 2
    assert _window.window_mean(y, values, (0.3, 0.6)) == np.mean([9.0, 16.0, 25.0, 36.0])
    assert math.isnan(_window.window_mean(y, values, (2.0, 3.0)))


def test_summary_and_load_control_use_the_same_selection():
    y = np.cumsum(np.full(12, 1e-6 / 3))            # edges hit only up to rounding
    rng = np.random.default_rng(5)
    curve = {"drive": y.tolist(), "shear_stress": rng.standard_normal(12).tolist(),
             "normal_stress": rng.standard_normal(12).tolist()}
    window = (y[3] * (1 + 1e-14), y[8] * (1 - 1e-14))
    s = runner.steady_means(curve, window)
    assert s["n_steady"] == 6
    assert s["friction_stress"] == loadcontrol.mean_over(y, curve["shear_stress"], window)
    assert s["mean_normal_stress"] == loadcontrol.mean_over(y, curve["normal_stress"],
                                                            window)
    assert runner.steady_means(curve, (1.0, 2.0)) == {
        "friction_stress": None, "mean_normal_stress": None, "n_steady": 0}
