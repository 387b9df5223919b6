"""Spectral analysis: 1/3-octave bands, band levels, Welch PSDs (offline and running).

PSD convention (for the whole package): *one-sided* power spectral densities per Hz
(``G_xx(f)``, so that the mean square is ``integral_0^inf G_xx df``), or per cycle/m for
roughness profiles. Band levels are ``10 lg(band mean square / ref^2)`` with the references
of ISO 1683 used here: displacement 1e-12 m, velocity 1e-9 m/s, acceleration 1e-6 m/s^2;
force 1 N; roughness 1e-6 m (EN 15610).

Bands are base-ten 1/3 octaves: centre ``10^(k/10)``, edges ``centre * 10^(+-1/20)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import validate

REFERENCES = {
    "force": (1.0, "N"),
    "displacement": (1e-12, "m"),
    "velocity": (1e-9, "m/s"),
    "acceleration": (1e-6, "m/s^2"),
    "roughness": (1e-6, "m"),
    "pressure": (2e-5, "Pa"),
}
HALF_BAND = 10.0**0.05
_NOMINAL = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)


def band_centres(k) -> np.ndarray:
    """Exact base-ten band centres ``10^(k/10)`` of integer band numbers ``k``.

    Evaluated one by one with the C library's ``pow`` (correctly rounded), not numpy's vector
    power, whose last bit depends on the CPU's SIMD width: a scenario and its JSON are then
    the same on every machine."""
    return np.array([10.0 ** (int(i) / 10.0) for i in np.atleast_1d(k)], dtype=float)


def third_octave_centres(f_lo: float, f_hi: float) -> np.ndarray:
    """Exact base-ten band centres 10^(k/10) of the bands whose *nominal* centre lies in
    [f_lo, f_hi]: ``(100, 5000)`` gives the 18 bands 100 ... 5000 Hz, the last one centred at
    5011.9 Hz (nominal and exact centres differ by up to 1.3 %)."""
    f_lo = validate.positive("f_lo", f_lo)
    f_hi = validate.positive("f_hi", f_hi)
    k = np.arange(np.floor(10 * np.log10(f_lo)) - 1, np.ceil(10 * np.log10(f_hi)) + 2)
    keep = (nominal(band_centres(k)) >= f_lo) & (nominal(band_centres(k)) <= f_hi)
    return band_centres(k[keep])


def nominal(centres) -> np.ndarray:
    """Nominal (preferred-number) labels of exact base-ten centres, e.g. 1258.9 -> 1250."""
    c = np.asarray(centres, dtype=float)
    k = np.round(10 * np.log10(c)).astype(int)
    return np.array([_NOMINAL[i % 10] * 10.0 ** (i // 10) for i in k])


def band_edges(centres) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(centres, dtype=float)
    return c / HALF_BAND, c * HALF_BAND


def band_power(freqs, psd, centres) -> np.ndarray:
    """Integrate a one-sided PSD sampled at ascending ``freqs`` over each 1/3-octave band
    (trapezoidal, the PSD taken piecewise linear; bands partly outside the grid are
    integrated over their covered part). Returns the band mean squares; a ``psd`` of shape
    (..., nf) gives (..., n_bands), each row integrated alike. Each band is summed from its own
    segments (not as a difference of running integrals, which loses a band far below the
    power beneath it: 1e-16 of it)."""
    f = np.asarray(freqs, dtype=float)
    p = np.asarray(psd, dtype=float)
    lo, hi = (np.clip(e, f[0], f[-1]) for e in band_edges(centres))
    seg = 0.5 * (p[..., 1:] + p[..., :-1]) * np.diff(f)
    i0, i1 = (np.clip(np.searchsorted(f, x, side="right") - 1, 0, f.size - 2) for x in (lo, hi))

    def at(x, i):  # the PSD at x in segment i
        return p[..., i] + (x - f[i]) / (f[i + 1] - f[i]) * (p[..., i + 1] - p[..., i])

    p0, p1 = at(lo, i0), at(hi, i1)
    first = 0.5 * (p0 + p[..., i0 + 1]) * (f[i0 + 1] - lo)  # from lo to the end of its segment
    last = 0.5 * (p[..., i1] + p1) * (hi - f[i1])  # from the start of hi's segment
    start = np.minimum(i0 + 1, seg.shape[-1] - 1)
    whole = np.add.reduceat(seg, np.column_stack([start, np.maximum(i1, start)]).ravel(), axis=-1)[..., ::2]
    whole = np.where(i1 > i0 + 1, whole, 0.0)  # the segments between
    return np.where(i0 == i1, 0.5 * (p0 + p1) * (hi - lo), first + whole + last)


def level_db(mean_square, reference: float) -> np.ndarray:
    """10 lg(ms / ref^2); -inf for zero power."""
    ms = np.asarray(mean_square, dtype=float)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(ms / reference**2)


def band_levels(freqs, psd, centres, quantity: str) -> np.ndarray:
    """1/3-octave levels in dB re the ISO 1683 reference of ``quantity``."""
    validate.choice("quantity", quantity, tuple(REFERENCES))
    return level_db(band_power(freqs, psd, centres), REFERENCES[quantity][0])


def welch(x, fs_hz: float, nperseg: int, overlap: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD with a Hann window and block (mean) averaging."""
    from scipy import signal

    nperseg = validate.integer("nperseg", nperseg, 8)
    noverlap = int(round(validate.in_range("overlap", overlap, 0.0, 1.0, hi_open=True) * nperseg))
    return signal.welch(
        np.asarray(x, dtype=float),
        fs=fs_hz,
        window="hann",
        nperseg=nperseg,
        noverlap=noverlap,
        detrend=False,
        scaling="density",
        axis=-1,
    )


