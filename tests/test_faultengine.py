"""The faults' effect on each other (rollnoise_core/faultengine.py, faultkernels.py; docs/engine.md
§6): the spatial form against the Toeplitz sum it replaces, and a run in either form; the pole
form of the wheels' transfers against the whole tables."""

import numba
import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import faultengine, faultpoles, spectra, trackside
from rollnoise_core.supportfaults import FAULT_REACH_M, VoidedSleeper
from rollnoise_core.timedomain import Simulator
from rollnoise_core.variability import SupportVariability


@pytest.mark.parametrize(
    "index, reach",
    [
        ([0, 1, 2], 5),  # every separation within reach
        (list(range(20)), 18),  # a varied stretch: the far pairs just within reach
        (list(range(30)), 7),  # a long stretch, the reach shorter than the span
        ([0, 3, 4, 11, 12, 13, 25], 9),  # gaps, and pairs beyond the reach
        ([0], 1),
    ],
)
def test_the_spatial_form_gives_the_toeplitz_sum(index, reach):
    """Random responses per separation (zero beyond ``reach`` supports) and random forces: the
    forward transform, the bins' products and the inverse give, at every support, the sum
    over the other supports of the response at their separation times their force, to
    rounding."""
    rng = np.random.default_rng(len(index) + reach)
    index = np.array(index)
    n_lags = 7
    sep = np.zeros((int(index.max()) + 1, n_lags))
    sep[: reach + 1] = rng.standard_normal((min(reach + 1, sep.shape[0]), n_lags))
    chat, fwd, inv = faultengine.spatial_form(sep, index)
    phi = rng.standard_normal(index.size)
    x = fwd @ phi  # (2, n_b): real and imaginary parts of the forces' transform
    u = inv[0] @ (chat * x[0][:, None]) + inv[1] @ (chat * x[1][:, None])  # (n_f, n_lags)
    exact = np.zeros_like(u)
    for g in range(index.size):
        for f in range(index.size):
            exact[g] += sep[abs(index[g] - index[f])] * phi[f]
    np.testing.assert_allclose(u, exact, rtol=0, atol=1e-12 * np.abs(exact).max())
    assert chat.shape[0] <= (int(index.max()) + 1 + reach) // 2 + 1  # N = span + s_max


def _stretch():
    s = rc.case("stiff-200")
    v = SupportVariability(25, 12, 0.3, 0.3, 0.1, 1.0, 2, s.track.spacing_m)
    return s.replace(support_variability=v, support_faults=(VoidedSleeper(30, 1e-3),))


