"""fftpillar.advice: the warnings about valid runs whose results likely mislead
(issue 23), and the drive that ends exactly at its travel."""

import json

import numpy as np
import pytest

from fftpillar import advice, cli, config, runner
from fftpillar.sliding import Drive

from cases import TINY


def _warnings(text):
    return runner.prepare(config.loads(text)).warnings


def test_the_tiny_case_and_every_example_give_no_warning():
    # the examples' summary.json "warnings" must stay [] (byte-identical outputs)
    assert _warnings(TINY) == []
    for name in config.example_names():
        spec = config.load(config.example_path(name))
        assert runner.prepare(spec).warnings == [], name


@pytest.mark.parametrize("step, warned", [(4e-6, False), (4.1e-6, True), (10e-6, True),
                                          (60e-6, True)])
def test_steps_above_a_fifth_of_the_spacing_are_warned_about(step, warned):
    # a = 20 um: a/5 = 4 um is the experiments' step (not warned); a/2, 3a are
    text = TINY.replace("step = 0.5e-6", f"step = {step!r}").replace(
        "travel = 4e-6", "travel = 120e-6")
    got = [w for w in _warnings(text) if w.startswith("[drive] step")]
    assert bool(got) == warned, got
    if warned:
        assert f"is {step / 20e-6:.3g} a" in got[0] and "above a/5" in got[0]


def test_an_adaptive_drive_is_not_warned_about_its_step():
    text = TINY.replace("step = 0.5e-6", "step = 10e-6\nadaptive = true").replace(
        "travel = 4e-6", "travel = 20e-6")
    assert not [w for w in _warnings(text) if w.startswith("[drive] step")]


def test_likely_unit_slips_are_warned_about():
    # spacing = 20 (m, meant um): R and h_p scaled alike so the geometry is valid
    metres = (TINY.replace("spacing = 20e-6", "spacing = 20.0")
              .replace("radius = 5e-6", "radius = 5.0").replace("height = 16e-6",
                                                                 "height = 16.0"))
    assert any("bottom spacing is 20 m; lengths are in metres" in w
               for w in _warnings(metres))
    pascal = TINY.replace("shear_modulus = 0.67e6", "shear_modulus = 0.67")
    assert any("[material] shear_modulus = 0.67 Pa lies outside" in w
               for w in _warnings(pascal))


def _curve(n_contacts, tau, sub, converged=None):
    n = len(tau)
    return {"n_contacts": np.asarray(n_contacts), "shear_stress": np.asarray(tau, float),
            "substrate_shear_stress": np.asarray(sub, float),
            "converged": np.ones(n, bool) if converged is None else np.asarray(converged)}


def test_result_warnings_no_contact_and_unrelaxed_stresses():
    assert advice.result_warnings(_curve([3, 4], [100.0, 110.0], [100.0, 110.0005])) == []
    none = advice.result_warnings(_curve([0, 0, 0], [0.0] * 3, [0.0] * 3))
    assert len(none) == 1 and none[0].startswith("no pair of pillars was ever in contact")
    # 2 % apart in a converged increment: warned; the same in a non-converged one: not
    loose = advice.result_warnings(_curve([3, 3], [100.0, 100.0], [100.0, 98.0]))
    assert len(loose) == 1 and "differ by up to 2 %" in loose[0]
    assert advice.result_warnings(_curve([3, 3], [100.0, 100.0], [100.0, 98.0],
                                         [True, False])) == []


def test_ftol_1e308_is_warned_about_on_screen_and_in_the_summary(tmp_path, monkeypatch,
                                                                  capsys):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    case = tmp_path / "loose.toml"
    case.write_text(TINY + "[relaxation]\nftol = 1e308\n")
    assert cli.main(["run", str(case), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "warning: the pair and the substrate shear stress" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert any("ftol is too loose" in w for w in summary["warnings"])


PERIODIC = (TINY.replace('kind = "open"', 'kind = "periodic"')
            .replace("top_shape = [3, 3]\nbottom_shape = [6, 6]\n", "")
            .replace("travel = 4e-6", "travel = 1e-6")
            .replace("poisson = 0.5", "poisson = 0.5\nthickness = 1e-3")
            + '[substrate]\nmode = "fft"\n')


def test_a_periodic_cell_note_names_the_realised_angle_and_ratio():
    spec = config.loads(PERIODIC)
    iface = spec.interface()
    note = advice.cell_note(spec, iface)
    assert note.startswith("periodic cell: theta = ") and "(asked 5 deg, 1.006)" in note
    theta = float(note.split("theta = ")[1].split(" deg")[0])
    assert theta != 5.0 and abs(theta - 5.0) < 0.1     # the cell changes it slightly
    assert advice.cell_note(config.loads(TINY), config.loads(TINY).interface()) is None


@pytest.mark.slow
def test_a_periodic_run_prints_the_cell_note(tmp_path, monkeypatch, capsys):
    # 28 s under load (the cell's FFT kernels)
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    spec = config.loads(PERIODIC)
    note = advice.cell_note(spec, spec.interface())
    case = tmp_path / "cell.toml"
    case.write_text(PERIODIC)
    assert cli.main(["run", str(case), "-o", str(tmp_path / "out")]) == 0
    assert note in capsys.readouterr().err


@pytest.mark.parametrize("travel, step, expected", [
    (10e-6, 3e-6, [0.0, 3e-6, 6e-6, 9e-6, 10e-6]),      # ended at 12 um on main
    (4e-6, 1e-3, [0.0, 4e-6]),                            # slid 1 mm on main
    (4e-6, 0.5e-6, [0.5e-6 * k for k in range(9)]),      # a multiple: unchanged
])
def test_the_drive_ends_exactly_at_its_travel(travel, step, expected):
    got = Drive(travel=travel, step=step).values(20e-6)
    assert got[-1] == travel
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-18)
    if len(expected) == 9:        # bit-identical to the old arithmetic for multiples
        assert np.array_equal(got, step * np.arange(9))
