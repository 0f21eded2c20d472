"""Study 6: one pillar sliding diagonally over a 5 x 5 array at mm scale (FE case).

The paper's finite-element comparison: R = 1.5 mm, h_p = 4.8 mm, a = 4R = 6 mm, one
top pillar sliding along (1, 1)/sqrt(2) over 5 x 5 bottom pillars, h_c = 1.2, 2.4,
3.6 mm, substrates 12 mm thick, shear modulus scaled to 0.65 MPa as in the paper's
FE forces.  Run at the mm scale directly, with the bending law (no quartic
table is public); dense operators on 12 mm layers.

Two straight diagonal paths, both starting outside the bottom patch:

* through the cell centres of the bottom lattice (the diagonal from a corner): it
  meets the five diagonal pillars head-on (lateral offset 0) -- the paper's case;
* shifted by R perpendicular to the path: every pair meets with lateral offset R.

The paper reports "strong agreement in normal force" with its FE model, whose
curves are public only as figures; so the bending law must give a non-zero shear
and normal force here, and its normal force is compared with a single-pillar beam
estimate (derived in :func:`beam_estimate`).
"""

from __future__ import annotations

import math

import numpy as np

import fftpillar as fp
from fftpillar import contact

from common import Study, Timer, bending_law, describe_law, fast_relaxation, log, plt

R6, HP6, A6, G6, T6, NU6 = 1.5e-3, 4.8e-3, 6e-3, 0.65e6, 12e-3, 0.5
HCS = (1.2e-3, 2.4e-3, 3.6e-3)


def beam_estimate(h_c, *, mu=0.4):
    """Single-pillar beam estimate of one head-on encounter (rigid bases), at release.

    Each pillar is a Timoshenko cantilever loaded at l = h_p - h_c/2; the pair
    force is F = k delta (k = 1/(2 c_p)), each tip deflects w = delta/2.  The
    encounter ends when the two load points have dropped by h_c together (the
    bending shortening c_sh w^2/l of each, c_sh = 0.6 f_b^2 + f_b f_s + 0.5 f_s^2),
    at delta_rel = 2 sqrt(h_c l / (2 c_sh)), or when the pillars part
    (delta = 4R), whichever comes first.  The contact between the two bent pillars
    is tilted by the slope of the centre line at the load point,
    phi = (1.5 f_b + f_s) w / l (bending slope 3 w_b / (2 l) plus shear strain
    w_s / l); with Coulomb friction mu against the vertical slip of the tips, the
    vertical force on the top pillar is N = F (tan phi - mu) / (1 + mu tan phi).

    Returns a dict: k (N/m), delta_rel (m), F_rel (N), tan_phi, N_rel (N), and
    N_tilt (N) for the default 2L = 2h_p - h_c of the normal balance at the same F.
    """
    E = 2 * G6 * (1 + NU6)
    ell = HP6 - h_c / 2
    c_b = ell**3 / (3 * E * math.pi * R6**4 / 4)
    c_s = ell / (6 * (1 + NU6) / (7 + 6 * NU6) * G6 * math.pi * R6**2)
    c_p = c_b + c_s
    f_b, f_s = c_b / c_p, c_s / c_p
    k = 1 / (2 * c_p)
    c_sh = 0.6 * f_b**2 + f_b * f_s + 0.5 * f_s**2
    d_rel = min(2 * math.sqrt(h_c * ell / (2 * c_sh)), 4 * R6)
    F = k * d_rel
    t_phi = (1.5 * f_b + f_s) * (d_rel / 2) / ell
    t_tilt = d_rel / (2 * HP6 - h_c)
    nf = lambda t: F * (t - mu) / (1 + mu * t)  # noqa: E731
    return dict(k=k, delta_rel=d_rel, F_rel=F, tan_phi=t_phi, N_rel=nf(t_phi),
                tan_tilt=t_tilt, N_tilt=nf(t_tilt), f_b=f_b, c_sh=c_sh)


