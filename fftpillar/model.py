"""The layer-based model: residual forces of both pillar layers for a drive Y.

Conventions
-----------
SI units.  Unknowns (MODEL section 3): ``u`` (N, 2), displacement of the top pillar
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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import contact
from .lattice import Interface
from .substrate import Material, make_substrate

__all__ = ["Model", "ContactState", "FORMS"]

FORMS = ("compliance", "stiffness")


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


class Model:
    """Forces of the layer-based model of two pillar arrays.

    Parameters
    ----------
    interface : Interface
        Geometry of both lattices, pillar radius and height, sliding direction.
    law : contact.BeamLaw or contact.QuarticLaw
        Pillar-pillar force law (carries the height overlap h_c).
    material : Material
        Substrate material of the top part; also the pillar material.
    bottom_material : Material, optional
        Substrate material of the bottom part (default: ``material``).
    pillar_material : Material, optional
        Material of the pillars for the beam law (default: ``material``); set it
        apart from the substrate to study limits such as rigid substrates.
    mode : {"dense", "fft"}
        Substrate operator (MODEL section 4.6).
    substrate_options : dict, optional
        Passed to :func:`~fftpillar.substrate.make_substrate` for the FFT mode.
    """

    def __init__(self, interface: Interface, law, material: Material, *,
                 bottom_material: Material | None = None,
                 pillar_material: Material | None = None, mode: str = "dense",
                 substrate_options: dict | None = None):
        self.interface = interface
        self.law = law
        self.material = material
        self.bottom_material = material if bottom_material is None else bottom_material
        self.pillar_material = material if pillar_material is None else pillar_material
        self.mode = mode
        self.pillars = contact.Pillars(radius=interface.radius, height=interface.height,
                                       shear_modulus=self.pillar_material.shear_modulus,
                                       poisson=self.pillar_material.poisson)
        contact.check_law(law, self.pillars)
        opts = dict(substrate_options or {})
        self.top = make_substrate(interface.top, material, radius=interface.radius,
                                  mode=mode, **opts)
        self.bottom = make_substrate(interface.bottom, self.bottom_material,
                                     radius=interface.radius, mode=mode, **opts)
        self.n_top = interface.top.n_sites
        self.n_bottom = interface.bottom.n_sites
        self._x_top = interface.top.positions
        self._x_bottom = interface.bottom.positions
        self.cutoff = 2.0 * interface.radius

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
        return self.stack(self.top.displacement(ft), self.bottom.displacement(fb))

    def stiffness(self, u) -> np.ndarray:
        """Forces ``K u`` of both layers, (N+M, 2), N, for stacked displacements, m."""
        ut, ub = self.split(u)
        return self.stack(self.top.force(ut), self.bottom.force(ub))

    # ------------------------------------------------------------------ physics
    def contact(self, u, v, drive: float, *, sense: int = 1) -> ContactState:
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

        Returns
        -------
        ContactState
        """
        e_s = self.interface.direction
        x_top = self._x_top + drive * e_s + u
        x_bot = self._x_bottom + v
        i, j, rel = contact.find_pairs(x_top, x_bot, self.interface.bottom, self.cutoff)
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
        form : {"compliance", "stiffness"}
        sense : {1, -1}

        Returns
        -------
        ndarray, shape (N+M, 2)
            Stiffness form: ``F_b - K x``; compliance form: ``F_b(C x) - x``.
        """
        if form == "compliance":
            uv = self.compliance(x)
            restoring = x
        elif form == "stiffness":
            uv = x
            restoring = self.stiffness(x)
        else:
            raise ValueError(f"form: got {form!r}; expected one of {FORMS}")
        u, v = self.split(uv)
        c = self.contact(u, v, drive, sense=sense)
        return self.stack(c.force_top, c.force_bottom) - restoring

    def stable_step(self, form: str, *, coordination: int = 2) -> float:
        """A stable forward-Euler step for the residual of ``form``.

        The Jacobian of the residual is ``-(K + J_p)`` (stiffness form) or
        ``-(I + J_p C)`` (compliance form), with ``J_p`` the pair stiffness matrix.
        Gershgorin bounds ``lambda_max(J_p) <= 2 z k_max`` for ``z`` pairs per
        pillar and pair stiffness ``k_max``; the step returned is ``1/lambda`` with
        lambda the resulting bound, half the forward-Euler stability limit.

        Parameters
        ----------
        form : {"compliance", "stiffness"}
        coordination : int, optional
            z, the largest number of partners of one pillar (2 for R <= a/4).

        Returns
        -------
        float
            m/N (stiffness form) or dimensionless (compliance form).
        """
        k_pair = 2.0 * coordination * contact.law_stiffness(self.law, self.pillars)
        if form == "stiffness":
            k_sub = max(self.top.max_stiffness(), self.bottom.max_stiffness())
            return 1.0 / (k_sub + k_pair)
        if form == "compliance":
            c_sub = max(self.top.max_compliance(), self.bottom.max_compliance())
            return 1.0 / (1.0 + k_pair * c_sub)
        raise ValueError(f"form: got {form!r}; expected one of {FORMS}")

    def default_ftol(self) -> float:
        """Default force tolerance, N: 1e-6 k_sii R (MODEL section 7)."""
        from .greens import punch_self_compliance
        c = punch_self_compliance(self.interface.radius, self.material.shear_modulus,
                                  self.material.poisson)
        return 1e-6 * self.interface.radius / c

    def observables(self, state: ContactState, substrate_force_top) -> dict:
        """Recorded quantities of one equilibrium (MODEL section 8).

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
