"""Bag format, validation and recovery without ROS processes (rollnoise_ros.bag)."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as H
import yaml

from rollnoise_ros.bag import (
    BagDamaged,
    BagError,
    BagExists,
    BagMetadataError,
    BagNotFound,
    BagTruncated,
    BagUnsupported,
    BagWriter,
    message_definition,
    open_bag,
    parse_qos_profiles,
    recover,
    verify,
)

VC = "rollnoise_interfaces/msg/VibrationChunk"
QOS = [
    {
        "history": "unknown",
        "depth": 0,
        "reliability": "reliable",
        "durability": "volatile",
        "deadline": {"sec": 9223372036, "nsec": 854775807},
        "lifespan": {"sec": 9223372036, "nsec": 854775807},
        "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False,
    }
]


def payload(i: int, size=3000) -> bytes:
    return np.random.default_rng(i).integers(0, 256, size, dtype=np.uint8).tobytes()


def write_bag(path: Path, n=60, chunk_size=8192, topics=("/rollnoise/a", "/rollnoise/b")):
    w = BagWriter(path, chunk_size=chunk_size)
    for t in topics:
        w.add_topic(t, VC, QOS, "RIHS01_" + "0" * 64)
    for i in range(n):
        t = topics[i % len(topics)]
        w.write(t, payload(i), 10**18 + i * 10**6, 10**18 + i * 10**6 - 500)
    w.close()
    return w


def mcap_file(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def test_writer_reader_round_trip(tmp_path):
    bag = tmp_path / "b"
    write_bag(bag)
    assert sorted(p.name for p in bag.iterdir()) == ["b_0.mcap", "metadata.yaml"]
    r = open_bag(bag)
    assert r.message_count == 60
    assert {t: i.message_count for t, i in r.topics.items()} == {"/rollnoise/a": 30, "/rollnoise/b": 30}
    msgs = list(r.messages())
    assert [m.data for m in msgs] == [payload(i) for i in range(60)]
    assert [m.log_time_ns for m in msgs] == [10**18 + i * 10**6 for i in range(60)]
    # the publish (source) time, which the rosbags writer cannot write, read with mcap
    from mcap.reader import make_reader

    with open(mcap_file(bag), "rb") as fh:
        got = [(m.log_time, m.publish_time) for _, _, m in make_reader(fh).iter_messages(log_time_order=True)]
    assert got == [(10**18 + i * 10**6, 10**18 + i * 10**6 - 500) for i in range(60)]
    assert r.topics["/rollnoise/a"].offered_qos_profiles == QOS
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["duration"]["nanoseconds"] == 59 * 10**6
    assert info["starting_time"]["nanoseconds_since_epoch"] == 10**18
    # only some topics
    assert len(list(r.messages(["/rollnoise/b"]))) == 30


def test_refuses_to_overwrite(tmp_path):
    bag = tmp_path / "b"
    write_bag(bag, n=2)
    with pytest.raises(BagError, match="exists and is not empty"):
        BagWriter(bag)
    (tmp_path / "f").write_text("x")
    with pytest.raises(BagError, match="not a directory"):
        BagWriter(tmp_path / "f")


def test_flush_ends_a_chunk(tmp_path):
    from mcap.reader import make_reader

    w = BagWriter(tmp_path / "f", chunk_size=10**6)
    w.add_topic("/x", VC)
    for i in range(5):
        w.write("/x", payload(i, 100), i)
        w.flush()
    w.flush()  # nothing new: no empty chunk
    w.close()
    with open(mcap_file(tmp_path / "f"), "rb") as fh:
        assert len(make_reader(fh).get_summary().chunk_indexes) == 5


def chunk_ends(bag: Path):
    """[(end offset of chunk record, number of messages up to and including it)], read with mcap."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    ends, total = [], 0
    with open(mcap_file(bag), "rb") as fh:
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                total += sum(isinstance(r, Message) for r in breakup_chunk(rec))
                ends.append((fh.tell(), total))
    return ends


