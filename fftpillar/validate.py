"""The check behind ``fftpillar validate``: a case's substrate operator against a dense one.

:func:`validate_case` builds a small copy of a case (open patches shrunk to at
most :data:`_VALIDATE_MAX_SITES` sites per layer; periodic cells and thick layers
shrunk by :func:`_shrink_periodic`) and compares the case's own operator with an
independent dense reference: the dense compliance matrix for open cases
(:class:`fftpillar.substrate.DenseSubstrate`), the brute-force real-space image sum
for periodic ones (:mod:`fftpillar._reference`).  It returns the relative
differences; the command line (:mod:`fftpillar.commands`) prints them and
decides PASS or FAIL.  Nothing here prints.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import config, sliding

__all__ = ["validate_case"]

_VALIDATE_MAX_SITES = 1000
#: Periodic cases: most sites (n_top + n_bottom) of the cell the dense image sum is
#: built for, and the thickest layer, in bottom spacings, whose image sum stays
#: affordable (its cost grows like h^2: ~10 s at 5 a_b on one core, measured).
_VALIDATE_PERIODIC_SITES = 400
_VALIDATE_MAX_THICKNESS = 5.0


def _shrink(data: dict) -> dict:
    """A copy of an open case's data small enough for the dense mode (same layers)."""
    import copy
    d = copy.deepcopy(data)
    g = d["geometry"]
    nb = int(np.prod(g["bottom_shape"]))
    nt = int(np.prod(g["top_shape"]))
    s = math.sqrt(_VALIDATE_MAX_SITES / max(nb, nt))
    if s < 1:
        g["bottom_shape"] = [max(1, int(n * s)) for n in g["bottom_shape"]]
        g["top_shape"] = [max(1, int(n * s)) for n in g["top_shape"]]
    return d


