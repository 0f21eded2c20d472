"""Study 9: the QuarticLaw options (transverse rule x cut-off rule) on the paper's patch.

Sensitivity of the friction stress and the mean normal stress to the quartic law's
options, and whether each combination converges, on the paper's 41 x 41 over 57 x 57
open patch (lambda = 1.006, a = 20 um, R = 5 um, h_p = 16 um, PDMS half-spaces, FFT),
theta = 0 and 5 deg, h_c = 8 um, travel 4a at dY = a/25, stresses averaged over
Y in [a, 4a].

The coefficient table is SYNTHETIC (the paper's fits are not public): a cubic
P/delta with the bending law's Timoshenko initial slope k = 0.597 N/m at h_c = 8 um
and a smooth end of the lobe at 6 mm (20 um = 4R at alpha = 300),

    k = 0.597; p4 = k*300/1e3; de = 6.0
    tab = [[2.4, 2*p4/de**3, -3*p4/de**2, 0.0, p4]]      # SYNTHETIC

Combinations that the library refuses at construction (ValueError: no equilibrium)
are probed with ``allow_no_equilibrium=True`` along the same slide up to their third
unconverged increment, to record the measurement behind the refusal.  The bending law (the former default) is run on the same
set-up as a reference.

Run: ``python validation/study_9_quartic_options.py [--quick]`` (~15 min on 2 busy
cores); writes ``validation/results/study_9.json``.  ``--rows-only`` rebuilds the
table from the saved runs.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np

from common import A, Study, Timer, log, material

import fftpillar as fp

H_C = 8e-6
ALPHA = 300.0
K_SYNTH = 0.597                     # N/m, the bending law's k at h_c = 8 um
P4 = K_SYNTH * ALPHA / 1e3          # N/mm
DE = 6.0                            # mm, end of the lobe (double root)
TABLE = [[2.4, 2 * P4 / DE**3, -3 * P4 / DE**2, 0.0, P4]]   # SYNTHETIC
TRANSVERSE = ("zero", "contact", "ratio")
CUTOFFS = ("never", "offset_gt_radius", "overlap_gt_radius")
MAX_ITER = 3000


def _interface(theta_deg, n_top, n_bottom):
    return fp.Interface.open((n_top, n_top), (n_bottom, n_bottom), A, radius=5e-6,
                             height=16e-6, theta=math.radians(theta_deg), lam=1.006)


def _slide(iface, law, travel, step):
    with Timer() as t, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # travel warnings of the default offset
        res = fp.slide(iface, law, material(), fp.Drive(travel=travel, step=step),
                       relaxation=fp.Relaxation(max_iter=MAX_ITER), mode="fft")
    return res, t.seconds


def _probe(iface, law, travel, step, stop_after=3):
    """Increments of a slide up to the ``stop_after``-th unconverged one."""
    from fftpillar.model import Model
    model = Model(iface, law, material(), mode="fft")
    out = {"n_increments": 0, "n_converged": 0, "first_unconverged_drive": None,
           "max_residual": 0.0, "iterations": 0}
    with Timer() as t, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for inc in fp.islide(model, fp.Drive(travel=travel, step=step),
                             fp.Relaxation(max_iter=MAX_ITER)):
            out["n_increments"] += 1
            out["n_converged"] += bool(inc.converged)
            out["max_residual"] = max(out["max_residual"], float(inc.residual))
            out["iterations"] += int(inc.iterations)
            if not inc.converged and out["first_unconverged_drive"] is None:
                out["first_unconverged_drive"] = float(inc.drive)
            if out["n_increments"] - out["n_converged"] >= stop_after:
                break
    out["seconds"] = t.seconds
    return out


def _record(res, seconds, window):
    sel = (res.drive >= window[0] - 1e-15) & (res.drive <= window[1] + 1e-15)
    tau = res.shear_stress[sel]
    return {"friction_stress": float(tau.mean()) if sel.any() else None,
            "std": float(tau.std()) if sel.any() else None,
            "mean_normal_stress": float(res.normal_stress[sel].mean()) if sel.any()
            else None,
            "n_increments": int(res.converged.size),
            "n_converged": int(res.converged.sum()),
            "max_residual": float(np.max(res.residual)),
            "iterations": int(res.iterations.sum()), "seconds": seconds}


def _quartic(transverse, cutoff, allow):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return fp.QuarticLaw(h_c=H_C, table=TABLE, alpha=ALPHA, transverse=transverse,
                             cutoff_rule=cutoff, allow_no_equilibrium=allow)


TEXT = (
    "Quartic law with a SYNTHETIC table (k = 0.597 N/m initial slope, lobe to 20 µm). "
    "Only transverse = 'zero' has equilibria: 'ratio' jumps on at incipient contact "
    "and 'contact' pushes pairs across the abrupt releases, so no increment "
    "converges at θ = 5° with either, with any cut-off; both are refused unless "
    "allow_no_equilibrium=True (at θ = 0 'contact' with the slip cut-off 'converges' "
    "only because that cut-off switches every pair off). With 'zero': the slip "
    "reading 'offset_gt_radius' gives exactly zero friction at θ = 0 (every contact "
    "on the interdigitated patch has |Δx| > R: the columns are a/2 = 2R apart and "
    "the moiré moves them by at most 2.4 µm) and 38 % less than 'never' at 5°; it "
    "would also zero the mm-5x5 example (glancing contacts at |Δx| = 2.12 mm > R). "
    "The literal 'overlap_gt_radius' equals 'never' at θ = 0 (no contact there has "
    "|Δx| < R) and gives 63 % less at 5°. Default: cutoff_rule = 'never', "
    "transverse = 'zero'.")


def _table(st, rows):
    """The study rows from the recorded runs."""
    for r in rows:
        name = r.get("law") or f"quartic {r['transverse']} / {r['cutoff_rule']}"
        if r.get("refused"):
            st.row(f"θ = {r['theta_deg']:.0f}°, {name}: refused at construction; probe "
                   "with allow_no_equilibrium=True up to its 3rd unconverged increment",
                   "informational (the refusal stands on the θ where it fails)",
                   f"{r['n_converged']}/{r['n_increments']} converged (first failure at "
                   f"Y = {r['first_unconverged_drive']}), residual ≤ "
                   f"{r['max_residual']:.1e} N", None)
        else:
            st.row(f"θ = {r['theta_deg']:.0f}°, {name}: τ̄ = "
                   f"{r['friction_stress'] / 1e3:.2f} kPa (std {r['std'] / 1e3:.2f}), "
                   f"σ̄_n = {r['mean_normal_stress'] / 1e3:.3f} kPa",
                   "every increment converges",
                   f"{r['n_converged']}/{r['n_increments']}",
                   r["n_converged"] == r["n_increments"])


def run(quick: bool = False) -> Study:
    st = Study("study_9", "QuarticLaw options: transverse x cut-off on the paper's "
               "patch (SYNTHETIC table)")
    n_t, n_b = (14, 26) if quick else (41, 57)
    travel, step = 4 * A, A / 25
    window = (A, travel)
    rows = []
    for theta in (0.0, 5.0):
        iface = _interface(theta, n_t, n_b)
        for transverse in TRANSVERSE:
            for cutoff in CUTOFFS:
                entry = {"theta_deg": theta, "transverse": transverse,
                         "cutoff_rule": cutoff, "table": "SYNTHETIC"}
                try:
                    law = fp.QuarticLaw(h_c=H_C, table=TABLE, alpha=ALPHA,
                                        transverse=transverse, cutoff_rule=cutoff)
                    entry["refused"] = None
                    res, sec = _slide(iface, law, travel, step)
                    entry.update(_record(res, sec, window))
                except ValueError as exc:
                    entry["refused"] = str(exc)
                    entry.update(_probe(iface, _quartic(transverse, cutoff, True),
                                        travel, step))
                sec = entry["seconds"]
                log(f"study 9 theta={theta} {transverse}/{cutoff}: "
                    f"{entry['n_converged']}/{entry['n_increments']} converged, "
                    f"tau={entry.get('friction_stress')}, {sec:.0f} s")
                rows.append(entry)
        for law_name, law in (("bending", fp.BendingLaw(h_c=H_C)),):
            res, sec = _slide(iface, law, travel, step)
            entry = {"theta_deg": theta, "law": law_name, **_record(res, sec, window)}
            rows.append(entry)
            log(f"study 9 theta={theta} {law_name}: tau={entry['friction_stress']}")
    st.data = {"patch": [n_t, n_b], "travel": travel, "step": step, "window": window,
               "h_c": H_C, "alpha": ALPHA, "table_SYNTHETIC": TABLE,
               "max_iter": MAX_ITER, "rows": rows}
    _table(st, rows)
    st.text = TEXT
    return st


def rebuild_rows() -> Study:
    """The Study from the saved runs (rows and text from this file's code)."""
    import json
    from common import RESULTS
    saved = json.loads((RESULTS / "study_9.json").read_text())
    st = Study("study_9", saved["title"])
    st.data, st.seconds, st.text = saved["data"], saved["seconds"], TEXT
    _table(st, st.data["rows"])
    return st


if __name__ == "__main__":
    if "--rows-only" in sys.argv[1:]:
        study = rebuild_rows()
    else:
        study = run(quick="--quick" in sys.argv[1:])
    study.save()
    for row in study.rows:
        print(f"{row.verdict:8s} {row.check} | {row.measured}")
