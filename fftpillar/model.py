"""The layer-based model: residual forces of both pillar layers for a drive Y.

Conventions
-----------
SI units.  Unknowns (:ref:`model-equilibrium`): ``u`` (N, 2), displacement of the top pillar
bases (layer II) relative to the rigid top surface (layer I); ``v`` (M, 2),
displacement of the bottom bases (layer III) relative to the fixed bottom surface
(layer IV).  Current base positions are ``X_top + Y e_s + u`` and ``X_bot + v``.

Pillar-pillar ("beam") forces ``F_b`` act on the bases; a substrate under base
displacement ``u`` pushes back with ``-K u``.  Equilibrium: ``F_b - K u = 0`` on both
layers, i.e. ``u = C F_b``.  Two equivalent residuals are offered to the solvers:

*stiffness form* (the paper's)
    state ``x = [u; v]`` (N+M, 2), residual ``F_b(x) - K x`` (N).
*compliance form*
    state ``x = [f_top; f_bot]``, the forces the pillars put on their substrates
    (N+M, 2); displacements ``u = C f``; residual ``F_b(C x) - x`` (N).  At
    ``u = C f`` one has ``K u = f``, so this residual *is* the force imbalance of the
    stiffness form; iterating on it is Euler preconditioned by C and needs only
    forward convolutions.

Fast residuals
--------------
:meth:`Model.force_function` returns the residual of one increment as a closure
``force_fn(x)`` for the solvers of :mod:`fftpillar.relax`.  It keeps a Verlet
candidate list: all pairs closer than ``2R + skin`` when the list was built,
rebuilt (with :func:`contact.find_pairs`, O(N)) only once some base has moved by
more than ``skin / 2`` since; every pair within ``2R`` is then on the list, and
its force is evaluated exactly as with a fresh search.  The list lives in the
closure, so a relaxation depends only on its starting state (resumed slides are
bit-identical).

The contact part of one call is one compiled contact pass
(:func:`fftpillar._contactpass.contact_pass`, the law's numbers from
:func:`contact.fused_law`): the list's rebuild test, the separations, the pair
geometry, the law's force and engaged flags, the accumulation onto both layers
and the restoring force, in one loop over the candidate pairs (split in two
halves on two threads when the model has ``threads >= 2``, the same bits) and a
loop that sums them in the pairs' order.
The numpy path (:func:`contact.pair_geometry`, the law's ``forces``,
:mod:`fftpillar._pairloops`) is the reference: the pass gives its bits (same
operations in the same order, tested for every law), and the numpy path runs
instead where that cannot be promised (a sliding direction off the axes, a
periodic cell with non-orthogonal cell vectors, a law registered later:
:func:`_fused_setup`) or where asked (``force_function(..., fused=False)``,
``Model.fused_contact``).

Mass weighting
--------------
:meth:`Model.preconditioner` gives the inverse mass of the Fourier-weighted
solvers, ``P = [K + k I]^-1`` (stiffness form) or ``(I + k C)^-1 = K P``
(compliance form), with ``k`` the mean active pair stiffness
(:meth:`Model.mean_pair_stiffness`).  It uses the substrate's own
``precondition`` where offered (FFT: a Fourier multiplier) and otherwise, for
the dense reference, the eigen-decomposition of C.

Fused compliance updates
------------------------
On periodic FFT cells the mass weighting is exact, ``P = [C^-1 + k I]^-1``, so the
compliance-form direction ``g = F - k P F`` has the displacement ``C g = P F``,
which the mass weighting has just computed.  The compliance-form preconditioner
of such a model therefore comes with its own *fused-update tracker*
(``precondition.tracker``): it keeps the last ``g`` and ``P F`` it computed, and
a force function built with that preconditioner (``force_function(...,
precondition=P)``), when its new state is ``x = x_prev + s g`` to rounding (every
Euler step: test in :func:`fftpillar._loops.linear_update`), updates
``C x = C x_prev + s P F`` instead of transforming x: one transform pair per
layer and iteration instead of two.  Any other state (FIRE's inertial steps, a
first call) is transformed as before.  The updated displacements differ from
``C x`` by rounding (they are re-transformed every :data:`REFRESH_EVERY`
updates, so the drift stays at the transforms' own rounding); open patches and
dense substrates are unchanged.

Open patches cannot have it exactly.  Their mass weighting is the formula of the
padded circulant embedding (eigenvalues floored) restricted to the sites,
``P = R [C_pad^-1 + k]^-1 E`` (E zero-extension onto the padded grid, R
restriction to the sites), while ``C = R C_pad E``; since ``E R`` is not the
identity on the padded grid (R drops the values outside the patch),
``C g = C F - k R C_pad E R [C_pad^-1 + k]^-1 E F`` is not ``P F``, nor any
combination of the spectra already computed: it needs the forward transform of
the restricted ``P F``, the very transform a fused update saves.  Kept as they
are (two transform pairs per layer and iteration); one pair would take another
open weighting, i.e. other iterates and other bits.

State passed, never parked
--------------------------
A :class:`Model` holds only what is fixed once built (geometry, law, substrates
and their spectral bounds); everything one increment computes lives in the
closures of that increment (its force function, its preconditioner and the
tracker the two share).  So one Model can serve several slides at once (two
generators of :func:`fftpillar.sliding.islide` interleaved give the bits of each
alone), and :meth:`Model.with_law` shares the substrates with no hidden state.

Residual forms
--------------
The two forms are small strategy objects (:class:`ComplianceForm`,
:class:`StiffnessForm`; the registry :data:`RESIDUAL_FORMS`, resolved by
:func:`residual_form`): each says how its state maps to displacements and
substrate forces (:meth:`ComplianceForm.fields`), how an equilibrium record is
put into its state, its plain stable step, its mass weighting and the unit of a
step cap.  Every method of :class:`Model` and :mod:`fftpillar.sliding` that takes
``form`` takes its name or the object.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from . import _contactpass, _loops, _pairloops, contact, resources
from .lattice import Interface
from .substrate import AUTO, Material, make_substrate, resolve_mode

__all__ = ["Model", "ContactState", "Candidates", "FORMS", "RESIDUAL_FORMS",
           "ResidualForm", "ComplianceForm", "StiffnessForm", "residual_form",
           "DEFAULT_SKIN", "MAX_SPREAD", "REFRESH_EVERY"]

#: Default Verlet skin of :meth:`Model.force_function`, in units of the pillar
#: radius R [choice, measured in benchmarks/bench_relax.py].
DEFAULT_SKIN = 0.2

#: Default largest spread of the bottom base displacements (about their mean)
#: that :meth:`Model.force_function` accepts, in bottom lattice spacings
#: [choice].  Equilibria measured so far spread by < 1 spacing; the pair search
#: stencil grows like the square of the spread, so a solver that wanders further
#: is stopped (increment not converged, with a message) instead of slowing down.
MAX_SPREAD = 8.0

#: Fused compliance updates (see the module docstring) between two full
#: transforms of the state [choice]: each update adds a rounding of about
#: u |C x| (u = 2^-53), so 64 of them stay within the transforms' own rounding
#: (a few u log2(N) |C x|), at 1/64 of a transform pair per iteration.
REFRESH_EVERY = 64


# ------------------------------------------------------------------ residual forms
@runtime_checkable
class ResidualForm(Protocol):
    """The state the solvers iterate on, and what follows from that choice.

    Two implementations, :class:`ComplianceForm` and :class:`StiffnessForm`
    (module docstring); a form holds no data, every method takes the model.

    Attributes
    ----------
    name : str
        The key of :data:`RESIDUAL_FORMS` (``Relaxation.form``).
    """

    name: str

    def fields(self, model, x, *, compliance=None):
        """``(uv, f)`` of a state x (N+M, 2): base displacements (m) and the
        forces the pillars put on the substrates (N), ``f = K uv``.  ``compliance``
        (``x -> C x``, default :meth:`Model.compliance`) is used where the form
        needs C."""

    def state(self, model, equilibrium) -> np.ndarray:
        """The state (N+M, 2) of an equilibrium record with ``u``, ``v``,
        ``f_top``, ``f_bottom`` (:class:`fftpillar.sliding.State`)."""

    def plain_step(self, model, k_pair: float) -> float:
        """The stable forward-Euler step without mass weighting for a Gershgorin
        pair-stiffness bound ``k_pair`` (N/m) (:meth:`Model.stable_step`)."""

    def weighting(self, model, ops, k_bar: float):
        """The inverse mass of this form from the two layers' ``[K + k_bar]^-1``
        (``ops``, callables on (N, 2) and (M, 2)), with its ``tracker``
        (:meth:`Model.preconditioner`)."""

    def state_move(self, model, move: float) -> float:
        """A per-node step cap of ``move`` m of base displacement in the units of
        the state."""


@dataclass(frozen=True)
class StiffnessForm:
    """The paper's form: state ``x = [u; v]`` (m), residual ``F_b(x) - K x`` (N)."""

    name: ClassVar[str] = "stiffness"

    def fields(self, model, x, *, compliance=None):
        """``(x, K x)``: the state is the displacement (``compliance`` unused)."""
        return x, model.stiffness(x)

    def state(self, model, equilibrium) -> np.ndarray:
        """``[u; v]``, m."""
        return model.stack(equilibrium.u, equilibrium.v)

    def plain_step(self, model, k_pair: float) -> float:
        """``1 / (k_max(K) + k_pair)``, m/N."""
        return 1.0 / (model.max_stiffness() + k_pair)

    def weighting(self, model, ops, k_bar: float):
        """``P = [K + k_bar I]^-1`` layer by layer; its tracker is plain ``C``."""
        n = model.n_top

        def apply_p(F):
            return np.concatenate(model._layers(ops[0], F[:n], ops[1], F[n:]), axis=0)

        apply_p.tracker = _plain_tracker(model)
        return apply_p

    def state_move(self, model, move: float) -> float:
        """``move`` itself, m."""
        return move


