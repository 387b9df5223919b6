"""What the virtual sensors are: fixed trackside rail sensors, and measurement chains that
turn any ideal channel into what a real sensor records (docs/engine.md §5).

* :class:`TracksideSensor`: a rail accelerometer at a fixed track position (vertical rail
  displacement, velocity and acceleration there), optionally with the two shear gauges of a
  wheel-load channel in a sleeper crib (trackside.py computes them).
* :class:`Measurement`: an ideal channel (``wheelset_<k>/<quantity>`` of the engine or
  ``trackside/<sensor>/<quantity>``) through a sensor chain, each stage optional and off by
  default: resampling to the sensor's own rate through an anti-alias filter, a white noise
  floor, clipping at the full scale, quantisation. :class:`MeasurementChain` runs it on a
  stream, chunk by chunk, with the same output whatever the chunking.

Noise densities are one-sided (mean square = density^2 x bandwidth, docs/physics.md §1):
``noise_density`` 1e-3 m/s^2/sqrt(Hz) at 10 kHz is an rms of 1e-3 sqrt(5000) = 0.071 m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from . import validate
from .chunk import Chunk
from .stages import Stage

WHEELSET_QUANTITIES = (  # (quantity, unit) of every wheelset's engine channels
    ("contact_force", "N"),
    ("rail_displacement", "m"),
    ("rail_velocity", "m/s"),
    ("rail_acceleration", "m/s^2"),
    ("wheel_displacement", "m"),
    ("wheel_velocity", "m/s"),
    ("wheel_acceleration", "m/s^2"),
    ("axlebox_acceleration", "m/s^2"),
    ("compression", "m"),
    ("contact_position", "m"),
    ("roughness", "m"),
)
TRACKSIDE_QUANTITIES = (("rail_displacement", "m"), ("rail_velocity", "m/s"), ("rail_acceleration", "m/s^2"))
LOAD_QUANTITIES = (("shear_force_1", "N"), ("shear_force_2", "N"), ("wheel_load", "N"))
TAPS_PER_PHASE = 48  # resampling filter length per polyphase branch
NOISE_BLOCK = 4096  # noise samples drawn per seeded block


@dataclass(frozen=True)
class TracksideSensor:
    """A fixed rail sensor: ``name`` (a letter, then letters, digits, _), track position
    ``x_m`` [m] of the rail accelerometer; ``shear_gauges_m``: positions x1 < x2 [m] of the
    two shear gauges of a wheel-load channel in one crib, or None. Supports are at multiples
    of the track's spacing."""

    name: str
    x_m: float
    shear_gauges_m: tuple[float, float] | None = None

    def __post_init__(self):
        validate.identifier("sensor name", self.name)
        validate.in_range(f"sensor {self.name} x_m", self.x_m, -1e6, 1e6, "m")
        if self.shear_gauges_m is not None:
            if len(self.shear_gauges_m) != 2:
                raise ValueError(
                    f"sensor {self.name} shear_gauges_m = {self.shear_gauges_m!r}: must be two positions"
                )
            gauges = tuple(validate.in_range(f"sensor {self.name} shear_gauges_m", x, -1e6, 1e6, "m")
                           for x in self.shear_gauges_m)  # fmt: skip
            object.__setattr__(self, "shear_gauges_m", gauges)

    @property
    def channels(self) -> tuple[tuple[str, str], ...]:
        """(quantity, unit) of the sensor's stream."""
        return TRACKSIDE_QUANTITIES + (LOAD_QUANTITIES if self.shear_gauges_m is not None else ())

    def check_on(self, spacing_m: float):
        """The gauges must lie inside one crib (between two supports, at multiples of d)."""
        if self.shear_gauges_m is None:
            return
        x1, x2 = self.shear_gauges_m
        b1, b2 = x1 / spacing_m, x2 / spacing_m
        inside = min(b1 - np.floor(b1), np.ceil(b2) - b2) > 1e-6
        if not (x1 < x2 and np.floor(b1) == np.floor(b2) and inside):
            raise ValueError(
                f"sensor {self.name} shear_gauges_m = ({x1:g}, {x2:g}): must be x1 < x2 inside one crib "
                f"(between two supports; supports are at multiples of {spacing_m:g} m)"
            )


