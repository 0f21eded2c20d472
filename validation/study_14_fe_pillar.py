"""Study 14: a finite-element reference of one PDMS pillar on a substrate block.

One pillar (R = 5 um, h_p = 16 um, h/d = 1.6, G = 0.67 MPa, nu = 0.5), monolithic
with a cylindrical block of the same material (radius = depth = 10 R, bottom
clamped, lateral face free), loaded laterally by a dead traction on its
cross-section at the lever arm l = h_p - h_c/2, h_c = 4, 8, 12, 16 um.  Solved with
:mod:`fftpillar.fe` (scikit-fem, Taylor-Hood Q2/Q1, exactly incompressible).

Measured and compared with the rod model:

* the small-load compliance at the load point, with the base translation
  subtracted, against l^3/(3EI) + l/(kappa_s G A) + 3(1 - nu) l^2/(8 G R^3), on three
  meshes (s = 1, 2, 3), with the observed order and a Richardson extrapolation;
* the base rotation per moment against the half-space punch 3(1 - nu)/(8 G R^3) and
  the base translation per force against c_self = (2 - nu)/(8 G R);
* the effect of the block (radius = depth 5, 10, 20 R; lateral face free or
  clamped) on all three;
* the large-deflection load path (neo-Hookean, Newton with load stepping, up to
  w/l ~ 1) against ``fftpillar.pairmech.cantilever`` (shear, base rotation,
  extension) and against linear theory.

Needs the optional extra (``pip install "fftpillar[fe]"``); without it the study
reports that it could not run.  Expensive solutions are cached in
``results/study_14_partial.json`` (keyed by mesh and library commit).
"""

from __future__ import annotations

import math

import numpy as np

from common import Cache, Study, Timer, log, material, plt, R, H_P, G, NU

HCS = (4e-6, 8e-6, 12e-6, 16e-6)
F_LIN = 1e-6                 # N; any load (linear), reported per unit load


def _pillars():
    from fftpillar.pillars import Pillars
    return Pillars(radius=R, height=H_P, shear_modulus=G, poisson=NU)


def _linear(cache, s, block, lateral):
    from fftpillar import fe
    key = cache.key("linear", s, f"{block:.3g}R", lateral)
    got = cache.get(key)
    if got is None:
        log(f"study 14: linear s={s} block {block} R {lateral}")
        res = fe.pillar_on_block(_pillars(), list(HCS), F_LIN, refinement=s,
                                 block_radius=block * R, block_depth=block * R,
                                 lateral=lateral)
        got = {"dofs": res[0].dofs, "elements": res[0].n_elements,
               "seconds": res[0].seconds, "mesh_size": res[0].mesh_size,
               "lever_arm": [r.lever_arm for r in res],
               "total": [r.deflection / F_LIN for r in res],
               "translation": [r.base_translation / F_LIN for r in res],
               "rotation": [r.base_rotation / (F_LIN * r.lever_arm) for r in res],
               "pillar": [(r.deflection - r.base_translation) / F_LIN for r in res]}
        cache.put(key, got)
    return got


def _path(cache, s, h_c, steps, f_max):
    from fftpillar import fe
    key = cache.key("neo-hookean", s, f"{h_c * 1e6:.0f}um", steps, f"{f_max:.6g}N")
    got = cache.get(key)
    if got is None:
        log(f"study 14: neo-Hookean s={s} h_c={h_c * 1e6:.0f} um, {steps} steps")
        r = fe.pillar_on_block(_pillars(), h_c, f_max, refinement=s,
                               model="neo-hookean", steps=steps)
        got = {"loads": r.loads, "deflection": r.deflections,
               "shortening": r.shortenings, "translation": r.base_translations,
               "rotation": r.base_rotations, "newton": r.newton_iterations,
               "dofs": r.dofs, "seconds": r.seconds, "lever_arm": r.lever_arm}
        cache.put(key, got)
    return got


