"""Atomic file output: a file is written whole or not at all, with ordinary permissions;
:func:`check_output` says before any work whether an output path can be written.
(No matplotlib here, so that ROS nodes can use it cheaply.)"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import uuid
import zipfile
from pathlib import Path

import numpy as np


def _temp_file(path: Path):
    """A new, unique file beside ``path``, created with the permissions of an ordinary file
    (0666 less the umask; mkstemp would make it 0600). Returns (fd, temp path)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise OSError(f"cannot create a temporary file beside {path}")


_TEMP_SUFFIX_LEN = len(".{name}.4194304.0123abcd.tmp") - len("{name}")  # what _temp_file adds


def check_output(name: str, path, directory: bool = False) -> Path:
    """Check, before any work, that ``path`` can be written; return it as a Path.

    ``directory``: the output is a directory (created if missing, files written into it);
    else a file (created or replaced atomically). Raises ValueError with one line naming the
    parameter, the value and why (``--out = '/proc/nope': cannot create files in /proc (No
    such file or directory)``). The test is real: a probe file is created and removed in the
    nearest existing directory (permission bits say nothing for root, /proc or a read-only
    mount), so nothing is left behind and no directory is created.
    """
    text = str(path)
    if not text.strip():
        raise ValueError(f"{name} = {text!r}: must be a path")
    if "\0" in text:
        raise ValueError(f"{name} = {text!r}: contains a NUL character")
    p = Path(text)
    try:
        if p.is_dir() and not directory:
            raise ValueError(f"{name} = {text!r}: is a directory; expected a file name")
        if p.exists() and directory and not p.is_dir():
            raise ValueError(f"{name} = {text!r}: exists and is not a directory")
        if p.exists() and not directory and not p.is_file():
            raise ValueError(f"{name} = {text!r}: exists and is not a regular file")
        where = p if directory else p.parent
        anc = where
        while not anc.exists() and anc != anc.parent:
            if anc.is_symlink():
                raise ValueError(f"{name} = {text!r}: {anc} is a dangling symbolic link")
            anc = anc.parent
        if not anc.is_dir():
            raise ValueError(f"{name} = {text!r}: {anc} is not a directory")
    except OSError as exc:
        raise ValueError(f"{name} = {text!r}: cannot be accessed ({exc.strerror})") from None
    try:
        name_max = os.pathconf(anc, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    parts = [p.name] if not directory else []
    parts += [q.name for q in ([where] if where != anc else []) + list(where.parents) if q != anc]
    for part in [x for x in parts if x]:
        if len(os.fsencode(part)) + (_TEMP_SUFFIX_LEN if part == p.name else 0) > name_max:
            raise ValueError(f"{name} = {text!r}: the name {part!r} is too long for this file system")
    probe = anc / f".rollnoise-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise ValueError(f"{name} = {text!r}: cannot create files in {anc} ({exc.strerror})") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return p


@contextlib.contextmanager
def atomic_path(path, fsync: bool = False):
    """The one way an output file is written: yields a new temporary path beside ``path``
    (created empty, ordinary permissions) for the caller to write; on a normal exit it is
    renamed over ``path`` (after an fsync of the file and its directory when ``fsync``), on
    an exception removed, so ``path`` holds the old file or the whole new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _temp_file(path)
    os.close(fd)
    try:
        yield tmp
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
        if fsync:
            dfd = os.open(path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomic(path, data: bytes | str) -> Path:
    """Write a whole file or nothing (:func:`atomic_path`)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data) if isinstance(data, bytes) else Path(tmp).write_text(data)
    return path


def write_json(path, obj) -> Path:
    return write_atomic(path, json.dumps(obj, indent=1, default=_json_default) + "\n")


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


class NpzStreamWriter:
    """Write a .npz of ``names`` (one 1-D float64 array each, ``n`` samples) chunk by chunk,
    with bounded memory: channels go to memory-mapped .npy files in a temporary directory
    that are zipped (uncompressed, as np.savez does) into the target only on success.
    :meth:`group` adds channels of another length (a stream at another rate): ``capacity``
    is their most samples, each array is cut to what was written."""

    def __init__(self, path, names, n: int):
        self.path = Path(path)
        self.extra = {}
        self._groups = [(tuple(names), int(n))]

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = tempfile.TemporaryDirectory(dir=self.path.parent, prefix=f".{self.path.name}.")
        self.maps, self.pos = [], []
        for names, n in self._groups:
            self._open(names, n)
        return self

    def _open(self, names, n):
        g = len(self.maps)
        self.maps.append(
            [
                np.lib.format.open_memmap(
                    Path(self.tmp.name) / f"g{g}c{i}.npy", mode="w+", dtype=np.float64, shape=(n,)
                )
                for i in range(len(names))
            ]
        )
        self.pos.append(0)

    def group(self, names, capacity: int) -> int:
        """Add channels of their own length (inside the ``with``); returns the group number."""
        self._groups.append((tuple(names), int(capacity)))
        self._open(*self._groups[-1])
        return len(self._groups) - 1

    def write(self, data: np.ndarray, group: int = 0):
        m = data.shape[1]
        pos = self.pos[group]
        for arr, row in zip(self.maps[group], data, strict=False):
            arr[pos : pos + m] = row
        self.pos[group] = pos + m

    def meta(self, **arrays):
        self.extra.update(arrays)

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is None:
                files = []
                for g, ((names, n), maps) in enumerate(zip(self._groups, self.maps, strict=True)):
                    for i, (k, arr) in enumerate(zip(names, maps, strict=True)):
                        arr.flush()
                        file = Path(self.tmp.name) / f"g{g}c{i}.npy"
                        if self.pos[g] < n:  # cut to what was written
                            file = Path(self.tmp.name) / f"g{g}c{i}-cut.npy"
                            np.save(file, arr[: self.pos[g]])
                        files.append((file, k))
                for i, (k, v) in enumerate(self.extra.items()):
                    files.append((Path(self.tmp.name) / f"extra{i}.npy", k))
                    np.save(files[-1][0], np.asarray(v))
                with (
                    atomic_path(self.path) as part,
                    zipfile.ZipFile(part, "w", zipfile.ZIP_STORED, allowZip64=True) as z,
                ):
                    for file, key in files:  # a key may hold '/' (wheelset_0/contact_force)
                        z.write(file, f"{key}.npy")
        finally:
            del self.maps
            self.tmp.cleanup()
        return False
