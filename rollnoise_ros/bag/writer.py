"""The bag writer: :class:`BagWriter`, a rosbag2 (v9) MCAP bag from raw serialized messages.

Why this module has its own writer instead of a library's: rosbag2 itself is not on PyPI
(it comes only with a ROS install, as C++ with Python bindings), and the one writer that is,
rosbags' ``rosbags.rosbag2.Writer``, cannot write what Jazzy's recorder writes and what the
recorder here needs: it sets ``publish_time`` = ``log_time`` (no separate source timestamp),
writes no ``topic_type_hash`` channel metadata, and has no way to flush a partly filled chunk
(the crash-loss bound below). So :class:`BagWriter` is built on ``mcap``'s ``Writer`` (the
MCAP records, indexes and statistics) and adds the rosbag2 layer: the ``ros2`` profile,
``ros2msg`` schemas, channel metadata, the ``rosbag2`` metadata record and metadata.yaml.

Crash safety: the MCAP file is *not* written through a temporary file, because a recording
must survive its own death: every byte goes straight to the operating system as it is
written (:class:`OsFile`, no user-space buffer), a chunk is emitted when it reaches
``chunk_size`` bytes or at :meth:`BagWriter.flush` (the recorder flushes on a timer), so after
a SIGKILL everything up to the last completed chunk is on disk, and
:func:`rollnoise_ros.bag.recover` makes a complete bag of it. Only metadata.yaml, written
whole at :meth:`BagWriter.close`, goes through :func:`rollnoise_core.fileio.atomic_path`.

Splits (``max_duration_s``, ``max_size_mb``, as rosbag2's ``--max-bag-duration`` and
``--max-bag-size``): the writer closes its MCAP file (summary, indexes) and goes on in
``<name>_<i+1>.mcap`` once a file spans the duration or holds the size; metadata.yaml lists
every file. Each file is a complete MCAP of its own, and the mcap Writer's in-memory index
(about 1.15 KB per chunk) starts anew with each, so a long recording's memory stays bounded.
"""

from __future__ import annotations

import os
from pathlib import Path

from rollnoise_ros.bag.errors import BagAccessError, BagExists
from rollnoise_ros.bag.metadata import (
    SERIALIZATION_FORMAT,
    FileInfo,
    TopicInfo,
    build_metadata,
    message_definition,
    write_metadata_file,
    yaml_text,
)
from rollnoise_ros.bag.qos import dump_qos_profiles, parse_qos_profiles

__all__ = ["DEFAULT_CHUNK_SIZE", "BagWriter", "OsFile", "mcap_writer"]

#: Default MCAP chunk size: at 3 topics x 25 chunks/s of 1024 float64 samples
#: (~0.6 MB/s) a chunk is emitted every ~0.4 s; the recorder also flushes on a timer.
DEFAULT_CHUNK_SIZE = 256 * 1024


