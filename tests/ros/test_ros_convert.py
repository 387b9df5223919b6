"""chunk_to_msg / msg_to_arrays with a local chunk-like dataclass (no rollnoise_core)."""

import array
from dataclasses import dataclass

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from rollnoise_interfaces.msg import VibrationChunk
from rollnoise_ros.convert import chunk_to_msg, msg_to_arrays, sample_time_ns


@dataclass(frozen=True)
class Chunk:
    first_sample_index: int
    fs_hz: float
    names: tuple
    units: tuple
    data: np.ndarray


def make(n=1024, first=4096):
    rng = np.random.default_rng(3)
    return Chunk(
        first,
        25600.0,
        ("contact_force", "wheelset_0/rail_acceleration", "wheelset_0/wheel_acceleration"),
        ("N", "m/s^2", "m/s^2"),
        rng.standard_normal((3, n)),
    )


def test_round_trip_through_cdr_is_bit_exact():
    c = make()
    m = chunk_to_msg(c, 1_700_000_000_123_456_789)
    assert isinstance(m.data, array.array) and m.data.typecode == "d"
    assert m.samples_per_channel == 1024 and m.first_sample_index == 4096
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
    back = msg_to_arrays(deserialize_message(serialize_message(m), VibrationChunk))
    assert back.data.shape == (3, 1024)
    assert np.array_equal(back.data.view(np.uint64), c.data.view(np.uint64))
    assert back.names == c.names and back.units == c.units
    assert back.first_sample_index == 4096 and back.fs_hz == 25600.0
    assert back.stamp_ns == 1_700_000_000_123_456_789
    # channel-major layout: data[c*N + k]
    assert m.data[1 * 1024 + 5] == c.data[1, 5]


def test_channel_selection_and_non_contiguous_input():
    c = make()
    c2 = Chunk(c.first_sample_index, c.fs_hz, c.names, c.units, np.asfortranarray(c.data))
    m = chunk_to_msg(c2, 0, channels=["wheelset_0/rail_acceleration"])
    a = msg_to_arrays(m)
    assert a.names == ("wheelset_0/rail_acceleration",) and a.units == ("m/s^2",)
    assert np.array_equal(a.data[0], c.data[1])


def test_bad_chunks_raise():
    c = make()
    with pytest.raises(ValueError, match="3 channels but 2 names"):
        chunk_to_msg(Chunk(0, 1.0, ("a", "b"), ("N", "N"), c.data), 0)
    with pytest.raises(ValueError, match="fs_hz"):
        chunk_to_msg(Chunk(0, 0.0, c.names, c.units, c.data), 0)
    with pytest.raises(ValueError, match="not in chunk channels"):
        chunk_to_msg(c, 0, channels=["nope"])
    m = chunk_to_msg(c, 0)
    m.samples_per_channel = 1000
    with pytest.raises(ValueError, match="expected 3 channels x 1000"):
        msg_to_arrays(m)


def test_sample_time_is_exact_and_drift_free():
    fs = 25600.0
    t0 = 1_700_000_000_000_000_000
    assert sample_time_ns(t0, 25600, fs) == t0 + 10**9
    day = 25600 * 86400 * 30  # a month of samples
    assert sample_time_ns(t0, day, fs) == t0 + 86400 * 30 * 10**9
    assert sample_time_ns(0, 1, 3.0) == 333333333  # floor
    k = np.arange(0, 10**6, 1024)
    stamps = np.array([sample_time_ns(t0, int(i), fs) for i in k])
    assert np.all(np.diff(stamps) == 40_000_000)


def test_scenario_to_msg_carries_every_field_of_the_scenario():
    """The Scenario message of the node and the sweep bags: each field checked against the
    scenario itself (speed, pad, level, offsets, sensors, measurements, the full JSON), the stamp
    at the valid-from sample's time, and a CDR round trip."""
    import json
    from pathlib import Path

    from rollnoise_core import scenario_file
    from rollnoise_core.scenario import Scenario, from_parameters
    from rollnoise_ros.convert import scenario_to_msg, stamp_to_ns

    coach = Path(__file__).resolve().parents[2] / "examples" / "coach.yaml"
    t0 = 1_700_000_000_123_456_789
    for s, (valid_from, fs, seed, case, frame, path) in [
        (
            from_parameters("stiff-300", speed_kmh=250.0),
            (37_893, 25600.0, 7, "stiff-300", "train1/track", ""),
        ),
        (scenario_file.load(coach), (0, 12800.0, 3, "", "track", str(coach))),
    ]:
        m = scenario_to_msg(s, valid_from, t0, fs, seed, case, frame, path)
        assert stamp_to_ns(m.header.stamp) == t0 + (valid_from * 10**9) // int(fs)
        assert (m.header.frame_id, m.case_name, m.seed, m.scenario_file) == (frame, case, seed, path)
        assert (m.fs_hz, m.valid_from_sample_index) == (fs, valid_from)
        assert m.speed_mps == s.speed_mps and m.pad_stiffness_npm == s.track.pad.stiffness_npm
        assert m.roughness_offset_db == s.roughness_offset_db
        assert list(m.wheelset_offsets_m) == [w.offset_m for w in s.wheelsets]
        assert list(m.sensor_names) == [x.name for x in s.sensors]
        assert list(m.sensor_x_m) == [x.x_m for x in s.sensors]
        assert list(m.measurement_names) == [x.name for x in s.measurements]
        assert Scenario.from_dict(json.loads(m.parameters_json)) == s
        assert deserialize_message(serialize_message(m), type(m)) == m
    assert len(s.sensors) == 3 and len(s.measurements) == 6  # the coach file has both
    default = scenario_to_msg(s, 0, t0, 25600.0, 0, "soft-200")  # the sweep's: frame and file default
    assert (default.header.frame_id, default.scenario_file) == ("track", "")


