"""Roughness: 1/3-octave wavelength spectra, PSD conversions and streaming synthesis.

Levels are ``L = 10 lg(r_rms^2 / r0^2)`` per 1/3-octave wavelength band, r0 = 1e-6 m
(EN 15610). Band k is centred at the cyclic wavenumber ``nu_c = 10^(k/10)`` cycles/m with
edges ``nu_c 10^(+-1/20)`` (so "40 cm" is exactly 1/10^0.4 m = 0.398 m). PSDs are one-sided
(docs/physics.md §6.2):

* per cycle/m: starting from ``G_x(nu_c) = r_b^2 / (nu_c (10^0.05 - 10^-0.05))`` at the band
  centres [m^3], interpolated linearly in lg G vs lg nu between centres, constant out to the
  outer band edges and zero beyond, with the centre values then corrected so that every band
  integrates to its level (:meth:`RoughnessSpectrum.psd`);
* per rad/m: ``Phi(k) = G_x(k / 2 pi) / (2 pi)``;
* in time at speed v: ``G_t(f) = G_x(f / v) / v`` [m^2/Hz].

:class:`RoughnessStream` synthesises a seeded Gaussian profile block by block: white noise
(one independently seeded block per ``block_samples`` samples, so any length can be streamed
and nothing repeats) filtered by a linear-phase FIR whose power response is the target PSD.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
import scipy.fft

from . import validate
from .spectra import HALF_BAND, band_centres, band_power

R0_M = 1e-6
BANDWIDTH_FACTOR = HALF_BAND - 1.0 / HALF_BAND  # 0.2316: band width / centre


def exact_wavenumbers(wavelengths_m) -> np.ndarray:
    """Exact base-ten band centres [cycles/m] for nominal wavelengths [m]."""
    lam = np.asarray(wavelengths_m, dtype=float)
    return band_centres(np.round(10.0 * np.log10(1.0 / lam)))


@dataclass(frozen=True)
class RoughnessSpectrum:
    """1/3-octave roughness spectrum: band-centre wavenumbers [cycles/m] (ascending) and
    levels [dB re 1 um]. ``-inf`` marks an empty band."""

    wavenumbers_cpm: tuple[float, ...]
    levels_db: tuple[float, ...]
    name: str = ""

    def __post_init__(self):
        nu = np.asarray(self.wavenumbers_cpm, dtype=float)
        lv = np.asarray(self.levels_db, dtype=float)
        if nu.ndim != 1 or nu.size < 2 or nu.shape != lv.shape:
            raise ValueError(
                "roughness spectrum: wavenumbers and levels must be 1-D arrays of equal length >= 2"
            )
        if np.any(~np.isfinite(nu)) or np.any(nu <= 0) or np.any(np.diff(nu) <= 0):
            raise ValueError("roughness spectrum wavenumbers_cpm: must be finite, > 0 and ascending")
        if np.any(np.isnan(lv)) or np.any(lv == np.inf):
            raise ValueError("roughness spectrum levels_db: must be finite numbers (or -inf)")
        object.__setattr__(self, "wavenumbers_cpm", tuple(map(float, nu)))
        object.__setattr__(self, "levels_db", tuple(map(float, lv)))

    @property
    def wavelengths_m(self) -> np.ndarray:
        return 1.0 / np.asarray(self.wavenumbers_cpm)

    def offset(self, db: float) -> RoughnessSpectrum:
        """The spectrum shifted by ``db`` dB (e.g. -10 for "10 dB below the limit")."""
        db = validate.finite("roughness offset_db", db, "dB")
        return RoughnessSpectrum(
            self.wavenumbers_cpm, tuple(np.add(self.levels_db, db)), f"{self.name} {db:+g} dB".strip()
        )

    def band_mean_square(self) -> np.ndarray:
        """r_b^2 per band [m^2]."""
        return R0_M**2 * 10.0 ** (np.asarray(self.levels_db) / 10.0)

    def psd(self, nu_cpm) -> np.ndarray:
        """One-sided PSD G_x [m^3 = m^2 per cycle/m] at wavenumbers ``nu_cpm``.

        The centre values are corrected (fixed-point iteration) so that the integral of the
        interpolated PSD over each band equals that band's mean square."""
        return _interpolate(
            np.abs(np.asarray(nu_cpm, dtype=float)),
            np.asarray(self.wavenumbers_cpm),
            _centre_psd(self.wavenumbers_cpm, self.levels_db),
        )

    def psd_rad(self, k_rad_m) -> np.ndarray:
        """One-sided PSD per rad/m, Phi(k) = G_x(k/2pi)/(2pi) [m^3/rad]."""
        k = np.asarray(k_rad_m, dtype=float)
        return self.psd(k / (2 * np.pi)) / (2 * np.pi)

    def time_psd(self, freqs_hz, speed_mps: float) -> np.ndarray:
        """Roughness seen at the contact moving at speed v: G_t(f) = G_x(f/v)/v [m^2/Hz]."""
        v = validate.positive("speed_mps", speed_mps, "m/s")
        return self.psd(np.asarray(freqs_hz, dtype=float) / v) / v


