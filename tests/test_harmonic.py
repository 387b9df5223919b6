"""The harmonic engine against the table engine and against the exact moving Green's function."""

import dataclasses

import numpy as np
import pytest
from td_helpers import W0, band_levels, run

import rollnoise_core as rc
from rollnoise_core import greens, railfit
from rollnoise_core.timedomain import Simulator

FS = 25600.0


def _model(name, offset=0.0, fs=FS):
    s = rc.case(name)
    spec = railfit.RailModelSpec(
        "discrete", s.speed_mps, fs, head_lags=int(round(0.005 * fs)), fit_lags=int(0.06 * fs),
        offset_m=offset, wheel=s.wheel, contact_stiffness_npm=s.contact_stiffness,
    )  # fmt: skip
    return s, railfit.rail_model(s.track, spec)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["soft-200", pytest.param("stiff-400", marks=pytest.mark.validate)])
def test_fitted_kernel_equals_the_exact_moving_greens_function(name):
    """The model's h(xi, j) (head rows + harmonic poles) against an exact table 160 ms long,
    per frequency from 20 Hz to 0.4 fs, relative to the bay-averaged response."""
    s, m = _model(name)
    assert m.fit_error_db < m.spec.tol_db + 1e-9
    exact = greens.build_table(s.track, greens.TableSpec("discrete", s.speed_mps, FS, 4096, 16, n_fft=16384))
    xi = np.arange(16) * s.track.spacing_m / 16
    fitted = m.kernel(xi, 4096)
    n = 1 << 16
    f = np.fft.rfftfreq(n, 1 / FS)
    band = (f > 20) & (f < 0.4 * FS)
    ref = np.abs(np.fft.rfft(exact.mean(axis=0), n))[band]
    err = np.abs(np.fft.rfft(fitted, n, axis=1) - np.fft.rfft(exact, n, axis=1))[:, band].max(axis=0) / ref
    assert 20 * np.log10(1 + err.max()) < 0.2
    bay_avg = np.abs(np.fft.rfft(fitted.mean(axis=0), n))[band] / ref
    assert np.abs(20 * np.log10(bay_avg)).max() < 0.1


@pytest.mark.validate  # long: make validate (README, Validation)
def test_the_fit_holds_each_harmonic_at_its_sleeper_passing_frequency():
    """The static load makes the line m v/d with harmonic m's response there: within 1 %."""
    s, m = _model("soft-300")
    exact = greens.build_table(s.track, greens.TableSpec("discrete", s.speed_mps, FS, 4096, 32, n_fft=16384))
    xi = np.arange(32) * s.track.spacing_m / 32
    ce = np.fft.fft(exact, axis=0) / 32
    cm = np.fft.fft(m.kernel(xi, 4096), axis=0) / 32
    j = np.arange(4096)
    for order in (1, 2, 3):
        w = 2 * np.pi * order * s.speed_mps / s.track.spacing_m / FS
        ye, ym = (np.sum(c[order] * np.exp(-1j * w * j)) for c in (ce, cm))
        assert abs(ym - ye) < 0.01 * abs(ye), order


_LONG = pytest.mark.validate  # long: make validate (README, Validation)


@pytest.mark.slow
@pytest.mark.parametrize("offset", [2.5, pytest.param(-2.5, marks=_LONG), pytest.param(19.0, marks=_LONG)])
def test_wheel_to_wheel_kernel_against_the_exact_table(offset):
    """The coupling of two wheelsets 2.5 m apart (a bogie, both ways: head to K and poles) and
    19 m apart (the bogies of a coach: the wave train arrives late, so the head runs to a later
    split and the poles take over from there) against an exact table 160 ms long, relative to
    the contact's own response; the lags before the onset are dropped and small."""
    s, m = _model("soft-300", offset)
    own = _model("soft-300")[1]
    assert m.onset >= railfit.GROUP and m.dropped < 1e-3 * abs(own.head[:, 0]).max()
    assert m.n_states > 0 and m.head.shape[1] == m.tail_lag
    if abs(offset) > 10:
        assert m.spec.head_lags < m.tail_lag <= m.spec.fit_lags // 4
    else:
        assert m.tail_lag == m.spec.head_lags
    exact = greens.build_table(
        s.track, greens.TableSpec("discrete", s.speed_mps, FS, 4096, 16, n_fft=16384, offset_m=offset)
    )
    xi = np.arange(16) * s.track.spacing_m / 16
    fitted = m.kernel(xi, 4096)
    exact[:, : m.onset] = 0.0
    n = 1 << 16
    f = np.fft.rfftfreq(n, 1 / FS)
    band = (f > 20) & (f < 0.4 * FS)
    ref = np.abs(np.fft.rfft(own.kernel(xi, 4096).mean(axis=0), n))[band]
    err = np.abs(np.fft.rfft(fitted, n, axis=1) - np.fft.rfft(exact, n, axis=1))[:, band].max(axis=0) / ref
    assert 20 * np.log10(1 + err.max()) < 0.2, offset


