"""What one advance of the simulator produces: the unit every output stage is fed with.

A :class:`Span` holds, for the samples ``[chunk.first_sample_index, + chunk.n_samples)`` of
one :meth:`rollnoise_core.timedomain.Simulator.advance`, the wheelset channels, the streams
that the output stages (trackside sensors, measurement chains) completed meanwhile at their
own rates, the ground-truth events of the engine samples computed meanwhile, and the track
position of every wheelset's contact at the chunk's first sample. Units: SI, with the
package's sign conventions (rollnoise_core docstring).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .chunk import Chunk
from .defects import GroundTruthEvent


@dataclass(frozen=True)
class Span:
    """``chunk``: the wheelset channels (``wheelset_<k>/<quantity>``); ``streams``: by stream
    name (``trackside/<sensor>``, ``measured/<name>``), each a contiguous Chunk with its own
    index and rate, trailing the engine by its filter delays; ``events``: ground-truth events
    (defects.GroundTruthEvent) in sample order, possibly a few samples past the chunk (the
    engine runs ahead by a block plus the look-ahead); ``positions_m``: track position [m] of
    each wheelset's contact at ``chunk.first_sample_index``."""

    chunk: Chunk
    streams: dict[str, Chunk] = field(default_factory=dict)
    events: tuple[GroundTruthEvent, ...] = ()
    positions_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def first_sample_index(self) -> int:
        return self.chunk.first_sample_index

    @property
    def n_samples(self) -> int:
        return self.chunk.n_samples

    def events_before(self, end_index: int) -> list[GroundTruthEvent]:
        """The events at engine samples below ``end_index`` (a run's last sample + 1)."""
        return [e for e in self.events if e.sample_index < end_index]
