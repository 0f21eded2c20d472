"""The lattice-stencil pair search that fftpillar.contact.find_pairs ran before the
compiled cell list (fftpillar 0.x, up to the second speed pass): the reference
implementation the cell-list search is tested against, pair for pair and bit for
bit (tests/test_search.py).  Kept verbatim apart from the imports.
"""

import math

import numpy as np

# Candidate bottom sites are generated for this many top pillars at a time, so the
# working arrays stay near (chunk x stencil) <= _CANDIDATES_PER_CHUNK entries.
_CANDIDATES_PER_CHUNK = 1 << 22


def stencil_pairs(x_top, x_bot, bottom, cutoff, *, max_spread=None):
    """(i, j, rel) of the pairs closer than ``cutoff``: the previous find_pairs.

    For each top pillar at x, the lattice points within ``cutoff + D`` of ``x - s``
    (s the mean bottom displacement, D the largest deviation from it), mapped to
    sites with ``bottom.site_index``; kept when ``np.hypot`` of the minimum image
    is at most ``cutoff``; sorted by (i, j), repeats (images) dropped.
    """
    ref = np.asarray(bottom.positions, dtype=float)
    x_top = np.asarray(x_top, dtype=float)
    x_bot = np.asarray(x_bot, dtype=float)
    a = float(bottom.spacing)
    n_top, n_bot = x_top.shape[0], x_bot.shape[0]
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 2)))
    if n_top == 0 or n_bot == 0:
        return empty

    disp = np.asarray(bottom.minimum_image(x_bot - ref), dtype=float)
    shift = disp.mean(axis=0)
    disp -= shift
    spread = float(np.max(np.hypot(disp[:, 0], disp[:, 1])))
    if not math.isfinite(spread) or (max_spread is not None and spread > max_spread):
        raise OverflowError("pair search: spread beyond max_spread")
    reach = (cutoff + spread) / a
    reach = reach * (1 + 1e-12) + 1e-9  # margin against rounding in to_lattice
    w = int(math.ceil(reach))
    o1, o2 = np.meshgrid(np.arange(-w, w + 2), np.arange(-w, w + 2), indexing="ij")
    offsets = np.stack([o1.ravel(), o2.ravel()], axis=1)
    gap = np.maximum(0, np.maximum(-offsets, offsets - 1))
    offsets = offsets[np.hypot(gap[:, 0], gap[:, 1]) <= reach].astype(np.int64)

    chunk = max(1, _CANDIDATES_PER_CHUNK // len(offsets))
    keys, rels = [], []
    for start in range(0, n_top, chunk):
        xt = x_top[start:start + chunk]
        base = np.floor(np.asarray(bottom.to_lattice(xt - shift))).astype(np.int64)
        m = base[:, None, :] + offsets[None, :, :]
        jj = np.asarray(bottom.site_index(m), dtype=np.int64)
        ii, kk = np.nonzero(jj >= 0)
        jj = jj[ii, kk]
        r = np.asarray(bottom.minimum_image(xt[ii] - x_bot[jj]), dtype=float)
        keep = np.hypot(r[:, 0], r[:, 1]) <= cutoff
        keys.append((ii[keep] + start) * np.int64(n_bot) + jj[keep])
        rels.append(r[keep])
    keys = np.concatenate(keys)
    rels = np.concatenate(rels)
    keys, first = np.unique(keys, return_index=True)
    return keys // n_bot, keys % n_bot, rels[first]