@pytest.mark.slow
def test_a_far_coupling_starts_where_its_waves_arrive():
    """The bogie-to-bogie coupling of a coach on stiff pads (21.5 m): before its waves arrive
    the table holds only the build's numerical floor, which a threshold on the values alone
    mistook for the onset (lag 4). No wave of a Timoshenko rail is faster than the bar speed
    sqrt(E / rho), so the onset lies no earlier than 0.8 of that travel time (the receiver
    moves away from the source, so the true arrival is later still), and not after the first
    lag above 1 % of the peak; what it drops changes the coupling by less than 1e-3 of the
    contact's own response from 20 Hz to 0.4 fs, checked on an exact table built
    independently (16 phases, 16384-point transforms)."""
    s, m = _model("stiff-300", 21.5)
    own = _model("stiff-300")[1]
    rail = s.track.rail
    travel = 21.5 / np.sqrt(rail.young_pa / rail.density_kgm3) * FS
    exact = greens.build_table(
        s.track, greens.TableSpec("discrete", s.speed_mps, FS, 4096, 16, n_fft=16384, offset_m=21.5)
    )
    peak = np.abs(exact).max(axis=0)
    assert 0.8 * travel <= m.onset <= np.argmax(peak > 0.01 * peak.max()), (m.onset, travel)
    xi = np.arange(16) * s.track.spacing_m / 16
    n = 1 << 16
    band = slice(int(np.ceil(20 * n / FS)), int(0.4 * n))
    ref = np.abs(np.fft.rfft(own.kernel(xi, 4096).mean(axis=0), n))[band]
    dropped = np.abs(np.fft.rfft(exact[:, : m.onset], n, axis=1))[:, band].max(axis=0) / ref
    assert dropped.max() < 1e-3, dropped.max()


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", [n if n.endswith("-300") else pytest.param(n, marks=_LONG) for n in rc.CASE_NAMES]
)
def test_paper_cases_agree_with_the_converged_table_engine_within_0_2_db(name):
    """Force, rail and wheel per 1/3-octave band, 50 Hz - 5 kHz, same roughness: the force and
    the wheel acceleration in every band; the rail acceleration at the moving contact up to
    4 kHz. The reference table has 256 source positions per bay
    (with the default 32 its bin-passing line, 32 v/d, lands in the band). In the 5 kHz band
    the rail acceleration under a moving point load on point supports is not converged in
    either engine (docs/engine.md §4.5): it rises by 0.6-1.5 dB with every doubling of the
    source positions, so it is only held within 1.5 dB there."""
    s = rc.case(name)
    _, ch = run(s, 8.0, seed=11)
    _, ct = run(s, 8.0, seed=11, engine="table", n_bins=256)
    lh, lt = band_levels(ch, FS), band_levels(ct, FS)
    for key in ("contact_force", "wheel_acceleration"):
        assert np.abs(lh[key] - lt[key]).max() < 0.2, (key, np.round(lh[key] - lt[key], 2))
    rail = lh["rail_acceleration"] - lt["rail_acceleration"]
    assert np.abs(rail[:-1]).max() < 0.2 and abs(rail[-1]) < 1.5, np.round(rail, 2)


