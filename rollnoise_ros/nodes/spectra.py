"""Spectra node: running spectra of the chunk stream beside the frequency-domain prediction.

    ros2 run rollnoise_ros spectra
    rollnoise spectra --ros-args -p averaging:=exponential -p tau_segments:=32.0
    rollnoise spectra --ros-args -p channels:="['wheelset_1/rail_acceleration']"

Subscribes to the VibrationChunk topic of every channel in ``channels`` (default wheelset 0's;
a channel's topic is its name, relative to the node's namespace) and to the latched
``scenario``, and publishes ``rollnoise_interfaces/msg/Spectrum`` on ``spectra`` every
``publish_period`` for every channel whose average has new segments: ``KIND_MEASURED``
(narrowband Welch PSD and 1/3-octave band levels), ``KIND_FD_PREDICTION`` (the FD model of the
scenario the average belongs to, for the channel's wheelset; with the wheel's rigid mass unless
``fd_rigid_mass:=false``) and ``KIND_TD_MINUS_FD`` per band. The numbers come from
:mod:`rollnoise_ros.averaging` (which samples go into which average, and the spectra of an
average); this node only wires them to ROS.

Scenario changes restart each channel's average at the new scenario's
``valid_from_sample_index``; a gap in ``first_sample_index`` restarts it too, and is logged,
counted (gaps, and the chunks missing in them) and reported on ``/diagnostics``
(``spectra: averaging``, WARN) and in ``summary_json``. The chunk subscriptions hold at most
``queue_depth`` chunks per topic; callbacks running more than ``topics.BEHIND_S`` after the
reception are reported as "behind".
"""

from rollnoise_ros import rosenv

rosenv.start_node("spectra")  # before rclpy is imported

import json  # noqa: E402
import time  # noqa: E402

from rollnoise_core.scenario import Scenario  # noqa: E402
from rollnoise_interfaces.msg import Scenario as ScenarioMsg  # noqa: E402
from rollnoise_interfaces.msg import Spectrum, VibrationChunk  # noqa: E402
from rollnoise_ros import topics as T  # noqa: E402
from rollnoise_ros.averaging import FDPredictions, SpectraBook, channel_spectra  # noqa: E402
from rollnoise_ros.convert import msg_to_arrays, sample_time_ns, spectra_to_msgs  # noqa: E402
from rollnoise_ros.nodes.base import RollnoiseNode, Status, UsageError, run  # noqa: E402
from rollnoise_ros.params import Param  # noqa: E402
from rollnoise_ros.stats import Intake  # noqa: E402
from rollnoise_ros.watchdog import FeedWatchdog  # noqa: E402

FD_MODELS = ("paper", "extended")
GAP_LOG_MAX = 100  # gaps listed in summary_json (all are counted)
#: Spectrum messages per channel and publication: measured narrowband and bands, FD narrowband
#: and bands, TD - FD
MESSAGES_PER_CHANNEL = 5