def _slide(h_c, lateral, *, step):
    e = np.array([1.0, 1.0]) / math.sqrt(2)
    perp = np.array([-1.0, 1.0]) / math.sqrt(2)
    start = -3 * A6 * np.array([1.0, 1.0]) + np.array([A6 / 2, A6 / 2]) + lateral * perp
    iface = fp.Interface.open((1, 1), (5, 5), A6, radius=R6, height=HP6, offset=start,
                              direction=e)
    mat = fp.Material(shear_modulus=G6, poisson=NU6, thickness=T6)
    travel = 6 * A6 * math.sqrt(2) - A6 * math.sqrt(2) / 2
    law = bending_law(h_c)
    pil = contact.Pillars(radius=R6, height=HP6, shear_modulus=G6, poisson=NU6)
    k = law.pair_stiffness(pil)
    res = fp.slide(iface, law, mat, fp.Drive(travel=travel, step=step),
                   relaxation=fast_relaxation(dense=True, ftol=1e-7 * k * R6),
                   mode="dense")
    return res, iface, k, law.release_displacement(pil)


def run(quick: bool = False) -> Study:
    st = Study("study_6", "One pillar over 5×5, diagonal, mm scale (FE case)",
               law=describe_law(bending_law(HCS[0]), vary=("h_c",)))
    step = A6 / (25 if quick else 100)
    out = {}
    with Timer():
        for path, lateral in (("head-on", 0.0), ("offset R", R6)):
            for h_c in HCS:
                with Timer() as t:
                    res, iface, k, d_rel = _slide(h_c, lateral, step=step)
                shear = res.shear_stress * iface.area
                normal = res.normal_stress * iface.area
                out[(path, h_c)] = dict(drive=res.drive, shear=shear, normal=normal, k=k,
                                        delta_rel=d_rel, conv=bool(res.all_converged),
                                        contacts=res.n_contacts, seconds=t.seconds)
                log(f"study 6 {path} h_c={h_c * 1e3:.1f} mm: peak {shear.max():.3f} N, "
                    f"mean {shear.mean():.3f} N, peak normal {normal.max():.3f} N")
    est = {h: beam_estimate(h) for h in HCS}
    st.data["curves"] = {f"{p}|{h * 1e3:.1f}mm": v for (p, h), v in out.items()}
    st.data["estimate"] = {f"{h * 1e3:.1f}mm": v for h, v in est.items()}
    conv = all(v["conv"] for v in out.values())
    st.row("all increments converged (2 paths × 3 h_c)", "all", str(conv), conv)
    for (path, h_c), v in out.items():
        n_enc = int(np.count_nonzero(np.diff((v["contacts"] > 0).astype(int)) == 1))
        st.row(f"{path}, h_c = {h_c * 1e3:.1f} mm: mean / peak shear force, mean / peak "
               "normal force, contact episodes",
               "non-zero shear and normal force (paper: FE and model agree in normal "
               "force)" if path == "head-on" else "informational",
               f"{v['shear'].mean():.3f} / {v['shear'].max():.3f} N, "
               f"{v['normal'].mean():.4f} / {v['normal'].max():.4f} N, {n_enc} episodes",
               (v["shear"].mean() > 0 and np.abs(v["normal"]).max() > 0)
               if path == "head-on" else None)
    for h_c in HCS:
        v, e = out[("head-on", h_c)], est[h_c]
        st.row(f"head-on, h_c = {h_c * 1e3:.1f} mm: peak shear and normal force vs the "
               "single-pillar beam estimate at release (F = k δ_rel; N with the "
               "centre-line slope tan φ = (1.5 f_b + f_s) w/l, μ = 0.4)",
               "informational: model N uses 2L = 2h_p − h_c (tan α = δ/2L)",
               f"shear {v['shear'].max():.3f} vs F_rel {e['F_rel']:.3f} N; normal "
               f"{v['normal'].max():.4f} N vs beam estimate {e['N_rel']:.4f} N "
               f"(tan φ = {e['tan_phi']:.3f}; the model's tan α = {e['tan_tilt']:.3f} "
               f"gives {e['N_tilt']:.4f} N); δ_rel = {e['delta_rel'] * 1e3:.2f} mm",
               None)
    for path in ("head-on", "offset R"):
        p = [out[(path, h)]["shear"].max() for h in HCS]
        st.row(f"{path}: peak shear force rises with h_c",
               "monotonic increase (FE: larger forces at larger h_c)",
               " < ".join(f"{x:.3f}" for x in p) + " N", all(np.diff(p) > 0))

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for col, path in enumerate(("head-on", "offset R")):
        for h_c, c in zip(HCS, ("C0", "C1", "C2")):
            v = out[(path, h_c)]
            axes[0, col].plot(v["drive"] * 1e3, v["shear"], color=c,
                              label=f"h_c = {h_c * 1e3:.1f} mm")
            axes[1, col].plot(v["drive"] * 1e3, v["normal"], color=c,
                              label=f"h_c = {h_c * 1e3:.1f} mm")
            if path == "head-on":
                axes[1, col].axhline(est[h_c]["N_rel"], color=c, ls=":", lw=0.8)
        axes[0, col].set_title(f"path {path}", fontsize=9)
        axes[0, col].set_ylabel("shear force (N)")
        axes[1, col].set_ylabel("normal force (N)")
        axes[1, col].set_xlabel("diagonal displacement (mm)")
        axes[0, col].legend(fontsize=7)
        axes[1, col].axhline(0, color="k", lw=0.5)
    st.figure(fig, "study6_single_pillar.png", "One top pillar sliding diagonally over "
              "5×5 bottom pillars at mm scale (bending law, G = 0.65 MPa, 12 mm layers): "
              "shear force along the path (top) and normal force (bottom; dotted: the "
              "single-pillar beam estimate at release, head-on).")
    return st


