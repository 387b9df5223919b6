"""Track receptances: closed forms, passivity, limits, pinned-pinned, discrete vs continuous."""

import numpy as np
import pytest

from rollnoise_core import track
from rollnoise_core.damping import Damping
from rollnoise_core.scenario import PAPER_SPACING_M

HYST = Damping("hysteretic")


def make(pad=100e6, d=0.6, damping=HYST, **rail):
    return track.Track(rail=track.Rail(**rail), pad=track.Pad(pad), spacing_m=d, damping=damping)


def db(x):
    return 20 * np.log10(np.abs(x))


@pytest.mark.parametrize("pad", [100e6, 1000e6])
@pytest.mark.parametrize("f", [80.0, 450.0, 1300.0, 4000.0])
@pytest.mark.parametrize("x", [0.0, 0.7, 2.3])
def test_continuous_closed_form_matches_inverse_wavenumber_transform(pad, f, x):
    tr = make(pad)
    fa = np.array([f])
    r = tr.rail
    e, g = track.rail_moduli(tr, fa)
    ei, kga = e[0] * r.inertia_m4, r.shear_coefficient * g[0] * r.area_m2
    rho_i, m, w2 = r.density_kgm3 * r.inertia_m4, r.mass_per_length, (2 * np.pi * f) ** 2
    s = track.foundation_stiffness(tr, fa)[0]

    def w_of_k(k):  # docs/physics.md §2.4 W(k)/F
        b = ei * k * k + kga - rho_i * w2
        return b / (kga * k * k * (ei * k * k - rho_i * w2) + (s - m * w2) * b)

    # W is even in k: alpha(x) = (1/pi) int_0^inf W(k) cos(kx) dk; dense trapezoid to U
    # plus, at x = 0, the analytic tail 1/(kGA U) of W ~ 1/(kGA k^2)
    k = np.linspace(0.0, 2000.0, 2_000_001)
    numeric = np.trapezoid(w_of_k(k) * np.cos(k * x), k) / np.pi
    if x == 0:
        numeric += 1.0 / (kga * k[-1]) / np.pi
    closed = track.receptance(tr, fa, 0.0, x, "continuous")[0]
    assert abs(closed - numeric) / abs(closed) < 2e-3


@pytest.mark.parametrize("model", ["hysteretic", "viscous", "causal"])
@pytest.mark.parametrize("pad", [100e6, 1000e6])
def test_point_receptances_are_passive(model, pad):
    tr = make(pad, d=PAPER_SPACING_M, damping=Damping(model))
    f = np.geomspace(5, 12000, 3000)
    assert track.receptance(tr, f, 0, 0, "continuous").imag.max() < 0
    for x in (0.0, 0.1, tr.spacing_m / 2):
        assert track.receptance(tr, f, x, x, "discrete").imag.max() < 0


def test_euler_bernoulli_limit():
    """Very stiff shear: the Timoshenko rail tends to EB, alpha(0) = -(1+i)/(4 EI k^3)."""
    tr = make(shear_pa=80.77e9 * 1e5)
    f = np.array([20.0, 40.0, 80.0])
    free = track.beam_waves(tr, f, 0.0).green(0.0)
    ei = tr.rail.young_pa * (1 + 0.02j) * tr.rail.inertia_m4
    k = (tr.rail.mass_per_length * (2 * np.pi * f) ** 2 / ei) ** 0.25
    eb = -(1 + 1j) / (4 * ei * k**3)
    err = np.abs(db(free) - db(eb))
    assert err.max() < 0.01 and np.all(np.diff(err) > 0)  # and the gap grows with frequency
    assert np.abs(np.angle(free / eb)).max() < 1e-2


def test_continuous_matches_reference_numbers():
    """docs/physics.md §9.1 (UIC60, eta_p 0.25, 162 kg, 50 MN/m, d 0.6, hysteretic)."""
    f = [100, 500, 1000, 2000]
    soft = db(track.receptance(make(100e6), f, 0, 0, "continuous"))
    stiff = db(track.receptance(make(1000e6), f, 0, 0, "continuous"))
    assert np.allclose(soft, [-161.0, -172.2, -182.5, -190.3], atol=0.06)
    assert np.allclose(stiff, [-162.3, -183.8, -175.0, -189.4], atol=0.06)
    fd = [250, 500, 1000, 2000, 5000]
    assert np.allclose(
        track.decay_rate(make(100e6), fd, "continuous"), [9.8, 0.96, 0.51, 0.60, 1.3], rtol=0.03
    )
    assert np.allclose(
        track.decay_rate(make(1000e6), fd, "continuous"), [2.9, 30.5, 7.8, 1.7, 1.7], rtol=0.03
    )


