"""The reference detector (monitoring.py, docs/defects.md §5): it finds what the simulator's
ground truth says is there, gives the same detections whatever the chunking, and rejects bad
input on one line."""

import math

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import defects, monitoring, scoring
from rollnoise_core.sensors import Measurement, TracksideSensor
from rollnoise_core.timedomain import Simulator

R = 0.46
N_CRIBS = 7


def _replay(det_factory, first, data, sizes):
    """Push the same samples in chunks of the given sizes (cycled); all detections."""
    det, out, i = det_factory(), [], 0
    k = 0
    while i < data.shape[-1]:
        m = sizes[k % len(sizes)]
        out += det.push(first + i, data[..., i : i + m])
        i += m
        k += 1
    return out


@pytest.mark.slow
def test_wild_detector_finds_the_flat_impact_and_replays_identically(wild_run):
    """A 40 mm flat at 160 km/h, the impact put into the middle crib of seven: one detection,
    in that crib, within 2 ms of the ground-truth impact, its peak within 25 % of the contact
    force's peak; the same samples in other chunks give the same detections."""
    sim, steps, events = wild_run
    d = sim.scenario.track.spacing_m
    force = np.concatenate([c["wheelset_0/contact_force"] for c, _ in steps])
    impact = [e for e in events if 40 * d < e.x_m < (40 + N_CRIBS) * d]
    loads = np.vstack(
        [np.concatenate([st[f"trackside/c{k}"]["wheel_load"] for _, st in steps]) for k in range(N_CRIBS)]
    )
    first = steps[0][1]["trackside/c0"].first_sample_index
    fs = steps[0][1]["trackside/c0"].fs_hz
    found = _replay(lambda: monitoring.WheelFlatDetector(fs, N_CRIBS), first, loads, [loads.shape[1]])
    assert len(impact) == 1 and len(found) == 1
    det, ev = found[0], impact[0]
    assert det.type == "wheel_flat" and det.channel == 3 and det.wheelset == 0
    assert abs(det.stamp_s - ev.stamp_s) < 0.002
    true_peak = force[ev.sample_index : ev.sample_index + int(0.004 * sim.fs)].max()
    assert abs(det.peak_force_n / true_peak - 1) < 0.25, (det.peak_force_n, true_peak)
    assert det.dynamic_ratio > 1.5 and 0 < det.confidence <= 1
    assert det.static_load_n == pytest.approx(65e3, rel=0.03)
    assert det.flat_length_m == det.severity > 0
    for sizes in ([1], [7, 333, 1, 50], [1000]):
        assert _replay(lambda: monitoring.WheelFlatDetector(fs, N_CRIBS), first, loads, sizes) == found


def test_corrugation_detector_finds_line_wavelength_and_amplitude():
    """3 um of 50 mm corrugation over 20 m at 160 km/h, measured axle-box acceleration with a
    1e-3 m/s^2/sqrt(Hz) noise floor: one detection inside the span, the wavelength within 1 %,
    the amplitude within a factor 1.5; none on the same track without it; the same detections
    in other chunks."""
    v = 160 / 3.6
    m = Measurement("aba", "wheelset_0/axlebox_acceleration", 12800.0, 1e-3, seed=2)
    corr = defects.Corrugation(40.0, 60.0, 0.05, 3e-6, taper_m=0.5)
    results = []
    for ds in ((corr,), ()):
        s = rc.case("stiff-300").replace(speed_mps=v, measurements=(m,), defects=ds)
        sim = Simulator(s, seed=4, ramp_s=0.2, x_start_m=40.0 - 0.2 * v - 30.0)
        span = sim.advance(int((64.0 - sim.x_start) / v * sim.fs))
        aba, events = span.streams["measured/aba"], list(span.events)
        found = _replay(lambda s=s: monitoring.CorrugationDetector.for_scenario(s, 12800.0),
                        aba.first_sample_index, aba.data[0], [aba.n_samples])  # fmt: skip
        results.append((found, events, aba, s))
    (found, events, aba, s), (quiet, _, _, _) = results
    assert quiet == []
    entry, exit_ = (e.stamp_s for e in events)
    assert len(found) == 1
    det = found[0]
    frame_s = 8.0 / v
    assert entry - frame_s <= det.stamp_s <= exit_
    assert det.wavelength_m == pytest.approx(0.05, rel=0.01)
    assert det.frequency_hz == pytest.approx(v / 0.05, rel=0.01)
    assert 1 / 1.5 < det.amplitude_m / 3e-6 < 1.5, det.amplitude_m
    assert det.prominence_db > 10 and det.wheelset == 0
    for sizes in ([1], [511, 4096, 3], [100000]):
        again = _replay(lambda: monitoring.CorrugationDetector.for_scenario(s, 12800.0),
                        aba.first_sample_index, aba.data[0], sizes)  # fmt: skip
        assert again == found


