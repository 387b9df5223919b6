"""The numba kernels that build tables and run the fixed sensors (compiled once, cached on
disk; the engines' per-sample loops are in :mod:`rollnoise_core.kernels`).

Tables (greens.py): :func:`green_row` -- one row of a moving-point Green's function table of
the periodic track; :func:`moving_free_table` -- the same for the continuously supported rail.

Sensors (trackside.py): :func:`scatter_sensor` -- a fixed point's response to the moving
wheel forces, scattered from its table into a ring, as the table engine scatters;
:func:`scatter_poles` -- the same in the pole form (exact heads, a pole tail), for all the
points of one table at once;
:func:`fir_valid` -- the stage's direct-form filters; :func:`fir_every` -- every n-th output
of one (the force decimator).
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

from .kernels import GROUP, _scatter

# ----------------------------------------------------------------------------------------
# Moving-point Green's function tables


@njit(cache=True, fastmath={"contract"})
def _green_lag(a, b, c, pa, pb, pc, f, g, d, term):
    """One lag of green_row: returns sum Re(a pa + b pb + c pc) and advances pa *= f, pb *= g,
    pc *= d (complex arrays, which the compiler vectorises). The terms are summed in four
    interleaved partial sums in a fixed order, combined as (s0 + s1) + (s2 + s3), without
    reassociation: a sum the compiler had vectorised by itself gave tables whose last bits
    depended on whether the process had compiled the kernel or loaded it from numba's cache, and
    the pole fit built on the table turned that 1e-12 into other poles (docs/engine.md §2.1)."""
    n = a.size
    for t in range(n):
        term[t] = (a[t] * pa[t] + b[t] * pb[t] + c[t] * pc[t]).real
        pa[t] *= f[t]
        pb[t] *= g[t]
        pc[t] *= d[t]
    s0 = s1 = s2 = s3 = 0.0
    for t in range(0, n - n % 4, 4):
        s0 += term[t]
        s1 += term[t + 1]
        s2 += term[t + 2]
        s3 += term[t + 3]
    for t in range(n - n % 4, n):
        s0 += term[t]
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, nogil=True)
def green_row(x0, j0, xi, step, spacing, m_lo, k, amp, p, q, w, rot, out):
    """One row of a moving Green's function table, by recurrence along the lag:

    ``out[j] = sum_f w_f Re(G(x_j, xi, w_f) exp(i w_f (j + j0) dt))``, ``x_j = x0 + j step``, with the
    field of the infinite periodic track in the form of track.PeriodicTrack
    ``G(x, xi) = sum_i amp_i exp(-i k_i |x - xi|) + p[m, i] exp(-i k_i eta) + q[m, i] exp(-i k_i (d - eta))``
    for x in bay m (``eta = x - m d``; row ``m - m_lo`` of p, q). Shapes: k, amp (2, nf);
    p, q (n_bays, 2, nf); w, rot (nf,) with rot = exp(i w_f dt); step >= 0. The phasors (the
    plane waves times exp(i w j dt)) are advanced by one complex multiplication per lag and
    by one more at each bay crossing (eta -> eta - d); they are set exactly at j = 0 and
    where the receiver passes the source. Releases the GIL (rows are built on threads)."""
    nf = w.size
    n = 2 * nf
    ahead, behind = np.empty(n, np.complex128), np.empty(n, np.complex128)  # exp(-+i k step) rot
    cross, uncross = np.empty(n, np.complex128), np.empty(n, np.complex128)  # exp(+-i k d)
    for i in range(2):
        for f in range(nf):
            t = i * nf + f
            e = np.exp(-1j * k[i, f] * step)
            ahead[t], behind[t] = e * rot[f], rot[f] / e
            cross[t] = np.exp(1j * k[i, f] * spacing)
            uncross[t] = 1.0 / cross[t]
    a, b, c = np.empty(n, np.complex128), np.empty(n, np.complex128), np.empty(n, np.complex128)
    pa, pb, pc = np.empty(n, np.complex128), np.empty(n, np.complex128), np.empty(n, np.complex128)
    d = ahead
    term = np.empty(n)
    for i in range(2):
        for f in range(nf):
            c[i * nf + f] = w[f] * amp[i, f]
    bay = -(1 << 62)
    side = 0
    for j in range(out.size):
        x = x0 + j * step
        m = int(np.floor(x / spacing))
        s = 1 if x >= xi else -1
        if s != side:  # start, or the receiver passes the source: every phasor set exactly
            eta = x - m * spacing
            r = abs(x - xi)
            for i in range(2):
                for f in range(nf):
                    t = i * nf + f
                    e_j = np.exp(1j * (np.angle(rot[f]) * (j + j0)))
                    kk = k[i, f]
                    pa[t] = np.exp(-1j * kk * eta) * e_j
                    pb[t] = np.exp(-1j * kk * (spacing - eta)) * e_j
                    pc[t] = np.exp(-1j * kk * r) * e_j
            d = ahead if s > 0 else behind
        elif m != bay:  # next bay: eta -> eta - d
            for _ in range(m - bay):
                for t in range(n):
                    pa[t] *= cross[t]
                    pb[t] *= uncross[t]
        if m != bay or s != side:
            for i in range(2):
                for f in range(nf):
                    t = i * nf + f
                    a[t] = w[f] * p[m - m_lo, i, f]
                    b[t] = w[f] * q[m - m_lo, i, f]
            bay, side = m, s
        out[j] = _green_lag(a, b, c, pa, pb, pc, ahead, behind, d, term)


@njit(cache=True)
def moving_free_table(offset, j0, step, n_lags, k, amp, weights, rot):
    """h[j] = sum_k weights[k] Re(g(offset + j step, w_k) exp(i w_k (j + j0) dt)) for the continuously
    supported rail, ``g(x) = sum_i amp_i exp(-i k_i |x|)`` (no supports, so no dependence on the
    source phase). Shapes: k, amp (2, nf); weights, rot (nf,). The distance phasors are set
    exactly at j = 0 and where the receiver passes the source."""
    nf = weights.size
    out = np.zeros(n_lags)
    free = np.empty((2, nf), np.complex128)
    d_free = np.empty((2, nf), np.complex128)
    e = np.empty(nf, np.complex128)
    for f in range(nf):
        e[f] = np.exp(1j * np.angle(rot[f]) * j0)
    side = 0
    for j in range(n_lags):
        x = offset + j * step
        s = 1 if x >= 0.0 else -1
        if s != side:
            for i in range(2):
                for f in range(nf):
                    free[i, f] = np.exp(-1j * k[i, f] * abs(x))
                    d_free[i, f] = np.exp(-1j * k[i, f] * step * s)
            side = s
        acc = 0.0
        for f in range(nf):
            g = amp[0, f] * free[0, f] + amp[1, f] * free[1, f]
            acc += weights[f] * (g.real * e[f].real - g.imag * e[f].imag)
            e[f] *= rot[f]
            free[0, f] *= d_free[0, f]
            free[1, f] *= d_free[1, f]
        out[j] = acc
    return out


# ----------------------------------------------------------------------------------------
# Trackside sensors

SENSOR_BLOCK = 8192  # a sensor ring is shifted back every this many samples


@njit(cache=True)
def fir_valid(buf, taps_reversed, out):
    """``out[c, i] = sum_k taps_reversed[k] buf[c, i + k]``, k ascending (the valid part of the
    convolution of each row of ``buf`` with the taps): every output is the same sum of its own
    window in the same order, so a stream filtered in chunks of any size gives the same bits.
    Shapes: buf (n_c, n + taps - 1), out (n_c, n)."""
    n_c, n_out = out.shape
    for c in range(n_c):
        for i in range(n_out):
            out[c, i] = 0.0
        for k in range(taps_reversed.size):
            hk = taps_reversed[k]
            for i in range(n_out):
                out[c, i] += hk * buf[c, i + k]


@njit(cache=True)
def fir_every(buf, taps_reversed, first, stride, out):
    """The outputs ``first, first + stride, ...`` of :func:`fir_valid` (the same sums in the
    same order, so the same bits): ``out[c, i] = sum_k taps_reversed[k] buf[c, first + i stride + k]``,
    k ascending, on the input split into its ``stride`` phases (contiguous, so that the loop
    over i vectorises). Shapes: buf (n_c, m), out (n_c, n), ``first + (n - 1) stride + taps <= m``."""
    n_c, n_out = out.shape
    m = buf.shape[1]
    taps = taps_reversed.size
    span = n_out + (taps + stride - 1) // stride
    phase = np.zeros((stride, span))
    for c in range(n_c):
        for p in range(stride):
            for i in range(span):
                j = first + p + i * stride
                phase[p, i] = buf[c, j] if j < m else 0.0
        for i in range(n_out):
            out[c, i] = 0.0
        for k in range(taps):
            hk = taps_reversed[k]
            p = k % stride
            o = k // stride
            for i in range(n_out):
                out[c, i] += hk * phase[p, o + i]


# The helpers of the sensor kernels are compiled apart without the runtime's reference counts
# (``_nrt=False``: they allocate nothing), not inlined: inlined, each call counted its array
# arguments up and down, atomically, per wheel, point and group of samples.


@njit(cache=True, _nrt=False)
def _group_position(force, pos, a, g0, x0, step, rows, ca, cb) -> bool:
    """The table rows of wheel ``a``'s group of GROUP samples from ``g0`` (row ``floor((pos -
    x0) / step)``, not clipped; blended linearly) and its forces split onto them: ``rows``,
    ``ca`` (row b, weight 1 - w), ``cb`` (row b + 1, weight w). False when every force is zero
    (a resting support fault, a wheel off the rail): the group then counts for nothing."""
    if (
        force[a, g0] == 0.0
        and force[a, g0 + 1] == 0.0
        and force[a, g0 + 2] == 0.0
        and force[a, g0 + 3] == 0.0
    ):
        return False
    for k in range(GROUP):
        r = (pos[a, g0 + k] - x0) / step
        b = np.floor(r)
        w = r - b
        rows[k] = int(b)
        ca[k] = force[a, g0 + k] * (1.0 - w)
        cb[k] = force[a, g0 + k] * w
    return True


@njit(cache=True, _nrt=False)
def _group_rows(force, pos, a, g0, x0, step, n_rows, rows, ca, cb) -> bool:
    """:func:`_group_position` on one point's table of ``n_rows`` rows: False also when a
    position lies off them (``0 <= r < n_rows - 1`` fails)."""
    if not _group_position(force, pos, a, g0, x0, step, rows, ca, cb):
        return False
    for k in range(GROUP):
        if not 0 <= rows[k] < n_rows - 1:
            return False
    return True


@njit(cache=True, nogil=True)
def scatter_sensor(table, x0, step, onset, ring, head, force, pos, out):
    """Advance a fixed sensor (trackside.py) by ``force.shape[1]`` samples, a multiple of
    GROUP: for every wheel and group of GROUP samples whose positions ``pos`` [m] lie on the
    table (row r at ``x0 + r step``; rows blended linearly), the group's forces times their
    rows are added into the ring of future sensor values from the rows' onset lag on, as
    :func:`run_table` scatters (``table`` has GROUP zero columns before lag 0 and after the
    last lag, and a zero last row); ``out`` gets the completed values."""
    n_w, n = force.shape
    n_rows = table.shape[0] - 1
    n_lags = table.shape[1] - 2 * GROUP
    keep = n_lags + 2 * GROUP
    block = ring.size - keep
    h = head[0]
    rows = np.empty(GROUP, np.int64)
    ca = np.empty(GROUP)
    cb = np.empty(GROUP)
    for g0 in range(0, n, GROUP):
        for a in range(n_w):
            if not _group_rows(force, pos, a, g0, x0, step, n_rows, rows, ca, cb):
                continue
            lo = n_lags
            for k in range(GROUP):
                lo = min(lo, onset[rows[k]], onset[rows[k] + 1])
            if lo < n_lags:
                _scatter(ring, h, table, rows, ca, cb, lo, n_lags + GROUP)
        for k in range(GROUP):
            out[g0 + k] = ring[h + k]
        h += GROUP
        if h >= block:
            ring[:keep] = ring[h : h + keep]
            ring[keep:] = 0.0
            h = 0
    head[0] = h


@njit(cache=True, nogil=True)
def scatter_poles(
    head, base, res, lam, rel0, step, bay_rows, fhead, fbase, fres, ring, pring, state, where, force, pos, out
):
    """Advance the points of one sensor table in the pole form (trackside.py, ``form="poles"``)
    by ``force.shape[1]`` samples, a multiple of GROUP (= 4). For point m:

        y_m[n] = sum_k sum_{j < H} F_k[n - base[r] - j] head[r, 3 + j]  +  sum_p Re s_mp[n],
        s_mp[n] = lam_p s_mp[n - 1] + sum_k R_p(r) F_k[n - base[r] - H],

    row r's exact head covering lags ``base[r] .. base[r] + H - 1`` and its tail from lag
    ``D_r = base[r] + H`` on being ``Re sum_p R_p(r) lam_p^(lag - D_r)``, r the row of wheel k at
    the force's sample: ``(pos - rel0) / step - bay_rows[m]`` (the points of a table lie whole
    bays apart, so the rows and weights of a wheel are computed once for all), rows r, r + 1
    weighted ``1 - w``, ``w``, each with its own lags (:func:`_group_position`, once per wheel
    and group). A wheel's group of GROUP samples counts for a point only when all its rows lie
    on the table (``0 <= r < n_rows - 1``). When the group's
    rows share one base (the rule: rows are 1.7 cm apart and bases change every few rows), its
    heads are added in one pass and its pole inputs in another; otherwise per sample and row.
    The last F sources of ``force`` are fixed (the correction forces of support faults): their
    rows come blended once (fixedsources.blended_rows: ``fhead``, ``fbase``, ``fres``), and
    their positions are not read.

    Shapes and constraints: head (n_rows, H + 6) float32: three zero columns, the H lags,
    three zero columns; base (n_rows,) int64, ``0 <= base[r] <= n_lags - H``, H >= GROUP; res
    (n_rows, 2 S) float32, the real parts of the S residues then the imaginary parts; lam
    (2 S,) float64 likewise; bay_rows (P,) int64; ring (P, SENSOR_BLOCK + A) the heads' future
    values, shifted back every SENSOR_BLOCK samples, A >= max(base) + H + E + GROUP the lags
    written ahead (E >= 2 GROUP); pring (P, M * 2 S) float64 the poles' future inputs, M a
    power of two >= A, circular; state (P, 2 S) the pole states; where [ring head, sample count
    mod M], shared by the points. ``out`` (P, n)
    gets the completed values. Every sum runs in a fixed order, so the result does not depend on
    the chunking, nor on which points share a call. fhead (F, P, HF + 6) float32, fbase (F, P)
    int64 (-1: off the point's rows), fres (F, P, 2 S) float32; E >= HF - H + 3."""
    n_src, n = force.shape
    n_fixed = fhead.shape[0]
    n_w = n_src - n_fixed
    hf = fhead.shape[2] - 6
    n_p = bay_rows.size
    n_rows = head.shape[0]
    lo = rel0 + step * (bay_rows.min() - 1)  # a row beyond every point's rows
    hi = rel0 + step * (bay_rows.max() + n_rows)
    hl = head.shape[1] - 6
    s2 = lam.size
    ns = s2 // 2
    mask = pring.shape[1] // s2 - 1
    keep = ring.shape[1] - SENSOR_BLOCK
    h = where[0]
    t = where[1]
    at = np.empty(GROUP, np.int64)
    rows = np.empty(GROUP, np.int64)
    ca = np.empty(GROUP)
    cb = np.empty(GROUP)
    for g0 in range(0, n, GROUP):
        for a in range(n_w):
            if not (lo <= pos[a, g0] < hi and lo <= pos[a, g0 + GROUP - 1] < hi):
                continue  # off every point's rows (most wheels of a long train): no division
            if not _group_position(force, pos, a, g0, rel0, step, at, ca, cb):
                continue
            for m in range(n_p):
                on = True
                for k in range(GROUP):
                    rows[k] = at[k] - bay_rows[m]
                    on = on and 0 <= rows[k] < n_rows - 1
                if on:
                    _point_group(head, base, res, ring, pring, m, h, t, mask, hl, s2, rows, ca, cb)
        for f in range(n_fixed):
            a = n_w + f
            if (
                force[a, g0] == 0.0
                and force[a, g0 + 1] == 0.0
                and force[a, g0 + 2] == 0.0
                and force[a, g0 + 3] == 0.0
            ):
                continue  # a resting fault
            for m in range(n_p):
                if fbase[f, m] >= 0:
                    _fixed_group(
                        fhead,
                        fres,
                        ring,
                        pring,
                        f,
                        m,
                        h + fbase[f, m],
                        t + fbase[f, m] + hf,
                        mask,
                        force,
                        a,
                        g0,
                    )
        nsu = uint64(ns)
        for m in range(n_p):  # indexed in two dimensions: a row's view costs two reference counts
            for i in range(GROUP):  # the pole states, vectorised over the poles (unsigned indices)
                q = uint64(((t + i) & mask) * s2)
                for p in range(nsu):
                    sr, si = state[m, p], state[m, nsu + p]
                    lr, li = lam[p], lam[nsu + p]
                    state[m, p] = lr * sr - li * si + pring[m, q + p]
                    state[m, nsu + p] = lr * si + li * sr + pring[m, q + nsu + p]
                for p in range(uint64(s2)):
                    pring[m, q + p] = 0.0
                y0, y1, y2, y3 = 0.0, 0.0, 0.0, 0.0  # sum_p Re s_p in four lanes, in a fixed order
                for p in range(0, ns, 4):
                    y0 += state[m, p]
                    y1 += state[m, p + 1]
                    y2 += state[m, p + 2]
                    y3 += state[m, p + 3]
                out[m, g0 + i] = ring[m, h + i] + ((y0 + y1) + (y2 + y3))
        h += GROUP
        t = (t + GROUP) & mask
        if h >= SENSOR_BLOCK:
            for m in range(n_p):
                ring[m, :keep] = ring[m, h : h + keep]
                ring[m, keep:] = 0.0
            h = 0
    where[0] = h
    where[1] = t


@njit(cache=True, _nrt=False)
def _point_group(head, base, res, ring, pring, m, h, t, mask, hl, s2, rows, ca, cb):
    """One wheel's group of GROUP samples into point m's rings (:func:`scatter_poles`; the
    rings indexed in two dimensions, without row views and their reference counts)."""
    bs = base[rows[0]]
    common = True
    for i in range(GROUP):
        common = common and base[rows[i]] == bs and base[rows[i] + 1] == bs
    if common:
        _group_head(ring, m, uint64(h + bs), head, rows, ca, cb, uint64(hl + 3))
        _group_tail(pring, m, uint64(t + bs + hl), uint64(mask), res, rows, ca, cb)
        return
    for i in range(GROUP):
        for side in range(2):
            rr = rows[i] + side
            c = cb[i] if side else ca[i]
            at = uint64(h + i + base[rr])
            for j in range(uint64(hl)):
                ring[m, at + j] += c * head[rr, j + uint64(3)]
            q = uint64(((t + i + base[rr] + hl) & mask) * s2)
            for p in range(uint64(s2)):
                pring[m, q + p] += c * res[rr, p]


@njit(cache=True, _nrt=False)
def _fixed_group(fhead, fres, ring, pring, f, m, at, t, mask, force, a, g0):
    """Fixed source f's group of GROUP samples from ``g0`` (its forces ``force[a]``) into point
    m's rings (:func:`scatter_poles`): its blended head from ring column ``at``, its pole inputs
    from slot ``t`` (mod M)."""
    f0, f1, f2, f3 = force[a, g0], force[a, g0 + 1], force[a, g0 + 2], force[a, g0 + 3]
    at = uint64(at)
    for p in range(uint64(fhead.shape[2] - 3)):  # sample i at lag p - i; zero columns around
        ring[m, at + p] += (
            f0 * fhead[f, m, p + uint64(3)]
            + f1 * fhead[f, m, p + uint64(2)]
            + f2 * fhead[f, m, p + uint64(1)]
            + f3 * fhead[f, m, p]
        )
    s2 = uint64(fres.shape[2])
    t, mask = uint64(t), uint64(mask)
    q0 = (t & mask) * s2
    q1 = ((t + uint64(1)) & mask) * s2
    q2 = ((t + uint64(2)) & mask) * s2
    q3 = ((t + uint64(3)) & mask) * s2
    for p in range(s2):  # one slot per loop (the slots do not overlap)
        pring[m, q0 + p] += f0 * fres[f, m, p]
    for p in range(s2):
        pring[m, q1 + p] += f1 * fres[f, m, p]
    for p in range(s2):
        pring[m, q2 + p] += f2 * fres[f, m, p]
    for p in range(s2):
        pring[m, q3 + p] += f3 * fres[f, m, p]


@njit(cache=True, _nrt=False)
def _group_head(ring, m, at, head, rows, ca, cb, n):
    """ring[m, at + p] += sum_i ca_i head[r_i, 3 + p - i] + cb_i head[r_i + 1, 3 + p - i],
    0 <= p < n (sample i of the group at lag p - i; zero columns around the lags)."""
    r0, r1, r2, r3 = uint64(rows[0]), uint64(rows[1]), uint64(rows[2]), uint64(rows[3])
    o = uint64(1)
    a0, a1, a2, a3 = ca[0], ca[1], ca[2], ca[3]
    b0, b1, b2, b3 = cb[0], cb[1], cb[2], cb[3]
    for p in range(n):
        ring[m, at + p] += (
            a0 * head[r0, p + uint64(3)]
            + b0 * head[r0 + o, p + uint64(3)]
            + a1 * head[r1, p + uint64(2)]
            + b1 * head[r1 + o, p + uint64(2)]
            + a2 * head[r2, p + uint64(1)]
            + b2 * head[r2 + o, p + uint64(1)]
            + a3 * head[r3, p]
            + b3 * head[r3 + o, p]
        )


@njit(cache=True, _nrt=False)
def _group_tail(pring, m, t, mask, res, rows, ca, cb):
    """The pole inputs of a group with one delay: point m's slot ``t + i`` (mod M) gets
    ``ca_i res[r_i] + cb_i res[r_i + 1]``."""
    s2 = uint64(res.shape[1])
    r0, r1, r2, r3 = uint64(rows[0]), uint64(rows[1]), uint64(rows[2]), uint64(rows[3])
    o = uint64(1)
    a0, a1, a2, a3 = ca[0], ca[1], ca[2], ca[3]
    b0, b1, b2, b3 = cb[0], cb[1], cb[2], cb[3]
    q0 = (t & mask) * s2
    q1 = ((t + uint64(1)) & mask) * s2
    q2 = ((t + uint64(2)) & mask) * s2
    q3 = ((t + uint64(3)) & mask) * s2
    for p in range(s2):  # one slot per loop (the slots do not overlap)
        pring[m, q0 + p] += a0 * res[r0, p] + b0 * res[r0 + o, p]
    for p in range(s2):
        pring[m, q1 + p] += a1 * res[r1, p] + b1 * res[r1 + o, p]
    for p in range(s2):
        pring[m, q2 + p] += a2 * res[r2, p] + b2 * res[r2 + o, p]
    for p in range(s2):
        pring[m, q3 + p] += a3 * res[r3, p] + b3 * res[r3 + o, p]