def _interpolate(nu: np.ndarray, c: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros_like(nu)
    inside = (nu >= c[0] / HALF_BAND) & (nu <= c[-1] * HALF_BAND)
    x = np.log10(np.clip(nu[inside], c[0], c[-1]))
    if np.all(g > 0):
        out[inside] = 10.0 ** np.interp(x, np.log10(c), np.log10(g))
    else:  # empty bands: interpolate energy linearly there
        out[inside] = np.interp(x, np.log10(c), g)
    return out


@lru_cache(maxsize=128)
def _centre_psd(wavenumbers: tuple, levels: tuple) -> np.ndarray:
    c = np.asarray(wavenumbers)
    target = R0_M**2 * 10.0 ** (np.asarray(levels) / 10.0)
    g = target / (BANDWIDTH_FACTOR * c)
    nu = np.geomspace(c[0] / HALF_BAND, c[-1] * HALF_BAND, 64 * c.size)
    for _ in range(8):
        got = band_power(nu, _interpolate(nu, c, g), c)
        g = np.where(got > 0, g * target / np.where(got > 0, got, 1.0), g)
    return g


def iso3095_limit(extended: bool = False) -> RoughnessSpectrum:
    """ISO 3095:2013 Fig. 2 / TSI rail roughness limit, 40 cm ... 3.15 mm (docs/physics.md §6.1).

    extended=True adds the CNOSSOS-EU extrapolation (not part of ISO 3095): 17.1 dB held from
    40 cm to 2 m, and -0.6 dB per band below 3.15 mm down to 1 mm."""
    with resources.files(__package__).joinpath("data/iso3095_2013_rail_roughness_limit.csv").open() as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))][1:]
    lam = np.array([float(r[0]) for r in rows]) * 1e-2
    lv = np.array([float(r[1]) for r in rows])
    nu = exact_wavenumbers(lam)
    order = np.argsort(nu)
    nu, lv = nu[order], lv[order]
    if extended:
        k_lo, k_hi = int(round(10 * np.log10(nu[0]))), int(round(10 * np.log10(nu[-1])))
        low = band_centres(np.arange(-3, k_lo))  # 2 m .. 50 cm
        high = band_centres(np.arange(k_hi + 1, 31))  # 2.5 mm .. 1 mm
        lv = np.concatenate([np.full(low.size, lv[0]), lv, lv[-1] - 0.6 * np.arange(1, high.size + 1)])
        nu = np.concatenate([low, nu, high])
    return RoughnessSpectrum(tuple(nu), tuple(lv), "ISO 3095 limit" + (" (extended)" if extended else ""))


#: wheel roughness presets: name -> column of data/cnossos_wheel_roughness.csv (None: smooth)
WHEEL_ROUGHNESS = {
    "tread-braked-cast-iron": "tread_cast_iron",
    "tread-braked-composite": "tread_composite",
    "disc-braked": "disc",
    "smooth": None,
}


def wheel_roughness(name: str) -> RoughnessSpectrum | None:
    """The CNOSSOS-EU wheel roughness of a brake type (WHEEL_ROUGHNESS; Commission Directive
    (EU) 2015/996, Appendix G, Table G-1: docs/physics.md §6.1), 2 m ... 0.8 mm; None for
    ``smooth``."""
    if name not in WHEEL_ROUGHNESS:
        raise ValueError(f"wheel_roughness = {name!r}: must be one of {', '.join(WHEEL_ROUGHNESS)}")
    column = WHEEL_ROUGHNESS[name]
    if column is None:
        return None
    with resources.files(__package__).joinpath("data/cnossos_wheel_roughness.csv").open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    nu = exact_wavenumbers([float(r["wavelength_mm"]) * 1e-3 for r in rows])
    order = np.argsort(nu)
    lv = np.array([float(r[column]) for r in rows])[order]
    return RoughnessSpectrum(tuple(nu[order]), tuple(lv), name)


