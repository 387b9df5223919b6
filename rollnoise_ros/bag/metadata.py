"""metadata.yaml of a bag (rosbag2 version 9): build, read and write; message definitions.

``metadata.yaml`` is written whole or not at all (:func:`rollnoise_core.fileio.atomic_path`),
and the same mapping goes into the MCAP as the ``rosbag2`` metadata record. Message
definitions are looked up in the ament index as rosbag2 Jazzy stores them in MCAP schemas.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from rollnoise_core import fileio
from rollnoise_ros.bag.errors import BagMetadataError

__all__ = [
    "METADATA_FILE",
    "METADATA_VERSION",
    "SERIALIZATION_FORMAT",
    "ROS_DISTRO",
    "TopicInfo",
    "FileInfo",
    "build_metadata",
    "yaml_text",
    "write_metadata_file",
    "load_metadata",
    "message_definition",
]

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
SERIALIZATION_FORMAT = "cdr"
ROS_DISTRO = "jazzy"


@dataclass
class TopicInfo:
    name: str
    type: str
    offered_qos_profiles: list[dict] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = SERIALIZATION_FORMAT
    message_count: int = 0


@dataclass
class FileInfo:
    """One MCAP file of a (split) bag: its name, first and last log time [ns], messages."""

    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0

    def entry(self) -> dict:
        start = self.start_ns if self.message_count else 0
        end = self.end_ns if self.message_count else 0
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": max(0, end - start)},
            "message_count": self.message_count,
        }


def build_metadata(
    files: str | list[FileInfo],
    topics: list[TopicInfo],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict:
    """The ``rosbag2_bagfile_information`` mapping (metadata version 9) of a bag of ``files``
    (their FileInfo, in order; or one file's name, holding every message)."""
    count = sum(t.message_count for t in topics)
    if count == 0:
        start_ns = end_ns = 0
    duration = max(0, end_ns - start_ns)
    if isinstance(files, str):
        files = [FileInfo(files, start_ns, end_ns, count)]
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": list(t.offered_qos_profiles),
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [f.entry() for f in files],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ros_distro,
    }


def yaml_text(info: dict) -> str:
    """YAML of a mapping in the order given (metadata.yaml, the MCAP metadata record)."""
    return yaml.safe_dump(info, sort_keys=False, default_flow_style=False)


def write_metadata_file(directory: Path, info: dict) -> None:
    """``directory/metadata.yaml`` of the mapping ``info``, atomically (whole or not at all)."""
    with fileio.atomic_path(Path(directory) / METADATA_FILE) as tmp:
        Path(tmp).write_text(yaml_text({"rosbag2_bagfile_information": info}), encoding="utf-8")


def load_metadata(directory: Path) -> dict:
    """The ``rosbag2_bagfile_information`` of ``directory/metadata.yaml``; BagMetadataError
    (with the command that rebuilds it) if it is unreadable or not a rosbag2 one."""
    mp = directory / METADATA_FILE
    try:
        doc = yaml.safe_load(mp.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BagMetadataError(
            f"cannot read {mp}: {' '.join(str(exc).split())}; "
            f"rebuild it with: rollnoise-bag recover {directory}",
            mp,
        ) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rosbag2_bagfile_information"), dict):
        raise BagMetadataError(
            f"not a rosbag2 bag: {mp} has no 'rosbag2_bagfile_information'; "
            f"rebuild it with: rollnoise-bag recover {directory}",
            mp,
        )
    return doc["rosbag2_bagfile_information"]


# ----------------------------------------------------------------- message definitions

_TYPE_RE = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip
_DELIM = "=" * 80 + "\n"


def _share_dir(package: str) -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package))
    except Exception:  # not found, or AMENT_PREFIX_PATH unset
        return None


def message_definition(msg_type: str) -> tuple[str, str]:
    """(encoding, text) of ``pkg/msg/Type`` as rosbag2 Jazzy stores it in MCAP schemas.

    The ``.msg`` file from the package's share directory, followed by every
    (recursive) dependency after an 80-``=`` line and ``MSG: pkg/Type``.
    Falls back to ``.idl`` (encoding ``ros2idl``); ``("unknown", "")`` when no
    definition is found (as rosbag2 does).
    """
    cache: dict[str, tuple[str, set[str]]] = {}

    def load(type_name: str, ext: str) -> tuple[str, set[str]]:
        key = f"{type_name}{ext}"
        if key in cache:
            return cache[key]
        m = _TYPE_RE.match(type_name)
        if not m:
            raise LookupError(type_name)
        pkg, name = m.group(1), m.group(2)
        share = _share_dir(pkg)
        if share is None:
            raise FileNotFoundError(type_name)
        path = share / "msg" / f"{name}{ext}"
        if not path.is_file():
            raise FileNotFoundError(type_name)
        text = path.read_text(encoding="utf-8")
        deps: set[str] = set()
        if ext == ".msg":
            for t in _FIELD_TYPE_RE.findall(text):
                if t in _PRIMITIVES:
                    continue
                deps.add(t if "/" in t else f"{pkg}/{t}")
        else:
            deps = set(re.findall(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)', text))
        cache[key] = (text, deps)
        return cache[key]

    def full(root: str, ext: str, tag: str) -> str:
        seen: set[str] = set()

        def rec(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise RecursionError(root)
            text, deps = load(type_name, ext)
            out = text
            for dep in sorted(deps):
                if dep not in seen:
                    seen.add(dep)
                    out += "\n" + _DELIM + f"{tag}: {dep}\n" + rec(dep, depth - 1)
            return out

        return rec(root, 50)

    try:
        return "ros2msg", full(msg_type, ".msg", "MSG")
    except FileNotFoundError:
        try:
            return "ros2idl", _DELIM + f"IDL: {msg_type}\n" + full(msg_type, ".idl", "IDL")
        except (FileNotFoundError, LookupError, RecursionError):
            return "unknown", ""
    except (LookupError, RecursionError):
        return "unknown", ""
