"""Study 11: the rigid-limit sawtooth with every pair in phase (lambda = 1, theta = 0).

Study 4 finds no sawtooth for independent pillars on the paper's lambda = 1.006
patch: the mismatch spreads the pairs' phases over ~0.25 a across 41 rows, and
their releases add up to a smooth curve.  Here lambda = 1, so that every pair has
the same geometry: 41 x 41 over 57 x 57, theta = 0, the top lattice shifted by
R/2 across e_s (at the default registry every pair only grazes, |dx| = 2R, and no
force acts), the bending law at h_c = 8 um, rigid substrates (1e6 G, pillars
PDMS) and compliant PDMS half-spaces, Y in [0, 4a] at the converged step.
"""

from __future__ import annotations

from common import (A, G, H_C, R, STEP, TRAVEL, WINDOW, Study, bending_law,
                    describe_law, largest_jump, material, open_slide, pair_ftol, plt,
                    steady_stats)


def run(quick: bool = False) -> Study:
    law = bending_law(H_C)
    st = Study("study_11", "In-phase rigid limit (λ = 1, θ = 0)", law=describe_law(law))
    n_t, n_b, travel, window = (14, 26, 2 * A, (A, 2 * A)) if quick else \
        (41, 57, TRAVEL, WINDOW)
    out = {}
    for name, kw in (("rigid", dict(mat=material(shear_modulus=1e6 * G),
                                    pillar_material=material(), ftol=pair_ftol())),
                     ("compliant", {})):
        res, iface, sec = open_slide(n_t, n_b, theta=0.0, lam=1.0, travel=travel,
                                     step=STEP, shift=(-R / 2, 0.0), law=law,
                                     label=f"study 11 {name}", **kw)
        sel = (res.drive >= window[0] - 1e-15) & (res.drive <= window[1] + 1e-15)
        s = steady_stats(res, window)
        s.update(jump=largest_jump(res.shear_stress[sel]), seconds=sec,
                 unconverged=int((~res.converged).sum()), drive=res.drive,
                 tau=res.shear_stress)
        out[name] = s
    st.data["cases"] = out
    st.data["step"] = STEP
    st.data["slide_seconds"] = sum(v["seconds"] for v in out.values())
    unconv = sum(v["unconverged"] for v in out.values())
    st.row("all increments converged (2 slides)", "0 unconverged", f"{unconv}",
           unconv == 0)
    r, c = out["rigid"], out["compliant"]
    st.row("rigid substrates, every pair in phase: largest jump of τ between "
           "successive increments / range of τ", "≥ 0.5 (a sawtooth)",
           f"{r['jump']:.2f} (τ̄ = {r['mean'] / 1e3:.2f} kPa, range "
           f"{r['ptp'] / 1e3:.2f} kPa)", r["jump"] >= 0.5)
    st.row("compliant PDMS half-spaces, same set-up: largest jump / range, std "
           "compliant / rigid", "informational",
           f"jump {c['jump']:.2f}, std ratio {c['std'] / r['std']:.2f}, τ̄ "
           f"{c['mean'] / 1e3:.2f} kPa", None)
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(r["drive"] * 1e6, r["tau"] / 1e3, "C3-", lw=0.9, label="rigid substrates")
    ax.plot(c["drive"] * 1e6, c["tau"] / 1e3, "C0-", lw=1.2, label="compliant PDMS")
    ax.set_xlabel("Y (µm)")
    ax.set_ylabel("τ (kPa)")
    ax.set_title(f"λ = 1, θ = 0°, {n_t}² over {n_b}², registry shifted R/2, "
                 f"ΔY = a/{round(A / STEP)}", fontsize=9)
    ax.legend(fontsize=7)
    st.figure(fig, "study11_in_phase.png", "τ(Y) with every pair in phase (λ = 1, "
              "θ = 0): rigid and compliant substrates, bending law.")
    return st


def interpret(data) -> str:
    r, c = data["cases"]["rigid"], data["cases"]["compliant"]
    return (
        f"With every pair in phase the independent-pillar curve jumps by {r['jump']:.2f} "
        "of its range between two increments: the pairs load together with the pair "
        "stiffness and let go together, the sawtooth of the paper's earlier model. "
        f"On compliant substrates the largest jump is {c['jump']:.2f} of the range and "
        f"the std {c['std'] / r['std']:.2f} of the rigid one. Compared with study 4 "
        "(λ = 1.006), the rigid-limit sawtooth needs the pairs in phase; the λ = 1.006 "
        "mismatch across the paper's patch already smooths it without any substrate.")