@dataclass(frozen=True)
class ComplianceForm:
    """State ``x = [f_top; f_bot]`` (N), displacements ``C x``, residual
    ``F_b(C x) - x`` (N): Euler preconditioned by C."""

    name: ClassVar[str] = "compliance"

    def fields(self, model, x, *, compliance=None):
        """``(C x, x)``, C by ``compliance`` when given (a fused-update tracker)."""
        cx = model.compliance if compliance is None else compliance
        return cx(x), x

    def state(self, model, equilibrium) -> np.ndarray:
        """``[f_top; f_bottom]``, N."""
        return model.stack(equilibrium.f_top, equilibrium.f_bottom)

    def plain_step(self, model, k_pair: float) -> float:
        """``1 / (1 + k_pair c_max(C))``, dimensionless."""
        return 1.0 / (1.0 + k_pair * model.max_compliance())

    def weighting(self, model, ops, k_bar: float):
        """``(I + k_bar C)^-1 = I - k_bar P``; fused (with its own tracker) where
        both layers' ``precondition`` inverts exactly."""
        if all(getattr(sub, "precondition_inverts", False)
               for sub in (model.top_substrate, model.bottom_substrate)):
            return _fused_weighting(model, ops, k_bar)
        n = model.n_top

        def apply_kp(F):
            # F - k_bar P F, written layer by layer into one array: no stacked copy
            # of P F (the same products and sums as stacking first, bit for bit)
            out = np.empty((F.shape[0], 2))
            p_top, p_bot = model._layers(ops[0], F[:n], ops[1], F[n:])
            np.multiply(p_top, -k_bar, out=out[:n])
            np.multiply(p_bot, -k_bar, out=out[n:])
            out += F
            return out

        apply_kp.tracker = _plain_tracker(model)
        return apply_kp

    def state_move(self, model, move: float) -> float:
        """``move / c``, N: a force move f moves a base by about c f, c the punch
        compliance of the softer substrate (so that the cap holds on both layers)."""
        from .greens import punch_self_compliance
        c = max(punch_self_compliance(model.interface.radius, m.shear_modulus, m.poisson)
                for m in (model.material, model.bottom_material))
        return move / c


#: The residual forms by name (``Relaxation.form``) [registry].
RESIDUAL_FORMS = {"compliance": ComplianceForm(), "stiffness": StiffnessForm()}

#: Names of the residual forms, the keys of :data:`RESIDUAL_FORMS`.
FORMS = tuple(RESIDUAL_FORMS)


def residual_form(form) -> ResidualForm:
    """The form object of a name in :data:`FORMS`; a :class:`ResidualForm` passes.

    Raises ``ValueError`` naming ``form`` otherwise.
    """
    if isinstance(form, str):
        if form in RESIDUAL_FORMS:
            return RESIDUAL_FORMS[form]
    elif isinstance(form, ResidualForm):
        return form
    raise ValueError(f"form: got {form!r}; expected one of {FORMS} or a ResidualForm")


def _plain_tracker(model):
    """``stats -> (x -> C x)`` without fused updates (the model's own C)."""
    return lambda stats: model.compliance


