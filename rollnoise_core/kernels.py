"""The numba kernels of the engines (compiled once, cached on disk; the table builders and
the fixed-sensor scatter are in :mod:`rollnoise_core.tablekernels`).

Engines (timedomain.py), per sample: the rail displacement at every contact, the contact
solve, the wheel recursions:
* :func:`run_table` -- the table engine: one wheel, the rail by scattering table rows into a
  ring of future displacements (docs/engine.md §3);
* :func:`run_harmonic` -- the harmonic engine: any number of wheels, the rail by a short head
  table plus bay-harmonic pole recursions (railfit.py, docs/engine.md §4).

Signals: :func:`derivatives` (central-difference FIRs).

Both engines keep the per-wheel contact parameters and state in float arrays whose columns
are named by the ``P_*`` and ``S_*`` constants below (numba folds the constants in), and take
their arrays grouped in the named tuples of timedomain.py, so that a call reads by name.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from . import faultkernels as fk

# contact models
HERTZ = 0
LINEAR = 1

# per-wheel contact parameters (columns of ``params``)
P_C_H = 0  # Hertz constant C_H [N/m^1.5]
P_K_H = 1  # linearised stiffness k_H at the preload [N/m]
P_DELTA0 = 2  # static compression [m]
P_DELTA_REF = 3  # compression offset of the static equilibrium [m]
P_PRELOAD = 4  # static wheel load P0 [N]
P_C_WHEEL = 5  # instantaneous wheel compliance [m/N]
P_Y_W_CONST = 6  # wheel displacement share of the preload [m]
N_PARAMS = 7

# per-wheel state carried between calls (columns of ``state``)
S_U = 0  # Newton: u = sqrt(compression) of the last sample
S_D = 1  # Newton: its predicted compression
S_G = 2  # Newton: du / d(predicted compression)
S_CARRY = 3  # head scatter: lag-1 rail displacement of the last sample
S_Y_MODES = 4  # wheel modes: displacement prediction of the next sample
S_A_MODES = 5  # wheel modes: part of the one after that known so far
S_RIG_A = 6  # rigid body: running sum of (P0 - F)
S_RIG_B = 7  # rigid body: running sum of S_RIG_A
N_STATE = 8

NEWTON_TOL = 1e-5  # a Newton step smaller than this (relative) leaves an error ~(1e-5)^2
PSI_RESET = 4096  # harmonic engine: the bay phasor is set exactly every this many samples

# ----------------------------------------------------------------------------------------
# Shared per-sample physics: contact and wheel
#
# Arrays that a loop both reads and writes are rows of one 2-D array (the wheel modes ``Z``,
# the harmonic banks ``B``): LLVM vectorises such loops only when it needs few run-time
# checks that separate arrays do not overlap, and rows of one array need none.

# rows of the wheel-mode array Z (one column per pole)
Z_RE = 0
Z_IM = 1
M_RE = 2  # exp(p dt)
M_IM = 3
Z_COEF = 4
N_Z = 5


@njit(cache=True, inline="always")
def _solve(model, d_pred, c0, c_h, k_h, delta0, p0, u_prev, d_prev, g_prev):
    """Contact force, compression and the Newton state (u, d_pred, du/d d_pred) of the current
    sample. Hertz: ``delta + c0 C_H delta^1.5 = d_pred`` by Newton in ``u = sqrt(delta)``
    (convex in u > 0), started from the tangent ``u_prev + g_prev (d_pred - d_prev)``, so that
    one step usually suffices: a step below NEWTON_TOL relative leaves an error of order its
    square. F = 0 when the contact opens. Linear: the force linearised about the preload."""
    if model == LINEAR:
        f = (p0 + k_h * (d_pred - delta0)) / (1.0 + k_h * c0)
        return f, d_pred - c0 * f, 0.0, d_pred, 0.0
    if d_pred <= 0.0:
        return 0.0, d_pred, 0.0, d_pred, 0.0
    a = c0 * c_h
    u = u_prev + g_prev * (d_pred - d_prev)
    if not (0.0 < u * u < d_pred):
        u = np.sqrt(d_pred)
    g = 0.0
    for _ in range(60):
        g = 1.0 / (u * (2.0 + 3.0 * a * u))
        du = (u * u * (1.0 + a * u) - d_pred) * g
        if du >= u:
            u = 0.5 * u
            continue
        u -= du
        if abs(du) <= NEWTON_TOL * u:
            break
    return c_h * u * u * u, u * u, u, d_pred, g


@njit(cache=True, inline="always", fastmath={"contract", "reassoc"})
def _advance_modes(z, lo, hi, f):
    """Wheel modes lo..hi of ``z`` (rows Z_*): z <- exp(p dt) (z + f); returns
    sum z_coef Im(exp(p dt) z) of the new states (the part of the next modal prediction known
    before the next force). Reassociation lets the sum vectorise; the order LLVM picks is fixed
    in the compiled code, so runs repeat bit for bit among processes that load the kernels from
    numba's cache (rollnoise_core.warmup)."""
    acc = 0.0
    for q in range(uint64(lo), uint64(hi)):  # unsigned: no negative-index wraparound, so it vectorises
        zr = z[Z_RE, q] + f
        zi = z[Z_IM, q]
        nr = z[M_RE, q] * zr - z[M_IM, q] * zi
        ni = z[M_RE, q] * zi + z[M_IM, q] * zr
        z[Z_RE, q] = nr
        z[Z_IM, q] = ni
        acc += z[Z_COEF, q] * (z[M_RE, q] * ni + z[M_IM, q] * nr)
    return acc


