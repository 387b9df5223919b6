"""Where a channel rests: the exact zeros a wheelset's channels carry while ``wheels: seen``
holds it in its static equilibrium outside the sensors' view (docs/engine.md §4.8).

:class:`RestSplitter` cuts a channel's chunks into the moving parts a detector may read, so
that what it reads does not depend on how the channel is chunked (``monitoring.Monitor``).
"""

from __future__ import annotations

import math

import numpy as np

#: A run of at least this many exact zeros is a rest (a moving channel has none).
REST_SAMPLES = 64


class RestSplitter:
    """The moving parts of one channel, chunk by chunk.

    A rest is a run of at least :data:`REST_SAMPLES` exact zeros, or the zeros that follow a
    rest or that the channel starts with. A shorter run of zeros at the end of a chunk is held
    back until the next chunk decides whether it is a rest; if the next chunk does not follow
    on (a gap in the indices), they are dropped. After a rest the channel is read only from
    ``start_s`` [s] after its first moving sample (the wheelset's start-up ramp)."""

    def __init__(self, start_s: float):
        self.start_s = start_s
        self._start = None  # first sample index to read; -1: at rest; None: nothing seen yet
        self._held = 0  # zeros held back before the next chunk
        self._next = None  # the index the next chunk should start at

    def split(self, first: int, fs_hz: float, x: np.ndarray) -> list[tuple[int, np.ndarray, bool]]:
        """The parts of samples ``x`` (from index ``first``, at ``fs_hz`` [Hz]) to read, as
        (first index, samples, whether the channel comes to rest after them)."""
        held = self._held if first == self._next else 0
        self._next = first + x.size
        xx = np.concatenate([np.zeros(held), x]) if held else x
        first -= held
        start = self._start
        moving = np.flatnonzero(xx)
        if start is None:
            start = -1 if moving.size == 0 or moving[0] > 0 else first
        ramp = math.ceil(round(self.start_s * fs_hz, 6))
        parts, lo, hold = [], 0, 0

        def read(hi: int, rests: bool) -> None:
            nonlocal start
            if start < 0:
                start = first + lo + ramp
            k = min(max(lo, start - first), hi)
            parts.append((first + k, xx[k:hi], rests))

        bounds = np.concatenate([[-1], moving, [xx.size]])  # the zero runs lie between them
        gaps = np.flatnonzero(np.diff(bounds) > 1)
        for r0, r1 in zip((bounds[gaps] + 1).tolist(), bounds[gaps + 1].tolist(), strict=True):
            if r1 - r0 < REST_SAMPLES and not (r0 == 0 and start < 0):  # not (yet) a rest
                hold = r1 - r0 if r1 == xx.size else 0
                continue
            if r0 > lo:
                read(r0, True)
            elif start >= 0:
                parts.append((first + r0, xx[:0], True))
            start, lo = -1, r1
        if lo < xx.size - hold:
            read(xx.size - hold, False)
        self._held, self._start = hold, start
        return parts
