"""Time-domain engine: the validation cases of docs/engine.md §3.7, each asserting a number."""

import tracemalloc

import numpy as np
import pytest
from scipy.signal import find_peaks
from td_helpers import W0, run, smooth

import rollnoise_core as rc
from rollnoise_core import freqdomain as fd
from rollnoise_core import spectra, track, wheel
from rollnoise_core.chunk import Chunk
from rollnoise_core.timedomain import Simulator

CHANNELS = [
    ("contact_force", "force", "force"),
    ("rail_velocity", "velocity", "rail_velocity"),
    ("rail_acceleration", "acceleration", "rail_acceleration"),
    ("wheel_velocity", "velocity", "wheel_velocity"),
    ("wheel_acceleration", "acceleration", "wheel_acceleration"),
]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,fs,engine",
    [
        ("soft-300", 25600.0, "harmonic"),
        ("stiff-300", 25600.0, "harmonic"),
        ("soft-300", 51200.0, "harmonic"),
        pytest.param("stiff-300", 25600.0, "table", marks=pytest.mark.validate),
    ],
)
def test_v_to_0_limit_matches_frequency_domain_within_half_a_db(name, fs, engine):
    """Continuous support, linearised contact, no rotation, stationary contact point (v -> 0
    for the track) with the roughness pulled through at v: TD and FD band levels agree
    within 0.5 dB in every band from 100 Hz to 5 kHz."""
    s = rc.case(name).replace(kinematics="stationary", rotation=False)
    sim, c = run(s, 20.0, support="continuous", contact_model="linear", seed=3, fs_hz=fs, engine=engine)
    centres = spectra.third_octave_centres(100, 5000)
    _, fd_levels = fd.predict_bands(s, 100, 5000, rigid_mass=True)
    worst = {}
    for ch, quantity, fd_key in CHANNELS:
        x = c[W0 + ch] - c[W0 + ch].mean()
        f, p = spectra.welch(x, sim.fs, int(8192 * fs / 25600))
        worst[ch] = np.abs(spectra.band_levels(f, p, centres, quantity) - fd_levels[fd_key]).max()
    assert max(worst.values()) < 0.5, worst


@pytest.mark.validate  # long: make validate (README, Validation)
@pytest.mark.parametrize("preset", ["tread-braked-cast-iron", "tread-braked-composite", "disc-braked"])
def test_wheel_roughness_in_both_models_within_half_a_db(preset):
    """The v -> 0 comparison above with a wheel roughness preset: the TD rail stream carries
    the rail's roughness and the wheel its own stream, the FD the combined spectrum; contact
    force and rail acceleration agree within 0.5 dB per band, 100 Hz - 5 kHz, and the cast-iron
    wheel raises the force in the bands where its roughness exceeds the rail's."""
    from rollnoise_core.roughness import wheel_roughness

    s = rc.case("soft-300").replace(
        kinematics="stationary", rotation=False, wheel_roughness=wheel_roughness(preset)
    )
    sim, c = run(s, 20.0, support="continuous", contact_model="linear", seed=3)
    centres = spectra.third_octave_centres(100, 5000)
    _, fd_levels = fd.predict_bands(s, 100, 5000, rigid_mass=True)
    _, smooth_levels = fd.predict_bands(s.replace(wheel_roughness=None), 100, 5000, rigid_mass=True)
    worst = {}
    for ch, quantity, fd_key in (CHANNELS[0], CHANNELS[2]):
        x = c[W0 + ch] - c[W0 + ch].mean()
        f, p = spectra.welch(x, sim.fs, 8192)
        worst[ch] = np.abs(spectra.band_levels(f, p, centres, quantity) - fd_levels[fd_key]).max()
    assert max(worst.values()) < 0.5, worst
    if preset == "tread-braked-cast-iron":
        assert (fd_levels["force"] - smooth_levels["force"]).max() > 3.0


def _lines(name, **kw):
    """Amplitudes [N] of the force lines at k v/d, k = 1..5, on a smooth rail, and the spectrum."""
    s = smooth(name)
    sim, c = run(s, 8.0, seed=1, **kw)
    x = c[W0 + "contact_force"] - c[W0 + "contact_force"].mean()
    win = np.hanning(x.size)
    amp = np.abs(np.fft.rfft(x * win)) * 2 / win.sum()
    f = np.fft.rfftfreq(x.size, 1 / sim.fs)
    f_sp = s.speed_mps / s.track.spacing_m
    line = []
    for k in range(1, 6):
        i = np.argmin(abs(f - k * f_sp))
        j = i - 3 + np.argmax(amp[i - 3 : i + 4])
        assert abs(f[j] - k * f_sp) <= f[1]
        line.append(amp[j])
    return np.array(line), f, amp, f_sp, sim


