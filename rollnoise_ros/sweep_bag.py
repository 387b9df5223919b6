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

from pathlib import Path

from rollnoise_core.runwriter import RunInfo, RunOutput
from rollnoise_ros import convert, rosenv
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
        m = convert.scenario_to_msg(run.scenario, 0, T0_NS, sim.fs, run.seed, run.case, T.TRACK_FRAME)
        self.writer.write(topic, serialize_message(m), T0_NS)
        self.seq = 0

    def write(self, span) -> None:
        for ch in self.specs:
            one = convert.channel_chunk(ch, span.chunk, span.streams)  # the node's channel, signs
            if one is None:  # a stream that completed nothing in this span
                continue
            stamp = convert.sample_time_ns(T0_NS, one.first_sample_index, one.fs_hz)
            log = convert.sample_time_ns(T0_NS, one.first_sample_index + one.n_samples, one.fs_hz)
            msg = convert.chunk_to_msg(one, stamp, frame_id=ch.frame)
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
