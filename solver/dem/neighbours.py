"""Verlet neighbour list from linked cells (Allen & Tildesley 1987, §5.3), O(N).

Candidate pairs ``(i, j > i)`` with centre distance below ``r_i + r_j + skin`` (minimum image on
periodic axes) are stored in CSR form (``row_ptr``, ``nbr``, rows sorted by j), with a reverse index
(``rev_ptr``, ``rev_pair``: for each particle j the pairs where it is the second member, in increasing
pair order) so that each particle can gather its forces without write races. The list is rebuilt when
some particle has moved more than ``skin/2`` since the last build; that guarantees no contact is
missed. The tangential history of pairs present in both lists is carried over.

The build is serial: it runs only when the list is rebuilt (not every DEM step), and as a ``prange``
kernel with the scan inlined into both passes and NumPy's sort on each row it took 9.6 s of cold
compile, the longest of the particle side (the warmup's critical path, solver/warmup.py); serial, the
scan compiled once and rows ordered by an insertion sort (a row holds the few neighbours of one
sphere), it compiles in a fraction of that and gives the same lists.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def cell_grid(lo: np.ndarray, hi: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Number of cells per axis (cell edge >= cutoff) and the cell edge lengths."""
    length = np.asarray(hi, float) - np.asarray(lo, float)
    ncell = np.maximum(np.floor(length / cutoff).astype(np.int64), 1)
    return ncell, length / ncell


@njit(cache=True)
def _cell_of(x, lo, cell_len, ncell):
    c = np.empty(3, np.int64)
    for k in range(3):
        ck = int(math.floor((x[k] - lo[k]) / cell_len[k]))
        if ck < 0:  # outside an open (wall-less, non-periodic) side: clamp, neighbourhood stays valid
            ck = 0
        elif ck >= ncell[k]:
            ck = ncell[k] - 1
        c[k] = ck
    return (c[0] * ncell[1] + c[1]) * ncell[2] + c[2], c


@njit(cache=True)
def _bin(x, lo, cell_len, ncell):
    n = x.shape[0]
    nc = ncell[0] * ncell[1] * ncell[2]
    cell = np.empty(n, np.int64)
    start = np.zeros(nc + 1, np.int64)
    for i in range(n):
        cell[i] = _cell_of(x[i], lo, cell_len, ncell)[0]
        start[cell[i] + 1] += 1
    for c in range(nc):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, np.int64)
    for i in range(n):  # particles of a cell in increasing index
        members[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return start, members


@njit(cache=True, inline="always")
def _axis_cells(c, n, periodic, out):
    """Neighbour cell indices along one axis (no duplicates); returns their count."""
    if periodic and n >= 3:
        out[0] = (c - 1) % n
        out[1] = c
        out[2] = (c + 1) % n
        return 3
    if periodic:
        for k in range(n):
            out[k] = k
        return n
    m = 0
    for k in range(max(c - 1, 0), min(c + 1, n - 1) + 1):
        out[m] = k
        m += 1
    return m


@njit(cache=True)
def _scan(i, x, radius, skin, lo, cell_len, ncell, start, members, box_len, periodic, out, off, write):
    """Count the candidate neighbours j > i of sphere i; with ``write`` also store them at
    ``out[off:]``. (``out`` is the whole list and ``write`` a variable, not a slice and a literal:
    either would compile the scan once more, for another type.)"""
    ci = _cell_of(x[i], lo, cell_len, ncell)[1]
    ax = np.empty(3, np.int64)
    ay = np.empty(3, np.int64)
    az = np.empty(3, np.int64)
    na = _axis_cells(ci[0], ncell[0], periodic[0], ax)
    nb = _axis_cells(ci[1], ncell[1], periodic[1], ay)
    nc = _axis_cells(ci[2], ncell[2], periodic[2], az)
    count = 0
    for a in range(na):
        for b in range(nb):
            for c in range(nc):
                cell = (ax[a] * ncell[1] + ay[b]) * ncell[2] + az[c]
                for q in range(start[cell], start[cell + 1]):
                    j = members[q]
                    if j <= i:
                        continue
                    d2 = 0.0
                    for k in range(3):
                        d = x[j, k] - x[i, k]
                        if periodic[k]:
                            d -= box_len[k] * math.floor(d / box_len[k] + 0.5)
                        d2 += d * d
                    rc = radius[i] + radius[j] + skin
                    if d2 < rc * rc:
                        if write:
                            out[off + count] = j
                        count += 1
    return count


@njit(cache=True)
def _sort_row(nbr, lo, hi):
    """Insertion sort of ``nbr[lo:hi]`` in place (a row: the few candidate neighbours of one sphere)."""
    for p in range(lo + 1, hi):
        v = nbr[p]
        q = p - 1
        while q >= lo and nbr[q] > v:
            nbr[q + 1] = nbr[q]
            q -= 1
        nbr[q + 1] = v


@njit(cache=True)
def build_pairs(x, radius, skin, lo, cell_len, ncell, box_len, periodic):
    """Return ``row_ptr, nbr, rev_ptr, rev_pair`` for the current positions."""
    n = x.shape[0]
    start, members = _bin(x, lo, cell_len, ncell)
    counts = np.zeros(n, np.int64)
    dummy = np.empty(0, np.int64)
    zero = np.int64(0)
    count_only, store = n < 0, n >= 0  # False, True as variables (see _scan)
    for i in range(n):
        counts[i] = _scan(i, x, radius, skin, lo, cell_len, ncell, start, members, box_len, periodic, dummy,
                          zero, count_only)
    row_ptr = np.zeros(n + 1, np.int64)
    for i in range(n):
        row_ptr[i + 1] = row_ptr[i] + counts[i]
    nbr = np.empty(row_ptr[n], np.int64)
    for i in range(n):
        _scan(i, x, radius, skin, lo, cell_len, ncell, start, members, box_len, periodic, nbr, row_ptr[i],
              store)
        _sort_row(nbr, row_ptr[i], row_ptr[i + 1])
    rev_ptr = np.zeros(n + 1, np.int64)
    for p in range(nbr.shape[0]):
        rev_ptr[nbr[p] + 1] += 1
    for i in range(n):
        rev_ptr[i + 1] += rev_ptr[i]
    fill = rev_ptr[:-1].copy()
    rev_pair = np.empty(nbr.shape[0], np.int64)
    for p in range(nbr.shape[0]):
        j = nbr[p]
        rev_pair[fill[j]] = p
        fill[j] += 1
    return row_ptr, nbr, rev_ptr, rev_pair


@njit(cache=True)
def carry_history(old_ptr, old_nbr, old_hist, new_ptr, new_nbr, new_hist):
    """Copy the tangential history of pairs present in the old list into the new one (rows sorted)."""
    n = new_ptr.shape[0] - 1
    for i in range(n):
        q = old_ptr[i]
        qend = old_ptr[i + 1]
        for p in range(new_ptr[i], new_ptr[i + 1]):
            j = new_nbr[p]
            while q < qend and old_nbr[q] < j:
                q += 1
            if q < qend and old_nbr[q] == j:
                for k in range(old_hist.shape[1]):
                    new_hist[p, k] = old_hist[q, k]
            else:
                for k in range(old_hist.shape[1]):
                    new_hist[p, k] = 0.0