def richardson(h, f):
    """Observed order p and extrapolated value from three meshes (sizes h, values f,
    finest last), for f = f_inf + C h^p; p from the ratio of the successive
    differences (bisection on p in (0.2, 8)); None when not monotone."""
    h, f = np.asarray(h, float), np.asarray(f, float)
    d1, d2 = f[0] - f[1], f[1] - f[2]
    if d1 == 0 or d2 == 0 or d1 * d2 < 0:
        return None, float(f[-1])
    q = d1 / d2

    def g(p):
        return (h[0]**p - h[1]**p) / (h[1]**p - h[2]**p) - q
    lo, hi = 0.2, 8.0
    if g(lo) * g(hi) > 0:
        return None, float(f[-1])
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(lo) * g(mid) > 0 else (lo, mid)
    p = 0.5 * (lo + hi)
    c = d2 / (h[1]**p - h[2]**p)
    return p, float(f[2] - c * h[2]**p)


def run(quick: bool = False) -> Study:
    st = Study("study_14", "FE reference: one PDMS pillar (h/d = 1.6) on a block",
               law="none (single pillar: finite elements vs the rod model)")
    st.solver = ("scikit-fem Q2/Q1 Taylor-Hood, nu = 0.5 exactly; sparse LU of the "
                 "quasi-definite neighbour + defect correction; Newton for neo-Hookean")
    try:
        from fftpillar import fe, pairmech
        fe._skfem()  # noqa: SLF001 - the study asks whether the extra is installed
    except ImportError as exc:
        st.row("FE reference", "scikit-fem installed (pip install \"fftpillar[fe]\")",
               f"not run: {exc}", None)
        return st
    cache = Cache("study_14_partial")
    pil, mat = _pillars(), material()
    rod = [fe.rod_compliance(H_P - h / 2, pil) for h in HCS]
    levels = (1, 2) if quick else (1, 2, 3)
    with Timer():
        conv = {s: _linear(cache, s, 10.0, "free") for s in levels}
        blocks = {} if quick else {
            (b, lat): _linear(cache, 2, b, lat)
            for b, lat in ((5.0, "free"), (10.0, "free"), (20.0, "free"),
                           (10.0, "clamped"))}
    data = {"h_c": HCS, "convergence": {str(s): v for s, v in conv.items()},
            "blocks": {f"{b:g}R {lat}": v for (b, lat), v in blocks.items()},
            "rod": rod}
    # --- mesh convergence and extrapolation -------------------------------------
    h = [conv[s]["mesh_size"] for s in levels]
    extra = {}
    for q in ("pillar", "total", "rotation", "translation"):
        rows = []
        for i in range(len(HCS)):
            f = [conv[s][q][i] for s in levels]
            if len(levels) == 3:
                p, f_inf = richardson(h, f)
            else:
                p, f_inf = None, f[-1]
            rows.append({"values": f, "order": p, "extrapolated": f_inf,
                         "finest_vs_extrapolated": f[-1] / f_inf - 1})
        extra[q] = rows
    data["extrapolated"] = extra
    for i, h_c in enumerate(HCS):
        e, rc = extra["pillar"][i], rod[i]
        order = "n/a" if e["order"] is None else f"{e['order']:.2f}"
        st.row(f"h_c = {h_c * 1e6:.0f} um: pillar compliance (w - u_base)/F on meshes "
               f"s = {', '.join(map(str, levels))}",
               "converges (observed order, extrapolated value)",
               ", ".join(f"{v:.4g}" for v in e["values"]) + f" m/N; order {order}; "
               f"extrapolated {e['extrapolated']:.4g} m/N (finest "
               f"{100 * e['finest_vs_extrapolated']:+.2f} %)",
               e["order"] is not None or quick)
    for i, h_c in enumerate(HCS):
        rc, fp_, ft = rod[i], extra["pillar"][i]["extrapolated"], extra["total"][i]
        rot, tra = extra["rotation"][i]["extrapolated"], \
            extra["translation"][i]["extrapolated"]
        sh = {k: rc[k] / rc["total"] for k in ("bending", "shear", "rotation")}
        st.row(f"h_c = {h_c * 1e6:.0f} um (l = {(H_P - h_c / 2) * 1e6:.0f} um): FE "
               "pillar compliance vs the rod formula l^3/(3EI) + l/(kappa_s G A) + "
               "3(1-nu) l^2/(8GR^3)",
               f"informational: formula {rc['total']:.4g} m/N (bending "
               f"{100 * sh['bending']:.0f} %, shear {100 * sh['shear']:.0f} %, base "
               f"rotation {100 * sh['rotation']:.0f} %)",
               f"FE {fp_:.4g} m/N, FE/formula = {fp_ / rc['total']:.3f}; with the base "
               f"translation: FE {ft['extrapolated']:.4g} vs formula + c_self "
               f"{rc['total'] + rc['self']:.4g} m/N", None)
        st.row(f"h_c = {h_c * 1e6:.0f} um: base rotation per moment and base "
               "translation per force",
               f"informational: half-space punch {rc['rotation_per_moment']:.4g} "
               f"rad/(N m), c_self = (2-nu)/(8GR) = {rc['self']:.4g} m/N",
               f"FE {rot:.4g} rad/(N m) ({rot / rc['rotation_per_moment']:.3f} x), "
               f"{tra:.4g} m/N ({tra / rc['self']:.3f} x c_self)", None)
    # --- block size ----------------------------------------------------------------
    if blocks:
        ref = blocks[(10.0, "free")]
        for (b, lat), v in blocks.items():
            if (b, lat) == (10.0, "free"):
                continue
            d = {q: [v[q][i] / ref[q][i] - 1 for i in range(len(HCS))]
                 for q in ("pillar", "rotation", "translation")}
            st.row(f"block {b:g} R, lateral face {lat} (s = 2) vs 10 R free",
                   "informational: the block's effect",
                   "; ".join(f"{q} {100 * min(x):+.2f}..{100 * max(x):+.2f} %"
                             for q, x in d.items()), None)
    # --- large deflection ------------------------------------------------------------
    paths, rodp = {}, {}
    steps = 6 if quick else 12
    with Timer() as tnh:
        for i, h_c in enumerate(HCS):
            ell = H_P - h_c / 2
            f_max = 1.0 * ell / extra["pillar"][i]["extrapolated"]   # linear w/l = 1
            paths[h_c] = _path(cache, 1, h_c, steps, f_max)
            lo = np.asarray(paths[h_c]["loads"])
            c = [pairmech.cantilever(float(F), ell, pil, mat) for F in lo[1:]]
            rodp[h_c] = {"deflection": [0.0] + [r.deflection for r in c],
                         "shortening": [0.0] + [r.shortening for r in c]}
    data["paths"] = {f"{h * 1e6:.0f}um": v for h, v in paths.items()}
    data["rod_paths"] = {f"{h * 1e6:.0f}um": v for h, v in rodp.items()}
    for h_c in HCS:
        pth, rp = paths[h_c], rodp[h_c]
        ell = pth["lever_arm"]
        w = np.asarray(pth["deflection"]) - np.asarray(pth["translation"])
        wr = np.asarray(rp["deflection"])
        sr, sf = np.asarray(rp["shortening"]), np.asarray(pth["shortening"])
        st.row(f"h_c = {h_c * 1e6:.0f} um: large-deflection path (neo-Hookean FE, s = 1, "
               f"{len(pth['loads']) - 1} steps) vs pairmech.cantilever",
               "informational: errors at the last load",
               f"w/l FE {w[-1] / ell:.3f} vs rod {wr[-1] / ell:.3f} (rod/FE "
               f"{wr[-1] / w[-1]:.3f}); shortening/l FE {sf[-1] / ell:.3f} vs rod "
               f"{sr[-1] / ell:.3f}; Newton {max(pth['newton'])} iterations at most",
               None)
    st.data = data
    st.notes.append(f"neo-Hookean paths {tnh.seconds:.0f} s")
    _figures(st, levels, conv, extra, paths, rodp, rod)
    return st


