"""Opening a bag: :func:`open_bag` finds its files, validates them and gives a :class:`BagReader`.

Reading is rosbags' (``rosbags.rosbag2.Reader``: metadata.yaml or a bare ``.mcap``, the MCAP
index, chunk CRCs, log-time order); this module adds the discovery of a bag's files, the
checks that tell a foreign, truncated or damaged bag from a usable one before any message is
read, each as its own :class:`~rollnoise_ros.bag.errors.BagError` with one line that names
the path, and what replay needs (messages of some topics in log-time order).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rollnoise_ros.bag.errors import (
    BagAccessError,
    BagDamaged,
    BagMetadataError,
    BagNotFound,
    BagTruncated,
    BagUnsupported,
)
from rollnoise_ros.bag.metadata import (
    METADATA_FILE,
    METADATA_VERSION,
    SERIALIZATION_FORMAT,
    TopicInfo,
    load_metadata,
)
from rollnoise_ros.bag.qos import parse_qos_profiles, qos_dicts

__all__ = ["MCAP_MAGIC", "BagMessage", "BagReader", "open_bag", "mcap_state", "mcap_profile"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class BagMessage:
    topic: str
    msg_type: str
    data: bytes
    log_time_ns: int


@dataclass
class BagReader:
    """An opened, validated bag: topics, counts and a message iterator (log-time order)."""

    path: Path
    mcap_files: list[Path]
    topics: dict[str, TopicInfo]
    start_ns: int
    end_ns: int
    message_count: int
    metadata: dict | None
    _source: Path = field(default=None, repr=False)  # what rosbags opens: the directory or the file

    @property
    def directory(self) -> Path:
        """The bag directory (the one to give ``rollnoise-bag recover``)."""
        return self.path if self.path.is_dir() else self.path.parent

    def messages(self, topics: list[str] | None = None) -> Iterator[BagMessage]:
        """Yield messages in log-time order. Raises BagDamaged on a corrupt chunk (CRC checked)."""
        from rosbags.rosbag2 import Reader
        from rosbags.rosbag2.errors import ReaderError

        try:
            with Reader(self._source) as reader:
                conns = [c for c in reader.connections if not topics or c.topic in topics]
                if topics and not conns:
                    return
                for conn, log_time, data in reader.messages(conns):
                    yield BagMessage(conn.topic, conn.msgtype, data, log_time)
        except (ReaderError, OSError, EOFError, ValueError) as exc:
            # rosbags' text, its one known phrase in this project's words
            reason = str(exc).rstrip(".").replace("Chunk checksum mismatch", "a chunk's CRC does not match")
            raise BagDamaged(
                f"bag is corrupt: {self._source}: {reason}; recover what is intact with: "
                f"rollnoise-bag recover {self.directory}",
                self._source,
            ) from None


def mcap_state(path: Path) -> str:
    """'complete', 'truncated', 'empty' or 'foreign' from the magic bytes at both ends."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(8)
            if size == 0:
                return "empty"
            if head != MCAP_MAGIC:
                return "truncated" if MCAP_MAGIC.startswith(head) else "foreign"
            if size < 16:
                return "truncated"
            fh.seek(size - 8)
            tail = fh.read(8)
    except OSError as exc:
        raise BagAccessError(f"cannot read {path}: {exc.strerror}", path) from None
    return "complete" if tail == MCAP_MAGIC else "truncated"


def mcap_profile(path: Path) -> str:
    """The profile of the MCAP header record (mcap's StreamReader, first record only)."""
    from mcap.exceptions import McapError
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as fh:
            first = next(iter(StreamReader(fh, record_size_limit=1 << 20).records), None)
    except (McapError, struct.error, EOFError, ValueError, UnicodeDecodeError) as exc:
        raise BagDamaged(f"not a rosbag2/MCAP bag: {path}: unreadable MCAP header ({exc})", path) from None
    if not isinstance(first, Header):
        raise BagDamaged(f"not a rosbag2/MCAP bag: {path} does not start with an MCAP header", path)
    return first.profile


def check_ros2_profile(path: Path) -> None:
    """BagUnsupported unless the MCAP file's profile is ``ros2``."""
    profile = mcap_profile(path)
    if profile != "ros2":
        raise BagUnsupported(f"not a ROS 2 bag: MCAP profile of {path} is {profile!r}, expected 'ros2'", path)


def check_encoding(topic: str, encoding: str, path: Path) -> None:
    """BagUnsupported unless a topic's message encoding is ``cdr``."""
    if encoding != SERIALIZATION_FORMAT:
        raise BagUnsupported(
            f"not a ROS 2 bag: topic {topic} of {path} has message encoding {encoding!r}, expected 'cdr'",
            path,
        )


