"""The options spec: each simulator option declared once, and every surface generated from it
refuses a bad value with the option's own one-line error."""

import pytest

from rollnoise_core import case, cli, options, scenario_file, sweep
from rollnoise_core.timedomain import Simulator
from rollnoise_ros.params import check_value
from rollnoise_ros.simulation import PARAMS

#: (option, a bad value, the one line every surface gives)
BAD = [
    ("speed_kmh", 600.0, "speed_kmh = 600: must be in (0, 540] km/h"),
    ("roughness_offset_db", 55.0, "roughness_offset_db = 55: must be in [-60, 40] dB"),
    ("fs_hz", 1000.0, "fs_hz = 1000: must be in [4000, 409600] Hz"),
    ("seed", -3, "seed = -3: must be an integer in [0, 9223372036854775807]"),
    ("chunk_size", 8, "chunk_size = 8: must be an integer in [16, 65536]"),
    ("case", "soft-250", "case = 'soft-250': must be one of 'soft-200', 'soft-300'"),
]


@pytest.mark.parametrize("name, value, line", BAD, ids=[b[0] for b in BAD])
def test_the_spec_and_the_node_parameter_give_the_same_line(name, value, line):
    with pytest.raises(ValueError) as e:
        options.check(name, value)
    assert str(e.value).startswith(line) and "\n" not in str(e.value)
    param = {p.name: p for p in PARAMS}[name]
    with pytest.raises(ValueError) as e2:
        check_value(param, value)
    assert str(e2.value) == str(e.value)


@pytest.mark.parametrize("name, value, line", [b for b in BAD if b[0] in options.SCENARIO_KEYS])
def test_scenario_file_keys_give_the_same_line(name, value, line):
    with pytest.raises(ValueError) as e:
        scenario_file.parse({name: value}, source="s.yaml")
    assert str(e.value).startswith(f"s.yaml: {line}")


@pytest.mark.parametrize("name, value, line", [b for b in BAD if b[0] in ("fs_hz", "chunk_size")])
def test_sweep_run_options_give_the_same_line(name, value, line):
    data = {"base": {"case": "stiff-300"}, "duration_s": 2.0, name: value, "parameters": {}}
    with pytest.raises(ValueError) as e:
        sweep.parse(data, source="w.yaml")
    assert line in str(e.value) and "\n" not in str(e.value)


def test_cli_flags_come_from_the_spec_and_give_the_same_line(tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert cli.main(["simulate", "--out", str(out), "--fs-hz", "1000"]) == 2
    assert "fs_hz = 1000: must be in [4000, 409600] Hz" in capsys.readouterr().err
    assert cli.main(["simulate", "--out", str(out), "--fs", "1000"]) == 2  # the old spelling
    assert "fs_hz = 1000: must be in [4000, 409600] Hz" in capsys.readouterr().err
    assert not out.exists()
    help_text = cli.build_parser()._subparsers._group_actions[0].choices["simulate"].format_help()
    assert "--fs-hz FS_HZ, --fs FS_HZ" in help_text and "[4000, 409600] Hz" in help_text


def test_the_simulator_checks_through_the_spec():
    with pytest.raises(ValueError, match=r"^fs_hz = 1000: must be in \[4000, 409600\] Hz$"):
        Simulator(case("stiff-300"), fs_hz=1000.0)
    with pytest.raises(ValueError, match=r"^seed = None: must be an integer"):
        Simulator(case("stiff-300"), seed=None)


def test_optional_options_pass_none_and_the_others_refuse_it():
    assert options.check("speed_kmh", None) is None and options.check("pad_stiffness_npm", None) is None
    with pytest.raises(ValueError, match="fs_hz = None: must be a finite number"):
        options.check("fs_hz", None)