@dataclass(frozen=True)
class Measurement:
    """One measured channel.

    name: the stream's name; channel: the ideal channel it measures, ``wheelset_<k>/<quantity>``
    or ``trackside/<sensor>/<quantity>``; fs_hz: its sample rate (None: that of the channel),
    reached by a polyphase anti-alias filter (pass band to 0.45 of the lower rate); noise_density:
    white noise [unit/sqrt(Hz)], one-sided, seeded by ``seed``; full_scale: the range +-full_scale
    [unit], clipped (None: no limit); bits: quantisation of +-full_scale into 2^bits steps
    (needs full_scale)."""

    name: str
    channel: str
    fs_hz: float | None = None
    noise_density: float = 0.0
    full_scale: float | None = None
    bits: int | None = None
    seed: int = 0

    def __post_init__(self):
        validate.identifier("measurement name", self.name)
        parts = self.channel.split("/") if isinstance(self.channel, str) else []
        if not (len(parts) == 2 and parts[0].startswith("wheelset_")) and not (
            len(parts) == 3 and parts[0] == "trackside"
        ):
            raise ValueError(
                f"measurement {self.name} channel = {self.channel!r}: must be 'wheelset_<k>/<quantity>' "
                "or 'trackside/<sensor>/<quantity>'"
            )
        if self.fs_hz is not None:
            validate.in_range(f"measurement {self.name} fs_hz", self.fs_hz, 100.0, 409600.0, "Hz")
        validate.nonnegative(f"measurement {self.name} noise_density", self.noise_density)
        if self.full_scale is not None:
            validate.positive(f"measurement {self.name} full_scale", self.full_scale)
        if self.bits is not None:
            validate.integer(f"measurement {self.name} bits", self.bits, 2, 32)
            if self.full_scale is None:
                raise ValueError(f"measurement {self.name} bits = {self.bits}: needs full_scale")
        validate.integer(f"measurement {self.name} seed", self.seed, 0, 2**63 - 1)


