"""Quasi-static sliding: drive increments, relaxation, recorded curves.

From an equilibrium, layer I is moved by ``dY`` along e_s, the bases are relaxed to
the new equilibrium (warm-started from the last one), the observables are recorded,
and the step repeats (:ref:`model-equilibrium`).  :func:`islide` is the generator over
increments; :func:`slide` drains it into a :class:`SlideResult`.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import contact, stepping
from ._window import in_window
from .lattice import Interface, check_travel
from .model import FORMS, Model, residual_form
from .progress import reporting
from .relax import DEFAULT_SOLVER, SOLVERS
from .substrate import Material

__all__ = ["Drive", "Relaxation", "State", "Increment", "SlideResult", "islide", "slide",
           "relax_increment", "initial_state", "resolve_solver", "collect", "CURVES",
           "ADAPTIVE_CURVES"]


#: Modes of load control (``Drive.load_control``; :mod:`fftpillar.loadcontrol`).
LOAD_CONTROL_MODES = ("window", "increment")

#: Most increments a Drive may ask for (travel / step): 10^7 increments of a
#: 10^4-pillar cell would take weeks, and their drive values alone 80 MB; beyond
#: it a step is almost surely in the wrong unit.
MAX_INCREMENTS = 10_000_000


@dataclass(frozen=True)
class Drive:
    """The imposed sliding of layer I.

    Parameters
    ----------
    travel : float
        Total sliding distance, m (>= 0; the drive goes from ``start`` to
        ``start + travel``).
    step : float, optional
        Increment dY, m (> 0); default a_b / 100 of the bottom lattice.
    start : float
        Initial drive Y_0, m.
    normal_stress : float, optional
        Load control: the target mean normal stress, Pa (> 0), instead of a
        fixed h_c (the law's h_c is then the starting value).  Honoured by
        :func:`fftpillar.loadcontrol.slide_at_normal_stress` and ``fftpillar
        run``; :func:`slide` refuses it.
    load_control : {"window", "increment"}
        How h_c is chosen for ``normal_stress``: ``"window"`` (the h_c whose mean
        normal stress over the steady window is the target, by a bracketing root
        finder over runs) or ``"increment"`` (h_c adjusted at every increment so
        that the instantaneous normal stress is the target, the analogue of the
        experiment's PID loop).  See :mod:`fftpillar.loadcontrol`.
    adaptive : bool
        Adaptive, event-driven stepping (default off): the curve is still
        recorded at the drive values above, but each interval between two of them
        is crossed in as few sub-steps (relaxations) as the error control
        ``criterion`` allows, bisecting where pairs release or engage
        (:mod:`fftpillar.stepping`).  Each increment then records ``substeps`` and
        ``relaxations``, and its ``iterations`` and ``seconds`` are summed over
        the interval.
    criterion : {"events", "doubling"}
        Error control of the adaptive stepping: ``"events"`` accepts a sub-step in
        which at most ``event_fraction`` of the engaged pairs released or newly
        engaged; ``"doubling"`` accepts a sub-step without such events, and one
        with events when two half steps end within ``tol`` (relative) of its
        shear stress.
    tol : float
        Relative shear-stress tolerance of ``criterion = "doubling"``.
    event_fraction : float
        Event budget of ``criterion = "events"``: the pairs that may change their
        engaged state in one sub-step, as a fraction of the engaged pairs at its
        start (rounded down; 0 bisects every event).
    max_substeps : int
        Most sub-steps of one interval, a power of two: the finest sub-step is
        ``step / max_substeps``, and a sub-step at that level is accepted
        whatever the criterion says.
    """

    travel: float  # m
    step: float | None = None  # m
    start: float = 0.0  # m
    normal_stress: float | None = None  # Pa, target (load control)
    load_control: str = "window"  # "window" | "increment"
    adaptive: bool = False
    criterion: str = stepping.DEFAULTS["criterion"]  # "events" | "doubling"
    tol: float = stepping.DEFAULTS["tol"]  # relative (doubling)
    event_fraction: float = stepping.DEFAULTS["event_fraction"]  # per engaged pair
    max_substeps: int = stepping.DEFAULTS["max_substeps"]  # power of two

    def __post_init__(self):
        for name in ("travel", "start"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: got {v!r}; expected a finite number (m)")
        if self.travel < 0:
            raise ValueError(f"travel: got {self.travel!r} m; expected >= 0")
        if self.step is not None and not (isinstance(self.step, (int, float))
                                          and not isinstance(self.step, bool)
                                          and math.isfinite(self.step) and self.step > 0):
            raise ValueError(f"step: got {self.step!r} m; expected a positive increment")
        if self.step is not None:
            self._check_count(self.step)
        ns = self.normal_stress
        if ns is not None and not (isinstance(ns, (int, float)) and not isinstance(ns, bool)
                                   and math.isfinite(ns) and ns > 0):
            raise ValueError(f"normal_stress: got {ns!r} Pa; expected a positive target "
                             "normal stress (or omit it for a fixed h_c)")
        if self.load_control not in LOAD_CONTROL_MODES:
            raise ValueError(f"load_control: got {self.load_control!r}; expected one of "
                             f"{list(LOAD_CONTROL_MODES)}")
        stepping.check_parameters(self.adaptive, self.criterion, self.tol,
                                  self.event_fraction, self.max_substeps)

    def _check_count(self, step):
        n = self.travel / step
        if n > MAX_INCREMENTS:
            raise ValueError(
                f"travel, step: {self.travel!r} m in steps of {step!r} m is {n:.3g} "
                f"increments; expected at most {MAX_INCREMENTS:.0e} (check the units: "
                "both are in m)")

    def values(self, spacing: float) -> np.ndarray:
        """Drive values Y_0, Y_0 + dY, ..., shape (n_increments + 1,), m.

        Raises ``ValueError`` beyond :data:`MAX_INCREMENTS` increments.  A travel
        that is not a multiple of the step ends exactly at ``start + travel``: the
        last increment is then shorter than ``step`` (it overshot before: travel
        10 um at step 3 um ended at 12 um, and step 1 mm with travel 4 um slid 1 mm).
        """
        step = spacing / 100.0 if self.step is None else self.step
        self._check_count(step)
        n = int(round(self.travel / step))
        exact = math.isclose(n * step, self.travel, rel_tol=1e-9, abs_tol=1e-15)
        if not exact:
            n = int(math.ceil(self.travel / step))
        values = self.start + step * np.arange(n + 1)
        if not exact:
            values[-1] = self.start + self.travel
        return values


@dataclass(frozen=True)
class Relaxation:
    """How each increment is relaxed.

    Parameters
    ----------
    solver : str
        ``"auto"`` (the default) or a key of :data:`fftpillar.relax.SOLVERS`:
        ``"euler"`` (overdamped forward Euler, with the form and mass weighting
        below; the paper's scheme in the stiffness form without it), ``"fire"``
        (FIRE 2.0) or ``"lbfgs"`` (force-based L-BFGS, opt-in: fewer iterations,
        not validated as a default).  ``"auto"`` takes Euler for laws that
        release abruptly (:attr:`fftpillar.model.Model.abrupt_release`, e.g. the
        default rod law and the bending law), where the quasi-static path is the
        overdamped one and Euler follows it by construction (with the pair mass
        weighting it was also the cheaper one there), and FIRE for the beam law, which releases
        continuously and on which FIRE needed far fewer iterations (see
        :func:`resolve_solver`; the measurements are on the benchmarks page of
        the documentation, "Numbers behind the defaults").
    form : {"compliance", "stiffness"}
        Residual form (see :mod:`fftpillar.model`).  ``"stiffness"`` with
        ``"euler"`` and ``precondition="none"`` is the paper's scheme;
        ``"compliance"`` is the same dynamics preconditioned by C (the mass
        weighting of Green's-function MD) and needs only forward convolutions.
    precondition : {"pair", "none"}
        Mass weighting on top of the form: ``"pair"`` uses the Fourier inverse
        mass ``[K(q) + k_bar I]^-1`` with k_bar the mean active pair stiffness at
        the start of each increment (:meth:`Model.preconditioner`); ``"none"``
        uses the form alone.
    ftol : float, optional
        Absolute tolerance on the largest nodal force imbalance, N; default
        :meth:`Model.default_ftol` (1e-6 k_sii R, capped at 2e-5 k_pair R).
    max_iter : int
        Iteration cap per increment.
    on_fail : {"continue", "stop"}
        What to do after an increment that did not converge: record it (flagged)
        and go on, or record it and stop.  A non-finite residual, or a state the
        force function refuses as out of range (a pillar displaced beyond the pair
        search's ``max_spread``), always stops: there is no state to continue from.
    step : float, optional
        Solver step scale (Euler: mobility * dt; FIRE: dt0^2 / dt0_factor^2);
        default from :meth:`Model.stable_step` for each increment.
    skin : float, optional
        Verlet skin of the contact candidate list, m (default
        ``model.DEFAULT_SKIN * R``; 0 searches pairs at every evaluation).
    max_move : float, optional
        The per-node cap on one step of FIRE and L-BFGS, m of base displacement
        (converted to N in the compliance form by the punch stiffness of the
        softer substrate, so that it holds on both layers); default
        R / 10 for FIRE and R / 20 for L-BFGS, whose steps are its trust region: at
        R / 10 it reached another of the equilibria of a multi-stable quartic case
        than the overdamped path does (tests/test_sliding.py), at R / 20 the same.
    options : dict, optional
        Further keyword parameters of the solver (its
        :attr:`fftpillar.relax.Solver.options`, e.g. FIRE's ``dt0_factor``,
        ``n_delay``; see :func:`fftpillar.relax.fire`); unknown names raise.  They
        override the solver's ``driver_defaults`` (FIRE: ``dt0_factor = 1.5``,
        ``n_delay = 5``, ``alpha0 = 0.4``; the literature values otherwise).
    release_guard : bool
        FIRE only (default on): keep the overdamped branch at abrupt releases.  A
        FIRE step that changes the set of engaged pillar pairs (those carrying
        force) is rejected and retried from rest with a shorter time step, and
        accepted once a step from rest no longer than the overdamped step scale
        (a forward-Euler step) still changes it, i.e. when the overdamped flow
        itself crosses (the release guard of :func:`fftpillar.relax.fire`).
        Without it an inertial step can overshoot a release to another
        equilibrium than Euler's (the model document, section on relaxation).
        Used only for laws that can release abruptly
        (:attr:`fftpillar.model.Model.abrupt_release`: every law but the beam
        law).  Euler is the overdamped flow itself; L-BFGS ignores the option.
    """

    solver: str = "auto"
    form: str = "compliance"
    ftol: float | None = None  # N
    max_iter: int = 100_000
    on_fail: str = "continue"
    step: float | None = None
    precondition: str = "pair"
    skin: float | None = None  # m
    max_move: float | None = None  # m
    options: dict = field(default_factory=dict)
    release_guard: bool = True

    def __post_init__(self):
        if self.solver != "auto" and self.solver not in SOLVERS:
            raise ValueError(f"solver: got {self.solver!r}; expected 'auto' or one of "
                             f"{sorted(SOLVERS)}")
        if self.form not in FORMS:
            raise ValueError(f"form: got {self.form!r}; expected one of {FORMS}")
        if self.ftol is not None and not (isinstance(self.ftol, (int, float))
                                          and math.isfinite(self.ftol) and self.ftol > 0):
            raise ValueError(f"ftol: got {self.ftol!r} N; expected a positive tolerance")
        if not isinstance(self.max_iter, int) or self.max_iter < 0:
            raise ValueError(f"max_iter: got {self.max_iter!r}; expected an integer >= 0")
        if self.on_fail not in ("continue", "stop"):
            raise ValueError(f"on_fail: got {self.on_fail!r}; expected 'continue' or 'stop'")
        if self.step is not None and not (isinstance(self.step, (int, float))
                                          and math.isfinite(self.step) and self.step > 0):
            raise ValueError(f"step: got {self.step!r}; expected a positive step")
        if self.precondition not in PRECONDITIONERS:
            raise ValueError(f"precondition: got {self.precondition!r}; expected one of "
                             f"{PRECONDITIONERS}")
        if self.skin is not None and not (isinstance(self.skin, (int, float))
                                          and math.isfinite(self.skin) and self.skin >= 0):
            raise ValueError(f"skin: got {self.skin!r} m; expected a length >= 0")
        if self.max_move is not None and not (
                isinstance(self.max_move, (int, float)) and math.isfinite(self.max_move)
                and self.max_move > 0):
            raise ValueError(f"max_move: got {self.max_move!r} m; expected a positive "
                             "length")
        if not isinstance(self.options, dict):
            raise ValueError(f"options: got {self.options!r}; expected a dict")
        if not isinstance(self.release_guard, (bool, np.bool_)):
            raise ValueError(f"release_guard: got {self.release_guard!r}; expected "
                             "True or False")
        if self.solver == "auto":
            if self.options:
                raise ValueError(f"options: got {sorted(self.options)} with solver "
                                 "'auto'; expected an explicit solver ('euler', 'fire' "
                                 "or 'lbfgs') for solver options")
            return
        accepted = SOLVERS[self.solver].options
        reserved = {"force_fn", "x0", "step", "ftol", "max_iter", "precondition",
                    "max_move", "branch"}
        for name in self.options:
            if name not in accepted:
                raise ValueError(f"options: got {name!r}; expected keyword parameters "
                                 f"of the {self.solver!r} solver other than "
                                 f"{sorted(reserved)}")


PRECONDITIONERS = ("pair", "none")


@dataclass(frozen=True)
class State:
    """An equilibrium to warm-start from (and to checkpoint).

    Attributes
    ----------
    index : int
        Increment number of this equilibrium.
    u : ndarray, shape (N, 2)
        Top base displacements, m.
    v : ndarray, shape (M, 2)
        Bottom base displacements, m.
    f_top, f_bottom : ndarray, shapes (N, 2), (M, 2)
        Forces the pillars put on their substrates, ``K u`` and ``K v``, N.
    """

    index: int
    u: np.ndarray
    v: np.ndarray
    f_top: np.ndarray
    f_bottom: np.ndarray


@dataclass(frozen=True)
class Increment:
    """One recorded equilibrium of the slide.

    Attributes
    ----------
    index : int
        Increment number (0 is the initial equilibrium at Y_0).
    drive : float
        Y, m.
    shear_stress, substrate_shear_stress, normal_stress : float
        Pa (see :meth:`Model.observables`).
    n_contacts : int
        Active pillar pairs.
    iterations : int
        Solver iterations of this increment.
    residual : float
        Final max nodal force imbalance, N.
    converged : bool
        Whether ``residual <= ftol``.
    message : str
        Solver message.
    seconds : float
        Wall time of the relaxation, s.
    state : State
        The equilibrium (displacements and substrate forces).
    relative_shear : ndarray, shape (N,)
        Per top pillar, relative shear displacement to its partner, m (0 if none).
    stop : str or None
        None, or why :func:`islide` ends the slide after this increment:
        ``"non-finite"`` (a non-finite residual), ``"out-of-range"`` (a pillar
        left the pair search's range), ``"stagnated"`` (no progress, see
        :data:`fftpillar.relax.STAGNATION_WINDOW`) or ``"on_fail"`` (not
        converged with ``on_fail="stop"``).  Such a state is not an equilibrium.
    crossings : int
        Solver steps accepted although they changed the set of engaged pairs
        (FIRE with the release guard; 0 otherwise).
    rejected : int
        Solver steps the release guard rejected (included in ``iterations``).
    substeps : int or None
        Adaptive stepping (``Drive.adaptive``): the relaxations accepted on the way
        from the previous recorded value (None with the fixed step).
    relaxations : int or None
        Adaptive stepping: every relaxation of the interval, rejected tries
        included (``iterations`` and ``seconds`` are summed over them).
    engaged : ndarray of int64 or None
        Sorted keys ``i * M + j`` of the pairs engaged at the equilibrium
        (:func:`fftpillar.stepping.pair_keys`; empty for a non-finite state), read
        by the adaptive stepper instead of a second pair search.
    """

    index: int
    drive: float
    shear_stress: float
    substrate_shear_stress: float
    normal_stress: float
    n_contacts: int
    iterations: int
    residual: float
    converged: bool
    message: str
    seconds: float
    state: State
    relative_shear: np.ndarray
    stop: str | None = None
    crossings: int = 0
    rejected: int = 0
    substeps: int | None = None
    relaxations: int | None = None
    engaged: np.ndarray | None = None


#: The recorded curves, one value per increment: the :class:`Increment` fields
#: that :func:`collect` stacks into :class:`SlideResult` arrays.
CURVES = ("drive", "shear_stress", "substrate_shear_stress", "normal_stress",
          "n_contacts", "iterations", "residual", "converged", "seconds",
          "crossings", "rejected")
#: Curves of adaptive stepping only (None on increments of a fixed step).
ADAPTIVE_CURVES = ("substeps", "relaxations")
# The former private names, kept until every caller uses the public ones.
_CURVES, _ADAPTIVE = CURVES, ADAPTIVE_CURVES


@dataclass
class SlideResult:
    """A finished (or stopped) slide.

    Attributes
    ----------
    drive, shear_stress, substrate_shear_stress, normal_stress, n_contacts,
    iterations, residual, converged, seconds, crossings, rejected : ndarray, shape (n,)
        The recorded curves, one entry per increment (see :class:`Increment`).
    messages : list of str
        Solver message per increment.
    substeps, relaxations : ndarray of int, shape (n,), or None
        Adaptive stepping only (``Drive.adaptive``): accepted sub-steps and all
        relaxations per increment (see :class:`Increment`); None otherwise.
    snapshots : dict
        ``{increment index: {"u", "v", "relative_shear"}}`` every ``snapshot_every``
        increments (and the last one).
    final : State
        The last equilibrium.
    stopped : str or None
        Why the slide stopped early, or None.
    """

    drive: np.ndarray
    shear_stress: np.ndarray
    substrate_shear_stress: np.ndarray
    normal_stress: np.ndarray
    n_contacts: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    seconds: np.ndarray
    crossings: np.ndarray
    rejected: np.ndarray
    messages: list
    snapshots: dict = field(default_factory=dict)
    final: State | None = None
    stopped: str | None = None
    substeps: np.ndarray | None = None
    relaxations: np.ndarray | None = None

    @property
    def all_converged(self) -> bool:
        """True when every increment converged."""
        return bool(np.all(self.converged))

    def friction_stress(self, window=None) -> float:
        """Mean shear stress over a drive window (Pa).

        Parameters
        ----------
        window : tuple of float, optional
            (Y_min, Y_max), m, closed (edges widened by 1e-12 relative, as in the
            run summary); default the whole slide.
        """
        sel = np.ones(self.drive.shape, bool) if window is None else \
            in_window(self.drive, window)
        if not sel.any():
            raise ValueError(f"window: got {window!r}; no increment lies in it")
        return float(self.shear_stress[sel].mean())


def initial_state(model: Model) -> State:
    """The state a slide starts from: at rest before increment 0 (``index = -1``).

    Zero displacements and zero substrate forces on both layers (shapes (N, 2) and
    (M, 2)); :func:`islide` relaxes increment 0 from it.
    """
    z_t = np.zeros((model.n_top, 2))
    z_b = np.zeros((model.n_bottom, 2))
    return State(-1, z_t, z_b, z_t, z_b)


# The former private name, kept until every caller uses initial_state.
_initial_state = initial_state


def islide(model: Model, drive: Drive, relaxation: Relaxation = Relaxation(), *,
           state: State | None = None, observers=(), substeps: int | None = None):
    """Generate the increments of a quasi-static slide.

    Parameters
    ----------
    model : Model
        The assembled model.
    drive : Drive
        Drive values (and the adaptive stepping, ``drive.adaptive``).
    relaxation : Relaxation, optional
        Solver settings.
    state : State, optional
        Resume after this equilibrium (its ``index``); default: start at rest.
    observers : sequence of callable, optional
        Solver observers, passed to :func:`relax_increment`.
    substeps : int, optional
        Adaptive stepping: the ``substeps`` of the increment ``state`` belongs to,
        from which the next interval's first try is sized
        (:func:`fftpillar.stepping.start_level`); a resume passes the recorded
        value so that it is bit-identical to an uninterrupted slide.

    Yields
    ------
    Increment
        One per drive value after ``state.index``.  After a non-finite residual, a
        state out of range, or a failed increment with ``on_fail="stop"``, the
        failed increment is yielded (flagged) and the generator returns.
    """
    _check_types(drive, relaxation)
    ys = drive.values(model.interface.bottom.spacing)
    if state is None:
        state = initial_state(model)
    elif not isinstance(state, State):
        raise ValueError(f"state: got {type(state).__name__}; expected a State (an "
                         "equilibrium of this model, e.g. Increment.state) or None")
    for k in range(state.index + 1, len(ys)):
        sense = 1 if k == 0 or ys[k] >= ys[k - 1] else -1
        if drive.adaptive and k > 0:
            def relax(start, y, k=k, sense=sense):
                return relax_increment(model, relaxation, start, k, y, sense,
                                       observers=observers)
            level = stepping.start_level(substeps, drive.max_substeps)
            inc = stepping.relax_interval(model, drive, relax, state, float(ys[k - 1]),
                                          float(ys[k]), sense, level=level)
            substeps = inc.substeps
        else:
            inc = relax_increment(model, relaxation, state, k, float(ys[k]), sense,
                                  observers=observers)
            if drive.adaptive:     # the first equilibrium: one relaxation
                inc = dataclasses.replace(inc, substeps=1, relaxations=1)
        state = inc.state
        yield inc
        if inc.stop is not None:
            return


def relax_increment(model: Model, relaxation: Relaxation, state: State, index: int,
                    drive: float, sense: int, *, observers=()) -> Increment:
    """Relax one increment: from the equilibrium ``state`` to the one at ``drive``.

    Parameters
    ----------
    model : Model
        The assembled model.
    relaxation : Relaxation
        Solver settings.
    state : State
        The equilibrium this increment starts from (warm start).
    index : int
        Number given to the new increment.
    drive : float
        Drive value Y of the new equilibrium, m.
    sense : {1, -1}
        Sliding sense of the step from ``state`` to ``drive``.
    observers : sequence of callable, optional
        ``observer(iteration, x, F, residual)``, called at every iteration of the
        solver (:mod:`fftpillar.relax`): ``x`` the stacked state of the form (the
        substrate forces in N in the compliance form, the displacements in m in
        the stiffness form), ``F`` the residual force and ``residual`` its
        ``max_n |F_n|``, N.  They do not change the increment.

    Returns
    -------
    Increment
        The new equilibrium with its observables; ``stop`` says whether a slide
        must end after it.  The result is a function of the arguments only.
    """
    solver = SOLVERS[resolve_solver(relaxation, model)]
    form = residual_form(relaxation.form)
    ftol = model.default_ftol() if relaxation.ftol is None else relaxation.ftol
    k, y = index, drive
    x0 = form.state(model, state)
    t0 = time.perf_counter()
    # Everything adaptive is a function of the state this increment starts
    # from (resumed slides are bit-identical to uninterrupted ones).
    # One pair search for k_bar and the first Verlet list (the force function
    # would search the same positions at its first call); a state beyond the
    # search's range is left to the solver to report.
    start_ok = bool(np.isfinite(state.u).all() and np.isfinite(state.v).all())
    candidates = None
    if start_ok:
        try:
            candidates = model.candidates(state.u, state.v, y, skin=relaxation.skin)
        except OverflowError:
            candidates = None
    precondition, k_bar = None, None
    if relaxation.precondition == "pair":
        k_bar = 0.0
        if start_ok:
            k_bar = model.mean_pair_stiffness(state.u, state.v, y, sense=sense,
                                              candidates=candidates)
        precondition = model.preconditioner(form, k_bar)
    step = (model.stable_step(form, k_bar=k_bar) if relaxation.step is None
            else relaxation.step)
    options = {**solver.driver_defaults, **relaxation.options}
    if solver.accepts("max_move"):
        options["max_move"] = _max_move(model, relaxation, form, solver)
    # the force function gets the preconditioner it is relaxed with: on periodic
    # FFT cells its compliance map follows that preconditioner's own directions
    force_fn = model.force_function(y, form=form, sense=sense, skin=relaxation.skin,
                                    precondition=precondition, candidates=candidates)
    if relaxation.release_guard and solver.accepts("branch") and model.abrupt_release:
        options["branch"] = force_fn.engaged_keys
    res = solver(force_fn, x0, step=step, ftol=ftol, max_iter=relaxation.max_iter,
                 precondition=precondition, observers=observers, **options)
    uv, f = form.fields(model, res.x)
    seconds = time.perf_counter() - t0
    u, v = model.split(uv)
    f_t, f_b = model.split(f)
    new = State(k, u, v, f_t, f_b)
    if np.isfinite(uv).all() and np.isfinite(f).all():
        # the last evaluation's Verlet list covers the equilibrium: no new search
        c = model.contact(u, v, y, sense=sense, candidates=force_fn.candidates())
        obs = model.observables(c, f_t)
        rel = contact.relative_shear(c.i, c.pairs.delta_y, c.pairs.active,
                                     model.n_top)
        engaged = stepping.pair_keys(c, model.n_bottom)
    else:  # a non-finite state has no observables; the message names the node
        obs = dict.fromkeys(("shear_stress", "substrate_shear_stress",
                             "normal_stress"), math.nan)
        obs["n_contacts"] = 0
        rel = np.zeros(model.n_top)
        engaged = np.empty(0, np.int64)
    stop = None
    if not np.isfinite(res.residual):
        stop = "non-finite"      # nothing sensible to continue from
    elif res.out_of_range:
        stop = "out-of-range"
    elif res.stagnated:
        stop = "stagnated"       # no progress: more iterations or increments won't help
    elif not res.converged and relaxation.on_fail == "stop":
        stop = "on_fail"
    return Increment(index=k, drive=y, shear_stress=obs["shear_stress"],
                     substrate_shear_stress=obs["substrate_shear_stress"],
                     normal_stress=obs["normal_stress"], n_contacts=obs["n_contacts"],
                     iterations=res.iterations, residual=res.residual,
                     converged=res.converged, message=res.message, seconds=seconds,
                     state=new, relative_shear=rel, stop=stop,
                     crossings=res.crossings, rejected=res.rejected, engaged=engaged)


def _check_types(drive, relaxation) -> None:
    for name, value, cls in (("drive", drive, Drive), ("relaxation", relaxation, Relaxation)):
        if not isinstance(value, cls):
            raise ValueError(f"{name}: got {type(value).__name__}; expected a "
                             f"{cls.__name__} (e.g. {cls.__name__}(**{name}) for a dict)")


def resolve_solver(relaxation: Relaxation, model: Model) -> str:
    """The solver an increment of ``model`` is relaxed with: a key of SOLVERS.

    ``relaxation.solver`` itself unless it is ``"auto"``; then ``"euler"`` where the
    pair law can release abruptly (``model.abrupt_release``), else ``"fire"``.
    """
    if relaxation.solver != "auto":
        return relaxation.solver
    return "euler" if model.abrupt_release else DEFAULT_SOLVER


def _max_move(model: Model, relaxation: Relaxation, form, solver) -> float:
    """The per-node step cap in the units of the state (m, or N in compliance form).

    ``relaxation.max_move``, or by default the solver's ``driver_max_move`` times
    the pillar radius (:class:`fftpillar.relax.Solver`), converted by the form
    (:meth:`fftpillar.model.ComplianceForm.state_move`).
    """
    move = solver.driver_max_move * model.interface.radius \
        if relaxation.max_move is None else relaxation.max_move
    return residual_form(form).state_move(model, move)


def collect(increments, *, snapshot_every: int = 0, callback=None) -> SlideResult:
    """Drain an increment generator into a :class:`SlideResult`.

    Parameters
    ----------
    increments : iterable of Increment
    snapshot_every : int, optional
        Keep the fields of every k-th increment (0: only the last).
    callback : callable, optional
        Called with each :class:`Increment` as it arrives (progress reporting).
    """
    rows = {name: [] for name in CURVES + ADAPTIVE_CURVES}
    messages, snapshots = [], {}
    last = None
    for inc in increments:
        for name in CURVES + ADAPTIVE_CURVES:
            rows[name].append(getattr(inc, name))
        messages.append(inc.message)
        if snapshot_every and inc.index % snapshot_every == 0:
            snapshots[inc.index] = _snapshot(inc)
        if callback is not None:
            callback(inc)
        last = inc
    if last is not None:
        snapshots.setdefault(last.index, _snapshot(last))
    stopped = None
    if last is not None and not last.converged:
        stopped = last.message
    dtypes = {"n_contacts": np.int64, "iterations": np.int64, "converged": bool,
              "crossings": np.int64, "rejected": np.int64}
    arrays = {name: np.asarray(rows[name], dtype=dtypes.get(name, float)) for name in CURVES}
    for name in ADAPTIVE_CURVES:     # adaptive stepping only (None with the fixed step)
        if rows[name] and all(x is not None for x in rows[name]):
            arrays[name] = np.asarray(rows[name], dtype=np.int64)
    return SlideResult(**arrays, messages=messages, snapshots=snapshots,
                       final=None if last is None else last.state, stopped=stopped)


def _snapshot(inc: Increment) -> dict:
    return {"u": inc.state.u, "v": inc.state.v, "relative_shear": inc.relative_shear}


def slide(interface: Interface, law, material: Material, drive: Drive, *,
          relaxation: Relaxation = Relaxation(), mode: str = "auto",
          bottom_material: Material | None = None,
          pillar_material: Material | None = None, substrate_options: dict | None = None,
          snapshot_every: int = 0, callback=None, progress: bool = False) -> SlideResult:
    """Slide the top lattice over the bottom one and record the curves.

    Parameters
    ----------
    interface : Interface
        Geometry (``Interface.open`` or ``Interface.periodic``).
    law : contact.BeamLaw or contact.QuarticLaw
        Pillar-pillar force law.
    material : Material
        Substrate (and pillar) material.
    drive : Drive
        Sliding distance and increment.
    relaxation : Relaxation, optional
        Solver settings.
    mode : {"auto", "dense", "fft"}
        Substrate operator; ``"auto"`` (default) takes dense on small open patches
        and FFT otherwise (:class:`~fftpillar.model.Model`).
    bottom_material : Material, optional
        Bottom substrate material if different.
    pillar_material : Material, optional
        Pillar material if different from the substrate's.
    substrate_options : dict, optional
        FFT substrate options.
    snapshot_every : int, optional
        Keep displacement fields every k increments (0: only the last).
    callback : callable, optional
        Called with each :class:`Increment`.
    progress : bool, optional
        Show a tqdm progress bar on ``sys.stderr`` (increments done, elapsed
        time, the time left from the increments after the first, iterations and
        shear stress of the last one); off by default, on in ``fftpillar run``
        (:class:`fftpillar.progress.Progress`).

    Returns
    -------
    SlideResult

    Warns
    -----
    lattice.TravelWarning
        Before any work, if a top pillar of an open interface leaves the bottom
        patch during the requested travel (naming the increment).
    """
    if not isinstance(interface, Interface):
        raise ValueError(f"interface: got {type(interface).__name__}; expected a "
                         "fftpillar Interface (Interface.open(...) or "
                         "Interface.periodic(...))")
    _check_types(drive, relaxation)
    if drive.normal_stress is not None:
        raise ValueError(f"drive: normal_stress = {drive.normal_stress!r} Pa asks for load "
                         "control; use fftpillar.slide_at_normal_stress (slide runs at "
                         "the law's fixed h_c)")
    check_travel(interface, drive.values(interface.bottom.spacing))
    with reporting(len(drive.values(interface.bottom.spacing)), callback,
                   show=progress) as report:
        model = Model(interface, law, material, bottom_material=bottom_material,
                      pillar_material=pillar_material, mode=mode,
                      substrate_options=substrate_options)
        return collect(islide(model, drive, relaxation), snapshot_every=snapshot_every,
                       callback=report)
