"""Topic names, QoS and channel conventions of the rollnoise ROS interface (docs/ROS.md).

Plain data: importing this module does not import rclpy. ``qos(...)`` builds the
rclpy profiles (call it after :func:`rollnoise_ros.rosenv.prepare`).

Names. Every rollnoise topic is relative to the node's namespace, which is
:data:`DEFAULT_NAMESPACE` (``/rollnoise``) unless remapped (``-r __ns:=/train1``).
A published channel is named after the core's channel, ``wheelset_<k>/<quantity>``,
``trackside/<sensor>/<quantity>`` or ``measured/<name>``, and its topic is that name:
``/rollnoise/wheelset_0/rail_acceleration``. Only ``/diagnostics``, ``/clock``, ``/tf`` and
``/tf_static`` are absolute (ROS conventions).

Sign convention (REP-103, z up), stated once here: the core counts vertical
displacement, velocity and acceleration positive **downward**, so the ROS layer
publishes ``sign * core value`` with the signs of :data:`QUANTITIES`: -1 for the
accelerations (positive = upward), +1 for the contact force (the compressive force,
positive = wheel and rail pressed together; >= 0, 0 during loss of contact). Power
spectra do not depend on the sign.
"""

from __future__ import annotations

import re
from typing import NamedTuple

DEFAULT_NAMESPACE = "/rollnoise"


class Quantity(NamedTuple):
    """One published quantity."""

    name: str  #: the core's quantity (rollnoise_core.sensors.*_QUANTITIES)
    unit: str
    sign: float  #: published value = sign * core value (REP-103, z up)
    fd_channel: str | None  #: the FD prediction it is compared with (rollnoise_ros.averaging), if any
    reference: str  #: rollnoise_core.spectra.REFERENCES key (dB reference)


#: Every wheelset's published quantities. The axle box's FD counterpart is the rigid-mass
#: response to the FD contact force, -F/M (rollnoise_ros.averaging.fd_psd).
QUANTITIES = (
    Quantity("contact_force", "N", 1.0, "force", "force"),
    Quantity("rail_acceleration", "m/s^2", -1.0, "rail_acceleration", "acceleration"),
    Quantity("wheel_acceleration", "m/s^2", -1.0, "wheel_acceleration", "acceleration"),
    Quantity("axlebox_acceleration", "m/s^2", -1.0, "axlebox_acceleration", "acceleration"),
)
#: A trackside sensor's quantities (the last three only at a sensor with shear gauges). The
#: shear forces and the wheel load keep the core's signs (docs/engine.md §5): the wheel load
#: is positive for a wheel pressing down. No FD counterpart (the FD model has no fixed point).
TRACKSIDE_QUANTITIES = (
    Quantity("rail_displacement", "m", -1.0, None, "displacement"),
    Quantity("rail_velocity", "m/s", -1.0, None, "velocity"),
    Quantity("rail_acceleration", "m/s^2", -1.0, None, "acceleration"),
    Quantity("shear_force_1", "N", 1.0, None, "force"),
    Quantity("shear_force_2", "N", 1.0, None, "force"),
    Quantity("wheel_load", "N", 1.0, None, "force"),
)
#: The virtual microphone's channels (rollnoise_core.microphone.CHANNELS): sound pressure [Pa],
#: positive = compression; in total and from the rail (with the sleepers) and the wheels.
MICROPHONE_QUANTITIES = (
    Quantity("pressure", "Pa", 1.0, None, "pressure"),
    Quantity("pressure_rail", "Pa", 1.0, None, "pressure"),
    Quantity("pressure_wheel", "Pa", 1.0, None, "pressure"),
)
QUANTITY_BY_NAME = {q.name: q for q in QUANTITIES}
TRACKSIDE_BY_NAME = {q.name: q for q in TRACKSIDE_QUANTITIES}
#: dB reference of a channel known only by its unit (a measured channel)
REFERENCE_BY_UNIT = {
    "N": "force",
    "m": "displacement",
    "m/s": "velocity",
    "m/s^2": "acceleration",
    "Pa": "pressure",
}
_WHEELSET = re.compile(r"wheelset_(\d+)/([a-z_]+)$")
_TRACKSIDE = re.compile(r"trackside/([A-Za-z][A-Za-z0-9_]*)/([a-z_0-9]+)$")


