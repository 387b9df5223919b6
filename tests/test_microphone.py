"""Virtual microphone (rollnoise_core.microphone): the rail table against a direct sum on the
periodic track, the line-source calibration against the 2-D closed form, Doppler, 1/r, the
wheel filter, the WAV file, one-line errors, and the pass-by level against the band
calculation fed with the same run's contact spectra."""

import numpy as np
import pytest
import soundfile
from scipy import special

from rollnoise_core import case, microphone, mictable, passby, runs, soundpower, spectra, track, train
from rollnoise_core.chunk import Chunk
from rollnoise_core.radiation import Radiators

RAD = Radiators()
C_AIR = RAD.sound_speed_mps


def _spec(**kw):
    base = dict(
        offset_m=10.2,
        n_bays=38,
        lateral_m=6.75,
        dz_rail_m=1.29,
        dz_sleeper_m=1.40,
        fs_hz=6400.0,
        n_lags=600,
        n_fft=750,
        window_m=10.0,
        taper_m=3.0,
        phases=32,
        points_per_bay=8,
        ground="reflecting",
        directivity="monopole",
        sleepers=True,
    )
    base.update(kw)
    return mictable.MicTableSpec(**base)


@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_table_rows_equal_direct_sum_over_the_periodic_track(name):
    """The Heckl synthesis (free rail under the loads minus the support reactions) against the
    direct sum of the loads times the periodic track's transfer receptances, row by row."""
    tr = case(name).track
    spec = _spec()
    f = np.array([125.0, 630.0, 1250.0, 2500.0])
    h = mictable.rows_spectrum(tr, spec, RAD, f)
    a = mictable._loads(tr, spec, RAD, f).reshape(-1, f.size)
    d, m = tr.spacing_m, spec.points_per_bay
    x = (np.arange(spec.n_bays)[:, None] * d + np.arange(m)[None, :] * d / m).ravel()
    pt = track.periodic_track(tr, f)
    worst = 0.0
    for r in (5, 19 * 32 + 7, 20 * 32 + 31, 37 * 32 + 16):
        n, i = divmod(r, spec.phases)
        y, _ = track.transfer_field(pt, f, i * d / spec.phases, x - n * d, tr.rail.mass_per_length)
        direct = np.sum(a * y, axis=0)
        worst = max(worst, float(np.max(np.abs(h[r] / direct - 1.0))))
    # measured 2.5e-3 (soft: at 1250 Hz, just below its pinned-pinned frequency of 1274 Hz,
    # the Floquet wave decays by only 0.971 per bay, and 38 bays do not hold all the reactions;
    # 1.2e-4 at the other frequencies), 2e-9 (stiff)
    assert worst < 5e-3


def test_line_source_gives_the_two_dimensional_field():
    """A long rail vibrating in phase with velocity v: the sum over the rail points equals
    the 2-D line monopole p = (rho w q' / 4) H0(kr), |q'| = |v| sqrt(4 c G_r / w), whose power
    per metre is rho c sigma P kappa <v^2> (times sqrt 2 over reflecting ground)."""
    tr = case("soft-300").track
    nb = 400
    spec = _spec(
        offset_m=0.5 * nb * tr.spacing_m, n_bays=nb, window_m=0.5 * nb * tr.spacing_m - 1.0, taper_m=30.0
    )
    spec = mictable.MicTableSpec(**{**spec.__dict__, "sleepers": False, "points_per_bay": 16})
    f = np.array([500.0, 1000.0, 2000.0])
    w = 2 * np.pi * f
    a = mictable._loads(tr, spec, RAD, f) / (1j * w)  # per unit velocity
    p = np.abs(a.reshape(-1, f.size).sum(axis=0))
    k, r = w / C_AIR, np.hypot(spec.lateral_m, spec.dz_rail_m)
    q = np.sqrt(4 * C_AIR * RAD.rail.power_per_length_factor(f, C_AIR) / w)
    expected = np.sqrt(2.0) * RAD.air_density_kgm3 * w * q / 4 * np.abs(special.hankel2(0, k * r))
    assert np.max(np.abs(20 * np.log10(p / expected))) < 0.01  # measured 2e-6 dB


