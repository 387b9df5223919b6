"""Train presets and their checks."""

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import train
from rollnoise_core.timedomain import Simulator
from rollnoise_core.wheel import Wheel


def test_presets_have_the_documented_layouts():
    assert train.preset("wheelset").offsets_m == (0.0,)
    assert train.preset("bogie").offsets_m == (0.0, 2.5)
    coach = train.preset("coach")
    assert coach.offsets_m == (0.0, 2.5, 19.0, 21.5) and coach.length_m == 26.4
    centres = (coach.offsets_m[0] + coach.offsets_m[1]) / 2, (coach.offsets_m[2] + coach.offsets_m[3]) / 2
    assert centres[1] - centres[0] == pytest.approx(19.0)
    short = train.preset("short-train")
    assert short.n_wheelsets == 8 and short.offsets_m[4] == pytest.approx(26.4)
    assert short.length_m == pytest.approx(52.8)


def test_whole_train_presets_have_the_documented_layouts_and_loads():
    """eight-car: 8 coaches buffer to buffer; freight-20: 20 wagons with 14.2 m bogie pivots,
    1.8 m bogies, at 22.5 t per axle (train.py)."""
    eight, coach = train.preset("eight-car"), train.preset("coach").offsets_m
    assert eight.n_wheelsets == 32 and eight.length_m == pytest.approx(8 * 26.4)
    for c in range(8):
        assert np.allclose(np.array(eight.offsets_m[4 * c : 4 * c + 4]) - 26.4 * c, coach, atol=1e-12)
    assert train.nominal_load_n("eight-car") is None
    freight = train.preset("freight-20")
    offs = np.array(freight.offsets_m).reshape(20, 4)
    assert freight.n_wheelsets == 80 and freight.length_m == pytest.approx(20 * 19.74)
    assert np.allclose(np.diff(offs[:, 0]), 19.74) and np.allclose(offs[:, 1] - offs[:, 0], 1.8)
    pivots = (offs[:, 2] + offs[:, 3]) / 2 - (offs[:, 0] + offs[:, 1]) / 2
    assert np.allclose(pivots, 14.2)
    load = 22.5e3 * 9.81 / 2
    assert all(w.preload_n == pytest.approx(load) for w in freight.wheelsets)
    assert train.preset("freight-20", preload_n=90e3).wheelsets[-1].preload_n == 90e3
    # the scenario's way in: the preset's own load is the reference wheel's too, unless given
    s = rc.case("stiff-300")
    assert s.with_train("freight-20").preload_n == pytest.approx(load)
    assert s.with_train("freight-20", 100e3).train.wheelsets[7].preload_n == 100e3
    assert s.replace(preload_n=70e3).with_train("eight-car").train.wheelsets[31].preload_n == 70e3


def test_each_wheelset_carries_its_own_wheel_and_load():
    heavy = Wheel(mass_kg=900.0)
    t = train.preset("bogie").with_wheel(heavy, preload_n=80e3)
    assert all(w.wheel.mass_kg == 900.0 and w.preload_n == 80e3 for w in t.wheelsets)


@pytest.mark.parametrize(
    "offsets,match",
    [((1.0,), "wheelsets\\[0\\] offset_m = 1"), ((0.0, 0.5), "wheelsets\\[1\\] offset_m = 0.5: must be >= ")],
)
def test_bad_layouts_are_refused_with_one_line(offsets, match):
    with pytest.raises(ValueError, match=match):
        train.Train(tuple(train.Wheelset(o) for o in offsets))


def test_unknown_preset_names_the_choices():
    with pytest.raises(ValueError, match="train = 'tram': must be one of 'wheelset', 'bogie', 'coach'"):
        train.preset("tram")


