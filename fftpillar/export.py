"""Export the snapshots of a run for OVITO (extended XYZ) and ParaView (VTU).

``fftpillar export OUTDIR --format extxyz|vtu`` writes every snapshot of
``fields.npz`` with, per pillar (both layers): the current position, the base
displacement (u on the top layer, v on the bottom one), the pillar force on the
base, the relative shear displacement (top; 0 on the bottom), the contact state
(the number of active pairs and of engaged ones) and the dislocation flag of
:mod:`fftpillar.dislocations` (bit k: inside a core band of component k; top
pillars only).

The files are written by ase (``ase.io.write``, format ``extxyz``, one
multi-frame file ``export/pillars.extxyz``, which OVITO reads as a trajectory)
and by meshio (one ``export/pillars_<increment>.vtu`` per snapshot, vertex
cells; ParaView opens the numbered series as one time series).  Both are
optional dependencies: ``pip install "fftpillar[export]"``.

Notes
-----
*Units and layout.*  Lengths are written in micrometres and forces in
micronewtons (SI numbers of 1e-5 m confuse visualisation tools' defaults); each frame states them
(``length_unit``, ``force_unit`` in the extxyz comment line, field data in the
VTU files).  Points are 3-D: the bottom bases at z = 0, the top bases at
z = ``height`` (the pillar height h_p), so that the two layers do not overlap.
Periodic runs are reduced into their supercell, written as the extxyz cell
(periodic in x and y).  Per-point arrays: ``layer`` (0 bottom, 1 top),
``displacement`` (3), ``force`` (3), ``relative_shear``, ``contacts``,
``engaged``, ``dislocation``, ``radius``.

The pillar forces are recomputed from the stored equilibrium with the run's pair
law (:func:`fftpillar.laws.pair_forces` on the pairs of
:func:`fftpillar.contact.find_pairs`; the laws are functions of the current
positions and the sliding sense, which is the sign of the drive step); at
equilibrium they balance the substrate forces.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np

from . import contact
from . import io as fio
from .dislocations import dislocations

__all__ = ["FORMATS", "LENGTH_SCALE", "FORCE_SCALE", "export_run", "frames"]

#: Export formats and the optional library that writes each.
FORMATS = {"extxyz": "ase", "vtu": "meshio"}
#: Lengths are written in micrometres: value in file = value in m * LENGTH_SCALE.
LENGTH_SCALE = 1e6
#: Forces are written in micronewtons: value in file = value in N * FORCE_SCALE.
FORCE_SCALE = 1e6
EXPORT_DIR = "export"


def _require(module: str):
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ValueError(f"format: writing it needs {module.split('.')[0]}, which is not "
                         "installed; install the export extra: "
                         "pip install \"fftpillar[export]\"") from None


def _into_cell(x, cell):
    frac = x @ np.linalg.inv(cell).T
    return x - np.floor(frac) @ cell.T


def frames(outdir):
    """The per-pillar arrays of every snapshot of a run (what :func:`export_run` writes).

    Parameters
    ----------
    outdir : str or Path
        A run's output folder with ``fields.npz`` (and ``run.toml`` for the law).

    Yields
    ------
    dict
        ``increment``, ``drive`` (m), ``positions`` (N+M, 2) m (top first),
        ``displacement`` (N+M, 2) m, ``force`` (N+M, 2) N, ``relative_shear``
        (N+M,) m, ``contacts`` and ``engaged`` (N+M,) int, ``dislocation``
        (N+M,) int, ``layer`` (N+M,) int (1 top, 0 bottom), ``cell`` (2, 2) m or
        None, ``height`` (m), ``radius`` (m).
    """
    from .runner import load_run
    outdir = Path(outdir)
    run = load_run(outdir)
    if not run.fields or len(run.fields["snapshot_index"]) == 0:
        raise ValueError(f"outdir: {str(outdir)!r} holds no snapshots (fields.npz); "
                         "expected a run with [output] snapshot_every")
    if run.spec is None:
        raise ValueError(f"outdir: {str(outdir)!r}: run.toml could not be read "
                         f"({'; '.join(run.notes)}); the pair law is needed for forces")
    spec = run.spec
    iface = spec.interface()
    fields = run.fields
    pillars = spec.pillars()
    n, m = iface.top.n_sites, iface.bottom.n_sites
    e_s = iface.direction
    cell = iface.top.cell_vectors if iface.is_periodic else None
    drive_all = np.asarray(run.drive, dtype=float)
    h_c = fio.read_curve(outdir / "curve.csv").get("h_c")
    for s, index in enumerate(fields["snapshot_index"].tolist()):
        y = float(fields["snapshot_drive"][s])
        u, v = fields["u"][s], fields["v"][s]
        x_top = iface.top.positions + y * e_s + u
        x_bot = iface.bottom.positions + v
        step = drive_all[index] - drive_all[index - 1] if 0 < index < len(drive_all) else 1.0
        sense = -1 if step < 0 else 1
        i, j, rel = contact.find_pairs(x_top, x_bot, iface.bottom, 2 * iface.radius)
        law = spec.law
        if h_c is not None and index < len(h_c):      # load control: h_c per increment
            law = dataclasses.replace(law, h_c=float(h_c[index]))
        pf = contact.pair_forces(law, rel, pillars, direction=e_s, sense=sense)
        f_top, f_bot = contact.assemble(i, j, pf.force, n, m)
        act, eng = pf.active, pf.engaged & pf.active
        flag = dislocations(run, int(index), glide=False).flag
        pos = np.concatenate([x_top, x_bot])
        if cell is not None:
            pos = _into_cell(pos, cell)
        yield {
            "increment": int(index), "drive": y, "positions": pos,
            "displacement": np.concatenate([u, v]),
            "force": np.concatenate([f_top, f_bot]),
            "relative_shear": np.concatenate([fields["relative_shear"][s], np.zeros(m)]),
            "contacts": np.concatenate([np.bincount(i[act], minlength=n),
                                        np.bincount(j[act], minlength=m)]),
            "engaged": np.concatenate([np.bincount(i[eng], minlength=n),
                                       np.bincount(j[eng], minlength=m)]),
            "dislocation": np.concatenate([flag, np.zeros(m, dtype=np.int64)]),
            "layer": np.concatenate([np.ones(n, np.int64), np.zeros(m, np.int64)]),
            "cell": cell, "height": float(iface.height), "radius": float(iface.radius),
        }


def _xyz(frame):
    p = frame["positions"] * LENGTH_SCALE
    z = np.where(frame["layer"] == 1, frame["height"] * LENGTH_SCALE, 0.0)
    return np.column_stack([p, z])


def _vec3(a, scale):
    return np.column_stack([np.asarray(a) * scale, np.zeros(len(a))])


def _point_arrays(frame) -> dict:
    return {
        "layer": frame["layer"].astype(np.int64),
        "displacement": _vec3(frame["displacement"], LENGTH_SCALE),
        "force": _vec3(frame["force"], FORCE_SCALE),
        "relative_shear": frame["relative_shear"] * LENGTH_SCALE,
        "contacts": frame["contacts"].astype(np.int64),
        "engaged": frame["engaged"].astype(np.int64),
        "dislocation": frame["dislocation"].astype(np.int64),
        "radius": np.full(len(frame["layer"]), frame["radius"] * LENGTH_SCALE),
    }


def export_run(outdir, fmt: str = "extxyz") -> list:
    """Write every snapshot of a run for OVITO or ParaView (module docstring).

    Parameters
    ----------
    outdir : str or Path
        A run's output folder.
    fmt : {"extxyz", "vtu"}
        ``extxyz``: ``OUTDIR/export/pillars.extxyz`` (ase); ``vtu``:
        ``OUTDIR/export/pillars_<increment>.vtu`` (meshio).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ValueError
        For an unknown format, a missing optional library (naming
        ``pip install "fftpillar[export]"``) or a run without snapshots.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format: got {fmt!r}; expected one of {sorted(FORMATS)}")
    lib = _require(FORMATS[fmt])
    snapshots = frames(outdir)
    first = next(snapshots)                   # a run with snapshots, before any write
    snapshots = itertools.chain([first], snapshots)
    folder = Path(outdir) / EXPORT_DIR
    folder.mkdir(exist_ok=True)
    units = {"length_unit": "um", "force_unit": "uN"}
    if fmt == "extxyz":
        from ase import Atoms
        ase_io = _require("ase.io")
        images = []
        for fr in snapshots:
            arrays = _point_arrays(fr)
            cell = np.zeros((3, 3))
            pbc = False
            if fr["cell"] is not None:
                cell[:2, :2] = fr["cell"].T * LENGTH_SCALE      # rows are cell vectors
                cell[2, 2] = 2 * fr["height"] * LENGTH_SCALE
                pbc = [True, True, False]
            symbols = np.where(fr["layer"] == 1, "C", "Si")   # top / bottom for OVITO
            atoms = Atoms(symbols=symbols.tolist(), positions=_xyz(fr), cell=cell, pbc=pbc)
            for name, value in arrays.items():
                atoms.new_array(name, value)
            atoms.info.update(units, increment=fr["increment"],
                              drive_um=fr["drive"] * LENGTH_SCALE)
            images.append(atoms)
        path = folder / "pillars.extxyz"
        tmp = folder / ".pillars.extxyz.tmp"
        ase_io.write(str(tmp), images, format="extxyz")
        tmp.replace(path)
        return [path]
    paths = []
    for fr in snapshots:
        pts = _xyz(fr)
        mesh = lib.Mesh(pts, [("vertex", np.arange(len(pts)).reshape(-1, 1))],
                        point_data=_point_arrays(fr),
                        field_data={"increment": np.array([fr["increment"]]),
                                    "drive_um": np.array([fr["drive"] * LENGTH_SCALE])})
        path = folder / f"pillars_{fr['increment']:06d}.vtu"
        tmp = folder / f".pillars_{fr['increment']:06d}.tmp.vtu"
        lib.write(str(tmp), mesh, file_format="vtu")
        tmp.replace(path)
        paths.append(path)
    return paths