def expected_after_cut(ends, cut):
    return max([n for end, n in ends if end <= cut], default=0)


def test_recover_after_truncation_keeps_exactly_the_complete_chunks(tmp_path):
    src = tmp_path / "src"
    write_bag(src, n=60, chunk_size=8192)
    ends = chunk_ends(src)
    assert len(ends) >= 10
    data = mcap_file(src).read_bytes()
    cuts = sorted(
        {
            ends[0][0] - 1,
            ends[0][0],
            ends[0][0] + 5,
            ends[3][0] + 1,
            ends[5][0] - 100,
            ends[-1][0],
            ends[-1][0] + 3,
            len(data) - 20,
            100,
        }
    )
    for cut in cuts:
        bag = tmp_path / f"cut{cut}" / "src"
        bag.mkdir(parents=True)
        (bag / "src_0.mcap").write_bytes(data[:cut])  # no metadata.yaml: like a SIGKILL
        with pytest.raises(BagError, match="truncated"):
            open_bag(bag)
        res = recover(bag)
        n = expected_after_cut(ends, cut)
        assert res.message_count == n, cut
        r = open_bag(bag)
        assert r.message_count == n
        got = [m.data for m in r.messages()]
        assert got == [payload(i) for i in range(n)]
        assert (bag / "src_0.mcap.orig").read_bytes() == data[:cut]
        assert yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
            "custom_data"
        ]["recovered"].startswith("rollnoise-bag recover")


def damage(bag: Path, chunk_no: int, truncate_at=None):
    """Flip a byte inside the payload of chunk ``chunk_no`` (0-based): its CRC fails."""
    ends = chunk_ends(bag)
    f = mcap_file(bag)
    data = bytearray(f.read_bytes())
    data[ends[chunk_no - 1][0] + 200 if chunk_no else 200] ^= 0xFF
    f.write_bytes(bytes(data[:truncate_at] if truncate_at else data))
    return ends


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(tmp_path):
    """Truncated and damaged: every intact chunk before and after the damaged one is kept."""
    bag = tmp_path / "d"
    write_bag(bag, n=60, chunk_size=8192)
    ends = chunk_ends(bag)
    ends = damage(bag, 4, truncate_at=ends[-1][0] + 10)
    (bag / "metadata.yaml").unlink()
    res = recover(bag, backup=False)
    lost = range(ends[3][1], ends[4][1])  # the messages of chunk 4
    assert res.damage.damaged_chunks == 1 and res.damage.damaged_messages == len(lost)
    assert res.message_count == 60 - len(lost) and res.dropped_bytes == 10
    t = [10**18 + i * 10**6 for i in lost]
    assert res.damage.damaged_span_ns == (t[0], t[-1])
    assert not list(bag.glob("*.orig"))
    r = open_bag(bag)
    assert [m.data for m in r.messages()] == [payload(i) for i in range(60) if i not in lost]
    assert all(d.ok for d in verify(bag))


