"""Support faults inside the harmonic engine's sample loop (kernels.run_harmonic; design in
docs/engine.md §6).

A faulted support f at x_f is the periodic track plus a correction force Phi_f on the rail
at x_f, the healthy support's force minus the faulted one's: ``Phi = R_h(u_f) - R_f(u_f)``,
both computed by supports.py from the rail displacement u_f at the seat (R_h is the periodic
track's own support there, so a fault whose support behaves as a healthy one adds nothing).
The periodic track carries the rest, through three tables of its displacement response
(rows: source or receiver positions ``x0_f + r step``; lags at the engine rate):

* ``w2f[0, r, j]``: at x_f, j samples after a unit impulse at row r's position (the moving
  wheels feed u_f: scatter form, one row pair per wheel and sample);
* ``f2w[0, r, j]``: at the position a wheel at row r's position reaches j samples later,
  after an impulse at x_f (by reciprocity ``w2f`` read along the wheel's path);

  one table each for all faults (every support sits at bay phase 0; rows relative to x0_f);
* ``ff[f, g, j]``: at x_g after an impulse at x_f.

In the pole form (faultpoles.py) ``w2f``, ``f2w`` and ``ff`` hold only their heads, H lags, and
their tails from lag H are ``Re sum_p R_p(r) lam_p^(j - H)`` on poles shared by all three: each
fault keeps a state per pole fed by the wheels (``wres``) and by the other faults (``ffres``),
each wheel one fed by the faults (``fres``), and after each group the states advance and their
sum goes into the rings H samples on (:func:`_tails`); in the spatial form each bin's ring gets
its tail from states of its own (``cres``, ``bstate``). In the table form the pole arrays are
empty and the heads are the tables.

**The faults on each other** (``ff``) go one of two ways, whichever costs fewer multiply-adds
(faultengine.FaultSet): *direct*, one pass per pair within reach (``near``), or *spatial*: every
corrected support sits at a seat of the one periodic track, so ``ff`` depends only on the
supports' separation s (a Toeplitz matrix in the supports, symmetric: ``ff(s) = ff(-s)``). Embedded
in a circulant of N >= span + s_max supports it is diagonal in the spatial DFT over the
supports' indices: ``chat[k, j] = sum_s ff(s, j) cos(2 pi k s / N)`` is real, and per sample the
forces' DFT ``X_k = sum_f Phi_f exp(-2 pi i k s_f / N)`` (``sfwd``) is scattered into one complex
ring per bin k <= N/2 (``sring``: rows 2k and 2k + 1 its real and imaginary parts); the
displacement at fault g is ``sum_k Re(sinv[g, k] S_k)``, added into its ring at the start of the
sample (:func:`begin`). That is 2 multiply-adds per lag and bin against 1 per lag and pair: a
stretch of 20 varied supports has 400 pairs within reach and 20 bins.

Per sample (:func:`begin`, :func:`wheel_terms` and :func:`wheel_force` per wheel, :func:`finish`):
the support's affine law R = rho0 + rho1 u on its current branch gives the part of Phi_f
that the wheel's own same-sample force makes (``w2f`` at lag 0), so the wheel's contact
solve sees the fault's same-sample compliance; after all wheels the fault solves
``u_f = U_f + ff[f, f, 0] Phi_f`` with its law (switching the voided sleeper's branch where
the first one is inconsistent) and puts Phi_f into the wheels' rings and the faults' from
lag 1 on: the lags inside the group of GROUP samples at once, the rest after the group in one
pass (:func:`group_pass`, as the heads of kernels.py). Same-sample terms between two different
faults are left out (``ff[f, g, 0]``: zero at 0.545 m, ``faultengine.FaultSet.cross_lag0``).
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit, uint64

from . import supports as sp

GROUP = 4  # the samples whose later lags go into the rings in one pass (kernels.GROUP is this)

# x: (n_w, n) wheel positions [m] of the call; out: (2, n_f, n) the correction forces Phi and
# the faulted supports' forces R_f [N]
# rows (3, n_f, max(n_w, n_f), GROUP) int64 and wts (5, ...) float: the group's records for
# group_pass (wheel -> fault rows and their two weights, fault -> wheel likewise, fault ->
# fault: one row and weight); near: (n_f, n_f)
# bool, the pairs whose ff row is not zero (within the reach) that get a direct pass (none in
# the spatial form); the spatial form (module docstring): sring (2 n_b, ring length), chat
# (n_b, n_lags + GROUP), sfwd (2, n_b, n_f), sinv (2, n_f, n_b), swts (2 n_b, GROUP) the
# group's bin inputs (n_b = 0: the direct form)
# the pole form of w2f and f2w (faultpoles.py; S = 0 in the table form): lam (2 S,) the
# poles, real parts then imaginary parts, in four lanes; wres, fres (n_rows + 2, 2 S) their
# residues per row (zero rows last); fstate (n_f, 2 S), wstate (n_w, 2 S) the tails' states
# of the faults and of the wheels; fpin (n_f, GROUP, 2 S), wpin (n_w, GROUP, 2 S) a group's
# inputs; the faults on each other on the same poles: ffres (n_f, n_f + 2, 2 S) the direct
# pairs' residues, cres (n_b, 2 S) the bins' (spatial form), bstate (2 n_b, 2 S) and bpin
# (2 n_b, GROUP, 2 S) the bins' states and a group's inputs
FaultArrays = namedtuple(
    "FaultArrays",
    "w2f f2w ff x0 step law pad bal state ring acc coef rows wts mode x out dt near "
    "sring chat sfwd sinv swts lam wres fres fstate wstate fpin wpin ffres cres bstate bpin",
)
C_D0 = 0  # rho0_h - rho0_f
C_D1 = 1  # rho1_h - rho1_f
C_DEN = 2  # 1 - (rho1_h - rho1_f) ff[f, f, 0]
C_CLOSED = 3  # the faulted support's branch
C_S0H, C_S1H, C_S0F, C_S1F = 4, 5, 6, 7  # the sleepers' sigma0, sigma1: healthy, faulted
N_C = 8
M_IDLE = 0  # mode: the faults rest (begin)
M_NEAR = 1  # the last sample with a wheel within their reach
M_REST = 2  # samples without one after which they rest


# The functions take the arrays of FaultArrays one by one (run_harmonic takes them out of the
# tuple once): a field read from the tuple in the sample loop costs a reference count, 0.5 us
# per sample and fault, more than the arithmetic. For the same reason they are compiled apart
# without the runtime's reference counts (``_nrt=False``; they allocate nothing), not inlined:
# inlined, every call counted each array argument up and down, atomically, and those counts
# took a quarter of the run's samples with 23 corrected supports (docs/engine.md §6).


@njit(cache=True, _nrt=False)
def _row(x0, step, n_rows, f, x):
    """Row index and weight of position x in fault f's tables (-1: out of reach)."""
    pos = (x - x0[f]) / step
    if pos < 0.0 or pos >= n_rows - 1:
        return -1, 0.0
    b = int(pos)
    return b, pos - b


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _pass(ring, r, hh, table, t, rows, wts, i_row, i_a, f, a, n):
    """``ring[r, hh + p] += sum_k wts[i_a, f, a, k] table[t, rows_k, G + p - k] +
    wts[i_a + 1, f, a, k] table[t, rows_k + 1, G + p - k]`` for 0 <= p < n, rows_k =
    ``rows[i_row, f, a, k]``: a group's lags from G - k on (kernels._scatter's pass)."""
    r0, r1, r2, r3 = rows[i_row, f, a, 0], rows[i_row, f, a, 1], rows[i_row, f, a, 2], rows[i_row, f, a, 3]
    a0, a1, a2, a3 = wts[i_a, f, a, 0], wts[i_a, f, a, 1], wts[i_a, f, a, 2], wts[i_a, f, a, 3]
    b0, b1, b2, b3 = (
        wts[i_a + 1, f, a, 0],
        wts[i_a + 1, f, a, 1],
        wts[i_a + 1, f, a, 2],
        wts[i_a + 1, f, a, 3],
    )
    if (
        a0 == 0.0
        and a1 == 0.0
        and a2 == 0.0
        and a3 == 0.0
        and b0 == 0.0
        and b1 == 0.0
        and b2 == 0.0
        and b3 == 0.0
    ):
        return
    hp = uint64(hh)
    for p in range(uint64(n)):  # unsigned: no negative-index wraparound
        ring[r, hp + p] += (
            a0 * table[t, r0, p + uint64(4)]
            + b0 * table[t, r0 + 1, p + uint64(4)]
            + a1 * table[t, r1, p + uint64(3)]
            + b1 * table[t, r1 + 1, p + uint64(3)]
            + a2 * table[t, r2, p + uint64(2)]
            + b2 * table[t, r2 + 1, p + uint64(2)]
            + a3 * table[t, r3, p + uint64(1)]
            + b3 * table[t, r3 + 1, p + uint64(1)]
        )


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _pass_row(ring, r, hh, table, t, rows, wts, i_row, i_a, f, a, n):
    """:func:`_pass` for a table read at one row per sample, not blended (``ff``: the other
    fault is at a fixed position): ``ring[r, hh + p] += sum_k wts[i_a, f, a, k] table[t,
    rows_k, G + p - k]``, half the multiply-adds."""
    r0, r1, r2, r3 = rows[i_row, f, a, 0], rows[i_row, f, a, 1], rows[i_row, f, a, 2], rows[i_row, f, a, 3]
    a0, a1, a2, a3 = wts[i_a, f, a, 0], wts[i_a, f, a, 1], wts[i_a, f, a, 2], wts[i_a, f, a, 3]
    if a0 == 0.0 and a1 == 0.0 and a2 == 0.0 and a3 == 0.0:
        return
    hp = uint64(hh)
    for p in range(uint64(n)):
        ring[r, hp + p] += (
            a0 * table[t, r0, p + uint64(4)]
            + a1 * table[t, r1, p + uint64(3)]
            + a2 * table[t, r2, p + uint64(2)]
            + a3 * table[t, r3, p + uint64(1)]
        )


