"""rosbag2-compatible MCAP bags without rosbag2 (no rclpy import here).

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9) and one
uncompressed ``<dir>_0.mcap`` file (profile ``ros2``, ``ros2msg`` schemas,
``cdr`` messages, with message indexes, chunk indexes and statistics), the
layout Jazzy's ``ros2 bag record -s mcap`` writes.

Timestamps: ``log_time`` is the *receive* time of a message (system clock,
ns since the epoch, as rosbag2 does) and ``publish_time`` its source (send)
timestamp. Replay reproduces the original timing from ``log_time``. The
acquisition time of the samples is in each message's header.

Crash safety: the writer emits an MCAP chunk when it reaches ``chunk_size``
bytes or when :meth:`BagWriter.flush` is called (the recorder does so
periodically), and hands every byte straight to the operating system (no
user-space buffer), so after a SIGKILL everything up to the last completed
chunk is on disk. :func:`recover` turns such a truncated bag, or one with
damaged chunks, into a complete, indexed one (``rollnoise-bag recover <dir>``).
Whole files (metadata.yaml, a recovered ``.mcap``) are written through
:func:`rollnoise_core.fileio.atomic_path`.

Libraries: the writer is this package's own (:class:`BagWriter`, on ``mcap``'s
``Writer``), because rosbag2 itself is not on PyPI and the ``rosbags`` writer
cannot write what Jazzy's recorder writes and the recorder needs (no separate
``publish_time``, no ``topic_type_hash``, no flush of a partly filled chunk;
:mod:`rollnoise_ros.bag.writer` says more). Everything else uses the libraries:
reading is ``rosbags.rosbag2.Reader`` (:func:`open_bag`), QoS profiles are
parsed and dumped with rosbags' ``parse_qos``/``dump_qos_v9``, and the full
scan of :func:`verify` and :func:`recover` is ``mcap``'s ``StreamReader``
(chunks checked one at a time, so memory stays bounded).

Errors: every refusal is a :class:`BagError` of one line that names the path, of
the class that says what failed (:mod:`rollnoise_ros.bag.errors`: BagNotFound,
BagUnsupported, BagMetadataError, BagDamaged and its BagTruncated, BagExists,
BagAccessError); callers decide by the class, not by the text.

Modules
-------
errors      BagError and its subclasses
qos         QoS profiles: rclpy to rosbag2 v9 dicts, parse and dump their YAML
metadata    metadata.yaml: build, read, write (atomic); message definitions
writer      BagWriter (and why it is not a library's), the write-through OS file
reader      open_bag, BagReader: file discovery, validation, messages in log-time order
scan        scan_mcap, Damage, verify: the full CRC-checked scan of an MCAP file
recover     recover, RecoverResult: a complete, indexed bag of a truncated or damaged one
info        what ``rollnoise-bag info`` prints and checks
"""

from rollnoise_ros.bag import errors
from rollnoise_ros.bag.errors import *  # noqa: F403 (the typed errors, errors.__all__)
from rollnoise_ros.bag.metadata import (
    METADATA_FILE,
    METADATA_VERSION,
    ROS_DISTRO,
    SERIALIZATION_FORMAT,
    TopicInfo,
    build_metadata,
    message_definition,
)
from rollnoise_ros.bag.qos import dump_qos_profiles, parse_qos_profiles, qos_to_dict
from rollnoise_ros.bag.reader import MCAP_MAGIC, BagMessage, BagReader, open_bag
from rollnoise_ros.bag.recover import RecoverResult, recover
from rollnoise_ros.bag.scan import Damage, scan_mcap, verify
from rollnoise_ros.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter

__all__ = [
    *errors.__all__,
    "BagWriter",
    "BagReader",
    "BagMessage",
    "TopicInfo",
    "RecoverResult",
    "Damage",
    "recover",
    "verify",
    "scan_mcap",
    "open_bag",
    "build_metadata",
    "message_definition",
    "qos_to_dict",
    "dump_qos_profiles",
    "parse_qos_profiles",
    "MCAP_MAGIC",
    "METADATA_FILE",
    "METADATA_VERSION",
    "SERIALIZATION_FORMAT",
    "ROS_DISTRO",
    "DEFAULT_CHUNK_SIZE",
]