def test_complete_bag_with_a_crc_damaged_chunk(tmp_path):
    """The issue's case: complete and indexed, one chunk damaged. info reports it (exit 2,
    one line), recover keeps every other chunk and says what it dropped."""
    bag = tmp_path / "crc"
    write_bag(bag, n=60, chunk_size=8192)
    ends = damage(bag, 2)
    lost = range(ends[1][1], ends[2][1])
    assert open_bag(bag).message_count == 60  # the index alone looks fine
    exe = H.bindir() / "rollnoise-bag"
    r = subprocess.run([exe, "info", bag], capture_output=True, text=True)
    assert r.returncode == 2 and "messages:  60" in r.stdout, (r.stdout, r.stderr)
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith(f"rollnoise-bag: error: bag is damaged: {bag}")
    assert f"1 damaged chunk(s) ({len(lost)} messages, log time 0.0{lost[0]:02d}-0.0{lost[-1]:02d} s" in line
    assert f"rollnoise-bag recover {bag}" in line
    r = subprocess.run([exe, "recover", bag], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"recovered {60 - len(lost)} messages" in r.stdout and f"({len(lost)} messages," in r.stdout
    got = open_bag(bag)
    assert [m.data for m in got.messages()] == [payload(i) for i in range(60) if i not in lost]
    assert got.topics["/rollnoise/a"].offered_qos_profiles == QOS
    assert got.topics["/rollnoise/a"].type_description_hash == "RIHS01_" + "0" * 64
    r = subprocess.run([exe, "info", bag], capture_output=True, text=True)
    assert r.returncode == 0 and "no damage" in r.stdout
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert f"({len(lost)} messages" in meta["custom_data"]["recovered"]


@pytest.mark.parametrize("text", ["rosbag2_bagfile_information: [\n", "- just\n- a list\n", "42\n"])
def test_recover_rebuilds_a_broken_metadata_yaml(tmp_path, text):
    bag = tmp_path / "m"
    write_bag(bag, n=10)
    before = mcap_file(bag).read_bytes()
    (bag / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match="rebuild it with: rollnoise-bag recover"):
        open_bag(bag)
    res = recover(bag)
    assert res.already_complete and res.metadata_rebuilt
    r = open_bag(bag)
    assert r.message_count == 10 and r.topics["/rollnoise/b"].message_count == 5
    assert r.topics["/rollnoise/b"].offered_qos_profiles == QOS
    assert mcap_file(bag).read_bytes() == before


@pytest.mark.parametrize(
    "profile,encoding,needle",
    [
        ("", "cdr", "profile of .* is '', expected 'ros2'"),
        ("ros2", "json", "encoding 'json', expected 'cdr'"),
    ],
)
def test_recover_refuses_a_foreign_mcap_as_info_does(tmp_path, profile, encoding, needle):
    bag = tmp_path / "f"
    bag.mkdir()
    f = bag / "f_0.mcap"
    write_foreign_mcap(f, profile=profile, encoding=encoding)
    before = f.read_bytes()
    with pytest.raises(BagError, match=needle) as by_info:
        open_bag(bag)
    with pytest.raises(BagError, match=needle) as by_recover:
        recover(bag)
    assert str(by_recover.value) == str(by_info.value)
    assert sorted(x.name for x in bag.iterdir()) == ["f_0.mcap"] and f.read_bytes() == before


def test_recover_streams_with_bounded_memory(tmp_path):
    """A 24 MB truncated bag is recovered with a few MB of Python memory (one chunk at a
    time), not a list of every message."""
    import tracemalloc

    bag = tmp_path / "big"
    w = BagWriter(bag, chunk_size=256 * 1024)
    w.add_topic("/rollnoise/a", VC, QOS)
    blob = payload(1, 8000)
    for i in range(3000):
        w.write("/rollnoise/a", blob, 10**18 + i * 10**6)
    w.close()
    f = mcap_file(bag)
    size = f.stat().st_size
    f.write_bytes(f.read_bytes()[: size - 5000])
    (bag / "metadata.yaml").unlink()
    tracemalloc.start()
    try:
        res = recover(bag, backup=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert size > 24e6 and res.message_count > 2900
    assert peak < 4e6, peak


def test_recover_complete_bag_is_noop_and_rebuilds_missing_metadata(tmp_path):
    bag = tmp_path / "c"
    write_bag(bag, n=10)
    before = mcap_file(bag).read_bytes()
    res = recover(bag)
    assert res.already_complete and res.message_count == 10
    (bag / "metadata.yaml").unlink()
    res = recover(bag)
    assert res.already_complete and (bag / "metadata.yaml").exists()
    assert open_bag(bag).message_count == 10
    assert mcap_file(bag).read_bytes() == before


def write_foreign_mcap(path: Path, profile="", encoding="cdr"):
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile=profile, library="test")
        sid = w.register_schema("x/msg/Y", "ros2msg", b"int32 a")
        cid = w.register_channel("/t", encoding, sid)
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x01\x00\x00\x00", 1)
        w.finish()


def test_open_bag_errors(tmp_path):
    cases = {}
    cases["missing"] = (tmp_path / "nope", "bag path does not exist")
    txt = tmp_path / "notes.txt"
    txt.write_text("hello\n")
    cases["text file"] = (txt, "not an MCAP file")
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    cases["empty dir"] = (empty_dir, "no metadata.yaml and no .mcap")
    sq = tmp_path / "sqlite"
    sq.mkdir()
    (sq / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [sqlite_0.db3]\n"
    )
    cases["sqlite3 bag"] = (sq, "storage 'sqlite3'")
    other = tmp_path / "other"
    other.mkdir()
    (other / "metadata.yaml").write_text("just: some yaml\n")
    cases["other yaml"] = (other, "no 'rosbag2_bagfile_information'")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    cases["broken yaml"] = (broken, "cannot read")
    prof = tmp_path / "plain.mcap"
    write_foreign_mcap(prof, profile="")
    cases["no ros2 profile"] = (prof, "profile of .* is '', expected 'ros2'")
    js = tmp_path / "json.mcap"
    write_foreign_mcap(js, profile="ros2", encoding="json")
    cases["json encoding"] = (js, "message encoding 'json', expected 'cdr'")
    ros1 = tmp_path / "old.bag"
    ros1.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    cases["ros1 bag"] = (ros1, "not an MCAP file")
    zero = tmp_path / "zero.mcap"
    zero.write_bytes(b"")
    cases["empty mcap"] = (zero, "is empty")
    lost = tmp_path / "lost"
    write_bag(lost, n=2)
    mcap_file(lost).unlink()
    cases["file missing"] = (lost, "listed in metadata.yaml is missing")
    for what, (path, pattern) in cases.items():
        with pytest.raises(BagError, match=pattern) as e:
            open_bag(path)
        assert "\n" not in str(e.value), what


def test_single_complete_mcap_without_metadata_is_accepted(tmp_path):
    bag = tmp_path / "s"
    write_bag(bag, n=4)
    (bag / "metadata.yaml").unlink()
    assert open_bag(bag).message_count == 4
    assert open_bag(mcap_file(bag)).message_count == 4


def test_message_definition_is_rosbag2_style():
    enc, text = message_definition(VC)
    assert enc == "ros2msg"
    own = (
        Path(os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)[0])
        / "share"
        / "rollnoise_interfaces"
        / "msg"
        / "VibrationChunk.msg"
    ).read_text()
    assert text.startswith(own)
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert message_definition("nope_msgs/msg/Missing") == ("unknown", "")
    assert message_definition("garbage") == ("unknown", "")


