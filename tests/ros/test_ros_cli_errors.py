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
        ("record", "chunk_size:=10", "parameter 'chunk_size' = 10 is out of range; accepted: 4096 .. 67108864"),
        ("record", "flush_period:=0.0", "parameter 'flush_period' = 0.0 is out of range; accepted: 0.05 .. 60.0"),
        ("record", "executor:=multi", "parameter 'executor' = 'multi' is out of range; accepted: one of 'single', 'events'"),
    ],
)
def test_bad_parameter(exe, param, needle, tmp_path):
    r = run(exe, param, f"output:={tmp_path / 'out'}" if exe == "record" else f"bag:={tmp_path}")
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
    assert r.stderr.strip() == "replay: error: parameter 'topics': '/nope' is not in the bag (bag topics: /rollnoise/x)"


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
