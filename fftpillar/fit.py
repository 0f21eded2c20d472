"""Fitting the quartic pair law to single-pillar-pair shear data.

The paper's empirical law (Kaur et al., Langmuir 2026) is a quartic through the
origin fitted, per height of contact h_c, to mm-scale shear tests of one pillar
pair:

    P(delta) = p1 delta^4 + p2 delta^3 + p3 delta^2 + p4 delta        (N, delta in mm)

:func:`fit_quartic` does that fit (weighted linear least squares, one fit per
distinct h_c) and returns a :class:`QuarticFit` whose ``table`` (rows
``[h_c_mm, p1, p2, p3, p4]``) is what :class:`fftpillar.laws.QuarticLaw` and the
run file's ``[contact] table`` take.  :func:`read_pair_data` reads the measured
points from a CSV file with the header columns ``h_c_mm, delta_mm, force_N``
(extra columns are ignored; ``normal_force_N``, when present, is returned too).
With ``normal_N`` (the measured normal force of the same points) the normal force
is fitted with the same quartic form, ``N(delta) = q1 delta^4 + ... + q4 delta``,
without any sign constraint (N may be negative); the result's ``normal_table``
(rows ``[h_c_mm, q1, q2, q3, q4]``) is ``QuarticLaw(normal_table=...)``, which then
uses the measured N instead of the normal-force balance.

Numerics: for each h_c the design matrix has columns ``(delta/s)^4 ... delta/s``
with ``s = max |delta|`` of that h_c (a scaled Vandermonde, condition number
O(10^2) instead of O(s^4) times that), solved with :func:`numpy.linalg.lstsq`;
the coefficients are scaled back, ``p_k = b_k / s^(5-k)``.  Standard errors come
from the usual covariance ``sigma^2 (A^T W A)^-1`` with ``sigma^2 = RSS / (n - 4)``
(the residual variance; with weights the reduced chi-square).  ``r_squared`` is
``1 - RSS / TSS`` with the *centred* total sum of squares (the conservative
choice for a fit without intercept).

Units: the fit is done at the data's own (mm, N) scale; nothing is rescaled by
alpha here.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _inputs, laws

__all__ = ["QuarticFit", "FitWarning", "fit_quartic", "read_pair_data", "law_toml",
           "REQUIRED_COLUMNS", "MIN_POINTS"]

#: Header columns a pair-data CSV must have.
REQUIRED_COLUMNS = ("h_c_mm", "delta_mm", "force_N")
#: Optional column fitted the same way when present.
NORMAL_COLUMN = "normal_force_N"
#: Fewest points per h_c: four coefficients and at least one degree of freedom
#: for the residual variance.
MIN_POINTS = 5


class FitWarning(UserWarning):
    """A fitted quartic that is negative, or whose first lobe ends, inside the data."""


@dataclass(frozen=True, eq=False)
class QuarticFit:
    """Result of :func:`fit_quartic` (K distinct heights of contact).

    Attributes
    ----------
    table : ndarray, shape (K, 5)
        Rows ``[h_c_mm, p1, p2, p3, p4]``, h_c ascending (mm; N/mm^4 ... N/mm),
        ready for ``QuarticLaw(table=...)``.
    stderr : ndarray, shape (K, 4)
        Standard errors of p1..p4 (same units).
    n_points : ndarray of int, shape (K,)
        Points per h_c.
    rms : ndarray, shape (K,)
        Root-mean-square residual per h_c, N (weighted: sqrt(sum w r^2 / sum w)).
    r_squared : ndarray, shape (K,)
        Coefficient of determination per h_c (centred total sum of squares).
    lobes : ndarray, shape (K, 2)
        (start, end) of the first positive lobe of each fitted P, mm (end may be
        inf), from :mod:`fftpillar.laws`' lobe rule.
    delta_max : ndarray, shape (K,)
        Largest measured delta per h_c, mm.
    residuals : tuple of ndarray
        Per h_c, the residuals ``force - P(delta)`` of its points (input order), N.
    warnings : tuple of str
        The :class:`FitWarning` messages issued.
    normal : QuarticFit or None
        The fit of the normal force (``normal_N``), same form and h_c levels, no
        warnings (N may be negative); None without ``normal_N``.
    """

    table: np.ndarray
    stderr: np.ndarray
    n_points: np.ndarray
    rms: np.ndarray
    r_squared: np.ndarray
    lobes: np.ndarray
    delta_max: np.ndarray
    residuals: tuple
    warnings: tuple
    normal: "QuarticFit | None" = None

    @property
    def normal_table(self):
        """Rows ``[h_c_mm, q1, q2, q3, q4]`` of the fitted normal force, shape (K, 5)
        like :attr:`table` (N, mm), or None without ``normal_N``."""
        return None if self.normal is None else self.normal.table

    @property
    def h_c_mm(self) -> np.ndarray:
        """The fitted heights of contact, mm, shape (K,)."""
        return self.table[:, 0].copy()

    def evaluate(self, row: int, delta_mm) -> np.ndarray:
        """Fitted P of table row ``row`` at ``delta_mm`` (mm), N."""
        p1, p2, p3, p4 = self.table[row, 1:]
        d = np.asarray(delta_mm, dtype=float)
        return (((p1 * d + p2) * d + p3) * d + p4) * d

    def to_dict(self) -> dict:
        """Plain-Python content (for ``fit.json``); inf lobe ends become None."""
        rows = []
        for k in range(self.table.shape[0]):
            lo, hi = self.lobes[k]
            rows.append({
                "h_c_mm": float(self.table[k, 0]),
                "coefficients": [float(x) for x in self.table[k, 1:]],
                "stderr": [float(x) for x in self.stderr[k]],
                "n_points": int(self.n_points[k]),
                "rms_residual_N": float(self.rms[k]),
                "r_squared": float(self.r_squared[k]),
                "lobe_mm": [float(lo), None if math.isinf(hi) else float(hi)],
                "delta_max_mm": float(self.delta_max[k]),
            })
        return {"law": "P(delta) = p1 delta^4 + p2 delta^3 + p3 delta^2 + p4 delta",
                "units": {"h_c_mm": "mm", "delta": "mm", "P": "N",
                          "coefficients": ["N/mm^4", "N/mm^3", "N/mm^2", "N/mm"]},
                "fits": rows, "warnings": list(self.warnings)}


def _column(name, value, n=None):
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name}: got shape {arr.shape}; expected a 1-D array")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name}: got {arr.shape[0]} values; expected {n}, one per "
                         "point like h_c_mm")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}: point {int(bad[0])} is {float(arr[bad[0]])!r}; expected "
                         "finite numbers")
    return arr


def fit_quartic(h_c_mm, delta_mm, force_N, *, weights=None, normal_N=None) -> QuarticFit:
    """Least-squares quartic through the origin, one fit per height of contact.

    Parameters
    ----------
    h_c_mm : array_like, shape (n,)
        Height of contact of each measured point, mm (> 0).  Points with equal
        values form one fit.
    delta_mm : array_like, shape (n,)
        Shear displacement of each point, mm.
    force_N : array_like, shape (n,)
        Measured shear force, N.
    weights : array_like, shape (n,), optional
        Non-negative weights w of the squared residuals (e.g. 1 / variance);
        default 1.
    normal_N : array_like, shape (n,), optional
        Measured normal force of each point, N (positive pushes the arrays apart);
        fitted with the same quartic form and weights, per h_c, into
        ``.normal`` / ``.normal_table``.

    Returns
    -------
    QuarticFit

    Raises
    ------
    ValueError
        Arrays of unequal length, non-finite values (naming the point), a
        non-positive h_c, fewer than :data:`MIN_POINTS` points (or fewer than 4
        distinct delta values) for some h_c, or negative weights.

    Warns
    -----
    FitWarning
        Where a fitted P is negative inside the measured range (0, delta_max], and
        where its first positive lobe ends before the largest measured delta (the
        law uses P on its first lobe only).
    """
    h = _column("h_c_mm", h_c_mm)
    n = h.shape[0]
    d = _column("delta_mm", delta_mm, n)
    f = _column("force_N", force_N, n)
    w = np.ones(n) if weights is None else _column("weights", weights, n)
    fitted = _fit_levels(h, d, f, w, shape=True)
    normal = None
    if normal_N is not None:
        normal = _fit_levels(h, d, _column("normal_N", normal_N, n), w, shape=False)
    for msg in fitted.warnings:
        warnings.warn(msg, FitWarning, stacklevel=2)
    return dataclasses.replace(fitted, normal=normal)


def _fit_levels(h, d, f, w, *, shape: bool) -> QuarticFit:
    """One quartic per distinct h_c; ``shape``: collect the FitWarning messages."""
    n = h.shape[0]
    if np.any(w < 0):
        k = int(np.flatnonzero(w < 0)[0])
        raise ValueError(f"weights: point {k} is {float(w[k])!r}; expected weights >= 0")
    if n == 0:
        raise ValueError("h_c_mm: got no points; expected at least "
                         f"{MIN_POINTS} per height of contact")
    if np.any(h <= 0):
        k = int(np.flatnonzero(h <= 0)[0])
        raise ValueError(f"h_c_mm: point {k} is {float(h[k])!r}; expected a positive height "
                         "of contact (mm)")
    levels = np.unique(h)
    rows, errs, counts, rms, r2, lobes, dmax, resid, notes = ([] for _ in range(9))
    for hc in levels:
        sel = h == hc
        coef, se, r, rs = _fit_one(hc, d[sel], f[sel], w[sel])
        rows.append([hc, *coef])
        errs.append(se)
        counts.append(int(sel.sum()))
        ws = w[sel]
        rms.append(float(np.sqrt(np.sum(ws * r * r) / np.sum(ws))))
        r2.append(rs)
        lobe = laws.first_lobe(coef)
        lobes.append(lobe)
        top = float(np.max(np.abs(d[sel])))
        dmax.append(top)
        resid.append(r)
        if shape:
            notes += _check_shape(hc, coef, lobe, top)
    table = np.array(rows, dtype=float)
    return QuarticFit(table=table, stderr=np.array(errs), n_points=np.array(counts),
                      rms=np.array(rms), r_squared=np.array(r2),
                      lobes=np.array(lobes, dtype=float), delta_max=np.array(dmax),
                      residuals=tuple(resid), warnings=tuple(notes))


def _fit_one(hc, d, f, w):
    """Coefficients, standard errors, residuals and R^2 of one h_c."""
    n = d.shape[0]
    if n < MIN_POINTS:
        raise ValueError(f"h_c_mm = {float(hc)!r}: got {n} points; expected at least "
                         f"{MIN_POINTS} (4 coefficients and a residual)")
    used = np.unique(d[(w > 0) & (d != 0)])
    if used.size < 4:
        raise ValueError(f"h_c_mm = {float(hc)!r}: got {used.size} distinct non-zero delta "
                         "values with positive weight; expected at least 4 to determine "
                         "p1..p4")
    s = float(np.max(np.abs(d)))
    x = d / s
    powers = np.array([4, 3, 2, 1])
    A = x[:, None] ** powers[None, :]
    sw = np.sqrt(w)
    b, *_ = np.linalg.lstsq(A * sw[:, None], f * sw, rcond=None)
    coef = b / s ** powers
    r = f - A @ b
    rss = float(np.sum(w * r * r))
    dof = int(np.count_nonzero(w > 0)) - 4
    sigma2 = rss / dof if dof > 0 else math.nan
    # covariance of b from the SVD of the weighted design (well conditioned)
    _, sv, vt = np.linalg.svd(A * sw[:, None], full_matrices=False)
    cov_b = (vt.T / sv**2) @ vt * sigma2
    se = np.sqrt(np.maximum(np.diag(cov_b), 0.0)) / s ** powers
    fbar = float(np.sum(w * f) / np.sum(w))
    tss = float(np.sum(w * (f - fbar) ** 2))
    r2 = 1.0 - rss / tss if tss > 0 else (1.0 if rss == 0 else -math.inf)
    return coef, se, r, r2


def _check_shape(hc, coef, lobe, top) -> list:
    """FitWarning messages for one fitted P over the measured range (0, top] mm."""
    notes = []
    grid = np.linspace(0.0, top, 2001)[1:]
    p = (((coef[0] * grid + coef[1]) * grid + coef[2]) * grid + coef[3]) * grid
    if np.any(p < 0):
        first = float(grid[np.argmax(p < 0)])
        notes.append(f"h_c_mm = {hc:g}: the fitted P is negative inside the measured "
                     f"range, from delta = {first:.4g} mm (data up to {top:.4g} mm); the "
                     "law clips it to 0 there")
    if lobe[1] < top:
        notes.append(f"h_c_mm = {hc:g}: the first positive lobe of the fitted P ends at "
                     f"delta = {lobe[1]:.4g} mm, before the data do ({top:.4g} mm); the "
                     "law sets P = 0 past it")
    return notes


def read_pair_data(path) -> dict:
    """Read single-pair shear data from a CSV file.

    Parameters
    ----------
    path : str or Path
        CSV with a header row holding at least the columns ``h_c_mm``,
        ``delta_mm``, ``force_N`` (any order; extra columns ignored, ``#``
        comment lines and blank lines skipped).

    Returns
    -------
    dict
        ``h_c_mm``, ``delta_mm``, ``force_N`` arrays (n,), and ``normal_force_N``
        when that column is present (else None).

    Raises
    ------
    ValueError
        One line naming the file and the column or line: unreadable file, missing
        column, a value that is not a finite number, a non-positive h_c, fewer
        than :data:`MIN_POINTS` points for some h_c.
    """
    path = Path(path)
    try:
        text = _inputs.read_text(path)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    lines = [(k, line) for k, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: empty; expected a header with columns "
                         f"{', '.join(REQUIRED_COLUMNS)}")
    reader = csv.reader([line for _, line in lines])
    header = [c.strip() for c in next(reader)]
    for name in REQUIRED_COLUMNS:
        if name not in header:
            raise ValueError(f"{path}: column {name!r} missing; expected header columns "
                             f"{', '.join(REQUIRED_COLUMNS)} (found {', '.join(header)})")
    wanted = list(REQUIRED_COLUMNS) + ([NORMAL_COLUMN] if NORMAL_COLUMN in header else [])
    cols = {name: [] for name in wanted}
    for (lineno, _), row in zip(lines[1:], reader):
        if len(row) != len(header):
            raise ValueError(f"{path} line {lineno}: got {len(row)} fields; expected "
                             f"{len(header)} like the header")
        for name in wanted:
            raw = row[header.index(name)].strip()
            try:
                v = float(raw)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"{path} line {lineno}: column {name} is {raw!r}; "
                                 "expected a finite number")
            if name == "h_c_mm" and v <= 0:
                raise ValueError(f"{path} line {lineno}: column h_c_mm is {raw!r}; "
                                 "expected a positive height of contact (mm)")
            cols[name].append(v)
    out = {name: np.array(cols[name], dtype=float) for name in wanted}
    levels, counts = np.unique(out["h_c_mm"], return_counts=True)
    for hc, c in zip(levels, counts):
        if c < MIN_POINTS:
            raise ValueError(f"{path}: column h_c_mm = {hc:g} has {c} points; expected "
                             f"at least {MIN_POINTS} per height of contact")
    out.setdefault(NORMAL_COLUMN, None)
    return out


def law_toml(fit: QuarticFit, *, alpha: float = 300.0, h_c: float | None = None,
             source: str = "") -> str:
    """A ``[contact]`` table (TOML text) with the fitted quartic table (and the
    fitted ``normal_table`` when the fit has one).

    Paste it into a run file (replacing its ``[contact]`` table); the table rows
    are also what ``table = "law.csv"`` reads from a CSV file.

    Parameters
    ----------
    fit : QuarticFit
    alpha : float, optional
        Scale factor fit scale / simulation scale written into the table
        (the paper's 300).
    h_c : float, optional
        Simulation-scale h_c to write, m; default the middle tabulated row
        (``h_c_mm * 1e-3 / alpha``).  It must lie in the table's range.
    source : str, optional
        Named in a comment (the data file).
    """
    table = fit.table
    if h_c is None:
        h_c = float(table[(table.shape[0] - 1) // 2, 0]) * 1e-3 / alpha
    lines = ["# Quartic pair law fitted by fftpillar fit-law"
             + (f" from {source}" if source else "") + ".",
             "# Rows [h_c_mm, p1, p2, p3, p4]: P(delta) = p1 d^4 + p2 d^3 + p3 d^2 + p4 d",
             "# (N, delta in mm), one least-squares fit through the origin per h_c.",
             f"# h_c (m, simulation scale) must lie in "
             f"[{float(table[0, 0]) * 1e-3 / alpha!r}, "
             f"{float(table[-1, 0]) * 1e-3 / alpha!r}] with alpha = {float(alpha)!r}.",
             "[contact]", 'law = "quartic"', f"h_c = {float(h_c)!r}",
             f"alpha = {float(alpha)!r}",
             "table = ["]
    for row in table:
        lines.append("    [" + ", ".join(repr(float(x)) for x in row) + "],")
    lines.append("]")
    if fit.normal_table is not None:
        lines.append("# Fitted normal force, rows [h_c_mm, q1, q2, q3, q4]: N(delta) = "
                     "q1 d^4 + ... + q4 d (N, delta in mm).")
        lines.append("normal_table = [")
        for row in fit.normal_table:
            lines.append("    [" + ", ".join(repr(float(x)) for x in row) + "],")
        lines.append("]")
    return "\n".join(lines) + "\n"
