"""A finite-element reference of one pillar on a substrate block (optional extra).

One PDMS pillar (radius R, height h_p) standing on, and monolithic with, a cylindrical
block of the same material (radius ``block_radius``, depth ``block_depth``), loaded by
a lateral force F along +x at the height z = l (the lever arm).  It is the reference
that the rod model of the pair mechanics is compared with; the library never calls it.

Needs scikit-fem (``pip install "fftpillar[fe]"``), imported lazily inside the
functions, so that ``import fftpillar.fe`` works without it and only a call raises
:class:`ImportError` saying how to install it.

Conventions
-----------
* SI units at the interface (m, N, Pa, rad).  Inside, lengths are in units of R and
  stresses in units of G (the solution scales exactly: compliances as 1/(G R), a
  large-deflection path depends on F/(G R^2) only).
* Axes: z along the pillar axis, z = 0 the block's top face (the pillar base), the
  block fills -block_depth <= z <= 0, r <= block_radius; the load is along +x.  The
  plane y = 0 is a plane of mirror symmetry of geometry and load, so only y >= 0 is
  meshed (u_y = 0 on y = 0); the results are those of the whole body.
* The load is a uniform dead traction F/A on the pillar's cross-section at z = l,
  an internal surface (a point load is singular in 3-D; a traction over a section is
  not): it keeps its direction (+x, perpendicular to the undeformed axis) and its
  reference area at any deflection.
* Measured (all on the reference configuration's sections, area means):
  ``deflection`` = mean u_x over the load section (along the load, m);
  ``shortening`` = -mean u_z over the load section (along the axis, m; > 0 when the
  load point drops); ``base_translation`` = mean u_x over the base section z = 0,
  r <= R; ``base_rotation`` = the least-squares tilt of the base section,
  -int(u_z x dA) / int(x^2 dA) (rad, > 0 when the base turns towards the load),
  relative to the clamped bottom of the block (the block's far field).
* Material: incompressible (nu = 0.5 exactly), mixed u-p formulation, triquadratic
  displacement and trilinear continuous pressure on hexahedra (Taylor-Hood Q2/Q1,
  inf-sup stable: no locking, no volumetric penalty), on an isoparametric (quadratic)
  mesh so that the cylinder surfaces are curved.  ``model="neo-hookean"`` is the
  incompressible neo-Hookean solid, W = G/2 (I1 - 3 - 2 ln J) - p (J - 1), solved by
  Newton's method with load stepping; ``model="linear"`` is its tangent at u = 0
  (small-strain isotropic elasticity, sigma = 2 G eps - p I, div u = 0), solved once.
  Only nu = 0.5 is implemented (the pillars' Poisson ratio must be 0.5).

The mesh is structured: an O-grid of the cross-section (an inner square of
(2s)^2 cells, s rings of cells from the square to r = R, rings graded geometrically
from R to the block radius; 8s cells around the circle), extruded along z (cells
of about 0.4 R/s in the pillar, with node planes at the load section and the base,
graded geometrically with depth in the block).  ``refinement`` = s.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .pillars import Pillars

__all__ = ["FEResult", "pillar_on_block", "uniaxial_bar", "rod_compliance", "MODELS"]

MODELS = ("linear", "neo-hookean")
LATERAL = ("free", "clamped")
_INSTALL = ('fftpillar.fe needs scikit-fem, an optional dependency: '
            'pip install "fftpillar[fe]"')
_EPS = 1e-4             # compressibility of the factorised neighbour, 1/G (see solve)
_ELEMENT_CHUNK = 1500   # elements assembled at once (bounds the temporaries to ~0.5 GB)


def _skfem():
    """scikit-fem, imported on first use; ImportError with the install line if absent."""
    try:
        import skfem
    except ImportError as exc:  # pragma: no cover - exercised by monkeypatching
        raise ImportError(_INSTALL) from exc
    return skfem


# --------------------------------------------------------------------- results
@dataclass(frozen=True)
class FEResult:
    """One finite-element solution (a load path when ``model="neo-hookean"``).

    Attributes
    ----------
    load : float
        The final lateral load F, N (along +x).
    lever_arm : float
        Height l of the load section above the base, m.
    deflection, shortening : float
        Load point (mean over the load section) displacement along the load and drop
        along the axis at the final load, m.
    base_rotation : float
        Tilt of the base section at the final load, rad (> 0 towards the load).
    base_translation : float
        Mean displacement of the base section along the load at the final load, m.
    loads, deflections, shortenings, base_rotations, base_translations : ndarray
        The same along the load path, shape (n_steps + 1,), the first entry the
        unloaded state (all zero); for ``model="linear"`` two entries, 0 and F.
    newton_iterations : ndarray of int
        Newton iterations of each load step, shape (n_steps,) (1 for linear).
    model : str
        "linear" or "neo-hookean".
    lateral : str
        Lateral face of the block: "free" or "clamped".
    block_radius, block_depth : float
        Block size, m.
    refinement : int
        Mesh refinement s.
    mesh_size : float
        Cell size in the pillar's cross-section, 0.5 R / s, m.
    n_elements, dofs : int
        Hexahedra and unknowns (displacement + pressure) of the half model.
    seconds : float
        Wall time of the solution (mesh, assembly, solves), s.
    """

    load: float
    lever_arm: float
    deflection: float
    shortening: float
    base_rotation: float
    base_translation: float
    loads: np.ndarray
    deflections: np.ndarray
    shortenings: np.ndarray
    base_rotations: np.ndarray
    base_translations: np.ndarray
    newton_iterations: np.ndarray
    model: str
    lateral: str
    block_radius: float
    block_depth: float
    refinement: int
    mesh_size: float
    n_elements: int
    dofs: int
    seconds: float

    @property
    def compliance(self) -> float:
        """Secant compliance deflection / load at the final load, m/N."""
        return self.deflection / self.load


def rod_compliance(lever_arm, pillars):
    """Small-load compliance of the rod model at the load point, by term, m/N.

    Returns a dict with ``bending`` l^3/(3 E I), ``shear`` l/(kappa_s G A) (Cowper's
    kappa_s = 6(1 + nu)/(7 + 6 nu)), ``rotation`` 3(1 - nu) l^2/(8 G R^3) (the base
    turning on an elastic half-space as a rigid circular punch) and ``total``, their
    sum; E = 2G(1 + nu), I = pi R^4/4, A = pi R^2.  ``self`` is the rigid punch's
    lateral point compliance (2 - nu)/(8 G R) (the base translation, counted by the
    array model's substrate, not in ``total``); ``rotation_per_moment`` is
    3(1 - nu)/(8 G R^3), rad/(N m).
    """
    R, G, nu, ell = pillars.radius, pillars.shear_modulus, pillars.poisson, lever_arm
    E = 2 * G * (1 + nu)
    I, A = math.pi * R**4 / 4, math.pi * R**2
    kappa = 6 * (1 + nu) / (7 + 6 * nu)
    out = {"bending": ell**3 / (3 * E * I), "shear": ell / (kappa * G * A),
           "rotation": 3 * (1 - nu) * ell**2 / (8 * G * R**3)}
    out["total"] = out["bending"] + out["shear"] + out["rotation"]
    out["self"] = (2 - nu) / (8 * G * R)
    out["rotation_per_moment"] = 3 * (1 - nu) / (8 * G * R**3)
    return out


# ------------------------------------------------------------------------ mesh
def _geometric(length, first, ratio):
    """Cell sizes growing by ``ratio`` from ``first`` that sum to ``length``."""
    if ratio <= 1 + 1e-12:
        n = max(1, math.ceil(length / first - 1e-9))
        return np.full(n, length / n)
    n = max(1, math.ceil(math.log(1 + length * (ratio - 1) / first) / math.log(ratio)
                         - 1e-9))
    h = first * ratio ** np.arange(n)
    return h * (length / h.sum())


def _uniform_segments(breaks, dz):
    """Node coordinates through sorted ``breaks`` with cells of at most ``dz``."""
    z = [breaks[0]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = max(1, math.ceil((b - a) / dz - 1e-9))
        z.extend(a + (b - a) * np.arange(1, n + 1) / n)
    return np.asarray(z)


def _cross_section(s, ring_radii):
    """Half O-grid (y >= 0) of a disk, in units of R.

    Returns nodes (N, 2), quads (Q, 4) (corners counter-clockwise), a per-quad flag
    "inside the pillar" (r <= 1) and a per-node radius of the circle the node lies on
    (NaN for nodes inside the pillar's ring of straight-to-curved cells).
    ``ring_radii``: the circles beyond r = 1 (increasing, the last the block radius).
    """
    n, m, a = 2 * s, s, 0.5
    g = np.linspace(-a, a, n + 1)
    X, Y = np.meshgrid(g, g, indexing="xy")          # node (i, j) at [j, i]
    sq = np.column_stack([X.ravel(), Y.ravel()])     # id i + (n + 1) j
    sid = lambda i, j: i + (n + 1) * j  # noqa: E731
    P = 4 * n                                        # nodes around a ring
    per = np.array([sid(n, k) for k in range(n)] + [sid(n - k, n) for k in range(n)]
                   + [sid(0, n - k) for k in range(n)] + [sid(k, 0) for k in range(n)])
    phi = -math.pi / 4 + 2 * math.pi * np.arange(P) / P
    circ = np.column_stack([np.cos(phi), np.sin(phi)])
    radii = np.concatenate([[1.0], np.asarray(ring_radii, float)])
    nodes = [sq]
    ring_r = [np.full(len(sq), np.nan)]
    ring_ids = [per]
    nxt = len(sq)
    for j in range(1, m + len(radii)):
        if j <= m:
            t = j / m
            xy = (1 - t) * sq[per] + t * circ
            rr = np.full(P, 1.0 if j == m else np.nan)
        else:
            xy = radii[j - m] * circ
            rr = np.full(P, radii[j - m])
        nodes.append(xy)
        ring_r.append(rr)
        ring_ids.append(nxt + np.arange(P))
        nxt += P
    nodes = np.vstack(nodes)
    ring_r = np.concatenate(ring_r)
    nodes[np.abs(nodes[:, 1]) < 1e-12, 1] = 0.0
    quads, inside = [], []
    for j in range(n):
        for i in range(n):
            quads.append([sid(i, j), sid(i + 1, j), sid(i + 1, j + 1), sid(i, j + 1)])
            inside.append(True)
    for j in range(len(ring_ids) - 1):
        lo, hi = ring_ids[j], ring_ids[j + 1]
        for k in range(P):
            k1 = (k + 1) % P
            quads.append([lo[k], hi[k], hi[k1], lo[k1]])   # radial x tangential: CCW
            inside.append(j < m)
    quads, inside = np.asarray(quads), np.asarray(inside)
    keep = nodes[quads].mean(axis=1)[:, 1] > 0
    quads, inside = quads[keep], inside[keep]
    used = np.unique(quads)
    remap = np.full(len(nodes), -1)
    remap[used] = np.arange(len(used))
    return nodes[used], remap[quads], inside, ring_r[used]


@dataclass(frozen=True)
class _Mesh:
    mesh: object          # skfem.MeshHex2, units of R
    planes: tuple         # z of the load sections, units of R
    top: float            # pillar top, units of R
    bottom: float         # block bottom (-depth), units of R; 0.0 for a bare pillar
    outer: float          # block radius, units of R
    n_elements: int


def _build_mesh(s, height, planes, block_radius, block_depth):
    """Pillar (units of R: radius 1, height ``height``) on a block (or bare if depth 0)."""
    skfem = _skfem()
    h0 = 0.5 / s
    dz = 0.4 / s
    if block_depth > 0:
        radii = 1 + np.cumsum(_geometric(block_radius - 1, h0, 1 + 0.5 / s))
        radii[-1] = block_radius
        zb = -np.cumsum(_geometric(block_depth, dz, 1 + 0.5 / s))[::-1]
        zb[0] = -block_depth
    else:
        radii, zb = np.zeros(0), np.zeros(0)
    nodes2, quads, inside, ring_r2 = _cross_section(s, radii)
    zp = _uniform_segments(sorted({0.0, *planes, height}), dz)
    z = np.concatenate([zb, zp])
    nz, nb = len(z), len(zb)            # levels; level nb is z = 0
    n2 = len(nodes2)
    cells = []
    # reference corner order of skfem's hexahedron (xi, eta, zeta) bits
    ref = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 1], [1, 0, 1],
                    [1, 1, 0], [1, 1, 1]])
    corner = {(0, 0): 0, (1, 0): 1, (1, 1): 2, (0, 1): 3}
    qc = np.array([corner[(x, y)] for x, y, _ in ref])
    for k in range(nz - 1):
        sel = quads if k < nb else quads[inside]
        lvl = np.where(ref[:, 2] == 0, k, k + 1)
        cells.append(sel[:, qc] + n2 * lvl[None, :])
    t = np.vstack(cells).T
    p = np.vstack([np.tile(nodes2.T, (1, nz)), np.repeat(z, n2)[None, :]])
    rr = np.tile(ring_r2, nz)
    used = np.unique(t)
    remap = np.full(p.shape[1], -1)
    remap[used] = np.arange(len(used))
    t, p, rr = remap[t], p[:, used], rr[used]
    m1 = skfem.MeshHex1(p, t)
    m2 = skfem.MeshHex2.from_mesh(m1)
    m2 = _curve(m1, m2, rr)
    return _Mesh(m2, tuple(planes), height, -float(block_depth),
                 float(block_radius) if block_depth > 0 else 1.0, t.shape[1])


def _curve(m1, m2, ring_r):
    """Move the mid-edge, mid-face and centre nodes so that cell edges lying on a
    circle r = const follow it (arc midpoints) and faces and cells follow their
    edges (transfinite, Coons, interpolation at the centre)."""
    skfem = _skfem()
    p = m1.p
    N, E, Fc = p.shape[1], m1.edges.shape[1], m1.facets.shape[1]
    d = m2.doflocs.copy()
    a, b = m1.edges
    on = np.isfinite(ring_r[a]) & np.isfinite(ring_r[b]) & \
        (np.abs(ring_r[a] - ring_r[b]) < 1e-12)
    ang = 0.5 * (np.arctan2(p[1, a], p[0, a]) + np.arctan2(p[1, b], p[0, b]))
    em = d[:, N:N + E]
    em[0, on] = ring_r[a[on]] * np.cos(ang[on])
    em[1, on] = ring_r[a[on]] * np.sin(ang[on])
    d[:, N:N + E] = em
    # edge lookup by vertex pair
    key = np.minimum(a, b) * N + np.maximum(a, b)
    order = np.argsort(key)
    skey = key[order]

    def edge_id(u, v):
        k = np.minimum(u, v) * N + np.maximum(u, v)
        pos = np.clip(np.searchsorted(skey, k), 0, len(skey) - 1)
        hit = skey[pos] == k
        return np.where(hit, order[pos], -1)

    f = m1.facets
    fsum = np.zeros((3, Fc))
    cnt = np.zeros(Fc)
    for i in range(4):
        for j in range(i + 1, 4):
            e = edge_id(f[i], f[j])
            hit = e >= 0
            fsum[:, hit] += em[:, e[hit]]
            cnt += hit
    assert np.all(cnt == 4)
    d[:, N + E:N + E + Fc] = 0.5 * fsum - 0.25 * p[:, f].sum(axis=1)
    t2f, t2e = m1.t2f, m1.t2e
    d[:, N + E + Fc:] = (0.5 * d[:, N + E + t2f].sum(axis=1)
                         - 0.25 * em[:, t2e].sum(axis=1)
                         + 0.125 * p[:, m1.t].sum(axis=1))
    return skfem.MeshHex2(d, m2.t)


# ---------------------------------------------------------------------- solver
class _Problem:
    """Q2/Q1 incompressible neo-Hookean (G = 1) on a mesh, with its tangent."""

    def __init__(self, mesh, fixed):
        skfem = _skfem()
        self.mesh = mesh
        self.bu = skfem.Basis(mesh, skfem.ElementHex2(), intorder=4)
        self.bp = skfem.Basis(mesh, skfem.ElementHex1(), quadrature=self.bu.quadrature)
        self.nn, self.npr = self.bu.N, self.bp.N
        self.ndof = 3 * self.nn + self.npr
        eu = self.bu.element_dofs                     # (27, nel)
        self.edof_u = (3 * eu.T[:, :, None] + np.arange(3)).reshape(-1, 81)
        self.edof_p = self.bp.element_dofs.T + 3 * self.nn   # (nel, 8)
        self.dN = np.stack([self.bu.basis[i][0].grad for i in range(27)])   # a,J,e,q
        self.dN = np.ascontiguousarray(self.dN.transpose(2, 3, 0, 1))       # e,q,a,J
        self.psi = np.stack([np.asarray(self.bp.basis[i][0]) for i in range(8)])  # c,e,q
        self.psi = np.ascontiguousarray(self.psi.transpose(1, 2, 0))        # e,q,c
        self.dx = self.bu.dx                                                # e,q
        free = np.ones(self.ndof, bool)
        free[fixed] = False
        self.free = np.flatnonzero(free)
        assert np.all(self.free[-self.npr:] >= 3 * self.nn)   # pressures last, all free
        self.Mp = skfem.BilinearForm(lambda p, q, _: p * q).assemble(self.bp).tocsc()

    def section(self, select):
        """Area weights (int phi_a dA) and first moments (int x phi_a dA) of the
        node basis over the facets whose midpoints satisfy ``select``."""
        skfem = _skfem()
        fb = skfem.FacetBasis(self.mesh, skfem.ElementHex2(), intorder=4,
                              facets=self.mesh.facets_satisfying(select))
        w = skfem.LinearForm(lambda v, _: v).assemble(fb)
        wx = skfem.LinearForm(lambda v, p: v * p.x[0]).assemble(fb)
        wxx = skfem.Functional(lambda p: p.x[0] ** 2).assemble(fb)
        return w, wx, wxx

    def assemble(self, x, *, residual=True):
        """Tangent (sparse, ndof x ndof) and residual (internal forces) at state x."""
        from scipy import sparse
        nel = self.dN.shape[0]
        u = x[:3 * self.nn].reshape(-1, 3)
        p = x[3 * self.nn:]
        K = sparse.csr_matrix((self.ndof, self.ndof))
        r = np.zeros(self.ndof)
        for e0 in range(0, nel, _ELEMENT_CHUNK):
            sl = slice(e0, min(nel, e0 + _ELEMENT_CHUNK))
            dN, psi, dx = self.dN[sl], self.psi[sl], self.dx[sl]
            ue = u[self.bu.element_dofs[:, sl].T]                # e,a,i
            pe = p[self.bp.element_dofs[:, sl].T]                # e,c
            H = np.einsum("eai,eqaJ->eqiJ", ue, dN)
            F = H + np.eye(3)
            J = np.linalg.det(F)
            FiT = np.linalg.inv(F).transpose(0, 1, 3, 2)        # F^-T [i, J]
            pq = np.einsum("ec,eqc->eq", pe, psi)
            pJ = pq * J
            g = np.einsum("eqkJ,eqaJ->eqak", FiT, dN)           # F^-T grad N_a
            # K_ab,ik = dN_a.dN_b d_ik + (1 + pJ) g_a,k g_b,i - pJ g_a,i g_b,k
            w1 = dx
            w2 = dx * (1 + pJ)
            w3 = dx * pJ
            ne, nq = dx.shape
            gf = g.reshape(ne, nq, 81)                            # (a, k) flat
            D = dN.transpose(0, 2, 1, 3).reshape(ne, 27, nq * 3)   # a, (q, J)
            wD = np.repeat(w1, 3, axis=1)[:, None, :]
            kab = np.matmul(D * wD, D.transpose(0, 2, 1))
            M2 = np.matmul((gf * w2[..., None]).transpose(0, 2, 1), gf)   # (a,k),(b,i)
            M3 = np.matmul((gf * w3[..., None]).transpose(0, 2, 1), gf)   # (a,i),(b,k)
            Kuu = np.einsum("eab,ik->eaibk", kab, np.eye(3))
            Kuu += M2.reshape(ne, 27, 3, 27, 3).transpose(0, 1, 4, 3, 2)
            Kuu -= M3.reshape(ne, 27, 3, 27, 3)
            Kup = -np.matmul((gf * (dx * J)[..., None]).transpose(0, 2, 1), psi)
            Kuu = Kuu.reshape(ne, 81, 81)
            Kup = Kup.reshape(ne, 81, 8)
            du, dp = self.edof_u[sl], self.edof_p[sl]
            rows = np.concatenate([np.repeat(du, 81, axis=1).ravel(),
                                   np.repeat(du, 8, axis=1).ravel(),
                                   np.repeat(dp, 81, axis=1).ravel()])
            cols = np.concatenate([np.tile(du, (1, 81)).ravel(),
                                   np.tile(dp, (1, 81)).ravel(),
                                   np.tile(du, (1, 8)).ravel()])
            vals = np.concatenate([Kuu.ravel(), Kup.ravel(),
                                   Kup.transpose(0, 2, 1).ravel()])
            K = K + sparse.csr_matrix((vals, (rows, cols)), shape=K.shape)
            if residual:
                P = F - FiT - pJ[..., None, None] * FiT
                ru = np.einsum("eq,eqiJ,eqaJ->eai", dx, P, dN).reshape(ne, 81)
                rp = -np.einsum("eq,eqc->ec", dx * (J - 1), psi)
                np.add.at(r, du, ru)
                np.add.at(r, dp, rp)
        return K, r

    def solve(self, K, rhs, *, refine=True):
        """Solve K x = rhs on the free unknowns (zero on the fixed ones).

        K is the exactly incompressible saddle-point matrix [[K_uu, B^T], [B, 0]].
        What is factorised is its quasi-definite neighbour, the pressure block
        replaced by -eps M_p (M_p the pressure mass matrix, eps = 1e-4 / G: a bulk
        modulus of 1e4 G): symmetric quasi-definite matrices have a stable LDL^T
        factorisation under any symmetric ordering, so no pivoting is needed and
        the fill stays that of the ordering.  With ``refine`` the exact system is
        then solved by defect correction with that factorisation (the error shrinks
        by ~eps per pass; passes until the residual is 1e-12 of the right-hand side).
        Newton's method uses :meth:`newton_step` instead.
        """
        f = self.free
        Kf = K[f][:, f].tocsc()
        lu = self.factor(Kf)
        b = np.atleast_2d(rhs.T).T[f]
        x = lu.solve(b)
        if refine:
            scale = np.linalg.norm(b, axis=0)
            for _ in range(30):
                res = b - Kf @ x
                if np.all(np.linalg.norm(res, axis=0) <= 1e-12 * scale):
                    break
                x += lu.solve(res)
            else:
                raise RuntimeError("defect correction of the incompressible system did "
                                   "not converge")
        out = np.zeros((self.ndof, b.shape[1]))
        out[f] = x
        return out

    def factor(self, Kf):
        """Sparse LU of the quasi-definite neighbour of ``Kf`` (the free block of K,
        CSC), its pressure block replaced by -eps M_p (see :meth:`solve`)."""
        from scipy import sparse
        from scipy.sparse.linalg import splu
        nu = Kf.shape[0] - self.npr
        reg = sparse.block_diag([sparse.csc_matrix((nu, nu)), -_EPS * self.Mp]).tocsc()
        return splu((Kf + reg).tocsc(), permc_spec="MMD_AT_PLUS_A",
                    diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))

    def newton_step(self, K, res, lu=None):
        """Newton correction K dx = res on the free unknowns, and the factorisation used.

        With ``lu`` (a factorisation from an earlier state, :meth:`factor`) the exact
        tangent system is solved by GMRES preconditioned with it, to 1e-8 of ``res``
        (an inexact Newton step: it keeps the quadratic convergence down to that
        level); when GMRES needs more than 60 iterations, or without ``lu``, the
        tangent at this state is factorised and its quasi-definite neighbour solved
        directly (error ~eps per step, absorbed by the next iterations).
        """
        from scipy.sparse.linalg import LinearOperator, gmres
        f = self.free
        Kf = K[f][:, f].tocsc()
        b = res[f]
        x = None
        if lu is not None:
            M = LinearOperator(Kf.shape, matvec=lu.solve, dtype=float)
            x, info = gmres(Kf, b, M=M, rtol=1e-8, atol=0.0, restart=60, maxiter=1)
            if info != 0:
                x = None
        if x is None:
            lu = self.factor(Kf)
            x = lu.solve(b)
        out = np.zeros(self.ndof)
        out[f] = x
        return out, lu


def _fixed_dofs(mesh, nn, *, bottom, outer, lateral):
    """Clamped block bottom (and lateral face), u_y = 0 on the symmetry plane y = 0."""
    skfem = _skfem()
    basis = skfem.Basis(mesh, skfem.ElementHex2(), intorder=1)
    x = basis.doflocs                                       # (3, nn), node order
    assert x.shape[1] == nn
    clamp = np.isclose(x[2], bottom, atol=1e-9)
    if lateral == "clamped":
        clamp |= np.isclose(np.hypot(x[0], x[1]), outer, atol=1e-9) & (x[2] < 1e-9)
    sym = np.abs(x[1]) < 1e-10
    ids = [3 * np.flatnonzero(clamp)[:, None] + np.arange(3)[None, :],
           3 * np.flatnonzero(sym) + 1]
    return np.unique(np.concatenate([i.ravel() for i in ids]))


def _newton(prob, loadvec, loads, *, tol=1e-10, max_iter=25, max_cuts=6,
            callback=None):
    """Load stepping with Newton's method for prob (G = 1); ``loadvec`` is the
    external force of unit load.  Returns the states at every load and iterations.

    One factorisation serves as long as it preconditions the tangent well
    (:meth:`_Problem.newton_step`), across load steps too; a new one is made when
    GMRES with it stalls.  A step has converged when the residual is ``tol`` of the
    load, or -- at loads so small that round-off in the internal forces exceeds
    that -- when the last correction was below 1e-12 of the solution."""
    x = np.zeros(prob.ndof)
    lu = None
    states, iters, done = [x.copy()], [], [0.0]
    lam_done = 0.0
    targets = list(loads)
    while targets:
        lam = targets[0]
        trial, it, ok, tiny = x.copy(), 0, False, False
        fnorm = max(abs(lam), 1e-300) * np.linalg.norm(loadvec[prob.free])
        for it in range(1, max_iter + 1):
            K, r = prob.assemble(trial)
            res = (r - lam * loadvec)
            rn = np.linalg.norm(res[prob.free])
            if not np.all(np.isfinite(res)):
                break
            if (rn <= tol * fnorm or tiny) and it > 1:
                ok = True
                it -= 1
                break
            step, lu = prob.newton_step(K, res, lu)
            trial = trial - step
            tiny = np.linalg.norm(step) <= 1e-12 * np.linalg.norm(trial)
        if ok:
            x = trial
            states.append(x.copy())
            iters.append(it)
            lam_done = targets.pop(0)
            done.append(lam_done)
            if callback is not None:
                callback(lam_done, it)
        else:
            if max_cuts <= 0:
                raise RuntimeError(f"Newton did not converge at load {lam} (from "
                                   f"{lam_done}); more steps needed")
            max_cuts -= 1
            targets.insert(0, 0.5 * (lam_done + lam))
    return states, iters, np.asarray(done)


# ------------------------------------------------------------------ public API
def _check(pillars, h_c, load, block_radius, block_depth, refinement, model, steps,
           lateral):
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {pillars!r}; expected fftpillar.pillars.Pillars")
    if pillars.poisson != 0.5:
        raise ValueError(f"pillars.poisson: got {pillars.poisson!r}; expected 0.5 (the "
                         "FE reference is the incompressible mixed formulation)")
    if not (isinstance(h_c, (int, float)) and 0 < h_c <= 2 * pillars.height):
        raise ValueError(f"h_c: got {h_c!r}; expected a height of contact in "
                         f"(0, 2 h_p] = (0, {2 * pillars.height!r}] m")
    if not (isinstance(load, (int, float)) and math.isfinite(load) and load != 0):
        raise ValueError(f"load: got {load!r}; expected a finite non-zero force, N")
    for name, v in (("block_radius", block_radius), ("block_depth", block_depth)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: got {v!r}; expected a positive length, m")
    if block_radius <= 1.5 * pillars.radius:
        raise ValueError(f"block_radius: got {block_radius!r}; expected more than 1.5 "
                         f"R = {1.5 * pillars.radius!r} m")
    if not (isinstance(refinement, int) and 1 <= refinement <= 8):
        raise ValueError(f"refinement: got {refinement!r}; expected an integer in 1..8")
    if model not in MODELS:
        raise ValueError(f"model: got {model!r}; expected one of {MODELS}")
    if lateral not in LATERAL:
        raise ValueError(f"lateral: got {lateral!r}; expected one of {LATERAL}")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps: got {steps!r}; expected a positive integer")


def pillar_on_block(pillars, h_c, load, *, block_radius=None, block_depth=None,
                    refinement=2, model="linear", steps=10, lateral="free",
                    callback=None):
    """One pillar on a substrate block under a lateral load at the contact height.

    Parameters
    ----------
    pillars : fftpillar.pillars.Pillars
        Radius R, height h_p, shear modulus G (Pa) and Poisson's ratio (must be 0.5).
    h_c : float or sequence of float
        Height of contact, m; the load acts at the lever arm l = h_p - h_c/2 above the
        base.  A sequence solves the linear model for each h_c on one mesh with one
        factorisation (``model="linear"`` only); the result is then a tuple.
    load : float
        Lateral force F, N, along +x (a dead load perpendicular to the undeformed
        axis, a uniform traction over the cross-section at z = l).
    block_radius, block_depth : float, optional
        Size of the block, m (default 10 R each).
    refinement : int
        Mesh refinement s (cells of 0.5 R/s across the pillar); default 2.
    model : {"linear", "neo-hookean"}
        Small-strain elasticity, or the incompressible neo-Hookean solid with
        ``steps`` equal load steps (each solved by Newton's method, halved when it
        fails).
    steps : int
        Load steps of the neo-Hookean path (ignored for linear).
    lateral : {"free", "clamped"}
        The block's lateral face traction-free or clamped (its bottom is clamped).
    callback : callable, optional
        ``callback(load_fraction, newton_iterations)`` after each converged step.

    Returns
    -------
    FEResult, or a tuple of FEResult (one per h_c) for a sequence of h_c.
    """
    t0 = time.perf_counter()
    many = not isinstance(h_c, (int, float))
    hcs = tuple(float(h) for h in h_c) if many else (h_c,)
    R = pillars.radius
    block_radius = 10 * R if block_radius is None else block_radius
    block_depth = 10 * R if block_depth is None else block_depth
    for h in hcs:
        _check(pillars, h, load, block_radius, block_depth, refinement, model, steps,
               lateral)
    if many and model != "linear":
        raise ValueError(f"h_c: got a sequence with model={model!r}; expected one "
                         "h_c per call for the neo-Hookean path")
    G = pillars.shear_modulus
    levers = [(pillars.height - h / 2) / R for h in hcs]
    mesh = _build_mesh(refinement, pillars.height / R, levers, block_radius / R,
                       block_depth / R)
    prob = _Problem(mesh.mesh, [])
    fixed = _fixed_dofs(mesh.mesh, prob.nn, bottom=mesh.bottom, outer=mesh.outer,
                        lateral=lateral)
    prob = _Problem(mesh.mesh, fixed)
    base = prob.section(lambda x: np.isclose(x[2], 0.0, atol=1e-9)
                        & (np.hypot(x[0], x[1]) < 1.0))
    secs = [prob.section(lambda x, z=zl: np.isclose(x[2], z, atol=1e-9))
            for zl in levers]
    f_hat = load / (G * R**2) / 2            # the half model carries half the load
    loadvecs = []
    for w, _, _ in secs:
        v = np.zeros(prob.ndof)
        v[0:3 * prob.nn:3] = w / w.sum()     # unit total force along x on the section
        loadvecs.append(v)

    def measure(x, sec):
        ux, uz = x[0:3 * prob.nn:3], x[2:3 * prob.nn:3]
        w, _, _ = sec
        bw, bwx, bxx = base
        return (R * (w @ ux) / w.sum(), -R * (w @ uz) / w.sum(),
                -(bwx @ uz) / bxx, R * (bw @ ux) / bw.sum())

    results = []
    if model == "linear":
        K, _ = prob.assemble(np.zeros(prob.ndof), residual=False)
        X = prob.solve(K, f_hat * np.column_stack(loadvecs))
        states_list = [([np.zeros(prob.ndof), X[:, i]], [1], [0.0, load])
                       for i in range(len(hcs))]
    else:
        fr = np.linspace(0, 1, steps + 1)[1:]
        states, iters, done = _newton(
            prob, loadvecs[0], f_hat * fr,
            callback=None if callback is None else
            (lambda lam, it: callback(lam / f_hat, it)))
        states_list = [(states, iters, done / f_hat * load)]
    seconds = time.perf_counter() - t0
    for i, (states, iters, loads) in enumerate(states_list):
        m = np.array([measure(x, secs[i]) for x in states])
        results.append(FEResult(
            load=float(load), lever_arm=levers[i] * R, deflection=float(m[-1, 0]),
            shortening=float(m[-1, 1]), base_rotation=float(m[-1, 2]),
            base_translation=float(m[-1, 3]), loads=np.asarray(loads, float),
            deflections=m[:, 0], shortenings=m[:, 1], base_rotations=m[:, 2],
            base_translations=m[:, 3], newton_iterations=np.asarray(iters, int),
            model=model, lateral=lateral, block_radius=float(block_radius),
            block_depth=float(block_depth), refinement=refinement,
            mesh_size=0.5 * R / refinement, n_elements=mesh.n_elements,
            dofs=prob.ndof, seconds=seconds))
    return tuple(results) if many else results[0]


def uniaxial_bar(traction, *, refinement=1, model="linear", steps=4, length=3.0):
    """Closed-form check of the solver: a bare incompressible cylinder in uniaxial
    tension (dimensionless: radius 1, shear modulus 1, height ``length``).

    The base slides (u_z = 0 on z = 0) and the planes x = 0 and y = 0 are planes of
    symmetry (u_x = 0, u_y = 0 on them); a uniform axial dead traction ``traction``
    (nominal stress, in units of G) acts on the top.  The exact solution is
    homogeneous, which the isoparametric Q2 mesh represents exactly (a patch test):
    axial stretch 1 + T/3 and lateral stretch 1 - T/6 for the linear model
    (E = 3G), and lambda with lambda - lambda^-2 = T, lateral lambda^-1/2, for the
    neo-Hookean model.

    Returns
    -------
    axial, lateral : ndarray
        The axial stretch (1 + mean u_z / length on the top) and the lateral stretch
        (1 + u_x/x at the nodes on r = 1, y = 0, their mean and largest deviation
        from it, shape (2,)), at the final traction.
    """
    if model not in MODELS:
        raise ValueError(f"model: got {model!r}; expected one of {MODELS}")
    if not (isinstance(refinement, int) and 1 <= refinement <= 8):
        raise ValueError(f"refinement: got {refinement!r}; expected an integer in 1..8")
    mesh = _build_mesh(refinement, float(length), [], 1.0, 0.0)
    skfem = _skfem()
    x = skfem.Basis(mesh.mesh, skfem.ElementHex2(), intorder=1).doflocs
    fixed = np.concatenate([3 * np.flatnonzero(np.abs(x[0]) < 1e-10),
                            3 * np.flatnonzero(np.abs(x[1]) < 1e-10) + 1,
                            3 * np.flatnonzero(np.abs(x[2]) < 1e-10) + 2])
    prob = _Problem(mesh.mesh, np.unique(fixed))
    w, _, _ = prob.section(lambda y: np.isclose(y[2], length, atol=1e-9))
    v = np.zeros(prob.ndof)
    v[2:3 * prob.nn:3] = w
    if model == "linear":
        K, _ = prob.assemble(np.zeros(prob.ndof), residual=False)
        sol = prob.solve(K, traction * v)[:, 0]
    else:
        states, _, _ = _newton(prob, v, traction * np.linspace(0, 1, steps + 1)[1:])
        sol = states[-1]
    ux, uz = sol[0:3 * prob.nn:3], sol[2:3 * prob.nn:3]
    axial = 1 + (w @ uz) / w.sum() / length
    rim = (np.abs(np.hypot(x[0], x[1]) - 1) < 1e-9) & (np.abs(x[1]) < 1e-10)
    lat = 1 + ux[rim] / x[0, rim]
    return float(axial), np.array([lat.mean(), np.abs(lat - lat.mean()).max()])
