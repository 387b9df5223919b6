"""Moving-point Green's function of the track: the rail table of the time-domain engine.

For a contact point moving at speed v over the periodic track (docs/engine.md §3.1),

    y_r(t_n) = sum_{j=0}^{L-1} h(xi_{n-j}, j) F_{n-j},
    h(xi, j) = g_r(xi + v j dt, xi, j dt),

where ``xi`` is the position within the bay at which the force was applied and ``g_r`` the
band-limited rail impulse response: ``h(xi, j) = (1/N) sum_k G(xi + v j dt, xi, w_k)
exp(i w_k j dt) T(f_k)`` over the two-sided DFT grid ``f_k = k fs / N`` (the inverse DFT of
the receptance, so that a constant force F gives ``G(w = 0) F``). ``G`` is the closed-form
receptance of the infinite periodic track (track.py) or of the continuous track; the damping
must be causal (damping.py) so that truncating ``h`` to ``j >= 0`` loses nothing. ``T`` is a
cos^2 taper from 0.45 fs to fs/2 that removes the Gibbs ringing of the Nyquist cut.

The table is not built from finite elements, so there is no element "bubble" term: the
analytical receptance has no elements; its sampling in ``xi`` (``n_bins`` per bay, rows
blended linearly) plays that role, and its bin-passing line is measured in the tests.

Tables are cached on disk (``ROLLNOISE_CACHE`` or ``~/.cache/rollnoise``) under the SHA-256
of everything they depend on.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import cache, tablekernels, track, validate
from .track import Track

# 6: tables by the complex-array kernel (tablekernels.green_row); 7: the bay terms by recurrence
# (track.PeriodicTrack.bay_coefficients); each with other last bits
VERSION = 7
SUPPORTS = ("discrete", "continuous")
TAPER_START = 0.45  # fraction of fs
DC_PROBE_HZ = 0.02
CAUSAL_TAPS = 16  # first taps that absorb the negative-time part (causal_correction)
NEGATIVE_LAGS = 32
BUILD_THREADS = min(2, len(os.sched_getaffinity(0)))  # table rows built at once (the kernel drops the GIL)
CAUSAL_BAND = 0.42  # fraction of fs


@dataclass(frozen=True)
class TableSpec:
    """What the table depends on besides the track.

    support: ``discrete`` or ``continuous``; speed_mps: contact speed (0 = stationary contact
    at ``x_contact_m`` within the bay); fs_hz: sample rate; n_lags: impulse-response length L;
    n_bins: source positions per bay; n_fft: DFT length (time-aliasing period n_fft/fs);
    offset_m: position of the receiver relative to the force [m] (0: the contact point itself;
    another wheel of the train moving with it: the distance to it, positive ahead)."""

    support: str
    speed_mps: float
    fs_hz: float
    n_lags: int
    n_bins: int = 32
    x_contact_m: float = 0.0
    n_fft: int = 0
    offset_m: float = 0.0

    def __post_init__(self):
        validate.choice("support", self.support, SUPPORTS)
        validate.nonnegative("speed_mps", self.speed_mps, "m/s")
        validate.positive("fs_hz", self.fs_hz, "Hz")
        validate.integer("n_lags", self.n_lags, 16, 1 << 20)
        validate.integer("n_bins", self.n_bins, 1, 1024)
        if self.n_fft == 0:
            n = max(4 * self.n_lags, int(0.16 * self.fs_hz))
            object.__setattr__(self, "n_fft", 1 << int(np.ceil(np.log2(n))))
        validate.integer("n_fft", self.n_fft, 2 * self.n_lags)
        validate.in_range("offset_m", self.offset_m, -500.0, 500.0, "m")

    @property
    def rows(self) -> int:
        """Number of source rows actually needed (1 when h does not depend on xi)."""
        return 1 if (self.support == "continuous" or self.speed_mps == 0.0) else self.n_bins


def frequency_grid(spec: TableSpec) -> tuple[np.ndarray, np.ndarray]:
    """One-sided DFT frequencies and the Nyquist taper T(f). The DC bin is evaluated at
    DC_PROBE_HZ (the tables use its real part): low enough to be static for the slowest
    relaxation of the causal damping (a decade below 30 Hz), high enough for the closed form
    of the periodic track, whose free-rail waves cancel against the support reactions with an
    error growing as f^-3 (2e-7 of the static receptance at 0.08 Hz, 2e-2 at 0.001 Hz)."""
    n = spec.n_fft
    f = np.arange(n // 2 + 1) * spec.fs_hz / n
    x = f / spec.fs_hz
    taper = np.where(
        x <= TAPER_START, 1.0, np.cos(0.5 * np.pi * (x - TAPER_START) / (0.5 - TAPER_START)) ** 2
    )
    f[0] = min(DC_PROBE_HZ, 0.1 * f[1])
    return f, taper


def causal_correction(fs_hz: float, dc_exact: bool = False) -> np.ndarray:
    """(CAUSAL_TAPS, NEGATIVE_LAGS) least-squares map from the negative-time samples of a
    band-limited response to corrections of its first causal taps.

    The inverse DFT of a band-limited receptance is not causal: a Timoshenko rail's impulse
    response jumps at t = 0, and band-limiting spreads the jump to both sides. The engines
    need a causal response (the contact force of this sample cannot wait), so the part at
    negative times is replaced by the change of the first taps that best reproduces its
    frequency response from 0 to CAUSAL_BAND fs (in the least-squares sense). Without it the
    rail response at the contact is 0.4 dB low at 4 kHz and 0.7 dB at 5 kHz at 25.6 kHz.

    ``dc_exact``: the least squares under the constraint that each column sums to 1, so that
    the static response (the sum over the lags) is kept exactly (the trackside tables: the
    shear force near a load jumps, up to 6 % of its static value lies at negative times, and
    the plain fit kept 60-85 % of it, 0.989-1.019 of the load in a wheel-load channel)."""
    w = np.linspace(0.0, 2 * np.pi * CAUSAL_BAND, 400)
    causal = np.exp(-1j * np.outer(w, np.arange(CAUSAL_TAPS)))
    negative = np.exp(1j * np.outer(w, np.arange(1, NEGATIVE_LAGS + 1)))
    a = np.vstack([causal.real, causal.imag])
    c = np.linalg.lstsq(a, np.vstack([negative.real, negative.imag]), rcond=None)[0]
    if dc_exact:  # the closest solution (in the fit's own norm) with 1^T c = 1 per column
        g1 = np.linalg.solve(a.T @ a, np.ones(CAUSAL_TAPS))
        c = c + np.outer(g1 / g1.sum(), 1.0 - c.sum(axis=0))
    return c


def build_table(tr: Track, spec: TableSpec, progress=None) -> np.ndarray:
    """The table h[row, lag] [m/N] (see module docstring), made causal by
    :func:`causal_correction`; ``progress(fraction)`` is called while it builds."""
    f, taper = frequency_grid(spec)
    d = tr.spacing_m
    m = NEGATIVE_LAGS
    if spec.speed_mps == 0.0:  # stationary contact: one inverse DFT
        x = spec.x_contact_m
        g = track.receptance(tr, f, x, x + spec.offset_m, support=spec.support)
        if progress:
            progress(1.0)
        full = np.fft.irfft(g * taper, spec.n_fft)
        rows = np.concatenate([full[-m:], full[: spec.n_lags]])[None, :]
    else:
        weights = np.full(f.size, 2.0 / spec.n_fft) * taper  # two-sided inverse-DFT sum
        weights[[0, -1]] *= 0.5
        step = spec.speed_mps / spec.fs_hz
        rot = np.exp(2j * np.pi * f * (1.0 / spec.fs_hz))
        rot[0] = 1.0
        if spec.support == "continuous":
            waves = track.beam_waves(tr, f, track.foundation_stiffness(tr, f))
            rows = tablekernels.moving_free_table(
                spec.offset_m - m * step, -m, step, spec.n_lags + m, waves.k, waves.amp, weights, rot
            )[None, :]
            if progress:
                progress(1.0)
        else:
            pt = track.periodic_track(tr, f)
            xi = np.arange(spec.rows) * d / spec.rows
            rows = np.empty((spec.rows, spec.n_lags + m))

            def row(s):
                moving_row(pt, xi[s], spec.offset_m, step, weights, rot, rows[s], -m)

            with ThreadPoolExecutor(BUILD_THREADS) as pool:  # each row alike on any thread
                for done, _ in enumerate(pool.map(row, range(spec.rows)), 1):
                    if progress:
                        progress(done / spec.rows)
    out = rows[:, m:].copy()
    out[:, :CAUSAL_TAPS] += rows[:, m - 1 :: -1][:, :m] @ causal_correction(spec.fs_hz).T
    return out


def bay_fields(pt: track.PeriodicTrack, xi: float, m_lo: int, m_hi: int) -> tuple[np.ndarray, np.ndarray]:
    """Support-reaction wave amplitudes ``p[m], q[m]`` of the field in bays m_lo..m_hi for a
    force at 0 <= xi < d: ``G = free field + p exp(-i k eta) + q exp(-i k (d - eta))``.
    Bays left of the force (m < 0) follow from the mirror image about d/2,
    ``G(x, xi) = G(d - x, d - xi)``."""
    n = m_hi - m_lo + 1
    d = pt.spacing
    p = np.zeros((n, 2, pt.mu.shape[1]), complex)
    q = np.zeros_like(p)
    if m_hi >= 0:
        left, right = pt.bay_coefficients(xi, m_hi + 1)
        lo = max(m_lo, 0)
        p[lo - m_lo :] = left[lo:]
        q[lo - m_lo :] = right[lo:]
    if m_lo < 0:
        left, right = pt.bay_coefficients(d - xi, -m_lo + 1)
        for m in range(m_lo, min(m_hi, -1) + 1):
            p[m - m_lo] = right[-m]
            q[m - m_lo] = left[-m]
    return p, q


def moving_row(
    pt: track.PeriodicTrack, xi: float, offset_m: float, step: float, weights, rot, out, j0: int = 0
) -> None:
    """``out[j]``: response at ``xi + offset_m + (j + j0) step`` (a receiver moving with the force)
    to a unit impulse at xi applied j + j0 samples earlier (tablekernels.green_row; j0 < 0 gives the
    negative lags of the band-limited response too)."""
    d = pt.spacing
    x0 = xi + offset_m + j0 * step
    x1 = x0 + (out.size - 1) * step
    m_lo, m_hi = int(np.floor(min(x0, x1) / d)), int(np.floor(max(x0, x1) / d))
    p, q = bay_fields(pt, xi, m_lo, m_hi)
    tablekernels.green_row(x0, j0, xi, step, d, m_lo, pt.waves.k, pt.waves.amp, p, q, weights, rot, out)


# ----------------------------------------------------------------------------------------
# Cache


def table_key(tr: Track, spec: TableSpec) -> str:
    return cache.key(_key_text(tr, spec))


def _key_text(tr: Track, spec: TableSpec) -> str:
    return f"table v{VERSION}|{tr!r}|{spec!r}|taper={TAPER_START}"


def moving_table(tr: Track, spec: TableSpec, progress=None, use_cache: bool = True):
    """The table for (track, spec), from the disk cache (cache.py) when present.
    Returns (h, cache.CacheInfo)."""

    def check(arrays):
        h = arrays.get("h")
        return h is not None and h.shape == (spec.rows, spec.n_lags) and bool(np.isfinite(h).all())

    arrays, info = cache.load_or_build(
        "table", _key_text(tr, spec), lambda: {"h": build_table(tr, spec, progress)}, check, use_cache
    )
    return arrays["h"], info
