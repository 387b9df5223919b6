"""`ros2 run` compatibility: ament index, package.xml, executables resolved by the
ros2run rule and run with --ros-args -p ..."""

import os
import signal
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as H

# Executables installed to lib/rollnoise_ros/.
EXECUTABLES = ["detector", "foxglove", "record", "replay", "simulator", "spectra"]


def test_ament_index_and_package_xml():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix("rollnoise_ros"))
    assert prefix.resolve() == Path(sys.prefix).resolve()
    assert (prefix / "share/ament_index/resource_index/packages/rollnoise_ros").is_file()
    root = ET.parse(Path(get_package_share_directory("rollnoise_ros")) / "package.xml").getroot()
    assert root.findtext("name") == "rollnoise_ros"
    deps = {d.text for d in root.iter("depend")}
    assert {"rclpy", "std_msgs", "diagnostic_msgs", "rosgraph_msgs", "rollnoise_interfaces"} <= deps
    assert root.find("export/build_type").text == "ament_python"
    # the interface package is registered as a rosidl interface package
    assert (
        get_package_prefix("rollnoise_interfaces") == str(prefix)
        or Path(get_package_prefix("rollnoise_interfaces")).resolve() == prefix.resolve()
    )
    assert (prefix / "share/ament_index/resource_index/rosidl_interfaces/rollnoise_interfaces").is_file()


def test_executables_resolve_like_ros2_run():
    from ament_index_python.packages import get_package_prefix

    libdir = Path(get_package_prefix("rollnoise_ros")) / "lib" / "rollnoise_ros"
    present = sorted(p.name for p in libdir.iterdir() if os.access(p, os.X_OK))
    assert present == sorted(EXECUTABLES)  # nothing else executable: no duplicate matches
    for exe in EXECUTABLES:
        path = H.ros2run_resolve("rollnoise_ros", exe)
        assert path.parent == libdir
        assert oct(path.stat().st_mode & 0o777) == "0o755"
        assert path.read_text().splitlines()[0] == "#!/usr/bin/env python3"
    with pytest.raises(LookupError):
        H.ros2run_resolve("rollnoise_ros", "no_such_exe")
    for exe, param in (
        ("record", "flush_period"),
        ("simulator", "pacing"),
        ("spectra", "nperseg"),
        ("detector", "wild_channels"),
        ("foxglove", "message_backlog_size"),
    ):
        r = __import__("subprocess").run(
            [H.ros2run_resolve("rollnoise_ros", exe), "--help"], capture_output=True, text=True, timeout=60
        )
        assert r.returncode == 0 and param in r.stdout, (exe, r.stdout, r.stderr)


def test_record_via_ros2run_explicit_topic_and_max_messages(tmp_path, procs):
    from rollnoise_ros.bag import open_bag

    out = tmp_path / "r"
    rec = procs.start(
        [
            H.ros2run_resolve("rollnoise_ros", "record"),
            "--ros-args",
            "-p",
            f"output:={out}",
            "-p",
            "topics:=['wheelset_0/rail_acceleration']",  # relative: in the node's namespace
            "-p",
            "max_messages:=10",
            "-p",
            "discover_period:=0.2",
        ],
        name="record",
    )
    rec.wait_for("recording to", 30)
    pub = procs.start(
        H.publisher_args(
            ["/rollnoise/wheelset_0/rail_acceleration", "/rollnoise/wheelset_0/wheel_acceleration"],
            25,
            rate=100,
            seed=3,
            scenario=True,
            extra=("--wait-on", "/rollnoise/wheelset_0/rail_acceleration"),
        ),
        name="pub",
    )
    assert rec.wait(60) == 0, rec.output()  # stops by itself after 10 messages
    r = open_bag(out)
    assert list(r.topics) == ["/rollnoise/wheelset_0/rail_acceleration"]
    assert r.message_count == 10
    from rclpy.serialization import deserialize_message

    from rollnoise_interfaces.msg import VibrationChunk

    idx = [deserialize_message(m.data, VibrationChunk).first_sample_index for m in r.messages()]
    assert np.all(np.diff(idx) == 1024)
    pub.kill()


