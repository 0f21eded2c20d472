"""Study 14: a finite-element reference of one PDMS pillar on a substrate block.

One pillar (R = 5 um, h_p = 16 um, h/d = 1.6, G = 0.67 MPa, nu = 0.5), monolithic
with a cylindrical block of the same material (radius = depth = 10 R, bottom
clamped, lateral face free), loaded laterally by a dead traction on its
cross-section at the lever arm l = h_p - h_c/2, h_c = 4, 8, 12, 16 um.  Solved with
:mod:`fftpillar.fe` (scikit-fem, Taylor-Hood Q2/Q1, exactly incompressible); see
docs/model/fe_reference.md.

Compared with four rod descriptions of the same pillar:

(a) ``pairmech.cantilever`` (geometrically exact rod with shear and extension) on
    the half-space base rotation 3(1 - nu)/(8 G R^3) -- the "rod" pair law;
(b) the same on the layer's base rotation for the block's depth (10 R);
(c) the same on a rigid base (no base rotation);
(d) the bending law's linear Timoshenko cantilever, w = c_p F with
    c_p = l^3/(3EI) + l/(kappa_s G A), shortening c_sh w^2/l, no base tilt -- the
    "bending" pair law.

Measured: the small-load lateral stiffness at the load point (linear FE, two meshes:
the mesh-convergence row), the base rotation per moment, and the load path
(deflection, shortening, base rotation against the load) up to the peak pair force of
study 13 at each h_c, linear and neo-Hookean FE.  The FE deflection is taken
relative to the base section's mean translation (which the array model counts in
its substrate, not in the pillar).

Needs the optional extra (``pip install "fftpillar[fe]"``); without it the study
reports that it could not run.  Solutions are cached in
``results/study_14_partial.json``, keyed by the last commit of ``fftpillar/fe.py``
(the only library code they depend on, with :class:`fftpillar.pillars.Pillars`).
"""

from __future__ import annotations

import json

import numpy as np

import subprocess
from pathlib import Path

from common import Cache, RESULTS, Study, Timer, log, material, plt, R, H_P, G, NU

HCS = (4e-6, 8e-6, 12e-6, 16e-6)
F_LIN = 1e-6                 # N; linear solutions are reported per unit load
BLOCK = 10.0                 # block radius = depth, units of R
LEVELS = (1, 2)              # mesh refinements of the convergence row
NH_LEVEL = 1                 # mesh of the neo-Hookean paths
NH_STEPS = 8                 # load steps of a neo-Hookean path
CHECK_HC = 8e-6              # h_c of the neo-Hookean mesh check (s = 2)
CHECK_STEPS = 2
# Peak pair force P of study 13 (results/study_13.json, head-on, mu = 0.4) per h_c,
# N: the largest lateral load a pillar carries in the tabulated "rod" law.  Used when
# that file is absent.
PEAK_P = {4e-6: 4.915e-6, 8e-6: 6.553e-6, 12e-6: 9.008e-6, 16e-6: 12.610e-6}
# Tolerance of the rod (a, b) against the mesh-converged FE.  The rod model is a
# 1-D description of a stocky pillar (h/d = 1.6): no a-priori error bound exists.
# 10 % is what it must meet to resolve what it was built for -- the base tilt
# (+35 to +55 % of the compliance of the rigidly clamped pillar) and the
# large-deflection stiffening (the linear law's force is 1.5-2.6 x the exact rod's
# at the release, study 13) -- with a margin of 3x or more.
TOL = 0.10
MESH_TOL = 0.01              # s = 1 -> 2 change of the pillar compliance (see rows)


def _pillars():
    from fftpillar.pillars import Pillars
    return Pillars(radius=R, height=H_P, shear_modulus=G, poisson=NU)


