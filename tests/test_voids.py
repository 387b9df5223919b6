"""The voided-sleeper detector (rollnoise_core/voids.py, docs/defects.md §9.2): on synthetic
deflection peaks, on a coach over voided sleepers against the ground truth, and chunk
invariance."""

import numpy as np
import pytest

from rollnoise_core.monitoring import Monitor
from rollnoise_core.scoring import score
from rollnoise_core.voids import VoidedSleeperDetector

FS = 12800.0
D = 0.6


def _passages(peaks_m, speed=30.0, axles=(0.0, 2.5, 19.0, 21.5), x=(10 * D, 11 * D, 12 * D, 13 * D)):
    """Rows of rail displacement: a bell of the given peak per sensor under each axle."""
    t = np.arange(int(FS * (30.0 + 5.0) / speed)) / FS
    rows = np.zeros((len(x), t.size))
    for s, (xs, peak) in enumerate(zip(x, peaks_m, strict=True)):
        for a in axles:
            dist = speed * t - a - xs + 2.0  # the axle over the sensor at speed t = xs + a - 2
            rows[s] += peak * np.exp(-((dist / 0.7) ** 2))
    return rows, x


def test_a_sensor_deflecting_twice_its_neighbours_is_a_voided_sleeper_at_its_support():
    rows, x = _passages([0.5e-3, 1.1e-3, 0.52e-3, 0.48e-3])
    det = VoidedSleeperDetector(FS, x, D, 30.0)
    found = det.push(0, rows)
    assert [(d.type, d.support, d.channel, d.wheelset) for d in found] == [("voided_sleeper", 11, 1, 3)]
    d = found[0]
    assert d.deflection_m == pytest.approx(1.1e-3, rel=1e-3) and d.reference_m == pytest.approx(
        0.5e-3, rel=1e-3
    )
    assert d.severity == pytest.approx(0.6e-3, rel=5e-3) and 0 < d.confidence < 1
    assert det.ratios()[1] == pytest.approx(1.1 / 0.5, rel=1e-3)
    healthy = VoidedSleeperDetector(FS, x, D, 30.0).push(0, _passages([0.5e-3, 0.6e-3, 0.52e-3, 0.48e-3])[0])
    assert healthy == []  # 1.2 times the neighbours: below the factor 1.5


def test_the_detections_do_not_depend_on_the_chunking():
    rows, x = _passages([0.5e-3, 1.1e-3, 1.3e-3, 0.48e-3])
    whole = VoidedSleeperDetector(FS, x, D, 30.0).push(0, rows)
    det, parts, i = VoidedSleeperDetector(FS, x, D, 30.0), [], 0
    for size in (1, 77, 5000, 333, 10**6):
        parts += det.push(i, rows[:, i : i + size])
        i += min(size, rows.shape[1] - i)
    assert parts == whole and len(whole) == 2
    with pytest.raises(ValueError, match=r"^voided-sleeper detector: 2 sensor\(s\): needs at least 3"):
        VoidedSleeperDetector(FS, x[:2], D, 30.0)


@pytest.mark.slow
def test_a_coach_over_voided_sleepers_is_detected_and_a_healthy_track_is_not():
    """examples/voided-sleeper.yaml (3 voids, 1 mm, sensors over supports 78, 80, 81, 84):
    detections at 80 and 81, both hits (within one support of a void), no false alarm; the
    same coach over the healthy track: no detection."""
    from pathlib import Path

    from rollnoise_core import scenario_file
    from rollnoise_core.timedomain import Simulator

    s = scenario_file.load(Path(__file__).resolve().parents[1] / "examples" / "voided-sleeper.yaml")
    for faults in (s.support_faults, ()):
        sim = Simulator(s.replace(support_faults=faults), seed=5)
        mon = Monitor.for_simulator(sim)
        found, events = [], []
        for span in sim.spans(int(2.6 * sim.fs), 8192):
            found += mon.push(span.chunk, span.streams)
            events += span.events
        dets = [d.to_dict() for d in found]
        if faults:
            assert sorted(d["support"] for d in dets) == [80, 81]
            sc = score(dets, [e.to_dict() for e in events], s.speed_mps)["voided_sleeper"]
            assert sc == {"detections": 2, "hits": 2, "false_alarms": 0}
        else:
            assert dets == []