@njit(cache=True)
def wheel_gain(z, lo, hi):
    """d y_modes(n+1) / d F[n] of the modes lo..hi."""
    b = 0.0
    for q in range(lo, hi):
        b += z[Z_COEF, q] * z[M_IM, q]
    return b


# ----------------------------------------------------------------------------------------
# Table engine


GROUP = fk.GROUP  # samples whose scatter into the rail ring is done in one pass (4)


@njit(cache=True, fastmath={"contract"})
def _axpy3(y, a0, x0, a1, x1, a2, x2):
    for i in range(y.size):
        y[i] += a0 * x0[i] + a1 * x1[i] + a2 * x2[i]


@njit(cache=True, inline="always", fastmath={"contract"})
def _scatter(ring, h, table, rows, ca, cb, lo, hi):
    """ring[h + p] += sum_k ca_k table[rows_k, G + p - k] + cb_k table[rows_k + 1, G + p - k]
    for lo <= p < hi (the group's contributions at lags G + p - k; G = GROUP = 4). Indexed
    directly, without slices: for a head of 128 lags the slices' set-up cost as much as the
    sums."""
    r0, r1, r2, r3 = rows[0], rows[1], rows[2], rows[3]
    a0, a1, a2, a3 = ca[0], ca[1], ca[2], ca[3]
    b0, b1, b2, b3 = cb[0], cb[1], cb[2], cb[3]
    hh = uint64(h)
    for p in range(uint64(lo), uint64(hi)):  # unsigned: no negative-index wraparound
        ring[hh + p] += (
            a0 * table[r0, p + uint64(4)]
            + b0 * table[r0 + 1, p + uint64(4)]
            + a1 * table[r1, p + uint64(3)]
            + b1 * table[r1 + 1, p + uint64(3)]
            + a2 * table[r2, p + uint64(2)]
            + b2 * table[r2 + 1, p + uint64(2)]
            + a3 * table[r3, p + uint64(1)]
            + b3 * table[r3 + 1, p + uint64(1)]
        )


