"""Bad user input to the node entry points: one line on stderr naming the parameter,
the value and the accepted range; exit code 2; no traceback; no output written."""

import subprocess

import pytest
import ros_helpers as H


def run(exe, *params, extra=()):
    args = [H.ros2run_resolve("rollnoise_ros", exe), *extra]
    if params:
        args.append("--ros-args")
        for p in params:
            args += ["-p", p]
    return subprocess.run(args, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    "exe,param,needle",
    [
        ("replay", "rate:=-1.0", "parameter 'rate' = -1.0 is out of range; accepted: 0.01 .. 1000.0"),
        ("replay", "rate:=fast", "parameter 'rate' = 'fast' has the wrong type; expected double"),
        ("replay", "queue_depth:=0", "parameter 'queue_depth' = 0 is out of range; accepted: 1 .. 100000"),
        (
            "record",
            "chunk_size:=10",
            "parameter 'chunk_size' = 10 is out of range; accepted: 4096 .. 67108864",
        ),
        (
            "record",
            "flush_period:=0.0",
            "parameter 'flush_period' = 0.0 is out of range; accepted: 0.05 .. 60.0",
        ),
        (
            "record",
            "executor:=multi",
            "parameter 'executor' = 'multi' is out of range; accepted: one of 'single', 'events'",
        ),
        (
            "simulator",
            "case:=foo",
            "case = 'foo': must be one of 'soft-200', 'soft-300'",  # the options spec's line
        ),
        (
            "simulator",
            "speed_kmh:=-5.0",
            "speed_kmh = -5: must be in (0, 540] km/h",
        ),
        (
            "simulator",
            "chunk_size:=0",
            "chunk_size = 0: must be an integer in [16, 65536]",
        ),
        (
            "simulator",
            "pacing:=warp",
            "parameter 'pacing' = 'warp' is out of range; accepted: one of 'realtime', 'factor', 'max'",
        ),
        (
            "simulator",
            "rate_factor:=0.0",
            "parameter 'rate_factor' = 0.0 is out of range; accepted: 0.01 .. 1000.0",
        ),
        (
            "simulator",
            "roughness_offset_db:=99.0",
            "roughness_offset_db = 99: must be in [-60, 40] dB",
        ),
        (
            "simulator",
            "fs_hz:=8000.0",
            "fs_hz = 8000: too low for the band up to f_max_hz = 5000 Hz; must be >= 12500 Hz",
        ),
        (
            "simulator",
            "train:=tram",
            "train = 'tram': must be one of 'wheelset', 'bogie', 'coach', 'short-train'",
        ),
        (
            "simulator",
            "sample_rate:=8000.0",  # the old name: refused, not ignored
            "parameter 'sample_rate' is not a parameter of this node; accepted: ack_every, ack_timeout, case",
        ),
        (
            "simulator",
            "seed:=-1",
            "seed = -1: must be an integer in [0, 9223372036854775807]",
        ),
        (
            "spectra",
            "averaging:=median",
            "parameter 'averaging' = 'median' is out of range; accepted: one of 'block', 'exponential'",
        ),
        (
            "spectra",
            "nperseg:=8",
            "parameter 'nperseg' = 8 is out of range; accepted: 16 .. 4194304 [samples]",
        ),
        (
            "spectra",
            "publish_period:=1.0",
            "parameter 'publish_period' = 1.0 is out of range; accepted: 0.02 .. 0.5 [s]",
        ),
        ("spectra", "f_max:=20.0", "parameter 'f_max' = 20.0 must be >= f_min = 50.0 [Hz]"),
    ],
)
def test_bad_parameter(exe, param, needle, tmp_path):
    other = {"record": f"output:={tmp_path / 'out'}", "replay": f"bag:={tmp_path}"}
    r = run(exe, param, *([other[exe]] if exe in other else []))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{exe}: error: {needle}"), r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_record_refuses_non_empty_output(tmp_path):
    out = tmp_path / "existing"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    r = run("record", f"output:={out}")
    assert r.returncode == 2
    assert r.stderr.strip() == f"record: error: bag output directory exists and is not empty: {out}"
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_unexpected_argument_and_missing_bag():
    r = run("replay", extra=("mybag",))
    assert r.returncode == 2 and r.stderr.strip().startswith("replay: error: unexpected argument 'mybag'")
    r = run("replay")
    assert r.returncode == 2
    assert r.stderr.strip() == "replay: error: parameter 'bag' is required: --ros-args -p bag:=PATH"


def test_replay_unknown_topic(tmp_path):
    from rollnoise_ros.bag import BagWriter

    w = BagWriter(tmp_path / "b")
    w.add_topic("/rollnoise/x", "rollnoise_interfaces/msg/VibrationChunk")
    w.close()
    r = run("replay", f"bag:={tmp_path / 'b'}", "topics:=['/nope']")
    assert r.returncode == 2
    assert (
        r.stderr.strip()
        == "replay: error: parameter 'topics': '/nope' is not in the bag (bag topics: /rollnoise/x)"
    )


