"""Fixed trackside sensors: the rail at fixed positions of the track while a train passes
(docs/engine.md §5).

The rail is linear and a sensor does not act back on the contacts, so a sensor's signal is
a linear, time-varying filtering of the contact forces the engine has already computed:

    y_s(t_n) = sum_k sum_j F_k[n - j] g_s(x_k[n - j], j),

``g_s(x, j)`` the response at the sensor ``j`` samples after a unit force impulse at track
position ``x`` (displacement or vertical shear force; :func:`rollnoise_core.track.transfer_field`),
``x_k`` the position of wheelset k. The output stage runs after the engine, in its own loop,
and never delays it.

* **Table** (:func:`sensor_table`): ``g_s`` on source positions every ``d / phases`` from
  ``reach_m`` before to ``reach_m`` after the sensor, rows blended linearly, lags from the
  inverse DFT of the periodic track's transfer field, made causal as the engine tables
  (greens.causal_correction). The displacement rows come from one field evaluation by
  reciprocity (``G(x_s, x) = G(x, x_s)``); the shear rows, which are not reciprocal, from one
  evaluation per source phase. The rows taper as cos² to zero over the last
  ``min(REACH_TAPER_M, reach_m / 2)`` of the reach (:func:`reach_taper`), so that a wheel comes
  into reach without a step (its preload's, above all); beyond the reach it contributes
  nothing. The truncation is reported: the largest row from the taper's start on, relative
  to the largest row (:func:`truncation`). The default reach (sensorreach.py) is where the
  rows fall to REACH_LEVEL of their largest.
* **Forms** (``TracksideStage(form=...)``): ``"table"`` scatters each wheel's forces times
  the whole rows (about 2 n_lags multiply-adds per wheel and sample); ``"poles"``
  (:func:`fit_poles`, the default) keeps POLE_HEAD exact lags from each row's onset and
  represents the rest by shared complex poles whose states all wheels feed
  (tablekernels.scatter_poles): ``y_tail[n] = sum_p Re s_p[n]``,
  ``s_p[n] = lam_p s_p[n-1] + sum_k R_p(x_k) F_k[n - D]``, D the row's onset + POLE_HEAD. Its
  fit error per point is in ``TracksideStage.fit_error``.
* **Rate**: the forces are low-passed and decimated by ``decimation`` (2 when the band allows
  it: the table then has half the lags at half the rate, a quarter of the work) before they
  are scattered into the sensor's ring, as the table engine scatters (tablekernels.scatter_sensor).
* **Tables shared**: the points of one table (the same quantity at the same bay phase, whole
  bays apart, as the cribs of a WILD site) run in one kernel call, which finds each wheel's
  rows once for all of them.
* **Threads**: the points are independent; ``threads`` > 1 splits each table's points into
  that many parts, run at the same time (measured: benchmarks/bench_train.py, docs/engine.md
  §5.5).
* **Derivatives**: velocity and acceleration by least-squares FIR differentiators exact to
  0.05 % up to 0.4 of the sensor rate (the engine's central differences lose 1 dB there).

Positions are in the track frame: x along the track in the direction of travel, supports at
``n d``; displacements positive downward (docs/physics.md §1); the shear force
``Q = kappa G A (dw/dx - phi)``, so that ``Q(x1) - Q(x2)`` (x1 < x2, no support between) is the
vertical load between the two points.
"""

from __future__ import annotations

import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import cache, greens, kernels, tablekernels, track, validate
from .chunk import Chunk
from .fixedsources import blended_rows
from .sensors import TracksideSensor

VERSION = 2  # 2: the causal correction keeps the static response
FORMS = ("poles", "table")  # the forms of the moving-to-fixed transfer (TracksideStage)
DEFAULT_FORM = "poles"
POLE_VERSION = 3  # of the fitted pole form (sensor_poles)
POLE_HEAD = 48  # exact lags from each row's onset in the pole form
POLE_ONSET_STEP = 8  # the rows' onsets in the pole form: monotone away from the sensor, multiples of this
POLE_RANK = 64  # rank of the pole fit (conjugate pairs count twice: about 33 complex poles)
POLE_ONSET = 1e-4  # a row's head starts where it first exceeds this share of the table's largest value
PHASES = 32  # source positions per bay of a sensor table
ONSET_SHARE = 1e-5  # a row's scatter starts where it first exceeds this share of the table's largest value
DERIV_TAPS = 31  # length of the differentiators
DERIV_BAND = 0.4  # fraction of the sensor rate up to which they are exact
DECIM_TAPS = 63  # length of the force decimator
REACH_TAPER_M = 3.0  # the rows taper to zero over the last this much of the reach [m]