class ChannelSpec(NamedTuple):
    """One published channel: a single-channel VibrationChunk topic.

    ``name`` is the channel name in the messages and the topic relative to the namespace:
    ``wheelset_<k>/<quantity>``, ``trackside/<sensor>/<quantity>`` or ``measured/<name>``.
    ``stream`` is the core stream it comes from (``""``: ``Simulator.step``, else a key of
    ``Span.streams``) and ``core_name`` its channel there; ``frame`` the TF frame
    it is measured in (without the node's ``frame_prefix``).
    """

    name: str
    quantity: Quantity
    stream: str = ""
    core_name: str = ""
    frame: str = ""
    wheelset: int | None = None

    @property
    def topic(self) -> str:
        return self.name

    @property
    def core_channel(self) -> str:
        return self.core_name or self.name


def wheelset_frame(k: int) -> str:
    """TF frame of wheelset ``k``: at its wheel/rail contact, moving with it."""
    return f"wheelset_{k}"


def sensor_frame(name: str) -> str:
    """TF frame of trackside sensor ``name``: fixed, on the rail head at its position."""
    return f"trackside_{name}"


def channels(n_wheelsets: int = 1) -> tuple[ChannelSpec, ...]:
    """The wheelset channels of a scenario with ``n_wheelsets`` wheelsets."""
    return tuple(
        ChannelSpec(f"wheelset_{k}/{q.name}", q, "", "", wheelset_frame(k), k)
        for k in range(n_wheelsets)
        for q in QUANTITIES
    )


def scenario_channels(scenario) -> tuple[ChannelSpec, ...]:
    """Every published channel of a ``rollnoise_core.Scenario``: its wheelsets', then each
    trackside sensor's (``trackside/<sensor>/<quantity>``), then each measurement's
    (``measured/<name>``, with the unit, sign and frame of the channel it measures)."""
    out = list(channels(len(scenario.wheelsets)))
    for sn in scenario.sensors:
        for name, _unit in sn.channels:
            q = TRACKSIDE_BY_NAME[name]
            out.append(ChannelSpec(f"trackside/{sn.name}/{q.name}", q, f"trackside/{sn.name}", q.name,
                                   sensor_frame(sn.name)))  # fmt: skip
    for m in scenario.measurements:
        src = channel(m.channel)
        if src is None:
            raise ValueError(f"measurement {m.name}: channel {m.channel!r} has no published counterpart")
        q = src.quantity._replace(name=m.name, fd_channel=None)
        out.append(ChannelSpec(f"measured/{m.name}", q, f"measured/{m.name}", m.name, src.frame))
    return tuple(out)


def channel(name: str) -> ChannelSpec | None:
    """The spec of a wheelset, trackside or microphone channel name, else None (a measured channel's
    quantity is known only from its scenario: :func:`scenario_channels`)."""
    m = _WHEELSET.match(name)
    if m is not None and m.group(2) in QUANTITY_BY_NAME:
        k = int(m.group(1))
        return ChannelSpec(name, QUANTITY_BY_NAME[m.group(2)], "", "", wheelset_frame(k), k)
    for spec in MICROPHONE_CHANNELS:
        if spec.name == name:
            return spec
    m = _TRACKSIDE.match(name)
    if m is not None and m.group(2) in TRACKSIDE_BY_NAME:
        q = TRACKSIDE_BY_NAME[m.group(2)]
        return ChannelSpec(name, q, f"trackside/{m.group(1)}", q.name, sensor_frame(m.group(1)))
    return None


#: TF frame of the virtual microphone: fixed, at its position.
MICROPHONE_FRAME = "microphone"
#: The microphone's published channels (simulator ``microphone:=true``), stream ``microphone``.
MICROPHONE_CHANNELS = tuple(
    ChannelSpec(f"microphone/{q.name}", q, "microphone", q.name, MICROPHONE_FRAME)
    for q in MICROPHONE_QUANTITIES
)


