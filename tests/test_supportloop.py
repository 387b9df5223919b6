"""The stability check of the support-correction loop (supportloop.py, docs/engine.md §6,
Stability): the supports' z-domain transfers against the stepped supports, the pole count
against the loop run sample by sample, and the engine refusing an unstable track up front."""

import numpy as np
import pytest
from test_supportfaults import FS, _drive

import rollnoise_core as rc
from rollnoise_core import faultengine, faultpoles, supportloop, supports
from rollnoise_core import faultkernels as fk
from rollnoise_core.faultengine import support_law
from rollnoise_core.supportfaults import StiffnessStep
from rollnoise_core.timedomain import Simulator

DT = 1.0 / FS


@pytest.mark.parametrize(
    "case, kind, factors, closed",
    [
        ("soft-300", supports.NORMAL, (1.0, 1.0, 1.0), True),
        ("stiff-300", supports.NORMAL, (2.0, 0.6, 1.3), True),
        ("stiff-300", supports.ONE_SIDED, (1.0, 1.0, 1.0), False),
        ("stiff-300", supports.NONE, (1.0, 1.0, 1.0), True),
    ],
)
def test_the_transfer_is_the_stepped_supports(case, kind, factors, closed):
    """The DFT of the force after a unit rail-displacement impulse, stepped by supports.commit
    (a voided sleeper with its gap far open), against support_transfer at the same
    frequencies: within 1e-9 of the largest value (the rational transfer is exact)."""
    gap = 1.0 if kind == supports.ONE_SIDED else 0.0
    law, pad, bal = support_law(rc.case(case).track, DT, kind, gap, factors)
    n = 1 << 16
    u = np.zeros(n)
    u[0] = 1e-6
    r, _ = _drive(law, pad, bal, u)
    measured = np.fft.rfft(r) / 1e-6
    w = 2 * np.pi * np.fft.rfftfreq(n)
    ref = supportloop.support_transfer(law, pad, bal, DT, w, closed)
    scale = np.abs(ref).max() if kind != supports.NONE else 1.0
    assert np.abs(measured - ref).max() < 1e-9 * scale


def _loop(fault_set, seconds):
    """The correction loop alone, written out: u_g[n] = sum_a sum_j ff[a, g, j] Phi_a[n - j]
    plus a 1 um kick at support 0, the own lag 0 solved with the supports' affine laws, the
    supports stepped by supports.commit. Largest |u| over the first and the last 10 ms."""
    n_f = len(fault_set)
    ff, law, pad, bal = _tables(fault_set)
    st = fault_set.arrays.state.copy()
    n = int(seconds * FS)
    phi, u = np.zeros((n_f, n)), np.zeros((n_f, n))
    lags = ff.shape[2]
    for i in range(n):
        j0 = max(0, i - lags + 1)
        past = phi[:, j0:i][:, ::-1]  # Phi[n - 1], Phi[n - 2], ...
        known = np.einsum("agj,aj->g", ff[:, :, 1 : 1 + past.shape[1]], past)
        for g in range(n_f):
            kick = 1e-6 if (i == 0 and g == 0) else 0.0
            r0h, r1h, s0h, s1h = supports.coefficients(law, pad, bal, st, g, 0, True, DT)
            r0f, r1f, s0f, s1f = supports.coefficients(law, pad, bal, st, g, 1, True, DT)
            f0 = ff[g, g, 0]
            ug = (known[g] + kick + f0 * (r0h - r0f)) / (1.0 - f0 * (r1h - r1f))
            u[g, i] = ug
            phi[g, i] = supports.commit(law, pad, bal, st, g, 0, True, ug, s0h, s1h, DT) - supports.commit(
                law, pad, bal, st, g, 1, True, ug, s0f, s1f, DT
            )
    m = int(0.01 * FS)
    return np.abs(u[:, :m]).max(), np.abs(u[:, -m:]).max()


def _fault_set(factor, length_m):
    s = rc.case("stiff-300").replace(speed_mps=20.0, support_faults=(StiffnessStep(20.0, factor, length_m),))
    return faultengine.FaultSet(s, FS, 1024, 4096)


def _tables(fault_set):
    """The loop as the engine runs it: ``ff``'s heads and, in the pole form, their tails on the
    shared poles (faultpoles.tails) to the tables' 1024 lags; the supports' laws."""
    a, n_f = fault_set.arrays, len(fault_set)
    ff = a.ff[:, :n_f, : -fk.GROUP]
    if a.lam.size:
        tails = faultpoles.tails(a.lam, a.ffres[:, :n_f].reshape(n_f * n_f, -1), 1024 - ff.shape[2])
        ff = np.concatenate([ff, tails.reshape(n_f, n_f, -1)], axis=2)
    return ff, a.law, a.pad, a.bal


def test_the_pole_count_predicts_the_loop_run_sample_by_sample(monkeypatch):
    """Two supports on the stiff-pad track: 2.5 times as stiff, no pole outside the unit circle,
    and the kicked loop decays (by over 1e3 in 0.1 s); 3 times as stiff, the count is positive
    and the same loop grows (by over 1e3)."""
    stable = _fault_set(2.5, 1.0)
    assert stable.unstable_poles == 0
    first, last = _loop(stable, 0.1)
    assert last < 1e-3 * first
    with monkeypatch.context() as m:  # the tables of a set that the check refuses
        m.setattr(supportloop, "unstable_poles", lambda *args: 0)
        fs3 = _fault_set(3.0, 1.0)
    assert supportloop.unstable_poles(*_tables(fs3), DT) > 0
    first, last = _loop(fs3, 0.1)
    assert last > 1e3 * first


def test_an_unstable_track_is_refused_before_the_run_with_one_line():
    """Eight supports three times as stiff on the stiff-pad track: the Simulator refuses them
    when it is built, in one line naming the count and the factor; 2.5 times is accepted."""
    base = rc.case("stiff-300").replace(speed_mps=20.0)
    with pytest.raises(
        ValueError, match=r"^support corrections: 8 corrected supports with stiffness factors up to 3 "
    ) as e:
        Simulator(base.replace(support_faults=(StiffnessStep(20.0, 3.0, 4.0),)), seed=1)
    assert "\n" not in str(e.value)
    Simulator(base.replace(support_faults=(StiffnessStep(20.0, 2.5, 4.0),)), seed=1)
