"""Recorder node: raw serialized messages -> rosbag2-compatible MCAP bag.

    ros2 run rollnoise_ros record --ros-args -p output:=bags/run1
    rollnoise-record --ros-args -p output:=bags/run1 -p duration:=10.0

Subscribes with ``raw=True`` (no decoding) to the topics in ``topics``, or,
if that is empty, to every advertised topic under ``discover_prefix``
(default: the node's namespace, ``/rollnoise``) and to ``/tf`` and ``/tf_static`` (the
frames of those streams), found at start and re-checked every
``discover_period`` seconds. Message types and the publishers' QoS come from
the ROS graph; the QoS is stored in ``offered_qos_profiles`` (MCAP channel
metadata and metadata.yaml) so replay can offer the same.

The subscription QoS adapts to the publishers like rosbag2: RELIABLE if all
publishers are reliable, TRANSIENT_LOCAL if all are transient-local (so the
latched scenario is recorded even if it was published before the recorder
started). History: KEEP_LAST(``queue_depth``, default ``topics.CONSUMER_DEPTH``
= 1000 messages per topic), so a recorder that falls behind holds a bounded
backlog; what it loses beyond that, and what a publisher dropped while the
recorder was stopped, it counts from the publishers' sequence numbers
(:mod:`rollnoise_ros.intake`) and reports: WARN on ``/diagnostics`` (1 Hz,
status ``rollnoise record``, also when its callbacks lag more than
``topics.BEHIND_S`` behind the reception), in its summary line and in
``summary_json``. Relative names in ``topics`` and ``discover_prefix`` are resolved in
the node's namespace. ``history:=keep_all`` is bounded only by the DDS resource
limits (Fast DDS: 5000 messages per topic).

Log time of a message = its receive time (system clock); publish time = its
source timestamp. See :mod:`rollnoise_ros.bag` for the file format and the
crash-safety bound; ``rollnoise-bag recover DIR`` repairs a bag whose recorder
was killed.

Stops on SIGINT/SIGTERM (after taking the messages that already reached the
process, see :func:`rollnoise_ros.nodes.base.drain`; the bag is complete and
indexed), after ``duration`` seconds or ``max_messages`` messages.
"""

from rollnoise_ros import rosenv

rosenv.start_node("record")  # before rclpy is imported

import threading  # noqa: E402
import time  # noqa: E402
from datetime import datetime, timezone  # noqa: E402

from rollnoise_ros import topics as T  # noqa: E402
from rollnoise_ros.bag import DEFAULT_CHUNK_SIZE, BagWriter, message_definition, qos_to_dict  # noqa: E402
from rollnoise_ros.nodes.base import RollnoiseNode, Status, import_message_class, run  # noqa: E402
from rollnoise_ros.params import Param  # noqa: E402
from rollnoise_ros.stats import Intake  # noqa: E402
from rollnoise_ros.topics import BEHIND_S, CONSUMER_DEPTH, LOSS_HOLD_S  # noqa: E402
from rollnoise_ros.watchdog import FeedWatchdog  # noqa: E402


def default_output() -> str:
    return "bags/rollnoise_" + datetime.now(timezone.utc).strftime("%Y%m%d_%H%M%S")


