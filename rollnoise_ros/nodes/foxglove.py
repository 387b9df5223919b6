"""Foxglove live view: every rollnoise topic served over the Foxglove WebSocket protocol.

    ros2 run rollnoise_ros foxglove            # ws://127.0.0.1:8765
    rollnoise-foxglove --ros-args -p port:=8766
    rollnoise up --foxglove [PORT]

Subscribes with ``raw=True`` to the topics in ``topics``, or, if that is empty, to every
advertised topic under the node's namespace and to ``/tf`` and ``/tf_static`` (found at start
and every ``discover_period``), and logs each message's CDR bytes unchanged to a foxglove-sdk
channel of the same name with the topic's ``ros2msg`` schema (the definition rosbag2 stores,
rollnoise_ros.bag.message_definition) and ``cdr`` encoding, so that Foxglove decodes every
field by name. The server binds to ``host`` (default 127.0.0.1, this machine only; another
address only when given).

A slow or vanished client never slows the simulator: this node is a consumer of its own,
whose subscriptions are KEEP_LAST(``queue_depth``) (what it misses is counted from the
publishers' sequence numbers, as the recorder counts, and reported on ``/diagnostics``), and
foxglove-sdk keeps at most ``message_backlog_size`` messages per client, dropping the oldest
for a client that does not keep up (those drops happen inside the SDK and are not counted
here). A feed watchdog (rollnoise_ros.watchdog) resubscribes a topic that stalls.
"""

from rollnoise_ros import rosenv

rosenv.start_node("foxglove")  # before rclpy is imported

import time  # noqa: E402

from rollnoise_ros import topics as T  # noqa: E402
from rollnoise_ros.bag import message_definition  # noqa: E402
from rollnoise_ros.nodes.base import (  # noqa: E402
    RollnoiseNode,
    Status,
    UsageError,
    import_message_class,
    run,
)
from rollnoise_ros.params import Param  # noqa: E402
from rollnoise_ros.stats import Intake  # noqa: E402
from rollnoise_ros.topics import CONSUMER_DEPTH  # noqa: E402
from rollnoise_ros.watchdog import FeedWatchdog  # noqa: E402

DEFAULT_PORT = 8765
#: The WebSocket subprotocol foxglove-sdk 0.20 .. 0.30 accepts (docs/ROS.md, "Live view")
SUBPROTOCOL = "foxglove.sdk.v1"


class FoxgloveBridge(RollnoiseNode):
    """The live-view server (module docstring)."""

    PROG = "foxglove"
    NODE_NAME = "rollnoise_foxglove"
    PARAMS = [
        Param("host", "127.0.0.1", "Address the WebSocket server binds to (127.0.0.1: this machine only)"),
        Param("port", DEFAULT_PORT, "TCP port of the server (0: any free port, printed)", lo=0, hi=65535),
        Param("topics", [""], "Topics to serve; empty = every topic under the namespace, /tf and /tf_static"),
        Param("discover_period", 1.0, "Period of the check for new topics", lo=0.05, hi=60.0, unit="s"),
        Param("queue_depth", CONSUMER_DEPTH, "KEEP_LAST depth of each subscription", lo=1, hi=100000),
        Param(
            "message_backlog_size",
            1024,
            "Messages foxglove-sdk keeps per client before it drops the oldest",
            lo=1,
            hi=1_000_000,
        ),
        Param(
            "summary_json", "", "Write the figures to this JSON file at the end (empty = none, - = stdout)"
        ),
    ]

    def setup(self):
        import foxglove

        self._fox = foxglove
        self.intake = Intake()
        self.watchdog = FeedWatchdog(self, self.publish_diagnostics)
        self._explicit = {self.resolve_topic_name(t) for t in self.p["topics"] if t}
        self._prefix = self.get_namespace().rstrip("/")
        self._channels: dict[str, object] = {}
        self._skipped: set[str] = set()
        self.sent = 0
        try:
            self.server = foxglove.start_server(
                name="rollnoise",
                host=self.p["host"],
                port=self.p["port"],
                message_backlog_size=self.p["message_backlog_size"],
            )
        except Exception as exc:  # the SDK's own error type: address in use, bad host
            raise UsageError(f"cannot serve on {self.p['host']}:{self.p['port']}: {exc}") from None
        self.get_logger().info(f"serving ws://{self.p['host']}:{self.server.port} ({SUBPROTOCOL})")
        self._discover()
        self.create_timer(self.p["discover_period"], self._discover)

    def _wanted(self, name: str) -> bool:
        if self._explicit:
            return name in self._explicit
        return name.startswith(self._prefix + "/") or name in T.TF_TOPICS

    def _discover(self) -> None:
        graph = self.watchdog.receiver.node  # the participant that receives (reception.py)
        for name, types in graph.get_topic_names_and_types():
            if name in self._channels or name in self._skipped or not self._wanted(name):
                continue
            pubs = graph.get_publishers_info_by_topic(name)
            if len(types) != 1 or not pubs:
                continue
            try:
                cls = import_message_class(types[0])
                enc, text = message_definition(types[0])
            except (ImportError, AttributeError, LookupError) as exc:
                self._skipped.add(name)
                self.get_logger().warning(f"not serving {name}: {exc}")
                continue
            schema = self._fox.Schema(name=types[0], encoding=enc, data=text.encode("utf-8"))
            self._channels[name] = self._fox.Channel(name, schema=schema, message_encoding="cdr")
            qos = T.subscription_qos(pubs, self.p["queue_depth"])
            self.watchdog.subscribe(name, self._factory(cls, name, qos))
            self.intake.publishers(name, len(pubs))
            self.get_logger().info(f"serving {name} [{types[0]}]")

    def _factory(self, cls, name: str, qos):
        return lambda node: node.create_subscription(cls, name, self._forward(name), qos, raw=True)

    def _forward(self, topic: str):
        channel, intake = self._channels[topic], self.intake

        def cb(raw: bytes, info) -> None:
            now = time.time_ns()
            recv = info.get("received_timestamp") or now
            channel.log(raw, log_time=recv)
            self.sent += 1
            self.watchdog.arrived(topic)
            intake.add(topic, info.get("publication_sequence_number") or 0, recv, now)

        return cb

    def diagnostics(self) -> list[Status]:
        lost, _ = self.intake.window()
        values = {
            "topics": len(self._channels),
            "messages_served": self.sent,
            "lost_messages": self.intake.lost,
        }
        if lost:
            status = Status("server", "warn", f"{lost} message(s) lost in the last second", values)
        else:
            status = Status(
                "server", "ok", f"serving {len(self._channels)} topic(s) on port {self.server.port}", values
            )
        return [status, self.watchdog.status()]

    def finish(self) -> None:
        self.server.stop()
        self.write_summary(
            {"topics": sorted(self._channels), "messages_served": self.sent, "port": self.server.port,
             **self.watchdog.summary(), **self.intake.summary()}
        )  # fmt: skip
        self.say(f"served {self.sent} messages on {len(self._channels)} topic(s)")


def main(argv=None) -> int:
    return run(FoxgloveBridge, argv)


if __name__ == "__main__":
    raise SystemExit(main())
