"""Band levels and the running Welch estimator."""

import numpy as np
import pytest
from scipy import signal

from rollnoise_core import spectra


def test_band_centres_edges_and_nominal_labels():
    c = spectra.third_octave_centres(50, 10000)
    assert spectra.nominal(c)[[0, 13, -1]].tolist() == [50, 1000, 10000]
    assert c.size == 24
    lo, hi = spectra.band_edges(c)
    assert np.allclose(hi[:-1], lo[1:])


def test_band_power_of_flat_psd_is_the_bandwidth():
    c = spectra.third_octave_centres(100, 1000)
    f = np.linspace(1, 2000, 200001)
    p = spectra.band_power(f, np.full(f.size, 3.0), c)
    lo, hi = spectra.band_edges(c)
    assert np.allclose(p, 3.0 * (hi - lo), rtol=1e-9)
    lv = spectra.band_levels(f, np.full(f.size, 1e-18), c, "velocity")
    assert np.allclose(lv, 10 * np.log10(1e-18 * (hi - lo) / 1e-18))


def test_band_power_keeps_a_band_far_below_the_power_beneath_it():
    """A PSD falling by 1e-40 from 100 Hz to 5 kHz (exponentially, so each band's integral is
    known in closed form): every band within 1e-7 of it (a running integral differenced would
    leave the top bands at rounding noise of the lowest)."""
    c = spectra.third_octave_centres(100, 5000)
    lo, hi = spectra.band_edges(c)
    f = np.linspace(lo[0], hi[-1], 400001)
    rate = np.log(1e40) / (hi[-1] - lo[0])
    psd = np.exp(-rate * (f - lo[0]))
    exact = (np.exp(-rate * (lo - lo[0])) - np.exp(-rate * (hi - lo[0]))) / rate
    got = spectra.band_power(f, psd, c)
    assert got[-1] < 1e-28 * got[0]  # the top band: 31 decades below the lowest
    np.testing.assert_allclose(got, exact, rtol=1e-7)  # the trapezoids: 4e-9


def test_sine_lands_in_its_band_with_its_mean_square():
    fs, n = 25600.0, 1 << 18
    t = np.arange(n) / fs
    x = 2.0 * np.sin(2 * np.pi * 1000 * t)
    f, p = spectra.welch(x, fs, 8192)
    c = spectra.third_octave_centres(500, 2000)
    ms = spectra.band_power(f, p, c)
    assert ms[np.argmax(ms)] == pytest.approx(2.0, rel=0.02)
    assert spectra.nominal(c)[np.argmax(ms)] == 1000


@pytest.mark.parametrize("chunks", [[1024] * 40, [1, 4095, 333, 12000, 24527]])
def test_running_welch_block_average_equals_scipy(chunks):
    rng = np.random.default_rng(1)
    x = rng.standard_normal(sum(chunks))
    rw = spectra.RunningWelch(fs_hz=25600.0, nperseg=2048, overlap=0.5)
    i = 0
    for n in chunks:
        assert rw.push(i, x[i : i + n]) is False
        i += n
    used = rw.last_index + 1
    f, ref = signal.welch(x[:used], fs=25600.0, window="hann", nperseg=2048, noverlap=1024, detrend=False)
    assert np.allclose(rw.freqs, f)
    assert np.allclose(rw.psd(), ref, rtol=1e-12)
    assert rw.count == (used - 2048) // 1024 + 1


def test_running_welch_restarts_at_a_gap_and_never_straddles_it():
    rw = spectra.RunningWelch(fs_hz=1000.0, nperseg=256, overlap=0.5)
    rng = np.random.default_rng(2)
    rw.push(0, rng.standard_normal(1000))
    assert rw.count > 0
    assert rw.push(1500, np.ones(300)) is True  # samples 1000..1499 missing
    assert rw.gaps == 1 and rw.first_index == 1500
    assert np.allclose(rw.psd()[2:], 0.0, atol=1e-20)  # only the constant segment (DC) is averaged


def test_exponential_averaging_tracks_a_level_change():
    rw = spectra.RunningWelch(fs_hz=1000.0, nperseg=256, overlap=0.0, averaging="exponential", tau_segments=4)
    rng = np.random.default_rng(3)
    rw.push(0, rng.standard_normal(256 * 50))
    before = rw.psd().mean()
    rw.push(256 * 50, 10 * rng.standard_normal(256 * 30))
    assert rw.psd().mean() / before > 80


def test_band_ranges_are_given_by_nominal_centres():
    """(100, 5000) includes the 5000 Hz band, whose exact centre is 5011.9 Hz."""
    c = spectra.third_octave_centres(100, 5000)
    assert c.size == 18 and spectra.nominal(c)[0] == 100 and spectra.nominal(c)[-1] == 5000
    assert c[-1] == pytest.approx(10**3.7)
    assert spectra.nominal(spectra.third_octave_centres(50, 10000)).tolist()[::23] == [50, 10000]
    from rollnoise_core import paper

    assert spectra.nominal(spectra.third_octave_centres(*paper.BANDS_HZ))[-1] == 5000
