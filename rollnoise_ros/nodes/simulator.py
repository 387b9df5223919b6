"""Simulator node: the rollnoise time-domain model streamed as a ROS 2 virtual sensor.

    ros2 run rollnoise_ros simulator --ros-args -p case:=stiff-300
    rollnoise simulator --ros-args -p case:=soft-200 -p train:=bogie -p pacing:=max -p duration_s:=10.0

Wires :class:`rollnoise_core.timedomain.Simulator` to ROS: parameters, publishers, TF, the
stream thread and diagnostics. No logic of its own lives here (docs/ROS.md), it is ROS-free:
the parameters, scenario, simulator and the run's figures are
:mod:`rollnoise_ros.simulation`, the drive loop (compute, pace, publish, apply changes between
chunks) :mod:`rollnoise_ros.streamer`, the runtime changes :mod:`rollnoise_ros.scheduler`, the
schedule :mod:`rollnoise_ros.pacing`, the figures :mod:`rollnoise_ros.stats`, the messages
:mod:`rollnoise_ros.convert`, the names, signs, frames and QoS :mod:`rollnoise_ros.topics`.
The scenario is a paper ``case`` with a
``train`` preset, or a ``scenario_file`` (train, trackside sensors, measurement chains). Every
step of ``chunk_size`` samples is published as single-channel
``rollnoise_interfaces/msg/VibrationChunk`` messages on topics relative to the node's namespace
(default ``/rollnoise``): ``wheelset_<k>/contact_force`` [N] and
``wheelset_<k>/{rail,wheel,axlebox}_acceleration`` [m/s^2, upward] of every wheelset, and the
samples the step completed of every stream of its ``Simulator.advance`` span,
``trackside/<sensor>/<quantity>`` and ``measured/<name>``, each at its own rate. A chunk's
``frame_id`` names its frame: ``wheelset_<k>`` (moving, ``/tf`` once per step),
``trackside_<sensor>`` (fixed, latched ``/tf_static``), both children of ``track``. With
defects in the scenario, every ground-truth event (``Span.events``: each impact of a
flat, each passage over a joint, entry into and exit from a corrugated span) is published on
``ground_truth`` (``rollnoise_interfaces/msg/GroundTruthEvent``, stamped at its sample, in the
``track`` frame) right after the chunk that holds its sample. With ``microphone:=true`` a
virtual microphone (:class:`rollnoise_core.runs.MicrophoneStream`: the wheels as moving
sources, the rail and sleepers as a line, with a second simulator for the far rail) streams
``microphone/pressure``, ``microphone/pressure_rail`` and ``microphone/pressure_wheel`` [Pa] at
its stage rate, in the fixed frame ``microphone`` (``/tf_static``); the train then starts where
its start-up ramp ends before the microphone's rail window.

``header.stamp`` = t0 + first_sample_index / fs_hz exactly (integer ns), with t0 the system
time at which the stream started. The latched ``scenario`` is published when the stream starts
and again at every change, with ``valid_from_sample_index`` = the first sample computed with it
and ``parameters_json`` = ``Scenario.to_dict()``. Optional ``/clock`` (sim time = time of the
chunk's first sample) and ``/diagnostics`` (``simulator: pacing``) at 1 Hz.

Pacing (:class:`rollnoise_ros.pacing.Pacer`): ``realtime`` publishes chunk k when its last
sample is due, ``factor`` ``rate_factor`` times faster, ``max`` as fast as the slowest matched
subscriber takes the chunks: every ``ack_every`` chunks the node waits until every reliable
subscriber has acknowledged them (flow control, so a recorder is never outrun).

Runtime changes (``ros2 param set /rollnoise/simulator speed_kmh 250.0``): ``speed_kmh``,
``pad_stiffness_npm`` and ``roughness_offset_db`` are validated at once (an invalid value is
rejected with its reason and the stream goes on); an accepted change is prepared
(``Simulator.prepare``) in a **child process** (:mod:`rollnoise_ros.preparer`; in a thread it
would hold the GIL for seconds) while the old scenario keeps streaming, then applied
(``Simulator.set_scenario``) between two chunks with no gap in ``first_sample_index``. With
paced streams the apply runs in a helper thread while the stream thread publishes chunks it
computed ahead (``streamer.APPLY_AHEAD_S``), so no deadline waits for it. Several changes in a
row: the latest wins (:mod:`rollnoise_ros.scheduler`).
"""

from rollnoise_ros import rosenv

rosenv.start_node("simulator")  # before rclpy is imported

import threading  # noqa: E402
import time  # noqa: E402