class MeasurementChain(Stage):
    """Runs a :class:`Measurement` on a stream at ``fs_in_hz``, a :class:`~rollnoise_core.stages.Stage`:
    ``push(chunk)`` takes the next samples of a chunk holding the ideal channel (its quantity,
    the last part of ``spec.channel``, in order) and returns the measured samples completed (a
    list of at most one Chunk with the one channel ``spec.name`` in the input's unit, at
    ``fs_hz``), stamped with their index on that rate (sample j at t = j / fs_hz, the same instant
    as ideal sample j fs_in / fs_hz: the filter's delay is compensated, so the output trails the
    input by half the filter)."""

    def __init__(self, spec: Measurement, fs_in_hz: float):
        self.spec = spec
        self.quantity = spec.channel.rpartition("/")[2]
        self.fs_in = fs_in_hz
        self.fs = spec.fs_hz or fs_in_hz
        ratio = Fraction(self.fs / fs_in_hz).limit_denominator(1000)
        if abs(float(ratio) - self.fs / fs_in_hz) > 1e-9 * self.fs / fs_in_hz:
            raise ValueError(
                f"measurement {spec.name} fs_hz = {self.fs:g}: must be a ratio of small integers "
                f"(denominator <= 1000) of the channel's {fs_in_hz:g} Hz"
            )
        self.up, self.down = ratio.numerator, ratio.denominator
        if self.up == self.down == 1:
            self.poly = None
        else:
            n = TAPS_PER_PHASE * max(self.up, self.down) + 1
            cutoff = 0.9 * min(1.0, self.up / self.down) / self.up  # of the up-sampled Nyquist
            import scipy.signal  # here: a scenario (which names its sensors) loads no scipy

            h = scipy.signal.firwin(n, cutoff, window=("kaiser", 8.0)) * self.up
            self.centre = (n - 1) // 2
            taps = -(-n // self.up)
            padded = np.zeros(taps * self.up)
            padded[:n] = h
            self.poly = padded.reshape(taps, self.up).T  # poly[phase, t] = h[phase + t up]
        self.sigma = spec.noise_density * np.sqrt(0.5 * self.fs)
        self._x = np.zeros(0)
        self._x0 = 0  # input index of _x[0]
        self._started = False
        self._next = 0  # next output index
        self.clipped = 0

    def push(self, chunk: Chunk) -> list[Chunk]:
        out = self._run(chunk.first_sample_index, chunk[self.quantity])
        unit = chunk.units[chunk.names.index(self.quantity)]
        return [Chunk(out[0], self.fs, (self.spec.name,), (unit,), out[1][None, :])] if out[1].size else []

    def _run(self, first_index: int, x: np.ndarray) -> tuple[int, np.ndarray]:
        """The measured samples that ``x`` (input samples from ``first_index``) completes:
        (index of the first, samples)."""
        x = np.asarray(x, float)
        if not self._started:  # the history before the first sample repeats it
            pad = 0 if self.poly is None else self.poly.shape[1]
            self._x = np.concatenate([np.full(pad, x[0] if x.size else 0.0), x])
            self._x0 = first_index - pad
            self._started = True
        else:
            self._x = np.concatenate([self._x, x])
        last = self._x0 + self._x.size - 1  # last input index held
        if self.poly is None:
            j = np.arange(self._next, last + 1)
            y = self._x[j - self._x0]
        else:
            # output j = sum_n x[n] h[j down + centre - n up]: needs n up to (j down + centre) // up
            j_end = (last * self.up - self.centre) // self.down + 1
            j = np.arange(self._next, max(self._next, j_end))
            top = (j * self.down + self.centre) // self.up
            phase = j * self.down + self.centre - top * self.up
            idx = top[:, None] - np.arange(self.poly.shape[1])[None, :] - self._x0
            y = np.sum(self.poly[phase] * self._x[idx], axis=1)
        if j.size:
            self._next = int(j[-1]) + 1
        if self.poly is None:
            needed = self._next  # the first input the next output needs
        else:
            needed = (self._next * self.down + self.centre) // self.up - (self.poly.shape[1] - 1)
        drop = min(self._x.size, max(0, needed - self._x0))
        self._x = self._x[drop:]
        self._x0 += drop
        return (int(j[0]) if j.size else self._next), self._finish(j, y)

    def _finish(self, j: np.ndarray, y: np.ndarray) -> np.ndarray:
        s = self.spec
        if self.sigma > 0.0 and j.size:
            y = y + self.sigma * _noise(s.seed, int(j[0]), j.size)
        if s.full_scale is not None:
            over = np.abs(y) > s.full_scale
            self.clipped += int(over.sum())
            y = np.clip(y, -s.full_scale, s.full_scale)
            if s.bits is not None:
                lsb = 2.0 * s.full_scale / 2**s.bits
                y = np.clip(np.round(y / lsb) * lsb, -s.full_scale, s.full_scale - lsb)
        return y


def _noise(seed: int, start: int, n: int) -> np.ndarray:
    """Unit white Gaussian noise of output samples start .. start + n - 1, drawn in blocks of
    NOISE_BLOCK seeded by (seed, block), so it does not depend on the chunking."""
    out = np.empty(n)
    b0, b1 = start // NOISE_BLOCK, (start + n - 1) // NOISE_BLOCK
    for b in range(b0, b1 + 1):
        block = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(b,))).standard_normal(
            NOISE_BLOCK
        )
        lo, hi = max(start, b * NOISE_BLOCK), min(start + n, (b + 1) * NOISE_BLOCK)
        out[lo - start : hi - start] = block[lo - b * NOISE_BLOCK : hi - b * NOISE_BLOCK]
    return out
