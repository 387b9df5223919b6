"""The bag writer of ``rollnoise sweep``: every run as a rosbag2 MCAP bag (docs/sweeps.md §3).

:class:`BagRunWriter` is a run writer of the core's sweep (rollnoise_core.runwriter, kind
``bag``); :func:`available` is what the ``rollnoise`` command (rollnoise_ros.cli) injects
into ``rollnoise sweep``: the writer, or None when ROS 2 (rclpy, the rollnoise_interfaces
build, the bag libraries) cannot be imported here, and the sweep then writes .npz files.

A bag holds what the simulator node publishes (rollnoise_ros.topics): the single-channel
VibrationChunk topics of every wheelset (REP-103 signs) and the latched Scenario message,
plus one single-channel VibrationChunk topic per channel of each output stream of the
scenario (``/rollnoise/trackside/<sensor>/<quantity>``, ``/rollnoise/measured/<name>``;
vertical kinematics negated to z up as for the node's channels, forces as computed), with
the node's QoS profiles and frame ids. Stamps start at :data:`T0_NS` (a fixed epoch: a rerun
has the same stamps and samples; not the same bytes, since rclpy's CDR serialisation leaves
the alignment padding after strings uninitialised); a chunk's log time is the time after its
last sample, when a real-time stream would publish it; the sequence number of every message
of a span is the span's index in the run. The bag's custom data holds the run id and key.
"""

from __future__ import annotations

import json
from pathlib import Path

from rollnoise_core.chunk import Chunk
from rollnoise_core.runwriter import RunInfo, RunOutput
from rollnoise_ros import rosenv
from rollnoise_ros import topics as T

T0_NS = 946_684_800 * 10**9  # 2000-01-01T00:00:00Z: stamp of sample 0 of every run


def available() -> BagRunWriter | None:
    """The bag writer if ROS 2 and the bag libraries import here, else None (the sweep
    then writes .npz files and says so)."""
    try:
        rosenv.ament_prefix()  # the message definitions are looked up in the ament index
        import mcap.writer  # noqa: F401
        import rclpy.serialization  # noqa: F401

        import rollnoise_interfaces.msg  # noqa: F401
        from rollnoise_ros import bag  # noqa: F401
    except ImportError:
        return None
    return BagRunWriter()


def scenario_msg(
    scenario, case: str, seed: int, fs_hz: float, stamp_ns: int, frame_id: str, valid_from: int = 0
):
    """The rollnoise_interfaces/msg/Scenario of ``scenario`` (a rollnoise_core.Scenario) as the
    simulator node publishes it: ``case`` its case name, ``seed`` the roughness seed, ``fs_hz``
    the sample rate, ``stamp_ns`` the time of sample ``valid_from``, ``frame_id`` the track
    frame; ``parameters_json`` is the full scenario (``Scenario.to_dict()``)."""
    from rollnoise_interfaces.msg import Scenario as ScenarioMsg
    from rollnoise_ros.convert import ns_to_stamp

    s = scenario
    m = ScenarioMsg()
    ns_to_stamp(stamp_ns, m.header.stamp)
    m.header.frame_id = frame_id
    m.case_name = str(case)
    m.speed_mps = float(s.speed_mps)
    m.pad_stiffness_npm = float(s.track.pad.stiffness_npm)
    m.roughness_offset_db = float(s.roughness_offset_db)
    m.seed = int(seed)
    m.fs_hz = float(fs_hz)
    m.valid_from_sample_index = int(valid_from)
    m.wheelset_offsets_m = [float(w.offset_m) for w in s.wheelsets]
    m.sensor_names = [sn.name for sn in s.sensors]
    m.sensor_x_m = [float(sn.x_m) for sn in s.sensors]
    m.measurement_names = [x.name for x in s.measurements]
    m.parameters_json = json.dumps(s.to_dict(), sort_keys=True)
    return m


class BagRunWriter:
    """Run writer (rollnoise_core.runwriter): the run directory becomes the run's bag
    (``metadata.yaml``, ``<run id>_0.mcap``; module docstring)."""

    kind = "bag"
    description = "bags"

    def open(self, run_dir, run: RunInfo, sim) -> _BagRun:
        return _BagRun(Path(run_dir), run, sim)

    def __repr__(self) -> str:
        return "BagRunWriter()"


class _BagRun:
    def __init__(self, run_dir: Path, run: RunInfo, sim):
        from rclpy.serialization import serialize_message

        from rollnoise_ros.bag import BagWriter, qos_to_dict

        rosenv.ament_prefix()  # the message definitions are looked up in the ament index
        self.serialize = serialize_message
        self.specs = T.scenario_channels(run.scenario)  # the topics the simulator node publishes
        self.writer = BagWriter(
            run_dir, custom_data={"rollnoise.run_id": run.run_id, "rollnoise.run_key": run.run_key}
        )
        chunk_qos = [qos_to_dict(T.qos("chunk"))]
        for ch in self.specs:
            self.writer.add_topic(T.absolute(ch.topic), T.VIBRATION_CHUNK_TYPE, chunk_qos)
        topic = T.absolute(T.SCENARIO_TOPIC)
        self.writer.add_topic(topic, T.SCENARIO_TYPE, [qos_to_dict(T.qos("scenario"))])
        m = scenario_msg(run.scenario, run.case, run.seed, sim.fs, T0_NS, T.TRACK_FRAME)
        self.writer.write(topic, serialize_message(m), T0_NS)
        self.seq = 0

    def write(self, span) -> None:
        from rollnoise_ros.convert import chunk_to_msg, sample_time_ns

        c, streams = span.chunk, span.streams
        for ch in self.specs:
            src = c if not ch.stream else streams.get(ch.stream)
            if src is None:  # a stream that completed nothing in this span
                continue
            row = src[ch.core_channel] * ch.quantity.sign
            view = Chunk(src.first_sample_index, src.fs_hz, (ch.name,), (ch.quantity.unit,), row[None, :])
            stamp = sample_time_ns(T0_NS, src.first_sample_index, src.fs_hz)
            log = sample_time_ns(T0_NS, src.first_sample_index + src.n_samples, src.fs_hz)
            msg = chunk_to_msg(view, stamp, frame_id=ch.frame)
            self.writer.write(T.absolute(ch.topic), self.serialize(msg), log, sequence=self.seq)
        self.seq += 1

    def close(self) -> RunOutput:
        self.writer.close()
        return RunOutput("")  # the run directory is the bag

    def abort(self) -> None:
        try:
            self.writer.close()
        except Exception:  # the run failed already; its staging directory is removed
            pass
