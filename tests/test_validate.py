"""``fftpillar validate``: the case's own operator against an independent dense one.

Open cases: the dense compliance matrix vs the FFT operator (and one relaxed
increment in both modes) on a shrunken copy with the case's materials, thickness
included.  Periodic cases: the periodic FFT operator vs the periodic dense image
sum of :mod:`fftpillar._reference`, on the case's cell or a shrunken copy.  The
verdict line says PASS or FAIL with the tolerance and the measured value; FAIL
exits with status 4.
"""

import re

import numpy as np
import pytest

from fftpillar import cli, config, substrate, validate

from cases import TINY

# An explicit 46-site periodic cell (w_b = (5, 1), w_t = (4, 2)) on 2 a_b thick
# layers: small enough to be validated as it is (~2 s for the image sum).
SMALL_PERIODIC = (
    '[geometry]\nkind = "periodic"\nspacing = 20e-6\nradius = 4e-6\nheight = 16e-6\n'
    'supercell = [[5, 1], [4, 2]]\n[material]\nthickness = 40e-6\n[contact]\n'
    'law = "beam"\nh_c = 8e-6\n[drive]\ntravel = 1e-6\n[substrate]\nmode = "fft"\n')
VERDICT = re.compile(r"^(PASS|FAIL): largest relative difference (\S+) (<=|>) "
                     r"tolerance (\S+)$", re.M)


def _verdict(out):
    m = VERDICT.search(out)
    assert m, out
    return m.group(1), float(m.group(2)), float(m.group(4))


def _run(capsys, *argv):
    rc = cli.main(["validate", *map(str, argv)])
    return rc, capsys.readouterr().out


def test_periodic_case_checks_its_own_periodic_operator(tmp_path, capsys):
    p = tmp_path / "per.toml"
    p.write_text(SMALL_PERIODIC)
    rc, out = _run(capsys, p)
    assert rc == 0, out
    assert "periodic FFT operator vs the periodic dense image sum" in out
    assert "20 top + 26 bottom sites" in out and "4e-05 m (top)" in out
    assert "shrunken copy" not in out                # small enough as it is
    verdict, worst, tol = _verdict(out)
    # FFT (Ewald kernel) vs image sum: both to ~1e-15 of the kernel (measured
    # ~2e-15); the default tolerance is 1e-8
    assert verdict == "PASS" and worst < 1e-12 and tol == 1e-8


def test_open_case_keeps_its_thickness_and_relaxes_one_increment(tmp_path, capsys):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.replace("poisson = 0.5\n", "poisson = 0.5\nthickness = 1e-4\n"))
    rc, out = _run(capsys, p)
    assert rc == 0, out
    assert "dense vs FFT on 9 top + 36 bottom sites, thickness 0.0001 m (top)" in out
    assert "increment_u_rel" in out and "increment converged            True" in out
    verdict, worst, _ = _verdict(out)
    # operators to ~1e-14; the relaxed increment to the solver's ftol (1e-6 of the
    # default): measured 1.5e-11
    assert verdict == "PASS" and worst < 1e-9


def test_a_wrong_fft_operator_fails_with_status_4(tmp_path, capsys, monkeypatch):
    # An FFT operator 1e-6 too compliant: both modes of the check must see it.
    real = substrate.make_substrate

    class Off:
        def __init__(self, op):
            self.op = op

        def displacement(self, f):
            return self.op.displacement(f) * (1 + 1e-6)

        def force(self, u):
            return self.op.force(u) / (1 + 1e-6)

        def __getattr__(self, name):
            return getattr(self.op, name)

    def wrong(layer, material, *, radius, mode="dense", **kw):
        op = real(layer, material, radius=radius, mode=mode, **kw)
        return Off(op) if mode == "fft" else op

    monkeypatch.setattr(substrate, "make_substrate", wrong)
    for text in (SMALL_PERIODIC, TINY):
        p = tmp_path / "case.toml"
        p.write_text(text)
        rc, out = _run(capsys, p)
        verdict, worst, tol = _verdict(out)
        assert (rc, verdict) == (4, "FAIL"), out
        assert worst == pytest.approx(1e-6, rel=1e-3) and tol == 1e-8
        # a looser tolerance passes the same operator
        rc, out = _run(capsys, p, "--tol", "1e-5")
        assert rc == 0 and _verdict(out)[0] == "PASS"


def test_large_periodic_case_is_checked_on_a_shrunken_copy():
    # The periodic example (19089 sites, 1 mm layers) is shrunk to a cell of at most
    # 400 sites with the realised theta, lambda, and layers of 5 a_b: the dense image
    # sum of the full case would need a 38178^2 matrix and ~10^3 s of kernel sums.
    spec = config.load(config.example_path("periodic"))
    full = spec.interface()
    data, notes = validate._shrink_periodic(spec.data, full)
    small = config.from_dict(data, source="shrunk").interface()
    assert small.is_periodic and small.top.n_sites + small.bottom.n_sites <= 400
    assert small.top.n_sites + small.bottom.n_sites == 243          # (11,1) over (11,0)
    assert abs(small.theta - full.theta) < 0.02 and abs(small.lam - full.lam) < 0.01
    assert data["material"]["thickness"] == pytest.approx(5 * 20e-6)
    assert spec.data["material"]["thickness"] == 1e-3               # the case is untouched
    assert len(notes) == 2 and "243 sites" in notes[0] and "reduced" in notes[1]


@pytest.mark.slow
def test_periodic_example_validates(capsys):
    rc, out = _run(capsys, "--example", "periodic")
    assert rc == 0, out
    assert "cell shrunk from 19089 to 243 sites" in out
    verdict, worst, _ = _verdict(out)
    assert verdict == "PASS" and worst < 1e-12
