"""The roughness input of the time-domain engine: what each contact rolls over, sample by sample
(docs/engine.md §2.4; the Simulator's input stage).

The leading wheelset's roughness is synthesised on its contact-point sampling grid (spacing
v dt) as a Gaussian process whose PSD is the scenario's roughness PSD times the contact filter
|H|^2 times an anti-alias taper (1 up to 0.40 fs, cos^2 to 0 at fs/2). A speed or preload change
cross-fades to a new stream over ``crossfade`` samples (sin/cos, equal power); a level change
ramps the gain linearly. A trailing wheelset reads the same rail profile at its own position,
delayed by offset / (v dt) and interpolated with a Kaiser-windowed sinc; the profile starts
behind the rearmost wheelset, so every wheelset rolls over roughness from sample 0. With a wheel
roughness (Scenario.wheel_roughness) the rail stream carries the rail's alone and every
wheelset rolls its own wheel roughness, a stream of its own seed (:meth:`RoughnessInput.wheels`;
random, not periodic with the circumference); the level changes act on the rail's. Units: m.
"""

from __future__ import annotations

import numpy as np

from . import spectra
from .roughness import RoughnessStream
from .scenario import Scenario

ROUGHNESS_TAPER = (0.40, 0.50)  # fractions of fs
INTERP_HALF = 16  # taps on each side of the band-limited interpolation of the rail profile
#: A trailing wheelset's delay [samples] within this of a whole number is taken as whole.
DELAY_SNAP = 1e-9
#: The most samples of rail profile kept behind the leading wheelset (268 MB in float64).
MAX_BEHIND = 1 << 25


def behind_samples(s: Scenario, fs_hz: float) -> int:
    """How many samples of rail profile the trailing wheelsets read behind the leading one at
    ``fs_hz`` [Hz] (0 for one wheelset or a stationary contact); a one-line ValueError when
    that is more than MAX_BEHIND (a long train at a walking pace)."""
    offset = max(w.offset_m for w in s.wheelsets)
    if offset == 0.0 or s.kinematics != "moving":
        return 0
    n = int(np.ceil(offset * fs_hz / s.speed_mps)) + 2 * INTERP_HALF + 8
    if n > MAX_BEHIND:
        slowest = offset * fs_hz / (MAX_BEHIND - 2 * INTERP_HALF - 8)
        raise ValueError(
            f"speed_mps = {s.speed_mps:g}: too slow for a {offset:g} m train at {fs_hz:g} Hz (its rail "
            f"profile would be {n} samples, at most {MAX_BEHIND}); must be >= {slowest:.3g} m/s"
        )
    return n