def _check_file(path: Path) -> None:
    """The BagError of an MCAP file that is not a complete ROS 2 bag file."""
    state = mcap_state(path)
    if state == "foreign":
        raise BagUnsupported(f"not a rosbag2/MCAP bag: {path} is not an MCAP file", path)
    if state == "empty":
        raise BagTruncated(f"bag file is empty: {path}; the recording wrote nothing", path)
    if state == "truncated":
        raise BagTruncated(
            f"bag is truncated (recording was killed?): {path}; recover it with: "
            f"rollnoise-bag recover {path.parent}",
            path,
        )
    check_ros2_profile(path)


def _bag_files(p: Path) -> tuple[list[Path], dict | None]:
    """The MCAP files of a bag directory (from metadata.yaml if there is one) and its metadata."""
    if not (p / METADATA_FILE).is_file():
        files = sorted(x for x in p.iterdir() if x.suffix == ".mcap")
        if not files:
            raise BagNotFound(f"not a rosbag2 bag: {p} has no metadata.yaml and no .mcap file", p)
        if len(files) > 1:
            raise BagUnsupported(f"bag {p} has no metadata.yaml and {len(files)} .mcap files", p)
        return files, None
    meta = load_metadata(p)
    storage = meta.get("storage_identifier")
    if storage != "mcap":
        raise BagUnsupported(
            f"unsupported bag: {p} uses storage {storage!r}; only MCAP bags are supported", p
        )
    try:
        version = int(meta.get("version", 0))
    except (TypeError, ValueError):
        version = 0
    if version < 1 or version > METADATA_VERSION:
        raise BagUnsupported(
            f"unsupported bag: metadata version {meta.get('version')!r} of {p} "
            f"(supported: 1 .. {METADATA_VERSION})",
            p,
        )
    if meta.get("compression_mode"):
        raise BagUnsupported(
            f"unsupported bag: {p} uses file/message compression {meta.get('compression_format')!r}; "
            "only uncompressed or chunk-compressed MCAP",
            p,
        )
    rel = meta.get("relative_file_paths") or []
    if not isinstance(rel, list) or not all(isinstance(r, str) for r in rel):
        raise BagMetadataError(f"bag metadata lists no usable files: {p / METADATA_FILE}", p / METADATA_FILE)
    files = [p / r for r in rel]
    if not files:
        raise BagMetadataError(f"bag metadata lists no files: {p / METADATA_FILE}", p / METADATA_FILE)
    missing = [f for f in files if not f.is_file()]
    if missing:
        raise BagNotFound(f"bag file listed in metadata.yaml is missing: {missing[0]}", missing[0])
    return files, meta


def open_bag(path: str | os.PathLike) -> BagReader:
    """Open and validate a bag directory (or a single ``.mcap`` file) with rosbags.

    Raises a BagError with a one-line reason: BagNotFound for a missing path, BagUnsupported
    for a foreign bag (not rosbag2/MCAP, other storage, profile not ``ros2``, encoding not
    ``cdr``), BagMetadataError for a broken metadata.yaml, BagTruncated or BagDamaged for a
    truncated or corrupt one (with the recover command to run). Chunk CRCs are checked when
    messages are read, and by :func:`rollnoise_ros.bag.verify` for the whole file.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    p = Path(path)
    if not p.exists():
        raise BagNotFound(f"bag path does not exist: {p}", p)
    meta = None
    if p.is_dir():
        files, meta = _bag_files(p)
    else:
        files = [p]
    for f in files:
        _check_file(f)
    source = p if meta is not None or not p.is_dir() else files[0]
    try:
        with Reader(source) as r:
            for c in r.connections:
                check_encoding(c.topic, c.ext.serialization_format, source)
            topics: dict[str, TopicInfo] = {}
            for c in r.connections:
                t = topics.get(c.topic)
                if t is None:
                    topics[c.topic] = TopicInfo(
                        c.topic,
                        c.msgtype,
                        [x for x in parse_qos_profiles(qos_dicts(c.ext.offered_qos_profiles))],
                        c.digest or "",
                        c.ext.serialization_format,
                        int(c.msgcount),
                    )
                else:
                    t.message_count += int(c.msgcount)
            count = int(r.message_count)
            start = int(r.start_time) if count else 0
            end = int(r.end_time) - 1 if count else 0
    except ReaderError as exc:
        where = p if p.is_dir() else p.parent
        raise BagDamaged(
            f"bag is truncated or corrupt: {source} ({exc}); try: rollnoise-bag recover {where}", source
        ) from None
    return BagReader(p, files, topics, start, end, count, meta, source)
