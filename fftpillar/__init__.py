"""fftpillar: frictional sliding of interdigitated micropillar arrays.

A layer-based model (Kaur, Xiao, Karnal, Hui, Jagota, Langmuir 2026): each
substrate is represented by one node per pillar base; the in-plane compliance of
the substrate couples every base to every other, pillar-pillar contacts give local
forces, and each increment of sliding is relaxed to equilibrium.  The substrate
compliance is a dense matrix (the paper's reference) or a Green's-function
convolution on the pillar lattice evaluated by FFT.

Quick start::

    import math
    import fftpillar as fp

    iface = fp.Interface.open((15, 15), (27, 27), 20e-6, radius=5e-6,
                              height=16e-6, theta=math.radians(5), lam=1.006)
    law = fp.BendingLaw(h_c=8e-6)
    result = fp.slide(iface, law, fp.Material(), fp.Drive(travel=40e-6))
    result.shear_stress  # Pa, one value per increment

Units are SI throughout (m, N, Pa, rad).  See the model document (``docs/model/``) for the equations.
"""

from .contact import BeamLaw, BendingLaw, Pillars, QuarticLaw, RodLaw, TableLaw
# ``fftpillar.dislocations`` is a module that can be called: fftpillar.dislocations(
# source) finds the dislocation lines, fftpillar.dislocations.track(source) follows them
from . import dislocations
from .dislocations import Dislocations, frank_bilby
from .fit import QuarticFit, fit_quartic
from .lattice import Interface, Layer
from .model import Model
from .relax import RelaxResult
from .runner import load_run
from .sliding import Drive, Increment, Relaxation, SlideResult, State, collect, islide, slide
from .substrate import DenseSubstrate, Material, make_substrate
from .evaluate import LoadControlResult, slide_at_normal_stress
from ._version import __version__

__all__ = [
    "BeamLaw", "BendingLaw", "Drive", "DenseSubstrate", "Increment", "Interface", "Layer", "Material",
    "Model", "Pillars", "QuarticLaw", "Relaxation", "RelaxResult", "SlideResult", "State",
    "collect", "islide", "load_run", "make_substrate", "slide",
    "QuarticFit", "fit_quartic", "LoadControlResult", "slide_at_normal_stress",
    "RodLaw", "TableLaw", "Dislocations", "dislocations", "frank_bilby",
]
