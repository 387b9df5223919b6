"""Support variability (rollnoise_core/variability.py, docs/engine.md §6): the draws' statistics,
the rail receptance of varied tracks over 50 seeds (an independent finite-element rail), a slow
wheel over varied supports against that rail, chunk invariance, and the one-line errors."""

import numpy as np
import pytest
from td_helpers import two_chunkings
from test_statics import _fe_line, _line

import rollnoise_core as rc
from rollnoise_core import decay, spectra
from rollnoise_core.scenario import Scenario
from rollnoise_core.scenario_file import ScenarioFileError, parse
from rollnoise_core.supportfaults import VoidedSleeper
from rollnoise_core.timedomain import Simulator
from rollnoise_core.variability import SupportVariability, seat_track


def _var(s, first, n, cov, lc=0.0, seed=0, mass_cov=None):
    return SupportVariability(
        first, n, cov, cov, cov / 3 if mass_cov is None else mass_cov, lc, seed, s.track.spacing_m
    )


def test_the_draws_have_the_asked_mean_spread_and_correlation():
    """Lognormal factors of mean 1 and CoV 0.3; the log factors' correlation between
    neighbours is exp(-d / L); the same seed draws the same supports, another seed others."""
    s = rc.case("soft-300")
    d = s.track.spacing_m
    draws = np.array([_var(s, 0, 100, 0.3, 2.0, seed).drawn for seed in range(100)])  # (100, 100, 4)
    pad = draws[:, :, 1]
    assert abs(pad.mean() - 1.0) < 0.02
    assert abs(pad.std() / pad.mean() - 0.3) < 0.02
    z = np.log(pad)
    z = (z - z.mean()) / z.std()
    rho = np.mean(z[:, 1:] * z[:, :-1])
    assert abs(rho - np.exp(-d / 2.0)) < 0.03, rho
    independent = np.log(np.array([_var(s, 0, 100, 0.3, 0.0, seed).drawn for seed in range(100)])[:, :, 1])
    assert abs(np.mean(independent[:, 1:] * independent[:, :-1]) / independent.var()) < 0.05
    assert _var(s, 5, 10, 0.3, seed=7).drawn == _var(s, 5, 10, 0.3, seed=7).drawn
    assert _var(s, 5, 10, 0.3, seed=7).drawn != _var(s, 5, 10, 0.3, seed=8).drawn
    assert [r[0] for r in _var(s, 5, 10, 0.3).drawn] == list(range(5, 15))


def _point_levels(s, variability, centres, x_m):
    """1/3-octave band levels [dB re 1 m/N] of the FE rail's point receptance at x_m, with the
    varied supports at their seats."""
    f = decay.band_grid(centres, 6)
    seats = [(n * s.track.spacing_m, seat_track(s.track, k)) for n, k in variability.factors().items()]
    y = decay.fe_transfer_receptances(
        s.track, f, x_m, [x_m], elements_per_bay=16, bays_each_side=40, seat_tracks=seats
    )[0]
    return 10 * np.log10(decay.band_mean_square(f, y, centres))


def test_rail_receptance_over_50_seeds_tends_to_the_uniform_tracks_and_spreads_with_the_cov():
    """Point receptance at mid-span in the middle of 41 varied supports (pad and ballast CoV
    0.1 or 0.3, sleeper mass a third of it, independent supports), 1/3-octave bands
    63 Hz - 2 kHz, 50 seeds each: the mean band level is within 0.5 dB of the uniform track's
    at CoV 0.1 (closer than at 0.3) and the band spread (standard deviation over seeds) grows
    with the CoV in every band (measured: at most 0.83 and 2.23 dB, at 250 Hz)."""
    s = rc.case("soft-300")
    d = s.track.spacing_m
    x = 0.5 * d  # mid-span of bay 0: supports -20 .. 20 vary
    centres = spectra.third_octave_centres(63, 2000)
    uniform = _point_levels(s, _var(s, 0, 1, 0.0), centres, x)
    levels = {
        cov: np.array([_point_levels(s, _var(s, -20, 41, cov, seed=k), centres, x) for k in range(50)])
        for cov in (0.1, 0.3)
    }
    offset = {cov: np.abs(lv.mean(axis=0) - uniform).max() for cov, lv in levels.items()}
    assert offset[0.1] < 0.5 and offset[0.1] < offset[0.3], offset  # measured 0.17, 0.81 dB
    spread = {cov: lv.std(axis=0) for cov, lv in levels.items()}
    assert (spread[0.3] > spread[0.1]).all(), spread
    assert (spread[0.1] > 0.0).all()


