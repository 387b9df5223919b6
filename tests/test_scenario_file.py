"""Scenario files (rollnoise_core.scenario_file): what a file builds, one-line errors, the CLI."""

from pathlib import Path

import numpy as np
import pytest

from rollnoise_core import scenario_file, train
from rollnoise_core.cli import main
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import Measurement, TracksideSensor

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_file_builds_the_same_scenario_as_the_api(tmp_path):
    p = _write(
        tmp_path,
        """
case: soft-200
speed_kmh: 150
pad_stiffness_npm: 3.0e8
roughness_offset_db: -6
preload_n: 70000
train: bogie
sensors:
  - {name: mid, x_m: 30.2475}
  - {name: wild, x_m: 33.0, shear_gauges_m: [32.8, 33.1]}
measurements:
  - {name: acc, channel: trackside/mid/rail_acceleration, fs_hz: 10000, noise_density: 1.0e-3, seed: 4}
""",
        "bogie-150.yaml",
    )
    got = scenario_file.load(p)
    base = from_parameters("soft-200", 150.0, 3.0e8, -6.0)
    want = base.replace(
        name="bogie-150",
        preload_n=70000.0,
        train=train.preset("bogie", base.wheel, 70000.0),
        sensors=(TracksideSensor("mid", 30.2475), TracksideSensor("wild", 33.0, (32.8, 33.1))),
        measurements=(Measurement("acc", "trackside/mid/rail_acceleration", 10000.0, 1.0e-3, seed=4),),
    )
    assert got == want
    assert got.to_dict() == want.to_dict()


def test_explicit_wheelsets_keep_their_own_preload(tmp_path):
    p = _write(
        tmp_path, "preload_n: 60000\ntrain:\n  - {offset_m: 0}\n  - {offset_m: 2.5, preload_n: 80000}\n"
    )
    s = scenario_file.load(p)
    assert [w.offset_m for w in s.wheelsets] == [0.0, 2.5]
    assert [w.preload_n for w in s.wheelsets] == [60000.0, 80000.0]


def test_a_freight_preset_carries_its_own_load_unless_the_file_gives_one(tmp_path):
    own = scenario_file.load(_write(tmp_path, "train: freight-20\n"))
    assert own.preload_n == pytest.approx(train.FREIGHT_WHEEL_LOAD_N) and len(own.wheelsets) == 80
    assert {w.preload_n for w in own.wheelsets} == {own.preload_n}
    given = scenario_file.load(_write(tmp_path, "preload_n: 100000\ntrain: freight-20\n"))
    assert given.preload_n == 100000.0 and {w.preload_n for w in given.wheelsets} == {100000.0}
    coach = scenario_file.load(_write(tmp_path, "train: eight-car\n"))
    assert coach.preload_n == 65000.0 and len(coach.wheelsets) == 32


@pytest.mark.parametrize(
    "path", sorted(p for p in EXAMPLES.glob("*.yaml") if not p.name.startswith("sweep")), ids=lambda p: p.name
)
def test_example_files_load(path):
    """Every scenario example loads (sweep-*.yaml are sweep files: tests/test_sweep.py)."""
    s = scenario_file.load(path)
    assert s.name == path.stem or s.name
    assert s.to_dict()["__type__"] == "Scenario"