def _fused_weighting(model, ops, k_bar):
    """``F -> F - k_bar P F`` (as the plain compliance weighting, bit for bit) that
    keeps its last ``g`` and ``C g = P F`` for its own tracker.

    ``apply_kp.tracker(stats)`` gives a new ``x -> C x`` for one force function:
    it keeps the last state and its displacements; a state that is the last one
    moved along this weighting's last direction (:func:`fftpillar._loops.
    linear_update`) is updated, any other transformed (also after
    :data:`REFRESH_EVERY` updates).  Counts the updates in ``stats["linear"]``.
    The direction lives in this closure: two weightings of one model (two slides)
    never see each other's.
    """
    n = model.n_top
    buffers = {}                             # the private copy of g, reused
    last = [None]                            # (g, C g top, C g bottom, m0, m1)

    def apply_kp(F):
        F = np.ascontiguousarray(F, dtype=np.float64)
        pf_top, pf_bot = model._layers(ops[0], F[:n], ops[1], F[n:])
        out = np.empty((F.shape[0], 2))
        keep = buffers.get(F.shape)
        if keep is None:
            keep = buffers[F.shape] = np.empty((F.shape[0], 2))
        m0, m1 = _loops.pair_direction(F, pf_top, pf_bot, float(k_bar), out, keep)
        last[0] = (keep, pf_top, pf_bot, m0, m1)
        return out

    def tracker(stats):
        keep = {"x": None, "uv": None, "since": 0}

        def displacement(x):
            prev, memo = keep["x"], last[0]
            if (prev is not None and memo is not None
                    and keep["since"] < REFRESH_EVERY and isinstance(x, np.ndarray)
                    and x.dtype == np.float64 and x.shape == prev.shape
                    and memo[0].shape == x.shape):
                g, cg_top, cg_bot, m0, m1 = memo
                # in place: the displacements are read by this call only
                if _loops.linear_update(x, prev, g, m0, m1, cg_top, cg_bot, keep["uv"]):
                    keep["since"] += 1
                    stats["linear"] += 1
                    return keep["uv"]
            elif prev is None or prev.shape != np.shape(x):
                keep["x"] = prev = np.empty(np.shape(x))
            uv = model.compliance(x)
            np.copyto(prev, x)
            keep["uv"], keep["since"] = np.ascontiguousarray(uv), 0
            return keep["uv"]

        return displacement

    apply_kp.tracker = tracker
    return apply_kp


@dataclass(frozen=True)
class ContactState:
    """Pillar-pillar interaction at one configuration.

    Attributes
    ----------
    i, j : ndarray of int, shape (P,)
        Top and bottom pillar of each candidate pair (d <= 2R).
    rel : ndarray, shape (P, 2)
        ``x_i - x_j``, m (minimum image in periodic cells).
    pairs : contact.PairForces
        Per-pair forces (on the top pillar), normal forces, delta_y, stiffness.
    force_top : ndarray, shape (N, 2)
        Total pillar force on each top base, N.
    force_bottom : ndarray, shape (M, 2)
        Total pillar force on each bottom base, N (the reaction).
    """

    i: np.ndarray
    j: np.ndarray
    rel: np.ndarray
    pairs: object
    force_top: np.ndarray
    force_bottom: np.ndarray

    @property
    def n_contacts(self) -> int:
        """Number of active pairs."""
        return int(np.count_nonzero(self.pairs.active))


@dataclass(frozen=True)
class Candidates:
    """A Verlet candidate list: the pairs within ``2R + skin`` at one configuration.

    Every pair within 2R of a configuration where no base has moved by more than
    ``skin / 2`` from ``x_top``, ``x_bot`` is on the list (:meth:`Model.contact`
    and :meth:`Model.force_function` reuse it there instead of searching again).

    Attributes
    ----------
    i, j : ndarray of int64, shape (P,)
        Top and bottom pillar of each candidate pair, sorted by (i, j).
    x_top : ndarray, shape (N, 2)
        Top base positions the list was built at, m.
    x_bot : ndarray, shape (M, 2)
        Bottom base positions the list was built at, m.
    skin : float
        m.
    """

    i: np.ndarray
    j: np.ndarray
    x_top: np.ndarray
    x_bot: np.ndarray
    skin: float

    def covers(self, x_top, x_bot) -> bool:
        """Whether every pair within 2R at (x_top, x_bot) is on the list (finite
        positions of the same shapes: no base moved by more than ``skin / 2``)."""
        if x_top.shape != self.x_top.shape or x_bot.shape != self.x_bot.shape:
            return False
        moved = _pairloops.max_moved(x_top, self.x_top, x_bot, self.x_bot)
        return moved <= 0.5 * self.skin