def test_equivalent_flat_length_inverts_the_ballistic_relation():
    """excess = Z L sqrt(P / (M R)) (docs/defects.md §5.1)."""
    L = monitoring.equivalent_flat_length(50e3, 65e3, 600.0, R, 1.24e5)
    assert 50e3 == pytest.approx(1.24e5 * L * math.sqrt(65e3 / (600.0 * R)), rel=1e-12)
    assert 0.02 < L < 0.04


def _gap(det, x):
    """A stream may start at any index, but must then be contiguous."""
    det.push(5, x)
    det.push(9, x)


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: monitoring.WheelFlatDetector(10.0, 3), r"fs_hz = 10: must be in \[100, 409600\] Hz"),
        (
            lambda: monitoring.WheelFlatDetector(5000.0, 0),
            r"n_channels = 0: must be an integer in \[1, 1024\]",
        ),
        (
            lambda: monitoring.WheelFlatDetector(5000.0, 2, min_ratio=1.0),
            r"min_ratio = 1: must be in \(1, 100\]",
        ),
        (
            lambda: monitoring.CorrugationDetector(12800.0, 40.0, 0.6, wavelengths_m=(0.3, 0.03)),
            r"wavelengths_m = \(0.3, 0.03\): must be increasing",
        ),  # fmt: skip
        (
            lambda: monitoring.CorrugationDetector(12800.0, -1.0, 0.6),
            r"speed_mps = -1: must be in \(0, 150\] m/s",
        ),
        (
            lambda: _gap(monitoring.WheelFlatDetector(5000.0, 2), np.zeros((2, 3))),
            "first_sample_index = 9: expected 8",
        ),  # fmt: skip
        (
            lambda: monitoring.WheelFlatDetector(5000.0, 2).push(0, np.zeros((3, 3))),
            r"data shape = \(3, 3\): must be \(2, n\)",
        ),  # fmt: skip
    ],
)
def test_bad_detector_input_gets_one_line(make, match):
    with pytest.raises(ValueError, match=match) as e:
        make()
    assert "\n" not in str(e.value)


def test_corrugation_detector_takes_a_stream_that_starts_between_frames():
    """A stream starting off a frame boundary (after a short start-up ramp) in chunks shorter
    than a frame: every chunk is accepted (the detector kept samples it had dropped, and the
    next chunk was refused), and the detections equal those of one push of the whole signal."""
    fs, v = 12800.0, 40.0
    rng = np.random.default_rng(3)
    n = int(12 * fs)
    t = np.arange(n) / fs
    x = rng.standard_normal(n) + 3.0 * np.sin(2 * np.pi * (v / 0.05) * t) * (t > 6.0)
    start = 1280 + 7  # not a multiple of any frame length
    whole = monitoring.CorrugationDetector(fs, v, 0.6).push(start, x[start:])
    det = monitoring.CorrugationDetector(fs, v, 0.6)
    parts = []
    for i in range(start, n, 333):
        parts += det.push(i, x[i : min(i + 333, n)])
    assert len(whole) >= 1
    assert [d.to_dict() for d in parts] == [d.to_dict() for d in whole]


