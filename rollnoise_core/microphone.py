"""Virtual microphone: the sound pressure over time beside the track while the train passes
(time-domain auralisation; docs/radiation.md §7).

A streaming block: :meth:`MicrophoneStage.push` takes the simulator's chunks (one per rail,
:class:`rollnoise_core.span.Span` chunks; :mod:`rollnoise_core.runs` composes the simulators
and feeds them) and returns the pressure [Pa] at the
microphone that those samples complete, as a :class:`~rollnoise_core.chunk.Chunk` stamped
with its first sample index at the stage rate. All state (decimator, the rail's ring of
future pressures, the wheels' emission histories) is inside; the output does not depend on
how the input is chunked beyond the rounding of sums.

Position: ``x_m`` along the track (the simulator's track frame), ``distance_m`` from the track
centre line (horizontal), ``height_m`` above the rail head. The simulated rail is the *near*
rail, at ``distance_m - g/2`` (``g`` the distance between the rails' centre lines); a second
simulator with its own roughness (another seed) can drive the *far* rail at ``distance_m +
g/2``, as the band calculation assumes (same power, incoherent: :mod:`rollnoise_core.passby`).

Sources (e^{+i w t}; air rho, c of :class:`rollnoise_core.radiation.Radiators`):

* **Wheels**: one point source per wheelset at axle height above its rail, moving with the
  train. Its source signal is the wheel's radial velocity at the contact filtered by
  ``|S(f)|^2 = (rho c)^2 G_w(f) / (4 pi)``, ``G_w = sum_c W_c / (rho c <v_c^2>) s_c`` the wheel's
  power per mean-square contact velocity of :mod:`rollnoise_core.soundpower` (families ``c``,
  their shares ``s_c`` per band), so that a stationary source at distance ``R`` gives
  ``p^2 = rho c W / (4 pi R^2)``. Received: ``p(t) = s(t_e) / R(t_e)`` at the emission time
  ``t_e`` solving ``t - t_e = R(x(t_e)) / c`` (retarded time), which carries the Doppler
  shift ``f / (1 - M cos theta)``; windowed-sinc interpolation of the emission samples. The
  convective amplification of a moving source is left out (low-Mach approximation): for a
  symmetric passage this keeps the exposure equal to that of the band calculation; for a
  moving monopole it would add ``10 lg(1/sqrt(1 - M^2))`` = 0.24 dB at 400 km/h.
* **Rail**: a coherent line source along the rail's centroid. A rail element ``dx`` whose
  vertical velocity is ``v`` is a monopole of volume velocity ``q' dx`` with
  ``|q'| = |v| sqrt(4 c G_r / w)``, ``G_r = sigma_r P kappa`` (:class:`RailRadiation`): a long
  line vibrating in phase then radiates ``W' = rho w |q'|^2 / 4 = rho c sigma_r P kappa <v^2>``
  per metre, the 2-D power of the band calculation (the 3-D field of a continuous line of
  monopoles is the 2-D field, ``p = (rho w q' / 4) H_0^(2)(k r)``; Morse & Ingard, *Theoretical
  Acoustics*, 1968).
  The rail velocity along x is that of the periodic track, the fixed-point response of
  :mod:`rollnoise_core.trackside` (``track.transfer_field``): everything from a force at
  ``x_s`` to the pressure is linear and time invariant, so the pressure per unit force,
  ``H(x_s, t) = sum_x A(x) * i w Y(x, x_s) dx`` with ``A(x) = i rho sqrt(c w G_r) e^{-ikR} /
  (2 pi R)`` (delay ``R/c``, spreading ``1/R``), is one table of source positions by lags,
  built in the frequency domain (rail points every ``d / points_per_bay``, source rows every
  ``d / phases``) and scattered from the wheels' forces exactly as a trackside sensor is
  (:func:`rollnoise_core.tablekernels.scatter_sensor`). The moving load's Doppler effect is in the
  rows' dependence on ``x_s``.
* **Sleepers** (optional, default on): the half sleeper under each rail seat, velocity
  ``T_s v_r(x_n)`` (:func:`rollnoise_core.soundpower.sleeper_transmissibility`), as a point
  monopole of power ``rho c sigma_s S_s <v_s^2>`` at sleeper-top height, in the same table.
* **Propagation** as in :mod:`rollnoise_core.passby`: ``reflecting`` ground adds the image
  in energy (pressure times sqrt 2, no interference), ``free-field``; directivity
  ``monopole`` or the normalised horizontal ``dipole``.

Limits: far field of every element (``kR >> 1`` and ``R`` beyond the rail's section); the
rail radiates within ``window_m`` of the microphone and wheels excite the rail table within
it (both tapered over the last ``taper_m``, so that a wheel enters without a click); the
source rows are blended linearly, which attenuates the part of the rail field whose arrival
time changes along x by ``(1/3)(1 - cos(k dx_s cos theta))`` (``dx_s = d / phases``: 0.44 dB
at 5 kHz for grazing paths, less for the rest); rail points closer than ``2 pi / (k + k_b)``
are needed against spatial aliasing (default ``d / 16`` = 3.4 cm; 4.5 cm suffices to 5.6 kHz); the output
rate is the stage rate (the engine's rate, halved when ``f_max <= 0.2 fs``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cache, soundpower, spectra, validate
from ._moved import moved
from .chunk import Chunk
from .kernels import GROUP
from .mictable import MicTableSpec, mic_table
from .passby import DIPOLE_MEAN, GROUNDS, Geometry
from .radiation import Radiators
from .scenario import Scenario
from .trackside import DECIM_TAPS, _Fir, _Point

DIRECTIVITIES = ("monopole", "dipole")
RAIL_HALF_WIDTH_M = 0.075  # UIC60 foot, half width [m]
RAIL_HEIGHT_M = 0.172  # UIC60 height [m]
FS_RANGE_HZ = (4000.0, 102400.0)
WAV_RATES_HZ = (44100, 48000)
WHEEL_FILTER_S = 0.08  # length of the wheel radiation filter [s] (resolves the 1/3 octaves above ~100 Hz)
INTERP_HALF = 16  # windowed-sinc taps on each side for the retarded-time interpolation
CHANNELS = (("pressure", "Pa"), ("pressure_rail", "Pa"), ("pressure_wheel", "Pa"))

#: moved in 0.2 (old paths warn for one release): the runs that build simulators, the table
__getattr__ = moved(
    __name__,
    {"MicrophoneStream": "runs", "Recording": "runs", "record_passby": "runs"}
    | {n: "mictable" for n in ("rows_spectrum", "build_mic_table")},
)


@dataclass(frozen=True)
class MicrophonePosition:
    """Where the microphone is: x_m along the track [m] (simulator frame), distance_m from
    the track centre line [m] (>= 0, horizontal), height_m above the rail head [m]."""

    x_m: float
    distance_m: float = 7.5
    height_m: float = 1.2

    def __post_init__(self):
        validate.in_range("microphone x_m", self.x_m, -1e7, 1e7, "m")
        validate.in_range(
            "microphone distance_m", self.distance_m, 0.0, 300.0, "m from the track centre line"
        )
        validate.in_range("microphone height_m", self.height_m, -0.5, 50.0, "m above the rail head")

    def check_outside(self, geometry: Geometry, wheel_radius_m: float):
        """One-line ValueError if the microphone is inside a rail's section or a wheel."""
        half = 0.5 * geometry.rail_spacing_m
        for side, y in (("near", half), ("far", -half)):
            dy = abs(self.distance_m - y)
            if dy <= RAIL_HALF_WIDTH_M and -RAIL_HEIGHT_M <= self.height_m <= 0.0:
                raise ValueError(
                    f"microphone distance_m, height_m = {self.distance_m:g}, {self.height_m:g}: inside the "
                    f"{side} rail (|distance_m - {half:g}| <= {RAIL_HALF_WIDTH_M:g} m and height_m in "
                    f"[{-RAIL_HEIGHT_M:g}, 0] m); must be outside it"
                )
            if np.hypot(dy, self.height_m - wheel_radius_m) <= wheel_radius_m and dy <= 0.07:
                raise ValueError(
                    f"microphone distance_m, height_m = {self.distance_m:g}, {self.height_m:g}: inside the "
                    f"{side} wheels (radius {wheel_radius_m:g} m above the rail at {half:g} m); "
                    "must be outside them"
                )


