"""Support faults (docs/engine.md §6): the time-domain support against the periodic track's
support stiffness, the voided sleeper's one-sided contact, and slow wheels over faulted
supports against an independent finite-element rail with the seat removed."""

import numpy as np
import pytest
from td_helpers import two_chunkings
from test_statics import _fe_line, _line

import rollnoise_core as rc
from rollnoise_core import supports, track
from rollnoise_core.chunk import Chunk
from rollnoise_core.faultengine import support_law
from rollnoise_core.supportfaults import MissingFastening, StiffnessStep, VoidedSleeper, support_factors
from rollnoise_core.timedomain import Simulator

FS = 25600.0


def _one(law, pad, bal):
    """One support as the kernels take it: fault 0, model 0, and its state at rest."""
    st = supports.rest_state(pad.shape[1], bal.shape[1], int(law[supports.LW_KIND]))
    return law[None, None], pad[None, None], bal[None, None], st[None, None]


def _step(arrays, u, dt=1.0 / FS):
    """One step of the support at rail displacement u, switching the branch where the
    current one is inconsistent (as faultkernels.finish does); whether it switched."""
    law, pad, bal, st = arrays
    closed = st[0, 0, supports.ST_CLOSED] != 0.0
    _, _, s0, s1 = supports.coefficients(law, pad, bal, st, 0, 0, closed, dt)
    switch = not supports.consistent(law, 0, 0, s0, s1, u, closed)
    closed ^= switch
    if switch:
        _, _, s0, s1 = supports.coefficients(law, pad, bal, st, 0, 0, closed, dt)
    return supports.commit(law, pad, bal, st, 0, 0, closed, u, s0, s1, dt), switch and closed


def _drive(law, pad, bal, u):
    """Step one support over the rail displacements u; its forces R and sleeper displacements."""
    arrays = _one(law, pad, bal)
    r, s = np.empty(u.size), np.empty(u.size)
    for n, un in enumerate(u):
        r[n], _ = _step(arrays, un)
        s[n] = arrays[3][0, 0, supports.ST_S]
    return r, s


@pytest.mark.parametrize("case", ["soft-300", "stiff-300"])
def test_the_time_domain_support_has_the_periodic_tracks_support_stiffness(case):
    """A sinusoidal rail displacement at the seat: R / u at steady state against
    track.support_stiffness (the same Maxwell arms). The step's error is second order: within
    1 % up to 1 kHz and 3 % at 2 kHz at 25.6 kHz (measured 0.34 %, 0.62 % and 2.2 %; 8.7 % at
    4 kHz)."""
    tr = rc.case(case).track
    law, pad, bal = support_law(tr, 1.0 / FS)
    for f, bound in ((20.0, 1e-3), (100.0, 0.01), (500.0, 0.01), (1000.0, 0.01), (2000.0, 0.03)):
        t = np.arange(int(FS * (0.5 + 10 / f))) / FS
        u = 1e-4 * np.sin(2 * np.pi * f * t)
        r, _ = _drive(law, pad, bal, u)
        tail = slice(int(0.5 * FS), None)  # the sleeper's transient decayed
        ph = np.exp(-2j * np.pi * f * t[tail])
        k = (r[tail] @ ph) / (u[tail] @ ph)
        ref = track.support_stiffness(tr, [f])[0]
        assert abs(k / ref - 1) < bound, (f, k, ref)