@pytest.fixture(scope="module")
def wild_run():
    """A 40 mm flat at 160 km/h over a 7-crib WILD site, with corrugation-free axle box: the
    simulator's steps (chunk, streams) of 1024 samples, and its events."""
    v = 160 / 3.6
    base = rc.case("stiff-300").replace(speed_mps=v)
    d = base.track.spacing_m
    x_site, reach, ramp = 40 * d, 2.0, 0.2
    sensors = tuple(
        TracksideSensor(f"c{k}", x_site + (k + 0.5) * d, (x_site + k * d + 0.02, x_site + (k + 1) * d - 0.02))
        for k in range(N_CRIBS)
    )
    x_start = x_site - reach - v * ramp - 1.0
    angle = ((x_site + 3.5 * d - x_start) % (2 * np.pi * R)) / R
    s = base.replace(sensors=sensors, defects=(defects.WheelFlat(0, length_m=0.04, angle_rad=angle),))
    sim = Simulator(s, seed=3, ramp_s=ramp, sensor_reach_m=reach, x_start_m=x_start)
    n = int((x_site + N_CRIBS * d + 1.0 - x_start) / v * sim.fs)
    spans = [sim.advance(1024) for _ in range(-(-n // 1024))]
    return sim, [(sp.chunk, sp.streams) for sp in spans], [e for sp in spans for e in sp.events]


def _channels(steps, monitor):
    """Every monitored channel's chunks [(name, first, fs, samples)], in step order."""
    out = []
    for chunk, streams in steps:
        for name in monitor.axleboxes + monitor.wild:
            stream, ch = monitoring.stream_channel(name)
            src = streams.get(stream) if stream else chunk
            if src is not None:
                out.append((name, src.first_sample_index, src.fs_hz, src[ch]))
    return out


def test_monitor_fed_channel_by_channel_in_any_order_equals_the_step_feed(wild_run):
    """The detector node gets each channel as its own topic: fed in reverse channel order, in
    re-cut chunks, the Monitor gives the detections of the simulator-step feed; the flat is
    found in the crib of the impact and scores as a hit against the ground truth."""
    sim, steps, events = wild_run
    ref = monitoring.Monitor.for_simulator(sim)
    found = [d for c, st in steps for d in ref.push(c, st)]
    flats = [d for d in found if d.type == "wheel_flat"]
    assert len(flats) == 1 and flats[0].channel == 3 and ref.gaps == 0
    m = monitoring.Monitor.for_simulator(sim)
    parts = _channels(steps, m)
    again = []
    for name in reversed(m.axleboxes + m.wild):  # one channel after the other, whole
        mine = [p for p in parts if p[0] == name]
        x = np.concatenate([p[3] for p in mine])
        for i in range(0, x.size, 777):
            again += m.push_channel(name, mine[0][1] + i, mine[0][2], x[i : i + 777])
    key = lambda d: (d.type, d.sample_index, d.channel)  # noqa: E731
    assert sorted(map(key, again)) == sorted(map(key, found))
    assert sorted((d.to_dict() for d in again), key=str) == sorted((d.to_dict() for d in found), key=str)
    sc = scoring.score([d.to_dict() for d in found], [e.to_dict() for e in events], sim.scenario.speed_mps)
    assert sc["wheel_flat"] == {"detections": 1, "hits": 1, "false_alarms": 0}


def test_monitor_restarts_after_a_gap_and_bounds_a_missing_channel(wild_run):
    """A chunk lost in one crib before the wheel arrives: the site's detector restarts (one
    gap) and still finds the flat; a crib that never sends leaves the others' buffers at
    MAX_SKEW_S of samples and nothing is detected."""
    sim, steps, _ = wild_run
    m = monitoring.Monitor.for_simulator(sim)
    parts = _channels(steps, m)
    lost = next(i for i, p in enumerate(parts) if p[0] == "trackside/c2/wheel_load" and p[1] > 0)
    found = [d for i, p in enumerate(parts) if i != lost for d in m.push_channel(*p)]
    assert m.gaps == 1
    assert [(d.type, d.channel) for d in found if d.type == "wheel_flat"] == [("wheel_flat", 3)]
    m = monitoring.Monitor.for_simulator(sim)
    fs = next(p[2] for p in parts if p[0] in m.wild)
    n = int(fs)
    for k in range(15):  # 15 s of six cribs, the seventh silent
        for name in m.wild[:-1]:
            assert m.push_channel(name, k * n, fs, np.full(n, 65e3)) == []
    held = [b[1].size for b in m._site._buf.values() if b is not None]
    assert len(held) == N_CRIBS - 1 and max(held) == int(monitoring.MAX_SKEW_S * fs)


def test_score_counts_hits_and_false_alarms():
    """A flat detection 3 ms after an impact is a hit, 20 ms after a false alarm; a corrugation
    detection whose frame overlaps its wheelset's span is a hit, one on another wheelset not."""
    events = [
        {"type": "flat_impact", "stamp_s": 1.0, "wheelset": 0, "defect": 0},
        {"type": "corrugation_entry", "stamp_s": 2.0, "wheelset": 0, "defect": 1},
        {"type": "corrugation_exit", "stamp_s": 3.0, "wheelset": 0, "defect": 1},
    ]
    dets = [
        {"type": "wheel_flat", "stamp_s": 1.003, "wheelset": 0},
        {"type": "wheel_flat", "stamp_s": 1.020, "wheelset": 0},
        {"type": "corrugation", "stamp_s": 1.9, "wheelset": 0},  # an 8 m frame at 40 m/s: 0.2 s
        {"type": "corrugation", "stamp_s": 2.5, "wheelset": 1},
    ]
    sc = scoring.score(dets, events, 40.0)
    assert sc["wheel_flat"] == {"detections": 2, "hits": 1, "false_alarms": 1}
    assert sc["corrugation"] == {"detections": 2, "hits": 1, "false_alarms": 1}
    assert sc["events"] == {"corrugation_entry": 1, "corrugation_exit": 1, "flat_impact": 1}


@pytest.mark.parametrize(
    "name,match",
    [
        (
            "wheelset_3/axlebox_acceleration",
            r"axle-box channel 'wheelset_3/axlebox_acceleration': the scenario has 1",
        ),
        ("wheelset_0/contact_force", r"must be wheelset_<k>/axlebox_acceleration or a measurement of one"),
        ("measured/nothing", r"axle-box channel 'measured/nothing': no such measurement"),
    ],
)
def test_bad_monitored_channel_gets_one_line(name, match):
    with pytest.raises(ValueError, match=match) as e:
        monitoring.Monitor(rc.case("stiff-300"), wild=(), axleboxes=(name,))
    assert "\n" not in str(e.value)


def test_axle_box_channel_at_rest_is_not_read_and_its_detector_starts_after_the_ramp():
    """An axle-box channel as ``wheels: seen`` gives it (exact zeros while the wheelset rests,
    then its ramp; docs/engine.md §4.8): 1 s at rest, a 0.3 s ramp of white noise with a
    resonance's line at 1.5 kHz, the same with a new line at 1 kHz from 4 s to 6 s, rest again,
    and the first signal. Exactly one detection, of the new line, in a frame that overlaps it;
    no restart counted as a gap. The same detection whether it is fed in chunks of 1000, of 37
    (shorter than a rest's REST_SAMPLES) or whole. (The baseline was learnt at rest before, and
    with one chunk from the start also after the rest: the resonance's line rose from nothing.)"""
    fs, start = 12800.0, 0.3
    s = rc.case("stiff-300").replace(speed_mps=200 / 3.6)
    name = "wheelset_0/axlebox_acceleration"
    rng = np.random.default_rng(5)
    t = np.arange(int(9.0 * fs)) / fs
    x = rng.standard_normal(t.size) + 3.0 * np.sin(2 * np.pi * 1500.0 * t)  # a resonance's line
    x *= np.clip((t - 1.0) / start, 0.0, 1.0)
    x += 3.0 * np.sin(2 * np.pi * 1000.0 * t) * ((t >= 4.0) & (t < 6.0))
    x[(t < 1.0) | ((t >= 6.0) & (t < 7.0))] = 0.0
    x[(t >= 7.0) & (t < 7.0 + start)] *= (t[(t >= 7.0) & (t < 7.0 + start)] - 7.0) / start
    runs = []
    for chunk in (1000, 37, t.size):
        m = monitoring.Monitor(s, wild=(), axleboxes=(name,), start_s=start)
        found = [d for i in range(0, t.size, chunk) for d in m.push_channel(name, i, fs, x[i : i + chunk])]
        assert [d.type for d in found] == ["corrugation"], chunk
        assert found[0].frequency_hz == pytest.approx(1000.0, rel=0.01)
        assert 4.0 - 8.0 / s.speed_mps <= found[0].stamp_s < 6.0  # its frame (8 m) overlaps the line
        assert m.gaps == 0
        runs.append([d.to_dict() for d in found])
    assert runs[1] == runs[0] and runs[2] == runs[0]


def test_rest_splitter_reads_the_same_samples_whatever_the_chunking():
    """A channel that starts at rest, moves, rests 100 samples, moves with a single zero and a
    run of 63 zeros in its motion, and rests at the end: every chunking (1, 5, 63, 64, 65,
    1000 samples, the whole) reads the same samples, and ends a run at the same indices; the
    moving samples are read from 30 samples (``start_s``) after each start. Zeros held back
    before a gap in the indices are dropped, not read at the new ones."""
    from rollnoise_core.rests import RestSplitter

    rng = np.random.default_rng(2)
    x = rng.standard_normal(3000) + 5.0
    x[:200] = 0.0  # the channel's start
    x[900:1000] = 0.0  # a rest
    x[1500] = 0.0  # zeros inside the motion: read
    x[2000:2063] = 0.0
    x[2700:] = 0.0  # rest at the end
    expect_read = np.zeros(x.size, bool)
    expect_read[230:900] = True
    expect_read[1030:2700] = True
    for chunk in (1, 5, 63, 64, 65, 1000, x.size):
        split = RestSplitter(start_s=30 / 1000.0)
        read, ends = np.zeros(x.size, bool), []
        for i in range(0, x.size, chunk):
            for first, part, rests in split.split(i, 1000.0, x[i : i + chunk]):
                assert np.array_equal(part, x[first : first + part.size])
                assert not read[first : first + part.size].any()  # each sample once
                read[first : first + part.size] = True
                if rests:
                    ends.append(first + part.size)
        assert np.array_equal(read, expect_read), chunk
        assert ends == [900, 2700], (chunk, ends)
    split = RestSplitter(start_s=0.0)  # a gap after held zeros: they are not read at new indices
    assert [(f, p.size, r) for f, p, r in split.split(0, 1000.0, np.r_[np.ones(100), np.zeros(10)])] == [
        (0, 100, False)
    ]
    assert [(f, p.size, r) for f, p, r in split.split(500, 1000.0, np.ones(50))] == [(500, 50, False)]