def wheel_power_factor(scenario: Scenario, freqs_hz, rad: Radiators) -> np.ndarray:
    """``G_w(f) = W_w / (rho c <v_w^2>)`` [m^2] of one wheel per unit mean-square radial
    velocity at the contact: the families' power factors times their shares of the model
    (:func:`rollnoise_core.soundpower.model_wheel_share`; piecewise constant per band, the
    first and last band's share beyond the band range)."""
    f = np.asarray(freqs_hz, float)
    centres = spectra.third_octave_centres(50.0, 10000.0)
    fams, share = soundpower.model_wheel_share(scenario, centres, rigid_mass=True)
    lo, _ = spectra.band_edges(centres)
    band = np.clip(np.searchsorted(lo, f, side="right") - 1, 0, centres.size - 1)
    fp = np.maximum(f, 1e-3)
    radius = scenario.wheel.radius_m
    out = np.zeros(f.shape)
    for fam, s in zip(fams, share, strict=True):
        out += rad.wheel.power_factor(fp, radius, fam.nodal_diameters, rad.sound_speed_mps) * s[band]
    return out


def wheel_filter(scenario: Scenario, fs_hz: float, rad: Radiators, ground: str):
    """Linear-phase FIR [Pa m per m/s] whose magnitude is ``rho c sqrt(G_w / (4 pi))`` (times
    sqrt 2 over reflecting ground), by frequency sampling and a Kaiser window; WHEEL_FILTER_S
    long (``taps`` odd), delay ``(taps - 1) / 2`` samples."""
    taps = 2 * int(round(0.5 * WHEEL_FILTER_S * fs_hz)) + 1
    n = 8 * taps
    f = np.arange(n // 2 + 1) * fs_hz / n
    mag = rad.rho_c * np.sqrt(wheel_power_factor(scenario, f, rad) / (4.0 * np.pi))
    if ground == "reflecting":
        mag = mag * np.sqrt(2.0)
    half = (taps - 1) // 2
    h = np.fft.irfft(mag * np.exp(-2j * np.pi * f * half / fs_hz), n)[:taps]
    return h * np.kaiser(taps, 8.0)


class _MovingSources:
    """The wheels of one rail as moving point sources: emission samples (source signal and
    position at the stage rate) in, received pressure out (retarded time, 1/R, directivity)."""

    def __init__(self, fs, r_perp, x_mic, c, directivity):
        self.fs, self.r_perp, self.x_mic, self.c = fs, r_perp, x_mic, c
        self.directivity = directivity
        self.s = self.x = None
        self.start = 0  # emission index of s[:, 0] and x[:, 0]

    def push(self, index: int, s: np.ndarray, x: np.ndarray):
        """Emission samples ``index, index + 1, ...``: source signals s and positions x (n_w, n)."""
        if self.s is None:  # silent before the first sample, standing at the first position
            self.s = np.zeros((s.shape[0], 2 * INTERP_HALF))
            self.x = np.repeat(x[:, :1], 2 * INTERP_HALF, axis=1)
            self.start = index - 2 * INTERP_HALF
        self.s = np.concatenate([self.s, s], axis=1)
        self.x = np.concatenate([self.x, x], axis=1)

    def _arrival(self) -> np.ndarray:
        m = self.start + np.arange(self.x.shape[1])
        return m / self.fs + np.hypot(self.x - self.x_mic, self.r_perp) / self.c

    def ready(self) -> int:
        """Received samples before this index can be computed."""
        if self.s is None:
            return 0
        return int(np.floor(self._arrival()[:, -INTERP_HALF - 1].min() * self.fs))

    def receive(self, n0: int, n1: int) -> np.ndarray:
        """Summed pressure of the sources at received samples n0 .. n1-1 [Pa]; afterwards the
        emission samples no later output needs are dropped."""
        t = np.arange(n0, n1) / self.fs
        arr = self._arrival()
        m_axis = self.start + np.arange(arr.shape[1])
        taps = np.arange(-INTERP_HALF + 1, INTERP_HALF + 1)
        out = np.zeros(n1 - n0)
        keep = self.start + arr.shape[1]
        for k in range(arr.shape[0]):
            m = np.interp(t, arr[k], m_axis)  # fractional emission index of each received sample
            base = np.floor(m).astype(np.int64)
            arg = (m - base)[:, None] - taps[None, :]
            wts = np.sinc(arg) * spectra.kaiser_window(arg / INTERP_HALF)
            idx = np.clip(base[:, None] + taps[None, :] - self.start, 0, arr.shape[1] - 1)
            s = np.sum(wts * self.s[k, idx], axis=1)
            r = np.hypot(np.interp(m, m_axis, self.x[k]) - self.x_mic, self.r_perp)
            g = 1.0 / r
            if self.directivity == "dipole":
                g = g * np.sqrt((0.01 + 0.99 * (self.r_perp / r) ** 2) / DIPOLE_MEAN)
            out += s * g
            if base.size:
                keep = min(keep, int(base[-1]) - 2 * INTERP_HALF)
        drop = max(0, keep - self.start)
        self.s, self.x = self.s[:, drop:], self.x[:, drop:]
        self.start += drop
        return out


class _StageInput:
    """Engine samples (forces and wheel velocities, positions) -> stage samples: low-passed
    and decimated as the trackside stage does (trackside.py)."""

    def __init__(self, decimation: int, start: np.ndarray):
        import scipy.signal  # here, not at import: 2.5 s that a node without a microphone never needs

        self.dcm = decimation
        self.fir = _Fir(scipy.signal.firwin(DECIM_TAPS, 0.9 / decimation), start) if decimation > 1 else None
        self.next_engine = 0
        self.next_stage = 0
        self.x_hist = None
        self.x_start = 0

    def push(self, index: int, rows: np.ndarray, pos: np.ndarray):
        """Returns (first stage index, rows, positions) of the stage samples completed."""
        if index != self.next_engine:
            raise ValueError(
                f"chunk first_sample_index = {index}: the microphone expected {self.next_engine}"
            )
        self.next_engine += rows.shape[1]
        filt, first = (self.fir.push(rows), index - self.fir.delay) if self.fir else (rows, index)
        self.x_hist = pos if self.x_hist is None else np.concatenate([self.x_hist, pos], axis=1)
        i0 = max(self.next_stage, -(-first // self.dcm))
        i1 = (first + filt.shape[1] - 1) // self.dcm + 1
        if i1 <= i0:
            return i0, rows[:, :0], pos[:, :0]
        sel = np.arange(i0, i1) * self.dcm
        out = filt[:, sel - first], self.x_hist[:, sel - self.x_start]
        drop = max(0, i1 * self.dcm - self.x_start)
        self.x_hist = self.x_hist[:, drop:]
        self.x_start += drop
        self.next_stage = i1
        return (i0, *out)


class _Rail:
    """One rail, its wheels and sleepers at the microphone."""

    def __init__(self, stage: MicrophoneStage, lateral_m: float, p0: np.ndarray, progress):
        st = stage
        self.n_w = p0.size
        spec = MicTableSpec(
            offset_m=st.x_mic - st.x0,
            n_bays=st.n_bays,
            lateral_m=lateral_m,
            dz_rail_m=st.position.height_m - st.geometry.rail_height_m,
            dz_sleeper_m=st.position.height_m - st.geometry.sleeper_height_m,
            fs_hz=st.fs,
            n_lags=st.n_lags,
            n_fft=2 * int(np.ceil(0.625 * st.n_lags)),  # 1.25 n_lags: the response has died out
            window_m=st.window_m,
            taper_m=st.taper_m,
            phases=st.phases,
            points_per_bay=st.points_per_bay,
            ground=st.ground,
            directivity=st.directivity,
            sleepers=st.sleepers,
        )
        arrays, info = mic_table(st.track, spec, st.radiators, progress, st.use_cache)
        st.builds.append(info)
        self.tail = float(arrays["tail"])
        self.point = _Point(arrays["rows"], st.x0, st.track.spacing_m / st.phases)
        self.input = _StageInput(st.decimation, np.concatenate([p0, np.zeros(self.n_w)]))
        self.f_buf = np.zeros((self.n_w, 0))
        self.x_buf = np.zeros((self.n_w, 0))
        self.buf_start = 0
        self.rail_out = np.zeros(0)  # rail pressure from stage index rail_start on
        self.rail_start = 0
        self.wheel_fir = _Fir(st.wheel_h, np.zeros(self.n_w))
        self.x_delay = None  # positions of the samples inside the wheel filter
        r_perp = np.hypot(lateral_m, st.position.height_m - st.wheel_radius_m)
        self.sources = _MovingSources(st.fs, r_perp, st.x_mic, st.radiators.sound_speed_mps, st.directivity)

    def push(self, chunk: Chunk):
        rows = [f"wheelset_{k}/{q}" for q in ("contact_force", "wheel_velocity") for k in range(self.n_w)]
        data = np.array([chunk[r] for r in rows])
        pos = np.array([chunk[f"wheelset_{k}/contact_position"] for k in range(self.n_w)])
        i0, rows_s, pos_s = self.input.push(chunk.first_sample_index, data, pos)
        if rows_s.shape[1] == 0:
            return
        # rail: the scatter runs in whole groups
        self.f_buf = np.concatenate([self.f_buf, rows_s[: self.n_w]], axis=1)
        self.x_buf = np.concatenate([self.x_buf, pos_s], axis=1)
        n = self.f_buf.shape[1] - self.f_buf.shape[1] % GROUP
        if n:
            p = self.point.run(self.f_buf[:, :n], self.x_buf[:, :n])
            self.rail_out = np.concatenate([self.rail_out, p])
            self.f_buf, self.x_buf = self.f_buf[:, n:], self.x_buf[:, n:]
        # wheels: the filtered source signals, with the positions of their samples
        s = self.wheel_fir.push(rows_s[self.n_w :])
        delay = self.wheel_fir.delay
        if self.x_delay is None:
            self.x_delay = np.repeat(pos_s[:, :1], delay, axis=1)
        xs = np.concatenate([self.x_delay, pos_s], axis=1)
        self.x_delay = xs[:, xs.shape[1] - delay :]
        self.sources.push(i0 - delay, s, xs[:, : s.shape[1]])

    def ready(self) -> int:
        return min(self.rail_start + self.rail_out.size, self.sources.ready())

    def take(self, n0: int, n1: int):
        rail = self.rail_out[n0 - self.rail_start : n1 - self.rail_start]
        self.rail_out = self.rail_out[n1 - self.rail_start :]
        self.rail_start = n1
        return rail, self.sources.receive(n0, n1)


class MicrophoneStage:
    """The virtual microphone (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The simulated scenario (track, train, wheel); every rail's simulator runs it.
    position : MicrophonePosition
        Where the microphone is.
    fs_hz : float
        The simulators' sample rate [Hz], in FS_RANGE_HZ; the stage runs at fs_hz or fs_hz / 2
        (when ``f_max_hz <= 0.2 fs_hz``), :attr:`fs`.
    rails : {1, 2}
        How many simulated rails drive the microphone: the near rail, and the far rail (a second
        simulator with its own roughness seed).
    window_m, taper_m : float
        Length of track on each side of the microphone whose rail radiates and in which the
        wheels excite it [m], and the taper at its ends [m] (default 5 m, at most window_m / 4).
    phases, points_per_bay : int
        Source rows and rail points per sleeper bay of the rail table.
    ground, directivity, sleepers, radiators, geometry
        Propagation and radiation as in :mod:`rollnoise_core.passby`.
    ir_length_s : float
        How long the rail keeps ringing after a force, beyond the propagation delay [s].
    """

    def __init__(
        self,
        scenario: Scenario,
        position: MicrophonePosition,
        fs_hz: float = 25600.0,
        rails: int = 2,
        f_max_hz: float = 5000.0,
        window_m: float = 40.0,
        taper_m: float | None = None,
        phases: int = 64,
        points_per_bay: int = 16,
        ground: str = "reflecting",
        directivity: str = "monopole",
        sleepers: bool = True,
        radiators: Radiators | None = None,
        geometry: Geometry | None = None,
        ir_length_s: float = 0.06,
        progress=None,
        use_cache: bool = True,
    ):
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario = {type(scenario).__name__}: must be a rollnoise_core.Scenario")
        if not isinstance(position, MicrophonePosition):
            raise ValueError(f"position = {type(position).__name__}: must be a MicrophonePosition")
        fs = validate.in_range("fs_hz", fs_hz, *FS_RANGE_HZ, "Hz")
        f_max = validate.in_range("f_max_hz", f_max_hz, 100.0, 0.4 * fs, "Hz (at most 0.4 fs_hz)")
        self.rails = validate.integer("rails", rails, 1, 2)
        self.window_m = validate.in_range("window_m", window_m, 5.0, 200.0, "m")
        taper_m = min(5.0, 0.25 * self.window_m) if taper_m is None else taper_m
        self.taper_m = validate.in_range(
            "taper_m", taper_m, 0.5, 0.5 * self.window_m, "m (at most window_m / 2)"
        )
        self.phases = validate.integer("phases", phases, 4, 256)
        self.points_per_bay = validate.integer("points_per_bay", points_per_bay, 2, 64)
        if self.phases % self.points_per_bay:
            raise ValueError(
                f"phases = {self.phases}: must be a multiple of points_per_bay = {self.points_per_bay}"
            )
        self.ground = validate.choice("ground", ground, GROUNDS)
        self.directivity = validate.choice("directivity", directivity, DIRECTIVITIES)
        if not isinstance(sleepers, bool):
            raise ValueError(f"sleepers = {sleepers!r}: must be True or False")
        self.sleepers = sleepers
        self.radiators = radiators or Radiators()
        self.geometry = geometry or Geometry()
        self.scenario = scenario
        self.position = position
        self.wheel_radius_m = scenario.wheelsets[0].wheel.radius_m
        position.check_outside(self.geometry, self.wheel_radius_m)
        self.use_cache = use_cache
        self.decimation = 2 if f_max <= 0.2 * fs else 1
        self.fs = fs / self.decimation
        self.engine_fs = fs
        self.track = scenario.track
        d = self.track.spacing_m
        self.x_mic = position.x_m
        self.x0 = np.floor((self.x_mic - self.window_m) / d) * d
        self.n_bays = int(np.ceil((self.x_mic + self.window_m - self.x0) / d)) + 1
        half = 0.5 * self.geometry.rail_spacing_m
        laterals = [abs(position.distance_m - half), position.distance_m + half][: self.rails]
        c = self.radiators.sound_speed_mps
        ir = validate.in_range("ir_length_s", ir_length_s, 0.01, 2.0, "s")
        r_max = np.hypot(self.window_m + d, max(laterals) + position.height_m + 1.0)
        self.n_lags = int(np.ceil((r_max / c + ir) * self.fs))
        self.wheel_h = wheel_filter(scenario, self.fs, self.radiators, self.ground)
        self.builds: list[cache.CacheInfo] = []
        p0 = np.array([w.preload_n for w in scenario.wheelsets])
        self._rails = [_Rail(self, lat, p0, progress) for lat in laterals]
        self._next = 0
        self.names = tuple(n for n, _ in CHANNELS)
        self.units = tuple(u for _, u in CHANNELS)

    @property
    def tail(self) -> float:
        """Largest share of a rail table's energy beyond its last lag (truncation)."""
        return max(r.tail for r in self._rails)

    def push(self, chunks) -> Chunk:
        """Feed one simulator chunk per rail (same first sample index, consecutive calls);
        returns the pressure samples completed: channels pressure, pressure_rail,
        pressure_wheel [Pa] at :attr:`fs`, stamped on the stage rate (sample i at i / fs)."""
        chunks = list(chunks) if not isinstance(chunks, Chunk) else [chunks]
        if len(chunks) != self.rails:
            raise ValueError(f"chunks: {len(chunks)} given, the microphone has rails = {self.rails}")
        for ch in chunks:
            if ch.fs_hz != self.engine_fs:
                raise ValueError(
                    f"chunk fs_hz = {ch.fs_hz:g}: the microphone was built for {self.engine_fs:g} Hz"
                )
        if len({ch.first_sample_index for ch in chunks}) != 1:
            raise ValueError("chunks: the rails' chunks must start at the same sample index")
        for rail, ch in zip(self._rails, chunks, strict=True):
            rail.push(ch)
        n1 = min(r.ready() for r in self._rails)
        n0 = self._next
        if n1 <= n0:
            return Chunk(n0, self.fs, self.names, self.units, np.zeros((3, 0)))
        rail = np.zeros(n1 - n0)
        wheel = np.zeros(n1 - n0)
        for r in self._rails:
            a, b = r.take(n0, n1)
            rail += a
            wheel += b
        self._next = n1
        return Chunk(n0, self.fs, self.names, self.units, np.array([rail + wheel, rail, wheel]))


def start_position(scenario: Scenario, position: MicrophonePosition, window_m: float, ramp_s: float) -> float:
    """Where the leading wheelset starts [m] so that its start-up ramp (``ramp_s``) ends before
    it enters the microphone's rail window (``window_m`` on each side)."""
    return position.x_m - window_m - scenario.speed_mps * ramp_s - 1.0


def band_levels(pressure_pa, fs_hz: float, centres_hz, window_s=None, first_index: int = 0):
    """A-weighted band levels [dB(A)] of a pressure signal [Pa] at ``fs_hz``: 1/3-octave
    Butterworth band-pass filters (order 3, zero phase; IEC 61260-type bands), mean square
    over ``window_s`` = (start, end) [s] (``L_pAeq,T`` per band) or, without a window, the
    exposure over the whole signal re 1 s (``L_AE`` per band); A-weighting at the exact band
    centres as in :mod:`rollnoise_core.passby`. Returns (band levels, overall level)."""
    from .passby import P_REF_PA, a_weighting_db

    p = np.asarray(pressure_pa, float)
    c = validate.frequencies("centres_hz", centres_hz)
    lo, hi = spectra.band_edges(c)
    if hi[-1] >= 0.5 * fs_hz:
        raise ValueError(
            f"centres_hz: the top band reaches {hi[-1]:.0f} Hz, above fs_hz / 2 = {0.5 * fs_hz:g} Hz"
        )
    t = (first_index + np.arange(p.size)) / fs_hz
    sel = slice(None) if window_s is None else (t >= window_s[0]) & (t < window_s[1])
    import scipy.signal

    ms = np.empty(c.size)
    for i in range(c.size):
        sos = scipy.signal.butter(3, [lo[i], hi[i]], btype="band", fs=fs_hz, output="sos")
        y = scipy.signal.sosfiltfilt(sos, p)
        ms[i] = np.mean(y[sel] ** 2) if window_s is not None else np.sum(y**2) / fs_hz
    with np.errstate(divide="ignore"):
        lv = 10.0 * np.log10(ms / P_REF_PA**2) + a_weighting_db(c)
    return lv, float(10.0 * np.log10(np.sum(10.0 ** (lv / 10.0))))


def write_wav(
    path, pressure_pa, fs_hz: float, rate_hz: int | None = 48000, full_scale_pa: float | None = None
):
    """Write the pressure as a mono WAV file, atomically (temporary file, then rename).

    ``rate_hz``: 44100 or 48000 (polyphase resampling, scipy.signal.resample_poly) or None
    (the stage rate). Without ``full_scale_pa`` the samples are 32-bit float in pascals
    (1.0 = 1 Pa); with it, 16-bit PCM with full scale = ``full_scale_pa`` [Pa] (samples beyond
    it are clipped). Returns (rate written [Hz], clipped samples)."""
    from fractions import Fraction

    import scipy.signal
    import soundfile

    from .fileio import atomic_path

    if rate_hz is not None and rate_hz not in WAV_RATES_HZ:
        raise ValueError(
            f"rate_hz = {rate_hz!r}: must be one of {', '.join(map(str, WAV_RATES_HZ))} "
            "or None (the stage rate)"
        )
    fs = validate.in_range("fs_hz", fs_hz, 1000.0, 384000.0, "Hz")
    x = np.asarray(pressure_pa, float)
    rate = int(round(fs)) if rate_hz is None else rate_hz
    if rate_hz is not None and rate != fs:
        q = Fraction(rate, int(round(fs))).limit_denominator(10000)
        x = scipy.signal.resample_poly(x, q.numerator, q.denominator)
    clipped = 0
    if full_scale_pa is not None:
        fsc = validate.positive("full_scale_pa", full_scale_pa, "Pa")
        y = x / fsc
        clipped = int(np.sum(np.abs(y) > 1.0))
        data, subtype = np.clip(y, -1.0, 1.0), "PCM_16"
    else:
        data, subtype = x.astype(np.float32), "FLOAT"
    with atomic_path(path) as tmp:
        soundfile.write(tmp, data, rate, subtype=subtype, format="WAV")
    return rate, clipped
