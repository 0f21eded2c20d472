"""
The dislocation array at θ = 2°
===============================

The moiré pattern of two pillar lattices is an array of interfacial dislocations
({ref}`model-dislocations`): the registry slips by one lattice vector along lines
whose spacing, direction and Burgers vector Frank–Bilby theory predicts from θ and
λ alone.  This example relaxes a periodic cell of more than 10⁵ pillars at
θ = 2°, λ = 1 (the moiré period is 28.6 a, so the cell holds many lines), finds the
lines with :func:`fftpillar.dislocations` and draws them over the moiré map.  It is
executed while the documentation is built (about a minute on two cores, almost all
of it the first relaxation).

The set-up is the paper's micro scale: a = 20 µm, R = 5 µm, h_p = 16 µm, PDMS
(G = 0.67 MPa, ν = 0.5) on 1 mm thick layers, the default rod law at h_c = 8 µm
(its pillar bases tilt on the same 1 mm layers), the FFT substrate.
"""

# %%
# The cell and its equilibrium
# ----------------------------
# ``min_sites`` asks for a cell of at least that many sites (both layers) whose FFT
# grids transform fast; the cell realises a θ within the strain tolerance of the
# one asked for, and the theory below uses the realised value.

import math
import sys
import time
from pathlib import Path

import numpy as np
import matplotlib.pyplot as plt

import fftpillar as fp
from fftpillar.plot import MOIRE_CMAP, draw_dislocations, rasterize

A = 20e-6
iface = fp.Interface.periodic(A, radius=5e-6, height=16e-6, theta=math.radians(2.0),
                              lam=1.0, min_sites=100_000)
print(f"{iface.top.n_sites} + {iface.bottom.n_sites} pillars, realised theta = "
      f"{math.degrees(iface.theta):.4f} deg, lambda = {iface.lam:.6f}")

t0 = time.perf_counter()
res = fp.slide(iface, fp.RodLaw(h_c=8e-6, thickness=1e-3),
               fp.Material(shear_modulus=0.67e6, poisson=0.5, thickness=1e-3),
               fp.Drive(travel=0.0), mode="fft")
print(f"initial equilibrium in {time.perf_counter() - t0:.0f} s "
      f"({res.iterations[0]} iterations, converged: {res.all_converged})")

# %%
# The dislocations against Frank–Bilby
# ------------------------------------
# Two families, one per axis of the bottom lattice.  The spacing is measured twice
# (from the length of the detected lines, and from the Fourier peak of the
# disregistry) and compared with D = a / (2 sin(θ/2)).

r = fp.dislocations(res, interface=iface)
D = A / (2 * math.sin(iface.theta / 2))
print(f"Frank-Bilby: D = {D * 1e6:.2f} um, lines at theta/2 = "
      f"{math.degrees(iface.theta) / 2:.2f} deg to b (screw)")
for f in r.families:
    b = f.burgers * 1e6
    print(f"family b = ({b[0]:.1f}, {b[1]:.1f}) um: {f.character}, "
          f"{math.degrees(f.angle):.2f} deg to b, spacing {f.spacing * 1e6:.2f} um "
          f"(Fourier {f.spacing_fourier * 1e6:.2f} um, D/D_FB = {f.spacing_ratio:.5f}), "
          f"core width {f.core_width * 1e6:.0f} um = {f.core_fraction:.2f} D")

# %%
# The lines over the moiré map
# ----------------------------
# Each top pillar is coloured by its relative shear displacement to the bottom
# pillar it pushes against (black the largest), reduced into the periodic cell; the
# detected lines and their Burgers vectors are drawn over it.  The family whose
# Burgers vector lies along the drive (+y) runs nearly along y: the pillars in its
# cores are the ones in contact.

cell = iface.top.cell_vectors
x = iface.top.positions + res.snapshots[0]["u"]
x = x - np.floor(x @ np.linalg.inv(cell).T) @ cell.T
lo, hi = x.min(axis=0), x.max(axis=0)
pixel = (hi - lo).max() / 900
img = rasterize(x, res.snapshots[0]["relative_shear"], pixel=pixel, radius=5e-6,
                extent=(lo[0], hi[0], lo[1], hi[1]))
vmax = max(float(np.nanmax(img)), 1e-12)
rgba = MOIRE_CMAP(np.clip(np.nan_to_num(img) / vmax, 0, 1))
rgba[np.isnan(img)] = (1, 1, 1, 1)
fig, ax = plt.subplots(figsize=(7.5, 7), layout="constrained")
ax.imshow(rgba, origin="lower", extent=[lo[0] * 1e3, hi[0] * 1e3, lo[1] * 1e3,
                                        hi[1] * 1e3], interpolation="nearest")
draw_dislocations(ax, r, scale=1e3, unit="mm", cell=cell, arrows=4)
ax.set_xlabel("x (mm)")
ax.set_ylabel("y (mm)")
ax.set_title(f"θ = {math.degrees(iface.theta):.3f}°, {iface.top.n_sites} top pillars: "
             "dislocation lines over the moiré map", fontsize=10)
figures = {"dislocation_lines": fig}   # saved at the end when run as a script

# %%
# Localisation: the disregistry across the lines
# ----------------------------------------------
# On rigid lattices the disregistry grows uniformly across the cell and every phase
# is equally common (core width D/2).  The compliant substrates let the pillars
# linger near one registry and cross the core quickly: the phases of the family
# with b along the drive pile up away from the cut (its core width is below D/2),
# while the family with b across the drive stays nearly uniform.

phi = 2 * np.pi * r.disregistry / A
fig, ax = plt.subplots(figsize=(7, 3.4), layout="constrained")
for f in r.families:
    rel = np.mod(phi[:, f.component] - f.core_phase + np.pi, 2 * np.pi) - np.pi
    ax.hist(rel, bins=60, range=(-np.pi, np.pi), histtype="step", density=True,
            label=f"b along {'xy'[f.component]}: core width {f.core_fraction:.2f} D")
ax.axvspan(-np.pi / 2, np.pi / 2, color="0.92", zorder=0, label="core band (central half of b)")
ax.axhline(1 / (2 * np.pi), color="k", ls=":", lw=0.8, label="rigid lattices (uniform)")
ax.set_xlabel("disregistry phase relative to the line, rad")
ax.set_ylabel("density")
ax.legend(fontsize="small")
figures["disregistry"] = fig

# %%
# Saving the figures
# ------------------
# Run as a script (the download below), the tutorial writes its figures into
# ``dislocations/`` where it is run; the documentation build shows them above
# instead (and writes nothing).

if "sphinx_gallery" not in sys.modules:      # a downloaded script, not the docs build
    out = Path("dislocations")
    out.mkdir(exist_ok=True)
    for name, figure in figures.items():
        figure.savefig(out / f"{name}.png", dpi=150)
        print(out / f"{name}.png")
