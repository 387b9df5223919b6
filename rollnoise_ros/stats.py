"""Statistics of the streams (no ROS here): what a publisher achieved, what a consumer lost.

:class:`StreamStats` (the simulator): chunks and samples published, real-time factor,
lateness of the paced chunks (a deadline miss is a chunk published more than
``late_after_s`` after its due time, :mod:`rollnoise_ros.pacing`), the flow-control
waits of an unpaced stream and the time the stream thread spent stepping, publishing
and waiting. The lateness of the last ``LATENESS_WINDOW`` chunks is kept in a ring
allocated at start, so memory is the same after an hour as after a second.

:class:`Intake` (record, spectra): what a consumer lost and how far behind it is. A
consumer's chunk subscriptions hold at most ``topics.CONSUMER_DEPTH`` messages, and a
publisher keeps ``topics.CHUNK_DEPTH``, so a consumer that falls behind loses messages
instead of growing without bound. They must not be lost silently: :class:`Intake` counts
them from the publisher's sequence numbers (DDS numbers each writer's samples 1, 2, 3, ...;
rclpy gives it as ``publication_sequence_number`` in the message info) and measures the
lag of the callbacks (callback time minus the DDS receive time). Sequence numbers are per
writer and the message info does not say which writer sent a message, so a topic is only
counted while it has a single publisher (:meth:`Intake.publishers`); a number lower than
the last one is a restarted publisher, not a loss.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["Intake", "StreamStats", "TopicIntake", "LATENESS_WINDOW"]

LATENESS_WINDOW = 100_000  # chunks kept for the lateness percentiles


class StreamStats:
    """Throughput and lateness of one published stream of ``chunk_size``-sample chunks."""

    def __init__(self, fs_hz: float, chunk_size: int, late_after_s: float, window: int = LATENESS_WINDOW):
        self.fs_hz, self.chunk_size, self.late_after_s = float(fs_hz), int(chunk_size), float(late_after_s)
        self.chunks = 0
        self.late = 0
        # filled now: the ring's pages count from the start
        self.lateness = np.full(int(window), np.nan)
        self.n_lateness = 0
        self.max_lateness = 0.0
        self.flow_waits = 0
        self.flow_timeouts = 0
        self.busy = {"step_s": 0.0, "publish_s": 0.0, "flow_wait_s": 0.0}  # stream thread time
        self.t_start: float | None = None
        self.t_end: float | None = None
        self._window = (time.monotonic(), 0, 0)  # (time, chunks, late) at the last window()

    def published(self, lateness: float | None) -> None:
        """One chunk went out, ``lateness`` [s] after its due time (None: unpaced)."""
        self.chunks += 1
        if lateness is None:
            return
        self.lateness[self.n_lateness % self.lateness.size] = lateness
        self.n_lateness += 1
        self.max_lateness = max(self.max_lateness, lateness)
        if lateness > self.late_after_s:
            self.late += 1

    def flow_wait(self, timeouts: int) -> None:
        """One flow-control wait, ``timeouts`` of whose acknowledgements did not come."""
        self.flow_waits += 1
        self.flow_timeouts += timeouts

    @property
    def samples(self) -> int:
        return self.chunks * self.chunk_size

    def window(self, now: float | None = None) -> tuple[float, int]:
        """(real-time factor, late chunks) since the last call."""
        now = time.monotonic() if now is None else now
        t, chunks, late = self._window
        self._window = (now, self.chunks, self.late)
        rtf = (self.chunks - chunks) * self.chunk_size / self.fs_hz / (now - t) if now > t else 0.0
        return rtf, self.late - late

    def summary(self, now: float | None = None, percentiles: bool = True) -> dict:
        """The figures of the run so far (JSON-able; lateness in ms, None where undefined)."""
        end = self.t_end or (time.monotonic() if now is None else now)
        wall = (end - self.t_start) if self.t_start is not None else 0.0
        n = min(self.n_lateness, self.lateness.size)
        lat = self.lateness[:n] if percentiles else np.zeros(0)
        paced = self.n_lateness > 0
        return {
            "chunks_per_topic": self.chunks,
            "samples": self.samples,
            "simulated_s": self.samples / self.fs_hz,
            "wall_s": wall,
            "real_time_factor": (self.samples / self.fs_hz / wall) if wall > 0 else None,
            "late_chunks": self.late,
            "late_fraction": (self.late / self.chunks) if self.chunks and paced else None,
            "late_after_s": self.late_after_s,
            "lateness_p50_ms": float(np.percentile(lat, 50) * 1e3) if lat.size else None,
            "lateness_p99_ms": float(np.percentile(lat, 99) * 1e3) if lat.size else None,
            "lateness_max_ms": self.max_lateness * 1e3 if paced else None,
            "flow_control_waits": self.flow_waits,
            "flow_control_timeouts": self.flow_timeouts,
            "stream_time_s": dict(self.busy),
        }


@dataclass
class TopicIntake:
    """Loss bookkeeping of one topic."""

    messages: int = 0
    lost: int = 0  # messages missing between received ones
    gaps: int = 0  # places where messages were missing
    restarts: int = 0  # the publisher started again (sequence number went back)
    last_seq: int | None = None
    single_publisher: bool = True


class Intake:
    """Loss and lag bookkeeping of one consumer, per topic; ``window()`` for periodic reports."""

    def __init__(self):
        self.topics: dict[str, TopicIntake] = {}
        self.lag_max_s = 0.0  # over the whole run
        self._lag_window_s = 0.0
        self._lost_reported = 0
        self._recent: list[tuple[float, int]] = []  # (when reported, how many) of the held losses

    def publishers(self, topic: str, count: int) -> None:
        """Tell how many publishers ``topic`` has (sequence gaps count only with one)."""
        t = self.topics.setdefault(topic, TopicIntake())
        single = count <= 1
        if single != t.single_publisher:
            t.last_seq = None  # the numbers of another writer are no reference
        t.single_publisher = single

    def add(self, topic: str, seq: int | None, received_ns: int | None, now_ns: int) -> int:
        """One message taken by a callback; returns how many were lost just before it."""
        t = self.topics.setdefault(topic, TopicIntake())
        t.messages += 1
        if received_ns:
            lag = max(0.0, (now_ns - received_ns) / 1e9)
            self.lag_max_s = max(self.lag_max_s, lag)
            self._lag_window_s = max(self._lag_window_s, lag)
        lost = 0
        if seq and t.single_publisher:
            if t.last_seq is not None:
                if seq > t.last_seq + 1:
                    lost = seq - t.last_seq - 1
                    t.lost += lost
                    t.gaps += 1
                elif seq <= t.last_seq:
                    t.restarts += 1
            t.last_seq = seq
        return lost

    @property
    def lost(self) -> int:
        return sum(t.lost for t in self.topics.values())

    def window(self, hold_s: float = 0.0, now: float | None = None) -> tuple[int, float]:
        """(messages lost, max lag [s]) since the last call; with ``hold_s``, the losses reported
        within the last ``hold_s`` [s] (monotonic clock) count too, so that a report of a loss
        outlives a diagnostics message or two that does not get through."""
        now = time.monotonic() if now is None else now
        lost, lag = self.lost - self._lost_reported, self._lag_window_s
        self._lost_reported += lost
        self._lag_window_s = 0.0
        if lost:
            self._recent.append((now, lost))
        self._recent = [(t, n) for t, n in self._recent if now - t < hold_s]
        return (sum(n for _, n in self._recent) if hold_s else lost), lag

    def summary(self) -> dict:
        return {
            "lost_messages": self.lost,
            "lag_max_s": self.lag_max_s,
            "topics": {
                name: {
                    "messages": t.messages,
                    "lost": t.lost,
                    "gaps": t.gaps,
                    "publisher_restarts": t.restarts,
                    "loss_counted": t.single_publisher,
                }
                for name, t in self.topics.items()
            },
        }
