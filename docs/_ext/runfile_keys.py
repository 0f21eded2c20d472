"""Units and allowed ranges of every run-file key, for the generated reference.

The run-file reference (docs/runfile.md) is generated from the configuration
dataclasses: the tables and their classes from :data:`fftpillar.config.TABLES` and
:data:`fftpillar.config.LAWS`, each key's type and default from the dataclass
field, its description from the class's numpydoc ``Parameters`` section.  What the
code does not say in a machine-readable form -- the unit and the allowed range of
each key -- is kept here, keyed by class name and field name.
``tests/test_docs_reference.py`` fails when a key of any table has no entry here
(or no description in its class's docstring), and when an entry names a key that
no longer exists.

Each value is ``(unit, allowed range)``; ``"-"`` for a dimensionless quantity.

:data:`NONE_DEFAULTS` says what a key whose dataclass default is ``None`` means
when it is left out (the value the code then uses, or the rule that computes it):
the reference shows it in the "default" column instead of "not set".  The tests
check the numbers against the code.
"""

from __future__ import annotations

from fftpillar.model import DEFAULT_SKIN
from fftpillar.supercell import DEFAULT_MAX_SITES, DEFAULT_TOL

KEY_META = {
    "Geometry": {
        "kind": ("-", '"open" or "periodic"'),
        "spacing": ("m", "> 0"),
        "radius": ("m", "> 0 and < spacing / 2"),
        "height": ("m", "> 0"),
        "theta_deg": ("degree", "any finite angle (the paper: 0, 5, 15, 30, 45)"),
        "lam": ("-", "> 0 (the paper: 1, 1.006, 1.023)"),
        "offset": ("m", "two finite numbers"),
        "direction": ("-", "two finite numbers, not both zero (normalised)"),
        "top_shape": ("sites", "two integers >= 1 (open only; required there)"),
        "bottom_shape": ("sites", "two integers >= 1 (open only; required there)"),
        "max_sites": ("sites", "integer >= 1 (periodic only)"),
        "min_sites": ("sites", "integer in [2, max_sites] (periodic only; not with "
                      "supercell)"),
        "tol": ("-", "> 0, relative strain (periodic only)"),
        "repeat": ("-", "integer >= 1 (periodic only)"),
        "supercell": ("lattice units", "[[p_b, q_b], [p_t, q_t]], integers, not both "
                      "zero in a pair (periodic only)"),
    },
    "Material": {
        "shear_modulus": ("Pa", "> 0, finite"),
        "poisson": ("-", "(-1, 0.5]"),
        "thickness": ("m", "> 0, or inf for a half-space"),
    },
    "BendingLaw": {
        "h_c": ("m", "(0, height]"),
        "mu": ("-", ">= 0"),
        "release": ("-", '"shortening", "stick" or "both"'),
        "transverse": ("-", '"zero", or "contact" with allow_no_equilibrium'),
        "friction_mu": ("-", ">= 0"),
        "lever_arm": ("m", "> 0"),
        "gap_length": ("m", "> 0"),
        "gap_rule": ("-", '"tilt" or "cantilever"'),
        "allow_no_equilibrium": ("-", "true or false"),
    },
    "BeamLaw": {
        "h_c": ("m", "(0, height]"),
        "mu": ("-", ">= 0"),
        "friction": ("-", "true or false"),
        "friction_mu": ("-", ">= 0"),
        "eps": ("-", "> 0"),
        "lever_arm": ("m", "> 0"),
        "gap_length": ("m", "> 0"),
        "gap_rule": ("-", '"tilt" or "cantilever"'),
    },
    "QuarticLaw": {
        "h_c": ("m", "(0, height], and 1e3 alpha h_c within the table's h_c_mm range"),
        "table": ("N, mm", "rows [h_c_mm, p1, p2, p3, p4], h_c_mm strictly increasing; "
                  "inline array or path of a CSV file relative to the run file"),
        "alpha": ("-", "> 0"),
        "mu": ("-", ">= 0"),
        "cutoff_rule": ("-", '"never", "offset_gt_radius" or "overlap_gt_radius"'),
        "transverse": ("-", '"zero", or "contact" / "ratio" with allow_no_equilibrium'),
        "gap_length": ("m", "> 0"),
        "gap_rule": ("-", '"tilt" or "cantilever"'),
        "allow_no_equilibrium": ("-", "true or false"),
        "normal_table": ("N, mm", "rows [h_c_mm, q1, q2, q3, q4] like table (its own h_c "
                         "column covering h_c); inline array or path of a CSV file; "
                         "omitted: the normal-force balance"),
    },
    "RodLaw": {
        "h_c": ("m", "(0, height]"),
        "mu": ("-", ">= 0 (Coulomb coefficient of the pair contact)"),
        "n_offsets": ("-", "integer >= 2, or omitted (the solver's default)"),
        "n_fractions": ("-", "integer >= 2, or omitted (the solver's default)"),
        "thickness": ("m", "> 0 or inf; omitted: [material] thickness"),
        "base_rotation": ("-", "true or false"),
        "cache_dir": ("-", "not a run-file key (the cache is $FFTPILLAR_CACHE)"),
    },
    "TableLaw": {
        "h_c": ("m", "the table's h_c"),
        "table": ("-", "path of a pair-table .npz file (fftpillar pair-table) relative "
                       "to the run file"),
    },
    "Relaxation": {
        "solver": ("-", '"auto", "euler", "fire" or "lbfgs"'),
        "form": ("-", '"compliance" or "stiffness"'),
        "ftol": ("N", "> 0"),
        "max_iter": ("iterations", "integer >= 0"),
        "on_fail": ("-", '"continue" or "stop"'),
        "step": ("solver units (see description)", "> 0"),
        "precondition": ("-", '"pair" or "none"'),
        "skin": ("m", ">= 0"),
        "max_move": ("m", "> 0"),
        "options": ("-", "keyword parameters of the chosen solver"),
        "release_guard": ("-", "true or false (FIRE only)"),
    },
    "Drive": {
        "travel": ("m", ">= 0; at most 10^7 increments"),
        "step": ("m", "> 0"),
        "start": ("m", "finite"),
        "normal_stress": ("Pa", "> 0, or absent for a fixed h_c"),
        "load_control": ("-", '"window" or "increment"'),
        "adaptive": ("-", "true or false (default false)"),
        "criterion": ("-", '"events" or "doubling" (adaptive only)'),
        "tol": ("-", "> 0 and < 1, relative shear stress (criterion doubling)"),
        "event_fraction": ("-", ">= 0 and < 1, per engaged pair (criterion events)"),
        "max_substeps": ("sub-steps", "a power of two from 1 to 2^20"),
    },
    "Substrate": {
        "mode": ("-", '"dense" or "fft"'),
        "options": ("-", "fft mode only: keyword options of the FFT substrate "
                    "(e.g. threads, FFTW's per transform; planner_effort, layout)"),
        "threads": ("threads", "integer >= 1; default $FFTPILLAR_THREADS, else the "
                    "physical cores (results bit for bit the same at any value)"),
    },
    "Output": {
        "snapshot_every": ("increments", "integer >= 0 (0: the last one only)"),
        "checkpoint_every": ("increments", "integer >= 0 (0: only when the run stops)"),
        "steady_window": ("m", "[Y_min, Y_max], finite, Y_min <= Y_max"),
    },
}


