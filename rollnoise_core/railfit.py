"""The rail of the harmonic engine: the moving-point Green's function as an exact short head
plus bay-harmonic pole filters (docs/engine.md §4).

The moving-point Green's function ``h(xi, j)`` (greens.py: response at the moving receiver,
``j`` samples after a unit impulse at bay phase ``xi``) is split at lag ``K``:

* **head**, lags ``0 <= j < K``: a table over ``head_bins`` source phases per bay, rows
  blended linearly, exactly as the table engine does but over a few milliseconds only
  (that is where the response depends most on where in the bay the force acts);
* **tail**, lags ``j >= K``: the Fourier series over the bay phase,
  ``h(xi, j) = sum_m c_m(j) exp(2 pi i m xi / d)``, ``c_{-m} = conj(c_m)``, each harmonic
  ``m = 0..M`` fitted as a sum of damped exponentials by vector fitting (vectfit.py):
  ``c_m(K - 1 + i) ~ sum_p r_mp a_mp^(i-1)``, i >= 1. A force sample ``F_k`` at phase
  ``xi_k`` then drives, for every harmonic, the first-order recursions
  ``s <- a s + F exp(2 pi i m xi / d)`` (delayed by K samples), and the tail of the rail
  displacement is ``Re(sum_p w r s)`` (``w`` = 2 for conjugate pairs of the real m = 0 fit and
  for the ± m pairs; 1 for real poles). Harmonics whose whole contribution lies below the
  tolerance are left out.

Each harmonic m >= 1 is also held, within the same tolerance relative to the contact's own full
response of that harmonic, at its modulation frequency m v/d: there the static load produces
the sleeper-passing line of order m, whose amplitude is that response times the preload. The
static gain (m = 0 at 0 Hz) is held within the tolerance of a tenth of the contact's own.

The fit is made on ``fit_lags`` lags (longer than the table engine's impulse response, so the
fitted filters carry the response on past the table's cut) with ``fit_bins`` source phases.
The tolerance ``tol_db`` bounds the error of each harmonic's frequency response from 20 Hz to
0.4 fs in dB, ``20 lg(1 + |fit - exact| / R)``, relative to ``R = min(|C_0|, |C_0 + alpha_w +
1/k_H|)``: the bay-averaged rail response, or, where it is smaller, the compliance of the
whole contact loop (rail + wheel + contact spring). The contact force is
``k_H r / (1 + k_H (alpha_r + alpha_w))``, so near the coupled wheel/track resonance, where the
loop compliance nearly cancels, a rail error weighs much more than its size relative to the
rail alone; the wheel (``spec.wheel``, rigid mass and modes) and ``k_H`` enter for that.

A receiver moving with the force at another offset (another wheel of the train) has no
response at the first lags (the waves need time to get there; before they arrive the table
holds only the build's numerical floor, about 1e-4 of its peak): its kernel starts at its
onset, the last lag such that the lags before it change its frequency response, at every
source phase from 20 Hz to 0.4 fs, by at most ONSET_TOL of ``R`` (below), and at lag GROUP at
the earliest (so that a wheel's force reaches another wheel only after the group of samples
in which it was computed; the largest value dropped is reported: :func:`_onset`). Its head
is the table over ``fit_bins`` source phases from there to its split lag, and its tail is
fitted from that lag as the contact's own. The split is K, or where the tail from K cannot be
fitted within the tolerance (far wheels: a dispersed, delayed wave train; each harmonic is
tried up to the largest state count), 2 K, then 3 K (at most ``fit_lags / 4``): after the
wave train has passed, what is left decays smoothly. Where no split fits, the head is the
whole table up to ``fit_lags`` and there are no poles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cache, greens, validate, vectfit
from . import wheel as wheel_mod
from .track import Track

VERSION = 8
FIT_F_LO_HZ = 1.0
FIT_F_HI = 0.45  # fraction of fs
ERR_F_LO_HZ = 20.0
ERR_F_HI = 0.40  # fraction of fs
STATE_COUNTS = (1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 18, 20, 24, 28, 32, 40, 48, 64)
POINT_WEIGHT = 10.0  # weight of a held point (line, static gain), relative to the band
STATIC_SHARE = 0.1  # the static gain is held within tol_db of this share of the contact's own
N_DTFT = 1 << 16
ONSET_TOL = 1e-4  # the lags a coupling drops before its onset change it by at most this share of R
ONSET_ARRIVAL = 1e-2  # the onset lies before the first lag above this share of the coupling's peak
GROUP = 4  # kernels.GROUP: samples computed together; a coupling starts at this lag at the earliest


@dataclass(frozen=True)
class RailModelSpec:
    """What a rail model depends on besides the track.

    support, speed_mps, fs_hz, x_contact_m: as greens.TableSpec; head_lags: K (>= 1);
    head_bins: source phases of the head table (a receiver at ``offset_m != 0`` uses the
    ``fit_bins`` of the table it is fitted on); fit_lags, fit_bins: length and phases of the
    table the harmonics are fitted on;
    max_harmonic: M; tol_db: fit tolerance (module docstring); offset_m: receiver offset [m];
    wheel, contact_stiffness_npm: the wheel and linearised contact stiffness of the contact
    loop that weighs the fit error (None / 0: the rail response alone)."""

    support: str
    speed_mps: float
    fs_hz: float
    head_lags: int
    fit_lags: int
    head_bins: int = 256
    fit_bins: int = 32
    max_harmonic: int = 12
    tol_db: float = 0.05
    x_contact_m: float = 0.0
    offset_m: float = 0.0
    wheel: wheel_mod.Wheel | None = None
    contact_stiffness_npm: float = 0.0

    def __post_init__(self):
        validate.integer("head_lags", self.head_lags, 1, 4096)
        validate.integer("fit_lags", self.fit_lags, 4 * self.head_lags, 1 << 18)
        validate.integer("head_bins", self.head_bins, 1, 4096)
        validate.integer("fit_bins", self.fit_bins, 1, 256)
        validate.integer(
            "max_harmonic", self.max_harmonic, 0, self.fit_bins // 2 - 1 if self.fit_bins > 2 else 0
        )
        validate.in_range("tol_db", self.tol_db, 1e-4, 3.0, "dB")

    def table(self, n_lags: int, n_bins: int) -> greens.TableSpec:
        n_lags = max(n_lags, 16)
        n_fft = 1 << int(np.ceil(np.log2(max(2 * self.fit_lags, int(0.16 * self.fs_hz)))))
        return greens.TableSpec(
            self.support, self.speed_mps, self.fs_hz, n_lags, n_bins, self.x_contact_m, n_fft, self.offset_m
        )


@dataclass(frozen=True)
class RailModel:
    """A fitted rail (module docstring). Arrays:

    head (rows, H): head table over source phases, lags 0..H-1 (H = K; for an offset receiver
    zero before its onset, H its split lag, and H = fit_lags when it has no poles); harmonic
    (n,): harmonic m of each state; pole (n,) complex; weight_residue (n,) complex (w r);
    errors_db (M+1,): fit error per harmonic (0 for one left out); onset: first lag of an
    offset receiver's head (0 for the contact's own); dropped: the largest compliance of the
    lags before the onset [m/N]; spacing_m: sleeper spacing; tail_lag: the lag the poles' tail
    starts at (K, or an offset receiver's split), so the source's force of that many samples
    before feeds it."""

    spec: RailModelSpec
    head: np.ndarray
    harmonic: np.ndarray
    pole: np.ndarray
    weight_residue: np.ndarray
    errors_db: np.ndarray
    onset: int
    dropped: float
    spacing_m: float
    tail_lag: int
    info: cache.CacheInfo | None = None

    @property
    def n_states(self) -> int:
        return int(self.pole.size)

    @property
    def harmonics(self) -> np.ndarray:
        return np.unique(self.harmonic)

    @property
    def fit_error_db(self) -> float:
        """Largest fit error of any harmonic [dB] (module docstring)."""
        return float(self.errors_db.max()) if self.errors_db.size else 0.0

    def kernel(self, xi, n_lags: int) -> np.ndarray:
        """The model's h(xi, j) for j < n_lags at bay phases ``xi`` [m] (a reference
        evaluation for tests: head rows interpolated, tail from the poles)."""
        xi = np.atleast_1d(np.asarray(xi, float))
        d = self.spacing_m
        k = self.tail_lag
        out = np.zeros((xi.size, n_lags))
        rows = self.head.shape[0]
        pos = (xi / d % 1.0) * rows
        b = np.floor(pos).astype(int) % rows
        w = pos - np.floor(pos)
        h = min(self.head.shape[1], n_lags)
        out[:, :h] = ((1 - w)[:, None] * self.head[b] + w[:, None] * self.head[(b + 1) % rows])[:, :h]
        i = np.arange(n_lags - k + 1)
        for m, a, wr in zip(self.harmonic, self.pole, self.weight_residue, strict=True):
            seq = wr * a ** (i[:-1])  # lags K, K+1, ...
            phase = np.exp(2j * np.pi * m * xi / d)
            out[:, k:] += (phase[:, None] * seq[None, :]).real
        return out


def _dtft(seq: np.ndarray, start: int, idx: np.ndarray) -> np.ndarray:
    """DTFT of ``seq`` placed at indices start, start+1, ... at FFT bins ``idx`` of N_DTFT."""
    buf = np.zeros(N_DTFT, complex)
    buf[start : start + seq.size] = seq
    return np.fft.fft(buf)[idx]


def _fit_grid(fs: float, two_sided: bool):
    """FFT bins (of N_DTFT) of the fit frequencies, their z, and the error band mask."""
    f = np.concatenate([[0.0], np.geomspace(FIT_F_LO_HZ, FIT_F_HI * fs, 700)])
    if two_sided:
        f = np.concatenate([-f[:0:-1], f])
    idx = np.unique(np.round(f / fs * N_DTFT).astype(int) % N_DTFT)
    fb = np.fft.fftfreq(N_DTFT, 1.0 / fs)[idx]
    z = np.exp(2j * np.pi * fb / fs)
    band = (np.abs(fb) >= ERR_F_LO_HZ) & (np.abs(fb) <= ERR_F_HI * fs)
    return idx, fb, z, band


def _fit_one(seq, real, ref_at, fs, tol_db, points=()):
    """Fit the tail sequence ``seq`` (its i = 1, 2, ... values) with the fewest states (of
    STATE_COUNTS, found by bisection) whose error is below tol_db; returns (PoleModel or None,
    error dB); where none passes, the best fit tried.

    ``points``: (w, r) pairs; the response at w rad/sample is also held within tol_db of r
    (module docstring: the sleeper-passing line of a harmonic, and the static gain)."""
    idx, fb, z, band = _fit_grid(fs, two_sided=not real)
    data = _dtft(seq, 1, idx)
    ref = ref_at(idx)
    w = 1.0 / ref
    significance = np.max(np.abs(data[band]) / ref[band])
    for w_p, r_p in points:
        z_p = np.exp(1j * w_p)
        d_p = np.sum(seq * z_p ** -np.arange(1, seq.size + 1))
        z, data = np.append(z, z_p), np.append(data, d_p)
        w = np.append(w, POINT_WEIGHT / r_p)
        ref, band = np.append(ref, r_p), np.append(band, True)
        significance = max(significance, abs(d_p) / r_p)
    if 20 * np.log10(1 + significance) < tol_db:
        return None, 0.0
    w_lo, w_hi = 2 * np.pi * 5.0 / fs, 2 * np.pi * FIT_F_HI
    tried = {}  # index into STATE_COUNTS -> (model, error dB)

    def passes(i: int) -> bool:
        if i not in tried:
            n = STATE_COUNTS[i]
            model = vectfit.fit(z, data, w, vectfit.starting_poles(n, w_lo, w_hi, real), real=real)
            err = np.abs(model.response(z) - data) / ref
            tried[i] = (model, float(20 * np.log10(1 + err[band].max())))
        return tried[i][1] < tol_db

    # the fewest states: the first power of two that passes, then bisection below it
    lo, hi = -1, None
    for i in (i for i, n in enumerate(STATE_COUNTS) if n & (n - 1) == 0):
        if passes(i):
            hi = i
            break
        lo = i
    if hi is None:
        return min(tried.values(), key=lambda t: t[1])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if passes(mid):
            hi = mid
        else:
            lo = mid
    return tried[hi]


def _harmonics(tab: np.ndarray) -> np.ndarray:
    """c[m, j] of a table over source phases, its last fifth tapered (half Hann), so that the
    cut leaves no Gibbs ripple."""
    n = tab.shape[1]
    taper = np.ones(n)
    n_t = n // 5
    taper[-n_t:] = 0.5 + 0.5 * np.cos(np.pi * np.arange(1, n_t + 1) / n_t)
    return np.fft.fft(tab * taper, axis=0) / tab.shape[0]


def build(tr: Track, spec: RailModelSpec, progress=None) -> dict:
    """Compute the arrays of a rail model (see RailModel). The tables it fits are cached
    (greens.moving_table): the models of a train's wheel-to-wheel couplings all use the
    contact's own table as their reference."""
    fs = spec.fs_hz
    k = spec.head_lags
    say = progress or (lambda x: None)
    c_own, c0, ref_at = reference(tr, spec, lambda x: say(0.2 + 0.5 * x))
    dropped, onset = 0.0, 0
    if spec.offset_m == 0.0:
        c = c_own
        head = greens.build_table(tr, spec.table(k, spec.head_bins), lambda x: say(0.2 * x))
    else:  # the head from the onset on (module docstring)
        tab, _ = greens.moving_table(tr, spec.table(spec.fit_lags, spec.fit_bins))
        c = _harmonics(tab)
        onset, dropped = _onset(tab, ref_at, fs)
        head = tab[:, : max(k, onset)].copy()
        head[:, :onset] = 0.0
    n_harm = min(spec.max_harmonic, c.shape[0] // 2 - 1) if c.shape[0] > 1 else 0
    splits = (
        [k] if spec.offset_m == 0.0 else [j * k for j in (1, 2, 3) if j * k <= max_tail_lag(spec.fit_lags)]
    )
    for split in splits:  # the first split at which every harmonic fits (module docstring)
        tail = _fit_tail(c, c_own, abs(c0[0]), split, n_harm, spec, tr, ref_at, say)
        if tail is not None:
            harmonic, pole, wres, errors = tail
            if spec.offset_m != 0.0:
                head = tab[:, : max(split, onset)].copy()
                head[:, :onset] = 0.0
            break
    else:  # no poles: the table is the head
        split = spec.fit_lags
        head = tab.copy()
        head[:, :onset] = 0.0
        harmonic, pole, wres, errors = [], [], [], np.zeros(spec.max_harmonic + 1)
    return {
        "head": head,
        "harmonic": np.asarray(harmonic, np.int64),
        "pole": np.asarray(pole, complex),
        "weight_residue": np.asarray(wres, complex),
        "errors_db": errors,
        "onset": np.asarray(onset),
        "dropped": np.asarray(dropped),
        "spacing": np.asarray(tr.spacing_m),
        "tail_lag": np.asarray(split),
    }


def reference(tr: Track, spec: RailModelSpec, progress=None):
    """The contact's own harmonics ``c_own[m, j]`` (fit table), its bay-averaged receptance
    ``c0`` on the N_DTFT grid (e^{+iwt}) and ``ref_at(idx)``, the fit's reference R at those
    bins [m/N] (module docstring), floored at 1e-6 of its largest value."""
    own_spec = spec.table(spec.fit_lags, spec.fit_bins)
    own_spec = greens.TableSpec(**{**own_spec.__dict__, "offset_m": 0.0})
    own_tab, _ = greens.moving_table(tr, own_spec, progress)
    c_own = _harmonics(own_tab)
    c0 = np.fft.fft(np.concatenate([c_own[0].real, np.zeros(N_DTFT - spec.fit_lags)]))
    ref = np.abs(c0)
    if spec.wheel is not None and spec.contact_stiffness_npm > 0.0:
        f = np.abs(np.fft.fftfreq(N_DTFT, 1.0 / spec.fs_hz))
        f[0] = f[1]
        loop = c0 + wheel_mod.receptance(spec.wheel, f) + 1.0 / spec.contact_stiffness_npm
        ref = np.minimum(ref, np.abs(loop))
    floor = 1e-6 * ref.max()

    def ref_at(idx):
        return np.maximum(ref[idx], floor)

    return c_own, c0, ref_at


def _onset(tab: np.ndarray, ref_at, fs: float) -> tuple[int, float]:
    """The onset L of an offset receiver's table ``tab`` (source phases, lags) and the largest
    value it drops [m/N]: the largest L >= GROUP, before the waves' arrival (the first lag
    above ONSET_ARRIVAL of the peak), such that for every L' <= L the lags 0 .. L' - 1 change
    the response ``sum_j tab[p, j] exp(-i w j)`` of every phase p by at most ONSET_TOL of
    ``ref_at`` (build's R), 20 Hz to 0.4 fs on a grid of 4096 points per fs (``ref_at`` takes
    indices on the N_DTFT grid). A threshold on the values alone would be met by the
    numerical floor of the far tables at lag 0 on stiff pads (0.5-3e-4 of the peak), and
    their heads would run from lag GROUP."""
    peak = np.abs(tab).max(axis=0)
    arrival = max(GROUP + 1, int(np.argmax(peak > ONSET_ARRIVAL * peak.max())))
    n_grid = 4096
    bins = np.arange(int(np.ceil(ERR_F_LO_HZ * n_grid / fs)), int(ERR_F_HI * n_grid) + 1)
    ref = ref_at(bins * (N_DTFT // n_grid))
    phasor = np.exp(-2j * np.pi * np.outer(np.arange(arrival), bins) / n_grid)  # (lag, bin)
    worst = np.zeros(arrival)  # worst[L - 1]: lags 0 .. L - 1 dropped
    for row in tab[:, :arrival]:
        partial = np.cumsum(row[:, None] * phasor, axis=0)
        worst = np.maximum(worst, (np.abs(partial) / ref).max(axis=1))
    over = np.flatnonzero(worst > ONSET_TOL)
    onset = max(GROUP, int(over[0]) if over.size else arrival)
    return onset, float(peak[:onset].max())


def _fit_tail(c, c_own, static, k, n_harm, spec, tr, ref_at, say):
    """The poles of harmonics 0 .. n_harm of the bay-harmonic table ``c`` from lag ``k`` on:
    (harmonic, pole, weighted residue, error per harmonic), or None when an offset
    receiver's harmonic cannot be fitted within spec.tol_db (build). ``static``: the
    contact's own static gain [m/N]."""
    fs = spec.fs_hz
    harmonic, pole, wres, errors = [], [], [], np.zeros(spec.max_harmonic + 1)
    lags = np.arange(spec.fit_lags)
    for m in range(n_harm + 1):
        seq = c[m, k - 1 :] if m else c[0, k - 1 :].real
        seq = seq.copy()
        seq[0] = 0.0  # index 0 of the basis is lag k - 1, which belongs to the head
        if m > 0:  # the static load's response at m v/d: the sleeper-passing line of order m
            w_m = 2 * np.pi * m * spec.speed_mps / (tr.spacing_m * fs)
            points = ((w_m, abs(np.sum(c_own[m] * np.exp(-1j * w_m * lags)))),)
        else:  # the static gain
            points = ((0.0, STATIC_SHARE * static),)
        fitted, err = _fit_one(seq[1:], m == 0, ref_at, fs, spec.tol_db, points)
        errors[m] = err
        say(0.7 + 0.3 * (m + 1) / (n_harm + 1))
        if spec.offset_m != 0.0 and err > spec.tol_db:
            return None
        if fitted is None:
            continue
        factor = fitted.weights * (1.0 if m == 0 else 2.0)
        harmonic += [m] * fitted.n_states
        pole += list(fitted.poles)
        wres += list(fitted.residues * factor)
    return harmonic, pole, wres, errors


def max_tail_lag(fit_lags: int) -> int:
    """The latest lag a model's tail may start at (an offset receiver's split, build): a quarter
    of the fit length, so the tail is fitted on at least three quarters of it."""
    return fit_lags // 4


def rail_model(tr: Track, spec: RailModelSpec, progress=None, use_cache: bool = True) -> RailModel:
    """The fitted rail model for (track, spec), from the disk cache when present (cache.py)."""

    def check(a):
        return (
            cache.finite(a)
            and a["head"].ndim == 2
            and a["pole"].shape == a["harmonic"].shape == a["weight_residue"].shape
            and bool(np.all(np.abs(a["pole"]) < 1.0))
        )

    text = f"railmodel v{VERSION} vectfit|{tr!r}|{spec!r}|{greens.VERSION}|{STATE_COUNTS}"
    a, info = cache.load_or_build("railmodel", text, lambda: build(tr, spec, progress), check, use_cache)
    return RailModel(
        spec,
        a["head"],
        a["harmonic"],
        a["pole"],
        a["weight_residue"],
        a["errors_db"],
        int(a["onset"]),
        float(a["dropped"]),
        float(a["spacing"]),
        int(a["tail_lag"]),
        info,
    )