def test_qos_profiles_v8_integers_become_v9_strings():
    v8 = (
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline: {sec: 0, nsec: 0}\n"
        "  lifespan: {sec: 0, nsec: 0}\n  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
        "  avoid_ros_namespace_conventions: false\n"
    )
    q = parse_qos_profiles(v8)[0]
    assert (q["history"], q["reliability"], q["durability"], q["liveliness"]) == (
        "unknown",
        "reliable",
        "transient_local",
        "automatic",
    )
    assert parse_qos_profiles(QOS) == QOS
    assert parse_qos_profiles("") == []


def test_bagtool_cli(tmp_path):
    bag = tmp_path / "t"
    write_bag(bag, n=6)
    exe = H.bindir() / "rollnoise-bag"
    r = subprocess.run([exe, "info", bag], capture_output=True, text=True)
    assert r.returncode == 0 and "messages:  6" in r.stdout and "/rollnoise/a" in r.stdout
    r = subprocess.run([exe, "info", tmp_path / "missing"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip() == f"rollnoise-bag: error: bag path does not exist: {tmp_path / 'missing'}"
    r = subprocess.run([exe, "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    (bag / "metadata.yaml").unlink()
    f = mcap_file(bag)
    f.write_bytes(f.read_bytes()[:-200])
    r = subprocess.run([exe, "info", bag], capture_output=True, text=True)
    assert r.returncode == 2 and "rollnoise-bag recover" in r.stderr
    r = subprocess.run([exe, "recover", bag], capture_output=True, text=True)
    assert r.returncode == 0 and "recovered 6 messages" in r.stdout, r.stdout + r.stderr
    # python -m entry works too
    r = subprocess.run(
        [H.py("-m", "rollnoise_ros.bagtool")[0], "-m", "rollnoise_ros.bagtool", "info", bag],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "messages:  6" in r.stdout


# ------------------------------------------------------------------------ typed errors


def one_line(exc: BaseException, path: Path) -> str:
    """The error's text, checked to be one line that names ``path`` (also its ``path``)."""
    text = str(exc)
    assert "\n" not in text and str(path) in text, text
    assert exc.path == path, (exc.path, path)
    return text


def test_missing_bag_is_bag_not_found(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(BagNotFound) as e:
        open_bag(missing)
    assert one_line(e.value, missing) == f"bag path does not exist: {missing}"
    with pytest.raises(BagNotFound) as e:
        recover(missing)
    one_line(e.value, missing)
    with pytest.raises(BagNotFound) as e:
        verify(missing)
    one_line(e.value, missing)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagNotFound) as e:
        open_bag(empty)
    one_line(e.value, empty)
    with pytest.raises(BagNotFound) as e:  # nothing to recover
        recover(empty)
    one_line(e.value, empty)
    lost = tmp_path / "lost"
    write_bag(lost, n=2)
    f = mcap_file(lost)
    f.unlink()
    with pytest.raises(BagNotFound) as e:  # the file metadata.yaml lists
        open_bag(lost)
    one_line(e.value, f)


@pytest.mark.parametrize("text", ["rosbag2_bagfile_information: [\n", "just: some yaml\n"])
def test_broken_metadata_yaml_is_bag_metadata_error_and_recover_rebuilds_it(tmp_path, text):
    bag = tmp_path / "m"
    write_bag(bag, n=6)
    meta = bag / "metadata.yaml"
    meta.write_text(text)
    with pytest.raises(BagMetadataError) as e:
        open_bag(bag)
    assert f"rebuild it with: rollnoise-bag recover {bag}" in one_line(e.value, meta)
    res = recover(bag)  # the error recover repairs: caught by its type
    assert res.already_complete and res.metadata_rebuilt
    assert open_bag(bag).message_count == 6
    assert sorted(x.name for x in bag.iterdir()) == ["m_0.mcap", "metadata.yaml"]  # no temporary left


def test_recover_refuses_an_unsupported_storage_by_type(tmp_path):
    """metadata.yaml of another storage: not a broken metadata.yaml to rebuild, but a bag that
    recover does not handle (before the typed errors this was told apart by its text)."""
    bag = tmp_path / "sq"
    write_bag(bag, n=2)
    meta = bag / "metadata.yaml"
    meta.write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [sq_0.db3]\n"
    )
    before = meta.read_bytes()
    for fn in (open_bag, recover):
        with pytest.raises(BagUnsupported) as e:
            fn(bag)
        assert "storage 'sqlite3'" in one_line(e.value, bag)
    assert meta.read_bytes() == before


def test_truncated_mcap_is_bag_truncated_and_recover_keeps_the_complete_chunks(tmp_path):
    bag = tmp_path / "t"
    write_bag(bag, n=40, chunk_size=8192)
    ends = chunk_ends(bag)
    f = mcap_file(bag)
    f.write_bytes(f.read_bytes()[: ends[3][0] + 50])
    (bag / "metadata.yaml").unlink()  # as a SIGKILL leaves it
    with pytest.raises(BagTruncated) as e:
        open_bag(bag)
    assert isinstance(e.value, BagDamaged)  # the damage that recover repairs
    assert f"rollnoise-bag recover {bag}" in one_line(e.value, f)
    res = recover(bag)
    assert res.message_count == ends[3][1] and 0 < res.dropped_bytes <= 50 and not res.already_complete
    assert sorted(x.name for x in bag.iterdir()) == ["metadata.yaml", "t_0.mcap", "t_0.mcap.orig"]
    assert [m.data for m in open_bag(bag).messages()] == [payload(i) for i in range(ends[3][1])]
    f.write_bytes(b"")
    (bag / "metadata.yaml").unlink()
    with pytest.raises(BagTruncated) as e:  # empty: nothing to recover
        recover(bag)
    one_line(e.value, f)


def test_writer_refusals_and_errors_pickle(tmp_path):
    import pickle

    bag = tmp_path / "w"
    write_bag(bag, n=1)
    with pytest.raises(BagExists) as e:
        BagWriter(bag)
    one_line(e.value, bag)
    again = pickle.loads(pickle.dumps(e.value))  # e.g. from a worker process
    assert type(again) is BagExists and str(again) == str(e.value) and again.path == bag
    for cls in (BagNotFound, BagUnsupported, BagMetadataError, BagDamaged, BagTruncated, BagExists):
        assert issubclass(cls, BagError)


def _split_bag(path: Path, n=60, **split) -> BagWriter:
    """60 messages 1 ms apart on two topics, split as given."""
    w = BagWriter(path, chunk_size=8192, **split)
    for t in ("/rollnoise/a", "/rollnoise/b"):
        w.add_topic(t, VC, QOS, "RIHS01_" + "0" * 64)
    for i in range(n):
        w.write(
            ("/rollnoise/a", "/rollnoise/b")[i % 2], payload(i), 10**18 + i * 10**6, 10**18 + i * 10**6 - 500
        )
    return w


@pytest.mark.parametrize("split, files", [({"max_duration_s": 0.02}, 3), ({"max_size_mb": 0.05}, 4)])
def test_split_bag_is_one_bag_of_several_complete_files(tmp_path, split, files):
    """By duration (20 ms of 60 ms: 3 files) or by size (3 KB messages, a new file at 50 kB):
    every file a complete MCAP with its own summary, metadata.yaml lists them in order with
    their own counts and times, and rosbags and open_bag read the whole as one bag."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "s"
    _split_bag(bag, **split).close()
    names = [f"s_{i}.mcap" for i in range(files)]
    assert sorted(p.name for p in bag.iterdir()) == sorted([*names, "metadata.yaml"])
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == names and info["message_count"] == 60
    per_file = []
    for name, entry in zip(names, info["files"], strict=True):
        with open(bag / name, "rb") as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None and summary.statistics.message_count == entry["message_count"] > 0
        assert entry["starting_time"]["nanoseconds_since_epoch"] == summary.statistics.message_start_time
        per_file.append(entry["message_count"])
        if "max_size_mb" in split:
            assert (bag / name).stat().st_size < 0.05e6 + 3 * 8192
    assert sum(per_file) == 60
    r = open_bag(bag)
    assert r.message_count == 60 and [m.data for m in r.messages()] == [payload(i) for i in range(60)]
    with Reader(bag) as rr:
        assert [raw for _, _, raw in rr.messages()] == [payload(i) for i in range(60)]
    assert not verify(bag) or all(d.ok for d in verify(bag))


def test_recover_a_split_bag_killed_in_its_last_file(tmp_path):
    """A split recording killed while writing its third file: no metadata.yaml, the last file
    without a summary. Recover keeps the complete files as they are, rebuilds the last from its
    complete chunks and writes metadata.yaml for all three."""
    bag = tmp_path / "k"
    w = _split_bag(bag, max_duration_s=0.02)
    w.flush()  # what the recorder's timer does; then the process dies
    for f in bag.glob("*.mcap"):
        assert f.stat().st_size > 0
    assert not (bag / "metadata.yaml").exists()
    first = (bag / "k_0.mcap").read_bytes()
    res = recover(bag, backup=False)
    assert (bag / "k_0.mcap").read_bytes() == first  # complete: left alone
    r = open_bag(bag)
    assert [p.name for p in r.mcap_files] == ["k_0.mcap", "k_1.mcap", "k_2.mcap"]
    assert r.message_count == res.message_count == 60  # every message was flushed before the kill
    assert [m.data for m in r.messages()] == [payload(i) for i in range(60)]