from geometry_msgs.msg import TransformStamped  # noqa: E402
from rcl_interfaces.msg import SetParametersResult  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from rollnoise_interfaces.msg import GroundTruthEvent, VibrationChunk  # noqa: E402
from rollnoise_interfaces.msg import Scenario as ScenarioMsg  # noqa: E402
from rollnoise_ros import topics as T  # noqa: E402
from rollnoise_ros.convert import (  # noqa: E402
    channel_to_msg,
    event_to_msg,
    ns_to_stamp,
    sample_time_ns,
    scenario_to_msg,
)
from rollnoise_ros.nodes.base import RollnoiseNode, Status, UsageError, run  # noqa: E402
from rollnoise_ros.simulation import PARAMS, SimulatorRun  # noqa: E402
from rollnoise_ros.streamer import Streamer  # noqa: E402
from rollnoise_ros.watchdog import published_status  # noqa: E402

FINAL_ACK_TIMEOUT_S = 5.0  # end of duration_s: subscribers get everything
STOPPED_ACK_TIMEOUT_S = 1.0  # stopped by SIGINT/SIGTERM


class SimulatorNode(RollnoiseNode):
    """The simulator node: :class:`rollnoise_ros.simulation.SimulatorRun` (the simulator, its
    pacer, statistics and runtime changes) driven by :class:`rollnoise_ros.streamer.Streamer` in
    a stream thread, wired to publishers, TF, parameters and diagnostics."""

    PROG = "simulator"
    NODE_NAME = "simulator"
    PARAMS = PARAMS

    # ------------------------------------------------------------------ set-up
    def setup(self):
        p = self.p
        given = set(getattr(self, "_parameter_overrides", None) or {})
        try:
            self.sim_run = SimulatorRun(p, given, log=self.get_logger(), on_applied=self._applied)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        r = self.sim_run
        self.fs, self.n = r.fs, r.n
        if r.base is not None and "roughness_offset_db" not in given:  # the file's value
            self.set_parameters(
                [Parameter("roughness_offset_db", value=float(r.values["roughness_offset_db"]))]
            )
        cached = "from the disk cache" if r.table_from_cache else f"built in {r.table_s:.2f} s, now cached"
        self.get_logger().info(f"{r.scenario.name}: ready in {r.setup_s:.2f} s (rail table {cached})")

        s = r.scenario
        self.pubs = [self.create_publisher(VibrationChunk, c.topic, T.qos("chunk")) for c in r.channels]
        self._msgs = [VibrationChunk() for _ in r.channels]
        self.scen_pub = self.create_publisher(ScenarioMsg, T.SCENARIO_TOPIC, T.qos("scenario"))
        self.tf_pub = self.create_publisher(TFMessage, T.TF_TOPIC, T.qos("tf"))
        # /tf_static only where there is a fixed frame to give (a trackside sensor, the microphone)
        self.tf_static_pub = (
            self.create_publisher(TFMessage, T.TF_STATIC_TOPIC, T.qos("tf_static"))
            if s.sensors or r.mic
            else None
        )
        # the ground truth where there are defects (a runtime change cannot add one)
        self.truth_pub = (
            self.create_publisher(GroundTruthEvent, T.GROUND_TRUTH_TOPIC, T.qos("events"))
            if s.defects or s.support_faults
            else None
        )
        self.clock_pub = (
            self.create_publisher(Clock, T.CLOCK_TOPIC, T.qos("clock")) if p["publish_clock"] else None
        )
        self._stop = threading.Event()
        self.add_pre_set_parameters_callback(self._coerce)
        self.add_on_set_parameters_callback(self._on_set)
        r.changes.start()
        self._thread = threading.Thread(target=self._stream, name="stream", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ parameters
    def _coerce(self, params):
        """`ros2 param set ... speed_kmh 250` sends an integer: accept it as a double."""
        specs = {s.name: s for s in self.PARAMS}
        out = []
        for prm in params:
            spec = specs.get(prm.name)
            if spec is not None and spec.type is float and prm.type_ == Parameter.Type.INTEGER:
                prm = Parameter(prm.name, Parameter.Type.DOUBLE, float(prm.value))
            out.append(prm)
        return out

    def _on_set(self, params) -> SetParametersResult:
        """A runtime change (rollnoise_ros.scheduler); read-only parameters are refused by rclpy,
        use_sim_time etc. are rclpy's."""
        ok, reason = self.sim_run.changes.request({prm.name: prm.value for prm in params})
        return SetParametersResult(successful=ok, reason=reason)

    def _applied(self, change) -> None:
        """A change was applied (stream thread): its latched Scenario, before any chunk computed
        with it."""
        s = change.scenario
        self._publish_scenario(s, change.valid_from_sample_index)
        self.get_logger().info(
            f"scenario changed from sample {change.valid_from_sample_index}: {s.speed_kmh:g} km/h, pad "
            f"{s.track.pad.stiffness_npm:g} N/m, roughness {s.roughness_offset_db:g} dB"
        )

    # ------------------------------------------------------------------ stream
    def _publish_scenario(self, s, valid_from: int):
        r = self.sim_run
        m = scenario_to_msg(s, valid_from, r.t0_ns, self.fs, r.p["seed"], r.values["case"],
                            self.frame(T.TRACK_FRAME), r.p["scenario_file"])  # fmt: skip
        self.scen_pub.publish(m)

    def frame(self, name: str) -> str:
        """A TF frame id with the node's ``frame_prefix``."""
        return self.p["frame_prefix"] + name

    def _transforms(self, stamp_ns: int, frames) -> TFMessage:
        """track -> each (frame, x[, y, z]) of ``frames``: a translation, no rotation."""
        out = TFMessage()
        for name, x, *yz in frames:
            t = TransformStamped()
            ns_to_stamp(stamp_ns, t.header.stamp)
            t.header.frame_id = self.frame(T.TRACK_FRAME)
            t.child_frame_id = self.frame(name)
            t.transform.translation.x = float(x)
            if yz:
                t.transform.translation.y, t.transform.translation.z = map(float, yz)
            t.transform.rotation.w = 1.0
            out.transforms.append(t)
        return out

    def _publish_static_tf(self):
        """The fixed frames (sensors, microphone) on the latched /tf_static (when the stream starts)."""
        if self.tf_static_pub is None:
            return
        mic = self.sim_run.mic
        fixed = [(T.sensor_frame(sn.name), sn.x_m) for sn in self.sim_run.scenario.sensors]
        if mic is not None:  # beside the simulated rail, taken as the right-hand one (y < 0)
            pos, g = mic.stage.position, mic.stage.geometry
            fixed.append(
                (T.MICROPHONE_FRAME, pos.x_m, -(pos.distance_m - 0.5 * g.rail_spacing_m), pos.height_m)
            )
        self.tf_static_pub.publish(self._transforms(self.sim_run.t0_ns, fixed))

    def _wait_subscribers(self):
        each, total = self.p["wait_for_subscribers"], self.p["wait_for_subscriptions"]
        tf = self.p["wait_for_tf_subscribers"]
        if each <= 0 and total <= 0 and tf <= 0:
            return
        deadline = time.monotonic() + self.p["wait_timeout"]
        while not self._stop.is_set():
            counts = [pub.get_subscription_count() for pub in self.pubs]
            n_tf = min(
                q.get_subscription_count() for q in (self.tf_pub, self.tf_static_pub, self.truth_pub) if q
            )
            if min(counts) >= each and sum(counts) >= total and n_tf >= tf:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f"after {self.p['wait_timeout']:g} s the chunk topics have {min(counts)} .. "
                    f"{max(counts)} subscriber(s), {sum(counts)} in total, the frames and events "
                    f"{n_tf} (waiting for {each} each, {total} in total, {tf} each on /tf, "
                    "/tf_static, ground_truth); starting anyway"
                )
                return
            self._stop.wait(0.02)

    def _publish_span(self, span):
        """One step's output: the wheelsets' frames at its first sample on /tf (and /clock),
        every channel with new samples, then the ground-truth events it completed."""
        r, chunk = self.sim_run, span.chunk
        stamp = sample_time_ns(r.t0_ns, chunk.first_sample_index, self.fs)
        if self.clock_pub is not None:
            c = Clock()
            ns_to_stamp(stamp, c.clock)
            self.clock_pub.publish(c)
        wheelsets = [(T.wheelset_frame(k), x) for k, x in enumerate(span.positions_m)]
        self.tf_pub.publish(self._transforms(stamp, wheelsets))
        for i, (spec, pub) in enumerate(zip(r.channels, self.pubs, strict=True)):
            msg = channel_to_msg(spec, chunk, span.streams, r.t0_ns, self.frame(spec.frame), self._msgs[i])
            if msg is not None:  # None: a stream with no new samples in this step (its filter delay)
                r.sent[i] += 1
                pub.publish(msg)
        if self.truth_pub is not None:
            track = self.frame(T.TRACK_FRAME)
            for e in r.truth.due(span.events, chunk.first_sample_index + chunk.n_samples):
                self.truth_pub.publish(
                    event_to_msg(e, sample_time_ns(r.t0_ns, e.sample_index, self.fs), track)
                )

    def _flow_control(self) -> int:
        """Wait for every subscriber's acknowledgements; the number of topics that timed out."""
        timeout = Duration(seconds=self.p["ack_timeout"])
        timeouts = 0
        for pub in self.pubs:
            if not pub.wait_for_all_acked(timeout):
                timeouts += 1
                self.get_logger().warning(
                    f"flow control: {pub.topic_name} not acknowledged within "
                    f"{self.p['ack_timeout']:g} s; a subscriber may lose chunks",
                    throttle_duration_sec=5.0,
                )
        return timeouts

    def _stream(self):
        r = self.sim_run
        try:
            self._wait_subscribers()
            if self._stop.is_set():
                return
            r.t0_ns = time.time_ns()
            r.stats.t_start = r.pacer.start()
            self._publish_scenario(r.scenario, 0)
            self._publish_static_tf()
            s = r.scenario
            self.get_logger().info(
                f"streaming {s.name} ({len(s.wheelsets)} wheelset(s), {len(self.pubs)} topics) at "
                f"{self.fs:g} Hz in chunks of {self.n}, pacing {self.p['pacing']}"
                + (f" x{r.pacer.factor:g}" if self.p["pacing"] == "factor" else "")
                + (f", {r.n_chunks_total} chunks" if r.n_chunks_total else "")
            )
            Streamer(r.source, self.n, r.pacer, r.stats, self._publish_span, changes=r.changes,
                     flow_control=self._flow_control, ack_every=self.p["ack_every"],
                     n_chunks=r.n_chunks_total).run(self._stop)  # fmt: skip
            r.stats.t_end = time.monotonic()
            self.publish_diagnostics()  # the last advert: what was sent, nothing more to come
            # let reliable subscribers receive everything before the node goes away (briefly
            # when stopped by a signal: a dead subscriber never acknowledges)
            budget = STOPPED_ACK_TIMEOUT_S if self._stop.is_set() else FINAL_ACK_TIMEOUT_S
            deadline = time.monotonic() + budget
            pubs = [*self.pubs, self.scen_pub, self.tf_pub, self.tf_static_pub, self.truth_pub]
            for pub in (p for p in pubs if p is not None):
                left = deadline - time.monotonic()
                if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                    self.get_logger().warning(
                        f"not every subscriber acknowledged the last chunks within {budget:g} s"
                    )
                    break
        except Exception as exc:  # report, don't hang the node
            r.error = f"{type(exc).__name__}: {exc}"
            self.exit_code = 1
        finally:
            self.done = True

    # ------------------------------------------------------------------ reporting
    def request_stop(self):
        """SIGINT/SIGTERM (called from the signal handler): stop the stream. The handler may have
        interrupted this thread inside the stop event's or the change scheduler's lock (a
        simulator that outlived its launcher hung there), so the locked work runs on a thread of
        its own."""
        threading.Thread(target=self._stop_now, name="stop", daemon=True).start()

    def _stop_now(self):
        self._stop.set()
        self.sim_run.changes.stop()

    def summary(self, percentiles: bool = True) -> dict:
        """The run's figures (``summary_json``, ``rollnoise up``)."""
        return self.sim_run.summary(percentiles)

    def diagnostics(self) -> list[Status]:
        r = self.sim_run
        sent = {pub.topic_name: n for pub, n in zip(self.pubs, r.sent, strict=True)}
        left = None if r.n_chunks_total is None else max(0, r.n_chunks_total - min(r.sent, default=0))
        return [Status("pacing", *r.status()), published_status(sent, left)]

    def finish(self):
        self.request_stop()
        self._thread.join(FINAL_ACK_TIMEOUT_S * 2 + 5)
        self.sim_run.close()
        s = self.summary()
        self.write_summary(s)
        if self.sim_run.error:
            self.exit_code = 1
            self.say(self.sim_run.error, error=True)
        rtf = f"{s['real_time_factor']:.2f}x real time" if s["real_time_factor"] else "not started"
        late = (
            f"; late chunks {s['late_chunks']} ({100 * s['late_fraction']:.2f} %)"
            if s["late_fraction"] is not None
            else ""
        )
        self.say(
            f"published {s['chunks_per_topic']} chunks per topic on {len(self.pubs)} topics "
            f"({s['samples']} samples, {s['simulated_s']:.3f} s simulated) in {s['wall_s']:.3f} s: "
            f"{rtf}{late}; lost-contact samples {s['lost_contact_samples']}; scenario changes "
            f"{s['scenario_changes_total']}"
        )


def main(argv=None) -> int:
    return run(SimulatorNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