@pytest.mark.slow
def test_slow_wheel_over_varied_supports_follows_the_fe_rail():
    """5 m/s over the soft-pad track with supports 10 .. 30 varied (pad and ballast CoV 0.3,
    sleeper mass 0.1, correlation length 1 m), sensor 6/16 of a bay after support 20: within
    2 % of the peak of the FE rail with the same drawn seats over +-10 m, and the variation
    moves the line by more than that (against the uniform FE rail)."""
    s = rc.case("soft-300").replace(speed_mps=5.0)
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    v = _var(s, 10, 21, 0.3, 1.0, seed=4, mass_cov=0.1)
    line, grid = _line(s.replace(support_variability=v), x_s)
    fe = _fe_line(s.track, x_s, grid, factors=v.factors())
    peak = np.abs(fe).max()
    err = np.abs(line - fe).max() / peak
    assert err < 0.02, err
    uniform = _fe_line(s.track, x_s, grid)
    assert np.abs(fe - uniform).max() > 2 * err * peak  # the variation matters at this bound


@pytest.mark.kernels  # make test also runs it bounds-checked
def test_variability_does_not_depend_on_chunking():
    """A wheelset over 12 varied supports and a voided sleeper among them: two chunkings give
    the same bits on every channel; the voided sleeper still gives its event."""
    s = rc.case("stiff-200")
    v = _var(s, 25, 12, 0.3, 1.0, seed=2)
    s = s.replace(support_variability=v, support_faults=(VoidedSleeper(30, 1e-3),))
    a, b = Simulator(s, seed=3), Simulator(s, seed=3)
    n = int((37 * s.track.spacing_m + 1.0 - a.x_start) / s.speed_mps * a.fs)
    ca, cb, events = two_chunkings(a, b, n)
    np.testing.assert_array_equal(ca.data, cb.data)
    assert [(e.type, e.defect) for e in events] == [("voided_sleeper", 0)]


def test_the_drawn_supports_travel_with_the_scenario():
    """A file's track.variability: the drawn factors are in the scenario's encoding (the bag's
    Scenario.parameters_json, the manifest) and decode to the same draws."""
    s = parse(
        {"case": "soft-300", "track": {"spacing_m": 0.65, "variability": {"first_support": 40, "cov_pad": 0.2,
                                                                          "seed": 9}}}
    )  # fmt: skip
    v = s.support_variability
    assert v.spacing_m == 0.65 and v.n_supports == 40 and v.cov_ballast == 0.0
    enc = s.to_dict()
    rows = enc["support_variability"]["drawn"]
    assert len(rows) == 40 and rows[0][0] == 40 and rows == [list(r) for r in v.drawn]
    back = Scenario.from_dict(enc)
    assert back.support_variability == v and back.support_variability.drawn == v.drawn
    assert "support_variability" not in rc.case("soft-300").to_dict()  # a uniform track encodes as before


@pytest.mark.parametrize(
    "change, message",
    [
        ({"cov_pad": 1.5}, r"^variability cov_pad = 1\.5"),
        ({"n_supports": 0}, r"^variability n_supports = 0"),
        ({"correlation_length_m": -1.0}, r"^variability correlation_length_m = -1"),
        ({"spacing_m": 0.7}, r"^variability spacing_m = 0\.7 m: must be the track's spacing_m 0\.545 m$"),
    ],
)
def test_bad_variability_gets_one_line_errors(change, message):
    s = rc.case("soft-300")
    kw = dict(first_support=0, n_supports=10, cov_pad=0.1, spacing_m=s.track.spacing_m) | change
    with pytest.raises(ValueError, match=message):
        s.replace(support_variability=SupportVariability(**kw))


def test_bad_variability_in_a_file_gets_one_line_errors():
    slab = {
        "case": "stiff-300",
        "track": {"form": "slab", "variability": {"first_support": 3, "cov_ballast": 0.2}},
    }
    for data, message in (
        ({"track": {"variability": {"cov_pad": 0.2}}}, r"variability: key 'first_support' missing"),
        ({"track": {"variability": {"first_support": 1, "cov": 0.2}}}, r"key 'cov' not allowed"),
        (slab, r"a slab track has no ballast"),
    ):
        with pytest.raises(ScenarioFileError, match=message) as e:
            parse(data, "f.yaml")
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match=r"engine = 'table': support faults and variability"):
        Simulator(rc.case("soft-300").replace(support_variability=_var(rc.case("soft-300"), 0, 5, 0.1)),
                  engine="table")  # fmt: skip


def test_a_sweep_varies_the_draws_by_key_path():
    """track.variability.seed and .cov_pad as sweep parameters: each run draws its own supports."""
    from rollnoise_core import sweep

    data = {
        "base": {"case": "soft-300", "track": {"variability": {"first_support": 10, "n_supports": 5}}},
        "sampling": "grid",
        "duration_s": 1.0,
        "parameters": {
            "track.variability.seed": {"values": [1, 2]},
            "track.variability.cov_pad": {"values": [0.1, 0.3]},
        },
    }
    runs = [r.scenario.support_variability for r in sweep.parse(data).runs]
    assert [(v.seed, v.cov_pad) for v in runs] == [(1, 0.1), (1, 0.3), (2, 0.1), (2, 0.3)]
    assert len({v.drawn for v in runs}) == 4 and all(v.drawn[0][0] == 10 for v in runs)
