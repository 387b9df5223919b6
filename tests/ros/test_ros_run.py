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

# Executables installed to lib/rollnoise_ros/. simulator and spectra are added
# when those nodes exist.
EXECUTABLES = ["record", "replay"]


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
    assert get_package_prefix("rollnoise_interfaces") == str(prefix) or Path(
        get_package_prefix("rollnoise_interfaces")).resolve() == prefix.resolve()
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
    r = __import__("subprocess").run([H.ros2run_resolve("rollnoise_ros", "record"), "--help"],
                                     capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "flush_period" in r.stdout


def test_record_via_ros2run_explicit_topic_and_max_messages(tmp_path, procs):
    from rollnoise_ros.bag import open_bag

    out = tmp_path / "r"
    rec = procs.start([H.ros2run_resolve("rollnoise_ros", "record"), "--ros-args",
                       "-p", f"output:={out}", "-p", "topics:=['/rollnoise/rail_accel']",
                       "-p", "max_messages:=10", "-p", "discover_period:=0.2"], name="record")
    rec.wait_for("recording to", 30)
    pub = procs.start(H.publisher_args(["/rollnoise/rail_accel", "/rollnoise/wheel_accel"], 25, rate=100,
                                       seed=3, scenario=True,
                                       extra=("--wait-on", "/rollnoise/rail_accel")),
                      name="pub")
    assert rec.wait(60) == 0, rec.output()  # stops by itself after 10 messages
    r = open_bag(out)
    assert list(r.topics) == ["/rollnoise/rail_accel"]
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
        fs_hz, names, units = 1000.0, ("rail_accel",), ("m/s^2",)

    bag = tmp_path / "loopbag"
    w = BagWriter(bag)
    qos = [{"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile"}]
    w.add_topic("/rollnoise/rail_accel", "rollnoise_interfaces/msg/VibrationChunk", qos)
    w.add_topic("/rollnoise/other", "rollnoise_interfaces/msg/VibrationChunk", qos)
    for i in range(5):
        c = C()
        c.first_sample_index, c.data = i * 100, np.full((1, 100), float(i))
        raw = serialize_message(chunk_to_msg(c, i * 10**8))
        w.write("/rollnoise/rail_accel", raw, 10**18 + i * 10**8)
        w.write("/rollnoise/other", raw, 10**18 + i * 10**8)
    w.close()

    rclpy.init()
    try:
        node = rclpy.create_node("test_loop_sub")
        got = []
        node.create_subscription(VibrationChunk, "/rollnoise/rail_accel",
                                 lambda m: got.append(msg_to_arrays(m).first_sample_index), T.qos("chunk"))
        other = []
        node.create_subscription(VibrationChunk, "/rollnoise/other", lambda m: other.append(m),
                                 T.qos("chunk"))
        rep = procs.start([H.ros2run_resolve("rollnoise_ros", "replay"), "--ros-args",
                           "-p", f"bag:={bag}", "-p", "loop:=true", "-p", "rate:=10.0",
                           "-p", "topics:=['/rollnoise/rail_accel']", "-p", "wait_for_subscribers:=1"],
                          name="replay")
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

    from rollnoise_ros.params import ParamError
    from rollnoise_ros.record import Recorder

    rclpy.init(args=[])
    try:
        rec = Recorder(parameter_overrides=[Parameter("output", value=str(tmp_path / "inproc")),
                                            Parameter("flush_period", value=2)])
        assert rec.p["flush_period"] == 2.0 and rec.output == str(tmp_path / "inproc")
        rec.finish()
        rec.destroy_node()
        with pytest.raises(ParamError, match="'queue_depth' = 0 is out of range"):
            Recorder(parameter_overrides=[Parameter("output", value=str(tmp_path / "x")),
                                          Parameter("queue_depth", value=0)])
    finally:
        rclpy.try_shutdown()
    from rollnoise_ros.bag import open_bag

    assert open_bag(tmp_path / "inproc").message_count == 0
