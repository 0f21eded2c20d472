"""
A θ series and its moiré maps
=============================

This tutorial reproduces, on a small patch, the kind of figure the paper is built
around: the shear stress τ(Y) of a top pillar array sliding over a bottom one at
several misorientations θ, and the moiré maps that explain it.  Everything here is
executed while the documentation is built (about a minute on two cores).

The set-up is the paper's micro scale (:ref:`model-units`): pillars of radius
R = 5 µm and height h_p = 16 µm on a square lattice of spacing a = 20 µm, PDMS
substrates (G = 0.67 MPa, ν = 0.5) treated as elastic half-spaces, a lattice
mismatch λ = 1.006 and the rod pair law (the default) with a height of contact
h_c = 8 µm (:ref:`model-pair-mechanics`).  A 32 × 32 top patch slides along +y over a 52 × 52
bottom patch, so that it stays over the bottom patch for the whole travel.
"""

# %%
# The geometry and the slide
# --------------------------
# One :class:`~fftpillar.lattice.Interface` per θ; :func:`fftpillar.slide` relaxes
# every increment of the drive and returns the recorded curves (SI units: m, Pa).
# The FFT substrate (``mode="fft"``) gives the same operator as the paper's dense
# matrix on open patches (:ref:`model-substrate-open`), at a fraction of the cost.

import math
import sys
import time
from pathlib import Path

import numpy as np
import matplotlib.pyplot as plt

import fftpillar as fp
from fftpillar.plot import MOIRE_CMAP

A = 20e-6            # lattice spacing a, m
THETAS = (0, 5, 15, 30)  # misorientations, degrees
law = fp.RodLaw(h_c=8e-6)
material = fp.Material()                      # G = 0.67 MPa, nu = 0.5, half-space
drive = fp.Drive(travel=3 * A, step=A / 25)   # 3 a of sliding in steps of a/25

results, interfaces = {}, {}
for theta in THETAS:
    iface = fp.Interface.open((32, 32), (52, 52), A, radius=5e-6, height=16e-6,
                              theta=math.radians(theta), lam=1.006)
    t0 = time.perf_counter()
    res = fp.slide(iface, law, material, drive, mode="fft", snapshot_every=5)
    seconds = time.perf_counter() - t0
    results[theta], interfaces[theta] = res, iface
    print(f"theta = {theta:2d} deg: {len(res.drive) - 1} increments in {seconds:4.1f} s, "
          f"all converged: {res.all_converged}, "
          f"{res.iterations[1:].mean():.0f} iterations per increment")

# %%
# Shear stress against sliding distance
# -------------------------------------
# At θ = 0 the two lattices are nearly in registry and the pillars meet row by row:
# τ(Y) oscillates with the period of the lattice.  Misorientation spreads the
# encounters over the patch (the moiré pattern), and the oscillation fades.

fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
for theta, res in results.items():
    ax.plot(res.drive / A, res.shear_stress, lw=1.0, label=f"θ = {theta}°")
ax.set_xlabel("drive Y / a")
ax.set_ylabel("shear stress τ (Pa)")
ax.legend(fontsize=8, ncols=2)
figures = {"shear_stress": fig}      # saved at the end when run as a script

# %%
# The friction stress is the mean of τ over the steady part of the slide; here the
# last two spacings of travel.

window = (A, 3 * A)
for theta, res in results.items():
    tau = res.friction_stress(window)
    sel = (res.drive >= window[0]) & (res.drive <= window[1])
    print(f"theta = {theta:2d} deg: friction stress {tau:7.1f} Pa, "
          f"std of tau {res.shear_stress[sel].std():6.1f} Pa, "
          f"mean normal stress {res.normal_stress[sel].mean():7.1f} Pa")

# %%
# Moiré maps
# ----------
# Each top pillar coloured by its relative shear displacement to the bottom pillar
# it interacts with (0 when it has none): black is the largest displacement along
# the sliding direction, lighter red less (:ref:`model-observables`).  The
# snapshot shown is the one nearest Y = 1.8 a, near the top of a θ = 0 tooth.  At
# θ = 0 the whole patch lies within one phase of the λ = 1.006 moiré period
# (about 167 a), so nearly every pillar engages and releases together, the
# sawtooth above (the light region has already released).  At 5° the moiré period, about 11.5 a, shows as a lattice of patches, each
# in a different phase of its encounter, and τ is nearly flat; at 15° and 30° the
# period falls to a few spacings.

fig, axes = plt.subplots(1, len(THETAS), figsize=(9, 2.9), layout="constrained")
for ax, theta in zip(axes, THETAS):
    res, iface = results[theta], interfaces[theta]
    k = min(res.snapshots, key=lambda i: abs(res.drive[i] - 1.8 * A))
    snap = res.snapshots[k]
    x_top = iface.top.positions + res.drive[k] * np.asarray(iface.direction) + snap["u"]
    x_bot = iface.bottom.positions + snap["v"]
    rel = np.asarray(snap["relative_shear"])
    ax.scatter(x_bot[:, 0] / A, x_bot[:, 1] / A, s=1.5, color="0.85", lw=0)
    vmax = max(float(np.abs(rel).max()), 1e-300)
    ax.scatter(x_top[:, 0] / A, x_top[:, 1] / A, s=3, c=np.abs(rel) / vmax,
               cmap=MOIRE_CMAP, vmin=0, vmax=1, lw=0)
    ax.set_aspect("equal")
    ax.set_title(f"θ = {theta}°, Y = {res.drive[k] / A:.1f} a", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
figures["moire_maps"] = fig

# %%
# The same from the command line
# ------------------------------
# ``fftpillar run`` takes a TOML run file (:doc:`../runfile`) and writes the curve,
# the fields and a summary into an output folder (:doc:`../outputs`);
# ``fftpillar plot`` draws τ(Y) and the moiré maps from it.  A θ series is a sweep
# file (:ref:`cli-sweep-format`)::
#
#     example = "small"
#
#     [sweep]
#     theta_deg = [0, 5, 15, 30]
#
# run with ``fftpillar sweep theta.toml -o runs/theta``.

# %%
# Saving the figures
# ------------------
# Run as a script (the download below), the tutorial writes its figures into
# ``theta_series/`` where it is run; the documentation build shows them above
# instead (and writes nothing).

if "sphinx_gallery" not in sys.modules:      # a downloaded script, not the docs build
    out = Path("theta_series")
    out.mkdir(exist_ok=True)
    for name, figure in figures.items():
        figure.savefig(out / f"{name}.png", dpi=150)
        print(out / f"{name}.png")