class Model:
    """Forces of the layer-based model of two pillar arrays.

    Parameters
    ----------
    interface : Interface
        Geometry of both lattices, pillar radius and height, sliding direction.
    law : fftpillar.laws.PairLaw
        Pillar-pillar force law (carries the height overlap h_c): any law of
        :data:`fftpillar.laws.LAWS` (rod, the law of the built-in examples;
        bending; beam; quartic; table) or another object of the protocol.
    material : Material
        Substrate material of the top part; also the pillar material.
    bottom_material : Material, optional
        Substrate material of the bottom part (default: ``material``).
    pillar_material : Material, optional
        Material of the pillars for the beam law (default: ``material``); set it
        apart from the substrate to study limits such as rigid substrates.
    mode : {"auto", "dense", "fft"}
        Substrate operator (:ref:`model-substrate-modes`); ``"auto"`` (the default)
        takes dense below :data:`fftpillar.substrate.AUTO_FFT_SITES` sites (top +
        bottom) on open patches and FFT otherwise
        (:func:`fftpillar.substrate.choose_mode`); :attr:`mode` is the one taken.
    substrate_options : dict, optional
        Passed to :func:`~fftpillar.substrate.make_substrate` for the FFT mode
        (with ``"auto"``, only when it takes FFT).
    threads : int, optional
        Threads of the model (:func:`fftpillar.resources.resolve_threads`: default
        ``$FFTPILLAR_THREADS``, else the physical cores).  With 2 or more, the two
        layers' FFT operators of one evaluation run at once
        (:class:`~fftpillar.resources.LayerRunner`; bit for bit the results of one
        thread) when each transforms on one FFTW thread (in halves, one force
        component or half of the spectrum's rows per thread, where one layer's
        grid is much the larger: ``LayerRunner.balanced``), and the compiled
        contact pass splits its pairs between two threads (from
        :data:`fftpillar._contactpass.SPLIT_MIN_PAIRS` pairs on; the same bits).

    Attributes
    ----------
    fused_contact : bool
        Whether :meth:`force_function` evaluates the contact in one compiled pass
        (default True) or on the numpy path, the reference (same bits; a copy
        with False is how the benchmarks time the two side by side).
    top_substrate, bottom_substrate : Substrate
        The compliance operators of the top and bottom layers (dense or FFT,
        :class:`~fftpillar.substrate.Substrate`); the layers themselves are
        ``interface.top`` and ``interface.bottom``.

    Notes
    -----
    A Model keeps no state between the calls of the closures it returns (module
    docstring, "State passed, never parked"): one model may serve several slides,
    interleaved or not.
    """

    #: Default of ``force_function(..., fused=)`` (class docstring).
    fused_contact = True

    def __init__(self, interface: Interface, law, material: Material, *,
                 bottom_material: Material | None = None,
                 pillar_material: Material | None = None, mode: str = "auto",
                 substrate_options: dict | None = None, threads: int | None = None):
        if not isinstance(interface, Interface):
            raise ValueError(f"interface: got {type(interface).__name__}; expected an "
                             "Interface (Interface.open or Interface.periodic)")
        for name, m in (("material", material), ("bottom_material", bottom_material),
                        ("pillar_material", pillar_material)):
            if m is not None and not isinstance(m, Material):
                raise ValueError(f"{name}: got {type(m).__name__} {str(m)[:40]!r}; "
                                 "expected a Material")
        self.interface = interface
        self.law = law
        self.material = material
        self.bottom_material = material if bottom_material is None else bottom_material
        self.pillar_material = material if pillar_material is None else pillar_material
        asked, mode = mode, resolve_mode(mode, interface)
        self.mode = mode
        self.pillars = contact.Pillars(radius=interface.radius, height=interface.height,
                                       shear_modulus=self.pillar_material.shear_modulus,
                                       poisson=self.pillar_material.poisson)
        contact.check_law(law, self.pillars)
        opts = dict(substrate_options or {})
        if asked == AUTO and mode != "fft":
            opts = {}                        # FFT options, unused by the dense choice
        self.top_substrate = make_substrate(interface.top, material,
                                            radius=interface.radius, mode=mode, **opts)
        self.bottom_substrate = make_substrate(interface.bottom, self.bottom_material,
                                               radius=interface.radius, mode=mode, **opts)
        # the layers' C f as operators a LayerRunner may run in halves (FFT)
        self._displacement_ops = tuple(
            sub.displacement_operator() if hasattr(sub, "displacement_operator")
            else sub.displacement
            for sub in (self.top_substrate, self.bottom_substrate))
        self._set_threads(resources.resolve_threads(threads))
        self.n_top = interface.top.n_sites
        self.n_bottom = interface.bottom.n_sites
        self._x_top = interface.top.positions
        self._x_bottom = interface.bottom.positions
        self.cutoff = 2.0 * interface.radius
        # spectral bounds of the substrates, computed once when first asked for
        # (fixed once built, like the substrates; shared by with_law copies)
        self._bounds = {}

    def with_law(self, law) -> "Model":
        """This model with another pair law: the substrates (and their bounds) shared.

        The way to change h_c (or the law) without rebuilding the substrates; the
        law is checked against the pillars as in the constructor.  Safe because a
        Model keeps no per-call state: the copy and the original may be used side
        by side.
        """
        contact.check_law(law, self.pillars)
        m = copy.copy(self)
        m.law = law
        return m

    def with_threads(self, threads: int) -> "Model":
        """This model run on ``threads`` threads (the substrates shared).

        The layers' operators and the contact pass's pairs go on two threads from
        ``threads >= 2`` (the class docstring's ``threads``; the same bits as one
        thread); the substrates' own FFTW threads are those they were built with.
        """
        m = copy.copy(self)
        m._set_threads(resources.resolve_threads(threads))
        return m

    def _set_threads(self, threads: int) -> None:
        self.threads = threads
        self._layers = resources.LayerRunner.for_substrates(
            threads, (self.top_substrate, self.bottom_substrate))
        # the compiled contact pass's two halves of the pairs
        self._pairs = resources.LayerRunner(threads >= 2)

    # ------------------------------------------------------------ bookkeeping
    def split(self, x):
        """Split a stacked (N+M, 2) array into its top (N, 2) and bottom (M, 2) parts."""
        return x[: self.n_top], x[self.n_top:]

    def stack(self, top, bottom) -> np.ndarray:
        """Stack top (N, 2) and bottom (M, 2) arrays into one (N+M, 2) array."""
        return np.concatenate([top, bottom], axis=0)

    def compliance(self, f) -> np.ndarray:
        """Displacements ``C f`` of both layers, (N+M, 2), m, for stacked forces, N."""
        ft, fb = self.split(f)
        top, bottom = self._displacement_ops
        return self.stack(*self._layers(top, ft, bottom, fb))

    def stiffness(self, u) -> np.ndarray:
        """Forces ``K u`` of both layers, (N+M, 2), N, for stacked displacements, m."""
        ut, ub = self.split(u)
        return self.stack(*self._layers(self.top_substrate.force, ut,
                                        self.bottom_substrate.force, ub))

    # ------------------------------------------------------------------ physics
    def contact(self, u, v, drive: float, *, sense: int = 1,
                candidates: Candidates | None = None) -> ContactState:
        """Pairs and pillar forces for base displacements u, v at drive Y.

        Parameters
        ----------
        u : ndarray, shape (N, 2)
            Top base displacements, m.
        v : ndarray, shape (M, 2)
            Bottom base displacements, m.
        drive : float
            Displacement Y of layer I along e_s, m.
        sense : {1, -1}
            Sliding sense s (sign of the drive increment).
        candidates : Candidates, optional
            A Verlet list (:meth:`candidates`, ``force_fn.candidates()``): where it
            covers this configuration, the pairs are taken from it (the same pairs
            as a new search); elsewhere, or without it, searched.

        Returns
        -------
        ContactState
        """
        e_s = self.interface.direction
        x_top = self._x_top + drive * e_s + u
        x_bot = self._x_bottom + v
        known = None
        if candidates is not None and candidates.covers(x_top, x_bot):
            known = (candidates.i, candidates.j)
        i, j, rel = contact.find_pairs(x_top, x_bot, self.interface.bottom, self.cutoff,
                                       candidates=known)
        pairs = contact.pair_forces(self.law, rel, self.pillars, direction=e_s,
                                    sense=sense)
        f_top, f_bot = contact.assemble(i, j, pairs.force, self.n_top, self.n_bottom)
        return ContactState(i, j, rel, pairs, f_top, f_bot)

    def residual(self, x, drive: float, *, form: str = "compliance",
                 sense: int = 1) -> np.ndarray:
        """Residual force on every base, (N+M, 2), N, in the chosen form.

        Parameters
        ----------
        x : ndarray, shape (N+M, 2)
            ``[u; v]`` (stiffness form, m) or ``[f_top; f_bot]`` (compliance form, N).
        drive : float
            Drive Y, m.
        form : {"compliance", "stiffness"} or ResidualForm
        sense : {1, -1}

        Returns
        -------
        ndarray, shape (N+M, 2)
            Stiffness form: ``F_b - K x``; compliance form: ``F_b(C x) - x``.
        """
        uv, restoring = residual_form(form).fields(self, x)
        u, v = self.split(uv)
        c = self.contact(u, v, drive, sense=sense)
        return self.stack(c.force_top, c.force_bottom) - restoring

    def max_compliance(self) -> float:
        """Largest eigenvalue of C over both layers, m/N (computed once, then kept)."""
        return self._bound("c_max")

    def max_stiffness(self) -> float:
        """Largest eigenvalue of K over both layers, N/m (computed once, then kept)."""
        return self._bound("k_max")

    def _bound(self, name):
        """Cached spectral bounds of the substrates (eigen-solves are not free)."""
        if name not in self._bounds:
            if name == "c_max":
                value = max(self.top_substrate.max_compliance(),
                            self.bottom_substrate.max_compliance())
            else:
                value = max(self.top_substrate.max_stiffness(),
                            self.bottom_substrate.max_stiffness())
            self._bounds[name] = value
        return self._bounds[name]

    def stable_step(self, form: str, *, coordination: int = 2,
                    k_bar: float | None = None) -> float:
        """A stable forward-Euler step for the residual of ``form``.

        The Jacobian of the residual is ``-(K + J_p)`` (stiffness form) or
        ``-(I + J_p C)`` (compliance form), with ``J_p`` the pair stiffness matrix.
        Gershgorin bounds ``lambda_max(J_p) <= Lambda = 2 z k_max`` for ``z`` pairs
        per pillar and pair stiffness ``k_max``; the step returned is ``1/lambda``
        with lambda the resulting bound, half the forward-Euler stability limit.

        With ``k_bar`` the bound is for the mass-weighted Jacobian of
        :meth:`preconditioner` (either form, the two are similar matrices):
        ``P (K + J_p)`` with ``P = [K + k_bar]^-1`` has generalised Rayleigh
        quotients ``(t + Lambda) / (t + k_bar)`` at most, ``t >= 1 / c_max``, so
        ``lambda <= max(1, (1 + Lambda c_max) / (1 + k_bar c_max))``
        (``k_bar = 0`` is the plain compliance form).

        Parameters
        ----------
        form : {"compliance", "stiffness"} or ResidualForm
        coordination : int, optional
            z, the largest number of partners of one pillar (2 for R <= a/4).
        k_bar : float, optional
            Stiffness of the mass weighting, N/m (see :meth:`preconditioner`).

        Returns
        -------
        float
            m/N (stiffness form) or dimensionless (compliance form, or with k_bar).
        """
        form = residual_form(form)
        k_pair = 2.0 * coordination * contact.law_stiffness(self.law, self.pillars)
        if k_bar is not None:
            if not (math.isfinite(k_bar) and k_bar >= 0):
                raise ValueError(f"k_bar: got {k_bar!r} N/m; expected >= 0")
            c_sub = self._bound("c_max")
            return 1.0 / max(1.0, (1.0 + k_pair * c_sub) / (1.0 + k_bar * c_sub))
        return form.plain_step(self, k_pair)

    @property
    def abrupt_release(self) -> bool:
        """Whether a pair force can jump where a pair engages or disengages.

        The law's own ``abrupt_release`` (True when it has none; see
        :class:`fftpillar.laws.PairLaw`): False for :class:`contact.BeamLaw`, whose
        force ``k (2R - d)`` (and its friction term) vanishes continuously at
        ``d = 2R``; True for the others (the bending law drops ``k delta_y`` to 0
        at its release, the quartic law may carry ``P > 0`` at ``d = 2R`` and at
        its cut-offs).  The release guard of the FIRE solver is used only where it
        is True: on a continuous law it would cost iterations and change nothing
        (measured on the benchmarks page of the documentation, "Numbers behind
        the defaults").
        """
        return bool(getattr(self.law, "abrupt_release", True))

    # ------------------------------------------------------------ fast residual
    def force_function(self, drive: float, *, form="compliance",
                       sense: int = 1, skin: float | None = None,
                       max_spread: float | None = None, precondition=None,
                       candidates: Candidates | None = None, fused: bool | None = None):
        """The residual of one increment as ``force_fn(x) -> F`` for the solvers.

        Same values as :meth:`residual` (pairs beyond 2R contribute exact zeros),
        but the pair search runs only when needed: a Verlet candidate list of the
        pairs within ``2R + skin`` is kept in the closure and rebuilt when some
        base has moved by more than ``skin / 2`` since the last build.  A
        non-finite state gives a non-finite residual on the offending nodes (so
        the solver reports them) instead of an exception.

        Parameters
        ----------
        drive : float
            Drive Y, m.
        form : {"compliance", "stiffness"} or ResidualForm
        sense : {1, -1}
        skin : float, optional
            Verlet skin, m (default ``DEFAULT_SKIN * R``); 0 searches at every call.
        max_spread : float, optional
            Largest displacement of a bottom base from the bottom layer's mean
            displacement, m (default ``MAX_SPREAD`` bottom spacings).  A state
            beyond it makes ``force_fn`` raise ``OverflowError``, which the solvers
            of :mod:`fftpillar.relax` report as a not-converged increment.
        precondition : callable, optional
            The :meth:`preconditioner` the solver will use with this function.
            Its ``tracker`` gives the compliance map ``x -> C x``: on periodic FFT
            cells the fused updates along the preconditioner's own last direction
            (module docstring); without it every state is transformed.
        candidates : Candidates, optional
            The first Verlet list (:meth:`candidates` at the starting state, with
            the same drive, skin and max_spread): used while it covers the states,
            instead of a first search.
        fused : bool, optional
            Evaluate the contact part in one compiled pass per call
            (:mod:`fftpillar._contactpass`: Verlet check, separations, pair
            geometry, law, engaged flags, accumulation, restoring force) instead
            of the numpy path (:func:`contact.pair_geometry`, the law's
            ``forces``, :mod:`fftpillar._pairloops`).  The two give the same bits
            (tested); the numpy path is the reference, and is used anyway where
            the pass cannot reproduce it (:func:`_fused_setup`).  Default: the
            model's :attr:`fused_contact`.

        Returns
        -------
        callable
            ``force_fn(x)``, x and F of shape (N+M, 2).  ``force_fn.stats`` counts
            ``evaluations``, ``builds`` and ``linear`` (the fused compliance updates
            of the module docstring); ``force_fn.engaged_keys()`` gives the
            sorted int64 keys ``i * M + j`` of the pairs engaged (carrying force) at
            the state of the last call, the ``branch`` of the release guard of
            :func:`fftpillar.relax.fire`; ``force_fn.candidates()`` the current
            Verlet list (a :class:`Candidates`, None before the first search), for
            :meth:`contact` at the final state.
        """
        form = residual_form(form)
        if sense not in (1, -1):
            raise ValueError(f"sense: got {sense!r}; expected +1 or -1")
        skin = DEFAULT_SKIN * self.interface.radius if skin is None else float(skin)
        if not (math.isfinite(skin) and skin >= 0):
            raise ValueError(f"skin: got {skin!r} m; expected a non-negative length")
        if max_spread is None:
            max_spread = MAX_SPREAD * self.interface.bottom.spacing
        max_spread = float(max_spread)
        if not (max_spread > 0):
            raise ValueError(f"max_spread: got {max_spread!r} m; expected a positive "
                             "length")
        e_s = np.asarray(self.interface.direction, dtype=float)
        x_top0 = self._x_top + float(drive) * e_s
        x_bot0 = self._x_bottom
        bottom = self.interface.bottom
        n_bot = self.n_bottom
        stats = {"evaluations": 0, "builds": 0, "linear": 0}
        cache = _verlet_cache(candidates, skin, stats)
        last = {"engaged": np.empty(0, np.int64)}
        tracker = getattr(precondition, "tracker", None)
        compliance = self.compliance if tracker is None else tracker(stats)

        def search(x_top, x_bot):
            i, j, _ = contact.find_pairs(x_top, x_bot, bottom, self.cutoff + skin,
                                         max_spread=max_spread)
            cache.update(i=i, j=j, x_top=x_top, x_bot=x_bot)
            stats["builds"] += 1

        if fused is None:
            fused = self.fused_contact
        setup = _fused_setup(self, e_s, sense) if fused else None
        if setup is None:
            force_fn = _numpy_force_function(self, form, compliance, x_top0, x_bot0,
                                             e_s, sense, skin, cache, stats, last,
                                             search)
        else:
            force_fn = _fused_force_function(self, form, compliance, x_top0, x_bot0,
                                             setup, skin, cache, stats, last, search)

        def engaged_keys():
            """Sorted keys ``i * M + j`` (int64) of the pairs engaged at the last state.

            Engaged: ``law.engaged`` (as ``PairForces.engaged``), the pairs on their
            loaded branch (carrying force), evaluated only when asked for.  Empty
            before the first call and after a non-finite state.
            """
            if last["engaged"] is None:
                return np.empty(0, np.int64)
            if isinstance(last["engaged"], np.ndarray):
                return last["engaged"]
            i, j, on = last["engaged"]
            if not isinstance(on, np.ndarray):          # the numpy path's geometry
                on = np.asarray(self.law.engaged(on), dtype=bool)
            keys = i[on] * np.int64(n_bot) + j[on]    # (i, j) sorted: keys sorted
            last["engaged"] = keys
            return keys

        force_fn.stats = stats
        force_fn.engaged_keys = engaged_keys
        force_fn.candidates = lambda: _verlet_list(cache, skin)
        return force_fn

    def candidates(self, u, v, drive: float, *, skin: float | None = None,
                   max_spread: float | None = None) -> Candidates:
        """The Verlet list of :meth:`force_function` at base displacements u, v.

        The pairs within ``2R + skin`` at drive Y, searched as the force function
        does at its first call (same positions, bit for bit), for
        :meth:`mean_pair_stiffness` and as the force function's first list: one
        search instead of two.

        Parameters
        ----------
        u : ndarray, shape (N, 2)
            Top base displacements, m.
        v : ndarray, shape (M, 2)
            Bottom base displacements, m.
        drive : float
            Drive Y, m.
        skin, max_spread : float, optional
            As for :meth:`force_function`.

        Returns
        -------
        Candidates

        Raises
        ------
        OverflowError
            Beyond ``max_spread`` (see :func:`contact.find_pairs`).
        """
        skin = DEFAULT_SKIN * self.interface.radius if skin is None else float(skin)
        if not (math.isfinite(skin) and skin >= 0):
            raise ValueError(f"skin: got {skin!r} m; expected a non-negative length")
        if max_spread is None:
            max_spread = MAX_SPREAD * self.interface.bottom.spacing
        e_s = np.asarray(self.interface.direction, dtype=float)
        x_top = (self._x_top + float(drive) * e_s) + u
        x_bot = self._x_bottom + v
        i, j, _ = contact.find_pairs(x_top, x_bot, self.interface.bottom,
                                     self.cutoff + skin, max_spread=float(max_spread))
        return Candidates(i, j, x_top, x_bot, skin)

    def mean_pair_stiffness(self, u, v, drive: float, *, sense: int = 1,
                            candidates: Candidates | None = None) -> float:
        """Mean stiffness of the active pairs at (u, v; Y), N/m; 0 without contact.

        The ``k_bar`` of the Fourier mass weighting (:ref:`model-relaxation`), refreshed per
        increment from the state the increment starts from; ``candidates`` as for
        :meth:`contact` (the increment's first Verlet list: no search of its own).
        Where the list covers the state, the stiffnesses come from the compiled
        contact pass (with :attr:`fused_contact`, where its pairs and separations
        are :meth:`contact`'s to the bit: :func:`_fused_stiffness`).
        """
        k = None
        if candidates is not None and self.fused_contact:
            k = _fused_stiffness(self, u, v, drive, sense, candidates)
        if k is None:
            pairs = self.contact(u, v, drive, sense=sense, candidates=candidates).pairs
            k = pairs.stiffness[pairs.active]
        return float(k.mean()) if k.size else 0.0

    def preconditioner(self, form, k_bar: float):
        """Inverse mass of the mass-weighted solvers, a callable on (N+M, 2) arrays.

        Stiffness form (state u): ``P = [K + k_bar I]^-1``; compliance form (state
        f = K u): ``(I + k_bar C)^-1 = K P``, the same dynamics mapped by C.  Both
        are symmetric positive; ``k_bar = 0`` gives ``C`` and ``I`` (the plain
        compliance form).  A substrate that offers ``precondition(force, k_bar)``
        (applying ``[K(q) + k_bar I]^-1``) is used; the dense substrate is
        diagonalised once (``C = Q diag(c) Q^T``).

        Parameters
        ----------
        form : {"compliance", "stiffness"} or ResidualForm
        k_bar : float
            N/m, >= 0.

        Returns
        -------
        callable
            ``P(F)``; ``P.tracker(stats)`` gives the compliance map of a force
            function that this preconditioner serves (pass it as
            ``force_function(..., precondition=P)``): with the fused updates on
            periodic FFT cells (module docstring), else plain ``C``.  Each call
            builds a new preconditioner with its own state.
        """
        form = residual_form(form)
        if not (math.isfinite(k_bar) and k_bar >= 0):
            raise ValueError(f"k_bar: got {k_bar!r} N/m; expected >= 0")
        ops = [self._layer_preconditioner(sub, k_bar)
               for sub in (self.top_substrate, self.bottom_substrate)]
        return form.weighting(self, ops, k_bar)

    def _layer_preconditioner(self, sub, k_bar):
        """``F -> [K + k_bar]^-1 F`` for one substrate (its ``precondition``)."""
        if not hasattr(sub, "precondition"):
            raise ValueError(f"mode: the {sub.mode!r} substrate offers no "
                             "precondition(force, k_bar); use precondition='none'")
        if hasattr(sub, "precondition_operator"):      # FFT: may run in halves
            return sub.precondition_operator(k_bar)
        return lambda F: sub.precondition(F, k_bar)

    def default_ftol(self) -> float:
        """Default force tolerance, N: ``1e-6 R min(k_sii, 20 k_pair)``.

        ``1e-6 k_sii R`` is :ref:`model-relaxation`'s default (k_sii = 1/c_self, the
        punch stiffness of the softer substrate).  It is capped at ``2e-5`` of the
        pair force at an overlap of R (``k_pair R``, k_pair the law's stiffness
        bound) so that stiff substrates (the rigid limit) cannot loosen it past the
        pair forces it must resolve; for PDMS pillars on PDMS the two agree within
        10 %.
        """
        from .greens import punch_self_compliance
        R = self.interface.radius
        c = max(punch_self_compliance(R, m.shear_modulus, m.poisson)
                for m in (self.material, self.bottom_material))
        k_pair = contact.law_stiffness(self.law, self.pillars)
        return 1e-6 * R * min(1.0 / c, 20.0 * k_pair)

    def observables(self, state: ContactState, substrate_force_top) -> dict:
        """Recorded quantities of one equilibrium (:ref:`model-observables`).

        Parameters
        ----------
        state : ContactState
            Contacts at the equilibrium.
        substrate_force_top : ndarray, shape (N, 2)
            ``K u`` of the top layer, N (the force carried by the upper substrate).

        Returns
        -------
        dict
            ``shear_stress`` (Pa, ``-e_s . sum F_b / A_top``), ``substrate_shear_stress``
            (Pa, the same from ``K u``), ``normal_stress`` (Pa, sum of pair normal
            forces / A_top), ``n_contacts``, ``shear_force`` (N), ``normal_force`` (N).
        """
        e_s = self.interface.direction
        area = self.interface.area
        shear_force = -float(state.force_top.sum(axis=0) @ e_s)
        active = state.pairs.active
        normal_force = float(state.pairs.normal[active].sum())
        return {
            "shear_stress": shear_force / area,
            "substrate_shear_stress": -float(np.asarray(substrate_force_top).sum(axis=0)
                                             @ e_s) / area,
            "normal_stress": normal_force / area,
            "n_contacts": state.n_contacts,
            "shear_force": shear_force,
            "normal_force": normal_force,
        }


