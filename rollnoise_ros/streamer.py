"""The simulator node's drive loop: compute, pace and publish chunks, and apply runtime changes
between two of them (no ROS here).

:class:`Streamer` runs in the node's stream thread. Each chunk is one ``source.advance(n)``
(:class:`rollnoise_core.span.Span`: the wheelset chunk, the trackside, measured and microphone
streams it completed, its ground-truth events, the wheelsets' track positions); the pacer
(:class:`rollnoise_ros.pacing.Pacer`) says when chunk k may go out, the ``publish(span)``
callback sends it. Computed, unpublished spans wait in a queue, normally at most one: a chunk
is computed, then published when it is due.

Runtime changes (:class:`rollnoise_ros.scheduler.ChangeScheduler`) are applied between two
chunks, so ``first_sample_index`` has no gap. Unpaced (``pacing:=max``) a ready change is
applied at once. Paced, ``set_scenario`` takes tens of milliseconds (mostly its validation),
longer than a chunk may wait: the streamer first computes chunks covering ``APPLY_AHEAD_S``
ahead with the old scenario (at most ``APPLY_AHEAD_MAX``), applies the change in a helper
thread while it publishes them on time, and computes the next chunk after the apply ended (if
the queue runs dry first, it waits for the apply). The change so applies from the first chunk
computed after it, and :meth:`~rollnoise_ros.scheduler.ChangeScheduler.applied` (the node's
latched Scenario) runs in the stream thread before that chunk is published. An error of the
apply ends the run (raised by :meth:`Streamer.run`).

Unpaced, every ``ack_every`` chunks the ``flow_control()`` callback waits for the subscribers'
acknowledgements and returns how many topics timed out (:meth:`StreamStats.flow_wait`).

:class:`WithMicrophone` is the source of a simulator with a microphone riding on it;
:class:`GroundTruth` holds the engine's ground-truth events until the chunk that holds their
sample is published.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time

from rollnoise_ros.pacing import Stopped

__all__ = ["APPLY_AHEAD_MAX", "APPLY_AHEAD_S", "EVENTS_KEPT", "GroundTruth", "Streamer", "WithMicrophone"]

#: Paced streams: before a prepared change is applied, chunks covering this much time are
#: computed ahead, so the stream thread keeps publishing on time while a helper thread runs
#: Simulator.set_scenario (~60 ms here, mostly its validation). Capped at APPLY_AHEAD_MAX chunks.
APPLY_AHEAD_S = 0.25
APPLY_AHEAD_MAX = 256
EVENTS_KEPT = 100000  # ground-truth events listed in GroundTruth.kept (all are counted)


class WithMicrophone:
    """A simulator with a :class:`rollnoise_core.runs.MicrophoneStream` riding on it, as
    one source: changes are checked and applied on both, ``prepare`` is the simulator's (the
    far rail's simulator loads the same table), and each span gets the pressure samples the
    microphone completed as stream ``stream`` (none while its delay fills)."""

    def __init__(self, sim, mic, stream: str = "microphone"):
        self.sim, self.mic, self.stream = sim, mic, stream

    def check(self, new) -> None:
        self.sim.check(new)
        self.mic.check(new)

    def prepare(self, new) -> None:
        self.sim.prepare(new)

    def set_scenario(self, new) -> int:
        valid_from = self.sim.set_scenario(new)
        self.mic.set_scenario(new)
        return valid_from

    def advance(self, n: int):
        span = self.sim.advance(n)
        pressure = self.mic.push(span.chunk)
        if not pressure:
            return span
        return dataclasses.replace(span, streams={**span.streams, self.stream: pressure[0]})


class GroundTruth:
    """Ground-truth events between the engine and the publisher. The engine finds an event up
    to a block before the chunk that holds it: :meth:`due` keeps it until that chunk is out."""

    def __init__(self, kept: int = EVENTS_KEPT):
        self.pending = []  # computed, not yet due
        self.published = 0  # events given out by due()
        self.kept = []  # the first ``kept`` of them, as dicts (summary_json)
        self._keep = int(kept)

    def due(self, events, end: int) -> list:
        """Add a span's ``events``; return, in sample order, those before sample ``end``
        (the end of the chunk just published), which are then counted as published."""
        self.pending += events
        due = [e for e in self.pending if e.sample_index < end]
        self.pending = [e for e in self.pending if e.sample_index >= end]
        room = self._keep - len(self.kept)
        self.kept += [e.to_dict() for e in due[: max(room, 0)]]
        self.published += len(due)
        return due


class _Apply:
    """``changes.apply(ready)`` in a helper thread; :meth:`result` re-raises its error."""

    def __init__(self, changes, ready):
        self._changes, self._ready = changes, ready
        self._change = self._error = None
        self._thread = threading.Thread(target=self._run, name="apply")
        self._thread.start()

    def _run(self):
        try:
            self._change = self._changes.apply(self._ready)
        except BaseException as exc:  # re-raised by the stream thread
            self._error = exc

    def done(self) -> bool:
        return not self._thread.is_alive()

    def result(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._change


class Streamer:
    """The drive loop (module docstring) of ``source`` in chunks of ``chunk_size`` samples.

    ``pacer``: has ``paced``, ``wait(k, stop)`` (lateness or None; raises Stopped) and
    ``chunks_ahead(seconds, cap)``; ``stats``: a :class:`rollnoise_ros.stats.StreamStats`;
    ``publish(span)``: sends chunk k; ``changes``: a ChangeScheduler, or None (no runtime
    changes); ``flow_control()``: returns the number of topics whose acknowledgements timed
    out; ``n_chunks``: chunks to publish (None: until stopped).
    """

    def __init__(
        self,
        source,
        chunk_size: int,
        pacer,
        stats,
        publish,
        changes=None,
        flow_control=None,
        ack_every: int = 40,
        n_chunks: int | None = None,
        clock=time.perf_counter,
    ):
        self.source, self.n = source, int(chunk_size)
        self.pacer, self.stats, self.publish = pacer, stats, publish
        self.changes, self.flow_control = changes, flow_control
        self.ack_every, self.n_chunks = int(ack_every), n_chunks
        self.clock = clock
        self.queue: collections.deque = collections.deque()  # computed, not yet published
        self.computed = 0  # chunks computed so far
        self.published = 0  # chunks published so far

    def _more(self, count: int) -> bool:
        return self.n_chunks is None or count < self.n_chunks

    def _step(self) -> None:
        t = self.clock()
        self.queue.append(self.source.advance(self.n))
        self.stats.busy["step_s"] += self.clock() - t
        self.computed += 1

    def _start_change(self):
        """Apply a ready change now (unpaced; None) or start applying it behind chunks computed
        ahead (paced; the running apply)."""
        ready = self.changes.take_ready()
        if ready is None:
            return None
        if not self.pacer.paced:
            self.changes.applied(self.changes.apply(ready))
            return None
        ahead = self.pacer.chunks_ahead(APPLY_AHEAD_S, APPLY_AHEAD_MAX)
        while len(self.queue) < ahead and self._more(self.computed):
            self._step()
        return _Apply(self.changes, ready)

    def run(self, stop: threading.Event) -> None:
        """Stream until ``n_chunks`` are published or ``stop`` is set."""
        pacer, stats, clock = self.pacer, self.stats, self.clock
        applying = None
        while not stop.is_set() and self._more(self.published):
            if applying is not None and applying.done():
                change, applying = applying.result(), None
                self.changes.applied(change)
            if applying is None and self.changes is not None:
                applying = self._start_change()
            if not self.queue:
                if applying is not None:  # ran dry before the apply ended: it must end first
                    applying.result()
                    continue
                self._step()
            span = self.queue.popleft()
            try:
                lateness = pacer.wait(self.published, stop)
            except Stopped:
                break
            t = clock()
            self.publish(span)
            stats.busy["publish_s"] += clock() - t
            self.published += 1
            stats.published(lateness)
            if not pacer.paced and self.flow_control is not None and self.published % self.ack_every == 0:
                t = clock()
                stats.flow_wait(self.flow_control())
                stats.busy["flow_wait_s"] += clock() - t
        if applying is not None:
            applying.result()