def _moving(f0, v, r_perp, fs=12800.0, seconds=4.0, x0=-200.0):
    src = microphone._MovingSources(fs, r_perp, 0.0, C_AIR, "monopole")
    n = int(seconds * fs)
    t = np.arange(n) / fs
    s = np.sin(2 * np.pi * f0 * t)[None, :]
    x = (x0 + v * t)[None, :]
    out, done = [], 0
    for i in range(0, n, 1000):
        src.push(i, s[:, i : i + 1000], x[:, i : i + 1000])
        ready = src.ready()
        if ready > done:
            out.append(src.receive(done, ready))
            done = ready
    return np.concatenate(out), fs


def _frequency(sig, fs):
    """Frequency of a tone from its zero crossings (linear interpolation)."""
    z = np.flatnonzero((sig[:-1] < 0) & (sig[1:] >= 0))
    tz = z + sig[z] / (sig[z] - sig[z + 1])
    return (tz.size - 1) / ((tz[-1] - tz[0]) / fs)


def test_doppler_shift_of_a_moving_tone():
    """Received f0 / (1 - M cos theta): approaching and receding, far from the microphone."""
    f0, v = 1000.0, 400.0 / 3.6
    p, fs = _moving(f0, v, 7.0)
    t = np.arange(p.size) / fs
    for t0, t1, sign in ((0.8, 1.1, 1.0), (3.0, 3.3, -1.0)):
        sel = (t >= t0) & (t < t1)
        # emission position at the window centre: x_e with t = t_e + R(x_e)/c, x = -200 + v t_e
        tc = 0.5 * (t0 + t1)
        te = tc - np.hypot(-200 + v * tc, 7.0) / C_AIR
        for _ in range(20):
            te = tc - np.hypot(-200 + v * te, 7.0) / C_AIR
        xe = -200 + v * te
        cos_theta = -xe / np.hypot(xe, 7.0)
        expected = f0 / (1.0 - v / C_AIR * cos_theta)
        assert sign * (expected - f0) > 0.0
        assert abs(_frequency(p[sel], fs) / expected - 1.0) < 1e-4  # measured 2e-5, 6e-6


def test_pressure_falls_as_one_over_distance():
    """A standing source at 5 and 20 m: p R is the source signal (rms), exactly."""
    rms = []
    for r in (5.0, 20.0):
        p, _ = _moving(800.0, 0.0, r, seconds=1.0, x0=0.0)
        rms.append(np.sqrt(np.mean(p[-6000:] ** 2)) * r)
    assert rms[0] == pytest.approx(np.sqrt(0.5), rel=1e-4)  # measured 1.7e-5
    assert rms[1] == pytest.approx(np.sqrt(0.5), rel=1e-4)