@pytest.mark.parametrize("pad", [100e6, 1000e6])
@pytest.mark.parametrize(
    "xf,xr", [(0.3, 0.3), (0.0, 0.0), (0.1, 0.45), (0.3, 2.0), (0.3, -1.7), (-2.2, 0.05)]
)
def test_infinite_periodic_closed_form_agrees_with_finite_superposition(pad, xf, xr):
    tr = make(pad)
    f = np.geomspace(20, 6000, 400)
    a = track.receptance(tr, f, xf, xr, "discrete")
    b = track.receptance(tr, f, xf, xr, "heckl", n_supports=301)
    assert np.abs(db(a) - db(b)).max() < 0.01


def test_discrete_receptance_is_reciprocal_and_periodic():
    tr = make(1000e6, d=PAPER_SPACING_M)
    f = np.geomspace(30, 8000, 300)
    d = tr.spacing_m
    g1 = track.receptance(tr, f, 0.11, 1.9, "discrete")
    g2 = track.receptance(tr, f, 1.9, 0.11, "discrete")
    g3 = track.receptance(tr, f, 0.11 + 3 * d, 1.9 + 3 * d, "discrete")
    assert np.allclose(g1, g2, rtol=1e-9) and np.allclose(g1, g3, rtol=1e-9)


@pytest.mark.parametrize("d", [0.5, PAPER_SPACING_M, 0.6, 0.65])
def test_pinned_pinned_frequency_against_timoshenko_formula(d):
    tr = make(100e6, d=d)
    f_model = track.pinned_pinned_frequency(tr)
    f_formula = track.pinned_pinned_formula(tr.rail, d)
    assert abs(f_model / f_formula - 1) < 0.005
    assert track.pinned_pinned_formula(tr.rail, d, "euler-bernoulli") > 1.25 * f_formula


def test_spacing_for_a_target_pinned_pinned_frequency():
    tr = track.Track(pad=track.Pad(100e6))
    d = track.spacing_for_pinned_pinned(tr, 1250.0)
    assert abs(track.pinned_pinned_frequency(tr.replace(spacing_m=d)) - 1250.0) < 0.5
    # the preset 0.545 m was chosen this way with a rail whose static modulus was 0.88 of the
    # nominal; with the nominal static modulus the spacing for 1250 Hz is 0.552 m, and the
    # preset's pinned-pinned frequency is 1274 Hz (docs/physics.md §2.8)
    assert 0.55 < d < 0.555
    f_preset = track.pinned_pinned_frequency(tr.replace(spacing_m=PAPER_SPACING_M))
    assert 1265.0 < f_preset < 1285.0


def test_paper_spacing_puts_pinned_pinned_at_1250_hz():
    for pad in (100e6, 1000e6):
        f = track.pinned_pinned_frequency(track.Track(pad=track.Pad(pad), spacing_m=PAPER_SPACING_M))
        assert abs(f - 1250) < 40


@pytest.mark.parametrize("pad,min_gain_db", [(100e6, 5.0), (1000e6, 10.0)])
def test_midspan_peaks_at_pinned_pinned_and_sleeper_position_does_not(pad, min_gain_db):
    tr = make(pad, d=PAPER_SPACING_M, damping=Damping("causal"))
    fpp = track.pinned_pinned_frequency(tr)
    f = np.linspace(0.85 * fpp, 1.15 * fpp, 601)
    mid = db(track.receptance(tr, f, tr.spacing_m / 2, tr.spacing_m / 2, "discrete"))
    over = db(track.receptance(tr, f, 0.0, 0.0, "discrete"))
    cont = db(track.receptance(tr, f, 0.0, 0.0, "continuous"))
    i = np.argmax(mid)
    assert abs(f[i] - fpp) < 2.0
    assert mid[i] - cont[i] > min_gain_db
    assert mid[i] - over[i] > 2 * min_gain_db
    assert np.argmax(over) != i and over[i] < cont[i]  # over a sleeper: no peak, below continuous


@pytest.mark.parametrize("pad", [100e6, 1000e6])
def test_discrete_approaches_continuous_away_from_pinned_pinned(pad):
    tr = make(pad, d=PAPER_SPACING_M, damping=Damping("causal"))
    fpp = track.pinned_pinned_frequency(tr)
    xs = np.linspace(0, tr.spacing_m, 9)[:-1]
    # well below f_pp (under the stiff-pad stop band) and well above it (between the 2nd
    # and 3rd pinned-pinned-type features); stiff pads differ by 4-6 dB at 400-900 Hz
    for band, tol in (((50, 0.2 * fpp), 0.5), ((1.75 * fpp, 2.4 * fpp), 1.0), ((3.0 * fpp, 4.0 * fpp), 1.0)):
        f = np.geomspace(*band, 200)
        cont = db(track.receptance(tr, f, 0, 0, "continuous"))
        bay = np.mean([np.abs(track.receptance(tr, f, x, x, "discrete")) ** 2 for x in xs], axis=0)
        assert np.abs(10 * np.log10(bay) - cont).max() < tol


def test_decay_rate_of_periodic_track_matches_continuous_at_low_frequency():
    tr = make(100e6)
    f = np.array([300.0, 500.0, 700.0])
    assert np.allclose(track.decay_rate(tr, f, "discrete"), track.decay_rate(tr, f, "continuous"), rtol=0.15)