@pytest.mark.slow
@pytest.mark.parametrize(
    "speed_kmh, apart_m",
    [(120.0, 2.5), (120.0, 19.0), pytest.param(137.0, 2.5, marks=pytest.mark.validate)],
)
def test_train_output_does_not_depend_on_chunk_sizes(speed_kmh, apart_m):
    """A bogie at a speed where the trailing wheelset's delay (2.5 m / (v dt)) is a whole number of
    samples (120 km/h at 12.8 kHz: 960) and one where it is not (137 km/h), and two wheelsets
    19 m apart (a coach's bogies: the coupling's tail from a later split, fed from further
    back): chunks of 1024, of 1, 7, 333, 4093 and one of 12000 samples give the same output bit
    for bit (at 120 km/h the rounding of i0 - delay used to move the trailing wheelset's
    interpolation by a tap at some chunk starts: 4e-9 N in the leading wheelset's force)."""
    import dataclasses

    from rollnoise_core.train import Train, preset

    s = rc.case("stiff-300")
    pair = preset("bogie", wheel=s.wheel, preload_n=s.preload_n).wheelsets
    pair = (pair[0], dataclasses.replace(pair[1], offset_m=apart_m))
    s = s.replace(speed_mps=speed_kmh / 3.6, train=Train(pair, f"pair {apart_m:g} m"), coupling_reach_m="all")
    if apart_m > 10:  # the head to a later split, then poles
        far = Simulator(s, fs_hz=12800.0, seed=3).stats["rail"]["couplings"][f"{apart_m:g}"]
        assert far["states"] > 0 and far["head_lags"] > round(0.005 * 12800.0)

    def run(sizes, n=12000):
        sim = Simulator(s, fs_hz=12800.0, seed=3)
        out, k, i = [], 0, 0
        while i < n:
            m = min(sizes[k % len(sizes)], n - i)
            out.append(sim.advance(m).chunk.data)
            i, k = i + m, k + 1
        return np.concatenate(out, axis=1)

    ref = run([1024])
    assert np.array_equal(run([1, 7, 333, 4093]), ref)
    assert np.array_equal(run([12000]), ref)


def test_every_wheelset_rolls_the_leading_ones_rail_from_sample_0():
    """A coach at 120 km/h and 12.8 kHz (delays of 960, 7296 and 8256 samples): each trailing
    wheelset's roughness is the leading one's, delayed, wherever both are past the ramp, and
    before the leading one's profile reaches it, it rolls the rail behind the leading
    wheelset's start, as rough as the rest (it used to roll a smooth rail for offset / v,
    then a step onto the rough one)."""
    s = rc.case("stiff-300")
    s = s.replace(speed_mps=120 / 3.6, train=train.preset("coach", wheel=s.wheel, preload_n=s.preload_n))
    sim = Simulator(s, fs_hz=12800.0, seed=3, coupling=False)
    chunk = sim.advance(16000).chunk
    r = np.array([chunk[f"wheelset_{k}/roughness"] for k in range(4)])
    ramp = sim.ramp_n  # every wheelset ramps in from sample 0
    for k, delay in ((1, 960), (2, 7296), (3, 8256)):
        np.testing.assert_allclose(
            r[k, ramp + delay :], r[0, ramp : r.shape[1] - delay], rtol=1e-9, atol=1e-18
        )
        ratio = np.sqrt(np.mean(r[k, :delay] ** 2) / np.mean(r[0, :delay] ** 2))
        assert 0.5 < ratio < 2.0, (k, ratio)


def test_a_long_train_too_slow_for_its_rail_profile_is_refused_with_one_line():
    """freight-20 (391 m) at 1 km/h would keep 36 million samples of rail behind its leading
    wheelset: refused before any table is built, naming the speed that would do; at 5 km/h
    the profile is 7.2 million samples."""
    from rollnoise_core.contactinput import MAX_BEHIND, behind_samples
    from rollnoise_core.scenario import from_parameters

    slow = from_parameters("stiff-300", speed_kmh=1.0).with_train("freight-20")
    with pytest.raises(
        ValueError, match=r"^speed_mps = 0.277778: too slow for a 391.06 m train .* >= 0.298 m/s$"
    ):
        Simulator(slow)
    n = behind_samples(slow.replace(speed_mps=5 / 3.6), 25600.0)
    assert n < MAX_BEHIND and n == pytest.approx(391.06 * 25600 / (5 / 3.6), abs=50)