def h1_estimate(x, y, fs_hz: float, nperseg: int, overlap: float = 0.5):
    """H1 transfer function estimate S_xy / S_xx (x input, y output), and the coherence."""
    from scipy import signal

    noverlap = int(round(overlap * nperseg))
    kw = dict(fs=fs_hz, window="hann", nperseg=nperseg, noverlap=noverlap, detrend=False)
    f, sxx = signal.welch(x, **kw)
    _, sxy = signal.csd(x, y, **kw)
    _, coh = signal.coherence(x, y, **kw)
    return f, sxy / sxx, coh


@dataclass
class RunningWelch:
    """Running Welch PSD of one channel, fed with contiguous blocks of samples.

    Segments of ``nperseg`` samples (Hann window, one-sided density scaling as
    :func:`welch`) advance by ``nperseg - noverlap``. Averaging is ``block`` (mean of all
    segments since the last reset; equal to :func:`welch` over the same samples) or
    ``exponential`` (each new segment weighted ``1/tau_segments``). Samples carry their running
    index; a discontinuity (``gap``) resets the average, so segments never straddle a gap.
    """

    fs_hz: float
    nperseg: int = 4096
    overlap: float = 0.5
    averaging: str = "block"
    tau_segments: float = 16.0
    _buf: np.ndarray = field(init=False, repr=False)
    _next_index: int | None = field(init=False, default=None)
    _sum: np.ndarray | None = field(init=False, default=None)
    count: int = field(init=False, default=0)
    gaps: int = field(init=False, default=0)
    first_index: int | None = field(init=False, default=None)
    last_index: int | None = field(init=False, default=None)

    def __post_init__(self):
        validate.positive("fs_hz", self.fs_hz, "Hz")
        self.nperseg = validate.integer("nperseg", self.nperseg, 16, 1 << 22)
        validate.in_range("overlap", self.overlap, 0.0, 0.95)
        validate.choice("averaging", self.averaging, ("block", "exponential"))
        validate.positive("tau_segments", self.tau_segments)
        self.noverlap = int(round(self.overlap * self.nperseg))
        # periodic Hann window, as scipy.signal.get_window("hann", n) and welch use
        self.window = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(self.nperseg) / self.nperseg)
        self.scale = 1.0 / (self.fs_hz * np.sum(self.window**2))
        self.freqs = np.fft.rfftfreq(self.nperseg, 1.0 / self.fs_hz)
        self._buf = np.empty(0)
        self._buf_start = 0

    def reset(self):
        self._buf = np.empty(0)
        self._sum = None
        self.count = 0
        self.first_index = self.last_index = None
        self._next_index = None

    def push(self, first_sample_index: int, x) -> bool:
        """Add samples starting at ``first_sample_index``. Returns True if a gap was detected
        (the average was then restarted with these samples)."""
        x = np.asarray(x, dtype=float)
        gap = self._next_index is not None and first_sample_index != self._next_index
        if gap:
            self.gaps += 1
            self.reset()
        if self._buf.size == 0:
            self._buf_start = first_sample_index
        self._buf = np.concatenate([self._buf, x])
        self._next_index = first_sample_index + x.size
        step = self.nperseg - self.noverlap
        n_seg = 0 if self._buf.size < self.nperseg else 1 + (self._buf.size - self.nperseg) // step
        for s in range(n_seg):
            seg = self._buf[s * step : s * step + self.nperseg]
            spec = np.abs(np.fft.rfft(seg * self.window)) ** 2 * self.scale
            spec[1 : -1 if self.nperseg % 2 == 0 else None] *= 2.0
            self._add(spec)
            if self.first_index is None:
                self.first_index = self._buf_start + s * step
            self.last_index = self._buf_start + s * step + self.nperseg - 1
        if n_seg:
            drop = n_seg * step
            self._buf = self._buf[drop:]
            self._buf_start += drop
        return gap

    def _add(self, spec):
        self.count += 1
        if self._sum is None:
            self._sum = spec.copy()
        elif self.averaging == "block":
            self._sum += spec
        else:
            a = max(1.0 / self.tau_segments, 1.0 / self.count)
            self._sum += a * (spec - self._sum)

    def psd(self) -> np.ndarray | None:
        """Current averaged PSD [unit^2/Hz], or None before the first full segment."""
        if self._sum is None:
            return None
        return self._sum / self.count if self.averaging == "block" else self._sum.copy()


def kaiser_window(x, beta: float = 8.6):
    """Kaiser window on [-1, 1], 0 outside: ``I0(beta sqrt(1 - x^2)) / I0(beta)`` (the taper of
    the band-limited interpolations of the rail profile and the retarded-time pressure)."""
    inside = np.abs(x) < 1.0
    return np.where(inside, np.i0(beta * np.sqrt(np.clip(1.0 - x * x, 0.0, None))) / np.i0(beta), 0.0)