def test_wheel_filter_has_the_band_models_power():
    """|S|^2 = 2 (rho c)^2 G_w / (4 pi) over reflecting ground, G_w the band model's wheel
    power per mean-square contact velocity (its band means): within 0.2 dB per band from 800 Hz
    on, within 1 dB at 400-630 Hz, where the model's family shares jump from band to band and
    an 80 ms filter smooths the steps (the wheel radiates 30-40 dB less there)."""
    s = case("stiff-300")
    fs = 12800.0
    h = microphone.wheel_filter(s, fs, RAD, "reflecting")
    n = 1 << 16
    f = np.arange(n // 2 + 1) * fs / n
    got = np.abs(np.fft.rfft(h, n)) ** 2
    c = spectra.third_octave_centres(400, 4000)
    bands = soundpower.velocity_bands_from_levels(c, np.zeros(c.size), np.zeros(c.size), s)
    power = soundpower.sound_power(bands, s)
    ref = spectra.REFERENCES["velocity"][0] ** 2
    want = 2 * RAD.rho_c * power.wheel_w / ref / (4 * np.pi)  # band means of the target
    lo, hi = spectra.band_edges(c)
    mean = np.array([got[(f >= a) & (f < b)].mean() for a, b in zip(lo, hi, strict=True)])
    err = np.abs(10 * np.log10(mean / want))
    assert np.max(err[c > 700]) < 0.2  # measured 0.11
    assert np.max(err) < 1.0  # measured 0.82


def test_wav_file_float_pascal_and_pcm16(tmp_path):
    fs = 12800.0
    t = np.arange(int(fs)) / fs
    p = 0.5 * np.sin(2 * np.pi * 440 * t)
    rate, clipped = microphone.write_wav(tmp_path / "a.wav", p, fs, 48000)
    data, sr = soundfile.read(tmp_path / "a.wav")
    assert (rate, sr, clipped) == (48000, 48000, 0)
    assert data.size == 48000
    assert np.sqrt(np.mean(data[4800:-4800] ** 2)) == pytest.approx(0.5 / np.sqrt(2), rel=3e-3)
    assert soundfile.info(tmp_path / "a.wav").subtype == "FLOAT"
    rate, clipped = microphone.write_wav(tmp_path / "b.wav", 2 * p, fs, None, full_scale_pa=0.8)
    info = soundfile.info(tmp_path / "b.wav")
    assert (rate, info.samplerate, info.subtype) == (12800, 12800, "PCM_16")
    assert clipped == int(np.sum(np.abs(2 * p) > 0.8))
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(distance_m=-1.0), r"microphone distance_m = -1: must be in \[0, 300\]"),
        (dict(distance_m=0.76, height_m=-0.1), r"inside the near rail"),
        (dict(distance_m=0.75, height_m=0.5), r"inside the near wheels"),
    ],
)
def test_bad_position_one_line(kw, match):
    with pytest.raises(ValueError, match=match) as exc:
        pos = microphone.MicrophonePosition(0.0, **kw)
        microphone.MicrophoneStage(case("stiff-300"), pos, 25600.0)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(fs_hz=2000.0), r"fs_hz = 2000: must be in \[4000, 102400\] Hz"),
        (dict(rails=3), r"rails = 3"),
        (dict(phases=36, points_per_bay=16), r"phases = 36: must be a multiple of points_per_bay = 16"),
    ],
)
def test_bad_stage_options_one_line(kw, match):
    with pytest.raises(ValueError, match=match) as exc:
        microphone.MicrophoneStage(case("stiff-300"), microphone.MicrophonePosition(0.0), **kw)
    assert "\n" not in str(exc.value)


def test_bad_wav_rate_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"rate_hz = 22050: must be one of 44100, 48000") as exc:
        microphone.write_wav(tmp_path / "a.wav", np.zeros(10), 12800.0, 22050)
    assert "\n" not in str(exc.value)