def _nonfinite_residual(x_top, x_bot, restoring):
    """The residual of a state with non-finite base positions: ``-restoring``, NaN
    on the offending nodes (so that the solver names them)."""
    bad = ~np.isfinite(np.concatenate([x_top, x_bot])).all(axis=1)
    out = -np.asarray(restoring, dtype=float)
    out[bad] = np.nan
    return out


def _numpy_force_function(model, form, compliance, x_top0, x_bot0, e_s, sense, skin,
                          cache, stats, last, search):
    """``force_fn`` of :meth:`Model.force_function` on the numpy path (the
    reference): separations, :func:`contact.pair_geometry`, ``law.forces`` and the
    accumulation of :func:`fftpillar._pairloops.residual`."""
    separations = _separations_function(model.interface.bottom)
    n_top, law, pillars = model.n_top, model.law, model.pillars

    def force_fn(x):
        stats["evaluations"] += 1
        last["engaged"] = None
        uv, restoring = form.fields(model, x, compliance=compliance)
        x_top = x_top0 + uv[:n_top]
        x_bot = x_bot0 + uv[n_top:]
        if not (np.isfinite(x_top).all() and np.isfinite(x_bot).all()):
            return _nonfinite_residual(x_top, x_bot, restoring)
        if cache:
            moved = _pairloops.max_moved(x_top, cache["x_top"], x_bot, cache["x_bot"])
        if not cache or moved > 0.5 * skin:
            search(x_top, x_bot)
        i, j = cache["i"], cache["j"]
        rel = separations(x_top, x_bot, i, j)
        # forces only: the normal forces, stiffnesses and engaged flags of
        # contact.pair_forces are observables the solver does not read (the
        # law was checked against the pillars when the model was built)
        geom = contact.pair_geometry(rel, pillars, e_s, sense)
        force = np.asarray(law.forces(geom), dtype=float)
        last["engaged"] = (i, j, geom)
        return _pairloops.residual(i, j, force, np.asarray(restoring, dtype=float),
                                   n_top)

    return force_fn


