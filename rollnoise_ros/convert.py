"""The rollnoise messages, built in one place (no physics, no rclpy import at module level).

Chunk <-> VibrationChunk (:func:`chunk_to_msg`, :func:`msg_to_arrays`; one published channel of
a step: :func:`channel_chunk`, :func:`channel_to_msg`), the latched Scenario
(:func:`scenario_to_msg`), Spectrum (:func:`spectra_to_msgs`), GroundTruthEvent
(:func:`event_to_msg`) and Detection (:func:`detection_to_msg`). Every ROS-side producer (the
nodes, the sweep's bags) builds its messages here, so they agree field for field.

A *chunk-like* object has ``first_sample_index`` (int), ``fs_hz`` (float),
``names`` and ``units`` (sequences of str) and ``data`` (array of shape
(n_channels, n_samples), channel-major), like ``rollnoise_core.chunk.Chunk``.

``data`` is filled from the numpy bytes with ``array.array('d', ...)`` (fast,
docs/ROS.md, "Messages") and read back with ``np.frombuffer`` (zero-copy view).
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from rollnoise_core.chunk import Chunk
from rollnoise_ros.topics import TRACK_FRAME

__all__ = [
    "chunk_to_msg",
    "channel_chunk",
    "channel_to_msg",
    "scenario_to_msg",
    "spectra_to_msgs",
    "msg_to_arrays",
    "ChunkArrays",
    "sample_time_ns",
    "ns_to_stamp",
    "stamp_to_ns",
    "fill_float64",
    "event_to_msg",
    "detection_to_msg",
]


class ChunkArrays(NamedTuple):
    first_sample_index: int
    fs_hz: float
    names: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray  # (n_channels, n_samples) float64, read-only view of the message
    stamp_ns: int


def fill_float64(x) -> array.array:
    """array('d') with the bytes of ``x`` (C order float64)."""
    return array.array("d", np.ascontiguousarray(x, np.float64).tobytes())


def sample_time_ns(t0_ns: int, sample_index: int, fs_hz: float) -> int:
    """Time of sample ``sample_index`` for a stream whose sample 0 is at ``t0_ns``.

    Exact integer arithmetic (floor), so stamps of consecutive chunks are
    reproducible and never drift, even after days at 25.6 kHz.
    """
    if fs_hz <= 0:
        raise ValueError(f"fs_hz = {fs_hz} must be > 0")
    return int(t0_ns) + (int(sample_index) * 10**9 * Fraction(fs_hz).denominator) // Fraction(fs_hz).numerator


def ns_to_stamp(t_ns: int, stamp=None):
    """builtin_interfaces/Time from integer nanoseconds (since the epoch)."""
    if stamp is None:
        from builtin_interfaces.msg import Time

        stamp = Time()
    sec, nsec = divmod(int(t_ns), 10**9)
    stamp.sec = sec
    stamp.nanosec = nsec
    return stamp


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def chunk_to_msg(chunk, stamp, channels: Sequence[str] | None = None, frame_id: str = "", msg=None):
    """Build a ``rollnoise_interfaces/msg/VibrationChunk`` from a chunk-like object.

    ``stamp``: time of the first sample, as integer nanoseconds or a
    builtin_interfaces/Time. ``channels``: names to include (in that order);
    default all. Raises ValueError on inconsistent input.
    """
    data = np.asarray(chunk.data)
    if data.ndim == 1:
        data = data[np.newaxis, :]
    if data.ndim != 2:
        raise ValueError(f"chunk.data must have shape (n_channels, n_samples), got {data.shape}")
    names = tuple(chunk.names)
    units = tuple(chunk.units)
    if len(names) != data.shape[0] or len(units) != data.shape[0]:
        raise ValueError(f"chunk has {data.shape[0]} channels but {len(names)} names and {len(units)} units")
    if channels is not None:
        idx = []
        for c in channels:
            if c not in names:
                raise ValueError(f"channel {c!r} not in chunk channels {names}")
            idx.append(names.index(c))
        data = data[idx]
        names = tuple(names[i] for i in idx)
        units = tuple(units[i] for i in idx)
    fs = float(chunk.fs_hz)
    if not fs > 0:
        raise ValueError(f"chunk.fs_hz = {fs} must be > 0")
    first = int(chunk.first_sample_index)
    if first < 0:
        raise ValueError(f"chunk.first_sample_index = {first} must be >= 0")

    if msg is None:
        from rollnoise_interfaces.msg import VibrationChunk

        msg = VibrationChunk()
    if isinstance(stamp, int):
        ns_to_stamp(stamp, msg.header.stamp)
    else:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.fs_hz = fs
    msg.first_sample_index = first
    msg.channel_names = list(names)
    msg.units = list(units)
    msg.samples_per_channel = int(data.shape[1])
    msg.data = fill_float64(data)
    return msg


def channel_chunk(spec, chunk, streams):
    """One published channel (a ``rollnoise_ros.topics.ChannelSpec``) of one step: the
    single-channel Chunk of its samples with the REP-103 sign applied, from ``chunk`` (the
    wheelset channels) or from its stream in ``streams`` (``Span.streams``); None when the
    stream completed no samples in this step (its filter delay)."""
    src = streams.get(spec.stream) if spec.stream else chunk
    if src is None:
        return None
    row = src[spec.core_channel]
    data = row if spec.quantity.sign == 1.0 else -row
    return Chunk(src.first_sample_index, src.fs_hz, (spec.name,), (spec.quantity.unit,), data[None, :])


def channel_to_msg(spec, chunk, streams, t0_ns: int, frame_id: str = "", msg=None):
    """The VibrationChunk of :func:`channel_chunk` (None when it is None), stamped at its first
    sample for a stream whose sample 0 is at ``t0_ns``; ``msg`` is filled if given."""
    one = channel_chunk(spec, chunk, streams)
    if one is None:
        return None
    stamp = sample_time_ns(t0_ns, one.first_sample_index, one.fs_hz)
    return chunk_to_msg(one, stamp, frame_id=frame_id, msg=msg)


def scenario_to_msg(
    scenario,
    valid_from_sample_index: int,
    t0_ns: int,
    fs_hz: float,
    seed: int,
    case_name: str = "",
    frame_id: str = TRACK_FRAME,
    scenario_file: str = "",
    msg=None,
):
    """The latched ``rollnoise_interfaces/msg/Scenario`` of a ``rollnoise_core.Scenario``, valid
    from ``valid_from_sample_index`` (the first sample computed with it) and stamped at that
    sample's time, for a stream whose sample 0 is at ``t0_ns``. ``frame_id``: the track frame
    (with the node's prefix); ``parameters_json``: ``Scenario.to_dict()`` with sorted keys."""
    import json

    if msg is None:
        from rollnoise_interfaces.msg import Scenario

        msg = Scenario()
    s = scenario
    ns_to_stamp(sample_time_ns(t0_ns, valid_from_sample_index, fs_hz), msg.header.stamp)
    msg.header.frame_id = frame_id
    msg.case_name = case_name
    msg.speed_mps = float(s.speed_mps)
    msg.pad_stiffness_npm = float(s.track.pad.stiffness_npm)
    msg.roughness_offset_db = float(s.roughness_offset_db)
    msg.seed = int(seed)
    msg.fs_hz = float(fs_hz)
    msg.valid_from_sample_index = int(valid_from_sample_index)
    msg.wheelset_offsets_m = [float(w.offset_m) for w in s.wheelsets]
    msg.sensor_names = [sn.name for sn in s.sensors]
    msg.sensor_x_m = [float(sn.x_m) for sn in s.sensors]
    msg.measurement_names = [x.name for x in s.measurements]
    msg.scenario_file = scenario_file
    msg.parameters_json = json.dumps(s.to_dict(), sort_keys=True)
    return msg


def _spectrum(c, kind, band_type, freqs, levels, quantity, stamp_ns, frame_id, measured=True):
    from rollnoise_interfaces.msg import Spectrum

    m = Spectrum()
    ns_to_stamp(stamp_ns, m.header.stamp)
    m.header.frame_id = frame_id
    m.channel = c.name
    m.kind = kind
    m.band_type = band_type
    m.frequencies = fill_float64(freqs)
    m.levels = fill_float64(levels)
    m.reference = float(c.reference)
    m.reference_unit = c.reference_unit
    m.quantity = quantity
    if measured:
        m.averages = int(c.averages)
        m.first_sample_index = int(c.first_sample_index)
        m.last_sample_index = int(c.last_sample_index)
    return m


def spectra_to_msgs(c, stamp_ns: int, fd_stamp_ns: int, frame_id: str) -> list:
    """The ``rollnoise_interfaces/msg/Spectrum`` messages of one channel's spectra ``c``
    (:class:`rollnoise_ros.averaging.ChannelSpectra`), in the frame of its chunks: the measured
    narrowband PSD and, once complete, 1/3-octave band levels (stamped ``stamp_ns``, the time of
    the average's last sample); with an FD prediction also its narrowband PSD and band levels
    (stamped ``fd_stamp_ns``, no sample range) and the measured minus predicted band levels."""
    from rollnoise_core.spectra import nominal
    from rollnoise_interfaces.msg import Spectrum

    narrow, third = Spectrum.BAND_NARROWBAND, Spectrum.BAND_THIRD_OCTAVE
    measured = Spectrum.KIND_MEASURED
    out = [_spectrum(c, measured, narrow, c.freqs, c.measured_psd_db, "psd", stamp_ns, frame_id)]
    bands = nominal(c.centres)
    if c.measured_band_db is not None:
        out.append(_spectrum(c, measured, third, bands, c.measured_band_db, "band_level", stamp_ns, frame_id))
    if c.fd_band_db is not None:
        fd = Spectrum.KIND_FD_PREDICTION
        out += [
            _spectrum(c, fd, narrow, c.freqs, c.fd_psd_db, "psd", fd_stamp_ns, frame_id, False),
            _spectrum(c, fd, third, bands, c.fd_band_db, "band_level", fd_stamp_ns, frame_id, False),
            _spectrum(c, Spectrum.KIND_TD_MINUS_FD, third, bands, c.td_minus_fd_db, "band_level_difference",
                      stamp_ns, frame_id),
        ]  # fmt: skip
    return out


def msg_to_arrays(msg) -> ChunkArrays:
    """Decode a VibrationChunk into numpy (zero-copy view) plus its metadata.

    Raises ValueError if ``len(data)`` does not match channels x samples.
    """
    n_ch = len(msg.channel_names)
    n = int(msg.samples_per_channel)
    flat = np.frombuffer(msg.data, dtype=np.float64)
    if flat.size != n_ch * n:
        raise ValueError(f"VibrationChunk has {flat.size} values, expected {n_ch} channels x {n} samples")
    return ChunkArrays(
        first_sample_index=int(msg.first_sample_index),
        fs_hz=float(msg.fs_hz),
        names=tuple(msg.channel_names),
        units=tuple(msg.units),
        data=flat.reshape(n_ch, n),
        stamp_ns=stamp_to_ns(msg.header.stamp),
    )


#: Integer fields of a GroundTruthEvent message and of a Detection message (besides
#: ``type``), named as in defects.GroundTruthEvent and monitoring.Detection.
EVENT_INTS = ("wheelset", "sample_index", "defect")
DETECTION_INTS = ("wheelset", "sample_index", "channel", "support")
#: The float fields of a Detection message, named as in monitoring.Detection.
DETECTION_VALUES = (
    "fs_hz",
    "severity",
    "confidence",
    "peak_force_n",
    "dynamic_ratio",
    "static_load_n",
    "flat_length_m",
    "frequency_hz",
    "wavelength_m",
    "amplitude_m",
    "prominence_db",
    "deflection_m",
    "reference_m",
)


def _fill(m, item, stamp_ns: int, frame_id: str, ints, floats):
    ns_to_stamp(stamp_ns, m.header.stamp)
    m.header.frame_id = frame_id
    m.type = item.type
    for name in ints:
        setattr(m, name, int(getattr(item, name)))
    for name in floats:
        setattr(m, name, float(getattr(item, name)))
    return m


def event_to_msg(event, stamp_ns: int, frame_id: str):
    """rollnoise_interfaces/GroundTruthEvent of a ``rollnoise_core.defects.GroundTruthEvent``
    (``stamp_ns``: the time of its sample; ``frame_id``: the track frame its ``x_m`` is in)."""
    import json

    from rollnoise_interfaces.msg import GroundTruthEvent

    m = _fill(GroundTruthEvent(), event, stamp_ns, frame_id, EVENT_INTS, ("x_m", "fs_hz"))
    m.parameters_json = json.dumps(event.parameters, sort_keys=True)
    return m


def detection_to_msg(det, stamp_ns: int, frame_id: str):
    """rollnoise_interfaces/Detection of a ``rollnoise_core.monitoring.Detection`` (``stamp_ns``:
    the time of its sample; ``frame_id``: the frame of the channel it was found in)."""
    from rollnoise_interfaces.msg import Detection

    return _fill(Detection(), det, stamp_ns, frame_id, DETECTION_INTS, DETECTION_VALUES)
