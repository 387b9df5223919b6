"""Measurement chains: resampling, noise, clipping, quantisation; sensor definitions."""

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import train
from rollnoise_core.chunk import Chunk
from rollnoise_core.sensors import Measurement, MeasurementChain, TracksideSensor
from rollnoise_core.stages import Chain


def _chunk(chain, first, x):
    """The input chunk of ``chain``'s channel: samples x from index ``first``, in m/s^2."""
    return Chunk(first, chain.fs_in, (chain.quantity,), ("m/s^2",), np.asarray(x, float)[None, :])


def _push(chain, first, x):
    """The one output chunk of a push that completes samples."""
    (out,) = chain.push(_chunk(chain, first, x))
    return out


def _run(chain, x, sizes):
    """Feed x cut into chunks of the given sizes (in turn), through the stage protocol's
    generator form (``process``); returns the first output index and the output samples."""
    head = chain.stages[0] if isinstance(chain, Chain) else chain
    cuts, i, k = [], 0, 0
    while i < x.size:
        n = sizes[k % len(sizes)]
        cuts.append(_chunk(head, i, x[i : i + n]))
        i, k = i + n, k + 1
    out = list(chain.process(cuts))
    return out[0].first_sample_index, np.concatenate([c.data[0] for c in out])


@pytest.mark.parametrize("fs_out", [10000.0, 6400.0, 20000.0])
def test_resampling_keeps_the_pass_band_and_the_instants_and_removes_what_would_alias(fs_out):
    """12.8 kHz in: a 1 kHz tone comes out at the same instants within 1e-3 of its amplitude;
    when the rate goes down, a tone at 0.6 of the new rate (it would alias) is attenuated by
    more than 60 dB; when it goes up, a tone at 0.4 of the old rate passes too; the same output
    bit for bit whatever the chunk sizes."""
    fs_in = 12800.0
    t = np.arange(120000) / fs_in
    down = fs_out < fs_in
    high = 0.6 * fs_out if down else 0.4 * fs_in
    x = np.sin(2 * np.pi * 1000 * t) + np.sin(2 * np.pi * high * t)
    spec = Measurement("m", "trackside/s/rail_acceleration", fs_hz=fs_out)
    first, y = _run(MeasurementChain(spec, fs_in), x, [1000, 7, 3333, 50000])
    first2, y2 = _run(MeasurementChain(spec, fs_in), x, [x.size])
    n = min(y.size, y2.size)
    assert first == first2 == 0 and np.array_equal(y[:n], y2[:n])
    tt = np.arange(y.size) / fs_out
    keep = slice(500, y.size - 10)
    wanted = np.sin(2 * np.pi * 1000 * tt) + (0.0 if down else np.sin(2 * np.pi * high * tt))
    error = y[keep] - wanted[keep]
    if down:
        assert np.sqrt(np.mean(error**2)) < 1e-3 * np.sqrt(0.5)  # the alias below -60 dB
    else:
        assert np.abs(error).max() < 1e-3


def test_chained_stages_equal_the_stages_fed_by_hand_whatever_the_chunking():
    """``a | b`` (a 12.8 -> 10 kHz chain, then 8-bit quantisation of its output) gives, bit for
    bit, what b gives when fed a's output, for any cut of the input."""
    x = np.sin(2 * np.pi * 700 * np.arange(40000) / 12800.0)
    a_spec = Measurement("rail_acceleration", "trackside/s/rail_acceleration", fs_hz=10000.0)  # its output
    b_spec = Measurement("q", "trackside/s/rail_acceleration", full_scale=2.0, bits=8)  # is b's input
    by_hand = MeasurementChain(b_spec, 10000.0).process(MeasurementChain(a_spec, 12800.0).process([
        _chunk(MeasurementChain(a_spec, 12800.0), 0, x)
    ]))  # fmt: skip
    want = np.concatenate([c.data[0] for c in by_hand])
    chain = MeasurementChain(a_spec, 12800.0) | MeasurementChain(b_spec, 10000.0)
    first, got = _run(chain, x, [999, 4096, 13])
    assert first == 0 and got.size > 30000 and np.array_equal(got, want[: got.size])
    assert np.unique(got).size <= 256