def test_replay_via_ros2run_loops_and_publishes(tmp_path, procs):
    import rclpy
    from rclpy.serialization import serialize_message

    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import BagWriter
    from rollnoise_ros.convert import chunk_to_msg, msg_to_arrays

    class C:
        fs_hz, names, units = 1000.0, ("wheelset_0/rail_acceleration",), ("m/s^2",)

    bag = tmp_path / "loopbag"
    w = BagWriter(bag)
    qos = [{"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile"}]
    w.add_topic("/rollnoise/wheelset_0/rail_acceleration", "rollnoise_interfaces/msg/VibrationChunk", qos)
    w.add_topic("/rollnoise/other", "rollnoise_interfaces/msg/VibrationChunk", qos)
    for i in range(5):
        c = C()
        c.first_sample_index, c.data = i * 100, np.full((1, 100), float(i))
        raw = serialize_message(chunk_to_msg(c, i * 10**8))
        w.write("/rollnoise/wheelset_0/rail_acceleration", raw, 10**18 + i * 10**8)
        w.write("/rollnoise/other", raw, 10**18 + i * 10**8)
    w.close()

    rclpy.init()
    try:
        node = rclpy.create_node("test_loop_sub")
        got = []
        node.create_subscription(
            VibrationChunk,
            "/rollnoise/wheelset_0/rail_acceleration",
            lambda m: got.append(msg_to_arrays(m).first_sample_index),
            T.qos("chunk"),
        )
        other = []
        node.create_subscription(
            VibrationChunk, "/rollnoise/other", lambda m: other.append(m), T.qos("chunk")
        )
        rep = procs.start(
            [
                H.ros2run_resolve("rollnoise_ros", "replay"),
                "--ros-args",
                "-p",
                f"bag:={bag}",
                "-p",
                "loop:=true",
                "-p",
                "rate:=10.0",
                "-p",
                "topics:=['/rollnoise/wheelset_0/rail_acceleration']",
                "-p",
                "wait_for_subscribers:=1",
            ],
            name="replay",
        )
        deadline = time.monotonic() + 60
        while len(got) < 12 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        rep.signal(signal.SIGINT)
        assert rep.wait(30) == 0, rep.output()
        assert len(got) >= 12, rep.output()
        # looped: the recorded indices repeat in order
        assert got[:12] == [0, 100, 200, 300, 400] * 2 + [0, 100]
        assert other == []  # not selected by `topics`
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_nodes_accept_parameter_overrides_in_process(tmp_path):
    """A launcher (`rollnoise up`) can create the nodes in one process with parameter_overrides."""
    import rclpy
    from rclpy.parameter import Parameter

    from rollnoise_ros.nodes.record import Recorder
    from rollnoise_ros.params import ParamError

    rclpy.init(args=[])
    try:
        rec = Recorder(
            parameter_overrides=[
                Parameter("output", value=str(tmp_path / "inproc")),
                Parameter("flush_period", value=2),
            ]
        )
        assert rec.p["flush_period"] == 2.0 and rec.output == str(tmp_path / "inproc")
        rec.finish()
        rec.destroy_node()
        with pytest.raises(ParamError, match="'queue_depth' = 0 is out of range"):
            Recorder(
                parameter_overrides=[
                    Parameter("output", value=str(tmp_path / "x")),
                    Parameter("queue_depth", value=0),
                ]
            )
    finally:
        rclpy.try_shutdown()
    from rollnoise_ros.bag import open_bag

    assert open_bag(tmp_path / "inproc").message_count == 0


