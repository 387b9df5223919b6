"""Fixed trackside sensors, wheel-load channel and axle box against independent references
(docs/engine.md §5)."""

import threading

import numpy as np
import pytest
from td_helpers import SMOOTH, W0

import rollnoise_core as rc
from rollnoise_core import decay, spectra, trackside, train
from rollnoise_core.chunk import Chunk
from rollnoise_core.damping import Damping
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import Measurement, TracksideSensor
from rollnoise_core.timedomain import Simulator


def _slow(name="soft-300", speed=5.0):
    """A smooth rail, viscous damping (its static limit is the nominal stiffness), slow wheel."""
    s = rc.case(name).replace(rail_roughness=SMOOTH, speed_mps=speed)
    return s.replace(track=s.track.replace(damping=Damping("viscous")))


def _streams(sim: Simulator, seconds: float, chunk: int = 16384) -> dict[str, Chunk]:
    got = {}
    for _ in range(int(np.ceil(seconds * sim.fs / chunk))):
        for k, c in sim.advance(chunk).streams.items():
            got.setdefault(k, []).append(c)
    return {k: Chunk.concatenate(v) for k, v in got.items()}


def _positions(sim, c: Chunk, wheelset=0):
    """Track position of a wheelset at each sample of a stage stream."""
    t = (c.first_sample_index + np.arange(c.n_samples)) / c.fs_hz
    return sim.x_start - sim.offsets[wheelset] + sim.scenario.speed_mps * t


@pytest.mark.slow
def test_static_influence_line_matches_an_independent_finite_element_rail():
    """A wheel at 5 m/s passing a sensor over a crib: the rail displacement there against the
    static influence line of an independent finite-element rail (decay.fe_transfer_receptances
    at 0.02 Hz, by reciprocity one solve), within 2 % of its peak over +-10 m; the wheel-load
    channel equals the load while the wheel is between the gauges (within 1.5 %) and is small
    elsewhere (statics: Q(x1) - Q(x2) is the load between the gauges)."""
    s = _slow()
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d  # on the FE grid
    gauges = (20 * d + 0.25 * d, 20 * d + 0.75 * d)
    s = s.replace(sensors=(TracksideSensor("crib", x_s, gauges),))
    sim = Simulator(s, seed=1)
    c = _streams(sim, (x_s + 11.0 - sim.x_start) / s.speed_mps)["trackside/crib"]
    x = _positions(sim, c)
    h = d / 16  # FE nodes
    n = int(np.ceil(10.0 / h))
    grid = x_s + np.arange(-n, n + 1) * h  # +-10 m
    fe = decay.fe_transfer_receptances(s.track, [0.02], x_s, grid, elements_per_bay=16, bays_each_side=60)
    line = 65e3 * fe[:, 0].real
    sim_line = np.interp(grid, x, c["rail_displacement"])
    assert np.abs(sim_line - line).max() < 0.02 * np.abs(line).max()
    load = c["wheel_load"]
    between = (x > gauges[0] + 0.02) & (x < gauges[1] - 0.02)
    outside = (np.abs(x - x_s) > 0.5) & (np.abs(x - x_s) < 10)
    # 0.9994-1.0011 and 0.03 % (1.007-1.013 and 0.27 % before the causal correction kept the statics)
    assert np.abs(load[between] / 65e3 - 1).max() < 0.003
    assert np.abs(load[outside]).max() < 0.001 * 65e3