def test_replay_corrupt_chunk(tmp_path):
    """A complete, indexed bag whose chunk data was damaged: CRC error, exit 2, one line."""
    from mcap.reader import make_reader

    from rollnoise_ros.bag import BagWriter

    bag = tmp_path / "c"
    w = BagWriter(bag, chunk_size=4096)
    w.add_topic("/rollnoise/x", "rollnoise_interfaces/msg/VibrationChunk")
    from rclpy.serialization import serialize_message

    from rollnoise_interfaces.msg import VibrationChunk

    for i in range(20):
        m = VibrationChunk()
        m.first_sample_index = i
        w.write("/rollnoise/x", serialize_message(m) + bytes(1000), 10**18 + i * 10**6)
    w.close()
    f = next(bag.glob("*.mcap"))
    with open(f, "rb") as fh:
        ci = sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)[2]
    data = bytearray(f.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length - 10] ^= 0xFF
    f.write_bytes(bytes(data))
    r = run("replay", f"bag:={bag}", "rate:=100.0")
    assert r.returncode == 2, (r.stdout, r.stderr)
    # the error is found while playing, after the node's "[INFO] replaying ..." log line
    lines = [x for x in r.stderr.strip().splitlines() if not x.startswith("[INFO]")]
    assert len(lines) == 1 and lines[0].startswith("replay: error: bag is corrupt:"), r.stderr
    assert "crc" in lines[0].lower()


def rollnoise(*args, env=None):
    return subprocess.run(
        [H.bindir() / "rollnoise", *map(str, args)], capture_output=True, text=True, timeout=120, env=env
    )


def one_line_error(r, prefix="rollnoise: error: "):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


@pytest.mark.parametrize(
    "args,needle",
    [
        # the options spec's one-line errors (rollnoise_core.options), the same on every surface
        (["--case", "foo"], "case = 'foo': must be one of 'soft-200', 'soft-300'"),
        (["--speed-kmh", "0"], "speed_kmh = 0: must be in (0, 540] km/h"),
        (["--speed-kmh", "-5"], "speed_kmh = -5: must be in (0, 540] km/h"),
        (["--chunk-size", "0"], "chunk_size = 0: must be an integer in [16, 65536]"),
        (["--pacing", "warp"], "argument --pacing: invalid choice: 'warp' (choose from"),
        (["--duration", "-1"], "duration_s = -1: must be in [0, 1e+07] s"),
        (["--pad-stiffness=-1e8"], "pad_stiffness_npm = -1e+08: must be in [1000, 1e+11] N/m"),
    ],
)
def test_up_bad_arguments(args, needle, tmp_path):
    out = tmp_path / "out"
    line = one_line_error(rollnoise("up", "--out", out, *args))
    assert needle in line, line
    assert not out.exists()


def test_up_refuses_existing_output(tmp_path):
    out = tmp_path / "existing"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    line = one_line_error(rollnoise("up", "--out", out))
    assert line == (
        f"rollnoise: error: --out = '{out}': exists and is not an empty directory; choose a new bag directory"
    )
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_rollnoise_replay_bad_bags(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [foreign_0.db3]\n"
    )
    trunc = tmp_path / "trunc"
    trunc.mkdir()
    (trunc / "trunc_0.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    for path, needle in (
        (tmp_path / "missing", "bag path does not exist"),
        (foreign, "storage 'sqlite3'"),
        (trunc, "truncated"),
    ):
        line = one_line_error(rollnoise("replay", "--ros-args", "-p", f"bag:={path}"), "replay: error: ")
        assert needle in line and str(path) in line, line


def _block_rclpy_env(tmp_path):
    """An environment in which `import rclpy` fails (a shadowing module on PYTHONPATH)."""
    import os

    (tmp_path / "rclpy.py").write_text("raise ImportError('No module named rclpy (blocked by the test)')\n")
    return dict(os.environ, PYTHONPATH=str(tmp_path))


def test_predict_needs_no_ros_and_ros_commands_say_so(tmp_path):
    env = _block_rclpy_env(tmp_path)
    r = rollnoise("predict", "--case", "stiff-300", "--f-max", "200", env=env)
    assert r.returncode == 0 and "stiff-300: band" in r.stdout, r.stderr
    for cmd in ("simulator", "spectra", "detector", "record", "replay"):
        line = one_line_error(rollnoise(cmd, "--ros-args", "-p", "x:=1", env=env))
        assert line.startswith("rollnoise: error: ROS 2 is not available ("), line
    line = one_line_error(rollnoise("up", "--out", tmp_path / "o", env=env))
    assert "ROS 2 is not available" in line


def test_rollnoise_cli_lists_ros_commands_and_node_help():
    r = rollnoise("--help")
    assert r.returncode == 0
    for cmd in ("predict", "receptance", "up", "simulator", "spectra", "detector", "record", "replay"):
        assert cmd in r.stdout
    r = rollnoise("simulator", "--help")
    assert r.returncode == 0 and "pacing (default 'realtime', one of 'realtime', 'factor', 'max')" in r.stdout