@njit(cache=True, _nrt=False)
def _set_coef(law, pad, bal, state, coef, ff, f, closed, dt):
    """Both supports' affine laws for this sample (supports.coefficients), kept in ``coef``
    for the solve, the branch check and the step."""
    h0, h1, coef[f, C_S0H], coef[f, C_S1H] = sp.coefficients(law, pad, bal, state, f, 0, True, dt)
    r0, r1, coef[f, C_S0F], coef[f, C_S1F] = sp.coefficients(law, pad, bal, state, f, 1, closed, dt)
    coef[f, C_D0], coef[f, C_D1] = h0 - r0, h1 - r1
    coef[f, C_DEN] = 1.0 - coef[f, C_D1] * ff[f, f, 0]
    coef[f, C_CLOSED] = 1.0 if closed else 0.0


@njit(cache=True, _nrt=False)
def begin(
    w2f, x0, step, law, pad, bal, state, coef, ff, ring, acc, mode, xs, i, g, active, dt, sring, sinv, hk,
    fstate, wstate, bstate,
):  # fmt: skip
    """Start of sample i (absolute index g, ring slot hk): whether the faults take part. They
    rest (skipped, force 0) from the start until a wheel comes within reach, and again once no
    wheel has been within reach of any of them for ``mode[M_REST]`` samples, when their states,
    rings and tails are set back to rest. Otherwise each fault's law on its current branch, no wheel
    force yet, and in the spatial form the faults' effect on each other at this sample from
    their rings of bins into their own rings."""
    n_f, n_rows = law.shape[0], w2f.shape[1] - 2
    for a in range(xs.shape[0]):
        if active[a]:
            for f in range(n_f):
                if _row(x0, step, n_rows, f, xs[a, i])[0] >= 0:
                    mode[M_IDLE], mode[M_NEAR] = 0.0, g
    if mode[M_IDLE] != 0.0:
        return False
    if g - mode[M_NEAR] > mode[M_REST]:
        for f in range(n_f):
            for m in range(2):
                state[f, m] = 0.0
                state[f, m, sp.ST_CLOSED] = 0.0 if law[f, m, sp.LW_KIND] == sp.ONE_SIDED else 1.0
        ring[:] = 0.0
        sring[:] = 0.0
        fstate[:] = 0.0
        wstate[:] = 0.0
        bstate[:] = 0.0
        mode[M_IDLE] = 1.0
        return False
    for f in range(n_f):
        _set_coef(law, pad, bal, state, coef, ff, f, state[f, 1, sp.ST_CLOSED] != 0.0, dt)
        acc[f] = 0.0
        u = 0.0
        for k in range(sinv.shape[2]):
            u += sinv[0, f, k] * sring[2 * k, hk] + sinv[1, f, k] * sring[2 * k + 1, hk]
        ring[f, hk] += u
    return True


