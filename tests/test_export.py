"""fftpillar export: every snapshot through ase (extxyz) and meshio (vtu), read back.

The files are read back with the same libraries and compared with the run's own
fields.npz (positions, displacements, relative shear) and with forces recomputed
here through the model (``Model.contact``, an independent path to the pair forces
from the export's own search); tests skip cleanly when ase or meshio is missing.
"""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import export
from fftpillar.cli import main

CASE = """
[geometry]
kind = "periodic"
spacing = 20e-6
radius = 5e-6
height = 16e-6
theta_deg = 5.0
lam = 1.0
tol = 1e-3
repeat = 2
[material]
shear_modulus = 0.67e6
poisson = 0.5
thickness = 1e-3
[contact]
law = "bending"
h_c = 8e-6
[drive]
travel = 2e-6
step = 1e-6
[substrate]
mode = "fft"
[output]
snapshot_every = 1
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    (d / "case.toml").write_text(CASE)
    assert main(["run", str(d / "case.toml"), "-o", str(d / "run"), "-q"]) == 0
    return d / "run"


def _reference(run_dir):
    """Per snapshot: positions (reduced into the cell), u/v, forces from the Model."""
    run = fp.load_run(run_dir)
    iface = run.spec.interface()
    model = fp.Model(iface, run.spec.law, run.spec.material, mode="fft")
    cell = iface.top.cell_vectors
    out = []
    for k, idx in enumerate(run.fields["snapshot_index"]):
        y = float(run.fields["snapshot_drive"][k])
        u, v = run.fields["u"][k], run.fields["v"][k]
        cs = model.contact(u, v, y, sense=1)
        x = np.concatenate([iface.top.positions + y * iface.direction + u,
                            iface.bottom.positions + v])
        frac = x @ np.linalg.inv(cell).T
        x = x - np.floor(frac) @ cell.T
        out.append({"increment": int(idx), "x": x, "disp": np.concatenate([u, v]),
                    "force": np.concatenate([cs.force_top, cs.force_bottom]),
                    "rel": run.fields["relative_shear"][k], "n": iface.top.n_sites,
                    "flag": fp.dislocations(run, int(idx), glide=False).flag,
                    "height": iface.height})
    return out


def test_extxyz_round_trip(run_dir):
    ase_io = pytest.importorskip("ase.io")
    assert main(["export", str(run_dir), "--format", "extxyz"]) == 0
    images = ase_io.read(str(run_dir / "export" / "pillars.extxyz"), index=":")
    ref = _reference(run_dir)
    assert len(images) == len(ref) == 3
    L, F = export.LENGTH_SCALE, export.FORCE_SCALE
    for atoms, r in zip(images, ref):
        n = r["n"]
        assert atoms.info["increment"] == r["increment"]
        assert atoms.info["length_unit"] == "um"
        # extxyz writes 8 decimals of µm (1e-14 m) and of µN (1e-14 N)
        assert atoms.positions[:, :2] / L == pytest.approx(r["x"], abs=1e-13)
        assert np.all(atoms.positions[:n, 2] == pytest.approx(r["height"] * L))
        assert np.all(atoms.positions[n:, 2] == 0)
        assert atoms.arrays["displacement"][:, :2] / L == pytest.approx(r["disp"], abs=1e-13)
        assert atoms.arrays["force"][:, :2] / F == pytest.approx(r["force"], abs=1e-13)
        assert atoms.arrays["relative_shear"][:n] / L == pytest.approx(r["rel"], abs=1e-13)
        assert np.array_equal(atoms.arrays["dislocation"][:n], r["flag"])
        assert np.array_equal(atoms.arrays["layer"], np.r_[np.ones(n), np.zeros(len(atoms) - n)])
        assert list(atoms.pbc) == [True, True, False]
    # the forces balance (Newton's third law on every pair): zero net force
    assert np.abs(images[-1].arrays["force"].sum(axis=0)).max() < 1e-9


def test_vtu_round_trip(run_dir):
    meshio = pytest.importorskip("meshio")
    assert main(["export", str(run_dir), "--format", "vtu"]) == 0
    ref = _reference(run_dir)
    L, F = export.LENGTH_SCALE, export.FORCE_SCALE
    for r in ref:
        mesh = meshio.read(str(run_dir / "export" / f"pillars_{r['increment']:06d}.vtu"))
        n = r["n"]
        # VTU stores binary float64: the round trip is exact up to the unit scale
        assert mesh.points[:, :2] / L == pytest.approx(r["x"], rel=1e-14, abs=1e-18)
        pd = mesh.point_data
        assert pd["force"][:, :2] / F == pytest.approx(r["force"], rel=1e-12, abs=1e-18)
        assert pd["displacement"][:, :2] / L == pytest.approx(r["disp"], rel=1e-14, abs=1e-18)
        assert np.array_equal(pd["dislocation"][:n], r["flag"])
        assert int(np.sum(pd["contacts"])) % 2 == 0          # each pair counted twice
        assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == len(mesh.points)


def test_errors(run_dir, monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="format"):
        export.export_run(run_dir, "pdb")
    import sys
    monkeypatch.setitem(sys.modules, "meshio", None)      # import meshio -> ImportError
    with pytest.raises(ValueError, match=r'pip install "fftpillar\[export\]"'):
        export.export_run(run_dir, "vtu")
    with pytest.raises(ValueError, match="curve.csv"):
        export.export_run(tmp_path, "extxyz")