def _passby(name):
    """One wheelset passing (a 16 m 'train' around it: the window while it is within 8 m of the
    microphone's cross-section) at 12.8 kHz, bands to 2 kHz; the band calculation gets the
    contact spectra of the same two runs while the wheelset is inside that window."""
    s0 = case(name)
    length = 16.0
    one = train.Train((train.Wheelset(0.0, s0.wheel, s0.preload_n),), "one", length)
    kept = {}

    def observe(chunks):
        for r, ch in enumerate(chunks):
            inside = np.abs(ch["wheelset_0/contact_position"]) < 0.5 * length
            for q in ("rail", "wheel"):
                kept.setdefault((r, q), []).append(ch[f"wheelset_0/{q}_velocity"][inside])

    rec = runs.record_passby(
        s0.replace(train=one),
        microphone.MicrophonePosition(0.0),
        fs_hz=12800.0,
        f_max_hz=2500.0,
        window_m=12.0,
        taper_m=3.0,
        phases=32,
        points_per_bay=8,
        observe=observe,
    )
    c = spectra.third_octave_centres(200, 2000)
    p = rec.pressure
    mic = {
        k: microphone.band_levels(p[ch], p.fs_hz, c, rec.window_s, p.first_sample_index)[1]
        for k, ch in (("total", "pressure"), ("rail", "pressure_rail"), ("wheel", "pressure_wheel"))
    }
    psd = {"rail": [], "wheel": []}
    for (_, q), parts in kept.items():
        f, pxx = spectra.welch(np.concatenate(parts), 12800.0, 1024)
        psd[q].append(pxx)
    bands = soundpower.velocity_bands_from_psd(
        f[1:], np.mean(psd["rail"], axis=0)[1:], np.mean(psd["wheel"], axis=0)[1:], c, s0
    )
    lv = passby.passby(soundpower.sound_power(bands, s0), one, s0.speed_mps).LpAeq_Tp_dBA
    band = {
        "total": lv["total"],
        "wheel": lv["wheel"],
        "rail": 10 * np.log10(10 ** (lv["rail"] / 10) + 10 ** (lv["sleeper"] / 10)),
    }
    return mic, band


@pytest.mark.slow
@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_microphone_against_band_calculation(name):
    """Same runs, same train, same position. The wheels (point sources in both) agree within
    1 dB; the rail is a coherent line at the microphone and an incoherent one in the band
    calculation: a long coherent line gives 10 lg(2/pi) = -1.96 dB less (soft pads, long
    decay); for the stiff track, whose vibration stays near the wheel, the total agrees
    within 1 dB."""
    mic, band = _passby(name)
    assert abs(mic["wheel"] - band["wheel"]) < 1.0
    if name == "soft-300":
        assert abs(mic["rail"] - band["rail"] - 10 * np.log10(2 / np.pi)) < 1.0
        assert -2.5 < mic["total"] - band["total"] < 0.0
    else:
        assert abs(mic["total"] - band["total"]) < 1.0