def test_noise_clipping_and_quantisation():
    """White noise of the given one-sided density (rms density sqrt(fs/2) within 3 %, flat:
    the two halves of the band within 10 %), reproducible per seed and different between
    seeds; clipping at full scale (counted); quantisation to 2^bits levels of +-full scale."""
    spec = Measurement("m", "wheelset_0/axlebox_acceleration", noise_density=2e-3, seed=3)
    y = _push(MeasurementChain(spec, 25600.0), 0, np.zeros(2**18)).data[0]
    assert abs(y.std() / (2e-3 * np.sqrt(12800)) - 1) < 0.03
    p = np.abs(np.fft.rfft(y)) ** 2
    lo, hi = p[1 : p.size // 2].mean(), p[p.size // 2 :].mean()
    assert abs(lo / hi - 1) < 0.1
    again = _push(MeasurementChain(spec, 25600.0), 0, np.zeros(2**18)).data[0]
    other = MeasurementChain(Measurement("m", spec.channel, noise_density=2e-3, seed=4), 25600.0)
    assert np.array_equal(y, again) and not np.allclose(y, _push(other, 0, np.zeros(2**18)).data[0])
    clip = MeasurementChain(Measurement("c", spec.channel, full_scale=1.0, bits=8), 25600.0)
    x = 1.5 * np.sin(np.linspace(0, 20 * np.pi, 10000))
    q = _push(clip, 0, x).data[0]
    lsb = 2.0 / 256
    assert q.max() <= 1.0 and q.min() >= -1.0 and clip.clipped == int(np.sum(np.abs(x) > 1.0))
    assert np.allclose(q / lsb, np.round(q / lsb)) and np.unique(q).size <= 256


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: TracksideSensor("3s", 1.0), r"sensor name = '3s': must start with a letter"),
        (lambda: TracksideSensor("s", float("nan")), r"sensor s x_m = nan: must be a finite number"),
        (lambda: rc.case("soft-300").replace(sensors=(TracksideSensor("s", 1.0, (1.0, 1.2)),)),
         r"sensor s shear_gauges_m = \(1, 1.2\): must be x1 < x2 inside one crib"),
        (lambda: rc.case("soft-300").replace(sensors=(TracksideSensor("s", 1.0), TracksideSensor("s", 2.0))),
         r"sensors: the name 's' is used twice"),
        (lambda: Measurement("m", "rail_acceleration"), r"m channel = 'rail_acceleration': must be"),
        (lambda: Measurement("m", "wheelset_0/contact_force", fs_hz=10.0), r"m fs_hz = 10: must be in"),
        (lambda: Measurement("m", "wheelset_0/contact_force", bits=12), r"m bits = 12: needs full_scale"),
        (lambda: rc.case("soft-300").replace(measurements=(Measurement("m", "wheelset_1/contact_force"),)),
         r"measurement m channel = 'wheelset_1/contact_force': no such channel in this scenario"),
        (lambda: rc.case("soft-300").replace(
            train=train.preset("bogie"), measurements=(Measurement("m", "trackside/x/rail_acceleration"),)),
         r"measurement m channel = 'trackside/x/rail_acceleration': no such channel"),
        (lambda: MeasurementChain(Measurement("m", "wheelset_0/contact_force", fs_hz=12345.678), 25600.0),
         r"measurement m fs_hz = 12345.7: must be a ratio of small integers"),
    ],
)  # fmt: skip
def test_bad_sensor_definitions_get_one_line(make, match):
    with pytest.raises(ValueError, match=match) as e:
        make()
    assert "\n" not in str(e.value)
