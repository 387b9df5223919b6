"""The default coupling reach between the wheelsets of a train: where the couplings' band
levels fall below a stated level, what it leaves out, and how it is chosen (docs/engine.md
§4.6)."""

from pathlib import Path

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import couplingreach, scenario_file, spectra, track
from rollnoise_core.couplingreach import COUPLING_LEVEL_DB
from rollnoise_core.timedomain import Simulator

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SMALL = {"fs_hz": 12800.0, "f_max_hz": 5000.0, "ir_length_s": 0.02}  # fast tables


def test_band_levels_are_the_receptances_band_powers():
    """The levels from the periodic track's field against each transfer receptance on its
    own, summed over the 1 Hz bins of each band: within 0.05 dB."""
    tr = rc.case("stiff-300").track
    seps = [2.5, 9.9, 19.0]
    lo, hi = spectra.band_edges(spectra.third_octave_centres(100.0, 5000.0))
    f = np.arange(np.floor(lo[0]), np.ceil(hi[-1]), 1.0)
    band = [(f >= a) & (f < b) for a, b in zip(lo, hi, strict=True)]
    x0 = 0.5 * tr.spacing_m

    def powers(x):
        g2 = np.abs(track.receptance(tr, f, x0, x, support="discrete")) ** 2
        return np.array([g2[m].sum() for m in band])

    own = powers(x0)
    for sep, level in zip(seps, couplingreach.band_levels(tr, seps, 5000.0), strict=True):
        direct = np.max(10 * np.log10(powers(x0 + sep) / own))
        assert abs(level - direct) < 0.05, (sep, level, direct)


def test_the_default_reach_is_where_every_coupling_beyond_falls_below_the_level():
    """Every coupling beyond the default reach lies below the level and one within its last
    metre does not; the soft track's couplings reach farther than the stiff one's."""
    reach = {}
    for name in ("stiff-300", "soft-300"):
        tr = rc.case(name).track
        reach[name] = couplingreach.default_reach(tr, 5000.0)
        d = np.arange(0.0, reach[name] + 20.0, tr.spacing_m / 4)
        level = couplingreach.band_levels(tr, d, 5000.0)
        assert level[d >= reach[name]].max() < COUPLING_LEVEL_DB
        assert level[d >= reach[name] - 1.0].max() >= COUPLING_LEVEL_DB
    assert 5.0 < reach["stiff-300"] < 0.5 * reach["soft-300"], reach


def test_a_coach_keeps_what_its_track_couples_and_reports_what_it_leaves_out():
    """At the default reach a coach on stiff pads keeps its bogies and reports the 8 pairs
    16.5-21.5 m apart below the level; on soft pads it keeps every pair; ``"all"`` keeps
    every pair on both; a single wheelset needs no reach."""
    for name, kept in (("stiff-300", {"2.5", "-2.5"}), ("soft-300", None)):
        s = rc.case(name).with_train("coach")
        rail = Simulator(s, seed=1, **SMALL).stats["rail"]
        every = Simulator(s, seed=1, coupling_reach_m="all", **SMALL).stats["rail"]
        assert every["coupling_reach_m"] == "all" and every["coupling_left_out"] == {"pairs": 0}
        assert len(every["couplings"]) == 8
        if kept is None:
            assert rail["coupling_left_out"] == {"pairs": 0} and len(rail["couplings"]) == 8
        else:
            assert set(rail["couplings"]) == kept
            lo = rail["coupling_left_out"]
            assert lo["pairs"] == 8 and lo["at_separation_m"] == 16.5 and lo["largest_db"] < COUPLING_LEVEL_DB
    assert Simulator(rc.case("stiff-300"), **SMALL).coupling_reach is None


def test_a_track_changed_at_run_time_takes_its_own_default_reach():
    """A coach on stiff pads (the default reach keeps its bogies) changed at run time to soft
    pads couples every pair from the change on, as a coach started there does; a reach given
    by the user stays as given; with ``wheels: seen`` a default that moves is refused with one
    line, by ``check`` and by ``set_scenario``, and the running Simulator is left as it was."""
    stiff = rc.case("stiff-300").with_train("coach")
    soft = stiff.replace(track=rc.case("soft-300").track)
    sim = Simulator(stiff, seed=1, **SMALL)
    sim.advance(2048)
    assert sim.coupling_reach == 16.0 and len(sim.stats["rail"]["couplings"]) == 2
    sim.set_scenario(soft)
    out = sim.advance(4096).chunk
    rail, fresh = sim.stats["rail"], Simulator(soft, seed=1, **SMALL).stats["rail"]
    assert rail["coupling_reach_m"] == fresh["coupling_reach_m"] == 40.0
    assert set(rail["couplings"]) == set(fresh["couplings"]) and len(rail["couplings"]) == 8
    assert rail["coupling_left_out"] == {"pairs": 0}
    assert np.isfinite(out.data).all() and np.ptp(out.data[out.names.index("wheelset_3/contact_force")]) > 0
    given = Simulator(stiff, seed=1, coupling_reach_m=3.0, **SMALL)
    given.set_scenario(soft)
    assert given.coupling_reach == 3.0 and len(given.stats["rail"]["couplings"]) == 2
    voids = scenario_file.load(EXAMPLES / "voided-sleeper.yaml").support_faults  # seen: a site
    stiff = stiff.replace(support_faults=voids)
    seen = Simulator(stiff, seed=1, wheels="seen", **SMALL)
    line = (
        r"^scenario track: its default coupling reach is 40 m, not the running 16 m, and with "
        r"wheels = 'seen' the coupling groups cannot change at run time; set coupling_reach_m, "
        r"or start a new Simulator$"
    )
    for call in (seen.check, seen.set_scenario):
        with pytest.raises(ValueError, match=line):
            call(stiff.replace(track=soft.track))
    assert seen.scenario is stiff and seen.coupling_reach == 16.0


def test_a_bad_coupling_reach_is_refused_with_one_line(tmp_path):
    s = rc.case("stiff-300").with_train("coach")
    with pytest.raises(
        ValueError, match=r"^coupling_reach_m = 'most': must be a number in \[1, 5000\] m or 'all'$"
    ):
        Simulator(s, coupling_reach_m="most")
    with pytest.raises(
        ValueError, match=r"^coupling_reach_m = 'some': must be a number in \[1, 5000\] m or 'all'$"
    ):
        s.replace(coupling_reach_m="some")
    path = tmp_path / "all.yaml"
    path.write_text("train: coach\ncoupling_reach_m: all\n")
    assert scenario_file.load(path).coupling_reach_m == "all"