def test_auralise_command_writes_wav_and_levels(tmp_path):
    """`rollnoise auralise`: a wheelset passing (12.8 kHz, stage at 6.4 kHz, near rail only, short
    window): a float WAV in Pa at 48 kHz with the recording's energy, and its levels."""
    from rollnoise_core.cli import main

    wav, js = tmp_path / "p.wav", tmp_path / "p.json"
    args = ["auralise", "--case", "stiff-300", "--train", "wheelset", "--fs", "12800", "--f-max", "2500"]
    args += ["--rails", "1"]
    assert main([*args, "--window", "8", "--wav", str(wav), "--json", str(js)]) == 0
    doc = __import__("json").loads(js.read_text())
    info = soundfile.info(wav)
    assert (info.samplerate, info.subtype, info.channels) == (48000, "FLOAT", 1)
    assert info.duration == pytest.approx(doc["seconds"], abs=1e-3)
    lv = doc["LAE_dBA"]  # a wheelset has no length: the exposure of the whole recording
    assert 10 * np.log10(10 ** (lv["rail"] / 10) + 10 ** (lv["wheel"] / 10)) == pytest.approx(
        lv["total"], abs=0.3
    )
    data, _ = soundfile.read(wav)  # float samples in Pa, resampled: the same energy
    assert np.sum(data**2) / 48000 == pytest.approx(doc["exposure_pa2s"], rel=0.01)
    assert doc["band_nominal_hz"][-1] == 2000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--distance", "-2"], "--distance = -2: must be in [0, 300] m"),
        (["--distance", "0.75", "--height", "-0.1"], "inside the near rail"),
        (["--wav-rate", "22050"], "--wav-rate = '22050': must be one of"),
        (["--fs", "1000"], "fs_hz = 1000: must be in [4000, 102400] Hz"),
        (["--wav", "x.mp3"], "--wav = 'x.mp3': must end in .wav"),
    ],
)
def test_auralise_bad_input_is_one_line_and_exit_2(args, message, capsys, tmp_path):
    from rollnoise_core.cli import main

    base = ["auralise", "--train", "wheelset", "--wav", str(tmp_path / "a.wav")]
    assert main([*base, *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "a.wav").exists()


def test_output_does_not_depend_on_the_chunking():
    """The same input pushed in chunks of 4096 and of 1000/37/3001... samples."""
    from rollnoise_core.chunk import Chunk

    s = case("stiff-300")
    fs, n = 12800.0, 12800
    rng = np.random.default_rng(1)
    t = np.arange(n) / fs
    data = np.array([65e3 + 2e3 * rng.standard_normal(n), 1e-3 * rng.standard_normal(n), -9.0 + 80.0 * t])
    names = ("wheelset_0/contact_force", "wheelset_0/wheel_velocity", "wheelset_0/contact_position")
    outs = []
    for sizes in ([4096], [1000, 37, 3001, 5, 2222]):
        stage = microphone.MicrophoneStage(
            s,
            microphone.MicrophonePosition(0.0),
            fs,
            rails=1,
            f_max_hz=2500.0,
            window_m=8.0,
            phases=32,
            points_per_bay=8,
        )
        parts, i, k = [], 0, 0
        while i < n:
            m = min(sizes[k % len(sizes)], n - i)
            parts.append(stage.push(Chunk(i, fs, names, ("N", "m/s", "m"), data[:, i : i + m])))
            i, k = i + m, k + 1
        outs.append(Chunk.concatenate([p for p in parts if p.n_samples]))
    a, b = outs
    m = min(a.n_samples, b.n_samples)
    assert a.first_sample_index == b.first_sample_index == 0 and m > 0.9 * n / 2
    assert np.max(np.abs(a.data[:, :m] - b.data[:, :m])) < 1e-9 * np.max(np.abs(a.data))


@pytest.mark.slow
def test_microphone_stream_rides_on_a_simulator_as_record_passby_runs_two():
    """MicrophoneStream(sim) builds the far rail's simulator (seed + 1, the same start) and gives
    the pressure of a stage fed by two simulators stepped by hand, bit for bit; a track change
    at run time is refused on one line, a speed change goes to both rails."""
    from rollnoise_core.timedomain import Simulator

    s = case("stiff-300")
    pos = microphone.MicrophonePosition(0.0)
    opts = {"f_max_hz": 2500.0, "window_m": 12.0, "taper_m": 3.0, "phases": 32, "points_per_bay": 8}
    x0 = microphone.start_position(s, pos, 12.0, 0.5)
    near = Simulator(s, fs_hz=12800.0, seed=4, x_start_m=x0)
    stream = runs.MicrophoneStream(near, pos, 2, **opts)
    assert stream.far.sim.seed == 5 and stream.far.sim.x_start == x0
    a, b = (
        Simulator(s, fs_hz=12800.0, seed=4, x_start_m=x0),
        Simulator(s, fs_hz=12800.0, seed=5, x_start_m=x0),
    )
    stage = microphone.MicrophoneStage(s, pos, 12800.0, rails=2, **opts)
    got, want = [], []
    for _ in range(12):
        got += stream.push(near.advance(1024).chunk)
        want += [c for c in [stage.push([a.advance(1024).chunk, b.advance(1024).chunk])] if c.n_samples]
    g, w = Chunk.concatenate(got), Chunk.concatenate(want)
    assert g.first_sample_index == w.first_sample_index and np.array_equal(g.data, w.data)
    assert np.sqrt(np.mean(g["pressure"] ** 2)) > 0
    with pytest.raises(ValueError, match="scenario track: cannot change at run time with a microphone") as e:
        stream.check(s.replace(track=case("soft-300").track))
    assert "\n" not in str(e.value)
    faster = s.replace(speed_mps=70.0)
    stream.set_scenario(faster)
    assert stream.far.sim.scenario.speed_mps == 70.0
