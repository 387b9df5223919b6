"""Every constructor and command rejects bad input with a one-line ValueError / exit code 2
naming the parameter, the value and the accepted range."""

import subprocess
import sys

import pytest

import rollnoise_core as rc
from rollnoise_core import contact, freqdomain, track, wheel
from rollnoise_core.cli import main
from rollnoise_core.damping import Damping
from rollnoise_core.scenario import from_parameters


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: track.Pad(-1e8), r"pad stiffness_npm = -1e\+08: must be in \[1000, 1e\+11\] N/m"),
        # a bool is not a number (ir_length_s=True would have meant a 1-s impulse response)
        (lambda: track.Pad(True), r"pad stiffness_npm = True: must be a finite number N/m"),
        (lambda: track.Pad(1e8, loss_factor=3.0), r"pad loss_factor = 3: must be in \[0, 2\]"),
        (lambda: track.Sleeper(0.0), r"sleeper mass_kg = 0: must be > 0 kg"),
        (
            lambda: track.Ballast(stiffness_npm=float("nan")),
            r"ballast stiffness_npm = nan: must be a finite number",
        ),
        (lambda: track.Ballast(loss_factor=-0.1), r"ballast loss_factor = -0.1: must be in \[0, 3\]"),
        (lambda: track.Rail(young_pa=0), r"rail young_pa = 0: must be > 0 Pa"),
        (lambda: track.Rail(shear_coefficient=1.5), r"rail shear_coefficient = 1.5: must be in \(0, 1\]"),
        (lambda: track.Rail(loss_factor=float("inf")), r"rail loss_factor = inf: must be a finite number"),
        (lambda: track.Track(spacing_m=0.0), r"track spacing_m = 0: must be in \[0.1, 2\] m"),
        (
            lambda: Damping("magic"),
            r"damping model = 'magic': must be one of 'hysteretic', 'viscous', 'causal'",
        ),
        (lambda: wheel.Wheel(mass_kg=-5), r"wheel mass_kg = -5: must be > 0 kg"),
        (lambda: wheel.Wheel(radius_m=5.0), r"wheel radius_m = 5: must be in \[0.1, 2\] m"),
        (lambda: wheel.WheelMode(-10, 2, 100), r"wheel mode frequency_hz = -10: must be > 0 Hz"),
        (lambda: wheel.WheelMode(1000, 2.5, 100), r"wheel mode nodal_diameters = 2.5: must be an integer"),
        (
            lambda: wheel.WheelMode(1000, 2, 100, damping_ratio=0.0),
            r"wheel mode damping_ratio = 0: must be in \(0, 0.5\]",
        ),
        (lambda: contact.contact_patch(-1.0, 0.46), r"preload_n = -1: must be > 0 N"),
        (lambda: contact.hertz_constant(0.46, crown_radius_m=0.0), r"crown_radius_m = 0: must be > 0 m"),
        (lambda: contact.filter_power([1.0], 0.006, "dprs"), r"contact filter = 'dprs': must be one of"),
        (lambda: rc.paper_case("medium", 300), r"pad = 'medium': must be one of 'soft', 'stiff'"),
        (lambda: rc.paper_case("soft", 0), r"speed_kmh = 0: must be in \(0, 540\] km/h"),
        (lambda: rc.case("soft300"), r"case = 'soft300': must be <soft\|stiff>-<speed km/h>"),
        (lambda: rc.case("soft-300").replace(speed_mps=-3.0), r"speed_mps = -3: must be > 0 m/s"),
        (
            lambda: rc.case("soft-300").replace(roughness_offset_db=99),
            r"roughness_offset_db = 99: must be in \[-60, 40\] dB",
        ),
        (
            lambda: rc.case("soft-300").replace(kinematics="sideways"),
            r"kinematics = 'sideways': must be one of",
        ),
        (lambda: from_parameters("stiff-300", speed_kmh=-1), r"speed_kmh = -1: must be in \(0, 540\] km/h"),
        (
            lambda: track.receptance(track.Track(), [100, -5]),
            r"freqs_hz = -5: every frequency must be finite and > 0 Hz",
        ),
        (
            lambda: track.receptance(track.Track(), [100], x_force=float("nan")),
            r"x_force = nan: must be a finite number m",
        ),
        (
            lambda: track.receptance(track.Track(), [100], support="ballast"),
            r"support = 'ballast': must be one of",
        ),
        (
            lambda: freqdomain.predict(rc.case("soft-300"), [0.0, 100.0]),
            r"freqs_hz = 0: every frequency must be finite and > 0 Hz",
        ),
        (lambda: wheel.receptance(wheel.Wheel(), [100.0], speed_mps=-1), r"speed_mps = -1: must be >= 0 m/s"),
    ],
)
def test_constructor_errors_name_parameter_value_and_range(make, match):
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize(
    "argv,match",
    [
        (["predict", "--case", "stiff-3x"], "case = 'stiff-3x': must be <soft|stiff>-<speed km/h>"),
        (["predict", "--case", "soft-200", "--f-min", "-3"], "--f-min = -3: must be > 0 Hz"),
        (
            ["predict", "--case", "soft-200", "--f-min", "500", "--f-max", "100"],
            "--f-max = 100: must be > --f-min = 500 Hz",
        ),
        (["predict", "--case", "all"], "--out: required with --case all"),
        (["predict", "--bogus"], "unrecognized arguments: --bogus"),
        (
            ["predict", "--roughness-offset-db", "nan"],
            "roughness_offset_db = nan: must be a finite number dB",
        ),
        (["receptance", "--spacing", "5"], "track spacing_m = 5: must be in [0.1, 2] m"),
        (["receptance", "--pad-stiffness", "0"], "pad stiffness_npm = 0: must be in [1000, 1e+11] N/m"),
        # far beyond it the track model overflows (NaN receptances)
        (["receptance", "--pad-stiffness", "1e300"], "--pad-stiffness = 1e+300: must be <= 1e+11 N/m"),
        (["receptance", "--points", "1"], "--points = 1: must be an integer in [2, 200000]"),
        (["simulate", "--out", "x.npz", "--seconds", "0"], "--seconds = 0: must be in (0, 86400] s"),
        (["simulate", "--out", "x.txt"], "--out = 'x.txt': must be a .npz file"),
        (
            ["simulate", "--out", "x.npz", "--fs", "8000"],
            "fs_hz = 8000: too low for the band up to f_max_hz = 5000 Hz",
        ),
        (["paper", "--out", "p", "--cases", "soft-300,hard-1"], "case = 'hard-1'"),
        # bands outside the roughness's wavelengths have no level: refused, not written as -Infinity
        (
            ["predict", "--case", "soft-200", "--f-min", "1e-3", "--json", "o.json"],
            "--f-min = 0.001: at 200 km/h the rail roughness excites no band below the 25 Hz band; "
            "must be > 19.953 Hz",
        ),
        (
            ["predict", "--f-min", "4100", "--f-max", "4900"],
            "--f-min, --f-max = 4100, 4900 Hz: no 1/3-octave band centre in between (the nearest "
            "are 3981.1 and 5011.9 Hz); widen the range",
        ),
        (
            ["predict", "--case", "soft-200", "--f-max", "1e6"],
            "--f-max = 1e+06: at 200 km/h the rail roughness excites no band above the 63000 Hz band",
        ),
    ],
)
def test_cli_errors_are_one_line_with_exit_code_2(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rollnoise: error: ") and match in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_cli_exit_code_from_a_real_process(tmp_path):
    p = subprocess.run(
        [sys.executable, "-P", "-m", "rollnoise_core.cli", "predict", "--case", "x"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def test_failed_write_leaves_no_partial_file(tmp_path):
    from rollnoise_core import fileio

    target = tmp_path / "out.json"
    fileio.write_json(target, {"a": 1})
    with pytest.raises(TypeError):
        fileio.write_json(target, {"a": object()})
    assert target.read_text().strip().endswith("}") and "object" not in target.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_core_refuses_what_the_closed_forms_cannot_compute():
    """A pad or ballast stiffer than 1e11 N/m (the receptances turn NaN) and a band range without
    any 1/3-octave centre get one line each (found by benchmarks/fuzz.py)."""
    with pytest.raises(ValueError, match=r"pad stiffness_npm = 1e\+308: must be in \[1000, 1e\+11\] N/m"):
        track.Pad(1e308)
    with pytest.raises(ValueError, match=r"ballast stiffness_npm = 1e\+12: must be in"):
        track.Ballast(1e12)
    with pytest.raises(ValueError, match=r"f_lo, f_hi = 1010, 1100 Hz: no 1/3-octave band has its nominal"):
        freqdomain.predict_bands(rc.case("soft-300"), 1010.0, 1100.0)