def test_a_voided_sleeper_carries_nothing_until_its_gap_closes_then_continuously():
    """The rail at the seat pushed down smoothly to 3 gaps over 2 s: the support force is zero
    (the sleeper's inertia only, below 1e-3 of the final force) until the sleeper has moved
    down by the gap, then rises with no step (no sample-to-sample change above 1e-3 of the
    final force)."""
    tr = rc.case("soft-300").track
    gap = 1e-3
    law, pad, bal = support_law(tr, 1.0 / FS, supports.ONE_SIDED, gap)
    u = 1.5 * gap * (1.0 - np.cos(np.linspace(0.0, np.pi, int(2.0 * FS))))
    r, s = _drive(law, pad, bal, u)
    final = r[-1]
    assert final > 0
    open_ = s < gap * (1 - 1e-3)
    assert open_[: u.size // 4].all() and not open_[-1]
    assert np.abs(r[open_]).max() < 1e-3 * final
    assert np.abs(np.diff(r)).max() < 1e-3 * final


def test_a_lossless_voided_sleeper_bouncing_on_its_ballast_keeps_its_energy():
    """No loss in pad and ballast, the rail held: the sleeper thrown down through its gap bounces
    on the one-sided ballast; M v^2 / 2 + k_p s^2 / 2 + k_b (s - g)_+^2 / 2 stays within 0.5 %."""
    tr = rc.case("soft-300").track
    tr = tr.replace(pad=track.Pad(tr.pad.stiffness_npm, 0.0), ballast=track.Ballast(50e6, 0.0))
    gap = 1e-4
    law, pad, bal = support_law(tr, 1.0 / FS, supports.ONE_SIDED, gap)
    assert pad.shape[1] == bal.shape[1] == 0
    arrays = _one(law, pad, bal)
    st = arrays[3][0, 0]
    st[supports.ST_V] = 0.2  # swings 2.5e-4 m on the pad alone: through the gap
    m, kp, kb = law[supports.LW_MASS], law[supports.LW_KP0], law[supports.LW_KB0]
    energy, closures = [], 0
    for _ in range(int(0.5 * FS)):
        closures += _step(arrays, 0.0)[1]
        s, v = st[supports.ST_S], st[supports.ST_V]
        energy.append(0.5 * m * v * v + 0.5 * kp * s * s + 0.5 * kb * max(s - gap, 0.0) ** 2)
    energy = np.array(energy)
    assert closures >= 10
    assert np.abs(energy / energy[0] - 1).max() < 5e-3


@pytest.mark.slow
def test_slow_wheel_over_faulted_supports_follows_the_fe_rail():
    """5 m/s over the soft-pad track, sensor 6/16 of a bay after support 20:
    * a missing fastening at 20 against the FE rail with that seat removed: within 2 % of the
      peak over +-10 m (measured 0.4 %);
    * a voided sleeper with a 10 mm gap (more than the static deflection): the same;
    * a voided sleeper with no gap against the healthy FE rail: within 1 % wherever the line
      is above a tenth of its peak; where the rail lifts the one-sided support lets go, and the
      difference there is bounded at 3 % of the peak (measured 1.8 %)."""
    s = rc.case("soft-300").replace(speed_mps=5.0)
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    missing, grid = _line(s.replace(support_faults=(MissingFastening(20),)), x_s)
    fe_missing = _fe_line(s.track, x_s, grid, removed=[20 * d])
    peak = np.abs(fe_missing).max()
    assert np.abs(missing - fe_missing).max() < 0.02 * peak
    wide, _ = _line(s.replace(support_faults=(VoidedSleeper(20, 0.01),)), x_s)
    assert np.abs(wide - fe_missing).max() < 0.02 * peak
    tight, _ = _line(s.replace(support_faults=(VoidedSleeper(20, 0.0),)), x_s)
    fe = _fe_line(s.track, x_s, grid)
    loaded = fe > 0.1 * fe.max()
    assert np.abs(tight - fe)[loaded].max() < 0.01 * fe.max()
    assert np.abs(tight - fe).max() < 0.03 * fe.max()


@pytest.mark.slow
def test_a_missing_fastening_on_a_slab_follows_the_fe_rail():
    """Slab track (the pad on rigid ground: the support element without a sleeper), a missing
    fastening at support 20: the 5 m/s line within 2 % of the FE rail without that seat."""
    s = rc.case("stiff-300").replace(speed_mps=5.0)
    s = s.replace(track=s.track.replace(form="slab"))
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    line, grid = _line(s.replace(support_faults=(MissingFastening(20),)), x_s)
    fe = _fe_line(s.track, x_s, grid, removed=[20 * d])
    assert np.abs(line - fe).max() < 0.02 * np.abs(fe).max()
    healthy = _fe_line(s.track, x_s, grid)
    assert np.abs(fe).max() > 1.2 * np.abs(healthy).max()  # the fault matters here


def _coach(faults, **kw):
    s = rc.case("stiff-200").replace(train=rc.train.preset("coach"), support_faults=faults)
    return Simulator(s, seed=3, **kw)


@pytest.mark.kernels  # make test also runs it bounds-checked
def test_faults_give_one_event_per_wheelset_passage_and_do_not_depend_on_chunking():
    """A coach over three voided sleepers in a row: every wheelset passing every fault is an
    event at the sample nearest to its centre over the support; two chunkings give the same
    bits on every channel."""
    faults = tuple(VoidedSleeper(n, 1e-3) for n in (30, 31, 32))
    a, b = _coach(faults), _coach(faults)
    n = int((32 * a.scenario.track.spacing_m + 21.5 + 1.0 - a.x_start) / a.scenario.speed_mps * a.fs)
    ca, cb, events = two_chunkings(a, b, n)
    np.testing.assert_array_equal(ca.data, cb.data)
    assert len(events) == 3 * 4
    d = a.scenario.track.spacing_m
    for e in events:
        x_f = faults[e.defect].support * d
        assert e.type == "voided_sleeper" and abs(e.x_m - x_f) <= 0.5 * a.scenario.speed_mps / a.fs
        assert cb[f"wheelset_{e.wheelset}/contact_position"][e.sample_index] == pytest.approx(e.x_m)
    assert sorted((e.defect, e.wheelset) for e in events) == [(k, w) for k in range(3) for w in range(4)]


def test_a_speed_change_keeps_the_faults_running():
    """A wheelset over three voided sleepers slows from 200 to 120 km/h on the way: the faults'
    states carry over (the tables are rebuilt for the new speed), every passage still gives its
    event, the outputs stay finite, and the support faults cannot change at run time."""
    faults = tuple(VoidedSleeper(n, 1e-3) for n in (30, 31, 32))
    s = rc.case("stiff-200").replace(support_faults=faults)
    sim = Simulator(s, seed=3)
    d = s.track.spacing_m
    n_before = int((30 * d - 1.0 - sim.x_start) / s.speed_mps * sim.fs)
    chunks, events = [sim.advance(n_before).chunk], []
    sim.set_scenario(s.replace(speed_mps=120 / 3.6))
    for _ in range(4):
        sp = sim.advance(8192)
        chunks.append(sp.chunk)
        events += sp.events
    c = Chunk.concatenate(chunks)
    assert np.isfinite(c.data).all()
    assert [e.defect for e in events] == [0, 1, 2]
    x = c["wheelset_0/contact_position"]
    assert all(x[e.sample_index] == pytest.approx(faults[e.defect].support * d, abs=0.01) for e in events)
    with pytest.raises(ValueError, match=r"^scenario support_faults: cannot change at run time"):
        sim.set_scenario(s.replace(speed_mps=120 / 3.6, support_faults=()))


def test_bad_support_faults_get_one_line_errors():
    with pytest.raises(ValueError, match=r"^voided_sleeper gap_m = 0.02: must be in \[0, 0.01\] m"):
        VoidedSleeper(3, 0.02)
    slab = rc.case("stiff-300").track.replace(form="slab")
    with pytest.raises(
        ValueError, match=r"^support_faults\[0\] voided_sleeper: a slab track has no sleepers"
    ):
        rc.case("stiff-300").replace(track=slab, support_faults=(VoidedSleeper(3),))
    with pytest.raises(ValueError, match=r"^support_faults\[1\] support = 3: support has two faults"):
        rc.case("stiff-300").replace(support_faults=(VoidedSleeper(3), MissingFastening(3)))
    s = rc.case("stiff-300").replace(support_faults=(MissingFastening(3),))
    with pytest.raises(
        ValueError, match=r"^engine = 'table': support faults and variability need the harmonic"
    ):
        Simulator(s, engine="table")
    with pytest.raises(ValueError, match=r"^stiffness_step factor = 20: must be in \[0.1, 10\]"):
        StiffnessStep(10.0, 20.0)
    with pytest.raises(ValueError, match=r"^stiffness_step length_m = 100: must be in \[1, 60\] m"):
        StiffnessStep(10.0, 2.0, 100.0)
    steps = (StiffnessStep(10.0, 2.0, 5.0), StiffnessStep(14.0, 0.5))
    with pytest.raises(
        ValueError, match=r"^support_faults\[1\] stiffness_step x_m = 14 m: overlaps another step$"
    ):
        rc.case("stiff-300").replace(support_faults=steps)


@pytest.mark.slow
def test_slow_wheel_over_a_stiffness_step_follows_the_fe_rail():
    """5 m/s onto a section three times as stiff (pads and ballast) that starts 0.1 m before
    support 20 and runs 8 m (15 supports), the sensor 6/16 of a bay after support 20: within
    2 % of the peak of the FE rail with those seats stiffened, over +-10 m; the step lowers
    the deflection there by more than a quarter."""
    s = rc.case("soft-300").replace(speed_mps=5.0)
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    step = StiffnessStep(20 * d - 0.1, 3.0, 8.0)
    stepped = s.replace(support_faults=(step,))
    assert step.supports(d) == list(range(20, 35))
    line, grid = _line(stepped, x_s)
    fe = _fe_line(s.track, x_s, grid, factors=support_factors(stepped))
    peak = np.abs(fe).max()
    assert np.abs(line - fe).max() < 0.02 * peak
    assert peak < 0.75 * np.abs(_fe_line(s.track, x_s, grid)).max()


def test_a_stiffness_step_gives_one_event_per_wheelset_at_its_start():
    """A bogie onto a 2 m stiff section: one stiffness_step event per wheelset, at the sample
    nearest to its centre being at x_m, with the step's parameters."""
    s = rc.case("stiff-200").replace(train=rc.train.Train((rc.train.Wheelset(0.0), rc.train.Wheelset(2.5))))
    x = 30 * s.track.spacing_m + 0.2
    s = s.replace(support_faults=(StiffnessStep(x, 2.0, 2.0),))
    sim = Simulator(s, seed=1)
    n = int((x + 2.5 + 0.5 - sim.x_start) / s.speed_mps * sim.fs)
    events = [e for sp in sim.spans(n, 8192) for e in sp.events]
    assert [(e.type, e.wheelset, e.defect) for e in events] == [
        ("stiffness_step", 0, 0),
        ("stiffness_step", 1, 0),
    ]
    for e in events:
        assert abs(e.x_m - x) <= 0.5 * s.speed_mps / sim.fs
        assert e.parameters == {"type": "stiffness_step", "x_m": x, "factor": 2.0, "length_m": 2.0}


def test_a_diverging_correction_stops_the_run_with_one_line():
    """The run-time guard behind the check before the run (test_supportloop.py), for the loop
    with the wheels, which that check leaves out: correction forces above ten times the
    train's weight, or not finite, stop the run with one line naming the sample and the
    support; twice as stiff over eight supports stays bounded over a whole passage."""
    base = rc.case("stiff-300").replace(speed_mps=20.0)
    sim = Simulator(base.replace(support_faults=(StiffnessStep(20.0, 2.0, 4.0),)), seed=1)
    n = int((24.0 - sim.x_start) / base.speed_mps * sim.fs)
    force = np.concatenate([sp.chunk["wheelset_0/contact_force"] for sp in sim.spans(n, 8192)])
    assert np.isfinite(force).all() and force.max() < 2 * base.preload_n
    faults = sim._rail.faults
    bound = faults.force_bound_n
    for bad in (1.01 * bound, np.nan):
        faults.forces = np.zeros((2, len(faults), 10))
        faults.forces[0, 3, 7] = bad
        want = rf"^support corrections diverged at sample 107 \(support {faults.supports[3]}\): 8 corrected"
        with pytest.raises(ValueError, match=want) as e:
            faults.check(100)
        assert "\n" not in str(e.value) and "factors up to 2" in str(e.value)
    faults.forces[0, 3, 7] = 0.99 * bound
    faults.check(100)