def _fused_force_function(model, form, compliance, x_top0, x_bot0, setup, skin, cache,
                          stats, last, search):
    """``force_fn`` of :meth:`Model.force_function` with the compiled contact pass
    (:func:`fftpillar._contactpass.contact_pass`): the numpy path's bits."""
    n_top, n = model.n_top, model.n_top + model.n_bottom
    half_skin = 0.5 * skin
    law, wrap, e_s, e_x, sense, radius = setup
    no_stiffness = np.empty(0)
    flags = {}          # buffers of the engaged flags and pair forces, per list length

    def run(uv, restoring, check):
        i = cache["i"]
        on = flags.get("on")
        if on is None or on.shape[0] != i.shape[0]:
            on = flags["on"] = np.empty(i.shape[0], dtype=bool)
            flags["force"] = np.empty((i.shape[0], 2))
        out = np.empty((n, 2))
        status = _contactpass.contact_pass(
            law.kind, law.prm, law.offsets, law.buckets, law.fractions, law.release,
            law.force, law.normal, x_top0, x_bot0, uv, restoring, i, cache["j"],
            cache["x_top"], cache["x_bot"], half_skin, check, wrap[0], wrap[1], wrap[2],
            e_s, e_x, sense, radius, out, on, no_stiffness, False, runner=model._pairs,
            scratch=flags["force"])
        return status, out, on

    def force_fn(x):
        stats["evaluations"] += 1
        last["engaged"] = None
        uv, restoring = form.fields(model, x, compliance=compliance)
        uv = np.ascontiguousarray(uv, dtype=np.float64)
        restoring = np.ascontiguousarray(restoring, dtype=np.float64)
        status = _contactpass.STALE
        if cache:
            status, out, on = run(uv, restoring, True)
        if status != _contactpass.OK:
            x_top = x_top0 + uv[:n_top]
            x_bot = x_bot0 + uv[n_top:]
            if not (np.isfinite(x_top).all() and np.isfinite(x_bot).all()):
                return _nonfinite_residual(x_top, x_bot, restoring)
            search(x_top, x_bot)
            status, out, on = run(uv, restoring, False)
        last["engaged"] = (cache["i"], cache["j"], on)
        return out

    return force_fn