def absolute(name: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """The full name of topic ``name`` in ``namespace`` (absolute names are kept)."""
    return name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"


#: The channels of wheelset 0 (what the spectra node analyses by default).
WHEELSET0 = tuple(c.name for c in channels(1))
SCENARIO_TOPIC = "scenario"  # rollnoise_interfaces/msg/Scenario, latched
SPECTRA_TOPIC = "spectra"  # rollnoise_interfaces/msg/Spectrum
GROUND_TRUTH_TOPIC = "ground_truth"  # rollnoise_interfaces/msg/GroundTruthEvent, one per event
DETECTIONS_TOPIC = "detections"  # rollnoise_interfaces/msg/Detection, one per detection
DIAGNOSTICS_TOPIC = "/diagnostics"  # diagnostic_msgs/msg/DiagnosticArray
CLOCK_TOPIC = "/clock"  # rosgraph_msgs/msg/Clock (optional sim time)
TF_TOPIC = "/tf"  # tf2_msgs/msg/TFMessage: track -> wheelset_<k>, one message per chunk
TF_STATIC_TOPIC = "/tf_static"  # tf2_msgs/msg/TFMessage, latched: track -> trackside_<sensor>
TF_TOPICS = (TF_TOPIC, TF_STATIC_TOPIC)

#: The fixed frame (REP-103): on the head of the simulated rail at track position 0, x along
#: the track in the direction of travel, y to the left, z up. Wheelset frames
#: (:func:`wheelset_frame`) sit at their wheel/rail contact and move with it, sensor frames
#: (:func:`sensor_frame`) at the sensor's position; both are parallel to it.
TRACK_FRAME = "track"

VIBRATION_CHUNK_TYPE = "rollnoise_interfaces/msg/VibrationChunk"
SPECTRUM_TYPE = "rollnoise_interfaces/msg/Spectrum"
SCENARIO_TYPE = "rollnoise_interfaces/msg/Scenario"
GROUND_TRUTH_TYPE = "rollnoise_interfaces/msg/GroundTruthEvent"
DETECTION_TYPE = "rollnoise_interfaces/msg/Detection"

#: History depth of the chunk publishers (RELIABLE, KEEP_LAST). At 25 chunks/s
#: this is 2 s of data a subscriber may fall behind at the DDS level (a stopped
#: process) before chunks are lost for it.
CHUNK_DEPTH = 50
#: History depth of the consumers' chunk subscriptions (record, spectra): what a
#: consumer whose DDS layer keeps receiving while its callbacks do not run (a busy
#: or stuck executor) holds before the oldest unread chunk is dropped: 40 s at 25
#: chunks/s, 8.3 MB per topic at 1024 float64 samples per chunk. A bound, where
#: KEEP_ALL had none but the DDS's own (Fast DDS: 5000 samples per topic, 41 MB at
#: 1024 samples, 2.6 GB at 65536; measured). Drops are counted by the consumers.
CONSUMER_DEPTH = 1000
SPECTRA_DEPTH = 10
#: History depth of the ground-truth and detection publishers: events are sparse (a flat
#: impact per wheel revolution, ~30 Hz per wheelset at 300 km/h), so 200 is seconds of them.
EVENTS_DEPTH = 200
DIAGNOSTICS_DEPTH = 10
#: A consumer whose callbacks run this long after the messages were received is
#: "behind" (diagnostics WARN).
BEHIND_S = 1.0
LOSS_HOLD_S = 5.0  # a consumer reports a loss on /diagnostics this long [s]

#: name -> (reliability, durability, history, depth).
QOS = {
    "chunk": ("reliable", "volatile", "keep_last", CHUNK_DEPTH),
    "scenario": ("reliable", "transient_local", "keep_last", 1),
    "spectra": ("reliable", "volatile", "keep_last", SPECTRA_DEPTH),
    "events": ("reliable", "volatile", "keep_last", EVENTS_DEPTH),
    "diagnostics": ("reliable", "volatile", "keep_last", DIAGNOSTICS_DEPTH),
    "clock": ("reliable", "volatile", "keep_last", 1),
    # tf2's own profiles: /tf volatile (depth 100), /tf_static latched (depth 1)
    "tf": ("reliable", "volatile", "keep_last", 100),
    "tf_static": ("reliable", "transient_local", "keep_last", 1),
    # Chunk subscriptions of the consumers (record, spectra): RELIABLE KEEP_LAST with
    # a large, documented depth (CONSUMER_DEPTH), so a consumer that falls behind
    # holds 40 s of chunks but never more; what it loses beyond that it counts (from
    # the publisher's sequence numbers and first_sample_index) and reports.
    "chunk_consumer": ("reliable", "volatile", "keep_last", CONSUMER_DEPTH),
}


def qos(kind: str):
    """The rclpy QoSProfile for ``kind`` in :data:`QOS` (``chunk``, ``scenario``, ...)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel, dur, hist, depth = QOS[kind]
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if hist == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if rel == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if dur == "transient_local"
        else DurabilityPolicy.VOLATILE,
    )


def subscription_qos(endpoints, depth: int, keep_all: bool = False):
    """Request QoS compatible with all offering publishers (rosbag2's rule): RELIABLE if all
    are reliable, TRANSIENT_LOCAL if all are; KEEP_LAST(``depth``) or KEEP_ALL."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = bool(endpoints) and all(
        e.qos_profile.reliability == ReliabilityPolicy.RELIABLE for e in endpoints
    )
    transient = bool(endpoints) and all(
        e.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for e in endpoints
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )
