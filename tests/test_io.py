"""Atomic writes, curve CSV, checkpoints (with fallback), fields."""

import json
import math
import os

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import io as fio
from fftpillar.sliding import State


def curve(n, seed=0):
    rng = np.random.default_rng(seed)
    return {"index": list(range(n)), "drive": list(rng.random(n) * 1e-5),
            "shear_stress": list(rng.standard_normal(n) * 1e3),
            "substrate_shear_stress": list(rng.standard_normal(n)),
            "normal_stress": list(rng.standard_normal(n)),
            "n_contacts": list(rng.integers(0, 10, n)),
            "iterations": list(rng.integers(0, 99, n)),
            "residual": list(rng.random(n) * 1e-10), "converged": [True] * (n - 1) + [False],
            "seconds": list(rng.random(n)), "messages": ["converged"] * n}


def state(index, n=4, m=6, seed=1):
    rng = np.random.default_rng(seed)
    return State(index, rng.random((n, 2)), rng.random((m, 2)), rng.random((n, 2)),
                 rng.random((m, 2)))


def test_atomic_write_replaces_and_leaves_no_temp_files(tmp_path):
    p = tmp_path / "a.txt"
    fio.write_text(p, "one")
    fio.write_text(p, "two")
    assert p.read_text() == "two"
    assert os.listdir(tmp_path) == ["a.txt"]
    mode = p.stat().st_mode & 0o777
    assert mode & 0o044  # not the 0600 of mkstemp: readable like an ordinary file


def test_atomic_write_failure_keeps_the_old_file(tmp_path):
    p = tmp_path / "a.bin"
    fio.write_bytes(p, b"old")
    with pytest.raises(RuntimeError):
        with fio.atomic_open(p, "wb") as f:
            f.write(b"partial")
            raise RuntimeError("crash mid-write")
    assert p.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["a.bin"]


def test_curve_csv_round_trips_exactly(tmp_path):
    c = curve(7)
    c["shear_stress"][2] = math.nan  # a failed increment
    fio.write_curve(tmp_path / "curve.csv", c)
    back = fio.read_curve(tmp_path / "curve.csv")
    assert list(back) == list(fio.CURVE_COLUMNS)
    for name in fio.CURVE_COLUMNS:
        np.testing.assert_array_equal(back[name], np.asarray(c[name]))
    assert back["converged"].dtype == bool and back["index"].dtype == np.int64
    # the same numbers give the same bytes
    assert fio.curve_text(c) == fio.curve_text({k: list(v) for k, v in c.items()})


