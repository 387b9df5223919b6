"""The output stages inside the Simulator: the trackside sensors and the measurement chains,
and the streams they complete until :meth:`rollnoise_core.timedomain.Simulator.advance` takes
them into its Span (docs/engine.md §5).

The trackside sensors are fed inside the engine's loop with its rows (every wheelset's force [N]
and contact position [m] per engine sample); each measurement chain (a
:class:`~rollnoise_core.stages.Stage`) with the chunks of the channel it measures, a wheelset's
or a sensor's.
"""

from __future__ import annotations

import numpy as np

from .chunk import Chunk
from .scenario import Scenario
from .sensors import MeasurementChain
from .trackside import TracksideStage

PENDING_MAX = 1 << 24  # samples a stream may hold between two advance() calls


class OutputStages:
    """The stages of scenario ``s`` at the engine rate ``fs_hz``: trackside sensors at half the
    rate when ``f_max_hz <= 0.2 fs_hz`` (their tables ``ir_s`` long, wheels within ``reach_m``,
    preloads ``p0`` [N]; after the wheels, sources that do not move at ``fixed_x_m`` [m], at rest
    before the run; ``form`` of their transfer, trackside.FORMS, None for
    trackside.DEFAULT_FORM; on ``threads``), and one chain per measurement. ``builds``: how each table was
    obtained (cache.CacheInfo)."""

    def __init__(
        self,
        s: Scenario,
        fs_hz,
        f_max_hz,
        ir_s,
        reach_m,
        p0: np.ndarray,
        fixed_x_m: np.ndarray,
        progress,
        use_cache,
        form=None,
        threads=1,
    ):
        self._pending: dict[str, list[Chunk]] = {}
        self.measurements = s.measurements
        self.trackside = None
        self.builds = []
        if s.sensors:
            decimation = 2 if f_max_hz <= 0.2 * fs_hz else 1  # half the rate when the band allows
            self.trackside = TracksideStage(
                s.track,
                s.sensors,
                fs_hz,
                decimation,
                ir_s,
                reach_m,
                np.concatenate([p0, np.zeros(len(fixed_x_m))]),
                progress,
                use_cache,
                form,
                threads,
                fixed_x_m,
            )
            self.builds.extend(self.trackside.builds)
        self.chains = {}
        for m in s.measurements:
            fs_in = self.trackside.fs if m.channel.startswith("trackside/") else fs_hz
            self.chains[m.name] = MeasurementChain(m, fs_in)

    def _pend(self, stream: str, chunk: Chunk):
        if chunk.n_samples == 0:
            return
        queue = self._pending.setdefault(stream, [])
        queue.append(chunk)
        if sum(c.n_samples for c in queue) > PENDING_MAX:
            raise RuntimeError(
                f"stream {stream}: more than {PENDING_MAX} samples in one advance(); advance in smaller spans"
            )

    def push_engine(self, index: int, force: np.ndarray, position: np.ndarray) -> None:
        """The engine's rows from sample ``index``: into the trackside sensors and the chains
        that measure them."""
        if self.trackside is not None:
            for name, chunk in self.trackside.push(index, force, position).items():
                self._pend(f"trackside/{name}", chunk)
                self.measure(f"trackside/{name}", chunk)

    def measure(self, prefix: str, chunk: Chunk) -> None:
        """Feed the measurement chains of the channels ``prefix/<quantity>`` in ``chunk``."""
        for m in self.measurements:
            head, _, _ = m.channel.rpartition("/")
            if head == prefix:
                for out in self.chains[m.name].push(chunk):
                    self._pend(f"measured/{m.name}", out)

    def take(self) -> dict[str, Chunk]:
        """Everything completed since the last call, by stream: ``trackside/<sensor>`` (a
        sensor's ideal channels at the stage rate) and ``measured/<name>`` (a measurement at its
        own rate), each one contiguous Chunk; they trail the engine by their filters' delays."""
        out = {k: Chunk.concatenate(v) for k, v in self._pending.items() if v}
        self._pending = {}
        return out
