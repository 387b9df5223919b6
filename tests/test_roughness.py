"""Roughness spectra, conversions and the streaming synthesis."""

import numpy as np
import pytest

from rollnoise_core import roughness as R


def test_iso_limit_values_and_exact_band_centres():
    lim = R.iso3095_limit()
    assert len(lim.levels_db) == 22
    lam = lim.wavelengths_m
    assert lam[0] == pytest.approx(0.398, abs=1e-3) and lam[-1] == pytest.approx(3.16e-3, abs=1e-5)
    assert lim.levels_db[0] == 17.1 and lim.levels_db[-1] == -11.0
    ext = R.iso3095_limit(extended=True)
    assert ext.wavelengths_m.max() == pytest.approx(2.0, rel=0.01)
    assert ext.wavelengths_m.min() == pytest.approx(1e-3, rel=0.01)
    assert ext.levels_db[-1] == pytest.approx(-14.0) and ext.levels_db[0] == 17.1


def test_band_level_to_psd_conversion_numbers():
    """docs/physics.md §6.2 (TSI - 10 dB): 40 cm band 2.27 um rms, G = 8.89e-12 m^3 (nominal centre)."""
    lim = R.iso3095_limit().offset(-10)
    rms = np.sqrt(lim.band_mean_square())
    assert rms[0] == pytest.approx(2.27e-6, rel=3e-3)
    g = lim.band_mean_square()[0] / (R.BANDWIDTH_FACTOR * 2.5)
    assert g == pytest.approx(8.89e-12, rel=3e-3)
    assert np.sqrt(lim.band_mean_square().sum()) == pytest.approx(3.71e-6, rel=5e-3)
    # per rad/m and in time
    nu = 10.0
    assert lim.psd_rad(2 * np.pi * nu) == pytest.approx(lim.psd(nu) / (2 * np.pi))
    v = 83.3
    assert lim.time_psd(v * nu, v) == pytest.approx(lim.psd(nu) / v)


def test_interpolated_psd_integrates_to_every_band_level():
    from rollnoise_core.spectra import band_power

    spec = R.iso3095_limit(extended=True).offset(-10)
    c = np.asarray(spec.wavenumbers_cpm)
    nu = np.geomspace(c[0] / 1.2, c[-1] * 1.2, 400000)
    got = 10 * np.log10(band_power(nu, spec.psd(nu), c) / 1e-12)
    assert np.abs(got - np.asarray(spec.levels_db)).max() < 0.01
    assert spec.psd(np.array([c[0] / 1.2, c[-1] * 1.2])).max() == 0.0


def test_combined_roughness_is_an_energy_sum():
    a = R.iso3095_limit()
    both = R.combine(a, a)
    assert np.allclose(np.subtract(both.levels_db, a.levels_db), 10 * np.log10(2))
    ext = R.iso3095_limit(extended=True)
    mixed = R.combine(a, ext.offset(-100))
    assert len(mixed.levels_db) == len(ext.levels_db)
    assert mixed.levels_db[0] == pytest.approx(ext.levels_db[0] - 100)  # 2 m: ext only
    assert mixed.levels_db[7] == pytest.approx(a.levels_db[0], abs=1e-6)  # 40 cm: both
    assert mixed.levels_db[-1] == pytest.approx(ext.levels_db[-1] - 100)


def test_synthesis_reproduces_band_levels_within_half_a_db():
    spec = R.iso3095_limit(extended=True).offset(-10)
    dx = 0.5e-3
    stream = R.RoughnessStream(spec.psd, dx, seed=11)
    x = stream.next(int(1500.0 / dx))  # 1.5 km of rail
    c, lv = R.profile_band_levels(x, dx, nperseg=1 << 15)
    iso = (c >= 1 / 0.41) & (c <= 1 / 0.0031)  # the ISO 3095 bands
    assert iso.sum() == 22
    target = np.interp(np.log10(c[iso]), np.log10(spec.wavenumbers_cpm), spec.levels_db)
    assert np.abs(lv[iso] - target).max() < 0.5


def test_stream_is_chunk_invariant_seeded_and_does_not_repeat():
    spec = R.iso3095_limit().offset(-10)
    a = R.RoughnessStream(spec.psd, 2e-3, seed=5)
    b = R.RoughnessStream(spec.psd, 2e-3, seed=5)
    c = R.RoughnessStream(spec.psd, 2e-3, seed=6)
    xa = np.concatenate([a.next(n) for n in (1, 999, 37, 50000, 3, 100000)])
    xb = b.next(xa.size)
    assert np.array_equal(xa, xb)
    assert not np.allclose(c.next(xa.size), xa)
    blk = a.block
    y = a.next(6 * blk)  # blocks far apart are uncorrelated, nothing repeats
    seg1, seg2 = y[:blk], y[4 * blk : 5 * blk]
    rho = np.corrcoef(seg1, seg2)[0, 1]
    assert abs(rho) < 0.1 and not np.allclose(seg1, seg2)


def test_bad_spectra_rejected():
    with pytest.raises(ValueError, match="ascending"):
        R.RoughnessSpectrum((2.0, 1.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="roughness offset_db = nan"):
        R.iso3095_limit().offset(float("nan"))
    with pytest.raises(ValueError, match="dx_m = 0"):
        R.RoughnessStream(R.iso3095_limit().psd, 0.0)


def test_every_wheelset_rolls_its_own_wheel_roughness():
    """A bogie on a smooth rail with tread-braked wheels: the roughness channel of each
    wheelset is its own wheel's, uncorrelated with the other's at every lag up to the axle
    spacing (one shared stream would repeat it 2.5 m later); the two have the preset's rms;
    chunking does not change a bit."""
    from td_helpers import SMOOTH

    import rollnoise_core as rc
    from rollnoise_core import train
    from rollnoise_core.roughness import wheel_roughness
    from rollnoise_core.timedomain import Simulator

    s = rc.case("soft-300").replace(
        rail_roughness=SMOOTH, wheel_roughness=wheel_roughness("tread-braked-cast-iron")
    )
    s = s.replace(train=train.preset("bogie", s.wheel))
    whole = Simulator(s, seed=2).advance(40960).chunk
    cut = Simulator(s, seed=2)
    parts = [cut.advance(n).chunk for n in (1000, 7, 30000, 9953)]
    assert all(np.array_equal(np.concatenate([p[k] for p in parts]), whole[k]) for k in whole.names)
    a, b = (whole[f"wheelset_{k}/roughness"][8192:] for k in (0, 1))
    a, b = a - a.mean(), b - b.mean()
    delay = int(round(2.5 / (s.speed_mps / 25600.0)))
    lags = np.arange(0, delay + 200, 50)
    corr = [np.dot(a[: a.size - k], b[k:]) / np.sqrt(np.dot(a, a) * np.dot(b, b)) for k in lags]
    assert np.max(np.abs(corr)) < 0.1
    assert 0.7 < np.std(a) / np.std(b) < 1.4 and np.std(a) > 1e-7
