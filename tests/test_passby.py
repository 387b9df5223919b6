"""Pass-by propagation, the CNOSSOS-EU comparison and the `rollnoise passby` command."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

from rollnoise_core import cnossos, passby, spectra, train
from rollnoise_core.cli import main
from rollnoise_core.roughness import RoughnessSpectrum
from rollnoise_core.scenario import case

RHO_C = 1.21 * 343.0
CENTRES = spectra.third_octave_centres(100, 5000)


@dataclass(frozen=True)
class Sources:  # the attributes passby() reads
    centres_hz: np.ndarray
    rail_w: np.ndarray
    wheel_w: np.ndarray
    sleeper_w: np.ndarray
    effective_length_m: np.ndarray


def sources(rail=0.0, wheel=0.0, sleeper=0.0, leff=5.0, n=3):
    c = spectra.third_octave_centres(500, 800)[:n]
    full = np.ones(c.size)
    return Sources(c, rail * full, wheel * full, sleeper * full, leff * full)


def test_a_weighting_is_iec_61672():
    """Table values of IEC 61672-1 at nominal frequencies (printed to 0.1 dB; the closed form at
    the nominal frequency is within 0.1 dB of them)."""
    f = [100.0, 125.0, 250.0, 1000.0, 2000.0, 4000.0, 5000.0]
    want = [-19.1, -16.1, -8.6, 0.0, 1.2, 1.0, 0.5]
    np.testing.assert_allclose(passby.a_weighting_db(f), want, atol=0.1)


def test_long_train_tends_to_the_incoherent_line_source():
    """64 wheelsets 25 m apart (1.6 km): the window-averaged level of the wheels equals that of
    a continuous line of W' = W / 25 m per metre as long as the train, monopole over a
    reflecting ground: p^2 = rho c W' / (2 pi) (1/L) int_0^L int_{X-L}^{X} du / (u^2 + r^2) dX
    = rho c W' / (2 pi) 2 [L atan(L/r) - (r/2) ln(1 + L^2/r^2)] / (r L) per rail; it tends to
    rho c W' / (2 r) for L >> r."""
    offsets = tuple(25.0 * np.arange(64))
    length = 1600.0
    trn = train.Train(tuple(train.Wheelset(o) for o in offsets), "long", length)
    w = 1e-3
    pb = passby.passby(sources(wheel=w), trn, 50.0)
    geo = passby.Geometry()
    mic = passby.Microphone()
    p2 = p2_infinite = 0.0
    for lat in (mic.distance_m - geo.rail_spacing_m / 2, mic.distance_m + geo.rail_spacing_m / 2):
        r = np.hypot(lat, mic.height_m - 0.46)
        inner = 2 * (length * np.arctan(length / r) - 0.5 * r * np.log1p((length / r) ** 2)) / (r * length)
        p2 += RHO_C * (w / 25.0) / (2 * np.pi) * inner
        p2_infinite += RHO_C * (w / 25.0) / (2.0 * r)
    want = 10 * np.log10(p2 / 4e-10) + passby.a_weighting_db(pb.centres_hz)
    np.testing.assert_allclose(pb.band_LpAeq_dBA["wheel"], want, atol=0.01)
    assert 10 * np.log10(p2_infinite / p2) < 0.1


@pytest.mark.slow
def test_window_average_against_a_brute_force_time_history():
    """Coach, wheels and a decaying rail field: p^2(t) summed numerically on a fine time grid
    over the pass-by time (rail power density exp(-2|x|/L)/L on a 1 cm grid), both
    directivities, against passby() within 0.02 dB."""
    coach = train.preset("coach")
    leff = 4.0
    src = sources(rail=2e-3, wheel=1e-3, leff=leff, n=1)
    mic = passby.Microphone()
    geo = passby.Geometry()
    v = 80.0
    overhang = 0.5 * (coach.length_m - coach.offsets_m[-1])
    xs = np.arange(-60.0, 60.0, 0.01)
    dens = np.exp(-2 * np.abs(xs) / leff) / leff * 0.01
    front = np.linspace(0.0, coach.length_m, 2001)
    for directivity in ("monopole", "dipole"):
        pb = passby.passby(src, coach, v, mic, passby.Propagation(directivity=directivity))
        got = {n: pb.pressure_ms_pa2[n][0] for n in ("rail", "wheel")}
        p2 = {"rail": np.zeros(front.size), "wheel": np.zeros(front.size)}
        for lat in (mic.distance_m - geo.rail_spacing_m / 2, mic.distance_m + geo.rail_spacing_m / 2):
            for o in coach.offsets_m:
                u = front - overhang - o
                for name, h, w in (("wheel", 0.46, 1e-3), ("rail", geo.rail_height_m, 2e-3)):
                    r2p = lat**2 + (mic.height_m - h) ** 2
                    uu = u[:, None] + (xs[None, :] if name == "rail" else 0.0)
                    q = np.ones_like(uu)
                    if directivity == "dipole":
                        q = (0.01 + 0.99 * r2p / (uu**2 + r2p)) / passby.DIPOLE_MEAN
                    weight = dens[None, :] if name == "rail" else 1.0
                    p2[name] += RHO_C * w / (2 * np.pi) * np.sum(weight * q / (uu**2 + r2p), axis=-1)
        for name in ("rail", "wheel"):
            brute = np.trapezoid(p2[name], front) / coach.length_m
            assert 10 * np.log10(got[name] / brute) == pytest.approx(0.0, abs=0.02)


