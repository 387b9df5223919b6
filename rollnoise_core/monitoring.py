"""A reference condition-monitoring algorithm fed by the streams (docs/defects.md §5).

Streaming and ROS-free: ``push(first_sample_index, data)`` takes the next samples of the
input stream (in order, any chunk sizes, starting at any index) and returns the detections
completed so far. All
decisions depend only on the samples, never on how they were chunked, so a replay of the
same samples in other chunks gives the same detections (tested).

* :class:`WheelFlatDetector` -- wheel-impact detection at a WILD site: the wheel-load channels
  of consecutive sleeper cribs (``trackside/<sensor>/wheel_load``, or their measured versions).
  A channel carries the wheel load while a wheel is between its gauges: a *passage* (load
  above ``presence_n``, dips shorter than ``hold_s`` bridged, pieces shorter than
  ``min_passage_s`` or with a median below ``presence_n`` dropped as rail transients). Each
  wheel's passages (the n-th passage of every crib) are scored together, once it has passed
  the last crib, against a robust baseline over the last ``history`` passages (its own
  included): the static load is the median of the passage medians, the typical peak the
  median of the passage peaks and its spread 1.4826 x their median absolute deviation (a
  median and a MAD ignore the few passages an impact disturbs). An impact is a passage whose
  peak exceeds the typical peak by ``threshold_sigma`` spreads and the static load by the
  factor ``min_ratio`` (the dynamic ratio). Severity: the peak force, the dynamic ratio and an
  equivalent flat length from the ballistic relation of :func:`equivalent_flat_length`.
* :class:`CorrugationDetector` -- corrugation from the axle-box acceleration of one wheelset:
  in fixed frames, the Welch PSD is compared with its own running median over frequency
  and with its own recent past (the robust baseline); a spectral line rising ``threshold_db``
  above both at f = v / lambda,
  lambda in the corrugation range, away from the sleeper-passing harmonics m v / d, is a
  detection. Wavelength v / f (f refined by a parabola through the log PSD); amplitude from the
  line's power through the frequency-domain model: |F| = M |a| and A = |F| / |F/r(f)| / |H(2 pi / lambda)|
  (force per roughness of freqdomain.py with the wheel's rigid mass, contact filter of
  contact.py).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.ndimage
import scipy.signal

from . import contact, freqdomain, validate
from .rests import RestSplitter

DETECTION_TYPES = ("wheel_flat", "corrugation", "voided_sleeper")
#: Impact impedance [N s/m] of the ballistic flat relation: peak dynamic force per landing
#: velocity, calibrated on the model (stiff-300 track, 600 kg wheel at 65 kN, 40 mm new flat at
#: 160 km/h: 0.124 MN s/m; docs/defects.md §5.1) [estimate].
IMPACT_IMPEDANCE_NSPM = 1.24e5


@dataclass(frozen=True)
class Detection:
    """One detection. ``type`` (DETECTION_TYPES); ``sample_index`` on the input stream and
    ``stamp_s`` = sample_index / fs [s]; ``wheelset``: the axle count at the site (wheel_flat:
    the n-th wheel to pass that crib, from 0) or the wheelset of the axle-box channel
    (corrugation); ``severity``: the equivalent flat length [m] or the corrugation amplitude
    [m]; ``confidence`` in (0, 1]: 1 - exp(-margin), margin = how far the statistic exceeds
    its threshold, relative to the threshold. Type-specific values (NaN where they do not
    apply): ``peak_force_n`` [N], ``dynamic_ratio`` (peak / static load), ``static_load_n`` [N],
    ``flat_length_m`` [m], ``channel`` (the crib), ``frequency_hz`` [Hz], ``wavelength_m`` [m],
    ``amplitude_m`` [m], ``prominence_db`` [dB], ``support`` (the voided sleeper's support
    index), ``deflection_m`` and ``reference_m`` (its sensor's deflection and the other
    sensors', voids.py) [m]; ``fs_hz``: the input stream's rate [Hz], so that
    sample_index / fs_hz = stamp_s on every stream (ground truth: the engine's rate)."""

    type: str
    sample_index: int
    stamp_s: float
    wheelset: int
    severity: float
    confidence: float
    peak_force_n: float = math.nan
    dynamic_ratio: float = math.nan
    static_load_n: float = math.nan
    flat_length_m: float = math.nan
    channel: int = -1
    frequency_hz: float = math.nan
    wavelength_m: float = math.nan
    amplitude_m: float = math.nan
    prominence_db: float = math.nan
    support: int = -1
    deflection_m: float = math.nan
    reference_m: float = math.nan
    fs_hz: float = math.nan

    def to_dict(self) -> dict:
        return {k: v.item() if isinstance(v, np.generic) else v for k, v in asdict(self).items()}


def equivalent_flat_length(excess_n: float, static_load_n: float, mass_kg: float, radius_m: float,
                           impedance_nspm: float = IMPACT_IMPEDANCE_NSPM) -> float:  # fmt: skip
    """Length [m] of the new flat whose impact adds ``excess_n`` [N] to the static load.

    Ballistic relation (derived, docs/defects.md §5.1): above about 25 km/h the wheel cannot
    follow the pivot trajectory of a flat (its downward acceleration v^2/R exceeds the
    acceleration a = P/M the static load gives the unsprung mass), falls freely from the flat's
    first edge and meets the rising second half with the relative speed v_land = L sqrt(a / R),
    independent of the train speed; the peak dynamic force is Z v_land with the impact
    impedance Z [estimate]. So L = excess / (Z sqrt(P / (M R)))."""
    return float(excess_n / (impedance_nspm * math.sqrt(static_load_n / (mass_kg * radius_m))))


class WheelFlatDetector:
    """Impacts in the wheel-load channels of a WILD site (module docstring).

    fs_hz: rate of the channels [Hz]; n_channels: cribs; presence_n: load above which a wheel
    is in a crib [N]; hold_s: a passage ends when the load stays below presence_n this long [s]
    (shorter dips, e.g. a loss of contact after an impact, belong to it); min_passage_s: shorter
    passages are rail transients; refractory_s: of one wheel's impacts closer than this only the
    strongest counts (the others are the rail ringing after it; one revolution must take
    longer: 2 pi R / v > refractory_s); threshold_sigma,
    min_ratio: the impact criterion; history: passages in the baseline; wheel_mass_kg,
    wheel_radius_m: the unsprung mass per wheel and the radius of the flat-length relation."""

    def __init__(
        self,
        fs_hz: float,
        n_channels: int,
        presence_n: float = 20e3,
        threshold_sigma: float = 6.0,
        min_ratio: float = 1.25,
        history: int = 64,
        hold_s: float = 0.003,
        min_passage_s: float = 0.003,
        refractory_s: float = 0.015,
        wheel_mass_kg: float = 600.0,
        wheel_radius_m: float = 0.46,
        impedance_nspm: float = IMPACT_IMPEDANCE_NSPM,
    ):
        self.fs = validate.in_range("fs_hz", fs_hz, 100.0, 409600.0, "Hz")
        self.n = validate.integer("n_channels", n_channels, 1, 1024)
        self.presence = validate.positive("presence_n", presence_n, "N")
        self.k = validate.positive("threshold_sigma", threshold_sigma)
        self.min_ratio = validate.in_range("min_ratio", min_ratio, 1.0, 100.0, lo_open=True)
        self.history = validate.integer("history", history, 1, 10000)
        self.mass = validate.positive("wheel_mass_kg", wheel_mass_kg, "kg")
        self.radius = validate.positive("wheel_radius_m", wheel_radius_m, "m")
        self.z = validate.positive("impedance_nspm", impedance_nspm, "N s/m")
        self.hold = max(1, int(round(validate.in_range("hold_s", hold_s, 0.0, 1.0, "s") * self.fs)))
        self.min_run = int(round(validate.in_range("min_passage_s", min_passage_s, 0.0, 1.0, "s") * self.fs))
        self.refractory = int(round(validate.in_range("refractory_s", refractory_s, 0.0, 1.0, "s") * self.fs))
        self._next = None
        self._runs = [[] for _ in range(self.n)]  # sample blocks of the passage in progress
        self._gap = [0] * self.n  # samples below presence_n at the end of the passage so far
        self._run_start = [-1] * self.n
        self._axles = [0] * self.n
        self._baseline: list[tuple[float, float]] = []  # (median, peak) of the last passages
        self._pending: dict[int, list] = {}  # axle -> its crib passages, until it has passed all

    def push(self, first_sample_index: int, data) -> list[Detection]:
        """Samples ``first_sample_index ...`` of every channel, shape (n_channels, n) [N]."""
        x = np.asarray(data, float)
        if x.ndim != 2 or x.shape[0] != self.n:
            raise ValueError(f"data shape = {x.shape}: must be ({self.n}, n)")
        if self._next is None:  # the stream may start anywhere
            self._next = int(first_sample_index)
        if first_sample_index != self._next:
            raise ValueError(f"first_sample_index = {first_sample_index}: expected {self._next}")
        n = x.shape[1]
        self._next += n
        done = []  # (decision index, channel, start index, samples) of the passages completed
        for c in range(self.n):
            present = x[c] > self.presence
            change = np.flatnonzero(np.diff(present.astype(np.int8))) + 1
            for s0, s1 in zip(np.concatenate([[0], change]), np.concatenate([change, [n]]), strict=True):
                i0 = first_sample_index + s0
                if present[s0]:
                    if self._run_start[c] < 0:
                        self._run_start[c] = i0
                        self._axles[c] += 1  # tentatively: _close takes it back for a transient
                    self._gap[c] = 0
                    self._append(c, x[c, s0:s1])
                elif self._run_start[c] >= 0:  # a dip (contact loss) or the end of the passage
                    if self._gap[c] + (s1 - s0) < self.hold:
                        self._gap[c] += s1 - s0
                        self._append(c, x[c, s0:s1])
                    else:
                        done.append(self._close(c, i0 + self.hold - self._gap[c], self._gap[c]))
        out = []
        for _, c, start, axle, run in sorted(done, key=lambda t: (t[0], t[1])):  # in sample order
            out += self._score(c, start, axle, run)
        out.sort(key=lambda d: (d.sample_index, d.channel))
        return out

    def _append(self, c: int, seg: np.ndarray) -> None:
        self._runs[c].append(seg)

    def _close(self, c: int, decided: int, trim: int):
        run = np.concatenate(self._runs[c]) if self._runs[c] else np.zeros(0)
        run = run[: run.size - trim]
        if run.size < self.min_run or np.median(run) < self.presence:  # a transient, no wheel
            self._axles[c] -= 1
            run = np.zeros(0)
        item = (decided, c, self._run_start[c], self._axles[c] - 1, run)
        self._runs[c], self._run_start[c], self._gap[c] = [], -1, 0
        return item

    def _score(self, c: int, start: int, axle: int, run: np.ndarray) -> list[Detection]:
        """File one crib passage; once the wheel has passed every crib, score its passages
        against the baseline of its own and the previous passages."""
        if run.size == 0:
            return []
        i = int(np.argmax(run))
        group = self._pending.setdefault(axle, [])
        group.append((c, int(start + i), float(run[i]), float(np.median(run))))
        if len(group) < self.n:
            return []
        del self._pending[axle]
        self._baseline = (self._baseline + [(g[3], g[2]) for g in group])[-self.history :]
        medians, peaks = np.array(self._baseline).T
        static = float(np.median(medians))
        typical = float(np.median(peaks))
        spread = max(1.4826 * float(np.median(np.abs(peaks - typical))), 1e-3 * static)
        need = max(typical - static + self.k * spread, (self.min_ratio - 1.0) * static)
        out = []
        hits = [g for g in group if g[2] - static > need]
        for ch, k, peak, _ in hits:
            excess = peak - static
            if any(abs(k2 - k) <= self.refractory and p2 > peak for _, k2, p2, _ in hits):
                continue  # the rail ringing after a stronger impact, seen in the next crib
            length = equivalent_flat_length(excess, static, self.mass, self.radius, self.z)
            out.append(
                Detection(
                    "wheel_flat",
                    k,
                    k / self.fs,
                    axle,
                    length,
                    1.0 - math.exp(-(excess - need) / need),
                    peak_force_n=peak,
                    dynamic_ratio=peak / static,
                    static_load_n=static,
                    flat_length_m=length,
                    channel=ch,
                    fs_hz=self.fs,
                )  # fmt: skip
            )
        return out


class CorrugationDetector:
    """Corrugation from one wheelset's axle-box acceleration (module docstring).

    fs_hz: rate of the channel [Hz]; speed_mps: train speed [m/s]; spacing_m: sleeper spacing
    [m] (the bins next to the sleeper-passing harmonics m v / d, m <= ``skip_orders``, are
    skipped); transfer: callable f [Hz] -> |F / r| [N/m] of the contact force per corrugation
    amplitude (contact filter included), or None (no amplitude estimate); wheel_mass_kg: the
    unsprung mass that turns force into axle-box acceleration; frame_m, segments: frames of
    ``frame_m`` of track [m] (so the wavenumber resolution does not depend on the speed), each
    ``segments`` Hann segments with 50 % overlap; wavelengths_m: the corrugation range
    searched; threshold_db: prominence over the baseline, the larger of the PSD's running median
    over ``median_bins`` bins and, per bin, the median of the last ``history`` frames without a
    detection, its largest value (a resonance or a sleeper-passing line is in the latter, a new
    line is not); no
    detection before ``min_history`` such frames; wheelset: reported in the detections."""

    def __init__(
        self,
        fs_hz: float,
        speed_mps: float,
        spacing_m: float,
        transfer=None,
        wheel_mass_kg: float = 600.0,
        frame_m: float = 8.0,
        segments: int = 3,
        wavelengths_m: tuple[float, float] = (0.03, 0.30),
        threshold_db: float = 10.0,
        median_bins: int = 21,
        history: int = 8,
        min_history: int = 3,
        skip_orders: int = 8,
        wheelset: int = 0,
    ):
        self.fs = validate.in_range("fs_hz", fs_hz, 100.0, 409600.0, "Hz")
        self.v = validate.in_range("speed_mps", speed_mps, 0.0, 150.0, "m/s", lo_open=True)
        self.d = validate.positive("spacing_m", spacing_m, "m")
        self.mass = validate.positive("wheel_mass_kg", wheel_mass_kg, "kg")
        frame_m = validate.in_range("frame_m", frame_m, 0.1, 1000.0, "m")
        self.segments = validate.integer("segments", segments, 1, 1000)
        lo, hi = (validate.positive("wavelengths_m", w, "m") for w in wavelengths_m)
        if not lo < hi:
            raise ValueError(f"wavelengths_m = ({lo:g}, {hi:g}): must be increasing")
        self.threshold = validate.in_range("threshold_db", threshold_db, 0.0, 60.0, "dB", lo_open=True)
        self.median_bins = validate.integer("median_bins", median_bins, 3, 100001)
        self.history = validate.integer("history", history, 1, 10000)
        self.min_history = validate.integer("min_history", min_history, 0, self.history)
        skip = validate.integer("skip_orders", skip_orders, 0, 1000)
        self.wheelset = validate.integer("wheelset", wheelset, 0)
        self.frame = int(round(frame_m / self.v * self.fs))
        self.nperseg = int(2 * self.frame // (self.segments + 1))
        if self.nperseg < 16:
            raise ValueError(
                f"frame_m = {frame_m:g}: too short for {self.segments} segments at {self.fs:g} Hz"
            )
        self.f = np.fft.rfftfreq(self.nperseg, 1.0 / self.fs)
        band = (self.f >= self.v / hi) & (self.f <= min(self.v / lo, 0.45 * self.fs))
        for m in range(1, skip + 1):
            band &= np.abs(self.f - m * self.v / self.d) > 1.01 * self.f[1]
        self.band = band
        self.gain = (
            None if transfer is None else np.abs(np.asarray(transfer(np.maximum(self.f, 1e-3)), float))
        )
        self._buf = np.zeros(0)
        self._buf_start = None
        self._active = False
        self._past: list[np.ndarray] = []  # PSDs of the last frames without a detection

    @classmethod
    def for_scenario(cls, scenario, fs_hz: float, wheelset: int = 0, **options) -> CorrugationDetector:
        """A detector whose amplitude estimate uses the scenario's FD model (extended: periodic
        track at midspan, rotating wheel; with the wheel's rigid mass) and contact filter."""
        sa = scenario.for_wheelset(wheelset)
        a = sa.patch.rolling_semi_axis_m
        v = sa.speed_mps

        def transfer(f):
            res = freqdomain.predict(sa, f, extended=True, rigid_mass=True)
            return np.abs(res.force_per_roughness) * contact.filter_amplitude(
                2 * np.pi * f / v, a, sa.contact_filter
            )

        return cls(fs_hz, v, sa.track.spacing_m, transfer, sa.wheel.mass_kg, wheelset=wheelset, **options)

    def push(self, first_sample_index: int, x) -> list[Detection]:
        """Samples ``first_sample_index ...`` of the axle-box acceleration [m/s^2]."""
        x = np.asarray(x, float).ravel()
        if self._buf_start is None:  # the stream may start anywhere (e.g. after a start-up ramp)
            self._buf_start = int(first_sample_index)
        if first_sample_index != self._buf_start + self._buf.size:
            raise ValueError(
                f"first_sample_index = {first_sample_index}: expected {self._buf_start + self._buf.size}"
            )
        buf = np.concatenate([self._buf, x])
        start = self._buf_start
        first_frame = -(-start // self.frame)
        out = []
        k = first_frame
        while (k + 1) * self.frame <= start + buf.size:
            lo = k * self.frame - start
            if lo >= 0:
                out += self._frame(k, buf[lo : lo + self.frame])
            k += 1
        keep = min(max(k * self.frame - start, 0), buf.size)  # samples before the next frame go
        self._buf = buf[keep:]
        self._buf_start = start + keep
        return out

    def _frame(self, k: int, seg: np.ndarray) -> list[Detection]:
        f, p = scipy.signal.welch(seg, self.fs, "hann", self.nperseg, self.nperseg // 2, detrend="constant")
        if len(self._past) < self.min_history:
            self._past.append(p)
            return []
        base = scipy.ndimage.median_filter(p, self.median_bins, mode="nearest")
        if self._past:
            base = np.maximum(base, np.max(np.array(self._past), axis=0))
        ratio = np.where(self.band, p / np.maximum(base, 1e-300), 0.0)
        i = int(np.argmax(ratio))
        prom = 10 * math.log10(ratio[i]) if ratio[i] > 0 else -math.inf
        if prom <= self.threshold:
            self._active = False
            self._past = (self._past + [p])[-self.history :]
            return []
        if self._active:
            return []
        self._active = True
        lp = np.log(p[i - 1 : i + 2])
        den = lp[0] - 2 * lp[1] + lp[2]
        peak = lp[1] >= max(lp[0], lp[2]) and den < 0
        shift = float(np.clip(0.5 * (lp[0] - lp[2]) / den, -0.5, 0.5)) if peak else 0.0
        freq = f[i] + shift * f[1]
        lam = self.v / freq
        line = np.sum(np.maximum(p[i - 2 : i + 3] - base[i - 2 : i + 3], 0.0)) * f[1]  # [(m/s^2)^2]
        amp = math.nan
        if self.gain is not None:
            force = math.sqrt(2 * line) * self.mass
            amp = force / float(np.interp(freq, f, self.gain))
        index = k * self.frame
        margin = (prom - self.threshold) / self.threshold
        return [
            Detection(
                "corrugation",
                index,
                index / self.fs,
                self.wheelset,
                amp,
                1.0 - math.exp(-margin),
                frequency_hz=freq,
                wavelength_m=lam,
                amplitude_m=amp,
                prominence_db=prom,
                fs_hz=self.fs,
            )  # fmt: skip
        ]


#: A WILD site whose channels drift apart by more than this much data (one channel stalled
#: or missing) is restarted from the newest samples [s], so the buffers stay bounded.
MAX_SKEW_S = 10.0


def monitored_channels(scenario) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The channels :class:`Monitor` reads in a scenario: the ``wheel_load`` channel of every
    trackside sensor with shear gauges, in track order (one WILD site), and the axle-box
    acceleration of every wheelset (the engine's channels)."""
    wild = sorted((x for x in scenario.sensors if x.shear_gauges_m is not None), key=lambda x: x.x_m)
    return (
        tuple(f"trackside/{x.name}/wheel_load" for x in wild),
        tuple(f"wheelset_{k}/axlebox_acceleration" for k in range(len(scenario.wheelsets))),
    )


def displacement_channels(scenario) -> tuple[str, ...]:
    """The rail displacement channels of the trackside sensors without shear gauges, in track
    order, when there are at least three of them (a voided-sleeper site, voids.py), else none."""
    site = sorted((x for x in scenario.sensors if x.shear_gauges_m is None), key=lambda x: x.x_m)
    return tuple(f"trackside/{x.name}/rail_displacement" for x in site) if len(site) >= 3 else ()


def channel_wheelset(scenario, name: str) -> int:
    """The wheelset of an axle-box channel: ``wheelset_<k>/axlebox_acceleration``, or a
    measurement (``measured/<m>``) of one (ValueError for anything else)."""
    if name.startswith("measured/"):
        src = {m.name: m.channel for m in scenario.measurements}.get(name.split("/", 1)[1])
        if src is None:
            raise ValueError(f"axle-box channel {name!r}: no such measurement in scenario {scenario.name!r}")
        name = src
    head, _, quantity = name.partition("/")
    if not head.startswith("wheelset_") or quantity != "axlebox_acceleration":
        raise ValueError(
            f"axle-box channel {name!r}: must be wheelset_<k>/axlebox_acceleration or a measurement of one"
        )
    k = int(head.removeprefix("wheelset_"))
    if not 0 <= k < len(scenario.wheelsets):
        raise ValueError(f"axle-box channel {name!r}: the scenario has {len(scenario.wheelsets)} wheelset(s)")
    return k


def stream_channel(name: str) -> tuple[str, str]:
    """Where a channel is in a simulator step: ``("", name)`` for the engine's
    ``wheelset_<k>/<quantity>``, else the ``Span.streams`` key and the channel in it
    (``trackside/<sensor>/<quantity>`` -> ``("trackside/<sensor>", quantity)``,
    ``measured/<m>`` -> ``("measured/<m>", m)``)."""
    if name.startswith("trackside/"):
        stream, _, channel = name.rpartition("/")
        return stream, channel
    if name.startswith("measured/"):
        return name, name.split("/", 1)[1]
    return "", name


class _Site:
    """The wheel-load channels of one WILD site, aligned by sample index for one
    :class:`WheelFlatDetector` (the channels may arrive in separate chunks, in any order)."""

    def __init__(self, names, make):
        self.names = tuple(names)
        self._make = make  # fs -> WheelFlatDetector
        self.fs = None
        self.gaps = 0
        self.restart()

    def restart(self):
        """A new detector from the next samples every channel has."""
        self.det = None
        self._buf = {n: None for n in self.names}  # name -> (first index, samples not yet pushed)
        self._end = {}  # name -> index after its last sample

    def push(self, name: str, first: int, fs: float, x: np.ndarray) -> list[Detection]:
        if fs != self.fs or (name in self._end and first != self._end[name]):
            if self.fs is not None:
                self.gaps += 1  # a gap or a new rate: a new detector from here
            self.fs = fs
            self.restart()
        self._end[name] = first + x.size
        old = self._buf[name]
        self._buf[name] = (first, x) if old is None else (old[0], np.concatenate([old[1], x]))
        held = [b for b in self._buf.values() if b is not None]
        lo = max(b[0] for b in held)
        hi = min(b[0] + b[1].size for b in held)
        if len(held) < len(self.names) or hi <= lo:
            keep = int(MAX_SKEW_S * fs)  # a channel stalled or missing: keep the newest samples
            self._buf = {n: None if b is None else (b[0] + max(0, b[1].size - keep), b[1][-keep:])
                         for n, b in self._buf.items()}  # fmt: skip
            return []
        rows = np.vstack([b[1][lo - b[0] : hi - b[0]] for b in self._buf.values()])
        self._buf = {n: (hi, b[1][hi - b[0] :]) for n, b in self._buf.items()}
        if self.det is None:
            self.det = self._make(fs)
        return self.det.push(lo, rows)


class Monitor:
    """The reference detectors over the named channels of a scenario, fed one channel's chunk
    at a time (:meth:`push_channel`: the detector node, where every channel is its own topic) or
    a simulator step at a time (:meth:`push`).

    scenario: the :class:`~rollnoise_core.scenario.Scenario` the channels come from (speed,
    sleeper spacing, wheels, and the FD transfer of the amplitude estimate); wild: the
    wheel-load channels [N, positive for a wheel pressing down] of one WILD site in track order,
    read by a :class:`WheelFlatDetector` (default: :func:`monitored_channels`); axleboxes: the
    axle-box acceleration channels [m/s^2, core sign: positive downward], each read by a
    :class:`CorrugationDetector` for its wheelset (:func:`channel_wheelset`); start_s: axle-box
    samples before this time [s] are skipped (the start-up ramp: the roughness grows during it,
    which a baseline learnt there would mistake for new lines); an axle-box channel at rest
    (:class:`~rollnoise_core.rests.RestSplitter`: a wheelset held in its static equilibrium
    outside the sensors' view) is not read, and after it its detector starts afresh,
    ``start_s`` after the first moving sample (the wheelset's own ramp). Every channel keeps its own rate
    and sample index (``first_sample_index`` on the channel's own scale). A gap in a channel's
    indices, or a new rate, restarts its detector from there (counted in :attr:`gaps`).
    :meth:`set_scenario` changes the scenario from a given time: each axle-box detector is
    rebuilt at its first chunk from then (the line frequencies depend on the speed), the WILD
    detector only if the wheel changed, the voided-sleeper detector if the speed did.
    displacements: the rail displacement channels [m, positive down] of consecutive trackside
    sensors (at least three, track order; default :func:`displacement_channels`), read by a
    :class:`~rollnoise_core.voids.VoidedSleeperDetector`."""

    def __init__(self, scenario, wild=None, axleboxes=None, start_s: float = 0.0, displacements=None):
        default_wild, default_axle = monitored_channels(scenario)
        wild = default_wild if wild is None else tuple(wild)
        axleboxes = default_axle if axleboxes is None else tuple(axleboxes)
        disp = displacement_channels(scenario) if displacements is None else tuple(displacements)
        names = wild + axleboxes + disp
        if len(set(names)) < len(names):
            raise ValueError(f"monitored channels: each channel may be named once ({sorted(names)})")
        self.start_s = validate.nonnegative("start_s", start_s, "s")
        self._scenarios = [(0.0, scenario)]  # (valid from [s], scenario)
        self.wild = wild
        self._site = _Site(wild, self._make_flat) if wild else None
        self._wheel = self._wheel_of(scenario)
        self._axle = {n: channel_wheelset(scenario, n) for n in axleboxes}
        self._corr = {}  # name -> (detector, its scenario, fs)
        self._axle_gaps = 0
        self._axle_end = {}
        self._rests = {}  # name -> its RestSplitter
        self.displacements = disp
        self._voids = _Site(disp, self._make_voids) if disp else None
        self._speed = scenario.speed_mps

    @classmethod
    def for_simulator(cls, sim) -> Monitor:
        """Every detector a simulator's streams allow, skipping its start-up ramp."""
        return cls(sim.scenario, start_s=sim.ramp_n / sim.fs)

    @property
    def axleboxes(self) -> tuple[str, ...]:
        return tuple(self._axle)

    @property
    def gaps(self) -> int:
        """Detector restarts after a gap in a channel's sample indices (or a new rate)."""
        return self._axle_gaps + sum(s.gaps for s in (self._site, self._voids) if s is not None)

    def set_scenario(self, scenario, valid_from_s: float) -> None:
        """``scenario`` holds for the samples at and after ``valid_from_s`` [s] (in order)."""
        if valid_from_s < self._scenarios[-1][0]:
            raise ValueError(f"valid_from_s = {valid_from_s:g}: before the last change")
        self._scenarios.append((float(valid_from_s), scenario))
        wheel = self._wheel_of(scenario)
        if wheel != self._wheel and self._site is not None:
            self._wheel = wheel
            self._site.restart()
        if scenario.speed_mps != self._speed and self._voids is not None:
            self._speed = scenario.speed_mps  # the peaks' spacing in samples: a new detector
            self._voids.restart()

    @staticmethod
    def _wheel_of(scenario):
        w = scenario.wheelsets[0]
        return (w.wheel.mass_kg, w.wheel.radius_m)

    def _scenario_at(self, t_s: float):
        return next(s for t, s in reversed(self._scenarios) if t <= t_s)

    def _make_flat(self, fs: float) -> WheelFlatDetector:
        mass, radius = self._wheel
        return WheelFlatDetector(fs, len(self.wild), wheel_mass_kg=mass, wheel_radius_m=radius)

    def voided_sleeper_ratios(self):
        """The voided-sleeper detector's deflection ratios so far (voids.VoidedSleeperDetector.
        ratios; empty without one or before its first samples)."""
        det = None if self._voids is None else self._voids.det
        return np.zeros(0) if det is None else det.ratios()

    def _make_voids(self, fs: float):
        from .voids import VoidedSleeperDetector  # it builds on this module's Detection

        s = self._scenarios[-1][1]
        at = {f"trackside/{x.name}/rail_displacement": x.x_m for x in s.sensors}
        at |= {f"measured/{m.name}": at.get(m.channel, math.nan) for m in s.measurements}
        positions = [at.get(n, math.nan) for n in self.displacements]
        return VoidedSleeperDetector(fs, positions, s.track.spacing_m, self._speed)

    def push_channel(self, name: str, first_sample_index: int, fs_hz: float, data) -> list[Detection]:
        """The next samples ``first_sample_index ...`` of channel ``name`` at ``fs_hz`` [Hz]
        (its own scale), in the core's units and signs; the detections completed."""
        x = np.asarray(data, float).ravel()
        first = int(first_sample_index)
        for site in (self._site, self._voids):
            if site is not None and name in site.names:
                return site.push(name, first, float(fs_hz), x)
        if name not in self._axle:
            raise ValueError(
                f"channel {name!r}: not monitored (monitored: "
                f"{', '.join(self.wild + self.axleboxes + self.displacements)})"
            )
        skip = max(0, math.ceil(round(self.start_s * fs_hz, 6)) - first)
        if skip >= x.size:
            return []
        found = []
        rest = self._rests.get(name)
        if rest is None:
            rest = self._rests[name] = RestSplitter(self.start_s)
        for seg_first, seg, rests in rest.split(first + skip, fs_hz, x[skip:]):
            found += self._read_axle(name, seg_first, fs_hz, seg, rests)
        return found

    def _read_axle(self, name: str, first: int, fs_hz: float, x: np.ndarray, rests: bool) -> list[Detection]:
        """Moving samples ``x`` (from ``first``) of one axle-box channel into its detector;
        ``rests``: the channel comes to rest after them (its detector's run ends)."""
        if x.size == 0:
            if rests:
                self._corr.pop(name, None)
            return []
        scenario = self._scenario_at(first / fs_hz)
        held = self._corr.get(name)
        if held is not None and (self._axle_end[name] != first or held[2] != fs_hz):
            self._axle_gaps += 1
            held = None
        if held is None or held[1] is not scenario:
            det = CorrugationDetector.for_scenario(scenario, fs_hz, self._axle[name])
            held = self._corr[name] = (det, scenario, fs_hz)
        self._axle_end[name] = first + x.size
        found = held[0].push(first, x)
        if rests:
            del self._corr[name]
        return found

    def push(self, chunk, streams: dict) -> list[Detection]:
        """One simulator step: the engine chunk (``Simulator.step``) and the streams
        (``Span.streams``)."""
        out = []
        for name in self.axleboxes + self.wild + self.displacements:
            stream, channel = stream_channel(name)
            src = streams.get(stream) if stream else chunk
            if src is not None:
                out += self.push_channel(name, src.first_sample_index, src.fs_hz, src[channel])
        return out