def _shrink_periodic(data: dict, iface) -> tuple[dict, list]:
    """A periodic case's data with a cell and layers small enough for the image sum.

    The cell is kept when it has at most :data:`_VALIDATE_PERIODIC_SITES` sites;
    otherwise the smallest commensurate cell of the case's realised theta and
    lambda within that budget is used (any strain: the operator, not the
    geometry, is checked).  Thicknesses above :data:`_VALIDATE_MAX_THICKNESS`
    bottom spacings are reduced to it.  Returns the data and notes saying what
    was changed.
    """
    import copy
    from .lattice import find_supercell
    d, notes = copy.deepcopy(data), []
    g = d["geometry"]
    n = iface.top.n_sites + iface.bottom.n_sites
    if n > _VALIDATE_PERIODIC_SITES:
        for k in ("max_sites", "tol", "repeat", "supercell"):
            g.pop(k, None)
        theta, lam = iface.theta, iface.lam
        for tol in (1e-3, 1e-2, 0.05, 0.2, 1.0):
            try:
                sc = find_supercell(theta, lam, max_sites=_VALIDATE_PERIODIC_SITES,
                                    tol=tol)
                break
            except ValueError:
                continue
        g["supercell"] = [list(sc.w_bottom), list(sc.w_top)]
        g.pop("theta_deg", None)
        g.pop("lam", None)
        notes.append(f"cell shrunk from {n} to {sc.n_top + sc.n_bottom} sites "
                     f"(w_bottom = {sc.w_bottom}, w_top = {sc.w_top})")
    h_max = _VALIDATE_MAX_THICKNESS * iface.bottom.spacing
    for table in ("material", "bottom_material"):
        if table in d and d[table].get("thickness", math.inf) > h_max:
            notes.append(f"[{table}] thickness {d[table]['thickness']:.3g} m reduced to "
                         f"{h_max:.3g} m for the image sum")
            d[table]["thickness"] = h_max
    return d, notes


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def validate_case(spec, *, seed: int = 0) -> dict:
    """Check a case's own substrate operator against an independent dense one.

    Open cases: the dense compliance matrix vs the FFT operator, and one relaxed
    increment in both modes, on a copy of the case with patches shrunk to at most
    :data:`_VALIDATE_MAX_SITES` sites per layer (same materials and thickness).
    Periodic cases: the periodic FFT operator vs the periodic dense reference (a
    brute-force real-space image sum, :mod:`fftpillar._reference`) on the case's
    cell, or on a shrunken copy (see :func:`_shrink_periodic`; ``notes`` says
    what was changed).

    Returns
    -------
    dict
        ``kind``, the sizes used, ``notes``, and the largest relative differences
        (keys ending in ``_rel``) of ``C f`` and ``K u`` on random forces per layer
        (and, for open cases, of the relaxed u, v and shear stress).
    """
    from .model import Model
    from .substrate import DenseSubstrate, make_substrate
    periodic = spec.geometry.kind == "periodic"
    notes = []
    if periodic:
        data, notes = _shrink_periodic(spec.data, spec.interface())
    else:
        data = _shrink(spec.data)
    small = config.from_dict(data, source=spec.source + " (shrunk)", base_dir=spec.base_dir)
    iface = small.interface()
    opts = spec.substrate_options() if spec.substrate.mode == "fft" else {}
    if spec.substrate.mode != "fft":
        kc = config.kernel_cache_dir()
        opts = {} if kc is None else {"cache_dir": str(kc)}
    rng = np.random.default_rng(seed)
    mats = {"top": small.material, "bottom": small.bottom_material or small.material}
    report = {"kind": "periodic" if periodic else "open",
              "n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
              "theta_deg": math.degrees(iface.theta), "lam": iface.lam,
              "thickness": {k: m.thickness for k, m in mats.items()}, "notes": notes}
    if periodic:
        from ._reference import PeriodicDenseSubstrate as reference
    else:
        reference = DenseSubstrate
    for name, layer in (("top", iface.top), ("bottom", iface.bottom)):
        dense = reference(layer, mats[name], radius=iface.radius)
        fft = make_substrate(layer, mats[name], radius=iface.radius, mode="fft", **opts)
        f = rng.standard_normal((layer.n_sites, 2)) * 1e-6
        ud = dense.displacement(f)
        report[f"{name}_displacement_rel"] = _rel(fft.displacement(f), ud)
        try:
            report[f"{name}_force_rel"] = _rel(fft.force(ud), dense.force(ud))
        except (NotImplementedError, AttributeError):
            report[f"{name}_force_rel"] = None
    if periodic:
        return report
    # One relaxed increment (the equilibrium at Y_0, from rest) in both modes, to a
    # tolerance 1e-6 of the default so that the solver tolerance does not hide the
    # operator difference: both runs stop within ftol of the same equilibrium (at
    # 1e-4 a 1e-4 m layer's increment differed by 3e-9 from the solver alone).
    drive = sliding.Drive(travel=0.0, start=small.drive.start)
    results = {}
    for mode, o in (("dense", {}), ("fft", opts)):
        model = Model(iface, small.law, small.material, bottom_material=small.bottom_material,
                      pillar_material=small.pillar_material,
                      mode=mode, substrate_options=o or None)
        ftol = (small.relaxation.ftol or model.default_ftol()) * 1e-6
        relax = dataclasses.replace(small.relaxation, ftol=ftol,
                                    max_iter=max(small.relaxation.max_iter, 1_000_000))
        results[mode] = sliding.collect(sliding.islide(model, drive, relax))
    report["increment_ftol"] = ftol
    d, f = results["dense"], results["fft"]
    scale = max(np.max(np.abs(d.final.u)), np.max(np.abs(d.final.v)), 1e-300)
    report["increment_u_rel"] = float(np.max(np.abs(d.final.u - f.final.u)) / scale)
    report["increment_v_rel"] = float(np.max(np.abs(d.final.v - f.final.v)) / scale)
    tau = max(abs(d.shear_stress[-1]), 1e-300)
    report["increment_shear_stress_rel"] = float(abs(d.shear_stress[-1] - f.shear_stress[-1])
                                                 / tau)
    report["increment_converged"] = bool(d.all_converged and f.all_converged)
    return report