@njit(cache=True, _nrt=False)
def wheel_terms(w2f, x0, step, coef, ring, acc, hk, x):
    """(dy, dc) for a wheel at x about to be solved: the rail displacement the faults add
    at this sample from what is known, and their same-sample compliance [m/N]."""
    dy, dc = 0.0, 0.0
    for f in range(coef.shape[0]):
        b, w = _row(x0, step, w2f.shape[1] - 2, f, x)
        if b < 0:
            continue
        w0 = (1.0 - w) * w2f[0, b, 0] + w * w2f[0, b + 1, 0]
        if w0 == 0.0:
            continue
        dy += w0 * (coef[f, C_D0] + coef[f, C_D1] * (ring[f, hk] + acc[f])) / coef[f, C_DEN]
        dc += w0 * w0 * coef[f, C_D1] / coef[f, C_DEN]
    return dy, dc


@njit(cache=True, _nrt=False, fastmath={"contract"})
def wheel_force(w2f, x0, step, ring, acc, rows, wts, hk, k, a, x, force):
    """Wheel a's force of sample k of the group into the faults' displacements: lag 0 now,
    the lags inside the group directly, the rest recorded for :func:`group_pass`."""
    for f in range(ring.shape[0]):
        b, w = _row(x0, step, w2f.shape[1] - 2, f, x)
        if b < 0:
            continue
        ca, cb = force * (1.0 - w), force * w
        acc[f] += ca * w2f[0, b, 0] + cb * w2f[0, b + 1, 0]
        for j in range(1, GROUP - k):
            ring[f, hk + j] += ca * w2f[0, b, j] + cb * w2f[0, b + 1, j]
        rows[0, f, a, k], wts[0, f, a, k], wts[1, f, a, k] = b, ca, cb


