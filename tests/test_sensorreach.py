"""The trackside sensors' default reach: where the track's response has decayed to a stated
share, and what the tapered truncation there costs against a long reach (docs/engine.md §5.1)."""

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import sensorreach, spectra, trackside
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

LONG_REACH_M = 45.0  # the stiff track's rows at 42 m: below 1e-4 of their largest


def test_the_default_reach_is_where_the_response_falls_to_the_level():
    """The smallest reach whose untapered part keeps every response above the level; waves
    travel farther along a rail on soft pads than on stiff ones."""
    reach = {}
    for name in ("stiff-300", "soft-300"):
        tr = rc.case(name).track
        reach[name] = sensorreach.default_reach(tr)
        distance, level = sensorreach.decay(tr)
        inner = reach[name] - trackside.REACH_TAPER_M
        assert level[distance >= inner].max() <= sensorreach.REACH_LEVEL
        assert level[distance >= inner - 1.0].max() > sensorreach.REACH_LEVEL  # 1 m less: above it
    assert 5.0 < reach["stiff-300"] < 0.5 * reach["soft-300"], reach


def test_bad_sensor_reach_is_refused_with_one_line():
    s = rc.case("stiff-300").replace(sensors=(TracksideSensor("s", 30.0),))
    with pytest.raises(ValueError, match=r"^sensor_reach_m = 1: must be in \[2, 200\] m$"):
        Simulator(s, sensor_reach_m=1.0)


def _passage(s, reach, x_start, n):
    sim = Simulator(s, seed=3, sensor_reach_m=reach, x_start_m=x_start, sensor_form="table")
    parts = [sp.streams for sp in sim.spans(n, 8192)]
    return sim, {k: np.concatenate([p[k].data for p in parts if k in p], axis=1) for k in parts[0]}


@pytest.mark.slow
def test_the_default_reach_gives_what_a_long_reach_gives():
    """One wheelset at 200 km/h over stiff pads past a rail accelerometer and a WILD crib: the
    tables tapered to the default reach (15 m) against tables to 45 m, same start and
    roughness: every channel within 0.3 dB per 1/3-octave band from 100 Hz to 5 kHz, the wheel
    load within 0.5 % of the static load at every instant. Cut off at 15 m without the taper
    the rail displacement was 2.6 dB off (the preload stepping into the reach)."""
    s = rc.case("stiff-300").replace(
        speed_mps=200 / 3.6,
        sensors=(
            TracksideSensor("acc", 30.2475),
            TracksideSensor("crib", 32.9725, shear_gauges_m=(32.72, 33.225)),
        ),
    )
    long_sim = Simulator(s, seed=3, sensor_reach_m=LONG_REACH_M, sensor_form="table")
    n = int((33.3 + LONG_REACH_M - long_sim.x_start) / s.speed_mps * long_sim.fs) // 8192 * 8192
    _, ref = _passage(s, LONG_REACH_M, long_sim.x_start, n)
    sim, got = _passage(s, None, long_sim.x_start, n)
    assert sim.sensor_reach < 0.5 * LONG_REACH_M
    centres = spectra.third_octave_centres(100.0, 5000.0)
    fs = sim.trackside.fs
    for sn in s.sensors:
        key = f"trackside/{sn.name}"
        for i, (name, _) in enumerate(sn.channels):
            kind = "force" if name in ("shear_force_1", "shear_force_2", "wheel_load") else "acceleration"
            a, b = (
                spectra.band_levels(*spectra.welch(x[i] - x[i].mean(), fs, 4096), centres, kind)
                for x in (got[key], ref[key])
            )
            assert np.abs(a - b).max() < 0.3, (key, name, np.round(a - b, 2))
    load = got["trackside/crib"][5] - ref["trackside/crib"][5]
    assert np.abs(load).max() < 0.005 * s.preload_n