@dataclass(frozen=True)
class SensorTableSpec:
    """What a sensor table depends on besides the track: its position in the bay
    ``phase_m`` (0 <= phase_m < d), the rate ``fs_hz``, ``n_lags``, the ``reach_m`` on each side,
    the ``quantity`` (``displacement`` or ``shear``) and the source ``phases`` per bay."""

    phase_m: float
    fs_hz: float
    n_lags: int
    reach_m: float
    quantity: str = "displacement"
    phases: int = PHASES

    @property
    def n_fft(self) -> int:
        return 1 << int(np.ceil(np.log2(max(4 * self.n_lags, int(0.16 * self.fs_hz)))))


def frequency_grid(spec: SensorTableSpec):
    return greens.frequency_grid(greens.TableSpec("discrete", 0.0, spec.fs_hz, spec.n_lags, n_fft=spec.n_fft))


def to_lags(spectra: np.ndarray, taper: np.ndarray, spec: SensorTableSpec) -> np.ndarray:
    """Rows of transfer spectra (n_rows, nf) -> causal impulse responses (n_rows, n_lags), the
    negative-time part folded into the first lags with the static response kept exactly
    (greens.causal_correction, ``dc_exact``)."""
    neg = greens.NEGATIVE_LAGS
    full = np.fft.irfft(spectra * taper, spec.n_fft, axis=1)
    out = full[:, : spec.n_lags].copy()
    out[:, : greens.CAUSAL_TAPS] += full[:, ::-1][:, :neg] @ greens.causal_correction(spec.fs_hz, True).T
    return out


def build_sensor_table(tr: track.Track, spec: SensorTableSpec, progress=None) -> dict:
    """The rows of a sensor at ``spec.phase_m`` in its bay (module docstring): displacement
    (``spec.quantity == "displacement"``) or shear force. Row r is the source position
    ``rel[r]`` relative to the start of the sensor's bay (``rel[0] = -n d``, n bays before it,
    then every ``d / phases``)."""
    d = tr.spacing_m
    say = progress or (lambda x: None)
    n_bays = int(np.ceil(spec.reach_m / d))
    step = d / spec.phases
    rel = np.arange(-n_bays * spec.phases, (n_bays + 1) * spec.phases + 1) * step
    f, taper = frequency_grid(spec)
    pt = track.periodic_track(tr, f)
    m = tr.rail.mass_per_length
    rows = np.empty((rel.size, spec.n_lags))
    if spec.quantity == "displacement":  # by reciprocity: the field of a force at the sensor
        far = np.array([rel[0], rel[-1]])
        bays = {}
        track.transfer_field(pt, f, spec.phase_m, far, m, bays)  # the bay terms of both ends, once
        for lo in range(0, rel.size, 256):
            w, _ = track.transfer_field(pt, f, spec.phase_m, rel[lo : lo + 256], m, bays)
            w[:, 0] = w[:, 0].real
            rows[lo : lo + 256] = to_lags(w, taper, spec)
            say(min(1.0, (lo + 256) / rel.size))
    else:  # shear: per source phase, the sensor seen from every bay of that phase
        for i in range(spec.phases):
            sel = np.arange(i, rel.size, spec.phases)
            src_bay = (np.arange(sel.size) - n_bays) * d  # the bay origin of each source row
            _, q = track.transfer_field(pt, f, i * step, spec.phase_m - src_bay, m)
            q[:, 0] = q[:, 0].real
            rows[sel] = to_lags(q, taper, spec)
            say((i + 1) / spec.phases)
    return {"rows": rows, "rel": rel}


def sensor_table(tr: track.Track, spec: SensorTableSpec, progress=None, use_cache: bool = True):
    """The sensor table for (track, spec), from the disk cache when present: (arrays, CacheInfo)."""
    text = f"sensor v{VERSION}|{tr!r}|{spec!r}|{greens.VERSION}"

    def check(a):
        return cache.finite(a) and a["rows"].shape == (a["rel"].size, spec.n_lags)

    return cache.load_or_build(
        "sensor", text, lambda: build_sensor_table(tr, spec, progress), check, use_cache
    )


def reach_taper(distance_m, reach_m: float, taper_m: float) -> np.ndarray:
    """1 up to ``reach_m - taper_m`` from the point, falling as cos^2 to 0 at ``reach_m`` (and
    beyond): the weight of each row of a table (or a fault's transfers) by its distance [m]."""
    edge = np.clip((np.abs(np.asarray(distance_m, float)) - (reach_m - taper_m)) / taper_m, 0.0, 1.0)
    return np.cos(0.5 * np.pi * edge) ** 2


def sensor_taper(rel: np.ndarray, spec: SensorTableSpec) -> np.ndarray:
    """The weights of the rows ``rel`` of the table of ``spec`` (:func:`reach_taper` over the last
    ``min(REACH_TAPER_M, reach_m / 2)``)."""
    return reach_taper(np.asarray(rel) - spec.phase_m, spec.reach_m, min(REACH_TAPER_M, 0.5 * spec.reach_m))


