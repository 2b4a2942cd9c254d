"""Neighbour search: cell list + Verlet skin, deterministic, with history-preserving merge.

A pair (i < j) is a *candidate* when its surface gap is below
``skin + gap_tolerance``; candidates are the rows of the contact arrays (those
not touching carry no force). The list stays valid while no ball has moved
more than ``skin / 2`` since the build (then no pair can have closed a gap of
``skin``), which :func:`dem.integrate.move_ball` checks every step.
A rebuild keeps the state of rows that exist before and after (merge by pair
key ``i * n + j``) and keeps intact bonds and smooth joints at any distance.

The search bins balls into square cells of side >= the largest possible
interaction distance (``2 R_max + skin + gap``) and visits the 3 x 3 block of
cells around each ball: O(N) for packings of bounded size ratio. Output is
sorted by (i, j) independently of the binning, so the rebuild is
deterministic.

References
----------
Allen, M.P. & Tildesley, D.J. (1987). Computer Simulation of Liquids. Oxford,
section 5.3 (Verlet lists and cell-linked lists).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .laws.registry import is_persistent
from .state import Contacts, Neighbours, State, WallContacts
from .laws.wall import wall_distance


@njit(cache=True)
def _cell_bins(position, cell_size, nx, ny, x0, y0):
    n = position.shape[0]
    cell = np.empty(n, dtype=np.int64)
    for b in range(n):
        cx = int((position[b, 0] - x0) / cell_size)
        cy = int((position[b, 1] - y0) / cell_size)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
        cell[b] = cy * nx + cx
    return cell


@njit(cache=True)
def _candidate_pairs(position, radius, extra, cell_size, nx, ny, x0, y0):
    n = position.shape[0]
    cell = _cell_bins(position, cell_size, nx, ny, x0, y0)
    ncell = nx * ny
    start = np.zeros(ncell + 1, dtype=np.int64)
    for b in range(n):
        start[cell[b] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, dtype=np.int64)
    for b in range(n):  # balls in increasing index within each cell
        members[fill[cell[b]]] = b
        fill[cell[b]] += 1
    counts = np.zeros(n + 1, dtype=np.int64)
    scratch = np.empty(n, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for b in range(n):
                counts[b + 1] += counts[b]
            pair_i = np.empty(counts[n], dtype=np.int32)
            pair_j = np.empty(counts[n], dtype=np.int32)
        for a in range(n):
            ca = cell[a]
            cx = ca % nx
            cy = ca // nx
            found = 0
            for oy in range(-1, 2):
                yy = cy + oy
                if yy < 0 or yy >= ny:
                    continue
                for ox in range(-1, 2):
                    xx = cx + ox
                    if xx < 0 or xx >= nx:
                        continue
                    c = yy * nx + xx
                    for p in range(start[c], start[c + 1]):
                        b = members[p]
                        if b <= a:
                            continue
                        dx = position[b, 0] - position[a, 0]
                        dy = position[b, 1] - position[a, 1]
                        reach = radius[a] + radius[b] + extra
                        if dx * dx + dy * dy < reach * reach:
                            scratch[found] = b
                            found += 1
            if sweep == 0:
                counts[a + 1] = found
            else:
                # insertion sort of the (few) partners -> rows sorted by (i, j)
                for u in range(1, found):
                    value = scratch[u]
                    v = u - 1
                    while v >= 0 and scratch[v] > value:
                        scratch[v + 1] = scratch[v]
                        v -= 1
                    scratch[v + 1] = value
                base = counts[a]
                for u in range(found):
                    pair_i[base + u] = a
                    pair_j[base + u] = scratch[u]
    return pair_i, pair_j


def candidate_pairs(position: np.ndarray, radius: np.ndarray, extra: float):
    """All pairs i < j with centre distance < R_i + R_j + extra, sorted by (i, j).

    Parameters
    ----------
    position : (n, 2) float64
    radius : (n,) float64
    extra : float
        Gap allowance (m), ``skin + gap_tolerance``.

    Returns
    -------
    i, j : int32 arrays
    """
    n = position.shape[0]
    if n < 2:
        return np.zeros(0, np.int32), np.zeros(0, np.int32)
    cell_size = 2.0 * float(radius.max()) + float(extra)
    lo = position.min(axis=0)
    hi = position.max(axis=0)
    span = np.maximum(hi - lo, cell_size)
    # cap the number of cells at ~4 per ball so sparse clouds do not allocate huge grids
    while (span[0] / cell_size + 1) * (span[1] / cell_size + 1) > 4 * n + 16:
        cell_size *= 1.5
    nx = int(span[0] / cell_size) + 1
    ny = int(span[1] / cell_size) + 1
    return _candidate_pairs(np.ascontiguousarray(position), radius, float(extra), cell_size, nx, ny,
                            float(lo[0]), float(lo[1]))


def brute_force_pairs(position: np.ndarray, radius: np.ndarray, extra: float):
    """O(n²) reference for :func:`candidate_pairs` (tests)."""
    d = np.hypot(position[:, None, 0] - position[None, :, 0], position[:, None, 1] - position[None, :, 1])
    reach = radius[:, None] + radius[None, :] + extra
    i, j = np.nonzero(np.triu(d < reach, k=1))
    return i.astype(np.int32), j.astype(np.int32)


@njit(cache=True)
def _wall_candidates(position, radius, p0, p1, extra):
    n = position.shape[0]
    nw = p0.shape[0]
    count = 0
    for sweep in range(2):
        if sweep == 1:
            ball = np.empty(count, dtype=np.int32)
            wall = np.empty(count, dtype=np.int32)
            count = 0
        for b in range(n):
            for w in range(nw):
                d = wall_distance(position[b, 0], position[b, 1], p0[w, 0], p0[w, 1], p1[w, 0], p1[w, 1])
                if d < radius[b] + extra:
                    if sweep == 1:
                        ball[count] = b
                        wall[count] = w
                    count += 1
    return ball, wall


def _merge_rows(old, new, found, position_in_old):
    """Copy the state of surviving rows from ``old`` into ``new`` (all fields but the keys)."""
    for name in old.SPEC:
        if name in ("i", "j", "ball", "wall"):
            continue
        getattr(new, name)[found] = getattr(old, name)[position_in_old[found]]


def build_csr(state: State) -> None:
    """Recompute the CSR offsets of ``state.neighbours`` from the contact lists."""
    n = len(state.balls)
    contacts = state.contacts
    wall_contacts = state.wall_contacts
    nb = state.neighbours
    edges = np.arange(n + 1)
    nb.i_start = np.searchsorted(contacts.i, edges).astype(np.int64)
    order = np.argsort(contacts.j, kind="stable").astype(np.int64)
    nb.j_list = order
    nb.j_start = np.searchsorted(contacts.j[order], edges).astype(np.int64)
    nb.wc_start = np.searchsorted(wall_contacts.ball, edges).astype(np.int64)


def rebuild(state: State, extra_pairs: np.ndarray | None = None) -> None:
    """Rebuild the Verlet candidate lists of ``state`` in place, keeping contact history.

    Parameters
    ----------
    state : State
    extra_pairs : (m, 2) int array, optional
        Pairs that must be present as rows whatever their distance (bond installation).
    """
    balls = state.balls
    params = state.params
    n = len(balls)
    extra = params.skin + params.gap_tolerance
    cand_i, cand_j = candidate_pairs(balls.position, balls.radius, extra)
    old = state.contacts
    old_keys = old.keys(n)
    keys = cand_i.astype(np.int64) * n + cand_j
    keep = is_persistent(old)
    pieces = [keys, old_keys[keep]]
    if extra_pairs is not None and len(extra_pairs):
        pairs = np.sort(np.asarray(extra_pairs, dtype=np.int64), axis=1)
        pieces.append(pairs[:, 0] * n + pairs[:, 1])
    keys = _sorted_union(pieces)
    new = Contacts.empty(len(keys))
    new.i[:] = keys // n
    new.j[:] = keys % n
    position_in_old = np.searchsorted(old_keys, keys)
    position_in_old = np.minimum(position_in_old, max(len(old_keys) - 1, 0))
    found = (len(old_keys) > 0) & (old_keys[position_in_old] == keys) if len(old_keys) else np.zeros(len(keys), bool)
    _merge_rows(old, new, found, position_in_old)
    fresh = ~found
    bi = new.i[fresh]
    bj = new.j[fresh]
    new.kn[fresh] = _series(balls.kn[bi], balls.kn[bj])
    new.ks[fresh] = _series(balls.ks[bi], balls.ks[bj])
    new.friction[fresh] = np.minimum(balls.friction[bi], balls.friction[bj])
    new.normal_mode[fresh] = params.normal_mode
    survived = np.zeros(len(old_keys), bool)
    survived[position_in_old[found]] = True
    dropped = ~survived
    state.ledger[0] += float(np.sum(old.slip_work[dropped]))
    state.ledger[1] += float(np.sum(old.breakage_energy[dropped]))
    state.contacts = new

    walls = state.walls
    old_wc = state.wall_contacts
    nw = len(walls)
    if nw:
        wb, ww = _wall_candidates(balls.position, balls.radius, walls.p0, walls.p1, extra)
    else:
        wb = ww = np.zeros(0, np.int32)
    old_wkeys = old_wc.ball.astype(np.int64) * max(nw, 1) + old_wc.wall
    wkeys = wb.astype(np.int64) * max(nw, 1) + ww
    new_wc = WallContacts.empty(len(wkeys))
    new_wc.ball[:] = wb
    new_wc.wall[:] = ww
    if len(old_wkeys):
        pos = np.minimum(np.searchsorted(old_wkeys, wkeys), len(old_wkeys) - 1)
        wfound = old_wkeys[pos] == wkeys
    else:
        pos = np.zeros(len(wkeys), np.int64)
        wfound = np.zeros(len(wkeys), bool)
    _merge_rows(old_wc, new_wc, wfound, pos)
    wfresh = ~wfound
    fb = new_wc.ball[wfresh]
    fw = new_wc.wall[wfresh]
    new_wc.kn[wfresh] = _series(balls.kn[fb], walls.kn[fw])
    new_wc.ks[wfresh] = _series(balls.ks[fb], walls.ks[fw])
    new_wc.friction[wfresh] = np.minimum(balls.friction[fb], walls.friction[fw])
    wsurvived = np.zeros(len(old_wkeys), bool)
    wsurvived[pos[wfound]] = True
    state.ledger[0] += float(np.sum(old_wc.slip_work[~wsurvived]))
    state.wall_contacts = new_wc

    state.neighbours.reference_position = balls.position.copy()
    walls.reference_p0[:] = walls.p0
    build_csr(state)


def _sorted_union(pieces) -> np.ndarray:
    """``np.unique(np.concatenate(pieces))`` for pieces that are each sorted (candidate keys,
    persistent keys of the sorted old rows) or small: a stable sort finds the sorted runs
    (timsort, about linear here) where ``np.unique`` hashes and sorts from scratch; this was
    the largest single cost of a rebuild (20 of 88 ms at 32k disks)."""
    keys = np.concatenate(pieces)
    keys.sort(kind="stable")
    if len(keys) > 1:
        keys = keys[np.concatenate(([True], keys[1:] != keys[:-1]))]
    return keys


def _series(k_a: np.ndarray, k_b: np.ndarray) -> np.ndarray:
    out = np.zeros(np.broadcast(k_a, k_b).shape)
    ok = (k_a > 0) & (k_b > 0)
    ka = np.broadcast_to(k_a, out.shape)[ok]
    kb = np.broadcast_to(k_b, out.shape)[ok]
    out[ok] = ka * kb / (ka + kb)
    return out


def empty_neighbours(n: int) -> Neighbours:
    return Neighbours(i_start=np.zeros(n + 1, np.int64), j_start=np.zeros(n + 1, np.int64),
                      j_list=np.zeros(0, np.int64), wc_start=np.zeros(n + 1, np.int64),
                      reference_position=np.zeros((n, 2)))



def step_work(i_start: np.ndarray, j_start: np.ndarray, wc_start: np.ndarray) -> np.ndarray:
    """Work of each ball in a step, as the thread splits count it: 1 + its contact rows as A +
    its wall rows + half its rows as B (from the CSR offsets of the neighbour lists)."""
    return 1.0 + np.diff(i_start) + np.diff(wc_start) + 0.5 * np.diff(j_start)


def chunk_plan(contact_i: np.ndarray, i_start: np.ndarray, j_start: np.ndarray, j_list: np.ndarray,
               wc_start: np.ndarray, chunks: int):
    """Split the balls into ``chunks`` contiguous ranges of about equal work for the step
    kernel (:func:`dem.integrate.step_pass`), and mark the balls it must defer.

    Work per ball is counted as 1 + its contact rows as A + its wall rows + half its rows
    as B. A ball is *deferred* when one of its rows ``(i, b)`` has ``i`` in an earlier
    chunk: that row is updated by another thread, so the ball moves only after the
    parallel pass.

    Returns
    -------
    chunk_start : (chunks' + 1,) uint64
        Range boundaries (``chunks' <= chunks``: empty ranges are dropped). Unsigned, so
        that the kernel's ball index is unsigned (no negative-index wraparound code).
    deferred : (n,) int8
        1 for a deferred ball.
    deferred_list : uint64 array
        The deferred balls, increasing.
    """
    n = i_start.shape[0] - 1
    chunks = max(1, min(int(chunks), n))
    deferred = np.zeros(n, np.int8)
    if chunks == 1:
        return np.array([0, n], np.uint64), deferred, np.zeros(0, np.uint64)
    cumulative = np.cumsum(step_work(i_start, j_start, wc_start))
    cuts = np.searchsorted(cumulative, cumulative[-1] * np.arange(1, chunks) / chunks)
    chunk_start = np.unique(np.concatenate([[0], cuts, [n]])).astype(np.int64)
    starts = chunk_start
    has_b_rows = j_start[1:] > j_start[:-1]
    first_partner = np.full(n, n, np.int64)
    first_partner[has_b_rows] = contact_i[j_list[j_start[:-1][has_b_rows]]]
    owner_start = starts[np.searchsorted(starts, np.arange(n), side="right") - 1]
    deferred[first_partner < owner_start] = 1
    return chunk_start.astype(np.uint64), deferred, np.flatnonzero(deferred).astype(np.uint64)


def spatial_order(position: np.ndarray, radius: np.ndarray, *, strip_width: float | None = None) -> np.ndarray:
    """A numbering of balls that keeps contact partners close in index.

    Balls are cut into strips across the longer side of their bounding box, ``strip_width``
    wide (default three mean radii), numbered strip by strip and, inside a strip, along it. A
    contact pair then lies in one strip or two neighbouring ones, so its index distance is at
    most about two strips' worth of balls. The one-thread step kernel uses every ball's data
    several times while it is in the core's L2 cache when that distance is small
    (:mod:`dem.wavefront`, which is exact for any numbering but fast only for such one).

    Parameters
    ----------
    position : (n, 2) array
        Centres (m).
    radius : (n,) array
        Radii (m).
    strip_width : float, optional
        Strip width (m), > 0.

    Returns
    -------
    order : (n,) int64 array
        Ball ``order[k]`` gets index ``k``: build the model from ``position[order]``,
        ``radius[order]`` (and every other per-ball array taken the same way).

    References
    ----------
    Allen, M.P. & Tildesley, D.J. (1987). Computer Simulation of Liquids. Oxford, section 5.3
    (cell-ordered storage).
    """
    position = np.asarray(position, dtype=np.float64)
    radius = np.asarray(radius, dtype=np.float64)
    if position.ndim != 2 or position.shape[1] != 2 or radius.shape != (position.shape[0],):
        raise ValueError(f"spatial_order: expected position (n, 2) and radius (n,), found {position.shape} and "
                         f"{radius.shape}")
    if len(radius) == 0:
        return np.zeros(0, np.int64)
    if strip_width is None:
        strip_width = 3.0 * float(np.mean(radius))
    if not (np.isfinite(strip_width) and strip_width > 0.0):
        raise ValueError(f"spatial_order: strip_width must be a positive length in m, found {strip_width!r}")
    extent = position.max(axis=0) - position.min(axis=0)
    across = 0 if extent[0] >= extent[1] else 1  # strips follow one another along the longer side
    strip = np.floor((position[:, across] - position[:, across].min()) / strip_width)
    return np.lexsort((position[:, 1 - across], strip)).astype(np.int64)
