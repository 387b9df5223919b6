"""The virtual microphone's rail table: the pressure at the microphone per unit force
impulse on the rail, by source position and lag (docs/radiation.md §7; the model is in
:mod:`rollnoise_core.microphone`'s docstring). Built in the frequency domain from the periodic
track's fixed-point response and cached on disk (:mod:`rollnoise_core.cache`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft

from . import cache, greens, soundpower, track
from .passby import DIPOLE_MEAN
from .radiation import Radiators

VERSION = 1
FREQ_BLOCK = 32
REACTION_MARGIN_M = 60.0  # support reactions kept beyond the window (the free rail carries them far)


@dataclass(frozen=True)
class MicTableSpec:
    """What the rail's pressure table depends on besides track and radiators: the
    microphone's offset from the first row (``offset_m``, rows start on a support), ``n_bays``
    of rows and rail points, the microphone's lateral distance from the rail and its heights
    above the rail's and the sleepers' radiating centres [m], rate, lags and DFT length,
    window and taper [m], source ``phases`` and rail ``points_per_bay``, ground, directivity,
    whether sleepers radiate."""

    offset_m: float
    n_bays: int
    lateral_m: float
    dz_rail_m: float
    dz_sleeper_m: float
    fs_hz: float
    n_lags: int
    n_fft: int
    window_m: float
    taper_m: float
    phases: int
    points_per_bay: int
    ground: str
    directivity: str
    sleepers: bool


def _window(u, window_m, taper_m):
    """1 for |u| <= window - taper, raised-cosine to 0 at |u| = window."""
    a = np.abs(u)
    z = np.clip((a - (window_m - taper_m)) / taper_m, 0.0, 1.0)
    return 0.5 + 0.5 * np.cos(np.pi * z)


def _gain(u, r_perp, spec: MicTableSpec):
    """Amplitude factor of ground and directivity, and the distance, for along-track
    offsets ``u`` at perpendicular distance ``r_perp``."""
    r = np.hypot(u, r_perp)
    g = np.sqrt(2.0) if spec.ground == "reflecting" else 1.0
    if spec.directivity == "dipole":
        g = g * np.sqrt((0.01 + 0.99 * (r_perp / r) ** 2) / DIPOLE_MEAN)
    return g, r


def _loads(tr: track.Track, spec: MicTableSpec, rad: Radiators, f: np.ndarray) -> np.ndarray:
    """``A`` [Pa per m/s of rail velocity, times i w: Pa/m per unit displacement] of every rail
    point (and the sleeper under each support), (n_bays, points_per_bay, nf)."""
    d = tr.spacing_m
    nb, m_pts = spec.n_bays, spec.points_per_bay
    rho, c = rad.air_density_kgm3, rad.sound_speed_mps
    u = np.arange(nb)[:, None] * d + np.arange(m_pts)[None, :] * (d / m_pts) - spec.offset_m
    win = _window(u, spec.window_m, spec.taper_m)
    g_r, r_r = _gain(u, np.hypot(spec.lateral_m, spec.dz_rail_m), spec)
    w = 2.0 * np.pi * f
    k = w / c
    rail_amp = 1j * rho * np.sqrt(c * w * rad.rail.power_per_length_factor(f, c)) / (2.0 * np.pi)
    a = (rail_amp * (d / m_pts)) * ((win * g_r / r_r)[..., None] * np.exp(-1j * k * r_r[..., None]))
    if spec.sleepers:
        g_s, r_s = _gain(u[:, 0], np.hypot(spec.lateral_m, spec.dz_sleeper_m), spec)
        sig = rad.sleeper.efficiency(f, c)
        ts = soundpower.sleeper_transmissibility(tr, f)
        amp_s = 1j * rho * c * np.sqrt(sig * rad.sleeper.top_area_m2 / (4.0 * np.pi)) * ts
        a[:, 0] += amp_s * ((win[:, 0] * g_s / r_s)[:, None] * np.exp(-1j * k * r_s[:, None]))
    return a * (1j * w)  # the receptances give displacement: velocity = i w displacement


def rows_spectrum(tr: track.Track, spec: MicTableSpec, rad: Radiators, f: np.ndarray) -> np.ndarray:
    """``H(x_s, f)`` [Pa/N] of every source row (n_bays * phases, nf) at frequencies ``f`` > 0.

    By reciprocity ``H(x_s) = sum_x A(x) Y(x_s, x)`` is the rail displacement at ``x_s`` under
    the loads ``A`` (:func:`_loads`). Heckl's superposition gives it as the free rail's response
    to the loads minus the support reactions, ``H = G_f * (A - K_s u)``, with the support
    displacements ``u_n = sum_x A(x) Y(x_n, x)`` from the periodic track's field of a force on
    a support (one evaluation of :func:`rollnoise_core.track.transfer_field`), and ``G_f`` the
    free rail's Green's function; both sums are FFT convolutions along the track. The supports
    out to ``REACTION_MARGIN_M`` beyond the window carry their reactions: the free rail's waves
    decay slowly, so a reaction left out leaves an uncancelled wave (a 10 m window with 30 m of
    reactions: 1.5 % error in a row for soft pads at 1.25 kHz; with 60 m: below 0.1 %)."""
    d = tr.spacing_m
    nb, m_pts, n_ph = spec.n_bays, spec.points_per_bay, spec.phases
    ratio = n_ph // m_pts
    ext = int(np.ceil((spec.window_m + REACTION_MARGIN_M) / d))  # support bays beyond the rows, each side
    a = _loads(tr, spec, rad, f)
    pt = track.periodic_track(tr, f)
    # u_n for n in [-ext, nb + ext): u[n] = sum_q sum_p a[q, p] Yf[q - n, p], Yf(m, p) the field
    # at m d + p d / M of a unit force on support 0
    span = nb + ext - 1
    rel = (np.arange(-span - ext, span + 1)[:, None] * d + np.arange(m_pts)[None, :] * (d / m_pts)).ravel()
    yf, _ = track.transfer_field(pt, f, 0.0, rel, tr.rail.mass_per_length)
    yf = yf.reshape(-1, m_pts, f.size)  # relative bay m = q - n from -(span + ext) to span
    n_sup = nb + 2 * ext
    size = scipy.fft.next_fast_len(nb + yf.shape[0])
    # corr: u[n] = sum_q a[q] yf[q - n] = (a conv yf_reversed)[...]
    conv = scipy.fft.ifft(scipy.fft.fft(a, size, axis=0) * scipy.fft.fft(yf[::-1], size, axis=0), axis=0).sum(
        axis=1
    )
    # yf[::-1][j] is m = span - j; (a conv yr)[t] = sum_q a[q] yf[m = span - t + q], m = q - n -> t = span + n
    u = conv[span - ext : span - ext + n_sup]  # n = -ext .. nb + ext - 1
    # free rail under the rail-point loads, on the row grid (spacing d / phases)
    n_rows = nb * n_ph
    grid = np.zeros((n_rows, f.size), complex)
    grid[(np.arange(nb)[:, None] * n_ph + np.arange(m_pts)[None, :] * ratio).ravel()] = a.reshape(-1, f.size)
    g_free = pt.waves.green(np.arange(-(n_rows - 1), n_rows) * (d / n_ph))
    size = scipy.fft.next_fast_len(n_rows + g_free.shape[0])
    h = scipy.fft.ifft(scipy.fft.fft(grid, size, axis=0) * scipy.fft.fft(g_free, size, axis=0), axis=0)
    h = h[n_rows - 1 : 2 * n_rows - 1]  # (grid conv g)[t], row r at t = r + n_rows - 1
    # minus the support reactions K_s u_n through the free rail: row (n', i) gets
    # sum_n K_s u_n G_f((n' - n) d + i d / phases), a convolution over bays per phase
    s2 = nb + ext - 1
    kern = pt.waves.green(np.arange(-s2, s2 + 1)[:, None] * d + np.arange(n_ph)[None, :] * (d / n_ph))
    size = scipy.fft.next_fast_len(n_sup + kern.shape[0])
    ku = scipy.fft.fft(pt.ks * u, size, axis=0)[:, None, :]
    react = scipy.fft.ifft(ku * scipy.fft.fft(kern, size, axis=0), axis=0)
    # support s = n + ext, kernel index m + s2 = n' - n + s2 -> t = n' + ext + s2
    h -= react[ext + s2 : ext + s2 + nb].reshape(n_rows, f.size)
    return h


def build_mic_table(tr: track.Track, spec: MicTableSpec, rad: Radiators, progress=None) -> dict:
    """Rows ``H(x_s, lag)`` [Pa/N] of the rail's (and sleepers') pressure at the microphone per
    unit force impulse at source positions ``x_s = r d / phases`` from the first row (module
    docstring), tapered at the window's ends; also the share of the response's energy beyond
    the last lag (``tail``)."""
    say = progress or (lambda x: None)
    n = spec.n_fft
    f = np.arange(n // 2 + 1) * spec.fs_hz / n
    x = f / spec.fs_hz  # the engine tables' Nyquist taper (greens.frequency_grid)
    t0 = greens.TAPER_START
    taper = np.where(x <= t0, 1.0, np.cos(0.5 * np.pi * (x - t0) / (0.5 - t0)) ** 2)
    n_rows = spec.n_bays * spec.phases
    h = np.zeros((n_rows, f.size), complex)  # bin 0 (DC) stays 0: the pressure has no static part
    blocks = range(1, f.size, FREQ_BLOCK)
    for done, lo in enumerate(blocks):
        sl = slice(lo, min(lo + FREQ_BLOCK, f.size))
        h[:, sl] = rows_spectrum(tr, spec, rad, f[sl])
        say((done + 1) / len(blocks))
    rows_u = np.arange(n_rows) * (tr.spacing_m / spec.phases) - spec.offset_m
    h *= _window(rows_u, spec.window_m, spec.taper_m)[:, None] * taper[None, :]
    full = np.fft.irfft(h, spec.n_fft, axis=1)
    energy = np.sum(full**2)
    tail = float(np.sum(full[:, spec.n_lags :] ** 2) / energy) if energy > 0 else 0.0
    return {"rows": full[:, : spec.n_lags].astype(np.float32), "tail": np.array(tail)}


def mic_table(tr, spec: MicTableSpec, rad: Radiators, progress=None, use_cache: bool = True):
    """The rail's pressure table for (track, spec, radiators), from the disk cache when present."""
    text = f"mic v{VERSION}|{tr!r}|{spec!r}|{rad!r}|{greens.VERSION}"

    def check(a):
        return cache.finite(a) and a["rows"].shape == (spec.n_bays * spec.phases, spec.n_lags)

    return cache.load_or_build(
        "mic", text, lambda: build_mic_table(tr, spec, rad, progress), check, use_cache
    )