def _fused_stiffness(model, u, v, drive, sense, candidates):
    """The stiffnesses of the active pairs at (u, v; Y) from the compiled pass, in
    the order of :meth:`Model.contact`'s pairs, or None where they might differ
    from :meth:`Model.contact`'s in a bit (then the caller takes that path).

    :meth:`Model.contact` keeps the candidates with ``np.hypot(r) <= 2R`` of
    ``r = layer.minimum_image(x_i - x_j)``; the pass's separations are those bits
    on open patches and where the layer's reduced basis is the pass's cell (an
    orthogonal cell, :meth:`fftpillar.lattice.Layer.minimum_image`), its active
    test is that one.  None also where the list does not cover the state.
    """
    e_s = np.asarray(model.interface.direction, dtype=float)
    setup = _fused_setup(model, e_s, sense)
    if setup is None:
        return None
    law, wrap = setup[0], setup[1]
    bottom = model.interface.bottom
    if bottom.is_periodic:
        V, W, shifts = bottom._image_basis()
        if shifts or not (np.array_equal(np.array(V).view(np.int64),
                                         wrap[0].view(np.int64))
                          and np.array_equal(np.array(W).view(np.int64),
                                             wrap[1].view(np.int64))):
            return None
    x_top0 = model._x_top + drive * e_s
    x_top, x_bot = x_top0 + u, model._x_bottom + v
    if not candidates.covers(x_top, x_bot):
        return None
    uv = np.ascontiguousarray(model.stack(u, v), dtype=np.float64)
    p = candidates.i.shape[0]
    out, on, k = np.empty(uv.shape), np.empty(p, dtype=bool), np.empty(p)
    status = _contactpass.contact_pass(
        law.kind, law.prm, law.offsets, law.buckets, law.fractions, law.release,
        law.force, law.normal, x_top0, model._x_bottom, uv, np.zeros(uv.shape),
        candidates.i, candidates.j, x_top, x_bot, 0.0, False, wrap[0], wrap[1], wrap[2],
        setup[2], setup[3], setup[4], setup[5], out, on, k, True, runner=model._pairs)
    if status != _contactpass.OK:
        return None
    return k[~np.isnan(k)]


