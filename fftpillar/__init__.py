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
    law = fp.RodLaw(h_c=8e-6)          # the default pair law
    result = fp.slide(iface, law, fp.Material(), fp.Drive(travel=40e-6))
    result.shear_stress  # Pa, one value per increment

Units are SI throughout (m, N, Pa, rad).  See the model document (``docs/model/``) for the equations.
"""

# The public names are imported when first used (PEP 562), so that ``import
# fftpillar`` and ``fftpillar --version`` do not load numpy, scipy, pyfftw and numba
# (measured: ``fftpillar --version`` 1.6 s -> 0.05 s).  Name -> defining module.
_PUBLIC = {
    "BeamLaw": "contact", "BendingLaw": "contact", "Pillars": "contact",
    "QuarticLaw": "contact", "RodLaw": "contact", "TableLaw": "contact",
    "Dislocations": "dislocations", "frank_bilby": "dislocations",
    "QuarticFit": "fit", "fit_quartic": "fit",
    "Interface": "lattice", "Layer": "lattice",
    "Model": "model", "RelaxResult": "relax", "load_run": "runner",
    "Drive": "sliding", "Increment": "sliding", "Relaxation": "sliding",
    "SlideResult": "sliding", "State": "sliding", "collect": "sliding",
    "islide": "sliding", "slide": "sliding",
    "DenseSubstrate": "substrate", "Material": "substrate", "make_substrate": "substrate",
    "LoadControlResult": "evaluate", "slide_at_normal_stress": "evaluate",
}

from ._version import __version__

__all__ = [
    "BeamLaw", "BendingLaw", "Drive", "DenseSubstrate", "Increment", "Interface", "Layer", "Material",
    "Model", "Pillars", "QuarticLaw", "Relaxation", "RelaxResult", "SlideResult", "State",
    "collect", "islide", "load_run", "make_substrate", "slide",
    "QuarticFit", "fit_quartic", "LoadControlResult", "slide_at_normal_stress",
    "RodLaw", "TableLaw", "Dislocations", "dislocations", "frank_bilby",
]


def __getattr__(name):
    """Import a public name (or a submodule, e.g. the callable
    ``fftpillar.dislocations``) on first use."""
    import importlib
    import importlib.util
    import sys
    if name in _PUBLIC:
        value = getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
    elif f"{__name__}.{name}" in sys.modules:      # imported already (or stood in for)
        value = sys.modules[f"{__name__}.{name}"]
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
