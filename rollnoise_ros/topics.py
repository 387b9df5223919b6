"""Topic names and QoS of the rollnoise ROS interface (documented in docs/ROS.md).

Plain data: importing this module does not import rclpy. ``qos(...)`` builds the
rclpy profiles (call it after :func:`rollnoise_ros.rosenv.prepare`).
"""

from __future__ import annotations

NAMESPACE = "/rollnoise"

#: One VibrationChunk topic per simulated channel (single-channel chunks).
CHANNEL_TOPICS = {
    "contact_force": f"{NAMESPACE}/contact_force",  # [N]
    "rail_accel": f"{NAMESPACE}/rail_accel",  # [m/s^2]
    "wheel_accel": f"{NAMESPACE}/wheel_accel",  # [m/s^2]
}
SCENARIO_TOPIC = f"{NAMESPACE}/scenario"  # rollnoise_interfaces/msg/Scenario, latched
SPECTRA_TOPIC = f"{NAMESPACE}/spectra"  # rollnoise_interfaces/msg/Spectrum
DIAGNOSTICS_TOPIC = "/diagnostics"  # diagnostic_msgs/msg/DiagnosticArray
CLOCK_TOPIC = "/clock"  # rosgraph_msgs/msg/Clock (optional sim time)

VIBRATION_CHUNK_TYPE = "rollnoise_interfaces/msg/VibrationChunk"
SPECTRUM_TYPE = "rollnoise_interfaces/msg/Spectrum"
SCENARIO_TYPE = "rollnoise_interfaces/msg/Scenario"

#: History depth of the chunk publishers (RELIABLE, KEEP_LAST). At 25 chunks/s
#: this is 2 s of data a slow subscriber may lag behind before chunks are lost.
CHUNK_DEPTH = 50
SPECTRA_DEPTH = 10
DIAGNOSTICS_DEPTH = 10

#: name -> (reliability, durability, depth). History is always KEEP_LAST.
QOS = {
    "chunk": ("reliable", "volatile", CHUNK_DEPTH),
    "scenario": ("reliable", "transient_local", 1),
    "spectra": ("reliable", "volatile", SPECTRA_DEPTH),
    "diagnostics": ("reliable", "volatile", DIAGNOSTICS_DEPTH),
    "clock": ("reliable", "volatile", 1),
}


def qos(kind: str):
    """The rclpy QoSProfile for ``kind`` in :data:`QOS` (``chunk``, ``scenario``, ...)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel, dur, depth = QOS[kind]
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if rel == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if dur == "transient_local" else DurabilityPolicy.VOLATILE,
    )