class Recorder(RollnoiseNode):
    PROG = "record"
    NODE_NAME = "record"
    PARAMS = [
        Param(
            "output",
            "",
            "Bag directory to create (must not exist, or be empty); empty = bags/rollnoise_<UTC date_time>",
        ),
        Param(
            "topics",
            [],
            "Topics to record (relative ones in the node's namespace); empty = every advertised topic "
            "under discover_prefix",
            type=list,
        ),
        Param(
            "discover_prefix",
            "",
            "Namespace whose topics are recorded when topics is empty; empty = the node's namespace",
        ),
        Param("discover_period", 1.0, "Period of the check for new topics", lo=0.05, hi=60.0, unit="s"),
        Param(
            "chunk_size",
            DEFAULT_CHUNK_SIZE,
            "MCAP chunk size: a chunk is written when it reaches this size",
            lo=4096,
            hi=64 * 1024 * 1024,
            unit="bytes",
        ),
        Param(
            "flush_period",
            0.5,
            "A partly filled chunk is written after this time, which bounds the data lost by a SIGKILL",
            lo=0.05,
            hi=60.0,
            unit="s",
        ),
        Param(
            "history",
            "keep_last",
            "Subscription history: keep_last (a recorder that falls behind holds the newest "
            "queue_depth messages per topic; older ones are dropped, counted and reported) or "
            "keep_all (bounded only by the DDS resource limits, Fast DDS: 5000 per topic)",
            choices=("keep_all", "keep_last"),
        ),
        Param(
            "queue_depth",
            CONSUMER_DEPTH,
            "KEEP_LAST depth of each subscription (history keep_last): the backlog a recorder "
            "that falls behind may hold",
            lo=1,
            hi=100000,
            unit="messages",
        ),
        Param(
            "max_bag_duration_s",
            0.0,
            "Split the bag: a new MCAP file once one spans this time (rosbag2's --max-bag-duration); "
            "0 = one file",
            lo=0.0,
            hi=1e7,
            unit="s",
        ),
        Param(
            "max_bag_size_mb",
            0.0,
            "Split the bag: a new MCAP file once one holds this much (rosbag2's --max-bag-size); "
            "0 = no limit",
            lo=0.0,
            hi=1e7,
            unit="MB",
        ),
        Param("duration", 0.0, "Stop after this time; 0 = until SIGINT/SIGTERM", lo=0.0, hi=1e7, unit="s"),
        Param("max_messages", 0, "Stop after this many messages; 0 = unlimited", lo=0, hi=2**62),
        Param(
            "summary_json",
            "",
            "Write the recording's figures to this JSON file at the end (empty = none, - = stdout)",
        ),
        Param(
            "executor",
            "single",
            "rclpy executor: single (SingleThreadedExecutor) or events "
            "(rclpy's experimental EventsExecutor: faster, but log time = callback time)",
            choices=("single", "events"),
        ),
    ]

    def setup(self):
        out = self.p["output"] or default_output()
        self.check_output("output", out, directory=True)
        self.watchdog = FeedWatchdog(self, self.publish_diagnostics)
        self.writer = BagWriter(
            out,
            chunk_size=self.p["chunk_size"],
            max_duration_s=self.p["max_bag_duration_s"],
            max_size_mb=self.p["max_bag_size_mb"],
            custom_data={
                "recorder": "rollnoise_ros.nodes.record",
                "log_time": "receive time (system clock, ns); publish_time = source timestamp",
            },
        )
        self.output = str(self.writer.path)
        prefix = self._resolve(self.p["discover_prefix"] or self.get_namespace()).rstrip("/")
        self._prefix = prefix
        self._explicit = [self._resolve(t) for t in self.p["topics"]]
        self._subs = {}
        self._skipped: set[str] = set()
        self._t0 = time.monotonic()
        self._stop_ns = None
        self._lock = threading.Lock()
        self._last_flush_count = 0
        self.intake = Intake()
        self.get_logger().info(
            f"recording to {self.output} "
            + (f"topics {self._explicit}" if self._explicit else f"all topics under {prefix}/")
        )
        self.create_timer(self.p["discover_period"], self._discover)
        self.create_timer(self.p["flush_period"], self._flush)
        if self.p["duration"] > 0:
            self.create_timer(min(0.1, self.p["duration"]), self._check_duration)
        self._discover()

    def make_executor(self):
        if self.p["executor"] == "events":
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        return None

    def request_stop(self):
        """SIGINT/SIGTERM: keep what was received before now, then stop (see base.drain)."""
        self._stop_ns = time.time_ns()

    @property
    def received(self) -> int:
        """Messages written so far (base.drain watches it)."""
        return self.writer.message_count

    def _resolve(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        return self.resolve_topic_name(topic)

    def _wanted(self, name: str) -> bool:
        if self._explicit:
            return name in self._explicit
        return name.startswith(self._prefix + "/") or name == self._prefix or name in T.TF_TOPICS

    def _discover(self):
        if self.done:
            return
        graph = self.watchdog.receiver.node  # the participant that receives (reception.py)
        for name, types in graph.get_topic_names_and_types():
            if name in self._subs:
                self.intake.publishers(name, graph.count_publishers(name))
                continue
            if not self._wanted(name):
                continue
            if len(types) != 1:
                self._skip_once(name, f"it has {len(types)} types {types}")
                continue
            pubs = graph.get_publishers_info_by_topic(name)
            if not pubs:
                continue  # only subscribers so far; re-check later
            msg_type = types[0]
            try:
                cls = import_message_class(msg_type)
            except (ImportError, AttributeError):
                self._skip_once(name, f"its type {msg_type} cannot be imported (package not installed?)")
                continue
            qos_list = [qos_to_dict(e.qos_profile) for e in pubs]
            type_hash = str(pubs[0].topic_type_hash)
            if type_hash == "INVALID":
                type_hash = ""
            self.writer.add_topic(name, msg_type, qos_list, type_hash, message_definition(msg_type))
            self.intake.publishers(name, len(pubs))
            qos = T.subscription_qos(pubs, self.p["queue_depth"], self.p["history"] == "keep_all")
            self._subs[name] = self.watchdog.subscribe(
                name,
                lambda node, c=cls, n=name, q=qos: node.create_subscription(
                    c, n, self._callback_for(n), q, raw=True
                ),
            )
            self.get_logger().info(f"recording {name} [{msg_type}] from {len(pubs)} publisher(s)")

    def _skip_once(self, name, why):
        if name not in self._skipped:
            self._skipped.add(name)
            self.get_logger().warning(f"not recording {name}: {why}")

    def _callback_for(self, topic: str):
        writer = self.writer
        intake = self.intake
        limit = self.p["max_messages"]
        lock = self._lock  # callbacks may run in several threads (MultiThreadedExecutor)

        def cb(raw: bytes, info) -> None:
            now = time.time_ns()
            recv = info.get("received_timestamp") or now
            with lock:
                if self.done:
                    return
                if self._stop_ns is not None and recv > self._stop_ns:
                    self.done = True  # arrived after the stop request: everything before is in
                    return
                seq = info.get("publication_sequence_number") or 0
                writer.write(topic, raw, recv, info.get("source_timestamp") or recv, seq)
                self.watchdog.arrived(topic)
                lost = intake.add(topic, seq, recv, now)
                if lost:
                    self.get_logger().warning(
                        f"{topic}: {lost} message(s) lost before this one (publisher sequence "
                        f"numbers {seq - lost}..{seq - 1} never arrived; the recorder fell behind "
                        "or was stopped)",
                        throttle_duration_sec=5.0,
                    )
                if limit and writer.message_count >= limit:
                    self.done = True

        def cb_events(raw: bytes) -> None:
            # rclpy 7.1's EventsExecutor fails on (msg, info) callbacks: log and
            # publish time are the callback time here.
            now = time.time_ns()
            with lock:
                if self.done:
                    return
                if self._stop_ns is not None and now > self._stop_ns + 10**8:
                    self.done = True  # no receive time here: 0.1 s of slack for what was queued
                    return
                writer.write(topic, raw, now, now)
                intake.add(topic, None, None, now)  # no sequence numbers: losses not counted
                if limit and writer.message_count >= limit:
                    self.done = True

        return cb_events if self.p["executor"] == "events" else cb

    def _flush(self):
        with self._lock:
            n = self.writer.message_count
            if n != self._last_flush_count and not self.writer.closed:
                self.writer.flush()
                self._last_flush_count = n

    def diagnostics(self) -> list[Status]:
        lost, lag = self.intake.window(LOSS_HOLD_S)
        if lost:
            level, message = (
                "warn",
                f"{lost} message(s) lost in the last {LOSS_HOLD_S:g} s (publisher sequence gaps)",
            )
        elif lag > BEHIND_S:
            level, message = "warn", f"behind: callbacks {lag:.1f} s after the reception"
        else:
            level, message = "ok", f"recording {len(self._subs)} topic(s)"
        values = {
            "messages_written": self.writer.message_count,
            "lost_messages": self.intake.lost,
            "lag_max_s_last_second": f"{lag:.3f}",
            "lag_max_s": f"{self.intake.lag_max_s:.3f}",
            "topics": len(self._subs),
            "bag": self.output,
        }
        for name, t in self.intake.topics.items():
            values[f"{name}.lost"] = t.lost if t.single_publisher else "not counted (several publishers)"
        return [Status("bag", level, message, values), self.watchdog.status()]

    def _check_duration(self):
        if time.monotonic() - self._t0 >= self.p["duration"]:
            self.done = True

    def finish(self):
        with self._lock:
            self.done = True  # a callback still running in another thread writes nothing more
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        with self._lock:
            info = self.writer.close()
        counts = ", ".join(
            f"{t['topic_metadata']['name']}: {t['message_count']}" for t in info["topics_with_message_count"]
        )
        lost = self.intake.lost
        self.say(
            f"wrote {info['message_count']} messages "
            f"({info['duration']['nanoseconds'] / 1e9:.3f} s) to {self.output}"
            + (f" [{counts}]" if counts else "")
            + (f"; {lost} message(s) lost (publisher sequence gaps)" if lost else "")
            + f"; max lag {self.intake.lag_max_s:.3f} s"
        )
        resub = {**self.watchdog.summary(), "files": len(self.writer.files)}
        self.write_summary(
            {"bag": self.output, "messages": info["message_count"], **self.intake.summary(), **resub}
        )


def main(argv=None) -> int:
    return run(Recorder, argv)


if __name__ == "__main__":
    raise SystemExit(main())
