"""One rail support as a time-domain element, for the supports that differ from the periodic
track's (support faults, docs/engine.md §6; faultengine.support_law gives its parameters).

A ballasted support is the pad (between the rail and the half sleeper), the half sleeper's
mass M and the ballast (between the sleeper and the ground); on a slab the pad rests on rigid
ground. Each resilient element is the generalised Maxwell body of damping.py, a static spring
``k0`` and arms ``(k_i, f_i)`` (``damping.arms``), so its stiffness is the periodic track's
K_p(f), K_b(f) exactly. Displacements are positive downward; the support force R is the force
the support exerts upward on the rail, the pad's compression force.

Discretisation (step dt, rail displacement u_n at the seat given):

* a Maxwell arm driven by a deflection e that is linear within the step is exact:
  ``q_n = a_i q_(n-1) + kappa_i (e_n - e_(n-1))``, ``a_i = exp(-2 pi f_i dt)``,
  ``kappa_i = k_i (1 - a_i) / (2 pi f_i dt)`` (a dashpot, f_i -> inf: ``kappa = c / dt``);
* the sleeper by the trapezoidal rule (Newmark, beta = 1/4: no numerical damping, energy
  conserved for a linear lossless element);
* so the sleeper displacement and R are affine in u_n on each branch of the ballast contact:
  ``R_n = rho0 + rho1 u_n`` (:func:`coefficients`), which the engine uses to solve the rail and
  the support together in the same sample (faultkernels.py).

Kinds (``LW_KIND``): ``NORMAL`` (ballast in two-sided contact), ``ONE_SIDED`` (a voided
sleeper: the ballast carries load only once the sleeper has moved down by the gap
``LW_GAP``, then ``k_b0 (s - gap)`` plus its arms, which relax while the gap is open) and
``NONE`` (no support: R = 0, a missing fastening). The sleeper's own weight is left out, as
every static load but the wheels' (the voided sleeper hangs with its gap at zero rail
displacement).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import jitcache

jitcache.guard()  # the kernel modules' root import: before any kernel leaves numba's cache

NORMAL, ONE_SIDED, NONE = 0, 1, 2

LW_MASS = 0  # half sleeper [kg] (0: slab, the pad on rigid ground)
LW_KP0 = 1  # pad static spring [N/m]
LW_KB0 = 2  # ballast static spring [N/m]
LW_GAP = 3  # voided sleeper: gap under the sleeper [m]
LW_KIND = 4
N_LW = 5

ST_S = 0  # sleeper displacement [m]
ST_V = 1  # its velocity [m/s]
ST_A = 2  # its acceleration [m/s^2]
ST_E = 3  # pad deflection u - s [m]
ST_CLOSED = 4  # ballast in contact (ONE_SIDED)
ST_ARMS = 5  # then the pad's arm forces, then the ballast's [N]
N_ST = 5

AR_A = 0  # arm decay per step a_i
AR_K = 1  # arm gain kappa_i [N/m]


def element_arms(k: np.ndarray, f: np.ndarray, dt: float) -> np.ndarray:
    """(2, n) rows AR_A, AR_K of the arms ``(k_i, f_i)`` for step dt (module docstring)."""
    w = 2.0 * np.pi * np.asarray(f, float) * dt
    a = np.exp(-w)
    return np.array([a, np.asarray(k, float) * (1.0 - a) / w]).reshape(2, -1)


def rest_state(n_pad: int, n_ballast: int, kind: int) -> np.ndarray:
    """The state at rest, unloaded (a voided sleeper's gap open)."""
    st = np.zeros(N_ST + n_pad + n_ballast)
    st[ST_CLOSED] = 0.0 if kind == ONE_SIDED else 1.0
    return st


# Compiled without reference counts (``_nrt=False``: faultkernels.py says why). The kernels
# index the arrays of all faults (law (n_f, 2, N_LW), arms (n_f, 2, 2, n), states
# (n_f, 2, N_ST + n_pad + n_ballast)) at fault f and model m (0: healthy, 1: faulted): no
# views, whose reference counts cost more than the arithmetic in the engine's sample loop.


@njit(cache=True, _nrt=False)
def _arm_sums(arms, st, f, m, lo, x_prev):
    """sum a_i q_i - kappa_i x_prev and sum kappa_i over the arms of ``arms[f, m]``, whose
    states start at ST_ARMS + lo."""
    known, gain = 0.0, 0.0
    for i in range(arms.shape[3]):
        known += arms[f, m, AR_A, i] * st[f, m, ST_ARMS + lo + i] - arms[f, m, AR_K, i] * x_prev
        gain += arms[f, m, AR_K, i]
    return known, gain


@njit(cache=True, _nrt=False)
def coefficients(law, pad, bal, st, f, m, closed, dt):
    """``(rho0, rho1, sigma0, sigma1)``: R_n = rho0 + rho1 u_n and s_n = sigma0 + sigma1 u_n
    for the step of support (f, m) from its state with the ballast branch ``closed`` (module
    docstring)."""
    if law[f, m, LW_KIND] == NONE:
        return 0.0, 0.0, 0.0, 0.0
    p_known, p_gain = _arm_sums(pad, st, f, m, 0, st[f, m, ST_E])
    kp = law[f, m, LW_KP0] + p_gain
    mass = law[f, m, LW_MASS]
    if mass == 0.0:  # slab: the pad on rigid ground
        return p_known, kp, 0.0, 0.0
    b_known, kb = 0.0, 0.0
    if closed:
        b_known, b_gain = _arm_sums(bal, st, f, m, pad.shape[3], st[f, m, ST_S])
        kb = law[f, m, LW_KB0] + b_gain
        b_known -= law[f, m, LW_KB0] * law[f, m, LW_GAP]
    inertia = 4.0 * mass / (dt * dt)
    den = inertia + kp + kb
    s_hat = st[f, m, ST_S] + dt * st[f, m, ST_V]
    sigma1 = kp / den
    # pad force P = p_known + kp (u - s); ballast B = b_known + kb s; M a = P - B
    sigma0 = (inertia * s_hat + mass * st[f, m, ST_A] + p_known - b_known) / den
    return p_known - kp * sigma0, kp * (1.0 - sigma1), sigma0, sigma1


@njit(cache=True, _nrt=False)
def commit(law, pad, bal, st, f, m, closed, u, sigma0, sigma1, dt):
    """Advance support (f, m) by one step with rail displacement ``u`` on branch ``closed``;
    returns its force R. ``sigma0, sigma1``: the sleeper's affine law from
    :func:`coefficients` of the same state and branch (computed once per step by the caller)."""
    if law[f, m, LW_KIND] == NONE:
        return 0.0
    n_p = pad.shape[3]
    s = sigma0 + sigma1 * u
    e = u - s
    p = law[f, m, LW_KP0] * e
    for i in range(n_p):
        q = pad[f, m, AR_A, i] * st[f, m, ST_ARMS + i] + pad[f, m, AR_K, i] * (e - st[f, m, ST_E])
        st[f, m, ST_ARMS + i] = q
        p += q
    st[f, m, ST_E] = e
    mass = law[f, m, LW_MASS]
    if mass == 0.0:
        return p
    b = 0.0
    for i in range(bal.shape[3]):
        j = ST_ARMS + n_p + i
        r = bal[f, m, AR_A, i] * st[f, m, j]
        if closed:
            r += bal[f, m, AR_K, i] * (s - st[f, m, ST_S])
        st[f, m, j] = r
        b += r
    b = b + law[f, m, LW_KB0] * (s - law[f, m, LW_GAP]) if closed else 0.0
    a = (p - b) / mass
    st[f, m, ST_V] += 0.5 * dt * (st[f, m, ST_A] + a)
    st[f, m, ST_A] = a
    st[f, m, ST_S] = s
    st[f, m, ST_CLOSED] = 1.0 if closed else 0.0
    return p


@njit(cache=True, _nrt=False)
def consistent(law, f, m, sigma0, sigma1, u, closed) -> bool:
    """Is branch ``closed`` of support (f, m) consistent with the sleeper displacement it
    gives for ``u``?"""
    if law[f, m, LW_KIND] != ONE_SIDED:
        return True
    s = sigma0 + sigma1 * u
    return (s >= law[f, m, LW_GAP]) == closed
