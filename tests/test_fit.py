"""fftpillar.fit: the quartic pair-law fit, the pair-data CSV and ``fftpillar fit-law``.

Every coefficient set here is SYNTHETIC (made-up humps with chosen roots); the
paper's fits are not public.
"""

import json
import warnings

import numpy as np
import pytest

from fftpillar import cli, config, fit
from fftpillar import io as fio
from fftpillar.contact import QuarticLaw

from cases import TINY_CORE

# SYNTHETIC laws: P(d) = c d (L - d)(d^2 + beta) (N, d in mm): one positive lobe
# (0, L), released past L.  (p1, p2, p3, p4) = c (-1, L, -beta, L beta).
SYNTH = {1.2: (0.002, 4.0, 2.0), 2.4: (0.003, 4.5, 2.5), 3.6: (0.004, 5.0, 3.0)}


def true_coefficients(c, L, beta):
    return np.array([-c, c * L, -c * beta, c * L * beta])


def synthetic_data(n=40, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    H, D, F = [], [], []
    for hc, (c, L, beta) in SYNTH.items():
        d = np.linspace(0.05, 0.95 * L, n)
        p = np.polyval([*true_coefficients(c, L, beta), 0.0], d)
        H += [hc] * n
        D += list(d)
        F += list(p + noise * rng.standard_normal(n))
    return np.array(H), np.array(D), np.array(F)


def test_exact_data_recovered_to_rounding():
    h, d, f = synthetic_data()
    with warnings.catch_warnings():
        warnings.simplefilter("error", fit.FitWarning)
        r = fit.fit_quartic(h, d, f)
    assert r.table[:, 0].tolist() == [1.2, 2.4, 3.6]
    for k, (c, L, beta) in enumerate(SYNTH.values()):
        true = true_coefficients(c, L, beta)
        # scaled design: condition number ~1e3, so ~1e-13 relative to the largest
        # coefficient term at the data's scale; 1e-10 leaves margin
        scale = np.abs(true) * L ** np.array([4, 3, 2, 1])
        assert np.all(np.abs(r.table[k, 1:] - true) * L ** np.array([4, 3, 2, 1])
                      <= 1e-10 * scale.max())
        assert r.r_squared[k] == pytest.approx(1.0, abs=1e-12)
        assert r.rms[k] <= 1e-14
        assert r.lobes[k][0] == 0.0 and r.lobes[k][1] == pytest.approx(L, rel=1e-9)
    # the table is what QuarticLaw takes
    law = QuarticLaw(h_c=2.4e-3 / 300, table=r.table)
    np.testing.assert_allclose(law.coefficients, r.table[1, 1:], rtol=1e-12)


# SYNTHETIC normal force per h_c: N(d) = q1 d^4 + ... + q4 d (N, d in mm), negative
# early in the encounter (as the balance formula's), positive later.
SYNTH_NORMAL = {1.2: (1e-4, -2e-4, 3e-3, -4e-3), 2.4: (2e-4, -3e-4, 4e-3, -6e-3),
                3.6: (3e-4, -5e-4, 6e-3, -9e-3)}


def normal_data(h, d):
    return np.array([np.polyval([*SYNTH_NORMAL[hc], 0.0], x) for hc, x in zip(h, d)])


def test_fitted_normal_force_reproduces_noiseless_input_through_pair_forces(tmp_path):
    # Done-when of issue 20, item 3: fit_quartic with normal_N returns a law whose
    # normal force reproduces noiseless input to 1e-8 (through pair_forces().normal).
    from fftpillar.contact import Pillars, pair_forces
    h, d, f = synthetic_data()
    n = normal_data(h, d)
    r = fit.fit_quartic(h, d, f, normal_N=n)
    assert r.normal_table.shape == r.table.shape == (3, 5)
    np.testing.assert_array_equal(r.normal_table[:, 0], r.table[:, 0])
    np.testing.assert_array_equal(r.table, fit.fit_quartic(h, d, f).table)  # unchanged
    alpha = 300.0
    pillars = Pillars(5e-6, 16e-6, 0.67e6, 0.5)
    core = TINY_CORE.replace('[contact]\nlaw = "beam"\nh_c = 8e-6\n', "")
    for k, hc in enumerate(r.table[:, 0]):
        sel = h == hc
        delta_y = d[sel] * 1e-3 / alpha                     # m, simulation scale
        rel = np.stack([np.zeros(sel.sum()), delta_y - 2 * pillars.radius], axis=1)
        h_c = hc * 1e-3 / alpha
        api = QuarticLaw(h_c=h_c, table=r.table, alpha=alpha, normal_table=r.normal_table)
        toml = fit.law_toml(r, alpha=alpha, h_c=h_c)
        case = tmp_path / f"case{k}.toml"
        case.write_text(core + "\n" + toml)
        from_file = config.load(case).law
        np.testing.assert_array_equal(from_file.normal_table, r.normal_table)
        for law in (api, from_file):
            pf = pair_forces(law, rel, pillars)
            on = pf.engaged
            assert on.mean() > 0.9                          # the data lie on the lobe
            # scaled back to the fit scale: N_mm = alpha^2 N; the noiseless fit is
            # exact to rounding (~1e-13), 1e-8 is the requirement
            np.testing.assert_allclose(pf.normal[on] * alpha**2, n[sel][on], rtol=1e-8,
                                       atol=1e-8 * np.abs(n[sel]).max())
            assert np.all(pf.normal[~on] == 0)
    # where the normal table is used, the balance's mu plays no part
    a = QuarticLaw(h_c=2.4e-3 / alpha, table=r.table, normal_table=r.normal_table, mu=0.0)
    b = QuarticLaw(h_c=2.4e-3 / alpha, table=r.table, normal_table=r.normal_table, mu=0.9)
    rel = np.array([[0.0, 3e-3 / alpha - 1e-5]])
    assert pair_forces(a, rel, pillars).normal == pair_forces(b, rel, pillars).normal


def test_normal_fit_is_unconstrained_and_validated():
    h, d, f = synthetic_data()
    with warnings.catch_warnings():
        warnings.simplefilter("error", fit.FitWarning)     # negative N does not warn
        r = fit.fit_quartic(h, d, f, normal_N=-np.abs(normal_data(h, d)) - 1.0)
    assert r.normal.warnings == ()
    with pytest.raises(ValueError, match="normal_N"):
        fit.fit_quartic(h, d, f, normal_N=np.ones(3))
    with pytest.raises(ValueError, match="normal_table"):
        QuarticLaw(h_c=2.4e-3 / 300, table=r.table, normal_table=np.ones((2, 4)))
    with pytest.raises(ValueError, match="normal_table's range"):
        QuarticLaw(h_c=2.4e-3 / 300, table=r.table, normal_table=r.normal_table[:1])
    assert fit.fit_quartic(h, d, f).normal_table is None


def test_noisy_data_recovered_within_the_noise():
    sigma = 2e-3  # N, about 4 % of the hump height
    n = 40
    h, d, f = synthetic_data(n=n, noise=sigma, seed=12)
    r = fit.fit_quartic(h, d, f)
    for k, (c, L, beta) in enumerate(SYNTH.values()):
        true = true_coefficients(c, L, beta)
        # Gaussian noise: each fitted coefficient is unbiased with the reported
        # standard error (t distribution, 36 dof); |error| <= 4 stderr fails with
        # probability < 3e-4 per coefficient.
        assert np.all(np.abs(r.table[k, 1:] - true) <= 4 * r.stderr[k]), (
            r.table[k, 1:], true, r.stderr[k])
        # the residual variance is sigma^2 chi2(n - 4)/(n - 4): for 36 dof the
        # 99.9 % interval of rms^2 n / sigma^2 / (n-4) is about [0.45, 1.75]
        ratio = r.rms[k] ** 2 * n / (n - 4) / sigma**2
        assert 0.45 <= ratio <= 1.75
        # and the stderr agrees with the one computed from the true sigma
        x = d[h == list(SYNTH)[k]]
        A = x[:, None] ** np.array([4, 3, 2, 1])[None, :]
        se_true = sigma * np.sqrt(np.diag(np.linalg.inv(A.T @ A)))
        np.testing.assert_allclose(r.stderr[k], se_true, rtol=0.5)
        assert r.r_squared[k] > 0.98
        # the fitted curve: its prediction error has sd <= ~sigma sqrt(4 / n) * 2
        # (edges of the range) ~ 0.6 sigma, so its maximum over the range stays
        # below 1.5 sigma (about 2.5 sd)
        grid = np.linspace(0.0, 0.95 * L, 400)
        err = r.evaluate(k, grid) - np.polyval([*true, 0.0], grid)
        assert np.max(np.abs(err)) <= 1.5 * sigma
        assert r.lobes[k][1] == pytest.approx(L, rel=0.02)


def test_weights_reproduce_a_subset_fit():
    h, d, f = synthetic_data(noise=1e-3, seed=3)
    w = np.ones_like(f)
    w[::2] = 0.0
    a = fit.fit_quartic(h, d, f, weights=w)
    keep = w > 0
    b = fit.fit_quartic(h[keep], d[keep], f[keep])
    np.testing.assert_allclose(a.table, b.table, rtol=1e-9, atol=1e-15)


def test_warnings_negative_and_short_lobe():
    # SYNTHETIC: P = 0.01 d (d - 1)(d - 3)(d + 1): lobe (0, 1), negative on (1, 3)
    coef = 0.01 * np.array([1.0, -3.0, -1.0, 3.0])
    d = np.linspace(0.1, 4.0, 20)
    f = np.polyval([*coef, 0.0], d)
    with pytest.warns(fit.FitWarning) as rec:
        r = fit.fit_quartic(np.full(20, 2.0), d, f)
    msgs = [str(w.message) for w in rec]
    assert any("negative inside the measured range" in m for m in msgs)
    assert any("lobe" in m and "ends at delta = 1 mm" in m for m in msgs)
    assert len(r.warnings) == 2


@pytest.mark.parametrize("h, d, f, match", [
    ([1.0] * 5, [0.1, 0.2, 0.3, 0.4, np.nan], [0.1] * 5, "delta_mm: point 4"),
    ([1.0] * 4, [0.1, 0.2, 0.3, 0.4], [0.1] * 4, "h_c_mm = 1.0: got 4 points"),
    ([1.0] * 4 + [-1.0], [0.1, 0.2, 0.3, 0.4, 0.5], [0.1] * 5, "h_c_mm: point 4"),
    ([1.0] * 5, [0.1] * 5, [0.1] * 5, "distinct non-zero delta"),
    ([1.0] * 5, [0.1, 0.2, 0.3, 0.4], [0.1] * 5, "delta_mm: got 4 values"),
])
def test_bad_arrays(h, d, f, match):
    with pytest.raises(ValueError, match=match):
        fit.fit_quartic(h, d, f)


# ------------------------------------------------------------------- CSV + CLI
def write_csv(path, h, d, f, normal=None, extra=True):
    cols = ["h_c_mm", "delta_mm", "force_N"] + (["normal_force_N"] if normal is not None
                                                  else []) + (["note"] if extra else [])
    lines = ["# SYNTHETIC single-pair data, for tests only", ",".join(cols)]
    for k in range(len(h)):
        row = [repr(float(h[k])), repr(float(d[k])), repr(float(f[k]))]
        if normal is not None:
            row.append(repr(float(normal[k])))
        if extra:
            row.append("x")
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")


def test_fit_law_cli_writes_a_law_that_runs(tmp_path, capsys):
    h, d, f = synthetic_data(noise=1e-3, seed=5)
    data = tmp_path / "pairs.csv"
    write_csv(data, h, d, f, normal=0.3 * f)
    out = tmp_path / "fit"
    assert cli.main(["fit-law", str(data), "-o", str(out)]) == 0
    for name in ("law.toml", "law.csv", "fit.json", "fit.png"):
        assert (out / name).exists(), name
    assert (out / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((out / "fit.json").read_text())
    assert [row["h_c_mm"] for row in report["force"]["fits"]] == [1.2, 2.4, 3.6]
    assert "normal_force" in report and len(report["normal_force"]["fits"]) == 3
    direct = fit.fit_quartic(h, d, f)
    np.testing.assert_array_equal(
        np.array([[row["h_c_mm"], *row["coefficients"]] for row in report["force"]["fits"]]),
        direct.table)
    # pasted: the [contact] table replaces the run file's own
    core = TINY_CORE.replace('[contact]\nlaw = "beam"\nh_c = 8e-6\n', "")
    assert "[contact]" not in core
    case = tmp_path / "case.toml"
    case.write_text(core + "\n" + (out / "law.toml").read_text())
    spec = config.load(case)
    np.testing.assert_array_equal(spec.law.table, direct.table)
    assert cli.main(["run", str(case), "-o", str(tmp_path / "run"), "-q"]) == 0
    s = fio.read_summary(tmp_path / "run")
    assert s["status"] == "complete" and s["contact"]["law"] == "quartic"
    # included: the CSV table by path
    case2 = tmp_path / "case2.toml"
    law = (out / "law.toml").read_text().split("table = [")[0]
    case2.write_text(core + "\n" + law + f'table = "{out.name}/law.csv"\n')
    spec2 = config.load(case2)
    np.testing.assert_array_equal(spec2.law.table, direct.table)
    # the normal column: normal_table in law.toml and normal.csv, as fit_quartic's
    with_n = fit.fit_quartic(h, d, f, normal_N=0.3 * f)
    np.testing.assert_array_equal(spec.law.normal_table, with_n.normal_table)
    case3 = tmp_path / "case3.toml"
    case3.write_text(core + "\n" + law + f'table = "{out.name}/law.csv"\n'
                     f'normal_table = "{out.name}/normal.csv"\n')
    spec3 = config.load(case3)
    np.testing.assert_array_equal(spec3.law.normal_table, with_n.normal_table)
    assert out / "normal.csv" in spec3.referenced_files()


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("force_N", "forse_N"), "column 'force_N' missing"),
    (lambda t: t.replace("0.05,", "nan,", 1), "line 3: column delta_mm is 'nan'"),
    (lambda t: t.replace("\n1.2,", "\n-1.2,", 1), "line 3: column h_c_mm is '-1.2'"),
    (lambda t: "\n".join(line for line in t.splitlines()
                         if not line.startswith("3.6,")) + "\n3.6,1.0,0.1,x\n",
     "h_c_mm = 3.6 has 1 points"),
])
def test_fit_law_bad_data_one_line(tmp_path, capsys, edit, match):
    h, d, f = synthetic_data(n=6)
    data = tmp_path / "pairs.csv"
    write_csv(data, h, d, f)
    data.write_text(edit(data.read_text()))
    assert cli.main(["fit-law", str(data), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1, err