@pytest.mark.parametrize("fs", [12800.0, 25600.0])
def test_shear_tables_keep_the_statics_of_a_crib(fs):
    """Summed over their lags, the shear tables of two gauges in a crib give the static
    difference Q(x1) - Q(x2) of a unit load: 1 between the gauges, 0 outside (the rail's
    equilibrium; track.transfer_field meets it to 1e-5 at 0.05 Hz), within 0.2 %. Up to 6 % of
    the static shear near a load lies at negative times of the band-limited response; the
    causal correction keeps it (greens.causal_correction, dc_exact): without that, 0.989-1.019
    of the load at 12.8 kHz."""
    s = from_parameters("stiff-300")
    d = s.track.spacing_m
    x1, x2 = 60 * d + 0.02, 61 * d - 0.02
    sums = []
    for xg in (x1, x2):
        spec = trackside.SensorTableSpec(round(xg % d, 9) % d, fs, int(round(0.04 * fs)), 15.0, "shear")
        arrays, _ = trackside.sensor_table(s.track, spec)
        sums.append((np.floor(xg / d) * d + arrays["rel"], arrays["rows"].sum(axis=1)))
    between = np.linspace(x1 + 0.03, x2 - 0.03, 15)
    outside = np.concatenate([np.linspace(x1 - 2.0, x1 - 0.1, 10), np.linspace(x2 + 0.1, x2 + 2.0, 10)])
    load = [np.interp(p, *sums[0]) - np.interp(p, *sums[1]) for p in (between, outside)]
    assert np.abs(load[0] - 1.0).max() < 0.002, load[0]
    assert np.abs(load[1]).max() < 0.002, load[1]


@pytest.mark.slow
def test_two_uncoupled_wheels_superpose_exactly():
    """A bogie without the rail coupling on a smooth rail: the sensor sees exactly (to
    rounding) the sum of what each wheel gives alone, the second one started 2.5 m behind."""
    s = _slow(speed=20.0).replace(sensors=(TracksideSensor("s", 30.3),))
    both = Simulator(s.replace(train=train.preset("bogie")), seed=4, coupling=False)
    c2 = _streams(both, 4.0)["trackside/s"]
    alone = [
        _streams(Simulator(s, seed=4, x_start_m=both.x_start - off), 4.0)["trackside/s"] for off in (0, 2.5)
    ]
    n = min(c2.n_samples, *(c.n_samples for c in alone))
    total = c2["rail_displacement"][:n]
    summed = alone[0]["rail_displacement"][:n] + alone[1]["rail_displacement"][:n]
    assert np.abs(total).max() > 1e-4  # both wheels passed
    assert np.abs(total - summed).max() < 1e-12 * np.abs(total).max()