@njit(cache=True, _nrt=False, fastmath={"contract"})
def finish(
    f2w,
    ff,
    near,
    x0,
    step,
    law,
    pad,
    bal,
    state,
    coef,
    ring,
    acc,
    rows,
    wts,
    xs,
    out,
    dt,
    hk,
    k,
    i,
    rings,
    active,
    sring,
    chat,
    sfwd,
    swts,
):
    """End of sample i, sample k of the group (ring slot hk; wheel positions ``xs[:, i]``):
    every fault's force into ``out``, its law advanced, and its effect on the wheels'
    ``rings`` and the faults' from lag 1 on (directly, or through the bins' rings ``sring``):
    inside the group directly, the rest recorded for :func:`group_pass` (lag 0 is in the
    wheels' solve, :func:`wheel_terms`)."""
    n_f = law.shape[0]
    for f in range(n_f):
        u_known = ring[f, hk] + acc[f]
        closed = coef[f, C_CLOSED] != 0.0
        phi = (coef[f, C_D0] + coef[f, C_D1] * u_known) / coef[f, C_DEN]
        u = u_known + ff[f, f, 0] * phi
        if not sp.consistent(law, f, 1, coef[f, C_S0F], coef[f, C_S1F], u, closed):
            closed = not closed
            _set_coef(law, pad, bal, state, coef, ff, f, closed, dt)
            phi = (coef[f, C_D0] + coef[f, C_D1] * u_known) / coef[f, C_DEN]
            u = u_known + ff[f, f, 0] * phi
        r_h = sp.commit(law, pad, bal, state, f, 0, True, u, coef[f, C_S0H], coef[f, C_S1H], dt)
        r_f = sp.commit(law, pad, bal, state, f, 1, closed, u, coef[f, C_S0F], coef[f, C_S1F], dt)
        phi = r_h - r_f
        out[0, f, i] = phi
        out[1, f, i] = r_f
        for g in range(n_f):
            if not near[f, g]:  # beyond the reach: a zero row, no pass
                continue
            for j in range(1, GROUP - k):
                ring[g, hk + j] += phi * ff[f, g, j]
            rows[2, f, g, k], wts[4, f, g, k] = g, phi
        for a in range(rings.shape[0]):
            if not active[a]:
                continue
            b, w = _row(x0, step, f2w.shape[1] - 2, f, xs[a, i])
            if b < 0:
                continue
            ca, cb = phi * (1.0 - w), phi * w
            for j in range(1, GROUP - k):
                rings[a, hk + j] += ca * f2w[0, b, j] + cb * f2w[0, b + 1, j]
            rows[1, f, a, k], wts[2, f, a, k], wts[3, f, a, k] = b, ca, cb
    for kb in range(chat.shape[0]):  # the spatial form: the forces' DFT into the bins' rings
        re, im = 0.0, 0.0
        for f in range(n_f):
            re += sfwd[0, kb, f] * out[0, f, i]
            im += sfwd[1, kb, f] * out[0, f, i]
        for j in range(1, GROUP - k):
            sring[2 * kb, hk + j] += re * chat[kb, j]
            sring[2 * kb + 1, hk + j] += im * chat[kb, j]
        swts[2 * kb, k], swts[2 * kb + 1, k] = re, im


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _spatial_pass(sring, chat, swts, hh, n):
    """The spatial form's :func:`_pass_row`: each bin's complex input of the group's samples
    into its ring, ``sring[2 kb + c, hh + p] += sum_k swts[2 kb + c, k] chat[kb, G + p - k]``.
    One loop per ring row: with both rows stored in one loop the compiler did not vectorise it
    (the same sums either way)."""
    hp = uint64(hh)
    for kb in range(chat.shape[0]):
        for r in range(2 * kb, 2 * kb + 2):
            a0, a1, a2, a3 = swts[r, 0], swts[r, 1], swts[r, 2], swts[r, 3]
            for p in range(uint64(n)):
                sring[r, hp + p] += (
                    a0 * chat[kb, p + uint64(4)]
                    + a1 * chat[kb, p + uint64(3)]
                    + a2 * chat[kb, p + uint64(2)]
                    + a3 * chat[kb, p + uint64(1)]
                )
    swts[:] = 0.0


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _inputs(pin, u, res, rows, wts, i_row, i_a, f, a):
    """The pole form's inputs of a recorded pair: ``pin[u, k] += wts[i_a, f, a, k] res[rows_k]
    + wts[i_a + 1, f, a, k] res[rows_k + 1]`` for the group's samples k."""
    for k in range(GROUP):
        ca, cb = wts[i_a, f, a, k], wts[i_a + 1, f, a, k]
        if ca == 0.0 and cb == 0.0:
            continue
        r = rows[i_row, f, a, k]
        for p in range(res.shape[1]):
            pin[u, k, p] += ca * res[r, p] + cb * res[r + 1, p]


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _inputs_row(pin, res, wts, i_a, f, g):
    """The pole form's inputs of a recorded direct pair (f into g, one row): ``pin[g, k] +=
    wts[i_a, f, g, k] res[f, g]`` for the group's samples k."""
    for k in range(GROUP):
        c = wts[i_a, f, g, k]
        if c == 0.0:
            continue
        for p in range(res.shape[2]):
            pin[g, k, p] += c * res[f, g, p]


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _bin_inputs(pin, swts, cres):
    """The spatial form's tails' inputs: ``pin[r, k] += swts[r, k] cres[r // 2]`` for each bin's
    real and imaginary ring r and the group's samples k."""
    for r in range(swts.shape[0]):
        for k in range(GROUP):
            c = swts[r, k]
            for p in range(cres.shape[1]):
                pin[r, k, p] += c * cres[r // 2, p]


@njit(cache=True, _nrt=False, fastmath={"contract"})
def _tails(state, pin, lam, ring, hh, lag):
    """The pole form's tails over a group (its next ring slot hh): per row u of ``state`` and
    sample k, ``s <- lam s + pin[u, k]`` (complex, per pole) and ``ring[u, hh - GROUP + k +
    lag] += sum_p Re s_p`` (in four lanes, in a fixed order); the inputs set back to zero."""
    ns = lam.size // 2
    for u in range(state.shape[0]):
        for k in range(GROUP):
            for p in range(ns):
                sr, si = state[u, p], state[u, ns + p]
                state[u, p] = lam[p] * sr - lam[ns + p] * si + pin[u, k, p]
                state[u, ns + p] = lam[p] * si + lam[ns + p] * sr + pin[u, k, ns + p]
            y0, y1, y2, y3 = 0.0, 0.0, 0.0, 0.0
            for p in range(0, ns, 4):
                y0 += state[u, p]
                y1 += state[u, p + 1]
                y2 += state[u, p + 2]
                y3 += state[u, p + 3]
            ring[u, hh - GROUP + k + lag] += (y0 + y1) + (y2 + y3)
        pin[u] = 0.0


@njit(cache=True, _nrt=False)
def group_pass(
    w2f, f2w, ff, ring, rows, wts, hh, rings, sring, chat, swts, lam, wres, fres, fstate, wstate, fpin, wpin,
    ffres, cres, bstate, bpin,
):  # fmt: skip
    """After a group (its next ring slot hh): the recorded lags from the group's end on,
    wheels into faults, faults into wheels and faults into faults (the pairs within reach, or
    the spatial form's bins): their heads, and in the pole form their tails from the head's end
    on; the records reset to zero weights on the tables' zero rows."""
    n_f, n_w, n = ring.shape[0], rings.shape[0], w2f.shape[2] - GROUP - 1
    direct = chat.shape[0] == 0
    n_ff = (ff.shape[2] if direct else chat.shape[1]) - GROUP - 1
    for f in range(n_f):
        for a in range(n_w):
            _pass(ring, f, hh, w2f, 0, rows, wts, 0, 0, f, a, n)
            _pass(rings, a, hh, f2w, 0, rows, wts, 1, 2, f, a, n)
            if lam.size:
                _inputs(fpin, f, wres, rows, wts, 0, 0, f, a)
                _inputs(wpin, a, fres, rows, wts, 1, 2, f, a)
        if direct:
            for g in range(n_f):
                _pass_row(ring, g, hh, ff, f, rows, wts, 2, 4, f, g, n_ff)
                if lam.size:
                    _inputs_row(fpin, ffres, wts, 4, f, g)
    if not direct:
        if lam.size:
            _bin_inputs(bpin, swts, cres)
        _spatial_pass(sring, chat, swts, hh, n_ff)
    if lam.size:
        _tails(fstate, fpin, lam, ring, hh, n + 1)
        _tails(wstate, wpin, lam, rings, hh, n + 1)
        _tails(bstate, bpin, lam, sring, hh, n + 1)
    reset(rows, wts, w2f.shape[1] - 2, ff.shape[1] - 1)


@njit(cache=True, _nrt=False)
def reset(rows, wts, zero_row, zero_ff):
    """No recorded lags: every weight zero, every row a zero row of its table."""
    wts[:] = 0.0
    rows[:2] = zero_row
    rows[2] = zero_ff


@njit(cache=True)
def shift(ring, h, keep):
    """The faults' rings (or their bins' rings) back to the start with the wheels'
    (kernels.run_harmonic)."""
    for f in range(ring.shape[0]):
        ring[f, :keep] = ring[f, h : h + keep]
        ring[f, keep:] = 0.0