@njit(cache=True)
def run_table(model, inp, rail, wheel, params, state, out):
    """Advance the table engine (one wheel) by ``inp.phase_bin.size`` samples, a multiple of
    GROUP (and the first sample's absolute index a multiple of GROUP, so that the grouping,
    and with it every rounding, does not depend on how the run is chunked).

    Rail: ``y_r[n] = ring[head] + carry + (terms of the current group) + c0 F[n]`` with ``c_l``
    the table row at the source phase of sample n at lag l (rows ``b``, ``b+1`` blended
    linearly; during the start-up ramp also blended with the bay-average row ``hbar`` by
    ``inp.blend``). ``rail.table`` has an extra last row equal to the first (periodic wrap) and
    GROUP zero columns after the last lag. Lag 1 of each sample is kept in the carry; the lags
    inside the current group are added directly; after each group all its remaining lags are
    added into the ring of future displacements in one pass (during the ramp: one pass per
    sample). The ring (length B + L + GROUP) is shifted back every B samples.

    Wheel: modal states ``z_q = sum_{m>=1} exp(p_q m dt) F[n-m]`` (impulse invariance),
    ``y_modes = sum_q z_coef_q Im z_q`` (upward); rigid body through the running sums of
    P0 - F (downward); predictions of sample n+1 are (part known before F[n]) + (gain) F[n], so
    the sample-to-sample dependency is a few multiply-adds plus the contact solve.
    Returns the number of samples without contact."""
    # arrays are taken out of the tuples once: each access in the loop would count a reference
    table, hbar, ring = rail.table, rail.hbar, rail.ring
    phase_bin, rough, blend = inp.phase_bin, inp.rough, inp.blend
    o_force, o_rail, o_wheel, o_delta = out.force, out.rail, out.wheel, out.delta
    z = wheel.modes
    n_lags = table.shape[1] - GROUP
    block = ring.size - n_lags - GROUP
    head = rail.head[0]
    c_h, k_h, delta0, delta_ref = (
        params[0, P_C_H],
        params[0, P_K_H],
        params[0, P_DELTA0],
        params[0, P_DELTA_REF],
    )
    p0, c_wheel, y_w_const = params[0, P_PRELOAD], params[0, P_C_WHEEL], params[0, P_Y_W_CONST]
    u_prev, d_prev, g_prev, carry = state[0, S_U], state[0, S_D], state[0, S_G], state[0, S_CARRY]
    y_modes, a_modes, rig_a, rig_b = (
        state[0, S_Y_MODES],
        state[0, S_A_MODES],
        state[0, S_RIG_A],
        state[0, S_RIG_B],
    )
    lo, hi = wheel.start[0], wheel.start[1]
    b_wheel = wheel_gain(z, lo, hi)
    rigid_scale = wheel.rigid_scale[0]
    rows = np.empty(GROUP, np.int64)
    wa = np.empty(GROUP)  # weight of row b
    wb = np.empty(GROUP)  # weight of row b + 1
    fs = np.empty(GROUP)
    ca = np.empty(GROUP)
    cb = np.empty(GROUP)
    lost = 0
    for g0 in range(0, phase_bin.size, GROUP):
        ramp = blend[g0] < 1.0
        for k in range(GROUP):
            i = g0 + k
            pos = phase_bin[i]
            b = int(pos)
            w = pos - b
            rows[k] = b
            wa[k] = 1.0 - w
            wb[k] = w
            c0 = wa[k] * table[b, 0] + wb[k] * table[b + 1, 0]
            s = blend[i]
            if ramp:
                c0 = s * c0 + (1.0 - s) * hbar[0]
            y_pred = ring[head + k] + carry
            if not ramp:
                for j in range(k - 1):  # lags >= 2 that fall inside the group
                    lag = k - j
                    y_pred += fs[j] * (wa[j] * table[rows[j], lag] + wb[j] * table[rows[j] + 1, lag])
            y_w = rigid_scale * rig_b - y_modes + y_w_const
            d_pred = delta_ref + y_w - y_pred + rough[i]
            f, delta, u_prev, d_prev, g_prev = _solve(
                model, d_pred, c0 + c_wheel, c_h, k_h, delta0, p0, u_prev, d_prev, g_prev
            )
            if f == 0.0 and model == HERTZ:
                lost += 1
            fs[k] = f
            o_force[i] = f
            o_rail[i] = y_pred + c0 * f
            o_wheel[i] = y_w - c_wheel * f
            o_delta[i] = delta
            c1 = wa[k] * table[b, 1] + wb[k] * table[b + 1, 1]
            if ramp:
                c1 = s * c1 + (1.0 - s) * hbar[1]
                _axpy3(
                    ring[head + k + 2 : head + k + n_lags],
                    f * s * wa[k],
                    table[b, 2:n_lags],
                    f * s * wb[k],
                    table[b + 1, 2:n_lags],
                    f * (1.0 - s),
                    hbar[2:n_lags],
                )
            carry = c1 * f
            y_modes = a_modes + b_wheel * f
            rig_a += p0 - f
            rig_b += rig_a
            a_modes = _advance_modes(z, lo, hi, f)
        if not ramp:
            # ring[head + G + p] += sum_k F_k row_k[G + p - k] for p >= 0; lags already used
            # are skipped (p = 0 lacks the last sample: its lag 1 is the carry); the zero
            # columns pad the end
            h = head + GROUP
            for k in range(GROUP - 1):
                lag = GROUP - k
                ring[h] += fs[k] * (wa[k] * table[rows[k], lag] + wb[k] * table[rows[k] + 1, lag])
            for k in range(GROUP):
                ca[k] = fs[k] * wa[k]
                cb[k] = fs[k] * wb[k]
            _scatter(ring, h, table, rows, ca, cb, 1, n_lags - 1)
        head += GROUP
        if head >= block:
            ring[: n_lags + GROUP] = ring[head : head + n_lags + GROUP]
            ring[n_lags + GROUP :] = 0.0
            head = 0
    rail.head[0] = head
    state[0, S_U], state[0, S_D], state[0, S_G], state[0, S_CARRY] = u_prev, d_prev, g_prev, carry
    state[0, S_Y_MODES], state[0, S_A_MODES], state[0, S_RIG_A], state[0, S_RIG_B] = (
        y_modes,
        a_modes,
        rig_a,
        rig_b,
    )
    return lost