SMALL = {"fs_hz": 12800.0, "f_max_hz": 5000.0, "ir_length_s": 0.02}  # fast tables


def test_a_coupling_reach_leaves_out_the_far_pairs_and_counts_them():
    """Below the bogie's 2.5 m a coach runs uncoupled, bit for bit, with its 12 pairs counted as
    left out; at 2.5 m its 4 bogie pairs are kept and the nearest left-out separation (16.5 m)
    carries the largest estimate; a bogie at the default reach leaves none out; a reach
    below 1 m is refused with one line. (No coupling beyond 2.5 m is built: those take
    long fits.)"""
    s = rc.case("stiff-300").with_train("coach")

    def run(scenario=s, **kw):
        sim = Simulator(scenario, seed=2, ramp_s=0.05, **SMALL, **kw)
        return sim, sim.advance(2048).chunk.data

    sim_off, off = run(coupling=False)
    sim_near, near = run(coupling_reach_m=1.5)
    assert np.array_equal(near, off)
    assert sim_near.stats["rail"]["coupling_left_out"]["pairs"] == 12
    assert (
        sim_near.stats["rail"]["couplings"] == {}
        and sim_off.stats["rail"]["coupling_left_out"]["pairs"] == 12
    )
    bogies, _ = run(coupling_reach_m=2.5)
    lo = bogies.stats["rail"]["coupling_left_out"]
    assert lo["pairs"] == 8 and lo["at_separation_m"] == 16.5 and lo["largest_db"] < 0
    assert set(bogies.stats["rail"]["couplings"]) == {"2.5", "-2.5"}
    full, _ = run(rc.case("stiff-300").with_train("bogie"))
    assert full.stats["rail"]["coupling_left_out"] == {"pairs": 0}
    assert set(full.stats["rail"]["couplings"]) == {"2.5", "-2.5"}
    with pytest.raises(ValueError, match=r"^coupling_reach_m = 0.5: must be in \[1, 5000\] m"):
        Simulator(s, coupling_reach_m=0.5)


@pytest.mark.validate  # long: make validate (README, Validation)
def test_a_coach_at_the_default_coupling_reach_stays_within_0_3_db_on_stiff_pads():
    """A coach at 200 km/h on stiff pads at the default coupling reach (couplingreach.py: its
    bogies; the 16.5-21.5 m couplings left out) against every coupling, same roughness, 6 s:
    the contact force and the rail acceleration of every wheelset per 1/3-octave band,
    100 Hz - 5 kHz, within 0.3 dB (on soft pads the default keeps every pair of a coach:
    docs/engine.md §4.6 has what 10 m would leave there)."""
    from rollnoise_core import spectra
    from rollnoise_core.scenario import from_parameters

    s = from_parameters("stiff-300", speed_kmh=200.0).with_train("coach")
    centres = spectra.third_octave_centres(100.0, 5000.0)
    names = [f"wheelset_{k}/{q}" for k in range(4) for q in ("contact_force", "rail_acceleration")]
    levels = []
    for reach in ("all", None):
        sim = Simulator(s, seed=3, coupling_reach_m=reach)
        sim.advance(12800)
        c = sim.advance(6 * 25600).chunk
        kind = {n: "force" if n.endswith("force") else "acceleration" for n in names}
        levels.append(
            {
                n: spectra.band_levels(*spectra.welch(c[n] - c[n].mean(), 25600.0, 8192), centres, kind[n])
                for n in names
            }
        )
    assert sim.stats["rail"]["coupling_left_out"]["pairs"] == 8
    worst = max(float(np.max(np.abs(levels[1][n] - levels[0][n]))) for n in names)
    assert worst < 0.3