@pytest.mark.validate  # long: make validate (README, Validation)
def test_sleeper_passing_lines_at_multiples_of_v_over_d():
    line, f, amp, f_sp, sim = _lines("stiff-300")
    assert np.all(line > 1e4 * np.median(amp))
    assert 1000 < line[0] < 4000  # ~2 kN (1.97 kN measured, docs/engine.md §3.7)
    # and the same lines from the table engine (reference), within 0.2 dB for the first,
    # where the table's 32 source bins per bay put its own bin-passing line far below
    ref, f_t, amp_t, _, table = _lines("stiff-300", engine="table")
    assert abs(20 * np.log10(line[0] / ref[0])) < 0.2
    assert np.all(np.abs(20 * np.log10(line / ref)) < 0.5)
    i = np.argmin(abs(f_t - table.n_bins * f_sp))
    assert 20 * np.log10(ref[0] / amp_t[i - 3 : i + 4].max()) > 20


@pytest.mark.slow
def test_moving_receptance_shows_the_pinned_pinned_split():
    s = rc.case("soft-300")
    sim, c = run(s, 40.0, seed=2)
    f, h1, _ = spectra.h1_estimate(c[W0 + "contact_force"], c[W0 + "rail_displacement"], sim.fs, 8192)
    fpp = track.pinned_pinned_frequency(s.track)
    dv = s.speed_mps / (2 * s.track.spacing_m)
    mag = 20 * np.log10(np.abs(h1))
    for target in (fpp - dv, fpp + dv):  # the split is +-76 Hz; resolution 3.1 Hz
        sel = (f > target - 25) & (f < target + 25)
        peaks, _ = find_peaks(mag[sel], prominence=0.5)
        assert peaks.size and np.min(np.abs(f[sel][peaks] - target)) < 12.0
    # no peak left at the stationary pinned-pinned frequency
    i_pp = np.argmin(abs(f - fpp))
    i_lo, i_hi = np.argmin(abs(f - (fpp - dv))), np.argmin(abs(f - (fpp + dv)))
    assert mag[i_pp] < min(mag[i_lo], mag[i_hi])
    # and the mean moving receptance of the table itself (bay average, both pads)
    for name in ("soft-300", "stiff-300"):
        sim = Simulator(rc.case(name), engine="table")
        k0 = np.abs(np.fft.rfft(sim._rail.hbar, 1 << 14))
        fk = np.fft.rfftfreq(1 << 14, 1 / sim.fs)
        for target in (fpp - dv, fpp + dv):
            sel = (fk > target - 20) & (fk < target + 20)
            assert abs(fk[sel][np.argmax(k0[sel])] - target) < 6.0


@pytest.mark.slow
@pytest.mark.parametrize("speed_kmh", [200.0, 400.0])
def test_rotating_wheel_peaks_split_by_n_omega(speed_kmh):
    s = rc.paper_case("stiff", speed_kmh)
    sim, c = run(s, 30.0, seed=4)
    f, h1, _ = spectra.h1_estimate(-c[W0 + "contact_force"], c[W0 + "wheel_displacement"], sim.fs, 1 << 16)
    mag = np.abs(h1)
    omega = s.speed_mps / s.wheel.radius_m
    for mode, (lo, hi) in list(
        zip(s.wheel.modes, wheel.split_frequencies(s.wheel, s.speed_mps), strict=False)
    )[:4]:
        shift = mode.nodal_diameters * omega / (2 * np.pi)
        sel = (f > mode.frequency_hz - shift - 60) & (f < mode.frequency_hz + shift + 60)
        peaks, _ = find_peaks(mag[sel], prominence=0.05 * mag[sel].max())
        top = np.sort(f[sel][peaks[np.argsort(mag[sel][peaks])[-2:]]])
        assert np.allclose(top, [lo, hi], atol=1.0)