# ----------------------------------------------------------------------------------------
# Harmonic engine

# rows of the bank array B (one column per pole)
B_S_RE = 0  # state s
B_S_IM = 1
B_L_RE = 2  # pole a
B_L_IM = 3
B_W_RE = 4  # weighted residue w r
B_W_IM = 5
B_PH_RE = 6  # phasor psi^m of the pole's current input
B_PH_IM = 7
B_RT_RE = 8  # its advance per sample, exp(2 pi i m v dt / d)
B_RT_IM = 9
B_SEL = 10  # 0: input F (m = 0); 1: blend F (m >= 1)
B_HARM = 11  # harmonic m (for the exact phasor reset)
N_B = 12
# rows of the group index array Q (one column per group: the poles of one receiver fed by
# one source)
Q_LO = 0  # first pole
Q_HI = 1  # one past the last
Q_RECV = 2  # wheel whose rail displacement it adds to
Q_SRC = 3  # wheel whose force feeds it
Q_DELAY = 4  # samples between that force and its input
N_Q = 5
# rows of the cross-head index array X (one column per ordered pair of wheels)
X_RECV = 0  # wheel whose rail displacement it adds to
X_SRC = 1  # wheel whose force feeds it
X_ON = 2  # first lag (>= GROUP)
X_LEN = 3  # one past the last lag
N_X = 4


@njit(cache=True, inline="always", fastmath={"contract", "reassoc"})
def _group(bk, lo, hi, a0, a1):
    """Poles lo..hi of ``bk`` (rows B_*): input ``u = (a0 or a1) psi``, ``s <- a s + u``,
    ``psi <- psi rot``; returns sum Re(w s). One loop over all harmonics of a group keeps the
    loop long enough to vectorise well."""
    acc = 0.0
    da = a1 - a0
    for p in range(uint64(lo), uint64(hi)):  # unsigned: no negative-index wraparound, so it vectorises
        amp = a0 + bk[B_SEL, p] * da
        ur = amp * bk[B_PH_RE, p]
        ui = amp * bk[B_PH_IM, p]
        x, y = bk[B_S_RE, p], bk[B_S_IM, p]
        xr = bk[B_L_RE, p] * x - bk[B_L_IM, p] * y + ur
        yr = bk[B_L_RE, p] * y + bk[B_L_IM, p] * x + ui
        bk[B_S_RE, p] = xr
        bk[B_S_IM, p] = yr
        acc += bk[B_W_RE, p] * xr - bk[B_W_IM, p] * yr
        pr, pi = bk[B_PH_RE, p], bk[B_PH_IM, p]
        bk[B_PH_RE, p] = pr * bk[B_RT_RE, p] - pi * bk[B_RT_IM, p]
        bk[B_PH_IM, p] = pr * bk[B_RT_IM, p] + pi * bk[B_RT_RE, p]
    return acc