def _figures(st, levels, conv, extra, paths, rodp, rod):
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    h = np.array([conv[s]["mesh_size"] for s in levels])
    for i, h_c in enumerate(HCS):
        f = np.array(extra["pillar"][i]["values"])
        ax[0].plot(h * 1e6, f / rod[i]["total"], "o-", label=f"h_c = {h_c * 1e6:.0f} µm")
        ax[0].axhline(extra["pillar"][i]["extrapolated"] / rod[i]["total"],
                      color=f"C{i}", ls=":", lw=0.8)
    ax[0].set_xlabel("cell size in the pillar (µm)")
    ax[0].set_ylabel("FE pillar compliance / rod formula")
    ax[0].set_xlim(left=0)
    ax[0].legend(fontsize=7)
    for i, h_c in enumerate(HCS):
        p, r = paths[h_c], rodp[h_c]
        ell = p["lever_arm"]
        F = np.asarray(p["loads"]) * 1e6
        w = (np.asarray(p["deflection"]) - np.asarray(p["translation"])) / ell
        ax[1].plot(w, F, "-", color=f"C{i}", label=f"FE, h_c = {h_c * 1e6:.0f} µm")
        ax[1].plot(np.asarray(r["deflection"]) / ell, F, "--", color=f"C{i}")
        ax[1].plot(F * 1e-6 * rod[i]["total"] / ell, F, ":", color=f"C{i}", lw=0.8)
        ax[2].plot(np.asarray(p["shortening"]) / ell, F, "-", color=f"C{i}")
        ax[2].plot(np.asarray(r["shortening"]) / ell, F, "--", color=f"C{i}")
    ax[1].set_xlabel("deflection (minus base translation) / l")
    ax[1].set_ylabel("lateral load F (µN)")
    ax[1].legend(fontsize=7)
    ax[2].set_xlabel("shortening / l")
    ax[2].set_ylabel("lateral load F (µN)")
    st.figure(fig, "study14_fe_pillar.png",
              "FE reference of one pillar on a 10 R block. Left: small-load pillar "
              "compliance (base translation subtracted) over the rod formula on three "
              "meshes (dotted: Richardson extrapolation). Middle, right: load path, "
              "neo-Hookean FE (solid, s = 1), pairmech.cantilever (dashed), linear "
              "rod formula (dotted).")


def interpret(data) -> str:
    ex, rod = data["extrapolated"], data["rod"]
    ratios = [ex["pillar"][i]["extrapolated"] / rod[i]["total"]
              for i in range(len(rod))]
    rots = [ex["rotation"][i]["extrapolated"] / rod[i]["rotation_per_moment"]
            for i in range(len(rod))]
    tras = [ex["translation"][i]["extrapolated"] / rod[i]["self"]
            for i in range(len(rod))]
    return (
        "Finite elements (scikit-fem, Taylor-Hood Q2/Q1, exactly incompressible, "
        "isoparametric O-grid mesh; see docs/model/fe_reference.md) of one pillar on a "
        "10 R block. The small-load pillar compliance, base translation subtracted, "
        f"is {min(ratios):.3f}-{max(ratios):.3f} x the rod formula over h_c = 4-16 µm "
        "(extrapolated from three meshes); the base rotation per moment is "
        f"{min(rots):.3f}-{max(rots):.3f} x the half-space punch value and the base "
        f"translation {min(tras):.3f}-{max(tras):.3f} x c_self. The large-deflection "
        "rows compare the neo-Hookean path with pairmech.cantilever.")