@pytest.mark.slow
def test_non_rotating_wheel_matches_the_stationary_receptance():
    s = rc.case("stiff-300").replace(rotation=False)
    sim, c = run(s, 30.0, seed=4)
    f, h1, _ = spectra.h1_estimate(-c[W0 + "contact_force"], c[W0 + "wheel_displacement"], sim.fs, 1 << 16)
    for mode in s.wheel.modes[:4]:
        sel = (f > mode.frequency_hz - 50) & (f < mode.frequency_hz + 50)
        i = np.argmax(np.abs(h1[sel]))
        assert abs(f[sel][i] - mode.frequency_hz) < 1.0
        ref = np.abs(wheel.receptance(s.wheel, f[sel], rigid_mass=True))
        # away from the sharp peak itself (resolution-limited), |H1| follows |alpha_w|
        ok = np.abs(f[sel] - mode.frequency_hz) > 10
        err = 20 * np.log10(np.abs(h1[sel][ok]) / ref[ok])
        assert np.abs(err).max() < 1.0


def test_loss_of_contact_clips_force_and_stays_stable():
    s = rc.case("stiff-300").replace(roughness_offset_db=15.0)  # TSI + 5 dB
    sim, c = run(s, 4.0, seed=5)
    force, delta = c[W0 + "contact_force"], c[W0 + "compression"]
    assert np.all(np.isfinite(c.data))
    assert sim.lost_contact_samples > 100
    assert force.min() == 0.0 and np.all(force >= 0.0)
    assert np.all(force[delta <= 0] == 0.0) and np.all(force[delta > 0] > 0)
    assert abs(force.mean() / s.preload_n - 1) < 0.02  # the wheel is still carried
    assert force.max() < 8 * s.preload_n  # impacts, no blow-up