def test_dipole_is_normalised_to_the_radiated_power():
    """The mean of 0.01 + 0.99 sin^2(phi) over a (half) sphere, numerically."""
    phi = np.linspace(0.0, np.pi, 20001)
    mean = 0.5 * np.trapezoid((0.01 + 0.99 * np.sin(phi) ** 2) * np.sin(phi), phi)
    assert passby.DIPOLE_MEAN == pytest.approx(mean, rel=1e-6)


def test_exposure_and_speed():
    """Same sound powers at twice the speed: L_AE -3.01 dB, L_pAeq,Tp unchanged; within the
    pass-by window the energy is below the whole event's (L_pAeq,Tp < TEL)."""
    coach = train.preset("coach")
    src = sources(rail=1e-3, wheel=1e-3, sleeper=1e-4)
    a = passby.passby(src, coach, 40.0)
    b = passby.passby(src, coach, 80.0)
    for n in ("rail", "wheel", "sleeper", "total"):
        assert b.LAE_dBA[n] - a.LAE_dBA[n] == pytest.approx(-10 * np.log10(2.0), abs=1e-9)
        assert b.LpAeq_Tp_dBA[n] == pytest.approx(a.LpAeq_Tp_dBA[n], abs=1e-9)
        assert a.LpAeq_Tp_dBA[n] < a.TEL_dBA[n]
    single = passby.passby(src, train.preset("wheelset"), 40.0)
    assert single.LpAeq_Tp_dBA is None and single.TEL_dBA is None
    # four wheelsets radiate four times the energy of one
    assert a.LAE_dBA["total"] - single.LAE_dBA["total"] == pytest.approx(10 * np.log10(4.0), abs=1e-9)


def test_free_field_is_3_db_below_the_reflecting_ground():
    coach = train.preset("coach")
    src = sources(wheel=1e-3)
    hemi = passby.passby(src, coach, 40.0)
    free = passby.passby(src, coach, 40.0, propagation=passby.Propagation(ground="free-field"))
    assert hemi.LpAeq_Tp_dBA["wheel"] - free.LpAeq_Tp_dBA["wheel"] == pytest.approx(3.01, abs=0.01)


def test_microphone_checks():
    with pytest.raises(ValueError, match=r"microphone distance_m = 0.5: must be in \[1.5, 300\]"):
        passby.Microphone(distance_m=0.5)
    with pytest.raises(ValueError, match="microphone distance_m = -7.5"):
        passby.Microphone(distance_m=-7.5)
    with pytest.raises(ValueError, match="microphone height_m = 80"):
        passby.Microphone(height_m=80.0)
    with pytest.raises(ValueError, match="directivity = 'cardioid'"):
        passby.Propagation(directivity="cardioid")


# ----------------------------------------------------------------------------------------
# CNOSSOS-EU


def test_cnossos_wavelength_to_frequency_mapping():
    """At 100 m/s the wavelength band of wavenumber index k falls exactly on frequency band
    k + 20, so L_R,tot = L_r + A_3 there and L_W,0,tr = L_R,tot + L_H,tr + 10 lg N_a."""
    k = np.arange(-3, 31)
    flat = RoughnessSpectrum(tuple(spectra.band_centres(k)), tuple(np.zeros(k.size)))
    s = case("soft-300").replace(
        rail_roughness=flat, roughness_offset_db=0.0, speed_mps=100.0, preload_n=50e3
    )
    em = cnossos.rolling_emission(s, 4)
    a3 = np.asarray(cnossos.CONTACT_FILTER_920_DB[50.0])
    # frequency band j (index 17 + j) <- wavenumber index 17 + j - 20 -> position in the table
    idx = cnossos.BAND_INDEX - 20 - cnossos.WAVELENGTH_INDEX[0]
    np.testing.assert_allclose(em.roughness_tot_db, a3[idx], atol=1e-9)
    np.testing.assert_allclose(
        em.track_db, a3[idx] + np.asarray(cnossos.TRACK_TRANSFER_DB["soft"]) + 10 * np.log10(4), atol=1e-9
    )


