"""Causal damping: causality, passivity and its documented distance from constant loss factors."""

import numpy as np
import pytest

from rollnoise_core import track
from rollnoise_core.damping import Damping, deviation, modulus_factor
from rollnoise_core.scenario import PAPER_SPACING_M


def negative_time_energy_fraction(model, pad):
    """Energy of the rail point impulse response at t < 0 (irfft of the receptance)."""
    tr = track.Track(pad=track.Pad(pad), spacing_m=PAPER_SPACING_M, damping=Damping(model))
    fs, n = 25600.0, 1 << 15
    f = np.fft.rfftfreq(n, 1 / fs)
    f[0] = 0.01
    h = np.fft.irfft(track.receptance(tr, f, 0, 0, "continuous"), n)
    neg = h[n // 2 :]
    return np.sum(neg**2) / np.sum(h**2)


@pytest.mark.parametrize("pad", [100e6, 1000e6])
def test_causal_models_have_no_response_before_the_impulse(pad):
    hyst = negative_time_energy_fraction("hysteretic", pad)
    causal = negative_time_energy_fraction("causal", pad)
    viscous = negative_time_energy_fraction("viscous", pad)
    assert hyst > 1e-2
    assert causal < 5e-4 and viscous < 5e-4
    assert hyst > 50 * causal


@pytest.mark.parametrize("eta", [0.02, 0.25, 1.0])
@pytest.mark.parametrize("model", ["viscous", "causal"])
def test_complex_stiffness_is_passive_and_static_stiffness_real(eta, model):
    f = np.concatenate([[0.0], np.geomspace(0.01, 1e6, 2000)])
    psi = modulus_factor(eta, f, Damping(model), 300.0, (30.0, 3000.0))
    assert np.all(psi.imag[1:] > 0)
    assert psi[0].imag == 0 and psi[0].real > 0


def test_causal_fit_holds_the_loss_factor_within_stated_bounds():
    """The figures quoted in the README "Damping" section."""
    c = Damping("causal")
    rail = deviation(0.02, c, 1, track.RAIL_DAMPING_BAND_HZ, *track.RAIL_DAMPING_BAND_HZ, static="nominal")
    pad = deviation(0.25, c, 1, track.PAD_DAMPING_BAND_HZ, *track.PAD_DAMPING_BAND_HZ)
    ballast = deviation(
        1.0, c, 1, track.BALLAST_DAMPING_BAND_HZ, *track.BALLAST_DAMPING_BAND_HZ, static="nominal"
    )
    assert 1.0 < rail["real_min"] and rail["real_max"] < 1.08  # static 1: stiffer in the band
    assert 0.92 < rail["loss_ratio_min"] and rail["loss_ratio_max"] < 1.0
    assert 0.70 < pad["real_min"] and pad["real_max"] < 1.25
    assert 0.80 < pad["loss_ratio_min"] and pad["loss_ratio_max"] < 1.35
    assert 1.0 < ballast["real_min"] and ballast["real_max"] < 1.40
    assert 0.20 < ballast["loss_ratio_min"] and ballast["loss_ratio_max"] < 1.25


def test_viscous_model_matches_loss_factor_at_its_reference_frequency():
    psi = modulus_factor(0.25, [250.0, 500.0, 1000.0], Damping("viscous"), 500.0, (1, 2))
    assert np.allclose(psi, [1 + 0.125j, 1 + 0.25j, 1 + 0.5j])


@pytest.mark.parametrize("pad", [100e6, 1000e6])
def test_causal_receptance_stays_within_5_db_of_hysteretic(pad):
    f = np.geomspace(50, 5000, 400)
    out = []
    for model in ("hysteretic", "causal"):
        tr = track.Track(pad=track.Pad(pad), spacing_m=PAPER_SPACING_M, damping=Damping(model))
        out.append(20 * np.log10(np.abs(track.receptance(tr, f, 0, 0, "continuous"))))
    diff = np.abs(out[1] - out[0])
    # the causal ballast is its nominal stiffness at DC and stiffer in its band (up to 1.38x):
    # measured at most 4.03 dB (soft pads) / 3.58 dB (stiff), near the ballast resonance at
    # 80 Hz; rms 1.60 / 1.38 dB
    assert diff.max() < 5.0 and np.sqrt(np.mean(diff**2)) < 2.0