def test_simulator_via_ros2run_publishes(procs):
    """chunks on the three topics, the latched scenario, /clock and /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import stamp_to_ns

    with H.RosNode("test_sim_run") as rn:
        col = H.ChunkCollector(rn.node, H.CHUNK_TOPICS, qos_kind="chunk")
        diags, clocks = [], []
        rn.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS_TOPIC, diags.append, T.qos("diagnostics"))
        rn.node.create_subscription(Clock, T.CLOCK_TOPIC, clocks.append, T.qos("clock"))
        sim = procs.start(
            [
                H.ros2run_resolve("rollnoise_ros", "simulator"),
                "--ros-args",
                "-p",
                "case:=soft-300",
                "-p",
                "chunk_size:=2048",
                "-p",
                "pacing:=factor",
                "-p",
                "rate_factor:=2.0",
                "-p",
                "duration_s:=2.5",
                "-p",
                "publish_clock:=true",
                "-p",
                "wait_for_subscribers:=1",
            ],
            name="simulator",
        )
        rn.spin_until(lambda: col.count() >= 31 and col.scenarios and diags, 60, "chunks and diagnostics")
        assert sim.wait(30) == 0, sim.output()
        rn.spin_for(0.3)
    assert col.count() == 32  # 2.5 s at 25.6 kHz in chunks of 2048, rounded up
    for c in T.channels(1):
        H.assert_contiguous(col.indices(T.absolute(c.topic)), 2048)
    assert col.scenarios[0].case_name == "soft-300" and col.scenarios[0].pad_stiffness_npm == 100e6
    stamps = [a.stamp_ns for a in col.chunks["/rollnoise/wheelset_0/rail_acceleration"]]
    # sim time = time of each chunk's first sample (/clock is depth 1: a value may be overtaken)
    ticks = [stamp_to_ns(c.clock) for c in clocks]
    assert set(ticks) <= set(stamps) and ticks == sorted(ticks) and len(ticks) >= len(stamps) // 2
    assert ticks[-1] == stamps[-1]
    status = diags[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.name == "simulator: pacing"
    for key in (
        "real_time_factor",
        "deadline_misses",
        "lost_contact_samples",
        "table_build_s",
        "late_fraction",
        "chunks_published",
    ):
        assert key in values, key
    assert "published 32 chunks per topic" in sim.output()


def test_spectra_via_ros2run_publishes_when_fed_and_reports_a_gap(procs):
    """Fed by this test: measured, FD and TD-FD spectra; a missing chunk is logged, counted on
    /diagnostics, and the average restarts after it."""
    import json

    from diagnostic_msgs.msg import DiagnosticArray

    from rollnoise_core.scenario import from_parameters
    from rollnoise_interfaces.msg import Scenario, Spectrum, VibrationChunk
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import chunk_to_msg, ns_to_stamp

    spc = procs.start(
        [
            H.ros2run_resolve("rollnoise_ros", "spectra"),
            "--ros-args",
            "-p",
            "channels:=['wheelset_0/rail_acceleration']",
            "-p",
            "nperseg:=1024",
            "-p",
            "publish_period:=0.05",
        ],
        name="spectra",
    )
    spc.wait_for("spectra of", 30)

    class C:
        fs_hz, names, units = H.FS, ("wheelset_0/rail_acceleration",), ("m/s^2",)

    with H.RosNode("test_spectra_run") as rn:
        got, diags = [], []
        rn.node.create_subscription(Spectrum, H.SPECTRA, got.append, T.qos("spectra"))
        rn.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS_TOPIC, diags.append, T.qos("diagnostics"))
        pub = rn.node.create_publisher(
            VibrationChunk, "/rollnoise/wheelset_0/rail_acceleration", T.qos("chunk")
        )
        spub = rn.node.create_publisher(Scenario, H.SCENARIO, T.qos("scenario"))
        m = Scenario()
        ns_to_stamp(H.T0_NS, m.header.stamp)
        m.case_name, m.fs_hz, m.valid_from_sample_index = "stiff-300", H.FS, 0
        m.parameters_json = json.dumps(from_parameters("stiff-300").to_dict())
        spub.publish(m)
        rn.spin_until(lambda: pub.get_subscription_count() >= 1, 30, "the spectra subscription")
        rng = np.random.default_rng(1)
        for k in list(range(10)) + list(range(11, 21)):  # chunk 10 is missing
            c = C()
            c.first_sample_index, c.data = k * 1024, rng.standard_normal((1, 1024))
            pub.publish(chunk_to_msg(c, H.T0_NS + k * 40_000_000))
            rn.spin_for(0.02)
        rn.spin_until(
            lambda: (
                any(g.first_sample_index >= 11 * 1024 for g in got)
                and any(v.value == "1" for d in diags for s in d.status for v in s.values if v.key == "gaps")
                and any(
                    v.value == "1"
                    for d in diags
                    for s in d.status
                    for v in s.values
                    if v.key == "lost_chunks"
                )
            ),
            30,
            "spectra after the gap",
        )
    kinds = {(g.kind, g.band_type) for g in got}
    assert kinds == {
        (Spectrum.KIND_MEASURED, Spectrum.BAND_NARROWBAND),
        (Spectrum.KIND_MEASURED, Spectrum.BAND_THIRD_OCTAVE),
        (Spectrum.KIND_FD_PREDICTION, Spectrum.BAND_NARROWBAND),
        (Spectrum.KIND_FD_PREDICTION, Spectrum.BAND_THIRD_OCTAVE),
        (Spectrum.KIND_TD_MINUS_FD, Spectrum.BAND_THIRD_OCTAVE),
    }
    measured = [g for g in got if g.kind == Spectrum.KIND_MEASURED]
    # no average straddles the gap: every one lies entirely before or entirely after it
    for g in measured:
        assert g.last_sample_index < 10 * 1024 or g.first_sample_index >= 11 * 1024, (
            g.first_sample_index,
            g.last_sample_index,
        )
    spc.signal(signal.SIGINT)
    assert spc.wait(30) == 0
    assert (
        "gap in wheelset_0/rail_acceleration (wheelset_0/rail_acceleration): "
        "expected first_sample_index 10240, got 11264" in spc.output()
    )