@pytest.mark.parametrize("name", ["soft-200", "soft-300", "soft-400", "stiff-200", "stiff-300", "stiff-400"])
def test_absolute_level_against_cnossos_eu(name):
    """The FD pass-by of a coach (100 Hz - 5 kHz) against CNOSSOS-EU for the same rail
    roughness, speed and track type: within 3 dB(A). Measured: soft +1.6/+0.8/+0.2 dB,
    stiff -0.6/-1.4/-2.1 dB (200/300/400 km/h). Nothing was tuned to it."""
    s = case(name)
    coach = train.preset("coach", wheel=s.wheel, preload_n=s.preload_n)
    _, model = passby.fd_route(s, coach, CENTRES)
    _, ref = cnossos.passby_levels(s, coach)
    sel = (spectra.nominal(ref.centres_hz) >= 100) & (spectra.nominal(ref.centres_hz) <= 5000)
    ref_db = 10 * np.log10(np.sum(10 ** (ref.band_LpAeq_dBA["total"][sel] / 10)))
    assert abs(model.LpAeq_Tp_dBA["total"] - ref_db) < 3.0


# ----------------------------------------------------------------------------------------
# rollnoise passby


def test_passby_command_writes_json_and_figure(tmp_path):
    out, png = tmp_path / "p.json", tmp_path / "p.png"
    assert (
        main(["passby", "--case", "soft-300", "--train", "coach", "--json", str(out), "--plot", str(png)])
        == 0
    )
    doc = json.loads(out.read_text())
    lv = doc["LpAeq_Tp_dBA"]
    assert set(lv) == {"rail", "wheel", "sleeper", "total"}
    energy = sum(10 ** (lv[k] / 10) for k in ("rail", "wheel", "sleeper"))
    assert lv["total"] == pytest.approx(10 * np.log10(energy), abs=1e-9)
    assert len(doc["band_nominal_hz"]) == 18 and doc["band_nominal_hz"][0] == 100
    assert len(doc["band_LpAeq_Tp_dBA"]["rail"]) == 18
    assert doc["TEL_dBA"]["total"] > lv["total"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_passby_json_to_stdout(capsys):
    assert main(["passby", "--case", "stiff-200", "--train", "wheelset", "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["LpAeq_Tp_dBA"] is None and doc["LAE_dBA"]["total"] > doc["LAE_dBA"]["sleeper"]
    assert "band_LAE_dBA" in doc


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--distance", "0.5"], "--distance = 0.5: must be in [1.5, 300] m"),
        (["--distance", "-7.5"], "--distance = -7.5: must be in [1.5, 300] m"),
        (["--height", "-3"], "--height = -3: must be in [-0.5, 50] m"),
        (["--f-min", "20"], "--f-min = 20: must be in [50, 10000] Hz"),
        (["--f-max", "12500"], "--f-max = 12500: must be in [50, 10000] Hz"),
        (["--f-min", "2000", "--f-max", "1000"], "--f-max = 1000: must be >= --f-min = 2000 Hz"),
        (["--train", "ice"], "--train = 'ice': must be one of"),
        (["--case", "soft-0"], "speed_kmh = 0"),
        (["--plot", "x.jpg"], "--plot = 'x.jpg': must end in .png, .svg or .pdf"),
    ],
)
def test_passby_bad_input_is_one_line_and_exit_2(args, message, capsys):
    assert main(["passby", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


@pytest.mark.validate  # long: make validate (README, Validation)
def test_passby_td_route_and_both(capsys):
    """`--route both`: the FD and the TD document with the same keys, and td_minus_fd is
    their difference; the TD rail velocity is that of the time-domain run (not the FD one)."""
    args = ["passby", "--case", "stiff-300", "--train", "coach", "--route", "both", "--td-seconds", "2"]
    args += ["--fs", "12800"]  # the rail model the microphone tests built
    assert main([*args, "--json", "-"]) == 0
    doc = json.loads(capsys.readouterr().out)
    fd, td = doc["fd"], doc["td"]
    assert set(fd) == set(td) and td["route"] == "td" and fd["route"] == "fd"
    for k in ("rail", "wheel", "sleeper", "total"):
        diff = td["LpAeq_Tp_dBA"][k] - fd["LpAeq_Tp_dBA"][k]
        assert doc["td_minus_fd"]["LpAeq_Tp_dBA"][k] == pytest.approx(diff, abs=1e-9)
    vr_fd = np.array(fd["velocity_levels_db_re_1e-9_m_per_s"]["rail"])
    vr_td = np.array(td["velocity_levels_db_re_1e-9_m_per_s"]["rail"])
    nom = doc["td_minus_fd"]["band_nominal_hz"]
    # the stiff track's pinned-pinned excess of the moving load on discrete supports
    assert vr_td[nom.index(1250)] - vr_fd[nom.index(1250)] > 3.0
    np.testing.assert_allclose(doc["td_minus_fd"]["rail_sound_power_db"], vr_td - vr_fd, atol=1e-9)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--route", "tdd"], "--route = 'tdd': must be one of"),
        (["--route", "td", "--td-seconds", "0.5"], "--td-seconds = 0.5: must be in [1, 3600] s"),
    ],
)
def test_passby_route_bad_input(args, message, capsys):
    assert main(["passby", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
