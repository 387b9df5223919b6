"""Detector node: the reference monitoring algorithm run on the stream (docs/defects.md §5).

    ros2 run rollnoise_ros detector --ros-args -p wild_channels:="['trackside/crib0/wheel_load']"
    rollnoise detector --ros-args -p axlebox_channels:="['wheelset_0/axlebox_acceleration']"

Wires :class:`rollnoise_core.monitoring.Monitor` to ROS (no detection logic here). Subscribes
to the VibrationChunk topic of every channel in ``wild_channels`` (the wheel-load channels of
one WILD site, in track order, read together by the wheel-flat detector) and in
``axlebox_channels`` (one corrugation detector each), and to the latched ``scenario``, whose
``parameters_json`` gives the speed, track and wheels the detectors need. Chunks that arrive
before the first scenario are held (at most ``pending_max``; more are dropped and counted). A
scenario change applies from its ``valid_from_sample_index``; a gap in a channel's
``first_sample_index`` restarts its detector (both counted on ``/diagnostics``).

Every detection is published on ``detections`` (``rollnoise_interfaces/msg/Detection``),
stamped at its sample on the input channel's time base and in that channel's frame (the crib's
``trackside_<sensor>`` for a wheel flat, ``wheelset_<k>`` for corrugation). Values are turned
back into the core's signs before detection (``topics.QUANTITIES``), so the detections are the
ones ``rollnoise simulate`` writes for the same samples; they depend only on the samples, so a
replay of a bag gives the detections of the live run (tested). ``summary_json`` gets every
detection at the end.
"""

from rollnoise_ros import rosenv

rosenv.start_node("detector")  # before rclpy is imported

import collections  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import time  # noqa: E402

from rollnoise_core.monitoring import DETECTION_TYPES, Monitor  # noqa: E402
from rollnoise_core.scenario import Scenario  # noqa: E402
from rollnoise_core.seenwheels import effective_ramp_s  # noqa: E402
from rollnoise_core.timedomain import DEFAULT_RAMP_S  # noqa: E402
from rollnoise_interfaces.msg import Detection, VibrationChunk  # noqa: E402
from rollnoise_interfaces.msg import Scenario as ScenarioMsg  # noqa: E402
from rollnoise_ros import topics as T  # noqa: E402
from rollnoise_ros.convert import detection_to_msg, msg_to_arrays, sample_time_ns  # noqa: E402
from rollnoise_ros.nodes.base import RollnoiseNode, Status, UsageError, run  # noqa: E402
from rollnoise_ros.params import Param  # noqa: E402
from rollnoise_ros.stats import Intake  # noqa: E402
from rollnoise_ros.watchdog import FeedWatchdog  # noqa: E402

DETECTIONS_KEPT = 100000  # detections listed in summary_json (all are counted)
_MEASURED = re.compile(r"measured/[A-Za-z][A-Za-z0-9_]*")


