"""Stepping only the wheels the trackside sensors see (Simulator(wheels="seen"), seenwheels.py):
the same sensor channels as stepping every wheel, rest outside the windows, chunk invariance,
determinism across processes, and the refusals."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from rollnoise_core import spectra, train
from rollnoise_core.scenario import from_parameters
from rollnoise_core.seenwheels import RAMP_S, coupling_groups, site_points
from rollnoise_core.sensors import Measurement, TracksideSensor
from rollnoise_core.timedomain import Simulator

SENSORS = (TracksideSensor("midspan", 30.2475), TracksideSensor("wild", 33.0, (32.8, 33.1)))


def coach(**changes):
    s = from_parameters("stiff-300", speed_kmh=200.0)
    return s.replace(train=train.preset("coach", s.wheel), sensors=SENSORS, **changes)


def passage(s, chunk=2048, **kw):
    """Every stream of a run until the last wheelset has left the sensors' reach."""
    sim = Simulator(s, seed=4, **kw)
    last = s.wheelsets[-1].offset_m
    end = 33.1 + sim.sensor_reach + 2.0  # the rear wheelset's position at the end [m]
    n = int(np.ceil((end + last - sim.x_start) / s.speed_mps * sim.fs))
    out: dict[str, list] = {}
    for span in sim.spans(n, chunk):
        out.setdefault("wheelsets", []).append(span.chunk.data)
        for name, c in span.streams.items():
            out.setdefault(name, []).append(c.data)
    return sim, {k: np.concatenate(v, axis=1) for k, v in out.items()}


def test_coupling_groups_join_pairs_transitively():
    assert coupling_groups(5, [(0, 1), (1, 0), (3, 4)]) == [(0, 1), (2,), (3, 4)]
    assert coupling_groups(3, [(0, 1), (1, 2)]) == [(0, 1, 2)]
    assert coupling_groups(2, []) == [(0,), (1,)]


def test_seen_wheels_give_the_sensor_channels_of_the_full_computation():
    """A coach past a rail accelerometer and a WILD crib: stepping each bogie only while the
    sensors see it (with the coupling within the bogies) against every wheel at every sample
    with every coupling: each channel within 0.3 dB per 1/3-octave band from 100 Hz to 5 kHz
    over the passage, and the wheel load within 0.5 % of the static load at every instant."""
    ref_sim, ref = passage(coach(coupling_reach_m="all"))
    sim, fast = passage(coach(coupling_reach_m=3.0, wheels="seen"), x_start_m=ref_sim.x_start)
    assert sim.stats["wheels"]["groups"] == 2 and sim.stats["wheels"]["stepped_share"] < 0.9
    assert ref_sim.stats["wheels"]["stepped_share"] == 1.0
    fs = sim.trackside.fs
    centres = spectra.third_octave_centres(100.0, 5000.0)
    for name, row in (("trackside/midspan", 2), ("trackside/wild", 2), ("trackside/wild", 5)):
        a, b = ref[name][row], fast[name][row]
        assert a.shape == b.shape and np.std(a) > 0
        kind = "force" if row == 5 else "acceleration"
        levels = [spectra.band_levels(*spectra.welch(x - x.mean(), fs, 4096), centres, kind) for x in (a, b)]
        assert np.max(np.abs(levels[1] - levels[0])) < 0.3, name
    load = fast["trackside/wild"][5]
    assert np.max(np.abs(load - ref["trackside/wild"][5])) < 0.005 * sim.scenario.preload_n
    assert load.max() > 0.8 * sim.scenario.preload_n  # the wheels did pass the crib


def test_unseen_wheels_rest_in_their_static_equilibrium():
    """Before its window opens (and after it closes) a bogie holds the static state: its force
    is the preload, its displacements those of sample 0, its motion zero; inside, it moves."""
    s = coach(coupling_reach_m=3.0, wheels="seen")
    sim, out = passage(s, sensor_reach_m=5.0)
    rows = out["wheelsets"].reshape(len(s.wheelsets), -1, out["wheelsets"].shape[1])
    names = [n.split("/")[1] for n in sim.names[: rows.shape[1]]]
    force, vel = rows[:, names.index("contact_force")], rows[:, names.index("rail_velocity")]
    still = force[3] == s.preload_n
    assert still[:100].all() and still[-100:].all() and not still.all()  # rest, stepped, rest
    assert np.all(vel[3][:100] == 0.0) and np.all(vel[3][-100:] == 0.0)
    assert np.std(force[3][~still]) > 100.0  # roughness and sleepers once stepped
    disp = rows[3, names.index("rail_displacement")]
    assert disp[0] == disp[-1]  # the same static state before and after
    share = sim.stats["wheels"]["stepped_share"]
    assert 0.1 < share < 0.9