#: class name -> {key: the default of a key whose field default is None}: RST text,
#: ``code`` for a value the code uses as it is, plain words for a rule.
NONE_DEFAULTS = {
    "Geometry": {
        "theta_deg": "``0``",
        "lam": "``1``",
        "offset": "(a_b/2, a_b/2)",
        "top_shape": "**required** (open)",
        "bottom_shape": "**required** (open)",
        "max_sites": f"``{DEFAULT_MAX_SITES}``",
        "min_sites": "none: the smallest cell",
        "tol": f"``{DEFAULT_TOL!r}``",
        "repeat": "``1``",
        "supercell": "none: searched",
    },
    "BendingLaw": {"lever_arm": "h_p - h_c/2", "gap_length": "by ``gap_rule``"},
    "BeamLaw": {"lever_arm": "h_p - h_c/2", "gap_length": "by ``gap_rule``"},
    "QuarticLaw": {"gap_length": "by ``gap_rule``",
                   "normal_table": "none: the normal-force balance"},
    "RodLaw": {"n_offsets": "the solver's (81)", "n_fractions": "the solver's (201)",
               "cache_dir": "none"},
    "Relaxation": {"ftol": "from the model", "step": "from the model",
                   "skin": f"{DEFAULT_SKIN} R",
                   "max_move": "R/10 (FIRE), R/20 (L-BFGS)"},
    "Drive": {"step": "a_b / 100", "normal_stress": "none: a fixed h_c"},
    "Substrate": {"threads": "``$FFTPILLAR_THREADS``, else the physical cores"},
    "Output": {"steady_window": "the second half of the travel"},
}
