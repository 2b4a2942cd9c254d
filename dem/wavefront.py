"""Several steps per sweep over memory: the cache-blocked (wavefront) step, one or two threads.

Why
---
One step of :func:`dem.integrate.step_pass` reads and writes about 300-430 bytes per ball
(ball fields, two contact rows per ball). A model of a few thousand disks keeps that in
the 1 MiB L2 cache of a core; at 32,000 disks (10-14 MB) every step streams it from L3
and one thread pays 1.5-1.6x more per particle-step (measured with ``bench/throughput.py
--scaling``). Here ``lanes`` consecutive steps share one sweep: lane ``t`` advances step
``s + t`` on ball ``a - t * lag`` while lane 0 is at ball ``a``, so a ball's data is used
``lanes`` times within ``lanes * lag`` balls of each other, which stays in L2 when the
balls are numbered so that contact partners are close in index (``lag`` = the largest
``j - i`` of any contact row; see :func:`dem.neighbours.spatial_order`).

Each ball and row sees exactly the operations of the one-step kernel, in the same order.
The balls are cut into blocks of ``lag`` balls; at position ``p`` of the sweep, lane ``t``
works on block ``p - t``: the block's rows, then its moves, the two loops that
:func:`dem.integrate.step_pass` runs on one chunk (a row ``(a, b > a)`` never sees a
moved ball). One block behind lane ``t``, lane ``t + 1`` computes row ``(c, b)`` after
lane ``t`` has moved ``b`` (``b - c <= lag``), and lane ``t``'s gather of that row for
``b`` happens before lane ``t + 1`` overwrites it. The wall reactions are summed lane by
lane in row order, as :func:`dem.forces.wall_pass` does, and the walls (constant velocity
within a run) take the same positions. So a sweep gives the bits of ``lanes`` single
steps.

A sweep cannot stop in the middle of its steps, so :func:`advance_wavefront` saves what
sweeps write (a checkpoint every 1 to ``MAX_SWEEPS_PER_SAVE`` sweeps); if any step of a
sweep needs a neighbour rebuild, fails the instability guard or breaks a bond, it puts the
saved state back and runs the steps since the checkpoint with
:func:`dem.integrate.advance`, which stops at the right step. The results (rebuild steps,
crack log, errors) are therefore the same bits as the one-step kernel with any number of
threads. On two threads, one sweeps the balls between two cuts and the other
those outside them, then each does the balls near one cut (:func:`split_ranges`).

References
----------
Wolf, M.E. & Lam, M.S. (1991). A data locality optimizing algorithm. PLDI '91, 30-44
(tiling of the time loop). Wonnacott, D. (2000). Using time skewing to eliminate idle
time due to memory bandwidth and network limitations. IPDPS 2000, 171-180.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .cycles import cycle_counter
from .forces import ball_contact_rows, ball_wall_rows
from .integrate import STATUS_DONE, STATUS_REBUILD, advance, move_ball
from .neighbours import step_work
from .laws.registry import CF_FN, CF_FORCE_X, CF_FORCE_Y, CF_FS, CF_MOMENT_A, CF_MOMENT_B, CI_ACTIVE, CI_KIND

#: Steps per sweep: 8 takes 7/8 of the L3 traffic away (measured 32,000 disks, one thread: 4 lanes
#: 60 ns, 8 lanes 52-53 ns, 16 lanes 50 ns per particle-step against 64-90 ns single steps). More
#: lanes need ``lanes * lag`` balls in L2 and redo more steps when a sweep meets an event.
DEFAULT_LANES = 8

#: most sweeps between two saves of the state (the copy is 5-7 % of a sweep at 10,000 balls); an
#: event then redoes up to this many kept sweeps step by step, so the interval doubles only while
#: sweeps keep being kept and falls back to one sweep at each event
MAX_SWEEPS_PER_SAVE = 4


@njit(cache=True, boundscheck=False)
def copy_arrays(source, destination):
    """``destination[k][:] = source[k]`` for two tuples of equally shaped 1-D arrays."""
    for k in range(len(source)):
        s = source[k]
        d = destination[k]
        for i in range(s.shape[0]):
            d[i] = s[i]


@njit(cache=True, parallel=True, boundscheck=False, error_model="numpy")
def sweep(lanes, lag, ranges, B, W, contact_j, F, I, WC, i_start, wc_start, j_start, j_list, reference_position,
          P, break_mode, break_x, break_y, lane_p0, lane_p1, lane_wall, lane_events, busy_cycles):
    """Advance ``lanes`` steps over the balls of each group, the groups in parallel.

    ``ranges[g, k, :, t]`` = (first row ball, row end, first moved ball, move end) of piece
    ``k`` of group ``g`` at lane ``t`` (a group's pieces one after another; an empty piece
    is all zeros): a piece's blocks start at its smallest ball, lane ``t`` works on block
    ``p - t`` at position ``p``, and of a block it updates the rows of the balls in its row
    range, then moves the balls in its move range. ``lane_p0[t], lane_p1[t]`` hold the wall
    ends at step ``s + t`` (``t <= lanes``; indexed, never viewed per lane: see
    :func:`dem.forces.ball_wall_rows`); each wall-contact row's reaction on its wall at
    step ``s + t`` goes to ``lane_wall[t, q]`` = (fx, fy, point x, point y, active), and the
    counts of unstable balls, balls beyond half the skin and broken bonds (those of
    :func:`dem.integrate.step_pass`) are added to ``lane_events[g, t]``, and the cycles group
    ``g`` took (:func:`dem.cycles.cycle_counter`) to ``busy_cycles[g]``.
    """
    b_block = B.block
    b_boundary_work = B.boundary_work
    b_damping_work = B.damping_work
    b_fixed = B.fixed
    b_force = B.force
    b_inertial_inertia = B.inertial_inertia
    b_inertial_mass = B.inertial_mass
    b_mass = B.mass
    b_moment = B.moment
    b_position = B.position
    b_prescribed_spin = B.prescribed_spin
    b_prescribed_velocity = B.prescribed_velocity
    b_radius = B.radius
    b_rotation = B.rotation
    b_spin = B.spin
    b_velocity = B.velocity
    c_active = I[CI_ACTIVE]
    c_fn = F[CF_FN]
    c_fs = F[CF_FS]
    c_force_x = F[CF_FORCE_X]
    c_force_y = F[CF_FORCE_Y]
    c_moment_a = F[CF_MOMENT_A]
    c_moment_b = F[CF_MOMENT_B]
    c_kind = I[CI_KIND]
    w_velocity = W.velocity
    wc_active = WC.active
    wc_fn = WC.fn
    wc_force_x = WC.force_x
    wc_force_y = WC.force_y
    wc_friction = WC.friction
    wc_fs = WC.fs
    wc_kn = WC.kn
    wc_ks = WC.ks
    wc_point_x = WC.point_x
    wc_point_y = WC.point_y
    wc_slip_work = WC.slip_work
    wc_wall = WC.wall
    dt = P.dt
    thickness = P.thickness
    joint_rule = P.joint_rule
    normal_mode = P.normal_mode
    # one parallel region (one thread per group; Numba also compiles the body of a prange as it
    # does step_pass's, several times faster than a plain loop here)
    for g in prange(ranges.shape[0]):
        began = cycle_counter()
        for piece in range(ranges.shape[1]):
            first_row = ranges[g, piece, 0]
            row_end = ranges[g, piece, 1]
            first_move = ranges[g, piece, 2]
            move_end = ranges[g, piece, 3]
            start = min(first_row.min(), first_move.min())
            end = max(row_end.max(), move_end.max())
            if end <= start:
                continue
            blocks = (end - start + lag - 1) // lag
            for position in range(blocks + lanes - 1):
                for t in range(lanes):
                    block = position - t
                    if block < 0 or block >= blocks:
                        continue
                    lo = start + block * lag
                    hi = min(end, lo + lag)
                    # counted in locals, added once per block: the two threads' counters share a cache line
                    block_unstable = 0
                    block_moved = 0
                    block_broken = 0
                    # the block's rows, then its moves: the two loops of step_pass on one chunk
                    for c in range(max(lo, first_row[t]), min(hi, row_end[t])):
                        a = np.uint64(c)
                        fx, fy, m, broke = ball_contact_rows(
                            a, b_block, b_position, b_radius, b_spin, b_velocity, contact_j, F, I, c_active, c_fn,
                            c_fs, c_kind, c_force_x, c_force_y, c_moment_a, c_moment_b, i_start, break_mode, break_x,
                            break_y, dt, thickness, joint_rule, P)
                        fx, fy, m = ball_wall_rows(a, fx, fy, m, b_position, b_radius, b_spin, b_velocity, lane_p0,
                                                   lane_p1, t, w_velocity, wc_active, wc_fn, wc_force_x, wc_force_y,
                                                   wc_friction, wc_fs, wc_kn, wc_ks, wc_point_x, wc_point_y,
                                                   wc_slip_work, wc_wall, wc_start, dt, normal_mode)
                        # the reactions on the walls, summed after the sweep in row order (dem.forces.wall_pass)
                        for q in range(np.uint64(wc_start[a]), np.uint64(wc_start[a + np.uint64(1)])):
                            lane_wall[t, q, 0] = -wc_force_x[q]
                            lane_wall[t, q, 1] = -wc_force_y[q]
                            lane_wall[t, q, 2] = wc_point_x[q]
                            lane_wall[t, q, 3] = wc_point_y[q]
                            lane_wall[t, q, 4] = wc_active[q]
                        block_broken += broke
                        b_force[a, 0] = fx
                        b_force[a, 1] = fy
                        b_moment[a] = m
                    for c in range(max(lo, first_move[t]), min(hi, move_end[t])):
                        a = np.uint64(c)
                        u, v = move_ball(a, b_force[a, 0], b_force[a, 1], b_moment[a], b_boundary_work,
                                         b_damping_work, b_fixed, b_force, b_inertial_inertia, b_inertial_mass, b_mass,
                                         b_moment, b_position, b_prescribed_spin, b_prescribed_velocity, b_radius,
                                         b_rotation, b_spin, b_velocity, c_force_x, c_force_y, c_moment_b, j_start,
                                         j_list, reference_position, P)
                        block_unstable += u
                        block_moved += v
                    lane_events[g, t, 0] += block_unstable
                    lane_events[g, t, 1] += block_moved
                    lane_events[g, t, 2] += block_broken
        busy_cycles[g] += cycle_counter() - began


def split_ranges(n: int, lanes: int, lag: int, cuts: tuple[int, int] | None = None):
    """The work of a sweep as :func:`sweep` groups: ``(ranges, fill_ranges)``.

    ``cuts`` None: one group, every ball at every lane. Else, with ``cuts = (c1, c2)``, two
    groups run in parallel, then two more (the *fills*, one thread each) near the cuts:

    * group 0, the balls ``c1 .. c2``, lane ``t``: rows from ``c1 + t * lag``, moves from
      ``c1 + (t + 1) * lag`` (a ball's move needs the rows of the ``lag`` balls below it at
      the same lane), both below ``c2 - t * lag`` (those rows reach only balls moved at lane
      ``t - 1``; at lane 0 they may read balls ``c2 .. c2 + lag``, which nobody has moved);
    * group 1, the balls from ``c2`` on (rows from ``c2 + t * lag``, moves from ``c2 + (t +
      1) * lag``), then those below ``c1`` (rows and moves below ``c1 - t * lag``);
    * then fill ``k`` at cut ``c`` (``c2`` for group 0, ``c1`` for group 1: where that
      group's sweep ended), lane ``t``: rows of ``c - t * lag .. c + t * lag`` and moves of
      ``c - t * lag .. c + (t + 1) * lag``.

    Every ball and row is then worked once per lane, after what it reads and before what
    overwrites what it reads, as in the one-thread sweep; the balls the two fills work on
    are at least ``2 * lag`` apart, so neither reads what the other writes. Each thread has about half
    of the work in both phases when the pieces of group 1 together hold as much work as
    group 0 (each group gives up about ``lanes * lanes * lag`` ball-steps to the fills).
    Returns None when the pieces are too short for ``lanes`` (it needs ``(lanes - 1) * lag``
    balls below ``c1``, ``(2 * lanes + 1) * lag`` from ``c1`` to ``c2`` and ``(lanes + 1) *
    lag`` from ``c2``).
    """
    t = np.arange(lanes, dtype=np.int64)
    if cuts is None:
        ranges = np.zeros((1, 1, 4, lanes), np.int64)
        ranges[0, 0, 1] = n
        ranges[0, 0, 3] = n
        return ranges, np.zeros((0, 1, 4, lanes), np.int64)
    c1, c2 = (int(c) for c in cuts)
    if c1 - (lanes - 1) * lag < 0 or c2 - c1 < (2 * lanes + 1) * lag or c2 + (lanes + 1) * lag > n:
        return None
    below = c1 - t * lag
    ranges = np.zeros((2, 2, 4, lanes), np.int64)
    ranges[0, 0] = (c1 + t * lag, c2 - t * lag, c1 + (t + 1) * lag, c2 - t * lag)
    ranges[1, 0] = (c2 + t * lag, n + 0 * t, c2 + (t + 1) * lag, n + 0 * t)
    ranges[1, 1] = (0 * t, below, 0 * t, below)
    fill = np.zeros((2, 1, 4, lanes), np.int64)
    for k, c in enumerate((c2, c1)):  # each thread's fill where its sweep ended (that data is in its cache)
        fill[k, 0] = (c - t * lag, c + t * lag, c - t * lag, c + (t + 1) * lag)
    return ranges, fill


def balanced_cuts(i_start: np.ndarray, j_start: np.ndarray, wc_start: np.ndarray) -> tuple[int, int]:
    """The cuts ``(c1, c2)`` of :func:`split_ranges` for two threads: the balls ``c1 .. c2``
    hold half of the work, a quarter lies below ``c1`` and a quarter from ``c2`` on.

    Work per ball is :func:`dem.neighbours.step_work`, as :func:`dem.neighbours.chunk_plan`
    counts it.
    """
    cumulative = np.cumsum(step_work(i_start, j_start, wc_start))
    c1, c2 = np.searchsorted(cumulative, cumulative[-1] * np.array([0.25, 0.75]))
    return int(c1), int(c2)


@njit(cache=True, error_model="numpy")
def advance_wavefront(steps, lanes, lag, B, W, contact_i, contact_j, F, I, WC, i_start, j_start, j_list, wc_start,
                      reference_position, P, clock, step0, chunk_start, deferred, deferred_list, break_mode, break_x,
                      break_y, log_int, log_float, log_count, live_float, saved_float, live_int8, saved_int8,
                      lane_p0, lane_p1, lane_wall, lane_events, sweep_counts, ranges, fill_ranges,
                      thread_cycles):
    """:func:`dem.integrate.advance` (same arguments, same returns) in sweeps of ``lanes`` steps.

    ``ranges`` are the groups of :func:`sweep` (one: the whole model on one thread; two: the
    balls between two cuts and those outside them, on two threads) and ``fill_ranges`` the
    work they leave, done after them (none, or the steps of the balls near each cut, one
    thread each; see :func:`split_ranges`).
    ``sweep_counts[0]`` counts the sweeps kept, ``sweep_counts[1]`` those redone step by step
    (a sweep that met an event and the kept ones since the checkpoint before it).
    ``thread_cycles`` adds up the cycles (:func:`dem.cycles.cycle_counter`) the first and second
    group of each parallel region worked (``[0]``, ``[1]``: thread by thread when each region has
    one group per thread) and those spent inside the regions (``[2]``).

    ``live_float`` / ``live_int8`` are flat views of every array a sweep writes (ball,
    contact and wall-contact state; the walls' ends, force, moment and work and the clock,
    which change only when a sweep is kept) and ``saved_*`` their copies, the checkpoint: taken before a sweep
    every ``save_every`` kept sweeps (1 after an event, doubling up to
    ``MAX_SWEEPS_PER_SAVE``), put back when a sweep meets an event, after which
    :func:`dem.integrate.advance` redoes the steps since the checkpoint one by one. Steps
    that do not fill a sweep, and sweeps whose walls would leave half the skin, go to
    :func:`dem.integrate.advance` directly.
    """
    done = 0
    failures = 0  # sweeps redone in a row
    nw = W.velocity.shape[0]
    dt = P.dt
    # the checkpoint: saved_* hold the state after step `done_at_save`; a new one is taken every
    # `save_every` kept sweeps (1 after an event, doubling to MAX_SWEEPS_PER_SAVE while none comes),
    # so that a long calm run pays the copy only every few sweeps
    done_at_save = 0
    kept_since_save = 0
    checkpoint = False
    save_every = 1
    redo = 0
    while steps - done >= lanes:
        # wall ends at each step of the sweep, by the additions dem.forces.wall_pass makes
        walls_leave_skin = False  # before the last step of the sweep
        walls_rebuild = False  # after it
        for w in range(nw):
            for e in range(2):
                lane_p0[0, w, e] = W.p0[w, e]
                lane_p1[0, w, e] = W.p1[w, e]
            for t in range(lanes):
                for e in range(2):
                    lane_p0[t + 1, w, e] = lane_p0[t, w, e] + W.velocity[w, e] * dt
                    lane_p1[t + 1, w, e] = lane_p1[t, w, e] + W.velocity[w, e] * dt
                ex = lane_p0[t + 1, w, 0] - W.reference_p0[w, 0]
                ey = lane_p0[t + 1, w, 1] - W.reference_p0[w, 1]
                if ex * ex + ey * ey > P.half_skin2:
                    if t < lanes - 1:
                        walls_leave_skin = True
                    else:
                        walls_rebuild = True
        if not walls_leave_skin:
            # the save, one thread: ~2 MB at 10,000 balls, 180-240 us in a run (5 % of a one-thread
            # sweep, 7 % of a two-thread one); copying on both threads (each half of every array)
            # took 350-420 us, and block by block inside the sweep was slower too
            if not checkpoint:
                copy_arrays(live_float, saved_float)
                copy_arrays(live_int8, saved_int8)
                done_at_save = done
                kept_since_save = 0
                checkpoint = True
            lane_events[...] = 0
            groups = ranges.shape[0]
            began = cycle_counter()
            sweep(lanes, lag, ranges, B, W, contact_j, F, I, WC, i_start, wc_start, j_start, j_list,
                  reference_position, P, break_mode, break_x, break_y, lane_p0, lane_p1, lane_wall,
                  lane_events[:groups], thread_cycles[:2])
            if fill_ranges.shape[0] > 0:
                sweep(lanes, lag, fill_ranges, B, W, contact_j, F, I, WC, i_start, wc_start, j_start, j_list,
                      reference_position, P, break_mode, break_x, break_y, lane_p0, lane_p1, lane_wall,
                      lane_events[groups:groups + fill_ranges.shape[0]], thread_cycles[:2])
            thread_cycles[2] += cycle_counter() - began
            # a ball beyond half the skin is an event only before the last step (the one-step
            # kernel would rebuild there); instability and breakage need the one-step kernel's
            # stop and crack log
            events = 0
            moved_last = 0
            for g in range(lane_events.shape[0]):
                for t in range(lanes):
                    events += lane_events[g, t, 0] + lane_events[g, t, 2]
                    if t < lanes - 1:
                        events += lane_events[g, t, 1]
                moved_last += lane_events[g, lanes - 1, 1]
            if events == 0:
                for t in range(lanes):
                    # dem.forces.wall_pass of step s + t: reactions summed in row order, work, motion
                    for w in range(nw):
                        W.force[w, 0] = 0.0
                        W.force[w, 1] = 0.0
                        W.moment[w] = 0.0
                    for q in range(WC.wall.shape[0]):
                        if lane_wall[t, q, 4] == 0.0:
                            continue
                        w = WC.wall[q]
                        fx = lane_wall[t, q, 0]
                        fy = lane_wall[t, q, 1]
                        W.force[w, 0] += fx
                        W.force[w, 1] += fy
                        mx = 0.5 * (lane_p0[t, w, 0] + lane_p1[t, w, 0])
                        my = 0.5 * (lane_p0[t, w, 1] + lane_p1[t, w, 1])
                        W.moment[w] += (lane_wall[t, q, 2] - mx) * fy - (lane_wall[t, q, 3] - my) * fx
                    for w in range(nw):
                        W.work[w] += -(W.force[w, 0] * W.velocity[w, 0] + W.force[w, 1] * W.velocity[w, 1]) * dt
                        for e in range(2):
                            W.p0[w, e] = lane_p0[t + 1, w, e]
                            W.p1[w, e] = lane_p1[t + 1, w, e]
                    clock[0] += dt
                done += lanes
                sweep_counts[0] += 1
                failures = 0
                kept_since_save += 1
                if kept_since_save >= save_every:
                    checkpoint = False
                    save_every = min(2 * save_every, MAX_SWEEPS_PER_SAVE)
                if moved_last > 0 or walls_rebuild:
                    return done, STATUS_REBUILD, -1
                continue
            # back to the checkpoint: this sweep and those kept since it are redone step by step
            copy_arrays(saved_float, live_float)
            copy_arrays(saved_int8, live_int8)
            sweep_counts[0] -= kept_since_save
            sweep_counts[1] += 1 + kept_since_save
            redo = done - done_at_save + lanes
            done = done_at_save
            save_every = 1
            for k in range(break_mode.shape[0]):
                break_mode[k] = 0
            failures += 1
        # one step at a time through the event; while events keep coming (bonds breaking every few
        # steps), twice as many steps after each failed sweep, so a redone sweep costs little
        single = min(steps - done, max(redo, lanes * (1 << min(failures, 6))))
        checkpoint = False
        redo = 0
        completed, status, ball = advance(single, B, W, contact_i, contact_j, F, I, WC, i_start, j_start, j_list,
                                          wc_start, reference_position, P, clock, step0 + done, chunk_start,
                                          deferred, deferred_list, break_mode, break_x, break_y, log_int, log_float,
                                          log_count)
        done += completed
        if status != STATUS_DONE:
            return done, status, ball
    if steps > done:
        completed, status, ball = advance(steps - done, B, W, contact_i, contact_j, F, I, WC, i_start, j_start,
                                          j_list, wc_start, reference_position, P, clock, step0 + done, chunk_start,
                                          deferred, deferred_list, break_mode, break_x, break_y, log_int, log_float,
                                          log_count)
        return done + completed, status, ball
    return done, STATUS_DONE, -1
