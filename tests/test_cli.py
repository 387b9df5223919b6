"""The rollnoise command: outputs of predict, receptance, simulate and paper."""

import json

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import track
from rollnoise_core.cli import main


def test_predict_writes_band_levels_and_figure(tmp_path):
    assert (
        main(
            [
                "predict",
                "--case",
                "stiff-300",
                "--json",
                str(tmp_path / "o.json"),
                "--plot",
                str(tmp_path / "o.png"),
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "o.json").read_text())
    lv = doc["band_levels_db"]
    assert set(lv) >= {"force", "rail_velocity", "wheel_acceleration"}
    assert len(lv["force"]) == len(doc["band_nominal_hz"]) == 24
    assert 40 < max(lv["force"]) < 70
    assert (tmp_path / "o.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_predict_all_cases(tmp_path):
    assert main(["predict", "--case", "all", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert sorted(summary) == sorted(
        ["soft-200", "soft-300", "soft-400", "stiff-200", "stiff-300", "stiff-400"]
    )
    assert (tmp_path / "fd_overview.png").exists() and (tmp_path / "fd_force_spectra.png").exists()
    assert len(list(tmp_path.glob("*.png"))) == 8


def test_receptance_json(tmp_path):
    assert (
        main(
            [
                "receptance",
                "--case",
                "soft-300",
                "--support",
                "discrete",
                "--points",
                "50",
                "--json",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "r.json").read_text())
    re = np.array(doc["receptance_m_per_n"]["discrete"]["imag"])
    f_pp = track.pinned_pinned_frequency(rc.case("soft-300").track)
    assert re.size == 50 and np.all(re < 0) and abs(doc["pinned_pinned_hz"] - f_pp) < 0.1


def test_simulate_writes_all_channels(tmp_path):
    out = tmp_path / "run.npz"
    assert (
        main(["simulate", "--case", "soft-200", "--seconds", "0.3", "--out", str(out), "--chunk", "1000"])
        == 0
    )
    d = np.load(out)
    assert d["wheelset_0/contact_force"].shape == (7680,) and float(d["fs_hz"]) == 25600.0
    assert d["wheelset_0/contact_force"][0] == pytest.approx(65000.0, rel=1e-12)
    assert json.loads(str(d["scenario_json"]))["name"] == "soft-200"
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]


def test_paper_summary_contains_per_band_differences(tmp_path):
    assert main(["paper", "--out", str(tmp_path), "--cases", "stiff-300", "--seconds", "3"]) == 0
    doc = json.loads((tmp_path / "summary.json").read_text())
    c = doc["cases"]["stiff-300"]
    n = len(doc["bands_hz"])
    # the levels the command reports are those of the case, computed here independently: the
    # same 3 s after the start-up ramp of a direct Simulator run (seed 0), Welch and 1/3-octave
    # bands, against the FD prediction of the case over the same bands
    from rollnoise_core import freqdomain, spectra
    from rollnoise_core.scenario import case
    from rollnoise_core.timedomain import Simulator

    sim = Simulator(case("stiff-300"), fs_hz=25600.0, seed=0)
    sim.advance(int(round((sim.ramp_n / sim.fs + 0.1) * sim.fs)))
    run = sim.advance(3 * 25600).chunk
    centres = spectra.third_octave_centres(50.0, 5000.0)
    fd_bands = freqdomain.predict_bands(case("stiff-300"), 50.0, 5000.0)[1]
    assert np.allclose(doc["bands_hz"], spectra.nominal(centres))
    for q, ch, quantity, fd_ch in (
        ("force", "contact_force", "force", "force"),
        ("rail", "rail_acceleration", "acceleration", "rail_acceleration"),
        ("wheel", "wheel_acceleration", "acceleration", "wheel_acceleration"),
    ):
        x = run[f"wheelset_0/{ch}"]
        f, p = spectra.welch(x - (x.mean() if q == "force" else 0.0), sim.fs, 8192)
        td = spectra.band_levels(f, p, centres, quantity)
        assert len(c[f"{q}_td_minus_fd_db"]) == n
        assert np.allclose(c[f"{q}_td_db"], td, atol=1e-6), q
        assert np.allclose(c[f"{q}_td_minus_fd_db"], td - fd_bands[fd_ch], atol=1e-6), q
    assert doc["claims"]["stiff-300"]["rail_td_minus_fd_max_1000_1600_hz_db"] > 2.0
    assert (tmp_path / "rail_300.png").exists() is False  # needs both 300 km/h cases
    assert (tmp_path / "force_stiff-300.png").exists() and (tmp_path / "levels_stiff-300.png").exists()