def read_levels_csv(path, label: str = "csv") -> RoughnessSpectrum:
    """A roughness spectrum from a CSV file of two columns, ``wavelength_m`` and ``level_db``
    (1/3-octave bands, dB re 1 um; ``#`` starts a comment line): one-line ValueError naming
    ``label`` for a file that cannot be read or holds no such spectrum."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
        lam = [float(r["wavelength_m"]) for r in rows]
        lv = [float(r["level_db"]) for r in rows]
    except OSError as e:
        raise ValueError(f"{label} = {str(path)!r}: cannot be read ({e.strerror or e})") from None
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"{label} = {str(path)!r}: must have the columns wavelength_m, level_db with numbers"
        ) from None
    if len(lam) < 2 or min(lam) <= 0:
        raise ValueError(f"{label} = {str(path)!r}: needs at least 2 bands of wavelength_m > 0")
    nu = exact_wavenumbers(lam)
    order = np.argsort(nu)
    if np.any(np.diff(nu[order]) == 0):
        raise ValueError(f"{label} = {str(path)!r}: two rows fall in one 1/3-octave band")
    return RoughnessSpectrum(tuple(nu[order]), tuple(np.asarray(lv)[order]), Path(path).name)


def combine(a: RoughnessSpectrum, b: RoughnessSpectrum) -> RoughnessSpectrum:
    """Incoherent sum of two roughnesses (wheel + rail): 10 lg(10^(La/10) + 10^(Lb/10)) on the
    union of their bands (a band missing from one counts as empty)."""
    ka = np.round(10 * np.log10(a.wavenumbers_cpm)).astype(int)
    kb = np.round(10 * np.log10(b.wavenumbers_cpm)).astype(int)
    ks = np.union1d(ka, kb)
    ms = np.zeros(ks.size)
    for k, spec in ((ka, a), (kb, b)):
        ms[np.searchsorted(ks, k)] += spec.band_mean_square()
    with np.errstate(divide="ignore"):
        lv = 10 * np.log10(ms / R0_M**2)
    return RoughnessSpectrum(tuple(band_centres(ks)), tuple(lv), f"{a.name} + {b.name}")


def profile_band_levels(profile_m, dx_m: float, nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Re-analyse a sampled profile: Welch PSD (Hann, 50 %) -> 1/3-octave levels [dB re 1 um]
    at the exact band centres [cycles/m] that the segment length resolves."""
    from scipy import signal

    x = np.asarray(profile_m, dtype=float)
    dx = validate.positive("dx_m", dx_m, "m")
    n = nperseg or min(x.size, 1 << int(np.log2(max(x.size // 8, 16))))
    nu, g = signal.welch(x, fs=1.0 / dx, window="hann", nperseg=n, detrend=False)
    k_lo = int(np.ceil(10 * np.log10(8.0 / (n * dx))))  # >= 8 lines per band edge
    k_hi = int(np.floor(10 * np.log10(0.5 / dx / HALF_BAND)))
    centres = band_centres(np.arange(k_lo, k_hi + 1))
    with np.errstate(divide="ignore"):
        return centres, 10.0 * np.log10(band_power(nu, g, centres) / R0_M**2)


class RoughnessStream:
    """Unbounded seeded Gaussian profile with one-sided PSD ``psd_cpm(nu)`` [m^3], sampled at
    spacing ``dx_m``; :meth:`next` returns the next samples [m].

    ``dtype=np.float32`` halves the cost (noise and FFTs in single precision, about 1e-7 of the
    rms in round-off); the output is float64 either way.

    Method: white noise w (unit variance, block b drawn from ``SeedSequence(seed, spawn_key=(b,))``)
    filtered by a linear-phase FIR h with ``|H(nu)|^2 = G(nu) / (2 dx)`` (frequency sampling on
    ``fir_length`` points, Hann-tapered), by overlap-save. Output sample i depends only on
    noise samples up to i, so the output never depends on how it is requested.
    """

    def __init__(self, psd_cpm, dx_m: float, seed: int = 0, fir_length_m: float = 16.0, dtype=np.float64):
        self.dx = validate.positive("dx_m", dx_m, "m")
        self.seed = validate.integer("seed", seed, 0, 2**63 - 1)
        n_fir = int(2 * round(0.5 * validate.positive("fir_length_m", fir_length_m, "m") / self.dx)) + 1
        n_fft = 1 << int(np.ceil(np.log2(4 * n_fir)))
        nu = np.fft.rfftfreq(n_fft, self.dx)
        amp = np.sqrt(np.asarray(psd_cpm(nu), dtype=float) / (2.0 * self.dx))
        h = np.roll(np.fft.irfft(amp, n_fft), n_fir // 2)[:n_fir] * np.hanning(n_fir + 2)[1:-1]
        self.dtype = np.dtype(dtype)
        self.fir = h.astype(self.dtype)
        self.n_fft = n_fft
        self.block = n_fft - n_fir + 1
        self._h_spec = scipy.fft.rfft(self.fir, n_fft)
        self._noise_tail = self._noise(-1)[-(n_fir - 1) :]
        self._noise_block = 0
        self._out = np.empty(0, self.dtype)

    def _noise(self, b: int) -> np.ndarray:
        ss = np.random.SeedSequence(self.seed, spawn_key=(b + 1,))
        return np.random.default_rng(ss).standard_normal(self.block, dtype=self.dtype)

    def _produce(self):
        w = np.concatenate([self._noise_tail, self._noise(self._noise_block)])
        y = scipy.fft.irfft(scipy.fft.rfft(w, self.n_fft) * self._h_spec, self.n_fft)[self.fir.size - 1 :]
        self._noise_tail = w[-(self.fir.size - 1) :]
        self._noise_block += 1
        self._out = np.concatenate([self._out, y[: self.block]])

    def next(self, n: int) -> np.ndarray:
        n = validate.integer("n", n, 0)
        while self._out.size < n:
            self._produce()
        out, self._out = self._out[:n], self._out[n:]
        return out.astype(np.float64)
