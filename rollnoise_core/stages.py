"""The streaming protocol of the output stages: a chunk in, the chunks it completes out.

A :class:`Stage` is a block with its state inside (filters, rings, partial segments), in the
manner of acoular's generators: :meth:`Stage.push` takes the next chunk of its input (contiguous
sample indices, in order) and returns the output chunks that this input completes, possibly
none, each stamped with its own first sample index and rate; the output does not depend on how
the input is cut. :meth:`Stage.process` is the generator form over an iterable of chunks, and
``a | b`` chains two stages (``b`` is fed with ``a``'s output)::

    chain = MeasurementChain(spec, fs) | OtherStage(...)
    for out in chain.process(span.chunk for span in sim.spans(n, 4096)):
        ...

The stages of the package follow it: the measurement chains
(rollnoise_core.sensors.MeasurementChain) and the microphone beside a simulator
(rollnoise_core.runs.MicrophoneStream). The trackside sensors (rollnoise_core.trackside) are
fed inside the engine's loop with its rows, and the detectors (rollnoise_core.monitoring) take
chunks and return detections rather than chunks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator

from .chunk import Chunk


class Stage(ABC):
    """A streaming block (module docstring)."""

    @abstractmethod
    def push(self, chunk: Chunk) -> list[Chunk]:
        """The output chunks that ``chunk`` (the next input samples) completes."""

    def process(self, chunks: Iterable[Chunk]) -> Iterator[Chunk]:
        """Feed ``chunks`` in order and yield every output chunk as it is completed."""
        for chunk in chunks:
            yield from self.push(chunk)

    def __or__(self, other: Stage) -> Chain:
        return Chain(self, other)


class Chain(Stage):
    """Stages in series: each output chunk of one is pushed into the next."""

    def __init__(self, *stages: Stage):
        flat = []
        for s in stages:
            if not isinstance(s, Stage):
                raise ValueError(f"stages: {type(s).__name__} is not a rollnoise_core.stages.Stage")
            flat.extend(s.stages if isinstance(s, Chain) else [s])
        self.stages = tuple(flat)

    def push(self, chunk: Chunk) -> list[Chunk]:
        out = [chunk]
        for stage in self.stages:
            out = [o for c in out for o in stage.push(c)]
        return out
