"""Recovery: :func:`recover` makes a complete, indexed bag of an interrupted or damaged one.

After a SIGKILL, a power loss or a full disk, a recording's ``.mcap`` ends inside a record
and has no summary, and there is no metadata.yaml; a damaged file has chunks whose CRC fails.
:func:`recover` keeps every intact record (:func:`~rollnoise_ros.bag.scan.scan_mcap`), writes
a new indexed MCAP and metadata.yaml, each whole or not at all
(:func:`rollnoise_core.fileio.atomic_path`), and says what it dropped. It refuses, with the
same typed errors as :func:`~rollnoise_ros.bag.open_bag`, what it cannot recover: a foreign
bag (BagUnsupported), no bag (BagNotFound), an empty file (BagTruncated), a directory it
cannot write in (BagAccessError). A broken metadata.yaml (BagMetadataError when opened) is
what it rebuilds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from rollnoise_core import fileio
from rollnoise_ros.bag.errors import (
    BagAccessError,
    BagMetadataError,
    BagNotFound,
    BagTruncated,
    BagUnsupported,
)
from rollnoise_ros.bag.metadata import (
    METADATA_FILE,
    FileInfo,
    TopicInfo,
    build_metadata,
    load_metadata,
    write_metadata_file,
    yaml_text,
)
from rollnoise_ros.bag.qos import parse_qos_profiles
from rollnoise_ros.bag.reader import check_encoding, check_ros2_profile, mcap_state, open_bag
from rollnoise_ros.bag.scan import Damage, scan_mcap
from rollnoise_ros.bag.writer import DEFAULT_CHUNK_SIZE, OsFile, mcap_writer

__all__ = ["RecoverResult", "recover"]


@dataclass
class RecoverResult:
    path: Path
    mcap_file: Path
    message_count: int
    chunks: int  # intact chunks kept
    dropped_bytes: int  # trailing bytes of an incomplete record
    already_complete: bool
    backup: Path | None
    damage: Damage | None = None
    metadata_rebuilt: bool = False
    unknown_channel_messages: int = 0  # intact messages whose channel record was lost


def _find_mcaps(p: Path) -> tuple[Path, list[Path], bool]:
    """(directory, its .mcap files in order, whether its metadata.yaml is broken) of a bag path."""
    if not p.is_dir():
        return p.parent, [p], False
    meta_broken = False
    files: list[Path] = []
    if (p / METADATA_FILE).is_file():
        try:
            meta = load_metadata(p)
        except BagMetadataError:  # rebuilt from the MCAP
            meta_broken = True
        else:
            if meta.get("storage_identifier") not in (None, "mcap"):
                raise BagUnsupported(
                    f"unsupported bag: {p} uses storage {meta.get('storage_identifier')!r}; "
                    "only MCAP bags are supported",
                    p,
                )
            rel = meta.get("relative_file_paths") or []
            if isinstance(rel, list):
                files = [p / r for r in rel if isinstance(r, str) and (p / r).is_file()]
    if not files:  # a split bag's files in the order written: <name>_<i>.mcap
        files = sorted((x for x in p.iterdir() if x.suffix == ".mcap"), key=_file_order)
    if not files:
        raise BagNotFound(f"nothing to recover: {p} has no .mcap file", p)
    return p, files, meta_broken


def _file_order(path: Path) -> tuple:
    stem, _, index = path.stem.rpartition("_")
    return (stem, int(index)) if index.isdigit() else (path.stem, -1)


def recover(
    path: str | os.PathLike, backup: bool = True, chunk_size: int = DEFAULT_CHUNK_SIZE
) -> RecoverResult:
    """Rebuild a complete, indexed bag from an interrupted recording or a damaged file.

    Streams the bag's ``.mcap`` once to check it (:func:`scan_mcap`). A complete file without
    damage is left alone; only a missing, broken or foreign ``metadata.yaml`` is rebuilt from
    it. Otherwise a second pass writes every intact record (schemas, channels with their QoS
    and type hash, messages; damaged chunks are skipped and reading goes on after them; an
    incomplete last record is dropped) into a new indexed MCAP, and ``metadata.yaml``
    (``custom_data.recovered`` says what was dropped). The original is kept as
    ``<file>.orig`` unless ``backup`` is False. A bag in a foreign format (not MCAP, profile
    not ``ros2``, encoding not ``cdr``) is refused as :func:`open_bag` refuses it
    (BagUnsupported); module docstring for the other errors. A split bag (several files) has
    each file checked and, where damaged, rebuilt, and metadata.yaml rewritten for all of them.
    """
    p = Path(path)
    if not p.exists():
        raise BagNotFound(f"bag path does not exist: {p}", p)
    directory, files, meta_broken = _find_mcaps(p)
    try:
        fileio.check_output("bag directory", directory, directory=True)
    except ValueError as exc:  # its one line names the directory and the reason
        raise BagAccessError(f"cannot recover {p}: {exc}", directory) from None
    if len(files) == 1:
        return _recover_file(directory, files[0], meta_broken, backup, chunk_size, True)
    results = [_recover_file(directory, f, False, backup, chunk_size, False) for f in files]
    infos, topics = [], {}
    for r in results:
        b = open_bag(r.mcap_file)
        infos.append(FileInfo(r.mcap_file.name, b.start_ns, b.end_ns, b.message_count))
        for t in b.topics.values():
            if t.name in topics:
                topics[t.name].message_count += t.message_count
            else:
                topics[t.name] = t
    counted = [i for i in infos if i.message_count]
    start = min((i.start_ns for i in counted), default=0)
    end = max((i.end_ns for i in counted), default=0)
    rebuilt = [r.mcap_file.name for r in results if not r.already_complete]
    note = f"rollnoise-bag recover: {len(files)} files" + (
        f", rebuilt {', '.join(rebuilt)}" if rebuilt else ""
    )
    write_metadata_file(
        directory, build_metadata(infos, list(topics.values()), start, end, {"recovered": note})
    )
    last = results[-1]
    return RecoverResult(
        directory,
        last.mcap_file,
        sum(r.message_count for r in results),
        sum(r.chunks for r in results),
        sum(r.dropped_bytes for r in results),
        not rebuilt and not meta_broken and (directory / METADATA_FILE).is_file(),
        last.backup,
        last.damage,
        True,
        sum(r.unknown_channel_messages for r in results),
    )


def _recover_file(
    directory: Path, mcap_file: Path, meta_broken: bool, backup: bool, chunk_size: int, own_meta: bool
):
    """:func:`recover` of one file; ``own_meta``: the bag is this file alone, so metadata.yaml
    is written for it (else the caller writes it for all)."""
    from mcap.records import Channel, Header, Message, Schema

    state = mcap_state(mcap_file)
    if state == "foreign":
        raise BagUnsupported(f"not a rosbag2/MCAP bag: {mcap_file} is not an MCAP file", mcap_file)
    if state == "empty":
        raise BagTruncated(f"nothing to recover: {mcap_file} is empty", mcap_file)
    check_ros2_profile(mcap_file)

    # --- pass 1: check (no writing); schemas and channels of the whole file, for pass 2
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}

    def collect(r):
        if isinstance(r, Schema):
            schemas.setdefault(r.id, r)
        elif isinstance(r, Channel):
            channels.setdefault(r.id, r)
            check_encoding(r.topic, r.message_encoding, mcap_file)

    damage = scan_mcap(mcap_file, collect)
    has_meta = (directory / METADATA_FILE).is_file() and not meta_broken
    if damage.ok:
        rebuilt = False
        if not has_meta and own_meta:
            r = open_bag(mcap_file)
            info = build_metadata(
                mcap_file.name,
                list(r.topics.values()),
                r.start_ns,
                r.end_ns,
                {"recovered": f"metadata.yaml {'rebuilt' if meta_broken else 'written'} from the MCAP"},
            )
            write_metadata_file(directory, info)
            rebuilt = True
        return RecoverResult(
            directory, mcap_file, damage.messages, damage.chunks, 0, True, None, damage, rebuilt
        )

    # --- pass 2: stream every intact record into a new file, renamed over the old one
    final = mcap_file.with_name(mcap_file.name if mcap_file.suffix == ".mcap" else mcap_file.name + ".mcap")
    bak = mcap_file.with_name(mcap_file.name + ".orig") if backup else None
    schema_map: dict[int, int] = {}
    chan_map: dict[int, int] = {}
    topics: dict[int, TopicInfo] = {}
    kept = unknown = 0
    start, end = None, 0

    with fileio.atomic_path(final, fsync=True) as tmp:
        out = OsFile(tmp, new=False)
        try:
            w = mcap_writer(out, int(chunk_size))
            w.start(profile="ros2", library="rollnoise_ros recover")

            def channel_id(cid: int) -> int | None:
                if cid in chan_map:
                    return chan_map[cid]
                c = channels.get(cid)
                if c is None:
                    return None
                s = schemas.get(c.schema_id)
                if s is not None and c.schema_id not in schema_map:
                    schema_map[c.schema_id] = w.register_schema(name=s.name, encoding=s.encoding, data=s.data)
                chan_map[cid] = w.register_channel(
                    topic=c.topic,
                    message_encoding=c.message_encoding,
                    schema_id=schema_map.get(c.schema_id, 0),
                    metadata=dict(c.metadata),
                )
                topics[cid] = TopicInfo(
                    name=c.topic,
                    type=s.name if s else "",
                    offered_qos_profiles=parse_qos_profiles(c.metadata.get("offered_qos_profiles", "")),
                    type_description_hash=c.metadata.get("topic_type_hash", ""),
                    serialization_format=c.message_encoding,
                )
                return chan_map[cid]

            def copy(r):
                nonlocal kept, unknown, start, end
                if isinstance(r, Schema):
                    schemas.setdefault(r.id, r)
                elif isinstance(r, Channel):
                    channels.setdefault(r.id, r)
                elif isinstance(r, Message):
                    cid = channel_id(r.channel_id)
                    if cid is None:
                        unknown += 1
                        return
                    w.add_message(
                        channel_id=cid,
                        log_time=r.log_time,
                        data=r.data,
                        publish_time=r.publish_time,
                        sequence=r.sequence,
                    )
                    topics[r.channel_id].message_count += 1
                    start = r.log_time if start is None else min(start, r.log_time)
                    end = max(end, r.log_time)
                    kept += 1
                elif not isinstance(r, Header):
                    pass

            scan_mcap(mcap_file, copy)
            for cid in sorted(channels):  # topics without intact messages keep their channel
                channel_id(cid)
            what = [f"{damage.chunks} intact chunks kept"]
            if damage.damaged_chunks or damage.trailing_bytes or damage.data_crc_ok is False:
                what.append("dropped: " + damage.describe(start))
            if unknown:
                what.append(f"{unknown} intact messages of channels whose definition was lost")
            info = build_metadata(
                final.name,
                list(topics.values()),
                start or 0,
                end,
                {"recovered": "rollnoise-bag recover: " + "; ".join(what)},
            )
            w.add_metadata("rosbag2", {"serialized_metadata": yaml_text(info)})
            w.finish()
            out.fsync()
        finally:
            out.close()
        if bak is not None:  # before the new file takes the original's name
            os.replace(mcap_file, bak)
    if bak is None and final != mcap_file:
        mcap_file.unlink()
    if own_meta:
        write_metadata_file(directory, info)
    return RecoverResult(
        directory, final, kept, damage.chunks, damage.trailing_bytes, False, bak, damage, True, unknown
    )