@pytest.mark.parametrize(
    "text, words",
    [
        ("speed: 200\n", ["'speed'", "not allowed", "speed_kmh"]),
        ("wheels: often\n", ["wheels", "'often'", "'seen'"]),
        ("coupling_reach_m: 0.5\n", ["coupling_reach_m", "0.5", "[1, 5000] m"]),
        ("speed_kmh: -5\n", ["speed", "-5"]),
        ("case: stiff-301\n", ["case", "stiff-301", "stiff-300"]),
        ("train: tram\n", ["train", "tram", "coach"]),
        ("sensors:\n  - {name: a}\n", ["sensors[0]", "'x_m'", "missing"]),
        ("sensors:\n  - {name: a, x_m: 3, gauge: 1}\n", ["sensors[0]", "'gauge'", "shear_gauges_m"]),
        ("sensors: {name: a}\n", ["sensors", "list"]),
        ("measurements:\n  - {name: m, channel: wheelset_0/contact_force, fs_hz: -1}\n", ["fs_hz", "-1"]),
        ("measurements:\n  - {name: m, channel: x, fs_hz: 100}\n", ["channel", "'x'", "trackside/<sensor>"]),
        ("train:\n  - {offset_m: 0, wheels: big}\n", ["train[0]", "'wheels'", "offset_m"]),
        ("train:\n  - {offset_m: 0, wheel: {radius_m: 9}}\n", ["wheel radius_m", "9", "[0.1, 2] m"]),
        ("track: {rail: 52E1}\n", ["track.rail", "520", "60E1"]),
        ("track: {rail: {section: 60E1, width_m: 1}}\n", ["track.rail", "'width_m'", "inertia_m4"]),
        (
            "track: {pad: {static_stiffness_npm: 2.0e8, dynamic_stiffness_npm: 1.0e8}}\n",
            ["static_stiffness_npm", "2e+08", "below the dynamic"],
        ),
        ("track: {pad: {stiffness_npm: 1.0e8, static_stiffness_npm: 5.0e7}}\n", ["track.pad", "datasheet"]),
        ("track: {form: floating}\n", ["track.form", "'floating'", "'slab'"]),
        ("track: {spacing_m: 5}\n", ["spacing_m", "5", "[0.1, 2] m"]),
        ("track: {damping: none}\n", ["track.damping", "'none'", "'causal'"]),
        (
            "pad_stiffness_npm: 1.0e8\ntrack: {pad: {stiffness_npm: 2.0e8}}\n",
            ["pad_stiffness_npm and track.pad"],
        ),
        ("wheel: {modes: fancy}\n", ["wheel.modes", "'fancy'", "estimated-920"]),
        ("wheel: {mass_kg: 500}\n", ["wheel", "'mass_kg'", "unsprung_mass_kg"]),
        ("wheel_roughness: rusty\n", ["wheel_roughness", "'rusty'", "disc-braked"]),
        ("wheel_roughness: {csv: nope.csv}\n", ["wheel_roughness.csv", "cannot be read"]),
        ("wheel_roughness: {preset: disc-braked, offset_db: 99}\n", ["offset_db", "99", "[-60, 40] dB"]),
        ("pad_stiffness_npm: 'big'\n", ["pad", "'big'", "finite number"]),
        ("case: [\n", ["not valid YAML", "line"]),
        ("- 1\n- 2\n", ["must be a mapping"]),
    ],
)
def test_bad_files_get_one_line(tmp_path, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(scenario_file.ScenarioFileError) as e:
        scenario_file.load(p)
    msg = str(e.value)
    assert "\n" not in msg and str(p) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_track_wheel_and_wheel_roughness_sections(tmp_path):
    """The sections of docs/scenarios.md §2 build the track, the wheels and the combined
    roughness they say; a CSV roughness is read relative to the file."""
    (tmp_path / "wheel.csv").write_text("# measured\nwavelength_m,level_db\n0.1,3.0\n0.05,5.0\n0.02,-2.0\n")
    s = scenario_file.load(
        _write(
            tmp_path,
            "case: soft-200\ntrack:\n  form: slab\n  rail: 54E1\n"
            "  pad: {static_stiffness_npm: 1.2e8, dynamic_stiffness_npm: 2.0e8, test_frequency_hz: 10}\n"
            "  spacing_m: 0.6\n  ballast: {stiffness_npm: 6.0e7}\n"
            "wheel: {radius_m: 0.42, unsprung_mass_kg: 550, modes: rigid}\n"
            "wheel_roughness: {csv: wheel.csv, offset_db: 2}\n"
            "train:\n  - {offset_m: 0}\n  - {offset_m: 2.5, wheel: {radius_m: 0.40}}\n",
        )
    )
    tr = s.track
    assert (tr.form, tr.rail.name, tr.spacing_m, tr.ballast.stiffness_npm) == ("slab", "54E1", 0.6, 6e7)
    assert (tr.pad.static_stiffness_npm, tr.pad.stiffness_npm, tr.pad.test_frequency_hz) == (1.2e8, 2e8, 10)
    assert tr.pad.loss_factor == from_parameters("soft-200").track.pad.loss_factor
    assert (s.wheel.radius_m, s.wheel.mass_kg, s.wheel.modes) == (0.42, 550, ())
    assert [w.wheel.radius_m for w in s.wheelsets] == [0.42, 0.40]
    assert np.allclose(s.wheel_roughness.levels_db, [5.0, 7.0, 0.0])  # 10, 20, 50 cycles/m, +2 dB
    both = 10 * np.log10(10 ** (np.array(s.roughness.levels_db) / 10))
    rail = s.rail_roughness.offset(s.roughness_offset_db)
    k = list(np.round(10 * np.log10(rail.wavenumbers_cpm))).index(13)  # the 5 cm band
    j = list(np.round(10 * np.log10(s.roughness.wavenumbers_cpm))).index(13)
    assert both[j] == pytest.approx(10 * np.log10(10 ** (rail.levels_db[k] / 10) + 10**0.7), abs=1e-9)
    yaml_number = scenario_file.load(_write(tmp_path, "track: {rail: 49E1}\n", "n.yaml"))
    assert yaml_number.track.rail.name == "49E1"  # YAML read 49E1 as 490.0


def test_wheel_roughness_presets_are_the_cnossos_spectra():
    from rollnoise_core import roughness

    cast = roughness.wheel_roughness("tread-braked-cast-iron")
    disc = roughness.wheel_roughness("disc-braked")
    assert roughness.wheel_roughness("smooth") is None
    assert len(cast.levels_db) == len(disc.levels_db) == 35
    lam = cast.wavelengths_m
    assert lam.max() == pytest.approx(10**0.3, rel=1e-12) and lam.min() == pytest.approx(10**-3.1, rel=1e-12)
    peak = lam[np.argmax(cast.levels_db)]
    assert peak == pytest.approx(0.05, rel=0.01) and max(cast.levels_db) == pytest.approx(11.11)
    assert np.mean(disc.levels_db) < np.mean(cast.levels_db)


def test_missing_file_gets_one_line(tmp_path):
    with pytest.raises(scenario_file.ScenarioFileError, match="cannot be read"):
        scenario_file.load(tmp_path / "nope.yaml")


def test_cli_bad_file_exits_2_without_traceback(tmp_path, capsys):
    p = _write(tmp_path, "speed_kmh: 9999\n")
    out = tmp_path / "o.npz"
    assert main(["simulate", "--scenario", str(p), "--seconds", "0.01", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "speed" in err[0] and "9999" in err[0] and "Traceback" not in err[0]
    assert not out.exists()
    assert main(["simulate", "--scenario", str(p), "--case", "soft-300", "--out", str(out)]) == 2


def test_cli_simulate_writes_the_sensor_streams(tmp_path):
    out = tmp_path / "w.npz"
    seconds, fs = 0.25, 25600.0
    args = ["simulate", "--scenario", str(EXAMPLES / "wheelset.yaml"), "--seconds", str(seconds)]
    assert main([*args, "--fs", str(fs), "--out", str(out)]) == 0
    with np.load(out) as z:
        n = int(seconds * fs)
        assert z["wheelset_0/contact_force"].shape == (n,)
        stage = float(z["trackside/midspan/fs_hz"])
        assert stage == fs / 2
        for q in ("rail_displacement", "rail_velocity", "rail_acceleration"):
            x = z[f"trackside/midspan/{q}"]
            # the stage runs behind the engine by its filter delay, never ahead of it
            assert n * stage / fs - 64 <= x.size <= n * stage / fs
            assert np.isfinite(x).all()
        assert list(z["trackside/midspan/units"]) == ["m", "m/s", "m/s^2"]


def test_support_faults_in_a_file_and_their_one_line_errors(tmp_path):
    """``support_faults:`` (the voided-sleeper example) and a bad entry's error."""
    from rollnoise_core.supportfaults import VoidedSleeper

    s = scenario_file.load(EXAMPLES / "voided-sleeper.yaml")
    assert s.support_faults == tuple(VoidedSleeper(n, 1e-3) for n in (80, 81, 82))
    bad = tmp_path / "bad.yaml"
    bad.write_text("support_faults:\n  - {type: voided_sleeper, support: 3, gap_m: 0.5}\n")
    with pytest.raises(
        scenario_file.ScenarioFileError, match=r"support_faults\[0\]: voided_sleeper gap_m = 0.5"
    ):
        scenario_file.load(bad)
    bad.write_text("support_faults:\n  - {type: loose_bolt, support: 3}\n")
    with pytest.raises(
        scenario_file.ScenarioFileError, match=r"type = 'loose_bolt': must be one of voided_sl"
    ):
        scenario_file.load(bad)
