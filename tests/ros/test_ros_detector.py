"""Defects through ROS: a wheel flat over a WILD site (examples/wheel-flat.yaml) streamed by the
simulator with its ground truth, the detector node live beside the recorder, then the bag
replayed into a second detector. The ground truth in the bag is the core's, event for event;
the live detections are the core's reference detections (same samples and cribs, values to
1e-9), each within 5 ms of a flat impact; the replayed detections are the live ones, exactly
(issue: replay gives the same detections as live)."""

from __future__ import annotations

import json
import math
import signal
from pathlib import Path

import pytest
import ros_helpers as H

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "wheel-flat.yaml"
N = 1024
N_CHUNKS = 38  # 1.52 s at 25.6 kHz: the wheel starts 53 m before the site and crosses its 6 m
SEED = 2


def _detections(msgs):
    """(type, sample_index, wheelset, channel, severity, peak_force_n, stamp) per message."""
    return sorted(
        (m.type, m.sample_index, m.wheelset, m.channel, m.severity, m.peak_force_n, m.confidence,
         m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id)
        for m in msgs
    )  # fmt: skip


def test_wheel_flat_ground_truth_and_detections_live_and_replayed(tmp_path, procs):
    from rollnoise_core import scenario_file
    from rollnoise_core.monitoring import monitored_channels
    from rollnoise_core.scoring import score
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import DETECTION_VALUES, stamp_to_ns

    scenario = scenario_file.load(SCENARIO)
    wild, axle = monitored_channels(scenario)
    assert len(wild) == 11 and axle == ("wheelset_0/axlebox_acceleration",)
    chunk_topics = [c.name for c in T.scenario_channels(scenario)]
    events, reference = H.direct_monitor(scenario, N_CHUNKS, seed=SEED)
    flats = [d for d in reference if d["type"] == "wheel_flat"]
    assert len(flats) >= 2  # the site is two wheel circumferences long

    bag = tmp_path / "live"
    topics = chunk_topics + [T.SCENARIO_TOPIC, T.GROUND_TRUTH_TOPIC, T.DETECTIONS_TOPIC]
    rec = procs.start(H.node_cmd("record", output=str(bag), topics=topics, discover_period=0.2), "record")
    det_json = tmp_path / "live-detector.json"
    det = procs.start(
        H.node_cmd(
            "detector", wild_channels=list(wild), axlebox_channels=list(axle), summary_json=str(det_json)
        ),
        "detector",
    )
    rec.wait_for("recording to", 30)
    det.wait_for("monitoring", 30)
    rec.wait_for("recording /rollnoise/detections", 30)  # matched first: the topic is volatile
    sim = procs.start(
        H.node_cmd(
            "simulator",
            scenario_file=str(SCENARIO),
            seed=SEED,
            pacing="max",
            duration_s=N_CHUNKS * N / H.FS,
            wait_for_subscribers=1,
            wait_for_subscriptions=len(chunk_topics) + len(wild) + len(axle),
        ),
        "simulator",
    )
    assert sim.wait(240) == 0, sim.output()
    for p in (det, rec):
        p.signal(signal.SIGINT)
        assert p.wait(30) == 0, p.output()
    msgs = H.bag_chunks(bag)

    # ground truth: the core's events, in sample order, stamped at their samples
    truth = msgs[T.absolute(T.GROUND_TRUTH_TOPIC)]
    assert [(m.type, m.wheelset, m.sample_index, m.defect) for m in truth] == [
        (e["type"], e["wheelset"], e["sample_index"], e["defect"]) for e in events
    ]
    assert [m.x_m for m in truth] == [e["x_m"] for e in events]
    assert all(json.loads(m.parameters_json) == e["parameters"] for m, e in zip(truth, events, strict=True))
    t0 = stamp_to_ns(truth[0].header.stamp) - events[0]["sample_index"] * 10**9 // 25600
    for m, e in zip(truth, events, strict=True):
        assert stamp_to_ns(m.header.stamp) - t0 == pytest.approx(e["stamp_s"] * 1e9, abs=1.0)
        assert m.header.frame_id == "track"

    # live detections: the core's reference detections, value for value (to 1e-9: one CI run
    # of the whole suite saw a severity 1.5e-14 off, the last bits of a run in another process)
    live = msgs[T.absolute(T.DETECTIONS_TOPIC)]
    assert sorted((m.type, m.sample_index, m.channel) for m in live) == sorted(
        (d["type"], d["sample_index"], d["channel"]) for d in reference
    )
    by_key = {(d["type"], d["sample_index"], d["channel"]): d for d in reference}
    for m in live:
        d = by_key[(m.type, m.sample_index, m.channel)]
        for name in DETECTION_VALUES:
            got, want = getattr(m, name), d[name]
            assert got == pytest.approx(want, rel=1e-9) or (math.isnan(got) and math.isnan(want)), name
        if m.type == "wheel_flat":  # in the crib's frame, within 5 ms of a flat impact
            assert m.header.frame_id == f"trackside_crib{m.channel}"
            impacts = [e["stamp_s"] for e in events if e["type"] == "flat_impact"]
            assert min(abs(t - d["stamp_s"]) for t in impacts) <= 0.005
    summary = json.loads(det_json.read_text())
    assert summary["detections"] == len(live) and summary["gaps"] == 0

    # indices that compare: each message's sample_index counts its own stream (the WILD stage
    # at 12.8 kHz, the engine at 25.6 kHz); sample_index / fs_hz is the time on one clock, and
    # scoring the messages by it gives the core's score
    assert {m.fs_hz for m in truth} == {25600.0}
    assert {m.fs_hz for m in live if m.type == "wheel_flat"} == {12800.0}
    for m in live:
        assert m.sample_index / m.fs_hz == pytest.approx(
            by_key[(m.type, m.sample_index, m.channel)]["stamp_s"]
        )
    fields = lambda m, names: {k: getattr(m, k) for k in names}  # noqa: E731
    as_msgs = (
        [fields(m, ("type", "wheelset", "sample_index", "fs_hz")) for m in live],
        [fields(m, ("type", "wheelset", "sample_index", "fs_hz", "defect")) for m in truth],
    )
    v = scenario.speed_mps
    assert score(*as_msgs, v) == score(reference, events, v)
    assert score(*as_msgs, v)["wheel_flat"]["hits"] >= 2

    # replay the streams (not the detections) into a second detector: the same detections
    bag2 = tmp_path / "replayed"
    rec2 = procs.start(
        H.node_cmd("record", output=str(bag2), topics=[T.DETECTIONS_TOPIC], discover_period=0.2), "record2"
    )
    det2 = procs.start(
        H.node_cmd("detector", wild_channels=list(wild), axlebox_channels=list(axle)), "detector2"
    )
    rec2.wait_for("recording to", 30)
    det2.wait_for("monitoring", 30)
    rec2.wait_for("recording /rollnoise/detections", 30)
    replay_topics = [T.absolute(t) for t in [*wild, *axle, T.SCENARIO_TOPIC]]
    rep = procs.start(
        H.node_cmd("replay", bag=str(bag), rate=4.0, topics=replay_topics, wait_for_subscribers=1), "replay"
    )
    assert rep.wait(120) == 0, rep.output()
    for p in (det2, rec2):
        p.signal(signal.SIGINT)
        assert p.wait(30) == 0, p.output()
    again = H.bag_chunks(bag2).get("/rollnoise/detections", [])
    assert _detections(again) == _detections(live)