@pytest.mark.slow
def test_results_do_not_depend_on_chunk_sizes_and_repeat_for_a_seed():
    s = rc.case("soft-200")

    def series(sizes, seed=7):
        sim = Simulator(s, seed=seed)
        return Chunk.concatenate([sim.advance(n).chunk for n in sizes]).data

    n = 60000
    a = series([n])
    odd = [1, 2, 3, 1021, 4093, 7, 333] * 5
    b = series(odd + [n - sum(odd)])
    c = series([1024] * (n // 1024) + [n % 1024])
    assert np.array_equal(a, b) and np.array_equal(a, c)  # bit for bit
    assert np.array_equal(a, series([n]))
    assert not np.allclose(a[0], series([n], seed=8)[0])


@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_static_equilibrium_after_the_ramp(name):
    s = rc.case(name)
    sim, c = run(s, 4.0, seed=6)
    assert abs(c[W0 + "contact_force"].mean() / s.preload_n - 1) < 1e-3
    delta0 = (s.preload_n / s.hertz_constant) ** (2 / 3)
    assert abs(c[W0 + "compression"].mean() / delta0 - 1) < 1e-3


@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_no_start_up_transient_after_the_ramp(name):
    """On a smooth rail the steady state is exactly periodic in the bay passage; right after
    the ramp the output already is (an abrupt start is not, which this test would catch)."""
    s = smooth(name)
    period = 125 * s.track.spacing_m / s.speed_mps * 25600  # 125 bays = 20928 samples
    assert abs(period - round(period)) < 1e-6
    n = int(round(period))

    def deviation(ramp_s):
        sim, c = run(s, 1.5 + ramp_s, skip_s=0.0, ramp_s=ramp_s, seed=1)
        i = int((ramp_s + 0.01) * sim.fs)
        j = i + int(0.05 * sim.fs)
        out = []
        for ch in ("contact_force", "wheel_acceleration"):
            x = c[W0 + ch]
            out.append(np.abs(x[i:j] - x[i + n : j + n]).max() / x[-n:].std())
        return out

    force, wheel_acc = deviation(0.5)
    assert force < 1e-3 and wheel_acc < 1e-2
    abrupt = deviation(0.0)
    assert abrupt[0] > 100 * force and abrupt[1] > 10 * wheel_acc


def test_unbounded_run_keeps_memory_bounded_and_does_not_drift():
    s = rc.case("soft-300")
    sim = Simulator(s, seed=9)
    sim.advance(int(0.6 * sim.fs))
    means = []
    tracemalloc.start()
    for k in range(60):
        c = sim.advance(12800).chunk
        means.append(c[W0 + "contact_force"].mean())
        if k == 10:
            base = tracemalloc.take_snapshot()
            shapes = (sim._eng.shape, sim._rail.ring.shape)
    grown = sum(st.size_diff for st in tracemalloc.take_snapshot().compare_to(base, "filename"))
    tracemalloc.stop()
    assert (sim._eng.shape, sim._rail.ring.shape) == shapes
    assert grown < 2e6  # bytes, after 25 s of simulation
    assert abs(np.mean(means[-20:]) / s.preload_n - 1) < 1e-3
    x = c[W0 + "contact_position"]
    idx = c.first_sample_index + np.arange(c.n_samples)
    assert np.allclose(x, s.speed_mps * idx / sim.fs, rtol=1e-13, atol=0)


@pytest.mark.slow
def test_speed_change_switches_table_without_a_gap():
    s = rc.case("stiff-300")
    sim = Simulator(s, seed=3)
    a = sim.advance(30000).chunk
    new = s.replace(speed_mps=250 / 3.6)
    sim.prepare(new)
    start = sim.set_scenario(new)
    b = sim.advance(30000).chunk
    assert b.first_sample_index == a.first_sample_index + a.n_samples
    assert a.first_sample_index + a.n_samples <= start < b.first_sample_index + 8
    dx = np.diff(np.concatenate([a[W0 + "contact_position"], b[W0 + "contact_position"]]))
    k = start - a.first_sample_index - 1
    assert np.allclose(dx[:k], s.speed_mps / sim.fs) and np.allclose(dx[k + 1 :], new.speed_mps / sim.fs)
    jump = np.abs(np.diff(np.concatenate([a[W0 + "contact_force"], b[W0 + "contact_force"]])))
    assert jump[k - 5 : k + 5].max() < 5 * np.percentile(jump, 99.9)
    assert abs(b[W0 + "contact_force"][10000:].mean() / s.preload_n - 1) < 2e-3
    assert sim.stats["table_builds"] == 2


def test_roughness_level_change_is_ramped_not_stepped():
    s = rc.case("soft-300")
    sim = Simulator(s, seed=3)
    sim.advance(30000)
    sim.set_scenario(s.replace(roughness_offset_db=0.0))
    r = sim.advance(20000).chunk[W0 + "roughness"]
    loud = r[-5000:].std()
    assert loud / np.std(
        Simulator(s, seed=3).advance(30000).chunk[W0 + "roughness"][-5000:]
    ) == pytest.approx(10**0.5, rel=0.15)
    assert np.abs(np.diff(r)).max() < 20 * np.abs(np.diff(r[-5000:])).mean()


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (
            {"fs_hz": 10000.0},
            r"fs_hz = 10000: too low for the band up to f_max_hz = 5000 Hz; must be >= 12500",
        ),
        ({"fs_hz": float("nan")}, r"fs_hz = nan: must be a finite number"),
        ({"ir_length_s": 0.01}, r"ir_length_s = 0.01: too short for this track .* must be >= 0\.0"),
        ({"seed": -1}, r"seed = -1: must be an integer in \[0, "),
        ({"contact_model": "spring"}, r"contact_model = 'spring': must be one of 'hertz', 'linear'"),
        ({"support": "floating"}, r"support = 'floating': must be one of"),
    ],
)
def test_bad_simulator_arguments_are_rejected_before_any_work(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Simulator(rc.case("stiff-300"), **kwargs)


def test_bad_scenarios_and_runtime_changes_are_rejected():
    with pytest.raises(ValueError, match=r"speed_mps = 0: must be > 0 m/s"):
        rc.case("stiff-300").replace(speed_mps=0.0)
    with pytest.raises(ValueError, match=r"speed_mps = inf: must be a finite number"):
        rc.case("stiff-300").replace(speed_mps=float("inf"))
    s = rc.case("stiff-300")
    sim = Simulator(s)
    with pytest.raises(ValueError, match=r"scenario wheel: cannot change at run time"):
        sim.set_scenario(s.replace(wheel=s.wheel.replace(mass_kg=500.0)))
    with pytest.raises(ValueError, match=r"n = 0: must be an integer in \[1, "):
        sim.advance(0)
    with pytest.raises(ValueError, match=r"fs_hz = 25600: too low for the wheel mode at 12000 Hz"):
        Simulator(s.replace(wheel=s.wheel.replace(modes=(wheel.WheelMode(12000.0, 2, 50.0),))))