def test_checkpoint_keeps_previous_and_falls_back_on_a_truncated_file(tmp_path):
    c = curve(5)
    fio.write_checkpoint(tmp_path, state(4), c, meta={"fingerprint": "abc"})
    c6 = curve(7)
    fio.write_checkpoint(tmp_path, state(6, seed=2), c6, meta={"fingerprint": "abc"})
    assert (tmp_path / fio.CHECKPOINT_PREV).exists()
    ck = fio.read_checkpoint(tmp_path)
    assert ck.index == 6 and ck.warning is None and ck.meta["fingerprint"] == "abc"
    np.testing.assert_array_equal(ck.u, state(6, seed=2).u)
    assert ck.curve["messages"] == c6["messages"]
    np.testing.assert_array_equal(ck.curve["drive"], c6["drive"])
    s = ck.state()
    assert isinstance(s, State) and s.index == 6
    # truncate the newest checkpoint mid-file: the previous one is used, with a warning
    data = (tmp_path / fio.CHECKPOINT).read_bytes()
    (tmp_path / fio.CHECKPOINT).write_bytes(data[: len(data) // 2])
    ck = fio.read_checkpoint(tmp_path)
    assert ck.index == 4 and "checkpoint.npz" in ck.warning
    (tmp_path / fio.CHECKPOINT_PREV).write_bytes(b"garbage")
    with pytest.raises(ValueError, match="no readable checkpoint"):
        fio.read_checkpoint(tmp_path)


def test_checkpoint_rejects_curve_state_mismatch(tmp_path):
    fio.write_checkpoint(tmp_path, state(3), curve(5), meta={})
    with pytest.raises(ValueError, match="no readable checkpoint"):
        fio.read_checkpoint(tmp_path)


def test_json_writes_non_finite_as_null(tmp_path):
    fio.write_json(tmp_path / "s.json", {"a": math.inf, "b": np.float64(1.5),
                                         "c": np.arange(2)})
    assert json.loads((tmp_path / "s.json").read_text()) == {"a": None, "b": 1.5,
                                                             "c": [0, 1]}


def test_snapshots_and_fields(tmp_path):
    iface = fp.Interface.open((2, 2), (3, 3), 20e-6, radius=5e-6, height=16e-6)
    rng = np.random.default_rng(0)
    snaps = {}
    for k in (0, 2, 4):
        u, v, r = rng.random((4, 2)), rng.random((9, 2)), rng.random(4)
        fio.write_snapshot(tmp_path, k, 1e-6 * k, u, v, r)
        snaps[k] = {"drive": 1e-6 * k, "u": u, "v": v, "relative_shear": r}
    got = fio.read_snapshots(tmp_path, upto=2)
    assert sorted(got) == [0, 2]
    fio.write_fields(tmp_path / "fields.npz", fio.read_snapshots(tmp_path), iface,
                     seconds=[0.1, 0.2], messages=["a", "b"], metadata={"x": 1})
    f = fio.read_fields(tmp_path)
    assert f["snapshot_index"].tolist() == [0, 2, 4]
    np.testing.assert_array_equal(f["u"][1], snaps[2]["u"])
    np.testing.assert_array_equal(f["top_positions"], iface.top.positions)
    assert f["metadata"] == {"x": 1} and f["messages"].tolist() == ["a", "b"]
    assert not bool(f["periodic"]) and np.isnan(f["cell"]).all()
    fio.remove_snapshots(tmp_path)
    assert not (tmp_path / fio.SNAPSHOT_DIR).exists()


# ------------------------------------------------------- self-describing results
def test_curve_header_carries_the_units_and_old_headers_read_back(tmp_path):
    c = curve(4)
    p = tmp_path / "curve.csv"
    fio.write_curve(p, c)
    header = p.read_text().splitlines()[0]
    assert header == ("index,drive_m,shear_stress_Pa,substrate_shear_stress_Pa,"
                      "normal_stress_Pa,n_contacts,iterations,residual_N,converged")
    new = fio.read_curve(p)
    old = tmp_path / "old.csv"                     # fftpillar 0.1: no units
    old.write_text(",".join(fio.CURVE_COLUMNS) + "\n"
                   + "\n".join(p.read_text().splitlines()[1:]) + "\n")
    back = fio.read_curve(old)
    assert list(back) == list(new) == list(fio.CURVE_COLUMNS)
    for name in fio.CURVE_COLUMNS:
        np.testing.assert_array_equal(back[name], new[name])
    np.testing.assert_array_equal(new["drive"], np.asarray(c["drive"]))


def test_summary_has_units_and_writes_infinity_explicitly(tmp_path):
    from fftpillar import cli
    from cases import TINY
    case = tmp_path / "t.toml"
    case.write_text(TINY + "[bottom_material]\nshear_modulus = 1e6\npoisson = 0.4\n"
                    "thickness = 1e-3\n")
    out = tmp_path / "out"
    assert cli.main(["run", str(case), "-o", str(out), "-q"]) == 0
    text = (out / "summary.json").read_text()
    s = json.loads(text)
    assert s["material"]["thickness"] == "inf"                # TINY: a half-space
    assert s["bottom_material"] == {"shear_modulus": 1e6, "poisson": 0.4,
                                    "thickness": 1e-3}
    u = s["units"]
    assert u["stress"] == "Pa" and u["friction_stress"] == "Pa" and u["length"] == "m"
    assert u["material"]["thickness"].startswith("m") and u["geometry"]["theta_deg"] == "deg"
    assert set(u["curve.csv"]) == set(fio.CSV_HEADER)
    assert u["curve.csv"]["shear_stress_Pa"] == "Pa"


def test_load_run_gives_back_the_slide_result_fields_and_spec(tmp_path):
    from fftpillar import cli, config
    from cases import TINY
    case = tmp_path / "t.toml"
    case.write_text(TINY)
    out = tmp_path / "out"
    assert cli.main(["run", str(case), "-o", str(out), "-q"]) == 0
    r = fp.load_run(out)
    assert isinstance(r, fp.SlideResult) and r.stopped is None
    assert all("not stored in curve.csv" in note for note in r.notes), r.notes
    # the same numbers as the library's own slide of the same case
    spec = config.load(case)
    ref = fp.slide(spec.interface(), spec.law, spec.material, spec.drive,
                   relaxation=spec.relaxation, snapshot_every=2)
    for name in ("drive", "shear_stress", "normal_stress", "residual", "n_contacts"):
        np.testing.assert_array_equal(getattr(r, name), getattr(ref, name))
    assert r.friction_stress() == ref.friction_stress()
    assert sorted(r.snapshots) == sorted(ref.snapshots) == [0, 2, 4, 6, 8]
    for k in r.snapshots:
        np.testing.assert_array_equal(r.snapshots[k]["u"], ref.snapshots[k]["u"])
    np.testing.assert_array_equal(r.final.v, ref.final.v)
    assert r.spec.geometry == spec.geometry and r.summary["status"] == "complete"
    assert r.fields["top_positions"].shape == (9, 2) and r.messages == ref.messages
    # a run in progress: no summary yet, stopped says so
    part = tmp_path / "part"
    assert cli.main(["run", str(case), "-o", str(part), "-q", "--max-increments",
                     "3"]) == 0
    p = fp.load_run(part)
    assert len(p.drive) == 3 and "max-increments" in p.stopped
    with pytest.raises(ValueError, match="holds no curve.csv"):
        fp.load_run(tmp_path)
