"""Stability of the support-correction loop, checked before a run (docs/engine.md §6,
"Stability").

The corrected supports (faultengine.FaultSet) form a discrete feedback loop: the rail
displacement at support g is ``u_g = sum_a H_ga(z) Phi_a`` (H the ``ff`` tables, z-transformed:
``H_ga(z) = sum_j ff[a, g, j] z^-j``, lag 0 included), and each correction force is
``Phi_a = C_a(z) u_a``, ``C_a = R_healthy(z) - R_corrected(z)`` the difference of the two
supports' transfers (:func:`support_transfer`). The loop is linear and time invariant for the
linear laws (varied supports, stiffness steps, missing fastenings), so it is stable exactly when
``D(z) = det(I - H(z) diag C(z))`` has no zero with ``|z| >= 1``. H is a finite impulse
response and each C_a a stable rational function, so D has no pole there, and by the argument
principle (the generalized Nyquist criterion) the count of its zeros there follows from the
winding number of D(e^{i w}) about 0 as w runs once round the circle (:func:`unstable_poles`).
The wheels, which move, are left out: the check covers the loop between the supports, the one
measured to diverge (where it did, D winds near w = pi: a sample-to-sample oscillation of the
discrete loop, not a mode of the track). A voided sleeper is checked on its open branch (the
ballast out of contact), the larger deviation from the healthy support.
"""

from __future__ import annotations

import numpy as np

from . import supports as sp

MAX_PHASE_STEP = np.pi / 4  # largest change of arg D between neighbouring frequencies [rad]
MAX_ROUNDS = 12  # halvings of an interval of the frequency grid
BLOCK = 256  # frequencies per transform of the tables


def element_transfer(k0: float, arms: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """K(z) of a resilient element as supports.py steps it: the static spring ``k0`` [N/m]
    and arms ``q_n = a q_(n-1) + kappa (e_n - e_(n-1))`` (``arms``: rows AR_A, AR_K), so
    ``K = k0 + sum kappa (1 - z^-1) / (1 - a z^-1)``; ``zi`` = z^-1."""
    a, kappa = arms[sp.AR_A][:, None], arms[sp.AR_K][:, None]
    return k0 + (kappa * (1.0 - zi) / (1.0 - a * zi)).sum(axis=0)


def support_transfer(
    law: np.ndarray, pad: np.ndarray, bal: np.ndarray, dt: float, w: np.ndarray, closed: bool = True
) -> np.ndarray:
    """R(e^{i w}) / u: the force of one support (supports.support_law rows: ``law``, pad and
    ballast arms) per rail displacement at angular frequencies ``w`` [rad per sample], exactly
    as supports.commit steps it. The sleeper's trapezoidal rule is the bilinear map, so its
    inertia is ``M (2/dt)^2 s^2`` with ``s = (1 - z^-1) / (1 + z^-1)``; the pad in series with
    the sleeper on the ballast: ``R = K_p (M_z + K_b) / (M_z + K_p + K_b)``; on a slab
    ``R = K_p``; ``closed=False`` takes the ballast out (a voided sleeper's open gap)."""
    kind = int(law[sp.LW_KIND])
    zi = np.exp(-1j * np.asarray(w, float))
    if kind == sp.NONE:
        return np.zeros(zi.shape, complex)
    kp = element_transfer(law[sp.LW_KP0], pad, zi)
    mass = law[sp.LW_MASS]
    if mass == 0.0:
        return kp
    kb = element_transfer(law[sp.LW_KB0], bal, zi) if closed else np.zeros(zi.shape, complex)
    inertia = 4.0 * mass / dt**2
    # written in s = (1 - z^-1) / (1 + z^-1) where |s| <= 1 and in 1 / s elsewhere (s -> inf at w = pi)
    small = np.abs(1.0 - zi) <= np.abs(1.0 + zi)
    s = np.where(
        small, (1.0 - zi) / np.where(small, 1.0 + zi, 1.0), (1.0 + zi) / np.where(small, 1.0, 1.0 - zi)
    )
    m_lo = inertia * s**2  # M_z where s is small
    r_lo = kp * (m_lo + kb) / (m_lo + kp + kb)
    t2 = s**2  # 1 / s^2 where s is large
    r_hi = kp * (inertia + kb * t2) / (inertia + (kp + kb) * t2)
    return np.where(small, r_lo, r_hi)


def corrections(law: np.ndarray, pad: np.ndarray, bal: np.ndarray, dt: float, w: np.ndarray) -> np.ndarray:
    """C_a(e^{i w}) = R_healthy - R_corrected per corrected support (FaultSet's law, pad and
    ballast arrays: model 0 healthy, 1 corrected); (n_f, n_w)."""
    out = np.empty((law.shape[0], np.size(w)), complex)
    for a in range(law.shape[0]):
        healthy = support_transfer(law[a, 0], pad[a, 0], bal[a, 0], dt, w)
        closed = int(law[a, 1, sp.LW_KIND]) != sp.ONE_SIDED
        out[a] = healthy - support_transfer(law[a, 1], pad[a, 1], bal[a, 1], dt, w, closed)
    return out


def _angles(ff: np.ndarray, law, pad, bal, dt: float, w: np.ndarray) -> np.ndarray:
    """arg D(e^{i w}) at angular frequencies ``w`` [rad per sample], in blocks of BLOCK
    frequencies (H by a direct transform of the tables: any w, bounded memory)."""
    n_f, _, n_lags = ff.shape
    rows = ff.reshape(n_f * n_f, n_lags)
    out = np.empty(w.size)
    for lo in range(0, w.size, BLOCK):
        wb = w[lo : lo + BLOCK]
        h = (rows @ np.exp(-1j * np.outer(np.arange(n_lags), wb))).reshape(n_f, n_f, wb.size)
        m = np.transpose(h, (2, 1, 0)) * corrections(law, pad, bal, dt, wb).T[:, None, :]  # H diag C
        sign, _ = np.linalg.slogdet(np.eye(n_f) - m)
        out[lo : lo + BLOCK] = np.angle(sign)
    return out


def unstable_poles(ff: np.ndarray, law, pad, bal, dt: float) -> int:
    """The count of the loop's poles with |z| >= 1 (module docstring): the zeros of D(zeta),
    zeta = z^-1, inside the unit circle, which zeta runs clockwise as w runs from 0 to 2 pi,
    so minus the winding number of D(e^{i w}) about 0. ``ff`` (n_f, n_f, n_lags): at g after
    an impulse at a. D(e^{-i w}) is the conjugate of D(e^{i w}), so the half circle gives half
    the winding. The grid starts at 4 n_lags points and is refined, interval by interval, until
    arg D moves less than MAX_PHASE_STEP across each (at most MAX_ROUNDS halvings)."""
    w = np.linspace(0.0, np.pi, 4 * ff.shape[-1] + 1)
    a = _angles(ff, law, pad, bal, dt, w)
    for _ in range(MAX_ROUNDS):
        step = np.angle(np.exp(1j * np.diff(a)))
        coarse = np.flatnonzero(np.abs(step) >= MAX_PHASE_STEP)
        if coarse.size == 0:
            break
        mid = 0.5 * (w[coarse] + w[coarse + 1])
        w = np.insert(w, coarse + 1, mid)
        a = np.insert(a, coarse + 1, _angles(ff, law, pad, bal, dt, mid))
    step = np.angle(np.exp(1j * np.diff(a)))
    return -int(round(step.sum() / np.pi))