@njit(cache=True)
def _reset_phasors(bk, lo, hi, theta):
    """Set the input phasors of poles lo..hi exactly: psi^m = exp(i m theta)."""
    for p in range(lo, hi):
        m = bk[B_HARM, p]
        bk[B_PH_RE, p] = np.cos(m * theta)
        bk[B_PH_IM, p] = np.sin(m * theta)


@njit(cache=True, inline="always")
def _x_row(pos, scale, rows):
    """Row and blend weight of a cross table (``rows`` source phases) at own-head row ``pos``."""
    p = min(pos * scale, rows * (1.0 - 1e-15))
    b = int(p)
    return b, p - b


@njit(cache=True, fastmath={"contract", "reassoc"})
def _late_tails(bk, qx, late, amp, theta_h, slot0, g0, n_t, tails):
    """tails[recv, t] = the sum of the ``late`` groups (those of active receivers) into each
    receiver at samples g0 + t, t < n_t, from inputs already in the rings (run_harmonic)."""
    hist_n = amp.shape[2]
    tails[:, :n_t] = 0.0
    for q in range(qx.shape[1]):
        if not late[q]:
            continue
        lo, hi, recv, src = qx[Q_LO, q], qx[Q_HI, q], qx[Q_RECV, q], qx[Q_SRC, q]
        d_slot = (slot0 - qx[Q_DELAY, q]) % hist_n
        for t in range(n_t):
            if (g0 + t) % PSI_RESET == 0:
                _reset_phasors(bk, lo, hi, theta_h[d_slot])
            tails[recv, t] += _group(bk, lo, hi, amp[0, src, d_slot], amp[1, src, d_slot])
            d_slot += 1
            if d_slot == hist_n:
                d_slot = 0