class RoughnessInput:
    """The roughness of every contact (module docstring) for roughness ``seed`` at ``fs_hz``.
    Each new stream (the first, and one per speed or preload change) draws its own seed from
    ``(seed, generation)``, so a run repeats for a seed whatever its changes."""

    def __init__(self, seed: int, fs_hz: float, scenario: Scenario):
        self.seed, self.fs = seed, fs_hz
        self._generation = 0
        self._rail_part = "both" if scenario.wheel_roughness is None else "rail"
        self._n_w = len(scenario.wheelsets)
        self._stream = self._new_stream(scenario)
        self._wheel = self._wheel_streams(scenario)  # None for smooth wheels
        self._generation += 1
        self._fade = None  # (old stream, samples done, samples total)
        self._wheel_fade = None  # (old wheel streams, samples done, samples total)
        self._gain = 1.0  # roughness gain relative to the stream design
        self._gain_ramp = None  # (start gain, end gain, samples done, total)
        # rail profile of the leading wheelset, for trailing ones; it starts behind the rearmost
        # wheelset, so that every wheelset rolls over roughness from sample 0 (:meth:`_behind`)
        self._profile = self._behind(scenario)
        self._profile_start = -self._profile.size  # engine index of _profile[0]
        self._weights: dict[float, np.ndarray] = {}  # interpolation weights by delay fraction

    def _behind(self, s: Scenario) -> np.ndarray:
        """The rail behind the leading wheelset's start, as far as the rearmost wheelset and the
        interpolation reach: the stream's first samples, which the leading wheelset has passed
        before sample 0 (so it reads the stream from there on). Without it a trailing wheelset
        rolled over a smooth rail for offset / v, then over a step onto the rough one (3.8 s for
        the rear of an eight-car train at 200 km/h)."""
        n = behind_samples(s, self.fs)
        return self._stream.next(n) if n else np.zeros(0, np.float32)

    def _new_stream(self, s: Scenario, part: str | None = None, key: tuple = (0,)) -> RoughnessStream:
        v = s.speed_mps
        lo, hi = ROUGHNESS_TAPER
        part = self._rail_part if part is None else part

        def psd(nu):
            x = v * np.asarray(nu) / self.fs
            taper = np.where(x <= lo, 1.0, np.cos(0.5 * np.pi * np.clip((x - lo) / (hi - lo), 0, 1)) ** 2)
            return s.filtered_roughness_psd(nu, part) * taper

        ss = np.random.SeedSequence(self.seed, spawn_key=(*key, self._generation))
        return RoughnessStream(
            psd, v / self.fs, seed=int(ss.generate_state(1, np.uint64)[0] >> 1), dtype=np.float32
        )

    def _wheel_streams(self, s: Scenario) -> list[RoughnessStream] | None:
        """One wheel-roughness stream per wheelset (spawn key (1, wheelset, generation))."""
        if s.wheel_roughness is None:
            return None
        return [self._new_stream(s, "wheel", (1, a)) for a in range(self._n_w)]

    def change_stream(self, new: Scenario, crossfade: int) -> None:
        """A new sampling grid or contact patch: cross-fade to the stream of ``new``."""
        self._fade = (self._stream, 0, crossfade)
        self._stream = self._new_stream(new)
        if self._wheel is not None:
            self._wheel_fade = (self._wheel, 0, crossfade)
            self._wheel = self._wheel_streams(new)
        self._generation += 1
        self._weights.clear()  # new delays

    def change_level(self, change_db: float, ramp: int) -> None:
        """Ramp the level by ``change_db`` [dB] over ``ramp`` samples."""
        target = self._gain * 10.0 ** (change_db / 20.0)
        self._gain_ramp = (self._current_gain(), target, 0, ramp)
        self._gain = target

    def _current_gain(self):
        if self._gain_ramp is None:
            return self._gain
        g0, g1, done, total = self._gain_ramp
        return g0 + (g1 - g0) * done / total

    def lead(self, n: int) -> np.ndarray:
        """The leading wheelset's next ``n`` roughness samples [m]."""
        r = self._stream.next(n)
        if self._fade is not None:
            old, done, total = self._fade
            k = np.arange(done, done + n)
            w = np.clip((k + 1) / (total + 1), 0.0, 1.0)
            r = np.sin(0.5 * np.pi * w) * r + np.cos(0.5 * np.pi * w) * old.next(n)
            self._fade = None if done + n >= total else (old, done + n, total)
        gains = np.full(n, self._gain)
        if self._gain_ramp is not None:
            g0, g1, done, total = self._gain_ramp
            k = np.arange(done, done + n)
            gains = g0 + (g1 - g0) * np.clip((k + 1) / total, 0.0, 1.0)
            self._gain_ramp = None if done + n >= total else (g0, g1, done + n, total)
        return r * gains

    def add_wheels(self, rough: np.ndarray) -> None:
        """Add every wheelset's next wheel-roughness samples [m] to its row of ``rough``
        (n_wheelsets, n): :meth:`wheels`; nothing for smooth wheels."""
        if self._wheel is not None:
            rough += self.wheels(rough.shape[1])

    def wheels(self, n: int) -> np.ndarray | None:
        """Every wheelset's next ``n`` wheel-roughness samples [m], (n_wheelsets, n); None for
        smooth wheels. Every stream advances whether its wheelset is stepped or not, so the
        samples do not depend on which are."""
        if self._wheel is None:
            return None
        out = np.array([w.next(n) for w in self._wheel], float)
        if self._wheel_fade is not None:
            old, done, total = self._wheel_fade
            w = np.clip((np.arange(done, done + n) + 1) / (total + 1), 0.0, 1.0)
            out = np.sin(0.5 * np.pi * w) * out + np.cos(0.5 * np.pi * w) * np.array([o.next(n) for o in old])
            self._wheel_fade = None if done + n >= total else (old, done + n, total)
        return out

    def trailing(self, lead, i0: int, step_m: float, offsets: np.ndarray, out: np.ndarray, rows=None):
        """The rail profile at each trailing wheelset's position (rows 1.. of ``out``; only
        those with ``rows[a]`` when given, the others zero): the
        leading wheelset's samples ``lead`` (from engine sample ``i0``) delayed by offset /
        ``step_m`` (v dt [m]), interpolated with 2 INTERP_HALF taps (constant while the speed
        is: one correlation per wheelset; the delay is at least INTERP_HALF samples for any
        offset >= 1 m below 1600 m/s)."""
        n = lead.size
        self._profile = np.concatenate([self._profile, lead])
        taps = np.arange(-INTERP_HALF + 1, INTERP_HALF + 1)
        for a in range(1, out.shape[0]):
            if rows is not None and not rows[a]:
                out[a] = 0.0
                continue
            # sample i0 reads the profile at i0 - delay: split the delay into whole samples and a
            # fraction once, so that the weights do not depend on i0 (chunk invariance: the
            # rounding of i0 - delay did, for a delay within 1e-12 of a whole number of samples)
            delay = offsets[a] / step_m
            whole = int(np.floor(delay))
            frac = delay - whole
            if frac > 1.0 - DELAY_SNAP:
                whole, frac = whole + 1, 0.0
            elif frac < DELAY_SNAP:
                frac = 0.0
            j = i0 - whole - self._profile_start  # _profile index of sample i0, if frac = 0
            base = j - 1 if frac > 0.0 else j
            weights = self._weights.get(frac)
            if weights is None:  # one set per delay fraction: the same while the speed is
                x = (1.0 - frac if frac > 0.0 else 0.0) - taps
                weights = self._weights[frac] = np.sinc(x) * spectra.kaiser_window(x / INTERP_HALF)
            lo = base + taps[0]  # first _profile index that sample i0 uses
            seg = np.zeros(n + taps.size - 1)
            first = max(0, -lo)  # indices before the profile's start read zeros
            if first < seg.size:
                seg[first:] = self._profile[lo + first : lo + seg.size]
            out[a] = np.correlate(seg, weights, "valid")
        keep = int(np.ceil(offsets[-1] / step_m)) + 2 * INTERP_HALF + 8 if out.shape[0] > 1 else 0
        drop = max(0, self._profile.size - keep)
        self._profile = self._profile[drop:]
        self._profile_start += drop
