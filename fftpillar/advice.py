"""Warnings about valid runs whose results are likely not what was meant.

Nothing here refuses a run: the values are legal, but experience says the
results mislead (issue 23).  :func:`input_warnings` looks at a run before it
starts, :func:`result_warnings` at its curve when it ends; the command line
prints both (``warning: ...`` lines) and records them in ``summary.json``
``warnings``.  :func:`cell_note` is the line that says which angle and ratio a
periodic cell realises (on screen only; ``summary.json`` has them in
``geometry``).

The thresholds, and the measurements behind them:

- **Coarse steps**: ``[drive] step`` above a/5 (a the bottom spacing).  On the
  small example, dY = a/2, a and 3a gave a friction stress 18 %, 50 % and 65 %
  below the converged one, with every increment "converged"; a/5 is the
  experiment examples' step, converged to 2 % (validation study 12).  Adaptive
  drives refine their own steps and are not warned about.
- **Lengths not in metres**: a bottom spacing above 0.1 m or below 0.1 um
  (``spacing = 20`` meant 20 um: no pair ever touched, friction 0, status
  complete).  The mm-scale FE example (a = 6 mm) is well inside.
- **Moduli not in pascals**: a substrate shear modulus below 1 kPa or above
  100 GPa (``shear_modulus = 0.67`` meant 0.67 MPa).  PDMS is 0.1-3 MPa.
- **No contact at all**: no recorded increment had an engaged pair.
- **A tolerance too loose to relax**: the pair and the substrate shear stress
  (equal at equilibrium) differ by more than 1 % of the largest shear stress in
  some converged increment (``ftol = 1e308`` "converges" at iteration 0).  With
  the default ftol they agree to ~1e-5 (6e-6 on the small example).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["input_warnings", "result_warnings", "cell_note", "COARSE_STEP_FRACTION",
           "SPACING_RANGE", "SHEAR_MODULUS_RANGE", "STRESS_MISMATCH"]

#: Steps above this fraction of the bottom spacing are warned about.
COARSE_STEP_FRACTION = 0.2
#: Bottom spacings (m) outside this range look like another unit.
SPACING_RANGE = (1e-7, 0.1)
#: Substrate shear moduli (Pa) outside this range look like another unit.
SHEAR_MODULUS_RANGE = (1e3, 1e11)
#: Relative disagreement of pair and substrate shear stress that is warned about.
STRESS_MISMATCH = 0.01


def input_warnings(spec, interface, drive_values) -> list[str]:
    """Warnings about a run file's values, before the run (list of one-line str).

    Parameters
    ----------
    spec : fftpillar.config.RunSpec
    interface : fftpillar.lattice.Interface
        The run's interface (its bottom spacing a, m).
    drive_values : ndarray, shape (n + 1,)
        The drive values Y, m.
    """
    out = []
    a = float(interface.bottom.spacing)
    drive = spec.drive
    if not drive.adaptive and len(drive_values) > 1:
        step = float(np.max(np.diff(drive_values)))
        if step > COARSE_STEP_FRACTION * a * (1 + 1e-9):
            out.append(f"[drive] step = {step:.6g} m is {step / a:.3g} a (a = {a:.6g} m), "
                       f"above a/5: steps of a/2, a and 3a gave friction stresses 18 %, "
                       "50 % and 65 % below the converged one with every increment "
                       "converged; use step <= a/5 (or [drive] adaptive = true)")
    lo, hi = SPACING_RANGE
    if not lo <= a <= hi:
        out.append(f"[geometry] spacing: the bottom spacing is {a:.6g} m; lengths are in "
                   "metres (20 um is 20e-6)")
    g = float(spec.material.shear_modulus)
    lo, hi = SHEAR_MODULUS_RANGE
    if not lo <= g <= hi:
        out.append(f"[material] shear_modulus = {g:.6g} Pa lies outside {lo:g}-{hi:g} Pa; "
                   "moduli are in pascals (PDMS: 0.67 MPa is 0.67e6)")
    return out


def result_warnings(curve: dict) -> list[str]:
    """Warnings about a run's recorded curve (list of one-line str).

    Parameters
    ----------
    curve : dict
        The curve columns (:func:`fftpillar.io.read_curve`'s keys):
        ``n_contacts``, ``shear_stress``, ``substrate_shear_stress`` (Pa),
        ``converged``.
    """
    out = []
    contacts = np.asarray(curve.get("n_contacts", []))
    if len(contacts) and not np.any(contacts > 0):
        out.append(f"no pair of pillars was ever in contact ({len(contacts)} increments): "
                   "check the lengths (metres), h_c, the offset and the travel")
    tau = np.asarray(curve.get("shear_stress", []), dtype=float)
    sub = np.asarray(curve.get("substrate_shear_stress", []), dtype=float)
    ok = np.asarray(curve.get("converged", np.ones(len(tau), bool)), dtype=bool)
    if len(tau) and len(sub) == len(tau):
        ok = ok & np.isfinite(tau) & np.isfinite(sub)
        scale = float(np.max(np.abs(tau[ok]), initial=0.0))
        if scale > 0:
            worst = float(np.max(np.abs(tau[ok] - sub[ok]))) / scale
            if worst > STRESS_MISMATCH:
                out.append(f"the pair and the substrate shear stress, equal at "
                           f"equilibrium, differ by up to {100 * worst:.3g} % of the "
                           "largest shear stress in converged increments: "
                           "[relaxation] ftol is too loose to relax")
    return out


def cell_note(spec, interface) -> str | None:
    """The line that says what a periodic cell realises, or None for open patches.

    A commensurate cell changes theta and lambda slightly (5 deg and 1.006 become
    e.g. 4.9503 deg and 1.005724); the run uses the realised values.
    """
    if spec.geometry.kind != "periodic":
        return None
    theta, lam = math.degrees(interface.theta), float(interface.lam)
    return (f"periodic cell: theta = {theta:.6g} deg, lambda = {lam:.7g} used (asked "
            f"{spec.geometry.theta_deg:.6g} deg, {spec.geometry.lam:.7g}); "
            f"{interface.top.n_sites} top + {interface.bottom.n_sites} bottom pillars")