class OsFile:
    """Write-through file: every write goes to the OS at once (survives SIGKILL).

    Not a RawIOBase on purpose (the mcap Writer would wrap that in a buffer). ``new``: the
    file must not exist (it is created); else an existing file is opened and emptied (the
    temporary file of :func:`rollnoise_core.fileio.atomic_path`).
    """

    def __init__(self, path: Path, new: bool = True):
        flags = os.O_WRONLY | (os.O_CREAT | os.O_EXCL if new else os.O_TRUNC)
        self._fd = os.open(path, flags, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        n = len(view)
        while view:
            k = os.write(self._fd, view)
            view = view[k:]
        self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def mcap_writer(out, chunk_size: int):
    """mcap's Writer as rosbag2 Jazzy writes MCAP: uncompressed chunks with CRCs, message
    and chunk indexes, statistics, summary offsets, repeated schemas and channels."""
    from mcap.writer import CompressionType, IndexType, Writer

    return Writer(
        out,
        chunk_size=chunk_size,
        compression=CompressionType.NONE,
        index_types=IndexType.ALL,
        repeat_channels=True,
        repeat_schemas=True,
        use_chunking=True,
        use_statistics=True,
        use_summary_offsets=True,
        enable_crcs=True,
    )


class BagWriter:
    """Write a rosbag2 (v9) MCAP bag directory from raw serialized messages.

    ``path`` must not exist or be an empty directory (else BagExists; BagAccessError if it
    cannot be created). Topics are added with :meth:`add_topic` (at any time), messages with
    :meth:`write`. :meth:`close` writes the MCAP summary and ``metadata.yaml``. (Not rosbags'
    writer: it has no publish time, ``topic_type_hash`` or flush; see the module docstring.)
    """

    def __init__(
        self,
        path: str | os.PathLike,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        custom_data: dict[str, str] | None = None,
        library: str = "rollnoise_ros",
        max_duration_s: float = 0.0,
        max_size_mb: float = 0.0,
    ):
        self.path = Path(path)
        if self.path.exists():
            if not self.path.is_dir():
                raise BagExists(f"bag output path exists and is not a directory: {self.path}", self.path)
            if any(self.path.iterdir()):
                raise BagExists(f"bag output directory exists and is not empty: {self.path}", self.path)
        else:
            try:
                self.path.mkdir(parents=True)
            except OSError as exc:
                raise BagAccessError(
                    f"cannot create bag directory {self.path}: {exc.strerror}", self.path
                ) from None
        self._chunk_size, self._library = int(chunk_size), library
        self._max_ns = int(max_duration_s * 1e9) if max_duration_s > 0 else 0
        self._max_bytes = int(max_size_mb * 1e6) if max_size_mb > 0 else 0
        self.custom_data = dict(custom_data or {})
        self.topics: dict[str, TopicInfo] = {}
        self._channel: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._specs: dict[str, tuple] = {}  # topic -> (msg_type, encoding, text, channel metadata)
        self.files: list[FileInfo] = []  # every file, the last one open
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False
        self._open_file()

    @property
    def file_name(self) -> str:
        """The file being written."""
        return self.files[-1].path

    def _open_file(self) -> None:
        """Start ``<name>_<i>.mcap`` and register every known schema and channel in it."""
        name = f"{self.path.name}_{len(self.files)}.mcap"
        try:
            self._file = OsFile(self.path / name)
        except OSError as exc:
            raise BagAccessError(
                f"cannot create {self.path / name}: {exc.strerror}", self.path / name
            ) from None
        self.files.append(FileInfo(name))
        self._writer = mcap_writer(self._file, self._chunk_size)
        self._writer.start(profile="ros2", library=self._library)
        self._schemas.clear()
        for topic, spec in self._specs.items():
            self._register(topic, *spec)

    def _register(self, topic: str, msg_type: str, enc: str, text: str, metadata: dict) -> int:
        if msg_type not in self._schemas:
            self._schemas[msg_type] = self._writer.register_schema(
                name=msg_type, encoding=enc, data=text.encode("utf-8")
            )
        cid = self._channel[topic] = self._writer.register_channel(
            topic=topic,
            message_encoding=SERIALIZATION_FORMAT,
            schema_id=self._schemas[msg_type],
            metadata=metadata,
        )
        return cid

    def _finish_file(self) -> None:
        """The summary and the rosbag2 metadata record of the open file; to the disk."""
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml_text(self.metadata())})
        self._writer.finish()
        self._file.fsync()
        self._file.close()

    def _split_due(self, log_time_ns: int) -> bool:
        f = self.files[-1]
        if not f.message_count:
            return False
        return bool(
            (self._max_ns and log_time_ns - f.start_ns >= self._max_ns)
            or (self._max_bytes and self._file.tell() >= self._max_bytes)
        )

    # -- topics and messages
    def add_topic(
        self,
        name: str,
        msg_type: str,
        offered_qos_profiles: list[dict] | None = None,
        type_description_hash: str = "",
        definition: tuple[str, str] | None = None,
    ) -> int:
        """Register a topic; returns its channel id. ``definition`` = (encoding, text)."""
        if name in self._channel:
            return self._channel[name]
        enc, text = definition if definition is not None else message_definition(msg_type)
        info = TopicInfo(
            name, msg_type, parse_qos_profiles(list(offered_qos_profiles or [])), type_description_hash
        )
        metadata = {
            "offered_qos_profiles": dump_qos_profiles(info.offered_qos_profiles),
            "topic_type_hash": type_description_hash,
        }
        self._specs[name] = (msg_type, enc, text, metadata)
        self.topics[name] = info
        return self._register(name, msg_type, enc, text, metadata)

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None, sequence: int = 0
    ) -> None:
        log_time_ns = int(log_time_ns)
        if self._split_due(log_time_ns):
            self._finish_file()
            self._open_file()
        cid = self._channel[topic]
        self._writer.add_message(
            channel_id=cid,
            log_time=log_time_ns,
            data=data,
            publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
            sequence=int(sequence) & 0xFFFFFFFF,
        )
        self.topics[topic].message_count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        self.end_ns = max(self.end_ns, log_time_ns)
        f = self.files[-1]
        if not f.message_count or log_time_ns < f.start_ns:
            f.start_ns = log_time_ns
        f.end_ns = max(f.end_ns, log_time_ns)
        f.message_count += 1

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def flush(self) -> None:
        """Finish the current MCAP chunk (if it has messages) and hand it to the OS."""
        if not self.closed:
            self._writer.flush()

    def metadata(self) -> dict:
        return build_metadata(
            list(self.files),
            list(self.topics.values()),
            self.start_ns or 0,
            self.end_ns,
            self.custom_data,
        )

    def close(self) -> dict:
        """Write the summary (indexes, statistics), the rosbag2 metadata record and metadata.yaml."""
        if self.closed:
            return self.metadata()
        self._finish_file()
        info = self.metadata()
        write_metadata_file(self.path, info)
        self.closed = True
        return info
