"""Malformed ``--ros-args`` (issue 7, item 2): every node, through ``rollnoise <node>``, the
``rollnoise-<node>`` scripts and ``python -m rollnoise_ros.<node>``, prints one line naming
the problem and exits with 2, no traceback."""

import importlib
import subprocess
import sys

import pytest
import ros_helpers as H

NODES = ("simulator", "spectra", "detector", "record", "replay")

# (ROS arguments, what the one line must say)
MISTAKES = [
    (["-p", "speed_kmh"], "cannot parse parameter override rule '-p speed_kmh'; expected -p NAME:=VALUE"),
    (
        ["-p", "rate:=[1,'a']"],
        "cannot parse parameter override rule \"-p rate:=[1,'a']\": Sequence should be",
    ),
    (["-p"], "-p at the end without a value"),
    (["--params-file", "/nonexistent.yaml"], "--params-file '/nonexistent.yaml': no such file"),
    (["-r", "foo"], "cannot parse remap rule '-r foo'; expected -r FROM:=TO"),
    (["-r", "__ns:=relative"], "Namespace not remapped to a fully qualified name (found: relative)"),
    (["-r", "__node:=bad-name"], "expected -r __node:=NAME (letters, digits and _"),
    (["--log-level", "bogus"], "cannot parse log level '--log-level bogus'"),
    (["--log-level"], "--log-level at the end without a value"),
    (["--bogus"], "unknown ROS argument(s) ['--bogus']"),
    (["-p", "use_sim_time:=maybe"], "parameter 'use_sim_time' to 'maybe' of type 'STRING', expecting"),
]


def _one_line(rc, err, node, needle):
    assert rc == 2, (rc, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{node}: error: invalid ROS arguments: "), lines[0]
    assert needle in lines[0], (needle, lines[0])
    assert "Traceback" not in err and "/project/src" not in err


@pytest.mark.parametrize("node", NODES)
@pytest.mark.parametrize("ros_args,needle", MISTAKES, ids=[" ".join(m[0]) for m in MISTAKES])
def test_malformed_ros_args_in_process(node, ros_args, needle, capfd, tmp_path):
    """The entry point's main() (what all three ways of starting a node call)."""
    module = importlib.import_module(f"rollnoise_ros.nodes.{node}")
    capfd.readouterr()
    rc = module.main([node, "--ros-args", *ros_args])
    out, err = capfd.readouterr()
    _one_line(rc, err, node, needle)


def test_bad_params_file_contents(capfd, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [b\n")
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("/rollnoise/replay:\n  ros__parameters:\n    rate: fast\n")
    from rollnoise_ros.nodes import replay

    capfd.readouterr()
    assert replay.main(["replay", "--ros-args", "--params-file", str(bad)]) == 2
    line = capfd.readouterr().err.strip()
    assert line.startswith(f"replay: error: invalid ROS arguments: --params-file '{bad}' is not a valid")
    assert len(line.splitlines()) == 1
    # a well-formed file with a bad value is checked like -p
    assert replay.main(["replay", "--ros-args", "--params-file", str(wrong)]) == 2
    assert capfd.readouterr().err.strip() == (
        "replay: error: parameter 'rate' = 'fast' has the wrong type; expected double in 0.01 .. 1000.0"
    )


def _entry(form: str, node: str) -> list:
    if form == "rollnoise":
        return [H.bindir() / "rollnoise", node]
    if form == "script":
        return [H.bindir() / f"rollnoise-{node}"]
    return [sys.executable, "-P", "-m", f"rollnoise_ros.nodes.{node}"]  # -P: the installed code


@pytest.mark.parametrize("form", ("rollnoise", "script", "python -m"))
@pytest.mark.parametrize("node", NODES)
def test_malformed_ros_args_every_entry_point(form, node):
    """As processes, one mistake per (entry point, node), rotating through the list."""
    i = (NODES.index(node) * 3 + ("rollnoise", "script", "python -m").index(form)) % len(MISTAKES)
    ros_args, needle = MISTAKES[i]
    r = subprocess.run(
        [*_entry(form, node), "--ros-args", *ros_args], capture_output=True, text=True, timeout=60
    )
    _one_line(r.returncode, r.stderr, node, needle)
    assert r.stdout == ""


@pytest.mark.parametrize(
    "params,needle",
    [
        (
            ["-p", "axlebox_channels:=['measured/a']", "-p", "wild_channels:=['measured/a']"],
            "a channel is named twice",
        ),
        (["-p", "wild_channels:=['']"], "parameter 'wild_channels': '' is not a channel of wheel_load"),
        (
            ["-p", "axlebox_channels:=['wheelset_0/contact_force']"],
            "'wheelset_0/contact_force' is not a channel of axlebox_acceleration",
        ),
        (["-p", "start_s:=-1.0"], "parameter 'start_s' = -1.0"),
        (["-p", "pending_max:=0"], "parameter 'pending_max' = 0"),
    ],
)
def test_detector_usage_errors(params, needle, capfd):
    """Bad detector parameters: one line naming the parameter, exit 2."""
    from rollnoise_ros.nodes import detector

    capfd.readouterr()
    rc = detector.main(["detector", "--ros-args", *params])
    err = capfd.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("detector: error: "), err
    assert needle in err, err