@njit(cache=True, fastmath={"contract", "reassoc"})
def run_harmonic(model, inp, head, banks, wheel, params, state, out, faults):
    """Advance the harmonic engine (N wheels) by ``inp.blend.shape[1]`` samples, a multiple of
    GROUP (and ``inp.index0`` a multiple of GROUP, so that no rounding depends on chunking).

    Rail at wheel a (railfit.py, docs/engine.md §4):
    ``y_r = ring_a[h] + carry_a + (lags inside the group) + c0(xi_a) F_a + sum over the groups
    of poles into a``.
    * Head (lags 0..K-1 of the wheel's own force): rows of ``head.table`` at the wheel's phase
      (``inp.pos_bin[a]``, rows blended linearly; during the ramp also with the bay average
      ``head.hbar`` by ``inp.blend``), scattered as in :func:`run_table`: lag 1 in the carry
      (``S_CARRY``), the lags inside a group of GROUP samples added directly, the rest of the
      group's lags added into the wheel's ring ``head.ring[a]`` in one pass (shifted back
      every B samples; the table has GROUP zero columns after lag K - 1).
    * Other wheels' heads (columns of ``head.xindex``, rows X_*): the table ``head.xtable[c]``
      (rows: the source phases of wheel X_SRC, a wrap row, the bay average, a zero row) of lags X_ON
      to X_LEN - 1 scattered like the own head into the ring of wheel X_RECV; X_ON >= GROUP,
      so no lag falls inside the group. The rings are B + max(K, X_LEN) + GROUP long
      (``head.index`` = (h, B)).
    * Pole groups (columns of ``banks.index``, rows Q_*): group q feeds its poles (columns of
      ``banks.poles``, rows B_*) from wheel Q_SRC with the input of Q_DELAY samples ago (K for
      the wheel's own tail, 1 for another wheel): for a pole of harmonic m, ``F`` (m = 0)
      or ``blend F psi^m`` (m >= 1), with the phasor ``psi = exp(2 pi i x_ref / d)`` of the
      reference (leading) position at that time (each wheel's phase offset is in its
      residues); ``s <- a s + u`` and ``sum Re(w s)`` is added to the rail displacement at
      wheel Q_RECV. The inputs are kept in rings of ``hist`` samples (``banks.amp[0]``:
      F, ``banks.amp[1]``: blend F, ``banks.theta``: the phase 2 pi x_ref / d).
    * Each pole carries its input phasor, advanced per sample and set exactly from the phase
      history every PSI_RESET samples of absolute index.
    Wheels and contact as in :func:`run_table`, the start-up blend per wheel
    (``inp.blend[a]``: a wheel switched on later ramps from its own start). Only the wheels
    with ``inp.active[a]`` are stepped (with the groups into them and the heads between them:
    a coupling never joins an active and an inactive wheel); an inactive wheel's state and
    outputs are left as they are. Support faults (``faults``, faultkernels.FaultArrays; none
    when it has no rows) add their force at the wheels and their same-sample compliance to
    each wheel's solve, their rings sharing the wheels' head. Returns the number of samples
    without contact (over all wheels)."""
    # arrays are taken out of the tuples once: each access in the loop would count a reference
    n_w = params.shape[0]
    n = inp.blend.shape[1]
    ring, table, hbar = head.ring, head.table, head.hbar
    o_force, o_rail, o_wheel, o_delta = out.force, out.rail, out.wheel, out.delta
    start, rigid_scale = wheel.start, wheel.rigid_scale
    pos_bin, rough, blend, theta, active = inp.pos_bin, inp.rough, inp.blend, inp.theta, inp.active
    bk, qx, amp, theta_h = banks.poles, banks.index, banks.amp, banks.theta
    z = wheel.modes
    xtable, xindex = head.xtable, head.xindex
    n_x = xindex.shape[1]
    x_rows = xtable.shape[1] - 3
    x_scale = x_rows / (table.shape[0] - 1)  # cross-table rows per own-head row
    k_head = hbar.size
    h, block = head.index[0], head.index[1]
    keep = ring.shape[1] - block  # ring samples carried over at a shift
    hist_n = amp.shape[2]
    n_groups = qx.shape[1]
    f_w2f, f_f2w, f_ff, f_x0, f_law, f_pad, f_bal = (
        faults.w2f, faults.f2w, faults.ff, faults.x0, faults.law, faults.pad, faults.bal
    )  # fmt: skip
    f_state, f_ring, f_acc, f_coef = faults.state, faults.ring, faults.acc, faults.coef
    f_rows, f_wts, f_mode, f_x, f_out = faults.rows, faults.wts, faults.mode, faults.x, faults.out
    f_step, f_dt, f_near = faults.step[0], faults.dt, faults.near
    f_sring, f_chat, f_sfwd, f_sinv, f_swts = faults.sring, faults.chat, faults.sfwd, faults.sinv, faults.swts
    f_lam, f_wres, f_fres, f_fpin, f_wpin = faults.lam, faults.wres, faults.fres, faults.fpin, faults.wpin
    f_fstate, f_wstate = faults.fstate, faults.wstate
    f_ffres, f_cres, f_bstate, f_bpin = faults.ffres, faults.cres, faults.bstate, faults.bpin
    n_f = f_law.shape[0]
    live = False  # the faults take part in this sample (faultkernels.begin)
    y_tail = np.zeros(n_w)
    b_wheel = np.empty(n_w)
    for a in range(n_w):
        b_wheel[a] = wheel_gain(z, start[a], start[a + 1])
    rows = np.empty((n_w, GROUP), np.int64)
    wa = np.empty((n_w, GROUP))  # weight of row b
    wb = np.empty((n_w, GROUP))  # weight of row b + 1
    fs = np.empty((n_w, GROUP))
    ca = np.empty(GROUP)
    cb = np.empty(GROUP)
    xrows = np.empty(GROUP, np.int64)
    g0 = inp.index0
    slot = g0 % hist_n
    lost = 0
    # groups fed at least `span` samples late are run `span` samples at a time ahead of the
    # samples they feed, in a loop of their own; the others sample by sample
    span = GROUP * (k_head // GROUP)
    late = np.zeros(n_groups, np.bool_)
    run = np.zeros(n_groups, np.bool_)  # the groups of active receivers
    for q in range(n_groups):
        run[q] = active[qx[Q_RECV, q]] != 0
        late[q] = run[q] and qx[Q_DELAY, q] >= span
    tails = np.zeros((n_w, span))
    for i0 in range(0, n, GROUP):
        group_live = False
        t0 = i0 % span
        if t0 == 0:
            _late_tails(bk, qx, late, amp, theta_h, slot, g0 + i0, min(span, n - i0), tails)
        for k in range(GROUP):
            i = i0 + k
            g = g0 + i
            theta_h[slot] = theta[i]
            # tails of every receiver from the delayed inputs
            for a in range(n_w):
                y_tail[a] = tails[a, t0 + k]
            for q in range(n_groups):
                if late[q] or not run[q]:
                    continue
                d_slot = slot - qx[Q_DELAY, q]
                if d_slot < 0:
                    d_slot += hist_n
                src = qx[Q_SRC, q]
                if g % PSI_RESET == 0:
                    _reset_phasors(bk, qx[Q_LO, q], qx[Q_HI, q], theta_h[d_slot])
                y_tail[qx[Q_RECV, q]] += _group(
                    bk, qx[Q_LO, q], qx[Q_HI, q], amp[0, src, d_slot], amp[1, src, d_slot]
                )
            if n_f:
                live = fk.begin(
                    f_w2f, f_x0, f_step, f_law, f_pad, f_bal, f_state, f_coef, f_ff, f_ring, f_acc,
                    f_mode, f_x, i, g, active, f_dt, f_sring, f_sinv, h + k, f_fstate, f_wstate, f_bstate,
                )  # fmt: skip
                group_live |= live
            for a in range(n_w):
                if not active[a]:
                    continue
                s = blend[a, i]
                ramp = blend[a, i0] < 1.0
                pos = pos_bin[a, i]
                b = int(pos)
                w = pos - b
                rows[a, k] = b
                wa[a, k] = 1.0 - w
                wb[a, k] = w
                c0 = (1.0 - w) * table[b, 0] + w * table[b + 1, 0]
                if ramp:
                    c0 = s * c0 + (1.0 - s) * hbar[0]
                y_pred = ring[a, h + k] + state[a, S_CARRY] + y_tail[a]
                if live:
                    dy, dc = fk.wheel_terms(f_w2f, f_x0, f_step, f_coef, f_ring, f_acc, h + k, f_x[a, i])
                    y_pred += dy
                    c0 += dc
                if not ramp:
                    for j in range(k - 1):  # lags >= 2 that fall inside the group
                        lag = k - j
                        y_pred += fs[a, j] * (
                            wa[a, j] * table[rows[a, j], lag] + wb[a, j] * table[rows[a, j] + 1, lag]
                        )
                y_w = rigid_scale[a] * state[a, S_RIG_B] - state[a, S_Y_MODES] + params[a, P_Y_W_CONST]
                p0 = params[a, P_PRELOAD]
                c_wheel = params[a, P_C_WHEEL]
                f, delta, u_, d_, g_ = _solve(
                    model,
                    params[a, P_DELTA_REF] + y_w - y_pred + rough[a, i],
                    c0 + c_wheel,
                    params[a, P_C_H],
                    params[a, P_K_H],
                    params[a, P_DELTA0],
                    p0,
                    state[a, S_U],
                    state[a, S_D],
                    state[a, S_G],
                )
                state[a, S_U], state[a, S_D], state[a, S_G] = u_, d_, g_
                if f == 0.0 and model == HERTZ:
                    lost += 1
                if live:
                    fk.wheel_force(
                        f_w2f, f_x0, f_step, f_ring, f_acc, f_rows, f_wts, h + k, k, a, f_x[a, i], f
                    )
                fs[a, k] = f
                o_force[a, i] = f
                o_rail[a, i] = y_pred + c0 * f
                o_wheel[a, i] = y_w - c_wheel * f
                o_delta[a, i] = delta
                c1 = (1.0 - w) * table[b, 1] + w * table[b + 1, 1]
                if ramp:
                    c1 = s * c1 + (1.0 - s) * hbar[1]
                    _axpy3(
                        ring[a, h + k + 2 : h + k + k_head],
                        f * s * (1.0 - w),
                        table[b, 2:k_head],
                        f * s * w,
                        table[b + 1, 2:k_head],
                        f * (1.0 - s),
                        hbar[2:k_head],
                    )
                state[a, S_CARRY] = c1 * f
                amp[0, a, slot] = f
                amp[1, a, slot] = s * f
                state[a, S_Y_MODES] = state[a, S_A_MODES] + b_wheel[a] * f
                state[a, S_RIG_A] += p0 - f
                state[a, S_RIG_B] += state[a, S_RIG_A]
                state[a, S_A_MODES] = _advance_modes(z, start[a], start[a + 1], f)
            if live:
                fk.finish(
                    f_f2w, f_ff, f_near, f_x0, f_step, f_law, f_pad, f_bal, f_state, f_coef, f_ring,
                    f_acc, f_rows, f_wts, f_x, f_out, f_dt, h + k, k, i, ring, active, f_sring,
                    f_chat, f_sfwd, f_swts,
                )  # fmt: skip
            slot += 1
            if slot == hist_n:
                slot = 0
        hh = h + GROUP
        for a in range(n_w):  # the group's remaining lags into the rings (run_table)
            if active[a] and not blend[a, i0] < 1.0:
                for k in range(GROUP - 1):
                    lag = GROUP - k
                    ring[a, hh] += fs[a, k] * (
                        wa[a, k] * table[rows[a, k], lag] + wb[a, k] * table[rows[a, k] + 1, lag]
                    )
                for k in range(GROUP):
                    ca[k] = fs[a, k] * wa[a, k]
                    cb[k] = fs[a, k] * wb[a, k]
                _scatter(ring[a], hh, table, rows[a], ca, cb, 1, k_head - 1)
        # the other wheels' heads, ramp or not (lags >= GROUP: no terms inside the group); during
        # the source's ramp the rows are blended with the bay average (the last row) as the own head's
        for c in range(n_x):
            a, b_src = xindex[X_RECV, c], xindex[X_SRC, c]
            if not active[a]:
                continue
            lo, hi = xindex[X_ON, c] - GROUP, xindex[X_LEN, c] - 1
            for k in range(GROUP):
                bx, w = _x_row(pos_bin[b_src, i0 + k], x_scale, x_rows)
                xrows[k] = bx
                s = blend[b_src, i0 + k]
                ca[k] = fs[b_src, k] * s * (1.0 - w)
                cb[k] = fs[b_src, k] * s * w
            _scatter(ring[a], hh, xtable[c], xrows, ca, cb, lo, hi)
            if blend[b_src, i0] < 1.0:
                for k in range(GROUP):
                    xrows[k] = x_rows + 1
                    ca[k] = fs[b_src, k] * (1.0 - blend[b_src, i0 + k])
                    cb[k] = 0.0
                _scatter(ring[a], hh, xtable[c], xrows, ca, cb, lo, hi)
        if group_live:
            fk.group_pass(
                f_w2f, f_f2w, f_ff, f_ring, f_rows, f_wts, hh, ring, f_sring, f_chat, f_swts, f_lam,
                f_wres, f_fres, f_fstate, f_wstate, f_fpin, f_wpin, f_ffres, f_cres, f_bstate, f_bpin,
            )  # fmt: skip
        h += GROUP
        if h >= block:
            for a in range(n_w):
                ring[a, :keep] = ring[a, h : h + keep]
                ring[a, keep:] = 0.0
            if n_f:
                fk.shift(f_ring, h, keep)
                fk.shift(f_sring, h, keep)
            h = 0
    head.index[0] = h
    return lost


# ----------------------------------------------------------------------------------------
# Signals


@njit(cache=True, fastmath={"contract"})
def derivatives(y, d1, d2, scale1, scale2, out_v, out_a):
    """Central-difference FIRs: out_v[i] = scale1 sum_k d1[k] y[i + k], likewise out_a with d2
    (``y`` has len(out) + len(d1) - 1 samples)."""
    n = out_v.size
    out_v[:] = 0.0
    out_a[:] = 0.0
    for k in range(d1.size):
        c1 = scale1 * d1[k]
        c2 = scale2 * d2[k]
        for i in range(n):
            out_v[i] += c1 * y[i + k]
            out_a[i] += c2 * y[i + k]