def _git(*args) -> str:
    try:
        return subprocess.run(["git", *args], cwd=Path(__file__).resolve().parent,
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _fe_version():
    """Last commit of fftpillar/fe.py (+edits when it has uncommitted changes)."""
    c = _git("log", "-1", "--format=%h", "--", "../fftpillar/fe.py") or "unknown"
    return c + ("+edits" if _git("status", "--porcelain", "--",
                                 "../fftpillar/fe.py") else "")


def _key(*parts):
    return "|".join(str(p) for p in parts) + f"|fe {_fe_version()}"


def _peak_loads():
    path = RESULTS / "study_13.json"
    try:
        pairs = json.loads(path.read_text())["data"]["pairs"]
        return {h: float(pairs[f"{h * 1e6:.0f}um|dx=0R"]["peak_P"]) for h in HCS}
    except (OSError, KeyError, ValueError):
        return dict(PEAK_P)


def _linear(cache, s, block, lateral):
    from fftpillar import fe
    key = _key("linear", s, f"{block:.3g}R", lateral)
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
    key = _key("neo-hookean", s, f"{h_c * 1e6:.0f}um", steps, f"{f_max:.6g}N",
               f"{BLOCK:.3g}R")
    got = cache.get(key)
    if got is None:
        log(f"study 14: neo-Hookean s={s} h_c={h_c * 1e6:.0f} um, {steps} steps to "
            f"{f_max * 1e6:.3f} uN")
        r = fe.pillar_on_block(_pillars(), h_c, f_max, refinement=s,
                               block_radius=BLOCK * R, block_depth=BLOCK * R,
                               model="neo-hookean", steps=steps)
        got = {"loads": r.loads, "deflection": r.deflections,
               "shortening": r.shortenings, "translation": r.base_translations,
               "rotation": r.base_rotations, "newton": r.newton_iterations,
               "dofs": r.dofs, "seconds": r.seconds, "lever_arm": r.lever_arm}
        cache.put(key, got)
    return got


def _rods(loads, ell, pil):
    """The four rod descriptions (a)-(d) along ``loads``: deflection, shortening and
    base rotation, each shape (len(loads),)."""
    from fftpillar import laws, pairmech
    out = {}
    for name, mat, rot in (("a", material(), True),
                           ("b", material(thickness=BLOCK * R), True),
                           ("c", material(), False)):
        c = [pairmech.cantilever(float(F), ell, pil, mat, base_rotation=rot)
             for F in loads]
        out[name] = {"deflection": np.array([r.deflection for r in c]),
                     "shortening": np.array([r.shortening for r in c]),
                     "rotation": np.array([r.base_rotation for r in c])}
    c_p = laws.timoshenko(pil, 0.0, ell)[0]
    c_sh = laws.BendingLaw(h_c=2 * (H_P - ell)).shortening_coefficient(pil)
    w = c_p * np.asarray(loads, float)
    out["d"] = {"deflection": w, "shortening": c_sh * w**2 / ell,
                "rotation": np.zeros_like(w)}
    return out


def _force_at(deflections, f_max, ell, pil):
    """The load each rod description needs to reach the given deflections (m), N:
    what a displacement-driven pair law returns.  (a) and (c) by monotone cubic
    interpolation of 20 solutions on [0, 2.5 f_max] (checked in the study's rows:
    a direct solve at the interpolated force of (a) reaches the deflection to
    1e-4); (d) w / c_p."""
    from scipy.interpolate import PchipInterpolator
    from fftpillar import laws, pairmech
    w = np.asarray(deflections, float)
    out = {}
    grid = np.linspace(0.0, 2.5 * f_max, 21)
    for name, rot in (("a", True), ("c", False)):
        wd = [0.0] + [pairmech.cantilever(float(F), ell, pil, material(),
                                          base_rotation=rot).deflection
                      for F in grid[1:]]
        if w.max() > wd[-1]:
            raise RuntimeError(f"rod ({name}) does not reach w = {w.max():.3g} m")
        out[name] = PchipInterpolator(wd, grid)(w)
    out["d"] = w / laws.timoshenko(pil, 0.0, ell)[0]
    return out


ROD_NAMES = {"a": "rod, half-space tilt", "b": "rod, layer tilt (10 R)",
             "c": "rod, rigid base", "d": "bending law (linear, no tilt)"}


def _small_load(pil):
    """Small-load compliance (m/N) and base rotation per moment (rad/(N m)) of the
    rod descriptions, per h_c."""
    from fftpillar import fe, pairmech
    c_layer = pairmech.base_rotation_compliance(material(thickness=BLOCK * R), R)
    out = []
    for h_c in HCS:
        ell = H_P - h_c / 2
        rc = fe.rod_compliance(ell, pil)
        rigid = rc["bending"] + rc["shear"]
        out.append({"a": rigid + rc["rotation"], "b": rigid + c_layer * ell**2,
                    "c": rigid, "d": rigid, "rot_a": rc["rotation_per_moment"],
                    "rot_b": c_layer, "self": rc["self"]})
    return out


def run(quick: bool = False) -> Study:
    st = Study("study_14", "FE reference: one PDMS pillar (h/d = 1.6) on a block",
               law="none (single pillar: finite elements vs the rod model and the "
                   "bending law's cantilever)")
    st.solver = ("scikit-fem Q2/Q1 Taylor-Hood, nu = 0.5 exactly; sparse LU of the "
                 "quasi-definite neighbour + defect correction; Newton (GMRES "
                 "preconditioned by a reused LU) for neo-Hookean")
    try:
        from fftpillar import fe
        fe._skfem()  # noqa: SLF001 - the study asks whether the extra is installed
    except ImportError as exc:
        st.row("FE reference", "scikit-fem installed (pip install \"fftpillar[fe]\")",
               f"not run: {exc}", None)
        return st
    cache = Cache("study_14_partial")
    pil = _pillars()
    levels = LEVELS[:1] if quick else LEVELS
    peaks = _peak_loads()
    # cheap solutions first (a cut-off run keeps them; the cache resumes it)
    with Timer() as tlin:
        blocks = {(b, lat): _linear(cache, 1, b, lat)
                  for b, lat in ((5.0, "free"), (BLOCK, "free"), (20.0, "free"),
                                 (BLOCK, "clamped"))}
    with Timer() as tnh:
        paths = {h: _path(cache, NH_LEVEL, h, 4 if quick else NH_STEPS, peaks[h])
                 for h in HCS}
    with Timer() as tfine:
        conv = {s: _linear(cache, s, BLOCK, "free") for s in levels}
        check = None if quick else {
            s: _path(cache, s, CHECK_HC, CHECK_STEPS, peaks[CHECK_HC])
            for s in (NH_LEVEL, 2)}
    small = _small_load(pil)
    fine = conv[levels[-1]]
    data = {"h_c": HCS, "peak_loads": [peaks[h] for h in HCS], "tolerance": TOL,
            "convergence": {str(s): v for s, v in conv.items()},
            "blocks": {f"{b:g}R {lat}": v for (b, lat), v in blocks.items()},
            "rod_small_load": small, "paths": {}, "rod_paths": {}, "errors": {}}
    _rows_mesh(st, conv, levels, check)
    _rows_small(st, fine, small, data, levels[-1])
    _rows_blocks(st, blocks)
    for i, h_c in enumerate(HCS):
        p = paths[h_c]
        ell = p["lever_arm"]
        loads = np.asarray(p["loads"], float)
        rods = _rods(loads, ell, pil)
        tag = f"{h_c * 1e6:.0f}um"
        data["paths"][tag] = p
        data["rod_paths"][tag] = rods
        data["errors"][tag] = _rows_path(st, h_c, p, rods, fine, i)
    data["check_paths"] = check
    st.data = data
    made = {"linear s = 1": sum(v["seconds"] for v in blocks.values()),
            "neo-Hookean paths s = 1": sum(v["seconds"] for v in paths.values()),
            "linear s = 2": conv[levels[-1]]["seconds"] if len(levels) > 1 else 0.0,
            "neo-Hookean check s = 1, 2": sum(v["seconds"] for v in check.values())
            if check else 0.0}
    st.notes.append("FE solutions as computed (wall time, s; cached ones are not "
                    "recomputed): " + ", ".join(f"{k} {v:.0f}" for k, v in made.items())
                    + f"; this run: {tlin.seconds + tnh.seconds + tfine.seconds:.0f}")
    _figures(st, data, paths)
    return st


def _rel(x, ref):
    return float(x / ref - 1.0)


def _rows_mesh(st, conv, levels, check):
    if len(levels) < 2:
        return
    c1, c2 = conv[levels[0]], conv[levels[1]]
    d = {q: [_rel(c1[q][i], c2[q][i]) for i in range(len(HCS))]
         for q in ("pillar", "rotation", "translation")}
    worst = max(abs(v) for v in d["pillar"])
    st.row(f"mesh convergence, linear: pillar compliance (w - u_base)/F, base rotation "
           f"per moment, base translation, s = {levels[0]} ({c1['dofs']} unknowns) "
           f"relative to s = {levels[1]} ({c2['dofs']} unknowns), h_c = 4-16 µm",
           f"pillar compliance differs < {100 * MESH_TOL:.0f} % (then, if the order "
           "is >= 1, the s = 2 error is below it: 10x under the "
           f"{100 * TOL:.0f} % rod tolerance)",
           "; ".join(f"{q} {100 * min(v):+.2f}..{100 * max(v):+.2f} %"
                     for q, v in d.items()), worst < MESH_TOL)
    if check:
        a, b = check[levels[0]], check[levels[1]]
        w = [(np.asarray(x["deflection"]) - np.asarray(x["translation"]))[-1]
             for x in (a, b)]
        sh = [x["shortening"][-1] for x in (a, b)]
        ro = [x["rotation"][-1] for x in (a, b)]
        st.row(f"mesh convergence, neo-Hookean: h_c = {CHECK_HC * 1e6:.0f} µm at "
               f"{a['loads'][-1] * 1e6:.3f} µN ({CHECK_STEPS} steps), s = 1 relative "
               "to s = 2",
               "informational: the error of the s = 1 paths",
               f"deflection {100 * _rel(w[0], w[1]):+.2f} %, shortening "
               f"{100 * _rel(sh[0], sh[1]):+.2f} %, base rotation "
               f"{100 * _rel(ro[0], ro[1]):+.2f} %", None)


def _rows_small(st, fine, small, data, level):
    errs = {}
    for i, h_c in enumerate(HCS):
        c_fe, sm = fine["pillar"][i], small[i]
        e = {k: _rel(c_fe / sm[k], 1.0) for k in "abcd"}      # stiffness k = 1/c
        e.update(rot_a=_rel(sm["rot_a"], fine["rotation"][i]),
                 rot_b=_rel(sm["rot_b"], fine["rotation"][i]))
        errs[f"{h_c * 1e6:.0f}um"] = e
        st.row(f"h_c = {h_c * 1e6:.0f} µm (l = {(H_P - h_c / 2) * 1e6:.0f} µm): small-"
               f"load lateral stiffness, rod (a) half-space tilt and (b) layer tilt vs "
               f"FE (s = {level}), relative error",
               f"|error| < {100 * TOL:.0f} %",
               f"FE k = {1 / c_fe:.4g} N/m; (a) {1 / sm['a']:.4g} N/m "
               f"({100 * e['a']:+.1f} %), (b) {1 / sm['b']:.4g} N/m "
               f"({100 * e['b']:+.1f} %)", max(abs(e["a"]), abs(e["b"])) < TOL)
        st.row(f"h_c = {h_c * 1e6:.0f} µm: small-load lateral stiffness, (c) rigid "
               "base = (d) bending law (Timoshenko, no tilt) vs FE",
               "informational (the same in the linear limit)",
               f"{1 / sm['d']:.4g} N/m ({100 * e['d']:+.1f} %)", None)
        st.row(f"h_c = {h_c * 1e6:.0f} µm: base rotation per moment, (a) half-space "
               "punch 3(1-nu)/(8GR³) and (b) layer (10 R) vs FE",
               f"|error| < {100 * TOL:.0f} %",
               f"FE {fine['rotation'][i]:.4g} rad/(N m); (a) {sm['rot_a']:.4g} "
               f"({100 * e['rot_a']:+.1f} %), (b) {sm['rot_b']:.4g} "
               f"({100 * e['rot_b']:+.1f} %); base translation FE "
               f"{fine['translation'][i]:.4g} m/N = "
               f"{fine['translation'][i] / sm['self']:.3f} c_self",
               max(abs(e["rot_a"]), abs(e["rot_b"])) < TOL)
    data["errors_small_load"] = errs


def _rows_blocks(st, blocks):
    ref = blocks[(BLOCK, "free")]
    for (b, lat), v in blocks.items():
        if (b, lat) == (BLOCK, "free"):
            continue
        d = {q: [_rel(v[q][i], ref[q][i]) for i in range(len(HCS))]
             for q in ("pillar", "rotation", "translation")}
        st.row(f"block {b:g} R, lateral face {lat} vs {BLOCK:g} R free (s = 1)",
               "informational: the block's effect on the reference",
               "; ".join(f"{q} {100 * min(x):+.2f}..{100 * max(x):+.2f} %"
                         for q, x in d.items()), None)


def _rows_path(st, h_c, p, rods, fine, i):
    """Rows of one load path; returns the relative errors (rod vs neo-Hookean FE)."""
    ell = p["lever_arm"]
    loads = np.asarray(p["loads"], float)
    w_nh = np.asarray(p["deflection"]) - np.asarray(p["translation"])
    s_nh, r_nh = np.asarray(p["shortening"]), np.asarray(p["rotation"])
    w_lin = fine["pillar"][i] * loads        # linear FE, mesh s = 2
    err = {"w_linear_fe": _rel(w_lin[-1], w_nh[-1])}
    for k, r in rods.items():
        err[k] = {"deflection": _rel(r["deflection"][-1], w_nh[-1]),
                  "deflection_max": float(np.max(np.abs(
                      r["deflection"][1:] / w_nh[1:] - 1))),
                  "shortening": _rel(r["shortening"][-1], s_nh[-1]),
                  "rotation": _rel(r["rotation"][-1], r_nh[-1])}
    from fftpillar import pairmech
    forces = _force_at(w_nh[1:], loads[-1], ell, _pillars())
    for k, f in forces.items():
        r = f / loads[1:] - 1
        err[k]["force_at_deflection"] = float(r[-1])
        err[k]["force_at_deflection_max"] = float(np.max(np.abs(r)))
    direct = pairmech.cantilever(float(forces["a"][-1]), ell, _pillars(),
                                 material()).deflection
    err["interpolation"] = _rel(direct, w_nh[-1])
    F = loads[-1] * 1e6
    head = f"h_c = {h_c * 1e6:.0f} µm, F = 0-{F:.2f} µN (peak pair force, study 13)"
    ab = max(abs(err[k][q]) for k in "ab" for q in ("deflection_max", "rotation"))
    st.row(f"{head}: load path, rod (a) half-space tilt, (b) layer tilt vs "
           f"neo-Hookean FE (s = {NH_LEVEL}, {len(loads) - 1} steps): deflection "
           "(largest error along the path) and base rotation at the peak",
           f"|error| < {100 * TOL:.0f} %",
           f"FE w/l = {w_nh[-1] / ell:.3f}, shortening/l = {s_nh[-1] / ell:.3f}, "
           f"base rotation {r_nh[-1]:.3f} rad; "
           + "; ".join(f"({k}) w {100 * err[k]['deflection']:+.1f} % (max "
                       f"{100 * err[k]['deflection_max']:.1f} %), rotation "
                       f"{100 * err[k]['rotation']:+.1f} %" for k in "ab"), ab < TOL)
    fa = err["a"]
    st.row(f"{head}: force that reaches the FE deflection (what a displacement-driven "
           "pair law returns), rod (a) vs neo-Hookean FE",
           f"|error| < {100 * TOL:.0f} % along the path",
           f"{100 * fa['force_at_deflection']:+.1f} % at the peak (max "
           f"{100 * fa['force_at_deflection_max']:.1f} %); the rod's inverse checked "
           f"by a direct solve: {abs(err['interpolation']):.1e}",
           fa["force_at_deflection_max"] < TOL and abs(err["interpolation"]) < 1e-4)
    st.row(f"{head}: force that reaches the FE deflection, (c) rigid base and (d) "
           "bending law vs neo-Hookean FE",
           "informational",
           "; ".join(f"({k}) {100 * err[k]['force_at_deflection']:+.1f} % at the peak "
                     f"(max {100 * err[k]['force_at_deflection_max']:.1f} %)"
                     for k in "cd"), None)
    st.row(f"{head}: shortening at the peak, rods (a)-(d) vs neo-Hookean FE",
           "informational (second order in the deflection)",
           "; ".join(f"({k}) {rods[k]['shortening'][-1] / ell:.3f} l "
                     f"({100 * err[k]['shortening']:+.1f} %)" for k in "abcd"), None)
    st.row(f"{head}: deflection at the peak, (c) rigid base, (d) bending law, linear "
           "FE vs neo-Hookean FE",
           "informational",
           f"(c) {100 * err['c']['deflection']:+.1f} %, (d) "
           f"{100 * err['d']['deflection']:+.1f} % (max {100 * err['d']['deflection_max']:.1f}"
           f" % along the path), linear FE {100 * err['w_linear_fe']:+.1f} %", None)
    return err


def _figures(st, data, paths):
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    style = {"a": "--", "b": None, "c": "-.", "d": ":"}
    for i, h_c in enumerate(HCS):
        tag = f"{h_c * 1e6:.0f}um"
        p, rods = paths[h_c], data["rod_paths"][tag]
        ell = p["lever_arm"]
        F = np.asarray(p["loads"]) * 1e6
        w = (np.asarray(p["deflection"]) - np.asarray(p["translation"])) / ell
        col = f"C{i}"
        ax[0].plot(w, F, "o-", ms=3, color=col, label=f"FE, h_c = {h_c * 1e6:.0f} µm")
        ax[1].plot(np.asarray(p["shortening"]) / ell, F, "o-", ms=3, color=col)
        ax[2].plot(np.asarray(p["rotation"]), F, "o-", ms=3, color=col)
        for k, ls in style.items():
            if ls is None:
                continue
            r = rods[k]
            ax[0].plot(np.asarray(r["deflection"]) / ell, F, ls, color=col, lw=1)
            ax[1].plot(np.asarray(r["shortening"]) / ell, F, ls, color=col, lw=1)
            if k == "a":              # (c) and (d) do not tilt
                ax[2].plot(np.asarray(r["rotation"]), F, ls, color=col, lw=1)
    for k, ls in style.items():       # legend entries of the rod styles, in black
        if ls is not None:
            ax[0].plot([], [], ls, color="k", lw=1, label=f"({k}) {ROD_NAMES[k]}")
    ax[0].set_xlabel("deflection (minus base translation) / l")
    ax[0].set_ylabel("lateral load F (µN)")
    ax[0].legend(fontsize=6)
    ax[1].set_xlabel("shortening / l")
    ax[1].set_ylabel("lateral load F (µN)")
    ax[2].set_xlabel("base rotation (rad)")
    ax[2].set_ylabel("lateral load F (µN)")
    st.figure(fig, "study14_fe_pillar.png",
              "One pillar on a 10 R block under a lateral dead load at the contact "
              "height, up to the peak pair force of study 13. Solid with dots: "
              "neo-Hookean FE (s = 1); dashed: rod with the half-space base rotation "
              "(a); dash-dotted: rod on a rigid base (c); dotted: the bending law's "
              "linear cantilever (d). Left: deflection; middle: shortening; right: "
              "base rotation (FE and (a); (c) and (d) do not tilt).")


def interpret(data) -> str:
    e = data["errors_small_load"]
    pe = data["errors"]
    tags = list(e)

    worst = {k: max(max(abs(e[t][k]), abs(pe[t][k]["deflection_max"]),
                        pe[t][k]["force_at_deflection_max"]) for t in tags)
             for k in "ad"}
    verdict = ("The rod law is the closer of the two to the FE pillar (worst error "
               f"of stiffness, deflection or force {100 * worst['a']:.1f} % vs "
               f"{100 * worst['d']:.1f} %" if worst["a"] < worst["d"] else
               "The bending law is as close to the FE pillar as the rod law (worst "
               f"error {100 * worst['d']:.1f} % vs {100 * worst['a']:.1f} %")

    def span(vals):
        vals = [100 * v for v in vals]
        return f"{min(vals):+.1f} to {max(vals):+.1f} %"
    return (
        "Finite elements (scikit-fem, Taylor-Hood Q2/Q1, exactly incompressible; "
        "docs/model/fe_reference.md) of one pillar on a 10 R block against the rod "
        "descriptions. Small-load lateral stiffness: the rod with the half-space "
        f"base tilt (the \"rod\" law) is off by {span([e[t]['a'] for t in tags])}, "
        "the bending law's Timoshenko cantilever (no tilt) by "
        f"{span([e[t]['d'] for t in tags])}. At the peak pair force (neo-Hookean FE) "
        "the load-point deflection of the rod is off by "
        f"{span([pe[t]['a']['deflection'] for t in tags])}, the bending law's by "
        f"{span([pe[t]['d']['deflection'] for t in tags])}, and the force that "
        "reaches the FE deflection (what a pair law returns for a displacement) by "
        f"{span([pe[t]['a']['force_at_deflection'] for t in tags])} (rod) and "
        f"{span([pe[t]['d']['force_at_deflection'] for t in tags])} (bending law); "
        "the shortening by "
        f"{span([pe[t]['a']['shortening'] for t in tags])} (rod) and "
        f"{span([pe[t]['d']['shortening'] for t in tags])} (bending law). "
        f"{verdict}; docs/model/pair_mechanics.md, 'Which law is the default').")
