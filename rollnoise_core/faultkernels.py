"""Support faults inside the harmonic engine's sample loop (kernels.run_harmonic; design in
docs/engine.md §6).

A faulted support f at x_f is the periodic track plus a correction force Phi_f on the rail
at x_f, the healthy support's force minus the faulted one's: ``Phi = R_h(u_f) - R_f(u_f)``,
both computed by supports.py from the rail displacement u_f at the seat (R_h is the periodic
track's own support there, so a fault whose support behaves as a healthy one adds nothing).
The periodic track carries the rest, through three tables of its displacement response
(rows: source or receiver positions ``x0_f + r step``; lags at the engine rate):

* ``w2f[f, r, j]``: at x_f, j samples after a unit impulse at row r's position (the moving
  wheels feed u_f: scatter form, one row pair per wheel and sample);
* ``f2w[f, r, j]``: at the position a wheel at row r's position reaches j samples later,
  after an impulse at x_f (by reciprocity ``w2f`` read along the wheel's path);
* ``ff[f, g, j]``: at x_g after an impulse at x_f.

Per sample (:func:`begin`, :func:`wheel_terms` and :func:`wheel_force` per wheel, :func:`finish`):
the support's affine law R = rho0 + rho1 u on its current branch gives the part of Phi_f
that the wheel's own same-sample force makes (``w2f`` at lag 0), so the wheel's contact
solve sees the fault's same-sample compliance; after all wheels the fault solves
``u_f = U_f + ff[f, f, 0] Phi_f`` with its law (switching the voided sleeper's branch where
the first one is inconsistent) and scatters Phi_f into the wheels' rings and the faults' from
lag 1 on. Same-sample terms between two different faults are left out (``ff[f, g, 0]``,
measured below 1e-3 of ``ff[f, f, 0]`` at 0.6 m spacing, faults.py checks it).
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from . import supports as sp

# x: (n_w, n) wheel positions [m] of the call; out: (2, n_f, n) the correction forces Phi and
# the faulted supports' forces R_f [N]
FaultArrays = namedtuple("FaultArrays", "w2f f2w ff x0 step law pad bal state ring acc coef x out dt")
C_D0 = 0  # rho0_h - rho0_f
C_D1 = 1  # rho1_h - rho1_f
C_DEN = 2  # 1 - (rho1_h - rho1_f) ff[f, f, 0]
C_CLOSED = 3  # the faulted support's branch
N_C = 4


@njit(cache=True, inline="always")
def _row(fa, f, x):
    """Row index and weight of position x in fault f's tables (-1: out of reach)."""
    pos = (x - fa.x0[f]) / fa.step[0]
    if pos < 0.0 or pos >= fa.w2f.shape[1] - 1:
        return -1, 0.0
    b = int(pos)
    return b, pos - b


@njit(cache=True, inline="always")
def _set_coef(fa, f, closed):
    law, pad, bal, st = fa.law[f], fa.pad[f], fa.bal[f], fa.state[f]
    h0, h1, _, _ = sp.coefficients(law[0], pad[0], bal[0], st[0], True, fa.dt)
    r0, r1, _, _ = sp.coefficients(law[1], pad[1], bal[1], st[1], closed, fa.dt)
    c = fa.coef[f]
    c[C_D0], c[C_D1] = h0 - r0, h1 - r1
    c[C_DEN] = 1.0 - c[C_D1] * fa.ff[f, f, 0]
    c[C_CLOSED] = 1.0 if closed else 0.0


@njit(cache=True)
def begin(fa):
    """Start of a sample: each fault's law on its current branch, no wheel force yet."""
    for f in range(fa.law.shape[0]):
        _set_coef(fa, f, fa.state[f, 1, sp.ST_CLOSED] != 0.0)
        fa.acc[f] = 0.0


@njit(cache=True)
def wheel_terms(fa, hk, x):
    """(dy, dc) for a wheel at x about to be solved: the rail displacement the faults add
    at this sample from what is known, and their same-sample compliance [m/N]."""
    dy, dc = 0.0, 0.0
    for f in range(fa.law.shape[0]):
        b, w = _row(fa, f, x)
        if b < 0:
            continue
        w0 = (1.0 - w) * fa.w2f[f, b, 0] + w * fa.w2f[f, b + 1, 0]
        if w0 == 0.0:
            continue
        c = fa.coef[f]
        dy += w0 * (c[C_D0] + c[C_D1] * (fa.ring[f, hk] + fa.acc[f])) / c[C_DEN]
        dc += w0 * w0 * c[C_D1] / c[C_DEN]
    return dy, dc


@njit(cache=True, fastmath={"contract"})
def wheel_force(fa, hk, x, force):
    """A wheel's force of this sample into the faults' displacements (lag 0 now, the rest
    into their rings)."""
    n_lags = fa.w2f.shape[2]
    for f in range(fa.law.shape[0]):
        b, w = _row(fa, f, x)
        if b < 0:
            continue
        ca, cb = force * (1.0 - w), force * w
        t = fa.w2f[f]
        fa.acc[f] += ca * t[b, 0] + cb * t[b + 1, 0]
        ring = fa.ring[f]
        for j in range(1, n_lags):
            ring[hk + j] += ca * t[b, j] + cb * t[b + 1, j]


@njit(cache=True, fastmath={"contract"})
def finish(fa, hk, i, rings, active):
    """End of sample i (ring slot hk): every fault's force, its law advanced, and its effect
    on the wheels' ``rings`` and the faults' from lag 1 on (lag 0 is in the wheels' solve,
    :func:`wheel_terms`)."""
    n_f, n_lags = fa.law.shape[0], fa.w2f.shape[2]
    for f in range(n_f):
        law, pad, bal, st, c = fa.law[f], fa.pad[f], fa.bal[f], fa.state[f], fa.coef[f]
        u_known = fa.ring[f, hk] + fa.acc[f]
        closed = c[C_CLOSED] != 0.0
        phi = (c[C_D0] + c[C_D1] * u_known) / c[C_DEN]
        u = u_known + fa.ff[f, f, 0] * phi
        _, _, s0, s1 = sp.coefficients(law[1], pad[1], bal[1], st[1], closed, fa.dt)
        if not sp.consistent(law[1], s0, s1, u, closed):
            closed = not closed
            _set_coef(fa, f, closed)
            phi = (c[C_D0] + c[C_D1] * u_known) / c[C_DEN]
            u = u_known + fa.ff[f, f, 0] * phi
        r_h = sp.commit(law[0], pad[0], bal[0], st[0], True, u, fa.dt)
        r_f = sp.commit(law[1], pad[1], bal[1], st[1], closed, u, fa.dt)
        phi = r_h - r_f
        fa.out[0, f, i] = phi
        fa.out[1, f, i] = r_f
        for g in range(n_f):
            ring, t = fa.ring[g], fa.ff[f, g]
            for j in range(1, n_lags):
                ring[hk + j] += phi * t[j]
        for a in range(rings.shape[0]):
            if not active[a]:
                continue
            b, w = _row(fa, f, fa.x[a, i])
            if b < 0:
                continue
            ca, cb = phi * (1.0 - w), phi * w
            t = fa.f2w[f]
            ring = rings[a]
            for j in range(1, n_lags):
                ring[hk + j] += ca * t[b, j] + cb * t[b + 1, j]


@njit(cache=True)
def shift(fa, h, keep):
    """The faults' rings back to the start with the wheels' (kernels.run_harmonic)."""
    for f in range(fa.ring.shape[0]):
        fa.ring[f, :keep] = fa.ring[f, h : h + keep]
        fa.ring[f, keep:] = 0.0