def interpret(data) -> str:
    c, est = data["curves"], data["estimate"]
    parts = []
    for h in ("1.2mm", "2.4mm", "3.6mm"):
        v, e = c[f"head-on|{h}"], est[h]
        parts.append(f"h_c = {h[:-2]} mm: shear mean {np.mean(v['shear']):.3f} N, peak "
                     f"{max(v['shear']):.3f} N (beam estimate F_rel = k δ_rel = "
                     f"{e['F_rel']:.3f} N); normal peak {max(v['normal']):.4f} N against "
                     f"the beam estimate {e['N_rel']:.4f} N "
                     f"(ratio {max(v['normal']) / e['N_rel']:.2f})" if e["N_rel"] > 0 else
                     f"h_c = {h[:-2]} mm: normal peak {max(v['normal']):.4f} N, beam "
                     f"estimate {e['N_rel']:.4f} N")
    return (
        "With the bending law each head-on encounter loads the pair linearly with the "
        "Timoshenko pair stiffness (in series with the two substrate punch "
        "compliances) until the bending shortening uses up h_c, then lets go: the "
        "shear force resists through each of the five encounters and the mean shear "
        "force over the passage is positive, unlike the beam law's symmetric "
        "push-pull. Head-on: " + "; ".join(parts) + ". The single-pillar beam "
        "estimate (see the study's `beam_estimate`) uses the slope of the cantilever "
        "centre line at the load point, tan φ = (1.5 f_b + f_s) w/l, w = δ/2, for the "
        "tilt of the contact; the model's normal balance uses tan α = δ/(2h_p − h_c) "
        "= w/l, the tilt of two rigid pillars turning about their bases, which is "
        "smaller, so the model's normal force lies below the beam estimate; with "
        "μ = 0.4 both are negative (pillars pulled together) early in each encounter, "
        "while the tilt is below μ, and positive near the release. The paper's FE "
        "curves are public only as figures, so the "
        "claim of 'strong agreement in normal force' cannot be checked in numbers "
        "here.")