class DetectorNode(RollnoiseNode):
    PROG = "detector"
    NODE_NAME = "detector"
    PARAMS = [
        Param(
            "wild_channels",
            [],
            "Wheel-load channels of one WILD site in track order (trackside/<sensor>/wheel_load or "
            "measured versions): the wheel-flat detector; empty = none",
            type=list,
        ),
        Param(
            "axlebox_channels",
            ["wheelset_0/axlebox_acceleration"],
            "Axle-box acceleration channels (wheelset_<k>/axlebox_acceleration or measured "
            "versions): a corrugation detector each; empty = none",
            type=list,
        ),
        Param(
            "displacement_channels",
            [],
            "Rail displacement channels of at least three trackside sensors in track order "
            "(trackside/<sensor>/rail_displacement or measured versions): the voided-sleeper "
            "detector; empty = none",
            type=list,
        ),
        Param(
            "start_s",
            DEFAULT_RAMP_S,
            "Axle-box samples before this stream time are skipped (the simulator's start-up "
            "ramp, over which the roughness grows; with wheels: seen at most 0.2 s, as the ramp)",
            lo=0.0,
            hi=3600.0,
            unit="s",
        ),
        Param(
            "pending_max",
            1000,
            "Chunks held until the first scenario arrives (more are dropped and counted)",
            lo=1,
            hi=100000,
            unit="chunks",
        ),
        Param(
            "queue_depth",
            T.CONSUMER_DEPTH,
            "KEEP_LAST depth of each chunk subscription (older chunks are dropped: a gap)",
            lo=1,
            hi=100000,
            unit="chunks",
        ),
        Param(
            "wait_for_subscribers",
            0,
            "Subscribe to the chunk channels only once detections has this many matched "
            "subscriptions (rollnoise up: 1, its recorder, which otherwise could match after the "
            "first detection), or after wait_timeout",
            lo=0,
            hi=1000,
        ),
        Param("wait_timeout", 30.0, "Longest wait for wait_for_subscribers", lo=0.0, hi=600.0, unit="s"),
        Param(
            "summary_json",
            "",
            "At the end, write every detection to this JSON file (empty = none, - = stdout)",
        ),
    ]

    def setup(self):
        p = self.p
        self.names = list(p["wild_channels"]) + list(p["axlebox_channels"]) + list(p["displacement_channels"])
        if not self.names:
            raise UsageError(
                "parameters 'wild_channels', 'axlebox_channels' and 'displacement_channels' are all empty; "
                "give at least one channel, e.g. axlebox_channels:=\"['wheelset_0/axlebox_acceleration']\""
            )
        if 0 < len(p["displacement_channels"]) < 3:
            raise UsageError(
                f"parameter 'displacement_channels' = {p['displacement_channels']}: give at least 3 "
                "channels (a sensor is compared with the others)"
            )
        for param, quantity in (
            ("wild_channels", "wheel_load"),
            ("axlebox_channels", "axlebox_acceleration"),
            ("displacement_channels", "rail_displacement"),
        ):
            for name in p[param]:
                spec = T.channel(name)
                if not (_MEASURED.fullmatch(name) or (spec is not None and spec.quantity.name == quantity)):
                    raise UsageError(
                        f"parameter '{param}': {name!r} is not a channel of {quantity}; expected "
                        + {
                            "wheel_load": "trackside/<sensor>/wheel_load",
                            "axlebox_acceleration": "wheelset_<k>/axlebox_acceleration",
                            "rail_displacement": "trackside/<sensor>/rail_displacement",
                        }[quantity]
                        + " or measured/<name>"
                    )
        if len(set(self.names)) < len(self.names):
            raise UsageError(f"the channel parameters = {self.names}: a channel is named twice")
        self.monitor = None
        self.error = None  # why the scenario cannot be monitored
        self._scenario_key = None  # (valid_from, parameters_json) of the last scenario
        self._signs = {}
        self._ref = {}  # channel -> (stamp_ns, first_sample_index, fs, frame_id) of its last chunk
        self._pending = collections.deque()
        self.dropped = 0  # chunks dropped while waiting for the scenario
        self.received = 0
        self.restarts = 0
        self.counts = dict.fromkeys(DETECTION_TYPES, 0)
        self.found = []
        self.intake = Intake()
        self._warned = set()
        self.pub = self.create_publisher(Detection, T.DETECTIONS_TOPIC, T.qos("events"))
        chunk_qos = T.qos("chunk_consumer")
        chunk_qos.depth = p["queue_depth"]
        self.watchdog = FeedWatchdog(self, self.publish_diagnostics)
        self._chunk_qos = chunk_qos
        if p["wait_for_subscribers"] > 0:  # the simulator in turn waits for these subscriptions
            self._gate_deadline = time.monotonic() + p["wait_timeout"]
            self._gate = self.create_timer(0.02, self._open_gate)
        else:
            self._subscribe_chunks()
        self.create_subscription(ScenarioMsg, T.SCENARIO_TOPIC, self._on_scenario, T.qos("scenario"))
        self.get_logger().info(
            f"monitoring {', '.join(self.names)}"
            + (f" (WILD site of {len(p['wild_channels'])})" if p["wild_channels"] else "")
        )

    def _open_gate(self):
        matched = self.pub.get_subscription_count()
        late = time.monotonic() > self._gate_deadline
        if matched < self.p["wait_for_subscribers"] and not late:
            return
        if late:
            self.get_logger().warning(
                f"after {self.p['wait_timeout']:g} s detections has {matched} subscriber(s) (waiting "
                f"for {self.p['wait_for_subscribers']}); subscribing anyway"
            )
        self._gate.cancel()
        self._subscribe_chunks()

    def _subscribe_chunks(self):
        for name in self.names:
            self.watchdog.subscribe(
                name,
                lambda node, n=name: node.create_subscription(
                    VibrationChunk, n, self._on_chunk_for(n), self._chunk_qos
                ),
            )

    # ------------------------------------------------------------------ input
    def _on_scenario(self, m: ScenarioMsg):
        key = (m.valid_from_sample_index, m.parameters_json)
        if key == self._scenario_key:
            return  # the latched copy again
        try:
            s = Scenario.from_dict(json.loads(m.parameters_json))
            if not isinstance(s, Scenario):
                raise ValueError("not a rollnoise scenario")
        except (ValueError, TypeError, KeyError) as exc:
            self._warn_once("scenario", f"scenario without usable parameters_json ({exc}); nothing monitored")
            return
        valid_from_s = m.valid_from_sample_index / m.fs_hz
        restart = self._scenario_key is None or m.valid_from_sample_index <= self._scenario_key[0]
        self._scenario_key = key
        try:
            if restart:  # the first scenario, or a new stream
                self.restarts += self.monitor is not None
                self.monitor = Monitor(
                    s,
                    self.p["wild_channels"],
                    self.p["axlebox_channels"],
                    effective_ramp_s(self.p["start_s"], s.wheels),
                    self.p["displacement_channels"],
                )
                self._signs = self._channel_signs(s)
                self.error = None
            elif self.monitor is not None:
                self.monitor.set_scenario(s, valid_from_s)
        except ValueError as exc:
            self.monitor, self.error = None, f"cannot monitor scenario {s.name!r}: {exc}"
            self.get_logger().error(self.error)
            return
        self.get_logger().info(f"scenario {s.name!r} ({s.speed_kmh:g} km/h) from {valid_from_s:g} s")
        while self._pending and self.monitor is not None:
            self._detect(*self._pending.popleft())

    def _channel_signs(self, s) -> dict:
        """Published value = sign x core value (topics.py); the detectors take core values."""
        specs = {c.name: c for c in T.scenario_channels(s)}
        out = {}
        for name in self.names:
            spec = specs.get(name) or T.channel(name)
            if spec is None:
                raise ValueError(f"channel {name!r} is not published for this scenario")
            out[name] = spec.quantity.sign
        return out

    def _on_chunk_for(self, name: str):
        def cb(msg: VibrationChunk, info):
            if self.done:
                return
            now = time.time_ns()
            self.received += 1
            self.watchdog.arrived(name)
            self.intake.add(name, None, info.get("received_timestamp") or now, now)
            try:
                c = msg_to_arrays(msg)
            except ValueError as exc:
                self._warn_once(name, f"ignoring a malformed chunk on {name}: {exc}")
                return
            self._ref[name] = (c.stamp_ns, c.first_sample_index, c.fs_hz, msg.header.frame_id)
            if self.monitor is None:
                if len(self._pending) == self.p["pending_max"]:
                    self._pending.popleft()
                    self.dropped += 1
                self._pending.append((name, c.first_sample_index, c.fs_hz, c.data[0].copy()))
                return
            self._detect(name, c.first_sample_index, c.fs_hz, c.data[0])

        return cb

    def _detect(self, name, first, fs, data):
        try:
            found = self.monitor.push_channel(name, first, fs, self._signs[name] * data)
        except ValueError as exc:
            self._warn_once(f"push {name}", f"cannot use a chunk of {name}: {exc}")
            return
        for d in found:
            site = {"wheel_flat": "wild_channels", "voided_sleeper": "displacement_channels"}.get(d.type)
            source = self.p[site][d.channel] if site else name
            stamp0, first0, fs0, frame = self._ref[source]
            stamp = sample_time_ns(stamp0, d.sample_index - first0, fs0)
            self.pub.publish(detection_to_msg(d, stamp, frame))
            self.counts[d.type] += 1
            if len(self.found) < DETECTIONS_KEPT:
                self.found.append({"stamp_ns": stamp, "input": source, **d.to_dict()})
            self.get_logger().info(
                f"{d.type} on {source} at sample {d.sample_index} (wheelset {d.wheelset}, "
                f"severity {d.severity:.3g}, confidence {d.confidence:.2f})"
            )

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # ------------------------------------------------------------------ output
    def _values(self) -> dict:
        return {
            "chunks_received": self.received,
            "detections": sum(self.counts.values()),
            **{f"detections.{k}": v for k, v in self.counts.items()},
            "gaps": self.monitor.gaps if self.monitor is not None else 0,
            "waiting_for_scenario": len(self._pending),
            "dropped_before_scenario": self.dropped,
            "stream_restarts": self.restarts,
        }

    def diagnostics(self) -> list[Status]:
        return [self._monitoring_status(), self.watchdog.status()]

    def _monitoring_status(self) -> Status:
        v = self._values()
        _, lag = self.intake.window()
        v["lag_max_s_last_second"] = f"{lag:.3f}"
        if self.error:
            return Status("monitoring", "error", self.error, v)
        problems = [f"{v['gaps']} gap(s) in the input"] if v["gaps"] else []
        problems += [f"{self.dropped} chunk(s) dropped before the scenario"] if self.dropped else []
        problems += [f"behind: callbacks {lag:.1f} s after the reception"] if lag > T.BEHIND_S else []
        if problems:
            return Status("monitoring", "warn", "; ".join(problems), v)
        if self.monitor is None:
            return Status("monitoring", "ok", "waiting for the scenario", v)
        return Status("monitoring", "ok", f"{v['detections']} detection(s)", v)

    def finish(self):
        v = self._values()
        self.write_summary(
            {**v, "lag_max_s": self.intake.lag_max_s, "error": self.error, "detections_list": self.found}
        )
        if self.error:
            self.exit_code = 1
            self.say(self.error, error=True)
        counts = ", ".join(f"{n} {k}" for k, n in self.counts.items())
        self.say(
            f"{self.received} chunks analysed, {v['detections']} detection(s) ({counts}), {v['gaps']} gap(s)"
        )


def main(argv=None) -> int:
    return run(DetectorNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