def _run(s, **kw):
    """From the start until the wheelset is 2 m past the stretch, in chunks of 4096."""
    sim = Simulator(s, seed=3, **kw)
    n = int((37 * s.track.spacing_m + 2.0 - sim.x_start) / s.speed_mps * sim.fs)
    data, phi = [], []
    for _ in range(-(-n // 4096)):
        data.append(sim.advance(4096).chunk.data)
        phi.append(sim._rail.faults.forces[0])
    return sim._rail.faults, np.hstack(data), np.hstack(phi)


def test_both_forms_give_the_same_run(monkeypatch):
    """12 varied supports and a voided sleeper among them (the cheaper form there is the
    spatial one; three voided sleepers alone keep the direct pairs): the wheelset's channels and
    the correction forces agree between the two forms to rounding, while the wheelset crosses
    the stretch."""
    s = _stretch()
    spatial, a, phi_a = _run(s)
    assert spatial.ff_form == "spatial"
    monkeypatch.setattr(faultengine, "ff_form", lambda n_bins, n_near: "direct")
    direct, b, phi_b = _run(s)
    assert direct.ff_form == "direct"
    assert np.abs(phi_a).max() > 1e3  # the supports carry the load
    np.testing.assert_allclose(phi_a, phi_b, rtol=0, atol=1e-9 * np.abs(phi_a).max())
    for c in range(a.shape[0]):
        np.testing.assert_allclose(a[c], b[c], rtol=0, atol=1e-9 * np.abs(a[c]).max())
    monkeypatch.undo()
    voids = rc.case("stiff-200").replace(support_faults=tuple(VoidedSleeper(n, 1e-3) for n in (29, 30, 31)))
    assert Simulator(voids)._rail.faults.ff_form == "direct"


def test_the_responses_are_symmetric_about_a_seat():
    """What the spatial form (and the direct pairs, built from the same rows) takes as given:
    on the periodic track the seat's response after an impulse s supports ahead equals that
    after one s supports behind, for every separation within the reach, and separation_rows
    averages the two."""
    tr = rc.case("stiff-200").track
    spec = trackside.SensorTableSpec(0.0, 25600.0, 1024, FAULT_REACH_M)
    table, _ = trackside.sensor_table(tr, spec)
    rows = table["rows"] * faultengine.reach_taper(table["rel"])[:, None]
    rel, step, d = table["rel"], tr.spacing_m / spec.phases, tr.spacing_m
    n_sep = int(FAULT_REACH_M / d) + 1
    sep = faultengine.separation_rows(rows, rel, step, d, n_sep)
    big = np.abs(rows).max()
    for s in range(n_sep):
        ahead, behind = (rows[int(round((x - rel[0]) / step))] for x in (s * d, -s * d))
        if s * d < FAULT_REACH_M - faultengine.TAPER_M:  # before the taper: not a zero row
            assert np.abs(ahead).max() > 1e-3 * big
        np.testing.assert_allclose(ahead, behind, rtol=0, atol=1e-8 * big)
        np.testing.assert_allclose(sep[s], 0.5 * (ahead + behind), rtol=0, atol=1e-15 * big)


def test_the_faults_share_the_kernels_signature():
    """Both forms pass the kernel arrays of the types of NO_FAULTS, which the warm-up compiles
    (rollnoise_core/warmup.py): a run with faults loads the cached kernel rather than compiling
    its own, whose last bits could differ from every other process's."""
    for s in (_stretch(), _stretch().replace(support_variability=None)):
        for form in faultengine.FORMS:
            faults = Simulator(s, fault_form=form)._rail.faults
            arrays = faults.for_call(np.zeros((1, 8)))
            for name in arrays._fields:
                got = numba.typeof(getattr(arrays, name))
                want = numba.typeof(getattr(faultengine.NO_FAULTS, name))
                assert got == want, f"{faults.ff_form}, {form}, {name}: {got} (the warm-up compiles {want})"


def test_the_pole_form_keeps_the_tables():
    """The wheels' transfers to and from the faults in the pole form (faultpoles.py) against
    the whole tables, 12 varied supports and a voided sleeper under a wheelset at 200 km/h:
    the fits within 2e-3 of the tables' largest values, the correction forces within 1 % of
    their largest, and the contact force and the rail displacement within 0.05 dB in every
    1/3-octave band from 100 Hz to 5 kHz while the wheelset crosses the stretch."""
    s = _stretch()
    faults, a, phi_a = _run(s)
    _, b, phi_b = _run(s, fault_form="table")
    assert faults.form == "poles" and max(faults.pole_error) < 2e-3
    assert np.abs(phi_b).max() > 1e3
    np.testing.assert_allclose(phi_a, phi_b, rtol=0, atol=0.01 * np.abs(phi_b).max())
    names = Simulator(s).advance(4).chunk.names
    centres = spectra.third_octave_centres(100.0, 5000.0)
    start = a.shape[1] // 3  # the wheelset on the stretch
    for q in ("wheelset_0/contact_force", "wheelset_0/rail_displacement"):
        c = names.index(q)
        levels = [spectra.band_power(*spectra.welch(x[c, start:], 25600.0, 4096), centres) for x in (a, b)]
        assert np.abs(10 * np.log10(levels[0] / levels[1])).max() < 0.05, q


def test_the_faults_on_each_other_keep_their_tables_in_the_pole_form():
    """Three voided sleepers in a row (the direct pairs): each pair's response in the pole form,
    its head and its tail on the shared poles (``ffres``), against the whole table of the
    table form, within 2e-3 of the largest value over all 1024 lags (measured 7.3e-4); the
    tails beyond the head are a few per cent of it, so without them it fails."""
    voids = rc.case("stiff-200").replace(support_faults=tuple(VoidedSleeper(n, 1e-3) for n in (29, 30, 31)))
    poles, table = (faultengine.FaultSet(voids, 25600.0, 1024, 4096, form=f) for f in faultengine.FORMS)
    assert poles.ff_form == table.ff_form == "direct"
    n_f, a = len(poles), poles.arrays
    head = a.ff.shape[2] - 4  # GROUP zero lags after it
    want = table.arrays.ff[:, :n_f, :1024]
    got = np.zeros_like(want)
    got[..., :head] = a.ff[:, :n_f, :head]
    tails = faultpoles.tails(a.lam, a.ffres[:, :n_f].reshape(n_f * n_f, -1), 1024 - head)
    got[..., head:] = tails.reshape(n_f, n_f, -1)
    big = np.abs(want).max()
    assert np.abs(want[..., head:]).max() > 0.02 * big
    assert np.abs(got - want).max() < 2e-3 * big


def test_every_speed_on_a_track_has_the_same_poles():
    """The pole form's poles and ``w2f``'s residues do not depend on the speed (faultpoles.fit
    caches them without it), so that a change of speed keeps the tails' states
    (FaultSet.carry_from); ``f2w``, read along the wheel's path, does."""
    s = _stretch()
    sets = [faultengine.FaultSet(s.replace(speed_mps=v), 25600.0, 1024, 4096) for v in (20.0, 60.0)]
    a, b = (f.arrays for f in sets)
    assert a.lam.size > 0 and np.array_equal(a.lam, b.lam) and np.array_equal(a.wres, b.wres)
    assert np.abs(a.fres - b.fres).max() > 0.01 * np.abs(a.fres).max()
    sets[1].arrays.fstate[:] = 1.0
    sets[0].carry_from(sets[1])
    assert np.all(sets[0].arrays.fstate == 1.0)
