"""A reference detector of voided (hanging) sleepers from trackside rail displacement
(docs/defects.md §9.2).

A voided sleeper lets the rail above it deflect further under every wheel than the rail over
its healthy neighbours. The detector reads the rail displacement channels of consecutive
trackside sensors (``trackside/<sensor>/rail_displacement``, positive down, at least three),
aligned by sample index, and works on the wheels' deflection peaks:

* **Peaks.** Sample i of a channel is a wheel's peak when its displacement exceeds
  ``presence_m`` and is the largest within ``peak_gap_m`` of track on either side (the first
  of equal values; ``peak_gap_m / v`` in samples). It is decided once the samples after it are
  in, so the peaks do not depend on the chunking.
* **Windows of axles.** The n-th peak of every channel is the n-th axle. After every
  ``window`` axles have passed all the sensors, each sensor's deflection is the median of its
  peaks in the window, and its reference the median of the other sensors' deflections (the
  healthy neighbours outnumber the voids at a site of several sensors). A sensor whose
  deflection exceeds its reference by the factor ``ratio`` and by ``min_excess_m`` is a
  detection at the support nearest to it (``round(x / d)``).

Severity: the excess deflection [m]; confidence 1 - exp(-(ratio / threshold - 1)).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from . import validate
from .monitoring import Detection


class VoidedSleeperDetector:
    """The detector above for sensors at ``positions_m`` [m] (the channels' order) on supports
    spaced ``spacing_m`` [m], at a train speed of ``speed_mps`` [m/s], fed at ``fs_hz`` [Hz]:
    :meth:`push` takes aligned rows (n_sensors, n) of rail displacement [m, positive down]."""

    def __init__(
        self,
        fs_hz: float,
        positions_m,
        spacing_m: float,
        speed_mps: float,
        presence_m: float = 1e-4,
        peak_gap_m: float = 1.0,
        window: int = 4,
        ratio: float = 1.5,
        min_excess_m: float = 1e-4,
    ):
        self.fs = validate.positive("fs_hz", fs_hz, "Hz")
        self.x = np.asarray(positions_m, float)
        if self.x.ndim != 1 or self.x.size < 3:
            raise ValueError(f"voided-sleeper detector: {self.x.size} sensor(s): needs at least 3 to compare")
        self.spacing = validate.positive("spacing_m", spacing_m, "m")
        speed = validate.positive("speed_mps", speed_mps, "m/s")
        self.presence = validate.positive("presence_m", presence_m, "m")
        self.half = max(1, int(round(validate.positive("peak_gap_m", peak_gap_m, "m") / speed * self.fs)))
        self.window = validate.integer("window", window, 1, 1000)
        self.ratio = validate.in_range("ratio", ratio, 1.0, 100.0, lo_open=True)
        self.min_excess = validate.nonnegative("min_excess_m", min_excess_m, "m")
        n_s = self.x.size
        self._tail = None  # the last 2 half + 1 samples not yet decided, and the index of their first
        self._peaks = [[] for _ in range(n_s)]  # per sensor: (sample index, displacement)
        self._decided = 0  # axles evaluated (a multiple of window)

    def push(self, first_sample_index: int, rows) -> list[Detection]:
        """The next aligned samples from ``first_sample_index`` on; the detections completed."""
        x = np.asarray(rows, float)
        if x.ndim != 2 or x.shape[0] != self.x.size:
            raise ValueError(f"rows: shape {x.shape}: must be ({self.x.size}, n)")
        if self._tail is None:
            self._tail = (int(first_sample_index), np.zeros((self.x.size, 0)))
        start, buf = self._tail
        if first_sample_index != start + buf.shape[1]:
            raise ValueError(f"first_sample_index = {first_sample_index}: expected {start + buf.shape[1]}")
        buf = np.concatenate([buf, x], axis=1)
        h = self.half
        n_dec = buf.shape[1] - 2 * h  # samples h .. h + n_dec - 1 have h samples on both sides
        if n_dec > 0:
            run = sliding_window_view(buf, h, axis=1).max(axis=2)  # run[:, j] = max buf[:, j : j + h]
            centre = buf[:, h : h + n_dec]
            peak = (
                (centre > self.presence)
                & (centre > run[:, :n_dec])
                & (centre >= run[:, h + 1 : h + 1 + n_dec])
            )
            for s, i in zip(*np.nonzero(peak), strict=True):
                self._peaks[s].append((start + h + int(i), float(centre[s, i])))
            self._tail = (start + n_dec, buf[:, n_dec:])
        else:
            self._tail = (start, buf)
        return self._evaluate()

    def ratios(self) -> np.ndarray:
        """Per sensor, the median of all its peaks so far over the median of the other
        sensors' (what the threshold ``ratio`` is compared with, window by window); NaN for a
        sensor without peaks."""
        med = np.array([np.median([v for _, v in p]) if p else np.nan for p in self._peaks])
        return np.array([med[s] / np.median(np.delete(med, s)) for s in range(med.size)])

    def _evaluate(self) -> list[Detection]:
        out = []
        while min(len(p) for p in self._peaks) >= self._decided + self.window:
            lo, hi = self._decided, self._decided + self.window
            defl = np.array([np.median([v for _, v in p[lo:hi]]) for p in self._peaks])
            for s in range(self.x.size):
                ref = float(np.median(np.delete(defl, s)))
                r = defl[s] / ref if ref > 0 else math.inf
                if r > self.ratio and defl[s] - ref > self.min_excess:
                    index = self._peaks[s][hi - 1][0]
                    out.append(
                        Detection(
                            "voided_sleeper",
                            index,
                            index / self.fs,
                            hi - 1,
                            float(defl[s] - ref),
                            1.0 - math.exp(-(r / self.ratio - 1.0)),
                            channel=s,
                            support=int(round(self.x[s] / self.spacing)),
                            deflection_m=float(defl[s]),
                            reference_m=ref,
                            fs_hz=self.fs,
                        )
                    )
            self._decided = hi
        return out
