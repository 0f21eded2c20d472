"""Study 6: one pillar sliding diagonally over a 5 x 5 array at mm scale (FE case).

The paper's finite-element comparison: R = 1.5 mm, h_p = 4.8 mm, a = 4R = 6 mm, one
top pillar sliding along (1, 1)/sqrt(2) over 5 x 5 bottom pillars, h_c = 1.2, 2.4,
3.6 mm, substrates 12 mm thick, shear modulus scaled to 0.65 MPa as in the paper's
FE forces.  Run at the mm scale directly (alpha = 1), with the beam law (no quartic
table is public); dense operators on 12 mm layers.

Two straight diagonal paths, both starting outside the bottom patch:

* through the cell centres of the bottom lattice (the diagonal from a corner): it
  meets the five diagonal pillars head-on (lateral offset 0, full diametral overlap);
* shifted by R perpendicular to the path: every pair meets with lateral offset R,
  i.e. normalised diametral overlap 0.5, the middle of the paper's single-pair range.
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp

from common import Study, Timer, fast_relaxation, log, plt

R6, HP6, A6, G6, T6 = 1.5e-3, 4.8e-3, 6e-3, 0.65e6, 12e-3
HCS = (1.2e-3, 2.4e-3, 3.6e-3)


def _slide(h_c, lateral, *, step):
    e = np.array([1.0, 1.0]) / math.sqrt(2)
    perp = np.array([-1.0, 1.0]) / math.sqrt(2)
    start = -3 * A6 * np.array([1.0, 1.0]) + np.array([A6 / 2, A6 / 2]) + lateral * perp
    iface = fp.Interface.open((1, 1), (5, 5), A6, radius=R6, height=HP6, offset=start,
                              direction=e)
    mat = fp.Material(shear_modulus=G6, poisson=0.5, thickness=T6)
    travel = 6 * A6 * math.sqrt(2) - A6 * math.sqrt(2) / 2
    law = fp.BeamLaw(h_c=h_c)
    # ftol: 1e-6 of the pair stiffness times R (the default scales with k_sii R)
    from fftpillar import contact
    pil = contact.Pillars(radius=R6, height=HP6, shear_modulus=G6, poisson=0.5)
    k = 1.0 / (2.0 * contact.beam_compliance(law, pil))
    res = fp.slide(iface, law, mat, fp.Drive(travel=travel, step=step),
                   relaxation=fast_relaxation(dense=True, ftol=1e-7 * k * R6),
                   mode="dense")
    return res, iface, k


def run(quick: bool = False) -> Study:
    st = Study("study_6", "One pillar over 5×5, diagonal, mm scale (FE case)")
    step = A6 / (25 if quick else 100)
    out = {}
    with Timer():
        for path, lateral in (("head-on", 0.0), ("offset R", R6)):
            for h_c in HCS:
                res, iface, k = _slide(h_c, lateral, step=step)
                shear = res.shear_stress * iface.area
                normal = res.normal_stress * iface.area
                out[(path, h_c)] = dict(drive=res.drive, shear=shear, normal=normal, k=k,
                                        conv=bool(res.all_converged),
                                        contacts=res.n_contacts)
                log(f"study 6 {path} h_c={h_c * 1e3:.1f} mm: peak {shear.max():.3f} N")
    st.data["curves"] = {f"{p}|{h * 1e3:.1f}mm": v for (p, h), v in out.items()}
    conv = all(v["conv"] for v in out.values())
    st.row("all increments converged (2 paths × 3 h_c)", "all", str(conv), conv)
    for (path, h_c), v in out.items():
        n_enc = int(np.count_nonzero(np.diff((v["contacts"] > 0).astype(int)) == 1))
        st.row(f"{path}, h_c = {h_c * 1e3:.1f} mm: peak shear / normal force, mean "
               "shear force, contact episodes", "informational (FE curves not public "
               "as numbers)",
               f"{v['shear'].max():.3f} N / {v['normal'].max():.3f} N, mean "
               f"{v['shear'].mean():.3f} N, {n_enc} episodes", None)
    # the beam law is linear in k: peaks must scale like the pair stiffness
    for path in ("head-on", "offset R"):
        p = [out[(path, h)]["shear"].max() for h in HCS]
        ks = [out[(path, h)]["k"] for h in HCS]
        st.row(f"{path}: peak shear force rises with h_c (shorter lever arm, stiffer pair)",
               "monotonic increase (FE: larger forces at larger h_c)",
               " < ".join(f"{x:.3f}" for x in p) + f" N (k: "
               + ", ".join(f"{x:.3f}" for x in ks) + " N/m)",
               all(np.diff(p) > 0))
    ho = out[("head-on", HCS[1])]
    st.row("head-on path: mean shear force over the passage", "informational: the beam "
           "law is a central force, so a head-on passage is symmetric",
           f"{ho['shear'].mean():.3e} N (peak {ho['shear'].max():.3f} N)", None)

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for col, path in enumerate(("head-on", "offset R")):
        for h_c, c in zip(HCS, ("C0", "C1", "C2")):
            v = out[(path, h_c)]
            axes[0, col].plot(v["drive"] * 1e3, v["shear"], color=c,
                              label=f"h_c = {h_c * 1e3:.1f} mm")
            axes[1, col].plot(v["drive"] * 1e3, v["normal"], color=c,
                              label=f"h_c = {h_c * 1e3:.1f} mm")
        axes[0, col].set_title(f"path {path}", fontsize=9)
        axes[0, col].set_ylabel("shear force (N)")
        axes[1, col].set_ylabel("normal force (N)")
        axes[1, col].set_xlabel("diagonal displacement (mm)")
        axes[0, col].legend(fontsize=7)
        axes[1, col].axhline(0, color="k", lw=0.5)
    st.figure(fig, "study6_single_pillar.png", "One top pillar sliding diagonally over "
              "5×5 bottom pillars at mm scale (beam law, G = 0.65 MPa, 12 mm layers): "
              "shear force along the path (top) and normal force (bottom).")
    return st


def interpret(data) -> str:
    c = data["curves"]
    ho, off = c["head-on|2.4mm"], c["offset R|2.4mm"]
    neg = min(min(v["shear"]) for v in c.values())
    nmin = min(min(v["normal"]) for v in c.values())
    return (
        "With the beam law every encounter is a linear spring in series with two punch "
        "compliances: the shear force rises linearly, peaks at "
        f"{max(ho['shear']):.2f} N head-on and {max(off['shear']):.2f} N at lateral "
        "offset R for h_c = 2.4 mm, and the peaks scale exactly with the pair stiffness "
        "k(h_c) (lever arm h_p − h_c/2), so larger height overlaps give larger forces as "
        "in the FE results. Being a central repulsion plus Coulomb friction, the law "
        "pushes the top pillar *forward* once it has passed the point of closest "
        f"approach (shear force down to {neg:.2f} N); head-on the pillar snaps through "
        "the symmetric position. The normal force from the bending-angle balance is "
        f"negative (down to {nmin:.3f} N) while tan α = δ_y/2L < μ = 0.4 and becomes "
        "positive only late in each encounter. The paper's FE curves (available only as "
        "figures) show resisting shear forces with spikes at the transitions and a "
        "normal force that agrees with its quartic-law model; our beam law reproduces "
        "the ordering in h_c and the sequence of encounters (5 head-on; at offset R the "
        "5 diagonal pillars plus 4 weak ones of the adjacent diagonal row, overlap "
        "0.26 mm) but not the shape after the peak, which in "
        "the experiment/FE comes from large-deflection bending and sliding-off that a "
        "linear central-force law does not have. A quantitative comparison needs the "
        "paper's quartic table (QuarticLaw with alpha = 1 accepts it).")
