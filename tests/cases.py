"""Run files shared by the CLI, config and robustness tests."""

# A 3x3 over 6x6 open case at theta = 5 deg, lambda = 1.006 that relaxes in
# milliseconds: every table a run file needs, nothing optional.
TINY_CORE = """\
description = "tiny test case"
[geometry]
kind = "open"
spacing = 20e-6
radius = 5e-6
height = 16e-6
theta_deg = 5.0
lam = 1.006
top_shape = [3, 3]
bottom_shape = [6, 6]
offset = [6e-6, 4e-6]
[material]
shear_modulus = 0.67e6
poisson = 0.5
[contact]
law = "beam"
h_c = 8e-6
[drive]
travel = 4e-6
step = 0.5e-6
"""

# The same with frequent snapshots and checkpoints (resume tests).
TINY = TINY_CORE + """\
[output]
snapshot_every = 2
checkpoint_every = 3
"""