def truncation(rows: np.ndarray, weight: np.ndarray) -> float:
    """The largest |value| of the rows from the taper's start on (their ``weight`` below 1),
    relative to the table's largest: the level at which the reach truncates."""
    return float(np.abs(rows[weight < 1.0]).max() / np.abs(rows).max())


def fit_poles(
    rows: np.ndarray,
    head_lags: int,
    rank: int,
    onset_share: float,
    onset_step: int = POLE_ONSET_STEP,
    lam: np.ndarray | None = None,
) -> dict:
    """The pole form of a sensor table (module docstring): per row r an exact head of
    ``head_lags`` = H lags from its onset ``base[r]`` (the first lag whose value exceeds
    ``onset_share`` of the table's largest |value|; at most ``n_lags - H``; then lowered by
    :func:`shared_onsets` to multiples of ``onset_step``, so that neighbouring rows share it), and from lag
    ``D_r = base[r] + H`` on shared poles,

        rows[r, j] ~ Re sum_p R_p(r) lam_p^(j - D_r),   D_r <= j < n_lags,

    the values before the onset dropped. The poles: a multi-row matrix pencil (Hua & Sarkar,
    IEEE Trans. ASSP 38(5), 1990) of ``rank`` on the row tails aligned at their D_r (every
    4th row; the leading 40 singular vectors of the tail matrix stand for the rows), one
    member of each conjugate pair kept (``Im lam > 0``) and the real poles, moduli at most
    ``1 - 5e-4`` (or ``lam``, a pole set as this returns it); the residues per row by linear
    least squares over its whole tail, on its
    spectrum weighted by :func:`_weights` (unweighted, the error filled the stop bands of
    stiff pads, 400-630 Hz, where the passing wheels' rows are 40-80 dB down).

    Returns ``head`` (n_rows, H) float32, ``base`` (n_rows,) int64, ``res`` (n_rows, 2 S)
    float32 (real parts, then imaginary parts), ``lam`` (2 S,) likewise (float64), and
    ``error``: the largest |model - rows| over the table's n_lags relative to the largest |rows|
    (dropped values included). The poles depend on the last bits of LAPACK's results, which
    may depend on the BLAS thread count: the fits are cached, so that runs repeat."""
    rows = np.asarray(rows, float)
    n_rows, n_lags = rows.shape
    hl = int(head_lags)
    if not kernels.GROUP <= hl <= n_lags // 4:
        raise ValueError(f"head_lags = {hl}: must be in [{kernels.GROUP}, n_lags / 4 = {n_lags // 4}]")
    big = np.abs(rows).max()
    above = np.abs(rows) > onset_share * big
    base = np.minimum(np.where(above.any(axis=1), above.argmax(axis=1), n_lags), n_lags - hl)
    base = shared_onsets(base, onset_step)
    delay = base + hl
    n_fft = 1 << int(np.ceil(np.log2(2 * n_lags)))
    weight = _weights(rows, n_fft)
    lam = _pencil(rows, delay, rank) if lam is None else lam[: lam.size // 2] + 1j * lam[lam.size // 2 :]
    n_s = lam.size
    powers = lam[None, :] ** np.arange(n_lags - hl)[:, None]
    complex_pole = np.abs(lam.imag) > 0
    basis = np.hstack([powers.real, -powers.imag[:, complex_pole]])
    res = np.zeros((n_rows, 2 * n_s))
    for dl in np.unique(delay):  # weighted least squares on the spectra of the tails
        sel = np.flatnonzero(delay == dl)
        b = basis[: n_lags - dl]
        lhs = np.fft.rfft(b, n_fft, axis=0) * weight[:, None]
        rhs = np.fft.rfft(rows[sel, dl:], n_fft, axis=1).T * weight[:, None]
        coef = np.linalg.lstsq(np.vstack([lhs.real, lhs.imag]), np.vstack([rhs.real, rhs.imag]), rcond=None)[
            0
        ]
        res[sel, :n_s] = coef[:n_s].T
        res[np.ix_(sel, n_s + np.flatnonzero(complex_pole))] = coef[n_s:].T
    head = np.zeros((n_rows, hl), np.float32)
    res = res.astype(np.float32)  # as the kernel uses them
    model = np.zeros_like(rows)
    for r in range(n_rows):
        head[r] = rows[r, base[r] : base[r] + hl]
        model[r, base[r] : base[r] + hl] = head[r]
        model[r, base[r] + hl :] = basis[: n_lags - base[r] - hl] @ _coefficients(res[r], complex_pole)
    error = float(np.abs(model - rows).max() / big)
    return {
        "head": head,
        "base": base.astype(np.int64),
        "res": res,
        "lam": np.concatenate([lam.real, lam.imag]),
        "error": np.array(error),
    }


def shared_onsets(onset: np.ndarray, step: int) -> np.ndarray:
    """Row onsets lowered so that neighbouring rows share them: the largest sequence not above
    ``onset`` that does not decrease away from its (first) smallest value on either side,
    rounded down to a multiple of ``step``. The onsets from a threshold change at about 40 %
    of the rows (their sleeper-periodic ripple and noise far out), and the pole kernel takes
    its grouped path only where a group's rows share one (tablekernels.scatter_poles);
    lowered, a row drops fewer of its leading values and leaves a few more lags to the poles."""
    b = np.asarray(onset, np.int64)
    c = int(np.argmin(b))
    out = b.copy()
    out[: c + 1] = np.minimum.accumulate(b[: c + 1])
    out[c:] = np.minimum.accumulate(b[c:][::-1])[::-1]
    return out // step * step


def _coefficients(res: np.ndarray, complex_pole: np.ndarray) -> np.ndarray:
    """The least-squares unknowns of fit_poles from a row of residues (real parts, then the
    imaginary parts of the complex poles)."""
    n_s = complex_pole.size
    return np.concatenate([res[:n_s], res[n_s:][complex_pole]]).astype(float)


def _weights(rows: np.ndarray, n_fft: int) -> np.ndarray:
    """Weights of the pole fit on the rfft grid of ``n_fft``: one over the square root of the
    rows' summed power spectrum, smoothed over a third of an octave, held constant below 0.005
    and above 0.4 of the rate, within 60 dB of the largest (so that every band of what the
    passing wheels excite is fitted to about the same relative accuracy)."""
    power = (np.abs(np.fft.rfft(rows[::3], n_fft, axis=1)) ** 2).sum(axis=0)
    k = np.arange(power.size)
    lo = np.floor(k * 2 ** (-1 / 6)).astype(int)
    hi = np.minimum(np.ceil(k * 2 ** (1 / 6)).astype(int) + 1, power.size)
    cum = np.concatenate([[0.0], np.cumsum(power)])
    smooth = (cum[hi] - cum[lo]) / (hi - lo)
    k_lo, k_hi = int(0.005 * n_fft), int(0.4 * n_fft)
    smooth[:k_lo], smooth[k_hi:] = smooth[k_lo], smooth[k_hi]
    w = 1.0 / np.sqrt(smooth)
    w = np.minimum(w, 1000.0 * w.min())
    return w / w.max()


def _pencil(rows: np.ndarray, delay: np.ndarray, rank: int) -> np.ndarray:
    """The shared poles (fit_poles): the row tails from their delays (every 4th row whose tail
    is at least three quarters of the lags), their 40 leading singular vectors (scaled by the singular
    values), a matrix pencil of ``rank`` on their Hankel matrices stacked (pencil parameter a
    third of the length). Weighting the tails as the residues are weighted gave worse poles."""
    n_rows, n_lags = rows.shape
    use = np.arange(0, n_rows, 4)
    use = use[delay[use] <= n_lags // 4]
    n_t = n_lags - int(delay[use].max())
    tails = np.array([rows[r, delay[r] : delay[r] + n_t] for r in use])
    _, sv, vt = np.linalg.svd(tails, full_matrices=False)
    signals = vt[:40] * sv[:40, None]
    pencil = signals.shape[1] // 3
    hankel = np.vstack([np.lib.stride_tricks.sliding_window_view(x, pencil + 1) for x in signals])
    v = np.linalg.svd(hankel, full_matrices=False)[2][:rank].T
    lam = np.linalg.eigvals(np.linalg.lstsq(v[:-1], v[1:], rcond=None)[0])
    lam = lam[lam.imag >= -1e-12]  # the pencil of real data: conjugate pairs, or real
    lam = np.where(np.abs(lam.imag) <= 1e-12, lam.real + 0j, lam)
    radius = np.abs(lam)
    lam = np.where(radius > 1.0 - 5e-4, lam / radius * (1.0 - 5e-4), lam)
    return lam[np.lexsort((lam.imag, lam.real))]  # a fixed order


def sensor_poles(tr: track.Track, spec: SensorTableSpec, progress=None, use_cache: bool = True):
    """The pole form of the sensor table of (track, spec) (:func:`fit_poles` with
    POLE_HEAD, POLE_RANK, POLE_ONSET), from the disk cache when present:
    (arrays, [CacheInfo of the table if it was needed, CacheInfo of the fit])."""
    text = (
        f"sensor-poles v{POLE_VERSION}|{POLE_HEAD}|{POLE_RANK}|{POLE_ONSET!r}|{POLE_ONSET_STEP}"
        f"|sensor v{VERSION}|{tr!r}|{spec!r}|{greens.VERSION}"
    )
    infos = []

    def build():
        arrays, info = sensor_table(tr, spec, progress, use_cache)
        infos.append(info)
        rows = arrays["rows"]
        fitted = fit_poles(rows, POLE_HEAD, POLE_RANK, POLE_ONSET)
        return fitted | {
            "rel": arrays["rel"],
            "truncation": np.array(truncation(rows, sensor_taper(arrays["rel"], spec))),
        }

    def check(a):
        n_rows = a["head"].shape[0]
        return (
            cache.finite(a)
            and a["head"].shape == (n_rows, POLE_HEAD)
            and a["base"].shape == a["rel"].shape == (n_rows,)
            and a["res"].shape == (n_rows, a["lam"].size)
            and a["lam"].size % 2 == 0
            and bool(np.all((a["base"] >= 0) & (a["base"] + POLE_HEAD <= spec.n_lags)))
        )

    arrays, info = cache.load_or_build("sensorpoles", text, build, check, use_cache)
    return arrays, infos + [info]


def differentiator(order: int, taps: int = DERIV_TAPS, band: float = DERIV_BAND) -> np.ndarray:
    """Linear-phase FIR whose response is ``(i w)^order`` (w in rad/sample) up to ``band``
    of the sample rate, by least squares on 400 frequencies (delay ``(taps - 1) / 2``)."""
    half = taps // 2
    w = np.linspace(0.0, 2 * np.pi * band, 400)
    j = np.arange(1, half + 1)
    if order % 2:  # antisymmetric: h[half + j] = -h[half - j] = c_j, H = -2i sum c_j sin(w j)
        basis = -2.0 * np.sin(np.outer(w, j))
        target = w**order * (-1) ** (order // 2)
        c = np.linalg.lstsq(basis, target, rcond=None)[0]
        h = np.concatenate([-c[::-1], [0.0], c])
    else:  # symmetric: h[half +- j] = c_j, H = c_0 + 2 sum c_j cos(w j)
        basis = np.hstack([np.ones((w.size, 1)), 2.0 * np.cos(np.outer(w, j))])
        target = w**order * (-1) ** (order // 2)
        c = np.linalg.lstsq(basis, target, rcond=None)[0]
        h = np.concatenate([c[:0:-1], c])
    return h


class _Fir:
    """A streaming FIR over the last axis: ``push(x)`` returns one output per input sample,
    ``(taps - 1) / 2`` samples late (the value filtered at input ``index - delay``); the
    history starts as ``start`` (per channel)."""

    def __init__(self, h: np.ndarray, start: np.ndarray):
        import scipy.signal  # when a stage is built (2.5 s to import; a node's start needs none)

        self._oaconvolve = scipy.signal.oaconvolve
        self.h = np.asarray(h, float)
        self.delay = (self.h.size - 1) // 2
        self.hist = np.repeat(np.asarray(start, float)[:, None], self.h.size - 1, axis=1)

    def push(self, x: np.ndarray) -> np.ndarray:
        buf = np.concatenate([self.hist, x], axis=1)
        self.hist = buf[:, buf.shape[1] - (self.h.size - 1) :]
        if x.shape[1] == 0:
            return x.copy()
        return self._oaconvolve(buf, self.h[None, :], mode="valid", axes=1)


class _DirectFir(_Fir):
    """:class:`_Fir` in direct form (tablekernels.fir_valid): for the short filters of the
    trackside stage, where the FFT convolution's set-up cost most of the stage, and whose
    outputs then do not depend on the chunking, to the bit."""

    def __init__(self, h: np.ndarray, start: np.ndarray):
        super().__init__(h, start)
        self._reversed = np.ascontiguousarray(self.h[::-1])

    def push(self, x: np.ndarray) -> np.ndarray:
        buf = np.ascontiguousarray(np.concatenate([self.hist, x], axis=1), dtype=float)
        self.hist = buf[:, buf.shape[1] - (self.h.size - 1) :]
        out = np.empty((x.shape[0], x.shape[1]))
        tablekernels.fir_valid(buf, self._reversed, out)
        return out

    def push_every(self, x: np.ndarray, first: int, stride: int, count: int) -> np.ndarray:
        """The outputs ``first, first + stride, ...`` (``count`` of them) of :meth:`push`, only
        those computed (a decimator: the same bits)."""
        buf = np.ascontiguousarray(np.concatenate([self.hist, x], axis=1), dtype=float)
        self.hist = buf[:, buf.shape[1] - (self.h.size - 1) :]
        out = np.empty((x.shape[0], count))
        tablekernels.fir_every(buf, self._reversed, first, stride, out)
        return out


class _Point:
    """One sensor table in use in the full form (a unit of the stage; also the microphone's rail
    table): padded rows (GROUP zero columns in front and behind, a zero row at the end), track
    position of row 0, row onsets, the ring of future values; ``index``: the point's place in
    the stage's flat order."""

    def __init__(self, table: np.ndarray, x0: float, step: float, index: int = 0):
        g = kernels.GROUP
        self.n_lags = table.shape[1]
        self.table = np.zeros((table.shape[0] + 1, self.n_lags + 2 * g), np.float32)
        self.table[:-1, g : g + self.n_lags] = table
        above = np.abs(table) > ONSET_SHARE * np.abs(table).max()
        self.onset = np.where(above.any(axis=1), above.argmax(axis=1), self.n_lags).astype(np.int64)
        self.x0, self.step = x0, step
        self.ring = np.zeros(tablekernels.SENSOR_BLOCK + self.n_lags + 2 * g)
        self.head = np.zeros(1, np.int64)
        self.index = [index]

    def run(self, force: np.ndarray, pos: np.ndarray) -> np.ndarray:
        out = np.empty(force.shape[1])
        tablekernels.scatter_sensor(
            self.table, self.x0, self.step, self.onset, self.ring, self.head, force, pos, out
        )
        return out

    def run_all(self, force: np.ndarray, pos: np.ndarray) -> list[np.ndarray]:
        return [self.run(force, pos)]


def four_lanes(a: np.ndarray) -> np.ndarray:
    """Real parts then imaginary parts along the last axis, each padded with zero poles to a
    multiple of 4 (the kernel sums the poles in four lanes)."""
    n_s = a.shape[-1] // 2
    widths = [(0, 0)] * (a.ndim - 1) + [(0, -n_s % 4)]
    return np.concatenate([np.pad(a[..., :n_s], widths), np.pad(a[..., n_s:], widths)], axis=-1)


class _PoleTable:
    """The points of one sensor table in the pole form (:func:`fit_poles`,
    tablekernels.scatter_poles), whole bays apart: the heads, the residues, and per point the
    rings of the heads' future values and of the poles' future inputs and the pole states.
    ``weight``: each row's taper (:func:`sensor_taper`: the heads and residues scale with it);
    ``bays``: each point's bay index (its rows are the table's less ``bays * phases``);
    ``index``: the points' places in the stage's flat order; ``fixed_x``: the track positions of
    the last sources, which do not move [m] (fixedsources.py)."""

    def __init__(self, arrays: dict, weight, rel0, step, phases: int, bays, index, fixed_x=()):
        g = kernels.GROUP
        w = np.asarray(weight, float)[:, None]
        head = np.asarray(arrays["head"] * w, np.float32)
        self.head = np.ascontiguousarray(np.pad(head, ((0, 0), (3, 3))))  # zero columns around
        self.base = np.ascontiguousarray(arrays["base"], np.int64)
        self.res = np.ascontiguousarray(four_lanes(np.asarray(arrays["res"] * w)), np.float32)
        self.lam = np.ascontiguousarray(four_lanes(np.asarray(arrays["lam"], float)))
        self.rel0, self.step = rel0, step
        self.bay_rows = np.asarray(bays, np.int64) * phases
        self.index = list(index)
        n_p = len(self.index)
        fixed = blended_rows(arrays["head"] * w, arrays["base"], arrays["res"] * w, arrays["lam"], rel0, step,
                             self.bay_rows, fixed_x)  # fmt: skip
        self.fhead, self.fbase = fixed["head"], fixed["base"]
        self.fres = np.ascontiguousarray(four_lanes(fixed["res"]), np.float32)
        extra = max(2 * g, fixed["hf"] - head.shape[1] + 3)
        ahead = int(self.base.max()) + head.shape[1] + extra + g  # the lags the rings are written ahead
        self.ring = np.zeros((n_p, tablekernels.SENSOR_BLOCK + ahead))
        self.pring = np.zeros((n_p, (1 << int(np.ceil(np.log2(ahead)))) * self.lam.size))
        self.state = np.zeros((n_p, self.lam.size))
        self.where = np.zeros(2, np.int64)

    def run_all(self, force: np.ndarray, pos: np.ndarray) -> list[np.ndarray]:
        out = np.empty((len(self.index), force.shape[1]))
        tablekernels.scatter_poles(
            self.head, self.base, self.res, self.lam, self.rel0, self.step, self.bay_rows, self.fhead,
            self.fbase, self.fres, self.ring, self.pring, self.state, self.where, force, pos, out,
        )  # fmt: skip
        return list(out)


def _run_batch(units: list, force: np.ndarray, pos: np.ndarray) -> list[tuple[int, np.ndarray]]:
    return [(i, y) for u in units for i, y in zip(u.index, u.run_all(force, pos), strict=True)]


def _split(units: list, threads: int) -> tuple[list[list], ThreadPoolExecutor | None]:
    """The units in ``threads`` batches, unit u to batch u mod threads (the tables come split
    into ``threads`` units each, so that the batches are near-equal; each point is independent,
    so the results do not depend on the split), and a pool for all but the first (None for one
    thread or one batch)."""
    n = min(threads, max(1, len(units)))
    batches = [units[b::n] for b in range(n)]
    pool = ThreadPoolExecutor(n - 1, thread_name_prefix="rollnoise-sensors") if n > 1 else None
    return batches, pool


class TracksideStage:
    """The fixed-sensor output stage of a Simulator (module docstring).

    ``push(index, force, position)`` takes engine samples ``index, index + 1, ...`` (in
    order): forces [N] and wheelset positions [m], (n_wheelsets, n). It returns a dict
    ``name -> Chunk`` of what each sensor completed, at the stage rate ``fs_hz`` = engine rate
    / decimation, stamped with the sample index on that rate (sample i at t = i / fs_hz). Before
    the run the forces were the preloads ``p0`` (the engine's static start). ``threads``: the
    sensor points run on this many threads (the kernels release the GIL); the results are the
    same bit for bit for any number. ``fixed_x_m``: the track positions of the last sources,
    which do not move (support faults' correction forces; their rows are blended once)."""

    def __init__(
        self,
        tr: track.Track,
        sensors: tuple[TracksideSensor, ...],
        engine_fs_hz: float,
        decimation: int,
        ir_length_s: float,
        reach_m: float,
        p0: np.ndarray,
        progress=None,
        use_cache: bool = True,
        form: str | None = None,
        threads: int = 1,
        fixed_x_m=(),
    ):
        self.sensors = tuple(sensors)
        self.form = DEFAULT_FORM if form is None else form
        if self.form not in FORMS:
            raise ValueError(f"trackside form = {self.form!r}: must be one of {', '.join(FORMS)}")
        self.decimation = validate.integer("decimation", decimation, 1, 2)
        self.fs = engine_fs_hz / self.decimation
        self.reach = validate.in_range("sensor reach_m", reach_m, 2.0, 200.0, "m")
        d = tr.spacing_m
        n_lags = int(round(ir_length_s * self.fs))
        self.builds: list[cache.CacheInfo] = []
        self.n_lags = n_lags
        self.n_points = []  # points per sensor, in the stage's flat order
        self.truncation = {}
        self.fit_error = {}
        units, tables = [], {}  # tables: spec -> (arrays, [(bay, flat index)])
        for s in self.sensors:
            s.check_on(d)
            xs = [s.x_m] + ([] if s.shear_gauges_m is None else list(s.shear_gauges_m))
            errors = []
            for j, x in enumerate(xs):
                quantity = "displacement" if j == 0 else "shear"
                # the bay phase to 1 nm: x % d of positions written as decimals differs in the
                # last bits from bay to bay, and each value was a table of its own
                spec = SensorTableSpec(round(float(x % d), 9) % d, self.fs, n_lags, self.reach, quantity)
                index = sum(self.n_points) + j
                if self.form == "table":
                    arrays, info = sensor_table(tr, spec, progress, use_cache)
                    self.builds.append(info)
                    x0 = np.floor(x / d) * d + float(arrays["rel"][0])
                    weight = sensor_taper(arrays["rel"], spec)
                    units.append(_Point(arrays["rows"] * weight[:, None], x0, d / spec.phases, index))
                else:
                    if spec not in tables:
                        arrays, infos = sensor_poles(tr, spec, progress, use_cache)
                        self.builds.extend(infos)
                        tables[spec] = (arrays, [])
                    arrays = tables[spec][0]
                    tables[spec][1].append((int(np.floor(x / d)), index))
                    errors.append(float(arrays["error"]))
                if j == 0:
                    self.truncation[s.name] = (
                        float(arrays["truncation"])
                        if "truncation" in arrays
                        else truncation(arrays["rows"], weight)
                    )
            self.n_points.append(len(xs))
            if errors:
                self.fit_error[s.name] = tuple(errors)
        n_threads = validate.integer("threads", threads, 1, 64)
        for spec, (arrays, points) in tables.items():  # each table in n_threads units
            rel0, weight = float(arrays["rel"][0]), sensor_taper(arrays["rel"], spec)
            for part in range(n_threads):
                lo, hi = round(part * len(points) / n_threads), round((part + 1) * len(points) / n_threads)
                if hi > lo:
                    bays, index = zip(*points[lo:hi], strict=True)
                    units.append(
                        _PoleTable(arrays, weight, rel0, d / spec.phases, spec.phases, bays, index, fixed_x_m)
                    )
        self._n_flat = sum(self.n_points)
        self._batches, self._pool = _split(units, n_threads)
        if self._pool is not None:
            weakref.finalize(self, self._pool.shutdown, wait=False)
        p0 = np.asarray(p0, float)
        self.n_w = p0.size
        import scipy.signal

        self._decim = (
            _DirectFir(scipy.signal.firwin(DECIM_TAPS, 0.9 / self.decimation), p0)
            if self.decimation > 1
            else None
        )
        self._deriv = [
            (
                _DirectFir(differentiator(1) * self.fs, np.zeros(1)),
                _DirectFir(differentiator(2) * self.fs**2, np.zeros(1)),
            )
            for _ in self.sensors
        ]
        self._engine_next = 0  # next engine sample expected
        self._x_hist = np.zeros((self.n_w, 0))  # engine positions not yet matched to a stage sample
        self._x_start = 0  # engine index of _x_hist[:, 0]
        self._stage_f = np.zeros((self.n_w, 0))  # decimated forces waiting for a whole group
        self._stage_x = np.zeros((self.n_w, 0))
        self._stage_next = 0  # stage index of _stage_f[:, 0]
        self._disp = [np.zeros((n, (DERIV_TAPS - 1) // 2)) for n in self.n_points]  # wait for the derivatives
        self._out_next = 0  # next stage index returned

    @property
    def lag_samples(self) -> int:
        """How many stage samples the returned chunks trail the engine (filter delays)."""
        dec = 0 if self._decim is None else -(-self._decim.delay // self.decimation)
        return dec + kernels.GROUP + (DERIV_TAPS - 1) // 2

    def _run_points(self, force: np.ndarray, pos: np.ndarray) -> list[np.ndarray]:
        """Every point's completed values, in the flat order; the batches after the first on the
        pool's threads (the kernels release the GIL), the first on this one."""
        futures = [self._pool.submit(_run_batch, b, force, pos) for b in self._batches[1:]]
        done = _run_batch(self._batches[0], force, pos)
        for f in futures:
            done.extend(f.result())
        out = [None] * self._n_flat
        for i, y in done:
            out[i] = y
        return out

    def push(self, index: int, force: np.ndarray, position: np.ndarray) -> dict[str, Chunk]:
        if index != self._engine_next:
            raise ValueError(
                f"index = {index}: the trackside stage expected engine sample {self._engine_next}"
            )
        self._engine_next += force.shape[1]
        dcm = self.decimation
        # the filtered force j of this push belongs to engine index first + j (filter delay)
        first = index - (0 if self._decim is None else self._decim.delay)
        self._x_hist = np.concatenate([self._x_hist, position], axis=1)
        # stage samples i with engine index dcm * i in [first, first + n)
        i0 = max(self._stage_next + self._stage_f.shape[1], -(-first // dcm))
        i1 = (first + force.shape[1] - 1) // dcm + 1
        count = max(0, i1 - i0)
        if self._decim is not None:  # only the kept outputs
            f_new = self._decim.push_every(force, i0 * dcm - first if count else 0, dcm, count)
        if count:
            span = (count - 1) * dcm + 1
            if self._decim is None:
                f_new = force[:, i0 * dcm - first :][:, :span:dcm].copy()  # not the caller's array
            x_new = self._x_hist[:, i0 * dcm - self._x_start :][:, :span:dcm]
            if self._stage_f.shape[1]:
                self._stage_f = np.concatenate([self._stage_f, f_new], axis=1)
                self._stage_x = np.concatenate([self._stage_x, x_new], axis=1)
            else:  # nothing waiting (pushes of a multiple of 2 GROUP samples)
                self._stage_f, self._stage_x = f_new, x_new
        keep_from = max(0, (i1 * dcm) - self._x_start)
        self._x_hist = self._x_hist[:, keep_from:]
        self._x_start += keep_from
        n_group = self._stage_f.shape[1] - self._stage_f.shape[1] % kernels.GROUP
        out = {}
        if n_group == 0:
            return out
        # contiguous, so that the kernel has one signature (compiled once, by make setup)
        f_run = np.ascontiguousarray(self._stage_f[:, :n_group])
        x_run = np.ascontiguousarray(self._stage_x[:, :n_group])
        self._stage_f, self._stage_x = self._stage_f[:, n_group:], self._stage_x[:, n_group:]
        first_stage = self._stage_next
        self._stage_next += n_group
        delay = (DERIV_TAPS - 1) // 2
        flat = self._run_points(f_run, x_run)
        for k, (s, n_pts) in enumerate(zip(self.sensors, self.n_points, strict=True)):
            values = np.array(flat[:n_pts])  # (points, n)
            flat = flat[n_pts:]
            disp = values[:1]
            vel = self._deriv[k][0].push(disp)[0]  # for stage samples first_stage - delay ...
            acc = self._deriv[k][1].push(disp)[0]
            buf = np.concatenate([self._disp[k], values], axis=1)
            self._disp[k] = buf[:, buf.shape[1] - delay :]
            aligned = buf[:, : buf.shape[1] - delay]  # stage samples first_stage - delay ...
            start = first_stage - delay
            lo = max(0, self._out_next - start)
            rows = [aligned[0, lo:], vel[lo:], acc[lo:]]
            if s.shear_gauges_m is not None:
                rows += [aligned[1, lo:], aligned[2, lo:], aligned[1, lo:] - aligned[2, lo:]]
            names, units = zip(*s.channels, strict=True)
            out[s.name] = Chunk(start + lo, self.fs, names, units, np.array(rows))
        self._out_next = max(self._out_next, first_stage + n_group - delay)  # never back: small first pushes
        return out
