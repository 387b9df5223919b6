"""Static behaviour of the track model (docs/physics.md §3.3, §3.5): the nominal moduli are the
static ones, a datasheet pad is its static value at DC and its dynamic value at the test
frequency, and a slow wheel deflects the rail as statics says (an independent finite-element
rail on discrete seats with real, static properties)."""

import dataclasses

import numpy as np
import pytest
from td_helpers import SMOOTH

import rollnoise_core as rc
from rollnoise_core import decay, track
from rollnoise_core.chunk import Chunk
from rollnoise_core.damping import MODELS, Damping, datasheet_stiffness
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

P0 = 65e3


@pytest.mark.parametrize("model", MODELS)
def test_rail_and_ballast_keep_their_nominal_static_stiffness(model):
    tr = rc.case("soft-300").track.replace(damping=Damping(model))
    e, g = track.rail_moduli(tr, np.array([0.0]))
    assert e[0].real == pytest.approx(tr.rail.young_pa, rel=1e-12)
    assert g[0].real == pytest.approx(tr.rail.shear_pa, rel=1e-12)
    assert tr.ballast.stiffness([0.0], tr.damping)[0].real == pytest.approx(50e6, rel=1e-12)


def test_datasheet_pad_is_static_at_dc_dynamic_at_the_test_frequency_and_passive():
    """K(0) = static, Re K(f_test) = dynamic, Im K > 0 for f > 0, Re K rising; over the pad's
    band (100 Hz - 3 kHz) the loss factor 0.6-0.89 of the datasheet's and the stiffness up to
    1.51 times the dynamic (Kramers-Kronig: a held loss factor stiffens the pad; measured)."""
    f = np.concatenate([[0.0, 20.0], np.geomspace(0.01, 1e5, 3000)])
    k = datasheet_stiffness(60e6, 100e6, 20.0, 0.25, f, Damping("causal"), 500.0, 3000.0)
    assert k[0].real == pytest.approx(60e6, rel=1e-12) and k[0].imag == 0
    assert k[1].real == pytest.approx(100e6, rel=1e-9)
    assert np.all(k[2:].imag > 0)
    order = np.argsort(f[2:])
    assert np.all(np.diff(k[2:][order].real) >= -1e-6 * 100e6)
    band = (f > 100) & (f < 3000)
    loss = k[band].imag / k[band].real / 0.25
    assert 0.55 < loss.min() and loss.max() < 0.95
    assert k[band].real.max() < 1.6 * 100e6
    with pytest.raises(ValueError, match=r"^pad static_stiffness_npm = 1e\+08: must be below"):
        track.Pad(100e6, static_stiffness_npm=100e6)


def test_slab_support_is_the_pad_alone():
    tr = rc.case("stiff-300").track.replace(form="slab")
    f = np.array([0.0, 50.0, 500.0, 2000.0])
    np.testing.assert_allclose(track.support_stiffness(tr, f), tr.pad.stiffness(f, tr.damping), rtol=1e-14)
    assert np.all(track.sleeper_transmissibility(tr, f) == 0)


def test_rail_sections_have_the_standard_masses():
    """m' = rho A against the masses per metre of EN 13674-1 (60.21, 54.77, 49.39 kg/m)."""
    for name, mass in (("60E1", 60.21), ("54E1", 54.77), ("49E1", 49.39)):
        assert track.rail_section(name).mass_per_length == pytest.approx(mass, rel=2e-3)
    assert track.rail_section("UIC60") == track.rail_section("60E1")
    with pytest.raises(ValueError, match=r"^rail section = '52E1': must be one of 60E1, 54E1"):
        track.rail_section("52E1")


def _fe_line(
    tr: track.Track, x_s: float, grid: np.ndarray, kp_static: float | None = None, removed=(), factors=None
) -> np.ndarray:
    """The static line of the finite-element rail (decay.fe_transfer_receptances at 0.02 Hz,
    by reciprocity one solve) with real, static properties: nominal steel, the pad at
    ``kp_static`` (default: the track pad's value at DC), the ballast's value at DC, no loss;
    the seats at ``removed`` [m] left out; ``factors`` {support: (pad, ballast, mass)} scale
    those static stiffnesses at its seats (supportfaults.support_factors)."""
    kp = float(tr.pad.stiffness([0.0], tr.damping)[0].real) if kp_static is None else kp_static
    kb = float(tr.ballast.stiffness([0.0], tr.damping)[0].real)

    def static(f_pad=1.0, f_bal=1.0):
        return tr.replace(
            rail=dataclasses.replace(tr.rail, loss_factor=0.0),
            pad=track.Pad(kp * f_pad, 0.0),
            ballast=track.Ballast(kb * f_bal, 0.0),
            damping=Damping("viscous"),
        )

    seats = [] if factors is None else factors.items()
    fe = decay.fe_transfer_receptances(
        static(), [0.02], x_s, grid, elements_per_bay=16, bays_each_side=60, removed_m=removed,
        seat_tracks=[(n * tr.spacing_m, static(fp, fb)) for n, (fp, fb, _) in seats],
    )  # fmt: skip
    return P0 * fe[:, 0].real


def _line(s, x_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The rail displacement at x_s while one wheel at the scenario's speed passes it, on a
    +-10 m grid of wheel positions (16 per bay); the grid."""
    s = s.replace(sensors=(TracksideSensor("crib", x_s),), rail_roughness=SMOOTH)
    sim = Simulator(s, seed=1)
    n = int(np.ceil((x_s + 11.0 - sim.x_start) / s.speed_mps * sim.fs / 16384))
    c = Chunk.concatenate([sim.advance(16384).streams["trackside/crib"] for _ in range(n)])
    x = sim.x_start + s.speed_mps * (c.first_sample_index + np.arange(c.n_samples)) / c.fs_hz
    h = s.track.spacing_m / 16
    grid = x_s + np.arange(-int(10.0 / h), int(10.0 / h) + 1) * h
    return np.interp(grid, x, c["rail_displacement"]), grid


@pytest.mark.slow
def test_slow_wheel_over_the_default_track_follows_the_static_line():
    """5 m/s over the default (causal) soft-pad track: within 1 % of the peak of the static
    line of nominal steel on the static supports (pad 50 MN/m: the fit's static value of the
    band's 100 MN/m; ballast 50 MN/m)."""
    s = rc.case("soft-300").replace(speed_mps=5.0)
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    sim_line, grid = _line(s, x_s)
    line = _fe_line(s.track, x_s, grid)
    err = np.abs(sim_line - line).max() / np.abs(line).max()
    assert err < 0.01, err


@pytest.mark.slow
def test_slow_wheel_over_a_datasheet_pad_lies_between_its_static_and_dynamic_lines():
    """Pad 60 MN/m static, 100 MN/m dynamic at 20 Hz: the 5 m/s line's peak lies between the
    static lines with the pad at 60 and at 100 MN/m."""
    base = rc.case("soft-300").replace(speed_mps=5.0)
    tr = base.track.replace(pad=track.Pad(100e6, 0.25, static_stiffness_npm=60e6))
    d = tr.spacing_m
    x_s = 20 * d + 6 / 16 * d
    sim_line, grid = _line(base.replace(track=tr), x_s)
    soft, stiff = (np.abs(_fe_line(tr, x_s, grid, k)).max() for k in (60e6, 100e6))
    assert stiff < np.abs(sim_line).max() < soft