def test_a_group_enters_the_reach_warmed_up():
    """A coupling group switched on by ``wheels = 'seen'`` ramps in over seenwheels.RAMP_S
    (0.2 s), not the run's 0.5 s: once a wheelset is within the sensors' reach its contact
    force is that of the same wheelset stepped from sample 0 after the 0.5 s ramp (same start,
    couplings and roughness) within 0.1 % of the static load (measured 0.013 %; a 0.02 s ramp
    leaves 0.22 %)."""
    s = coach(coupling_reach_m=3.0)
    ref_sim, ref = passage(s)
    sim, fast = passage(s.replace(wheels="seen"), x_start_m=ref_sim.x_start)
    assert sim.ramp_n == round(RAMP_S * sim.fs) < ref_sim.ramp_n
    t = np.arange(ref["wheelsets"].shape[1]) / sim.fs
    reach = (min(site_points(s)) - sim.sensor_reach, max(site_points(s)) + sim.sensor_reach)
    for k, w in enumerate(s.wheelsets):
        x = sim.x_start - w.offset_m + s.speed_mps * t
        inside = (x >= reach[0]) & (x <= reach[1])
        row = sim.names.index(f"wheelset_{k}/contact_force")
        a, b = ref["wheelsets"][row, inside], fast["wheelsets"][row, inside]
        assert np.std(a) > 100.0 and np.max(np.abs(b - a)) < 1e-3 * s.preload_n, k


def test_the_shorter_warm_up_keeps_the_start():
    """The groups' shorter ramp does not move the run's default start: a scenario's roughness
    and wheel angles (a flat's angle_rad refers to sample 0) are those of every wheel stepped."""
    s = coach(coupling_reach_m=3.0)
    seen, every = Simulator(s.replace(wheels="seen")), Simulator(s)
    assert seen.ramp_n < every.ramp_n and seen.x_start == every.x_start


def test_a_measured_wheelset_is_stepped_throughout():
    s = coach(coupling_reach_m=3.0, wheels="seen")
    s = s.replace(measurements=(Measurement("axlebox_3", "wheelset_3/axlebox_acceleration", 12800.0),))
    sim = Simulator(s, seed=1, sensor_reach_m=5.0, x_start_m=-200.0)
    c = sim.advance(4096).chunk
    assert np.std(c["wheelset_3/contact_force"][-1024:]) > 100.0
    assert np.all(c["wheelset_0/contact_force"] == s.preload_n)  # its bogie is not seen yet


@pytest.mark.parametrize("chunks", [(1000, 4093), (257, 8192)])
def test_seen_wheels_do_not_depend_on_chunk_sizes(chunks):
    s = coach(coupling_reach_m=3.0, wheels="seen")
    runs = [passage(s, chunk=c, sensor_reach_m=5.0)[1] for c in chunks]
    assert runs[0].keys() == runs[1].keys()
    for k in runs[0]:
        assert np.array_equal(runs[0][k], runs[1][k]), k


CHILD = """
import hashlib, numpy as np
from rollnoise_core import train
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator
s = from_parameters("stiff-300", speed_kmh=200.0)
s = s.replace(train=train.preset("coach", s.wheel), coupling_reach_m=3.0, wheels="seen",
              sensors=(TracksideSensor("wild", 33.0, (32.8, 33.1)),))
h = hashlib.sha256()
# the seen groups; then every coupling (a coach's far pairs split late) and the tapered default reach
for sim in (Simulator(s, seed=4, sensor_reach_m=5.0), Simulator(s.replace(coupling_reach_m="all"), seed=4)):
    for span in sim.spans(60000, 3000):
        h.update(span.chunk.data.tobytes())
        for c in span.streams.values():
            h.update(c.data.tobytes())
print(h.hexdigest())
"""


def test_seen_wheels_repeat_bit_for_bit_across_processes():
    digests = {
        subprocess.run([sys.executable, "-P", "-c", CHILD], capture_output=True, text=True, check=True).stdout
        for _ in range(2)
    }
    assert len(digests) == 1
    digest = digests.pop().strip()
    assert len(digest) == 64 and digest != hashlib.sha256(b"").hexdigest()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"wheels": "some"}, r"wheels = 'some': must be one of"),
        ({"wheels": "seen", "engine": "table"}, r"wheels = 'seen': needs engine = 'harmonic'"),
    ],
)
def test_bad_wheels_options_are_refused_with_one_line(kw, match):
    s = from_parameters("stiff-300").replace(sensors=SENSORS)
    with pytest.raises(ValueError, match=match):
        Simulator(s, **kw)


def test_seen_wheels_need_sensors():
    with pytest.raises(ValueError, match="wheels = 'seen': needs trackside sensors"):
        Simulator(from_parameters("stiff-300").with_train("bogie"), wheels="seen")
    with pytest.raises(ValueError, match="wheels = 'often': must be one of"):
        from_parameters("stiff-300").replace(wheels="often")