@pytest.mark.parametrize("distance", [0.3, 2.0, 6.0])
def test_fixed_point_transfer_matches_the_periodic_track(distance):
    """A stationary contact at a midspan driven by roughness: H1 from its force to the rail
    displacement at a sensor ``distance`` away, band-averaged (|H1|^2), against the periodic
    track's transfer receptance, within 0.5 dB per 1/3-octave band from 100 Hz to 5 kHz."""
    from rollnoise_core import track

    s0 = rc.case("soft-300")
    d = s0.track.spacing_m
    x_c = d / 2
    s = s0.replace(kinematics="stationary", rotation=False, sensors=(TracksideSensor("s", x_c + distance),))
    sim = Simulator(s, seed=2, x_contact_m=x_c)
    sim.advance(int(1.0 * sim.fs))
    forces, got = [], []
    for _ in range(40):
        span = sim.advance(8192)
        forces.append(span.chunk)
        got.append(span.streams["trackside/s"])
    y = Chunk.concatenate(got)
    f_all = Chunk.concatenate(forces)[W0 + "contact_force"]
    dec = sim.trackside.decimation  # the force on the stage's grid, at the same instants
    j0 = -(-forces[0].first_sample_index // dec)  # first stage sample with an engine force
    force = f_all[dec * j0 - forces[0].first_sample_index :: dec]
    disp = y["rail_displacement"][j0 - y.first_sample_index :]
    n = min(force.size, disp.size)
    freq, h1, _ = spectra.h1_estimate(force[:n] - force[:n].mean(), disp[:n], y.fs_hz, 4096)
    centres = spectra.third_octave_centres(100, 5000)
    g = track.receptance(s.track, freq[1:], x_c, x_c + distance, "discrete")
    ratio = spectra.band_power(freq[1:], np.abs(h1[1:]) ** 2, centres) / spectra.band_power(
        freq[1:], np.abs(g) ** 2, centres
    )
    assert np.abs(10 * np.log10(ratio)).max() < 0.5, np.round(10 * np.log10(ratio), 2)


@pytest.mark.validate  # long: make validate (README, Validation)
@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_decay_rate_of_the_sensor_model_matches_an_independent_finite_element_rail(name):
    """The EN 15461 procedure on the trackside model's own transfer functions (the DFT of its
    table rows at the 29 positions of the standard, excitation at a midspan) against the same
    procedure on an independent finite-element rail: per 1/3-octave band 100 Hz - 4 kHz within
    1 dB as a level (10 lg of the ratio) and within 1 dB/m. The sensor tables run at half the
    engine rate (12.8 kHz) and hold to 0.4 of it: the 5 kHz band reaches past that."""
    tr = rc.case(name).track
    d = tr.spacing_m
    spec = trackside.SensorTableSpec(d / 2, 12800.0, int(0.06 * 12800), 40.0)
    arrays, _ = trackside.sensor_table(tr, spec)
    x = decay.en15461_positions_m(d)
    rows = np.rint((d / 2 + x - arrays["rel"][0]) / (d / spec.phases)).astype(int)
    assert np.allclose(arrays["rel"][rows], d / 2 + x)
    n_fft = 1 << 16
    f = np.fft.rfftfreq(n_fft, 1 / spec.fs_hz)[1:]
    y = np.fft.rfft(arrays["rows"][rows], n_fft, axis=1)[:, 1:] * (2j * np.pi * f)  # mobility
    centres = spectra.third_octave_centres(100, 4000)
    model = decay.en15461_decay(decay.band_mean_square(f, y, centres), x)
    fe = decay.decay_rate_en15461(tr, centres, "fe", points_per_band=8).decay_db_per_m
    assert np.all(np.abs(10 * np.log10(model / fe)) < 1.0), np.round(10 * np.log10(model / fe), 2)
    assert np.all(np.abs(model - fe) < 1.0)


@pytest.mark.validate  # long: make validate (README, Validation)
def test_bogie_coupling_changes_the_bands_and_stays_bounded():
    """A bogie on soft pads with and without the rail coupling, same roughness: the coupled
    force and rail levels differ from the uncoupled ones (by more than 0.3 dB in some band for
    soft pads, where the rail carries the waves from wheel to wheel: docs/engine.md §4.6 lists
    the differences), and one hour of the coupled run (at 12.8 kHz) stays bounded and
    stationary: the rms of the dynamic force in every 5-minute segment within 10 % of the
    first's, the force below 3 P0."""
    from td_helpers import band_levels, run

    s = rc.case("soft-300").replace(train=train.preset("bogie"))
    _, coupled = run(s, 8.0, seed=5)
    _, alone = run(s, 8.0, seed=5, coupling=False)
    diff = max(
        np.abs(band_levels(coupled, 25600.0, p)[ch] - band_levels(alone, 25600.0, p)[ch]).max()
        for p in ("wheelset_0/", "wheelset_1/")
        for ch in ("contact_force", "rail_acceleration")
    )
    assert diff > 0.3
    # one hour at 12.8 kHz in 5-minute segments: bounded and stationary
    sim = Simulator(s, seed=6, fs_hz=12800.0)
    sim.advance(int(sim.fs))
    per_segment = int(300 * sim.fs) // 65536
    stats = []
    for _ in range(12):
        peak, sq, n = 0.0, np.zeros(2), 0
        for _ in range(per_segment):
            c = sim.advance(65536).chunk
            f = np.array([c[f"wheelset_{k}/contact_force"] for k in range(2)])
            assert np.isfinite(f).all()
            peak = max(peak, float(f.max()))
            sq += np.sum((f - 65e3) ** 2, axis=1)
            n += f.shape[1]
        stats.append((peak, np.sqrt(sq / n)))
    assert max(p for p, _ in stats) < 3 * 65e3
    rms = np.array([r for _, r in stats])
    assert np.all(np.abs(rms / rms[0] - 1) < 0.1), rms


def test_axle_box_acceleration_is_the_rigid_mass_response():
    """At v -> 0 (stationary contact), the axle-box acceleration per unit contact force is
    -1/M (the unsprung mass pushed up by the force, positive downward) within 0.5 dB per band
    from 20 Hz to 5 kHz, also through a measurement chain at 12.8 kHz (which must keep the
    instants)."""
    s = rc.case("stiff-300").replace(
        kinematics="stationary",
        measurements=(Measurement("ab", "wheelset_0/axlebox_acceleration", fs_hz=12800.0),),
    )
    sim = Simulator(s, seed=7)
    sim.advance(int(0.6 * sim.fs))
    chunks, measured = [], []
    for _ in range(30):
        span = sim.advance(8192)
        chunks.append(span.chunk)
        measured.append(span.streams["measured/ab"])
    c = Chunk.concatenate(chunks)
    m = Chunk.concatenate(measured)
    mass = s.wheel.mass_kg
    force = c[W0 + "contact_force"] - c[W0 + "contact_force"].mean()
    centres = spectra.third_octave_centres(20, 5000)
    j0 = -(-c.first_sample_index // 2)  # first measured sample with an engine force
    for fs, x, y in (
        (sim.fs, force, c[W0 + "axlebox_acceleration"]),
        (12800.0, force[2 * j0 - c.first_sample_index :: 2], m["ab"][j0 - m.first_sample_index :]),
    ):
        n = min(x.size, y.size)
        f, h1, _ = spectra.h1_estimate(x[:n], y[:n], fs, 8192)
        bands = centres[centres < 0.4 * fs]
        ratio = spectra.band_power(f[1:], np.abs(h1[1:] * mass) ** 2, bands) / spectra.band_power(
            f[1:], np.ones(f.size - 1), bands
        )
        assert np.abs(10 * np.log10(ratio)).max() < 0.5, np.round(10 * np.log10(ratio), 2)
        assert np.median(np.real(h1[1:]) * mass) < -0.9  # in phase with -F/M


# ----------------------------------------------------------------------------------------
# The pole form of the moving-to-fixed transfer against the full table

PASSING = (
    TracksideSensor("midspan", 30.2475),
    TracksideSensor("sleeper", 31.61),
    TracksideSensor("wild", 33.0, (32.8, 33.1)),
)
KIND = {"rail_displacement": "displacement", "rail_velocity": "velocity", "rail_acceleration": "acceleration"}


def _stage(s, ref: trackside.TracksideStage, form: str) -> trackside.TracksideStage:
    """A stage of ``form`` with the parameters of the simulator's stage ``ref``."""
    p0 = np.array([w.preload_n for w in s.wheelsets])
    n_lags = ref.n_lags
    return trackside.TracksideStage(
        s.track, s.sensors, ref.fs * ref.decimation, ref.decimation,
        n_lags / ref.fs, ref.reach, p0, form=form,
    )  # fmt: skip


def _both_forms(case: str, sensors, seed=3):
    """A coach at 200 km/h past ``sensors``, the rows of one engine run fed to a table-form
    and a pole-form stage: ({sensor: (table Chunk, poles Chunk)}, preload, poles stage)."""
    s = from_parameters(case, speed_kmh=200.0)
    s = s.replace(train=train.preset("coach", s.wheel), sensors=sensors)
    sim = Simulator(s, fs_hz=25600.0, seed=seed)
    stages = {f: _stage(s, sim.trackside, f) for f in trackside.FORMS}
    got = {f: {} for f in stages}
    inner = sim.trackside.push

    def push(index, force, position):  # the engine's rows to both forms
        for f, st in stages.items():
            for name, c in st.push(index, force, position).items():
                if c.n_samples:  # as OutputStages keeps them
                    got[f].setdefault(name, []).append(c)
        return inner(index, force, position)

    sim.trackside.push = push
    last = max(x.x_m for x in sensors) + sim.sensor_reach + float(np.max(sim.offsets))
    n = int((last - sim.x_start) / s.speed_mps * sim.fs)
    for _ in range(-(-n // 16384)):
        sim.advance(16384)
    out = {x.name: tuple(Chunk.concatenate(got[f][x.name]) for f in ("table", "poles")) for x in sensors}
    return out, s.preload_n, stages["poles"]


def _check_against_table(case: str, sensors):
    """Per 1/3-octave band 100 Hz - 5 kHz within 0.3 dB of the table form for the rail
    channels, the wheel load within 0.5 % of the static load at every instant."""
    streams, p0, st = _both_forms(case, sensors)
    centres = spectra.third_octave_centres(100, 5000)
    worst = {}
    for name, (ref, got) in streams.items():
        assert ref.first_sample_index == got.first_sample_index and ref.n_samples == got.n_samples
        for q in ref.names:
            a, b = ref[q], got[q]
            if q in KIND:
                la, lb = (
                    spectra.band_levels(*spectra.welch(x - x.mean(), ref.fs_hz, 4096), centres, KIND[q])
                    for x in (a, b)
                )
                worst[f"{name}/{q}"] = float(np.abs(lb - la).max())
            elif q == "wheel_load":
                assert np.abs(a).max() > 0.9 * p0  # the wheels passed the crib
                worst[f"{name}/{q} / P0"] = float(np.abs(b - a).max() / p0)
    bands = {k: v for k, v in worst.items() if not k.endswith("P0")}
    loads = {k: v for k, v in worst.items() if k.endswith("P0")}
    assert max(bands.values()) < 0.3, worst
    assert not loads or max(loads.values()) < 0.005, worst
    return st


@pytest.mark.slow
def test_pole_form_matches_the_table_for_a_coach_over_stiff_pads():
    """The sleeper and the WILD crib over stiff pads, the harder track (its stop band at
    400-630 Hz), against the full table (_check_against_table)."""
    _check_against_table("stiff-300", PASSING[1:])


@pytest.mark.validate  # long: make validate (README, Validation)
@pytest.mark.parametrize("case", ["stiff-300", "soft-300"])
def test_pole_form_matches_the_table_for_a_coach(case):
    """Midspan, sleeper and WILD crib, stiff and soft pads (_check_against_table)."""
    _check_against_table(case, PASSING)


def _stage_alone(form: str, sensors=PASSING[2:], threads=1):
    s = from_parameters("stiff-300", speed_kmh=200.0)
    p0 = np.full(4, 65e3)
    st = trackside.TracksideStage(s.track, sensors, 25600.0, 2, 0.06, 30.0, p0, form=form, threads=threads)
    return st, p0


def _drive(st, p0, chunks, n=24000, seed=0, sensor="wild"):
    """Forces (preload + noise) and positions of 4 wheels at 200 km/h past the crib, pushed in
    chunks of the given sizes (cycled); the Chunks of ``sensor`` concatenated (None: a dict of
    every sensor's)."""
    rng = np.random.default_rng(seed)
    force = p0[:, None] + 2e3 * rng.standard_normal((4, n))
    x = 33.0 - 31.0 + 200 / 3.6 / 25600.0 * np.arange(n)
    pos = x[None, :] - np.array([0.0, 2.5, 17.5, 20.0])[:, None]
    got, i, k = [], 0, 0
    while i < n:
        m = min(chunks[k % len(chunks)], n - i)
        got.append(st.push(i, force[:, i : i + m], pos[:, i : i + m]))
        i, k = i + m, k + 1
    every = {
        name: Chunk.concatenate([g[name] for g in got if name in g and g[name].n_samples])
        for name in {name for g in got for name in g}
    }
    return every if sensor is None else every[sensor]


@pytest.mark.kernels  # make test also runs it bounds-checked
def test_pole_form_gives_the_same_bits_whatever_the_chunking():
    """Both forms (and the stage's filters) pushed in one chunk and in chunks of 1, 37, 4096,
    5, 1000 samples, each stage built anew (from the cached fit): the same samples, bit for
    bit; the forms agree to a fraction of the wheel load."""
    out = {}
    for form in trackside.FORMS:
        whole = _drive(_stage_alone(form)[0], np.full(4, 65e3), [24000])
        cut = _drive(_stage_alone(form)[0], np.full(4, 65e3), [1, 37, 4096, 5, 1000])
        assert (whole.first_sample_index, whole.n_samples) == (cut.first_sample_index, cut.n_samples)
        assert np.abs(whole["wheel_load"]).max() > 4e4  # the wheels were on the crib
        assert np.array_equal(whole.data, cut.data), form
        out[form] = whole["wheel_load"]
    assert np.abs(out["poles"] - out["table"]).max() < 0.005 * 65e3


def test_threads_give_the_same_bits():
    """The five points of a midspan, a sleeper and a WILD crib on 1, 2 and 3 threads, pushed in
    uneven chunks: the same samples bit for bit; a thread count below 1 is refused."""
    runs = []
    for n in (1, 2, 3):
        st, p0 = _stage_alone("poles", PASSING, n)
        runs.append(_drive(st, p0, [1000, 37, 4096], sensor=None))
        if n == 3:  # the batches ran on the pool's two threads
            assert len({t.name for t in threading.enumerate() if t.name.startswith("rollnoise-sensors")}) >= 2
    assert np.abs(runs[0]["wild"]["wheel_load"]).max() > 4e4
    for other in runs[1:]:
        for name, c in runs[0].items():
            assert other[name].names == c.names and np.array_equal(other[name].data, c.data), name
    with pytest.raises(ValueError, match=r"^threads = 0: must be an integer in \[1, 64\]$"):
        _stage_alone("poles", PASSING, 0)


def test_points_of_one_table_share_a_call_without_changing_a_bit():
    """Four WILD cribs whole bays apart (three tables of four points each) in one stage, on 1
    and on 3 threads (a table split across them), against each crib in a stage of its own:
    the same samples, bit for bit, for every crib."""
    d = from_parameters("stiff-300").track.spacing_m
    cribs = tuple(TracksideSensor(f"c{m}", 33.0 + m * d, (32.8 + m * d, 33.1 + m * d)) for m in range(4))
    together = [_drive(_stage_alone("poles", cribs, n)[0], np.full(4, 65e3), [1000, 37, 4096], sensor=None)
                for n in (1, 3)]  # fmt: skip
    for c in cribs:
        alone = _drive(_stage_alone("poles", (c,))[0], np.full(4, 65e3), [24000], sensor=c.name)
        assert np.abs(alone["wheel_load"]).max() > 4e4
        for run in together:
            assert np.array_equal(run[c.name].data, alone.data), c.name


def test_pole_kernel_is_its_model_up_to_the_latest_onsets():
    """One wheel crossing the whole table of a crib's point (stiff pads, 15 m, 12.8 kHz) with
    random forces: the pole kernel against its model evaluated directly (each sample's force
    times the blend of its two rows, each row its head from its onset and its pole tail, added
    at their lags), within 1e-9 of the largest value. The far rows start latest, so their pole
    inputs are written furthest ahead of the current sample: the rings sized from the onsets
    must hold them."""
    tr = from_parameters("stiff-300").track
    d = tr.spacing_m
    spec = trackside.SensorTableSpec(round(33.0 % d, 9) % d, 12800.0, 768, 15.0)
    fit = trackside.sensor_poles(tr, spec)[0]
    weight = trackside.sensor_taper(fit["rel"], spec)
    rel0, step, bay = float(fit["rel"][0]), d / spec.phases, int(np.floor(33.0 / d))
    unit = trackside._PoleTable(fit, weight, rel0, step, spec.phases, [bay], [0])
    n_rows, n_lags, hl = fit["head"].shape[0], 768, trackside.POLE_HEAD
    n_s = fit["lam"].size // 2
    lam = fit["lam"][:n_s] + 1j * fit["lam"][n_s:]
    res = np.asarray(fit["res"] * weight[:, None], np.float32).astype(float)
    head = np.asarray(fit["head"] * weight[:, None], np.float32).astype(float)
    long = 4 * n_lags  # the kernel's tails do not end at n_lags; by 4 n_lags they have decayed
    powers = lam ** np.arange(long)[:, None]
    model = np.zeros((n_rows + 1, long))
    for r, b in enumerate(fit["base"]):
        model[r, b : b + hl] = head[r]
        model[r, b + hl :] = (powers[: long - b - hl] @ (res[r, :n_s] + 1j * res[r, n_s:])).real
    assert fit["base"].max() > 8 * trackside.POLE_ONSET_STEP  # the far rows start late
    n = 8192
    x0 = rel0 + bay * d
    pos = (x0 - 0.3 + 200 / 3.6 / spec.fs_hz * np.arange(n))[None, :]
    force = 65e3 + 2e3 * np.random.default_rng(3).standard_normal((1, n))
    got = unit.run_all(force, pos)[0]
    r = (pos[0] - x0) / step
    b = np.floor(r).astype(int)
    on = ((b >= 0) & (b < n_rows - 1)).reshape(-1, 4).all(axis=1).repeat(4)  # whole groups only
    want = np.zeros(n + long)
    for k in np.flatnonzero(on):
        w = r[k] - b[k]
        want[k : k + long] += force[0, k] * ((1 - w) * model[b[k]] + w * model[b[k] + 1])
    assert on.sum() > 4000 and np.abs(want[:n]).max() > 0
    assert np.abs(got - want[:n]).max() <= 1e-9 * np.abs(want[:n]).max()


def test_pole_form_reports_its_fit_error():
    """fit_error per sensor, one value per point: the largest |model - table| relative to the
    table's largest value, recomputed here from the fitted arrays; the table form has none."""
    st, _ = _stage_alone("poles")
    assert _stage_alone("table")[0].fit_error == {}
    errors = st.fit_error["wild"]
    assert len(errors) == 3 and all(0 < e < 2e-3 for e in errors)
    s = from_parameters("stiff-300", speed_kmh=200.0)
    d = s.track.spacing_m
    spec = trackside.SensorTableSpec(round(33.0 % d, 9) % d, 12800.0, 768, 30.0)
    rows = trackside.sensor_table(s.track, spec)[0]["rows"]
    fit = trackside.sensor_poles(s.track, spec)[0]
    n_s = fit["lam"].size // 2
    lam = fit["lam"][:n_s] + 1j * fit["lam"][n_s:]
    res = fit["res"][:, :n_s].astype(float) + 1j * fit["res"][:, n_s:]
    model = np.zeros_like(rows)
    h = trackside.POLE_HEAD
    powers = lam ** np.arange(rows.shape[1])[:, None]  # lam_p^j, (n_lags, n_poles)
    for r in range(0, rows.shape[0]):
        b = int(fit["base"][r])
        model[r, b : b + h] = fit["head"][r]
        model[r, b + h :] = (powers[: rows.shape[1] - b - h] @ res[r]).real
    assert np.isclose(np.abs(model - rows).max() / np.abs(rows).max(), errors[0], rtol=1e-6)
    assert np.all(np.abs(lam) < 1)


def test_the_sensor_form_is_chosen_on_the_simulator():
    s = from_parameters("stiff-300").replace(sensors=(TracksideSensor("midspan", 30.2475),))
    assert Simulator(s, sensor_form="table").trackside.form == "table"
    assert Simulator(s).trackside.form == trackside.DEFAULT_FORM == "poles"
    with pytest.raises(ValueError, match=r"sensor_form = 'fast': must be one of 'poles', 'table'"):
        Simulator(s, sensor_form="fast")


def test_shared_onsets_are_the_largest_monotone_steps_below_the_onsets():
    """trackside.shared_onsets: not above the raw onsets, multiples of the step, not decreasing
    away from the smallest on either side, and none could be raised by a step without breaking
    one of these."""
    rng = np.random.default_rng(7)
    dist = np.abs(np.arange(-300, 301))
    raw = (dist * 0.6 + rng.integers(0, 12, dist.size) + 5).astype(np.int64)  # a noisy V
    out = trackside.shared_onsets(raw, 8)
    c = int(np.argmin(out))
    assert np.all(out <= raw) and np.all(out % 8 == 0)
    assert np.all(np.diff(out[: c + 1]) <= 0) and np.all(np.diff(out[c:]) >= 0)
    assert np.count_nonzero(np.diff(out)) < 0.2 * np.count_nonzero(np.diff(raw))  # shared runs

    def valid(x):
        k = int(np.argmin(x))
        ok = np.all(x <= raw) and np.all(np.diff(x[: k + 1]) <= 0) and np.all(np.diff(x[k:]) >= 0)
        return ok and np.all(x % 8 == 0)

    for i in rng.choice(out.size, 60, replace=False):
        up = out.copy()
        up[i] += 8
        assert not valid(up), i