def test_channel_to_msg_takes_the_channel_from_its_stream_with_the_rep103_sign():
    from rollnoise_core.chunk import Chunk as CoreChunk
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import channel_chunk, channel_to_msg

    rng = np.random.default_rng(5)
    names = ("wheelset_0/contact_force", "wheelset_0/rail_acceleration")
    wheel = CoreChunk(2048, 25600.0, names, ("N", "m/s^2"), rng.standard_normal((2, 64)))
    side = CoreChunk(100, 12800.0, ("rail_acceleration",), ("m/s^2",), rng.standard_normal((1, 32)))
    force, accel = T.channel("wheelset_0/contact_force"), T.channel("wheelset_0/rail_acceleration")
    trackside = T.channel("trackside/s1/rail_acceleration")
    streams = {"trackside/s1": side}
    assert np.array_equal(channel_chunk(force, wheel, streams).data[0], wheel.data[0])
    assert np.array_equal(channel_chunk(accel, wheel, streams).data[0], -wheel.data[1])  # upward
    one = channel_chunk(trackside, wheel, streams)
    assert (one.first_sample_index, one.fs_hz, one.names) == (
        100,
        12800.0,
        ("trackside/s1/rail_acceleration",),
    )
    assert np.array_equal(one.data[0], -side.data[0])
    assert channel_chunk(trackside, wheel, {}) is None and channel_to_msg(trackside, wheel, {}, 0) is None
    t0 = 1_000_000_000
    m = channel_to_msg(trackside, wheel, streams, t0, "trackside_s1")
    want = chunk_to_msg(one, sample_time_ns(t0, 100, 12800.0), frame_id="trackside_s1")
    assert m == want and m.header.frame_id == "trackside_s1" and list(m.data) == list(-side.data[0])


def test_spectra_to_msgs_one_publication_of_a_channel():
    import dataclasses

    from rollnoise_core import spectra
    from rollnoise_interfaces.msg import Spectrum
    from rollnoise_ros.averaging import ChannelSpectra
    from rollnoise_ros.convert import spectra_to_msgs

    freqs, centres = np.arange(1.0, 9.0), spectra.third_octave_centres(50.0, 200.0)
    c = ChannelSpectra(
        "wheelset_0/rail_acceleration", 1e-6, "m/s^2", 12, 4, 49155, freqs, freqs + 0.5, centres
    )
    (psd,) = spectra_to_msgs(c, 5_000_000_001, 7, "wheelset_0")  # before the first complete bands
    assert (psd.kind, psd.band_type, psd.quantity) == (
        Spectrum.KIND_MEASURED,
        Spectrum.BAND_NARROWBAND,
        "psd",
    )
    assert (psd.header.stamp.sec, psd.header.stamp.nanosec, psd.header.frame_id) == (5, 1, "wheelset_0")
    assert (psd.averages, psd.first_sample_index, psd.last_sample_index) == (12, 4, 49155)
    assert list(psd.frequencies) == list(freqs) and list(psd.levels) == list(freqs + 0.5)
    assert (psd.channel, psd.reference, psd.reference_unit) == (c.name, 1e-6, "m/s^2")
    bands = centres * 0 + 60.0
    full = dataclasses.replace(c, measured_band_db=bands, fd_model="paper", fd_psd_db=freqs,
                               fd_band_db=bands - 1.0, td_minus_fd_db=bands * 0 + 1.0)  # fmt: skip
    msgs = spectra_to_msgs(full, 5_000_000_001, 7, "wheelset_0")
    assert [(m.kind, m.band_type, m.quantity) for m in msgs] == [
        (Spectrum.KIND_MEASURED, Spectrum.BAND_NARROWBAND, "psd"),
        (Spectrum.KIND_MEASURED, Spectrum.BAND_THIRD_OCTAVE, "band_level"),
        (Spectrum.KIND_FD_PREDICTION, Spectrum.BAND_NARROWBAND, "psd"),
        (Spectrum.KIND_FD_PREDICTION, Spectrum.BAND_THIRD_OCTAVE, "band_level"),
        (Spectrum.KIND_TD_MINUS_FD, Spectrum.BAND_THIRD_OCTAVE, "band_level_difference"),
    ]
    assert [m.header.stamp.nanosec for m in msgs] == [1, 1, 7, 7, 1]  # the FD: the publication time
    assert [m.averages for m in msgs] == [12, 12, 0, 0, 12]  # the FD has no sample range
    assert list(msgs[1].frequencies) == list(spectra.nominal(centres)) and list(msgs[3].levels) == list(
        bands - 1
    )
