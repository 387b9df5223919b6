"""The errors of the bag code: one class per way a bag can fail, all :class:`BagError`.

Every one is a single line that names the file or directory it is about (also in its
``path`` attribute) and, where something can be done, the command that does it
(``rollnoise-bag recover DIR``). Callers choose what to do by the class, never by the text:

=================== ===========================================================================
BagNotFound         the bag path does not exist, a file its metadata.yaml lists is missing, or
                    the directory holds no bag file (nothing to open or to recover)
BagUnsupported      not a rosbag2 MCAP bag that this code reads: not MCAP, another storage
                    (sqlite3), metadata version, file or message compression, an MCAP profile
                    other than ``ros2``, a message encoding other than ``cdr``, or several
                    ``.mcap`` files without a metadata.yaml
BagMetadataError    metadata.yaml (or a topic's QoS profiles) cannot be read or is not
                    rosbag2's; :func:`~rollnoise_ros.bag.recover` rebuilds it from the MCAP
BagDamaged          the MCAP data is damaged: a chunk's CRC, an unreadable header, index or
                    record; recover keeps what is intact
BagTruncated        (a BagDamaged) the MCAP file ends early, as an interrupted recording
                    leaves it, or is empty
BagExists           the writer's output path exists and is not an empty directory
BagAccessError      the operating system refuses: a bag file cannot be read, or the bag
                    directory or file cannot be created or written
=================== ===========================================================================
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "BagError",
    "BagNotFound",
    "BagUnsupported",
    "BagMetadataError",
    "BagDamaged",
    "BagTruncated",
    "BagExists",
    "BagAccessError",
]


class BagError(Exception):
    """A bag that cannot be used: missing, foreign, truncated or corrupt. One-line text;
    ``path`` is the file or directory the message is about (None if there is none)."""

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        super().__init__(" ".join(str(message).split()))
        self.path = Path(path) if path is not None else None

    def __reduce__(self):  # picklable with its path (the text is already one line)
        return type(self), (str(self), self.path)


class BagNotFound(BagError):
    """No bag there: the path does not exist, a listed file is missing, or no bag file."""


class BagUnsupported(BagError):
    """A foreign bag, or a rosbag2 bag in a storage or form this code does not read."""


class BagMetadataError(BagError):
    """metadata.yaml (or a topic's QoS profiles) unreadable or not rosbag2's."""


class BagDamaged(BagError):
    """The MCAP data is damaged (CRC, unreadable record or index)."""


class BagTruncated(BagDamaged):
    """The MCAP file ends early (an interrupted recording) or is empty."""


class BagExists(BagError):
    """The writer's output path exists and is not an empty directory."""


class BagAccessError(BagError):
    """The operating system refuses to read a bag file or to create or write one."""
