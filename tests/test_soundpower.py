"""Sound power from band velocity spectra; the FD route, the TD route and their difference."""

import dataclasses

import numpy as np
import pytest

from rollnoise_core import freqdomain, passby, soundpower, spectra, train, wheel
from rollnoise_core.scenario import case

CENTRES = spectra.third_octave_centres(100, 5000)


@pytest.fixture(scope="module")
def stiff():
    s = case("stiff-300")
    return s, soundpower.fd_velocity_bands(s, CENTRES)


def test_single_mode_wheel_has_the_whole_wheel_velocity():
    """One mode and no rigid mass: that family carries the whole contact velocity, share 1."""
    s = case("soft-300")
    one = wheel.Wheel(modes=(wheel.WheelMode(2300.0, 3, 110.0),))
    s = s.replace(wheel=one)
    b = soundpower.fd_velocity_bands(s, CENTRES)
    assert len(b.families) == 1 and b.families[0].nodal_diameters == 3
    np.testing.assert_allclose(b.wheel_share, 1.0, rtol=1e-9)


def test_fd_bands_are_the_fd_prediction(stiff):
    s, b = stiff
    f = freqdomain.band_grid(CENTRES, 200)
    res = freqdomain.predict(s, f)
    np.testing.assert_allclose(
        b.rail_ms2, spectra.band_power(f, res.psd("rail_velocity"), CENTRES), rtol=1e-12
    )
    lv = freqdomain.predict_bands(s, 100, 5000)[1]["rail_velocity"]
    np.testing.assert_allclose(b.levels_db()["rail"], lv, atol=1e-6)


def test_powers_scale_with_their_inputs(stiff):
    """Doubling the rail's mean square doubles rail and sleeper power (+3.01 dB) and leaves the
    wheel; rail power is proportional to the effective length the decay gives."""
    s, b = stiff
    p1 = soundpower.sound_power(b, s)
    b2 = dataclasses.replace(b, rail_ms2=2 * b.rail_ms2)
    p2 = soundpower.sound_power(b2, s)
    np.testing.assert_allclose(p2.rail_w / p1.rail_w, 2.0, rtol=1e-12)
    np.testing.assert_allclose(p2.sleeper_w / p1.sleeper_w, 2.0, rtol=1e-12)
    np.testing.assert_allclose(p2.wheel_w, p1.wheel_w, rtol=1e-12)
    lossy = s.replace(track=s.track.replace(rail=dataclasses.replace(s.track.rail, loss_factor=0.05)))
    p3 = soundpower.sound_power(b, lossy)
    nom = spectra.nominal(CENTRES)
    hi = nom >= 2500
    assert np.all(p3.rail_w[hi] < p1.rail_w[hi])  # more rail damping, faster decay, less power
    np.testing.assert_allclose(
        p3.rail_w / p1.rail_w, p3.effective_length_m / p1.effective_length_m, rtol=1e-12
    )


def test_sleeper_dynamics():
    """T_s -> K_p / (K_p + K_b) at low frequency; above the sleeper's resonance it falls as
    1/f^2 (-12 dB per octave)."""
    tr = case("stiff-300").track
    ts = np.abs(soundpower.sleeper_transmissibility(tr, [1.0, 1000.0, 2000.0]))
    kp, kb = (e.stiffness([0.0], tr.damping)[0].real for e in (tr.pad, tr.ballast))  # static values
    assert ts[0] == pytest.approx(kp / (kp + kb), rel=0.02)
    assert 20 * np.log10(ts[2] / ts[1]) == pytest.approx(-12.0, abs=2.0)


def test_pinned_pinned_mode_leaves_the_sleepers_still():
    """At the pinned-pinned frequency the rail has nodes over the supports: the sum of the
    support responses of the discrete track is > 2 dB below the smeared estimate L_eff/d."""
    c = spectra.third_octave_centres(1250, 1250)
    for pad in ("soft", "stiff"):
        tr = case(f"{pad}-300").track
        disc = soundpower.support_sum(tr, c, "discrete")
        cont = soundpower.support_sum(tr, c, "continuous")
        assert 10 * np.log10(disc / cont)[0] < -2.0


def test_psd_input_gives_the_same_bands(stiff):
    s, b = stiff
    f = freqdomain.band_grid(CENTRES, 200)
    res = freqdomain.predict(s, f)
    td = soundpower.velocity_bands_from_psd(
        f, res.psd("rail_velocity"), res.psd("wheel_velocity"), CENTRES, s, rigid_mass=False
    )
    np.testing.assert_allclose(td.rail_ms2, b.rail_ms2, rtol=1e-12)
    np.testing.assert_allclose(td.wheel_ms2, b.wheel_ms2, rtol=1e-12)
    with pytest.raises(ValueError, match="freqs_hz: cover"):
        soundpower.velocity_bands_from_psd(f[f > 200], res.psd("rail_velocity")[f > 200], None, CENTRES, s)


def test_td_route_with_a_synthetic_pinned_pinned_excess(stiff):
    """Synthetic TD spectra: the FD rail spectrum with +6.02 dB (x4) in the 1250 Hz band only.
    The TD route's rail sound power differs from the FD route's by exactly that in that band
    and by nothing elsewhere; the pass-by rail contribution rises there by the same amount."""
    s, b = stiff
    coach = train.preset("coach")
    fd_power, fd_pb = passby.fd_route(s, coach, CENTRES)
    boost = np.where(spectra.nominal(CENTRES) == 1250, 4.0, 1.0)
    td_power, td_pb = passby.td_route(CENTRES, b.rail_ms2 * boost, s, coach, wheel_velocity_ms2=b.wheel_ms2)
    diff = soundpower.rail_power_difference_db(td_power, fd_power)
    band = spectra.nominal(CENTRES) == 1250
    assert diff[band][0] == pytest.approx(10 * np.log10(4.0), abs=1e-9)
    np.testing.assert_allclose(diff[~band], 0.0, atol=1e-9)
    up = td_pb.band_LpAeq_dBA["rail"] - fd_pb.band_LpAeq_dBA["rail"]
    assert up[band][0] == pytest.approx(6.02, abs=0.01)
    assert 0.0 < td_pb.LpAeq_Tp_dBA["rail"] - fd_pb.LpAeq_Tp_dBA["rail"] < 6.02
    # the sleepers follow the rail, the wheel spectrum was the same
    np.testing.assert_allclose(td_power.sleeper_w[band] / fd_power.sleeper_w[band], 4.0, rtol=1e-9)


def test_td_route_without_a_wheel_spectrum_uses_the_extended_fd_wheel(stiff):
    s, b = stiff
    p, pb = passby.td_route(CENTRES, b.rail_ms2, s, train.preset("coach"))
    ext = soundpower.fd_velocity_bands(s, CENTRES, extended=True, rigid_mass=True)
    np.testing.assert_allclose(p.bands.wheel_ms2, ext.wheel_ms2, rtol=1e-12)
    assert p.bands.families[0].name == "rigid body"
    assert np.isfinite(pb.LpAeq_Tp_dBA["total"])


def test_bad_band_ranges_name_the_parameter():
    with pytest.raises(ValueError, match=r"f_lo = 20: must be in \[50, 10000\] Hz"):
        soundpower.check_band_range(20.0, 5000.0)
    with pytest.raises(ValueError, match="f_hi = 100: must be >= f_lo = 200 Hz"):
        soundpower.check_band_range(200.0, 100.0)
    with pytest.raises(ValueError, match="rail_ms2"):
        soundpower.VelocityBands(CENTRES, -np.ones(CENTRES.size), np.ones(CENTRES.size), np.ones((0, 18)), ())