def test_coupled_wheelsets_share_the_static_rail_deflection():
    """A bogie (2.5 m) at 18 km/h on a smooth rail with viscous damping (whose static limit is
    the nominal stiffness): each wheel carries its preload, and the rail under the leading
    wheel is lifted by the trailing one (2.5 m away a beam on an elastic foundation is lifted:
    the influence line changes sign), by ``<G(xi - 2.5, xi)> / <G(xi, xi)>`` of the periodic
    track's static receptance (bay averages, computed here independently)."""
    from td_helpers import smooth

    from rollnoise_core import track, train
    from rollnoise_core.damping import Damping

    slow = smooth("soft-300").replace(speed_mps=5.0)
    slow = slow.replace(track=slow.track.replace(damping=Damping("viscous")))
    s = slow.replace(train=train.preset("bogie"))
    sim, c = run(s, 3.0, seed=2)
    for k in range(2):
        force = c[f"wheelset_{k}/contact_force"]
        assert np.isfinite(force).all() and abs(force.mean() / 65e3 - 1) < 1e-3
    y_one = Simulator(slow, seed=2).advance(1).chunk[W0 + "rail_displacement"][0]
    y_two = Simulator(s, seed=2).advance(1).chunk[W0 + "rail_displacement"][0]
    xi = np.arange(16) * s.track.spacing_m / 16
    f0 = np.array([0.02])
    own = np.mean([track.receptance(s.track, f0, x, x, "discrete")[0].real for x in xi])
    other = np.mean([track.receptance(s.track, f0, x - 2.5, x, "discrete")[0].real for x in xi])
    assert other < 0  # lifted
    assert y_two / y_one == pytest.approx(1 + other / own, abs=0.005)


def _convolve(tab: np.ndarray, force: np.ndarray, x_m: np.ndarray, d: float) -> np.ndarray:
    """sum_j F[n - j] h(xi[n - j], j): a moving table (source phases over one bay, linearly
    interpolated, periodic) along a wheel's forces and track positions. Each source phase's row
    is convolved (by FFT) with the part of the force that its weight gives it."""
    from scipy.signal import fftconvolve

    n_b = tab.shape[0]
    ph = (x_m / d) % 1.0 * n_b
    b = np.floor(ph).astype(int) % n_b
    w = ph - np.floor(ph)
    share = np.zeros((n_b, force.size))
    at = np.arange(force.size)
    np.add.at(share, (b, at), force * (1 - w))
    np.add.at(share, ((b + 1) % n_b, at), force * w)
    return fftconvolve(share, tab, axes=1)[:, : force.size].sum(axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("name, pair_m", [("stiff-300", 2.5), ("soft-300", 19.0)])
def test_coupled_rail_is_the_exact_tables_along_the_forces(name, pair_m):
    """Two coupled wheelsets at 300 km/h, 2.5 m apart on stiff pads (a bogie) and 19 m apart on
    soft ones (a coach's bogies, whose coupling tails start at a later split):
    the engine's rail displacement at each wheel against the exact moving tables
    (greens.moving_table, the contact's own and at each other wheel's offset, 64 source
    phases) convolved with the engine's own forces, within 0.1 dB per 1/3-octave band from
    100 Hz to 1.6 kHz (above, the reference's 64 phases are too coarse). The couplings' fitted
    tails start at their split lag; fed K - 1 samples early, as they were until this test,
    they were 0.5-1.2 dB off on soft pads and made a bogie lose contact on stiff pads at
    140-180 km/h."""
    from rollnoise_core import spectra, train

    s = rc.case(name)
    pair = train.preset("bogie", s.wheel).wheelsets
    pair = (pair[0], dataclasses.replace(pair[1], offset_m=pair_m))
    s = s.replace(train=train.Train(pair, f"pair {pair_m:g} m"))
    sim = Simulator(s, seed=2)
    far = sim.stats["rail"]["couplings"][f"{pair_m:g}"]
    assert far["states"] > 0 and (far["head_lags"] > sim._rail.k) == (pair_m > 10)  # the split
    n = int(1.5 * FS)
    data = np.concatenate([p.chunk.data for p in sim.spans(n, 8192)], axis=1)
    c = dict(zip(sim.names, data, strict=True))
    lags = sim._rail.fit_lags
    x = sim.x_start - sim.offsets[:, None] + s.speed_mps * np.arange(n)[None, :] / FS
    centres = spectra.third_octave_centres(100.0, 1600.0)
    start = int(0.7 * FS)  # after the ramp
    n_w = len(s.wheelsets)
    for a in range(n_w):
        y = 0.0
        for b in range(n_w):
            spec = sim._rail._spec(s, round(sim.offsets[b] - sim.offsets[a], 9)).table(lags, 64)
            tab, _ = greens.moving_table(s.track, spec)
            y = y + _convolve(tab, c[f"wheelset_{b}/contact_force"], x[b], s.track.spacing_m)
        got = c[f"wheelset_{a}/rail_displacement"]
        lv = [
            spectra.band_levels(
                *spectra.welch(v[start:] - v[start:].mean(), FS, 4096), centres, "displacement"
            )
            for v in (got, y)
        ]
        assert np.abs(lv[0] - lv[1]).max() < 0.1, (a, np.round(lv[0] - lv[1], 2))