class SpectraNode(RollnoiseNode):
    PROG = "spectra"
    NODE_NAME = "spectra"
    PARAMS = [
        Param(
            "channels",
            list(T.WHEELSET0),
            "Channels to analyse: wheelset_<k>/<quantity>, each on the VibrationChunk topic of "
            "that name in the node's namespace (other names: measured spectra in dB re 1 unit, no FD)",
            type=list,
        ),
        Param("nperseg", 4096, "Welch segment length", lo=16, hi=1 << 22, unit="samples"),
        Param("overlap", 0.5, "Welch segment overlap (fraction of nperseg)", lo=0.0, hi=0.95),
        Param(
            "averaging",
            "block",
            "block: mean of every segment since the last restart; "
            "exponential: each new segment weighted 1/tau_segments",
            choices=("block", "exponential"),
        ),
        Param(
            "tau_segments", 16.0, "Time constant of exponential averaging", lo=1.0, hi=1e6, unit="segments"
        ),
        Param("f_min", 50.0, "Lowest 1/3-octave band centre", lo=1.0, hi=1e5, unit="Hz"),
        Param(
            "f_max",
            5000.0,
            "Highest 1/3-octave band centre (bands reaching above the Nyquist frequency are left out)",
            lo=1.0,
            hi=1e5,
            unit="Hz",
        ),
        Param(
            "fd_model",
            "paper",
            "FD prediction: paper (eqs. 3-5: continuously supported rail, "
            "wheel without rotation) or extended (periodic support at midspan, rotating wheel)",
            choices=FD_MODELS,
        ),
        Param(
            "fd_rigid_mass",
            True,
            "Include the wheel's rigid-body mass in the FD prediction, as the time-domain wheel "
            "has it (false: the paper's wheel, which leaves it out and so differs by up to 40 dB "
            "at 50 Hz)",
        ),
        Param(
            "publish_period",
            0.4,
            "Period of the spectra messages (0.4 s = 2.5 Hz)",
            lo=0.02,
            hi=0.5,
            unit="s",
        ),
        Param(
            "summary_json",
            "",
            "At the end, write the last spectra of every channel to this JSON file "
            "(empty = none, - = stdout)",
        ),
        Param(
            "queue_depth",
            T.CONSUMER_DEPTH,
            "KEEP_LAST depth of each chunk subscription: the backlog a node that falls behind may "
            "hold (older chunks are dropped, and counted as a gap)",
            lo=1,
            hi=100000,
            unit="chunks",
        ),
    ]

    def setup(self):
        p = self.p
        if p["f_max"] < p["f_min"]:
            raise UsageError(f"parameter 'f_max' = {p['f_max']} must be >= f_min = {p['f_min']} [Hz]")
        if not p["channels"]:
            raise UsageError(
                "parameter 'channels' is empty; give at least one channel, e.g. wheelset_0/rail_acceleration"
            )
        self.book = SpectraBook(
            nperseg=p["nperseg"],
            overlap=p["overlap"],
            averaging=p["averaging"],
            tau_segments=p["tau_segments"],
        )
        label = p["fd_model"] + (" + rigid mass" if p["fd_rigid_mass"] else " (no rigid mass)")
        self.fd = FDPredictions(label, extended=p["fd_model"] == "extended", rigid_mass=p["fd_rigid_mass"])
        self.received = 0  # chunks taken (run() drains while it grows)
        self._stop_ns = None
        self.published = 0
        self.gap_log = []  # the first GAP_LOG_MAX gaps (all are counted)
        self.lost_chunks = 0  # chunks missing in the gaps (forward jumps of first_sample_index)
        self.intake = Intake()  # callback lag
        self._last = {}  # channel -> (count, first_index, epoch) of the last published average
        self._ref = {}  # channel -> (stamp_ns, first_sample_index, fs) of its last chunk
        self._units = {}
        self._frames = {}  # channel -> header.frame_id of its chunks (the spectra's frame)
        self._warned = set()
        self.final = {}  # channel -> last published spectra (for summary_json)
        # one publication is up to MESSAGES_PER_CHANNEL messages per channel, sent at once: the
        # writer keeps two of them, so a recorder that acknowledges within a period loses none
        spectra_qos = T.qos("spectra")
        spectra_qos.depth = max(T.SPECTRA_DEPTH, 2 * MESSAGES_PER_CHANNEL * len(p["channels"]))
        self.pub = self.create_publisher(Spectrum, T.SPECTRA_TOPIC, spectra_qos)
        chunk_qos = T.qos("chunk_consumer")
        chunk_qos.depth = p["queue_depth"]
        self.watchdog = FeedWatchdog(self, self.publish_diagnostics)
        for name in p["channels"]:
            self.watchdog.subscribe(
                name,
                lambda node, n=name: node.create_subscription(
                    VibrationChunk, n, self._on_chunk_for(n), chunk_qos
                ),
            )
        self.create_subscription(ScenarioMsg, T.SCENARIO_TOPIC, self._on_scenario, T.qos("scenario"))
        self.create_timer(p["publish_period"], self._publish)
        self.get_logger().info(
            f"spectra of {', '.join(p['channels'])}: nperseg {p['nperseg']}, overlap {p['overlap']:g}, "
            f"{p['averaging']} averaging; FD model {label}"
        )

    # ------------------------------------------------------------------ input
    def _on_scenario(self, m: ScenarioMsg):
        try:
            payload = Scenario.from_dict(json.loads(m.parameters_json))
            if not isinstance(payload, Scenario):
                raise ValueError("not a rollnoise scenario")
        except (ValueError, TypeError, KeyError) as exc:
            payload = None
            self._warn_once(
                "scenario",
                f"scenario without usable parameters_json ({exc}); measured spectra only, no FD prediction",
            )
        result = self.book.add_scenario(m.valid_from_sample_index, m.parameters_json, payload)
        if result != "duplicate":
            self.get_logger().info(
                f"scenario {m.case_name!r} ({m.speed_mps * 3.6:g} km/h) valid from sample "
                f"{m.valid_from_sample_index}" + (" (stream restarted)" if result == "restart" else "")
            )

    def request_stop(self):
        """SIGINT/SIGTERM: analyse what was received before now, then stop (base.run drains)."""
        self._stop_ns = time.time_ns()

    def _on_chunk_for(self, topic: str):
        def cb(msg: VibrationChunk, info):
            if self.done:
                return
            now = time.time_ns()
            recv = info.get("received_timestamp") or now
            if self._stop_ns is not None and recv > self._stop_ns:
                self.done = True
                return
            self.received += 1
            self.watchdog.arrived(topic)
            self.intake.add(topic, None, recv, now)
            try:
                c = msg_to_arrays(msg)
            except ValueError as exc:
                self._warn_once(topic, f"ignoring a malformed chunk on {topic}: {exc}")
                return
            for i, name in enumerate(c.names):
                gap = self.book.add_chunk(name, c.first_sample_index, c.fs_hz, c.data[i])
                self._ref[name] = (c.stamp_ns, c.first_sample_index, c.fs_hz)
                self._units[name] = c.units[i] if i < len(c.units) else ""
                self._frames[name] = msg.header.frame_id
                if gap:
                    expected, got = self.book.channels[name].last_gap
                    if got > expected:
                        self.lost_chunks += -(-(got - expected) // max(1, c.data.shape[1]))
                    if len(self.gap_log) < GAP_LOG_MAX:
                        self.gap_log.append((name, expected, got))
                    self.get_logger().warning(
                        f"gap in {name} ({topic}): expected first_sample_index {expected}, got {got} "
                        f"({got - expected:+d} samples); averaging restarted"
                    )

        return cb

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # ------------------------------------------------------------------ output
    def _publish(self):
        now_ns = self.get_clock().now().nanoseconds
        tau = self.p["tau_segments"] if self.p["averaging"] == "exponential" else None
        for name, ch in self.book.channels.items():
            state = (ch.count, ch.first_index, ch.averaged_epoch)
            if ch.count == 0 or self._last.get(name) == state:
                continue  # nothing (new) since the last message
            c = channel_spectra(
                name, ch, self.book, self._units.get(name, ""), self.p["f_min"], self.p["f_max"], self.fd, tau
            )
            if c is None:
                continue
            self._last[name] = state
            stamp0, first0, fs = self._ref[name]
            stamp = sample_time_ns(stamp0, ch.last_index - first0, fs)
            out = spectra_to_msgs(c, stamp, now_ns, self._frames.get(name, T.TRACK_FRAME))
            for m in out:
                self.pub.publish(m)
            self.published += len(out)
            self.final[name] = {"stamp_ns": stamp, **c.record()}

    def diagnostics(self) -> list[Status]:
        gaps = self.book.gaps
        _, lag = self.intake.window()
        v, scen = self.book.latest()
        if gaps or lag > T.BEHIND_S:
            level = "warn"
            message = "; ".join(
                ([f"{gaps} gap(s) in the input ({self.lost_chunks} chunk(s) missing)"] if gaps else [])
                + ([f"behind: callbacks {lag:.1f} s after the reception"] if lag > T.BEHIND_S else [])
            )
        else:
            level = "ok"
            message = f"{len(self.book.channels)} channel(s)" + (f", {scen.name}" if scen else "")
        values = {
            "gaps": gaps,
            "lost_chunks": self.lost_chunks,
            "lag_max_s_last_second": f"{lag:.3f}",
            "lag_max_s": f"{self.intake.lag_max_s:.3f}",
            "chunks_received": self.received,
            "spectra_published": self.published,
            "scenario_valid_from": v if v is not None else "",
            "stream_restarts": self.book.stream_restarts,
        }
        for name, ch in self.book.channels.items():
            values[f"{name}.averages"] = ch.count
            values[f"{name}.gaps"] = ch.gaps
            values[f"{name}.restarts"] = ch.restarts
        return [Status("averaging", level, message, values), self.watchdog.status()]

    def finish(self):
        self._publish()  # the state after the drain
        _, scen = self.book.latest()
        if self.p["summary_json"]:
            self.write_summary(
                {
                    "channels": self.final,
                    "chunks_received": self.received,
                    "gaps": self.book.gaps,
                    "lost_chunks": self.lost_chunks,
                    **self.watchdog.summary(),
                    "lag_max_s": self.intake.lag_max_s,
                    "gap_log": [{"channel": c, "expected": e, "got": g} for c, e, g in self.gap_log],
                    "scenario": scen.name if scen else None,
                    "nperseg": self.p["nperseg"],
                    "overlap": self.p["overlap"],
                    "averaging": self.p["averaging"],
                    "fd_model": self.fd.label,
                }
            )
        self.say(
            f"{self.received} chunks analysed, {self.published} spectra published, {self.book.gaps} gap(s)"
            + (f" ({self.lost_chunks} chunk(s) missing)" if self.lost_chunks else "")
        )


def main(argv=None) -> int:
    return run(SpectraNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
