"""Numbers and formulas the model pages state, recomputed from the code.

docs/model/pair_laws.md: the height of contact from which the shortening limit of
the bending law passes the head-on maximum 4R (was "11 µm"; the law gives 9.80 µm),
and the radial component at the exit of the ``transverse = "contact"`` force (was
missing its 1/(2R)).  docs/model/known_answers.md and the ``mm-5x5`` example: the
path it runs (glancing) and the paper's FE shear modulus.
"""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import fftpillar as fp
from fftpillar import laws
from fftpillar.pillars import Pillars

PAGE_DIR = Path(__file__).resolve().parent.parent / "docs" / "model"
PAGE = (PAGE_DIR / "pair_laws.md").read_text(encoding="utf-8")
R = 5e-6
PILLARS = Pillars(radius=R, height=16e-6, shear_modulus=0.67e6, poisson=0.5)


def test_shortening_limit_passes_4R_where_the_page_says():
    m = re.search(r"From h_c ≈ ([0-9.]+) µm up, the shortening limit lies beyond the "
                  r"head-on maximum 4R", PAGE)
    assert m, "the sentence on the 4R crossing is gone from pair_laws.md"
    stated = float(m.group(1)) * 1e-6
    crossing = brentq(lambda h: fp.BendingLaw(h_c=h).release_displacement(PILLARS)
                      - 4 * R, 4e-6, 16e-6, xtol=1e-12)
    # the page rounds to 0.1 um
    assert abs(stated - crossing) <= 0.05e-6, (stated, crossing)


@pytest.mark.parametrize("dx", [2e-6, 7.5e-6, 9e-6])
def test_radial_force_at_the_exit_is_the_pages_formula(dx):
    assert r"k\delta_y(2\Delta x^2 - 4R^2)/\bigl(2R\sqrt{4R^2-\Delta x^2}\bigr)" in PAGE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # "contact" warns: no equilibrium
        # "stick" with a huge friction coefficient: engaged up to the exit
        law = fp.BendingLaw(h_c=16e-6, transverse="contact", allow_no_equilibrium=True,
                            release="stick", friction_mu=1e6)
    c = np.sqrt(4 * R * R - dx * dx)
    rel = np.array([[dx, c * (1 - 1e-12)]])        # just inside d = 2R
    geom = laws.pair_geometry(rel, PILLARS)
    force = law.forces(geom)[0]
    radial = force @ (rel[0] / np.linalg.norm(rel[0]))
    k = law.stiffness(geom)[0]
    page = k * geom.delta_y[0] * (2 * dx * dx - 4 * R * R) / (2 * R * c)
    # 1e-9: the pair sits 1e-12 (relative) inside the exit, not on it
    assert radial == pytest.approx(page, rel=1e-9)
    assert np.sign(radial) == np.sign(dx - np.sqrt(2) * R)   # outward beyond sqrt(2) R


def test_the_fe_example_is_described_as_the_path_it_runs():
    """mm-5x5 runs a glancing path (was called the paper's head-on FE check) at the
    paper's FE shear modulus, 0.65 MPa (was 0.67 MPa)."""
    from fftpillar import config
    spec = config.load(config.example_path("mm-5x5"))
    assert spec.material.shear_modulus == 0.65e6
    iface = spec.geometry.build()
    start = iface.top.positions[0]
    e = iface.direction
    normal = np.array([-e[1], e[0]])
    ahead = (iface.bottom.positions - start) @ e > 0
    lateral = np.abs((iface.bottom.positions - start) @ normal)[ahead]
    met = lateral[lateral < 2 * iface.radius]         # the pillars the path touches
    assert met.size and np.all(met > 0.5 * iface.radius)   # glancing, none head-on
    description = config.example_description("mm-5x5")
    assert "glancing" in description and "head-on" not in description.split("(")[0]
    known = (PAGE_DIR / "known_answers.md").read_text(encoding="utf-8")
    assert "`mm-5x5`" in known and "glancing path" in known


def test_study_6_and_the_example_share_the_papers_modulus():
    path = PAGE_DIR.parent.parent / "validation" / "study_6_single_pillar.py"
    text = path.read_text(encoding="utf-8")
    m = re.search(r"R6, HP6, A6, G6, T6, NU6 = ([^\n]+)", text)
    values = [float(v) for v in m.group(1).split(",")]
    from fftpillar import config
    spec = config.load(config.example_path("mm-5x5"))
    assert values[3] == spec.material.shear_modulus