def _fused_setup(model, e_s, sense):
    """What the compiled contact pass needs of a model, or None where it cannot
    reproduce the numpy path bit for bit (which is then used).

    ``(law, wrap, e_s, e_x, sense, R)``: the :class:`contact.FusedLaw`, the cell
    ``(v, w, periodic)`` of :func:`_wrap_parameters`, the sliding direction and its
    -90 degree rotation (as :func:`contact.pair_geometry` forms it), the sense and
    the pillar radius.  None for a sliding direction off the axes (the numpy path's
    ``rel @ e_x`` goes to BLAS, whose rounding the pass cannot reproduce, see
    :mod:`fftpillar._contactpass`) and for periodic cells with non-orthogonal cell
    vectors (their minimum image is ``layer.minimum_image``), and for a law the
    pass does not know (:func:`contact.fused_law`).
    """
    if not all(c in (-1.0, 0.0, 1.0) for c in e_s.tolist()):
        return None
    wrap = _wrap_parameters(model.interface.bottom)
    if wrap is None:
        return None
    law = contact.fused_law(model.law, model.pillars)
    if law is None:
        return None
    e_s = np.ascontiguousarray(e_s, dtype=np.float64)
    e_x = np.array([e_s[1], -e_s[0]])
    return law, wrap, e_s, e_x, int(sense), float(model.pillars.radius)


def _verlet_cache(candidates, skin, stats) -> dict:
    """The Verlet cache of a force function, started from ``candidates`` (counted
    as its first build) or empty."""
    if candidates is None:
        return {}
    if candidates.skin != skin:
        raise ValueError(f"candidates: built with skin {candidates.skin!r} m; "
                         f"expected the force function's {skin!r} m")
    stats["builds"] += 1
    return dict(i=candidates.i, j=candidates.j, x_top=candidates.x_top,
                x_bot=candidates.x_bot)


def _verlet_list(cache, skin):
    """The force function's current Verlet list (None before the first search)."""
    if not cache:
        return None
    return Candidates(cache["i"], cache["j"], cache["x_top"], cache["x_bot"], skin)


def _minimum_image_function(layer):
    """``d -> minimum image of d`` for one layer, with the cell set up once.

    Rectangular cells (orthogonal integer cell vectors, e.g. the square cells of
    ``Interface.periodic``): rounding the fractional coordinates is the exact
    minimum image, done here component-wise (no per-call setup, no BLAS).  Other
    cells fall back to ``layer.minimum_image``; open layers need no wrapping.
    """
    if not layer.is_periodic:
        return lambda d: d
    cell = np.asarray(layer.cell_matrix, dtype=np.int64)
    if int(cell[0, 0] * cell[0, 1] + cell[1, 0] * cell[1, 1]) != 0:
        return layer.minimum_image
    V = np.asarray(layer.cell_vectors, dtype=float)      # columns, m
    W = np.linalg.inv(V)                                   # fractional = W d
    (v00, v01), (v10, v11) = V.tolist()
    (w00, w01), (w10, w11) = W.tolist()

    def wrap(d):
        d0, d1 = d[:, 0], d[:, 1]
        n0 = np.rint(w00 * d0 + w01 * d1)
        n1 = np.rint(w10 * d0 + w11 * d1)
        out = np.empty_like(d)
        out[:, 0] = d0 - (v00 * n0 + v01 * n1)
        out[:, 1] = d1 - (v10 * n0 + v11 * n1)
        return out

    return wrap


def _wrap_parameters(layer):
    """``(v, w, periodic)`` of the compiled minimum image, or None where it is not
    the exact one.

    ``v`` and ``w`` (shape (4,)) are the row-major entries of the physical cell
    vectors V (columns, m) and of ``V^-1``; the wrap ``d - V rint(V^-1 d)``
    (:func:`fftpillar._pairloops.separations`, :func:`fftpillar._contactpass.
    contact_pass`) is the arithmetic of :func:`_minimum_image_function`, exact for
    orthogonal integer cell vectors.  Open layers: zeros and ``periodic=False``.
    None for periodic cells with non-orthogonal cell vectors.
    """
    if not layer.is_periodic:
        return np.zeros(4), np.zeros(4), False
    cell = np.asarray(layer.cell_matrix, dtype=np.int64)
    if int(cell[0, 0] * cell[0, 1] + cell[1, 0] * cell[1, 1]) != 0:
        return None
    V = np.asarray(layer.cell_vectors, dtype=float)
    v = np.ascontiguousarray(V.ravel())
    w = np.ascontiguousarray(np.linalg.inv(V).ravel())
    return v, w, True


def _separations_function(layer):
    """``(x_top, x_bot, i, j) -> minimum image of x_top[i] - x_bot[j]``, (P, 2), m.

    One compiled pass (:func:`fftpillar._pairloops.separations`) for open layers and
    rectangular cells (the same arithmetic as :func:`_minimum_image_function`, bit
    for bit); other cells gather with numpy and wrap with ``layer.minimum_image``.
    """
    wrap = _wrap_parameters(layer)
    if wrap is None:
        return lambda x_top, x_bot, i, j: layer.minimum_image(x_top[i] - x_bot[j])
    v, w, periodic = wrap
    return lambda x_top, x_bot, i, j: _pairloops.separations(x_top, x_bot, i, j, v, w,
                                                             periodic)


def _max_norm(d) -> float:
    """Largest Euclidean norm of the rows of an (n, 2) array (0 if empty)."""
    if d.shape[0] == 0:
        return 0.0
    return float(np.sqrt(np.einsum("na,na->n", d, d).max()))
