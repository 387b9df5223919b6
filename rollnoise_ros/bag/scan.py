"""The full scan of an MCAP file: :func:`scan_mcap` checks every chunk and says what is damaged.

mcap's ``StreamReader`` reads the records in file order; chunks are emitted whole and their
CRC is checked here, so that a damaged chunk is reported (or, by
:func:`rollnoise_ros.bag.recover`, skipped) and reading goes on after it. Memory: one chunk at
a time. :func:`verify` scans every file of a bag; :class:`Damage` is what a scan found, with a
one-line description.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from rollnoise_ros.bag.reader import open_bag

__all__ = ["Damage", "scan_mcap", "verify"]

_OP_CHUNK = 0x06  # MCAP opcode of a Chunk record (to read the header of an incomplete one)


@dataclass
class Damage:
    """What a full scan of one MCAP file found (see :func:`scan_mcap`)."""

    path: Path
    chunks: int = 0  # intact chunks
    messages: int = 0  # messages in intact chunks and outside chunks
    damaged_chunks: int = 0
    damaged_messages: int = 0  # as counted by the damaged chunks' message indexes
    damaged_span_ns: tuple[int, int] | None = None  # log-time span of the damaged chunks
    first_damage: str = ""
    trailing_bytes: int = 0  # an incomplete last record (truncated file)
    trailing_span_ns: tuple[int, int] | None = None  # log-time span of an incomplete chunk
    data_crc_ok: bool | None = None  # the data section CRC of a complete file
    complete: bool = False  # data end and footer were read
    start_ns: int | None = None
    end_ns: int = 0

    @property
    def ok(self) -> bool:
        return self.complete and not self.damaged_chunks and self.data_crc_ok is not False

    def describe(self, origin_ns: int | None = None) -> str:
        """One line: what is damaged or missing."""
        origin = origin_ns if origin_ns is not None else (self.start_ns or 0)

        def span(sp):
            return f"log time {(sp[0] - origin) / 1e9:.3f}-{(sp[1] - origin) / 1e9:.3f} s after the start"

        parts = []
        if self.damaged_chunks:
            parts.append(
                f"{self.damaged_chunks} damaged chunk(s) ({self.damaged_messages} messages, "
                f"{span(self.damaged_span_ns)}; {self.first_damage})"
            )
        if self.trailing_bytes:
            parts.append(
                f"{self.trailing_bytes} trailing bytes of an incomplete record"
                + (f" (a chunk, {span(self.trailing_span_ns)})" if self.trailing_span_ns else "")
            )
        if self.data_crc_ok is False and not self.damaged_chunks:
            parts.append("the data section CRC does not match (damage outside the chunks)")
        if not self.complete and not self.trailing_bytes:
            parts.append("the file ends without its summary and footer")
        return "; ".join(parts) or "no damage"


def _extend(span, start, end):
    return (start, end) if span is None else (min(span[0], start), max(span[1], end))


def _count(d: Damage, log_time: int) -> None:
    """One more intact message at ``log_time`` [ns] in the scan's figures."""
    d.messages += 1
    d.start_ns = log_time if d.start_ns is None else min(d.start_ns, log_time)
    d.end_ns = max(d.end_ns, log_time)


def scan_mcap(path: Path, on_record=None) -> Damage:
    """Read every record of an MCAP file, check every chunk's CRC and the data section CRC.

    ``on_record(record)`` gets, in file order, the Header, Schemas, Channels and Messages that
    are intact (those of damaged chunks are left out); nothing is held in memory beyond one
    chunk. Reading stops at the footer or at the first record that cannot be framed (a
    truncated file). Returns what was found.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, MessageIndex, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

    path = Path(path)
    d = Damage(path)
    size = path.stat().st_size
    emit = on_record or (lambda r: None)
    in_damaged = False  # message indexes after a damaged chunk belong to it
    with open(path, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True, validate_crcs=True, record_size_limit=max(size, 1024))
        good_end = 0
        it = iter(reader.records)
        while True:
            try:
                rec = next(it)
            except StopIteration:
                d.complete = True
                break
            except CRCValidationError as exc:  # the data section CRC (at DataEnd)
                d.data_crc_ok = False
                good_end = fh.tell()
                if not isinstance(exc.record, DataEnd):
                    break
                # the summary follows; a reader that stopped here has all the data
                d.complete = _rest_is_summary(path, good_end)
                break
            except (McapError, struct.error, EOFError, ValueError, UnicodeDecodeError, MemoryError):
                d.trailing_bytes = size - good_end
                d.trailing_span_ns = _partial_chunk_span(path, good_end)
                break
            good_end = fh.tell()
            if isinstance(rec, Chunk):
                in_damaged = False
                try:
                    if rec.compression not in ("", "lz4", "zstd"):
                        raise ValueError(f"unknown chunk compression {rec.compression!r}")
                    inner = breakup_chunk(rec, validate_crc=True)
                except (
                    CRCValidationError,
                    McapError,
                    ValueError,
                    struct.error,
                    EOFError,
                    UnicodeDecodeError,
                ) as exc:
                    in_damaged = True
                    d.damaged_chunks += 1
                    d.damaged_span_ns = _extend(
                        d.damaged_span_ns, rec.message_start_time, rec.message_end_time
                    )
                    if not d.first_damage:
                        what = "CRC mismatch" if isinstance(exc, CRCValidationError) else str(exc)
                        d.first_damage = f"first: {what} in the chunk at byte {good_end}"
                    continue
                d.chunks += 1
                for r in inner:
                    if isinstance(r, Message):
                        _count(d, r.log_time)
                    emit(r)
            elif isinstance(rec, MessageIndex):
                if in_damaged:
                    d.damaged_messages += len(rec.records)
            elif isinstance(rec, (Header, Schema, Channel, Message)):
                in_damaged = False
                if isinstance(rec, Message):
                    _count(d, rec.log_time)
                emit(rec)
            elif isinstance(rec, DataEnd):
                if d.data_crc_ok is None and rec.data_section_crc:
                    d.data_crc_ok = True
                emit(rec)  # the summary section follows (repeated schemas and channels)
            elif isinstance(rec, Footer):
                pass
    return d


def _rest_is_summary(path: Path, offset: int) -> bool:
    """After DataEnd: the summary and footer read without error."""
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as fh:
            fh.seek(offset)
            for _ in StreamReader(fh, skip_magic=True).records:
                pass
        return True
    except (McapError, struct.error, EOFError, ValueError, UnicodeDecodeError):
        return False


def _partial_chunk_span(path: Path, offset: int) -> tuple[int, int] | None:
    """Log-time span from the header of an incomplete chunk record at ``offset``, if readable."""
    with open(path, "rb") as fh:
        fh.seek(offset)
        head = fh.read(25)
    if len(head) == 25 and head[0] == _OP_CHUNK:
        start, end = struct.unpack("<QQ", head[9:25])
        if start <= end:
            return start, end
    return None


def verify(path: str | os.PathLike) -> list[Damage]:
    """Scan every MCAP file of a bag (CRCs of every chunk and of the data section)."""
    r = open_bag(path)
    return [scan_mcap(f) for f in r.mcap_files]
