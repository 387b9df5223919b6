"""Time-domain coupled wheel/rail model, stepped in chunks (the paper's TD model), for one
wheelset or a train (docs/engine.md).

Per sample n (dt = 1/fs), with downward-positive displacements (package conventions), for
every wheelset a of the train:

* rail at its moving contact point: the moving-point Green's function of the periodic track
  applied to the forces of all wheelsets, ``y_a[n] = sum_b sum_j h_ab(xi_b[n-j], j) F_b[n-j]``
  (``h_aa`` the contact's own response, ``h_ab`` that at the fixed distance between the two
  wheelsets, both moving). Two engines evaluate it:

  - ``harmonic`` (default, any number of wheelsets): a short exact head table plus
    bay-harmonic pole recursions (railfit.py); the coupling between wheelsets through the
    rail by the same recursions fitted at their separations;
  - ``table`` (the reference, one wheelset): the whole response as a table of lags,
    scattered into a ring of future displacements (greens.py);

* wheel: rigid mass ``M y'' = P0 - F`` and modes with n nodal diameters. Each mode pair
  (cos n theta, sin n theta) lives in the wheel frame and is forced by F at the rotating
  contact angle theta_c = -Omega t; written for the travelling-wave amplitudes seen from the
  contact point this is exactly time-invariant, with poles ``-zeta w_r + i (w_d +- n Omega)``
  (wheel.py). Every pole is one complex first-order recursion, discretised exactly by impulse
  invariance -- no convolution;
* contact: ``delta = delta_ref + y_w - y_r + r``, ``F = C_H [delta]_+^1.5``, solved on the current
  sample by a scalar Newton iteration with the lag-0 compliances (or linearised);
* roughness: synthesised on the contact-point sampling grid of the leading wheelset (spacing
  v dt) as a Gaussian process whose PSD is the scenario's roughness PSD times the contact
  filter |H|^2 times an anti-alias taper (1 up to 0.40 fs, cos^2 to 0 at fs/2); a trailing
  wheelset reads the same rail profile at its own position (band-limited interpolation).

Start-up: the model starts in exact static equilibrium (F = P0, rail and wheel in their
steady state under the preloads) on the bay-averaged track; over ``ramp_s`` a raised-cosine
blend switches on both the position dependence of the track (parametric excitation) and the
roughness, so no start-up transient remains after the ramp.

Output velocities and accelerations are d/dt and d^2/dt^2 of the band-limited displacement
*at the contact point* (8th-order central differences, 9 taps; the simulator runs 4 samples
ahead so all channels stay aligned). For a moving point load the "rail acceleration" has no
other well-defined meaning (docs/engine.md §2.12). The axle-box acceleration is that of the
wheelset's rigid body, ``(P0 - F) / M`` (the second central difference of its displacement).

Runtime changes (:meth:`Simulator.set_scenario`, between chunks): speed, roughness offset,
pad stiffness and preload (one wheelset). They apply from the sample index it returns, with
no gap: the contact position and the wheel states carry over; the rail's memory of the past
forces keeps its old-speed shape and relaxes within the impulse-response length (table: the
ring carries on; harmonic: the old recursions run on without new input until they have
decayed); a new roughness stream (new sampling spacing) is cross-faded in over
``CROSSFADE_S``; a level change is ramped over ``CROSSFADE_S``.
"""

from __future__ import annotations

import warnings
from collections import namedtuple

import numpy as np

from . import cache, couplingreach, kernels, options, sensorreach, validate
from . import wheel as wheel_mod
from .chunk import Chunk
from .contactinput import ROUGHNESS_TAPER, RoughnessInput, behind_samples
from .defects import DefectInput, GroundTruthEvent
from .faultengine import FORMS as FAULT_FORMS
from .outputstages import OutputStages
from .railengines import FIT_FACTOR, HarmonicRail, TableRail, ir_truncation_error
from .scenario import Scenario
from .seenwheels import SeenWheels, default_x_start, effective_ramp_s
from .sensors import WHEELSET_QUANTITIES
from .span import Span
from .trackside import FORMS

QUANTITIES = WHEELSET_QUANTITIES
QUANTITY_NAMES = tuple(q for q, _ in QUANTITIES)
D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
LOOKAHEAD = 4
ENGINE_BLOCK = 4  # the engine advances in whole groups of kernels.GROUP samples
CROSSFADE_S = 0.02
CONTACT_MODELS = ("hertz", "linear")
ENGINES = ("harmonic", "table")
SUPPORTS = ("discrete", "continuous")
WHEELS = ("all", "seen")
ALL_STEPPED = {"mode": "all", "stepped_share": 1.0}  # stats["wheels"] of wheels = 'all'
IR_MAX_ERROR_DB = 0.25
RUNTIME_FIELDS = ("speed_mps", "roughness_offset_db", "track", "preload_n", "name")
DEFAULT_RAMP_S = 0.5  # start-up ramp of the roughness and the preloads [s]
_ROWS = ("force", "rail", "wheel", "delta", "position", "rough")  # engine rows per wheelset

WheelArrays = namedtuple("WheelArrays", "modes start rigid_scale")


def channel_names(n_wheelsets: int) -> tuple[tuple[str, str], ...]:
    """(name, unit) of every channel: ``wheelset_<k>/<quantity>``."""
    return tuple((f"wheelset_{k}/{q}", u) for k in range(n_wheelsets) for q, u in QUANTITIES)


def check_runnable(s: Scenario, fs: float, n_lags: int, f_max: float) -> None:
    """One-line ValueError if the rate ``fs`` [Hz] cannot carry the wheel modes of ``s`` (split
    by the rotation), its train is too long for its speed (contactinput.behind_samples) or
    ``n_lags`` rail lags are too short for its track up to ``f_max`` [Hz]."""
    for ws in s.wheelsets:
        for mode in ws.wheel.modes:
            top = mode.frequency_hz + mode.nodal_diameters * s.speed_mps / ws.wheel.radius_m / (2 * np.pi)
            if top > 0.45 * fs:
                raise ValueError(
                    f"fs_hz = {fs:g}: too low for the wheel mode at {mode.frequency_hz:g} Hz "
                    f"(split to {top:.0f} Hz); must be >= {top / 0.45:.0f} Hz"
                )
    behind_samples(s, fs)
    err, f_err = ir_truncation_error(s, fs, n_lags, 50.0, f_max)
    if err > IR_MAX_ERROR_DB:
        need = n_lags
        while need < 8 * fs and ir_truncation_error(s, fs, need, 50.0, f_max)[0] > IR_MAX_ERROR_DB:
            need = int(need * 1.25) + 1
        raise ValueError(
            f"ir_length_s = {n_lags / fs:g}: too short for this track "
            f"(receptance error {err:.2f} dB in the {f_err:.0f} Hz band, must be < "
            f"{IR_MAX_ERROR_DB} dB); must be >= {need / fs:.3f} s"
        )


def wheel_poles(s: Scenario, fs: float):
    """Pole arrays of every wheel of ``s`` at ``fs`` [Hz] (kernels.WheelArrays: pole multipliers
    exp(p dt), coefficients, each wheel's first pole, rigid-body scale dt^2/M) and each wheel's
    instantaneous compliance and rigid-body share [m/N] (impulse invariance, docs/engine.md)."""
    dt = 1.0 / fs
    m_all, coef_all, start = [], [], [0]
    c_wheel, c_rigid_all, scale = [], [], []
    for ws in s.wheelsets:
        w = ws.wheel
        omega = s.speed_mps / w.radius_m if s.rotation else 0.0
        poles, coefs = [], []
        for m in w.modes:
            wr = 2 * np.pi * m.frequency_hz
            sigma, wd = m.damping_ratio * wr, wr * np.sqrt(1 - m.damping_ratio**2)
            split = s.rotation and m.nodal_diameters > 0
            shifts = (m.nodal_diameters * omega, -m.nodal_diameters * omega) if split else (0.0,)
            for sh in shifts:
                poles.append(-sigma + 1j * (wd + sh))
                coefs.append(dt / (m.modal_mass_kg * wd * len(shifts)))
        mult = np.exp(np.array(poles, complex) * dt)
        coefs = np.array(coefs, float)
        # Impulse invariance aliases the mass-like tails of every pole into the band, which
        # shifts the static gain; an instantaneous compliance restores it exactly at DC:
        # modes: alpha_modes(0) - H_discrete(z=1); rigid mass: +dt^2/(12 M) (the constant
        # term of -dt^2 / (4 M sin^2(w dt/2)) = -1/(M w^2) - dt^2/(12 M) + ...).
        static = wheel_mod.receptance(
            w, [1e-6], rigid_mass=False, speed_mps=s.speed_mps if s.rotation else 0.0
        )[0].real
        discrete = np.sum(coefs * (mult / (1.0 - mult)).imag) if coefs.size else 0.0
        c_rigid = dt * dt / (12.0 * w.mass_kg)
        c_rigid_all.append(c_rigid)
        c_wheel.append((static - discrete) + c_rigid)
        scale.append(dt * dt / w.mass_kg)
        m_all.append(mult)
        coef_all.append(coefs)
        start.append(start[-1] + mult.size)
    mult = np.concatenate(m_all)
    arrays = mult, np.concatenate(coef_all), np.asarray(start, np.int64), np.asarray(scale)
    return arrays, c_wheel, c_rigid_all


def contact_params(s: Scenario, c_wheel, c_rigid, params: np.ndarray) -> None:
    """Fill each wheelset's row of the kernels' parameter array ``params`` (kernels.P_*): Hertz
    constant and linear stiffness, static compression and load, the wheel's instantaneous
    compliance ``c_wheel`` and its rigid-body share ``c_rigid`` [m/N] times the load."""
    for a, ws in enumerate(s.wheelsets):
        sa = s.for_wheelset(a)
        par = params[a]
        par[kernels.P_C_H] = sa.hertz_constant
        par[kernels.P_K_H] = sa.contact_stiffness
        par[kernels.P_DELTA0] = sa.static_compression
        par[kernels.P_PRELOAD] = ws.preload_n
        par[kernels.P_C_WHEEL] = c_wheel[a]
        par[kernels.P_Y_W_CONST] = c_rigid[a] * ws.preload_n


def _check_train(scenario: Scenario, engine: str, wheels: str) -> None:
    """A train, and stepping only the wheels seen, need the harmonic engine; a train needs
    moving contacts."""
    if wheels == "seen" and engine == "table":
        raise ValueError("wheels = 'seen': needs engine = 'harmonic'")
    n = len(scenario.wheelsets)
    if engine == "table" and n > 1:
        raise ValueError(
            f"engine = 'table': simulates one wheelset, the train has {n}; use engine = 'harmonic'"
        )
    if scenario.kinematics == "stationary" and n > 1:
        raise ValueError("kinematics = 'stationary': needs a single wheelset (train = None)")


def check_change(old: Scenario, new: Scenario) -> list[str]:
    """The fields in which ``new`` differs from the running ``old``; one-line ValueError if
    :meth:`Simulator.set_scenario` cannot apply them."""
    if not isinstance(new, Scenario):
        raise ValueError(f"scenario = {type(new).__name__}: must be a rollnoise_core.Scenario")
    changed = [f for f in old.__dataclass_fields__ if getattr(old, f) != getattr(new, f)]
    bad = [f for f in changed if f not in RUNTIME_FIELDS]
    if bad:
        raise ValueError(
            f"scenario {', '.join(bad)}: cannot change at run time "
            f"(allowed: {', '.join(RUNTIME_FIELDS[:-1])}); start a new Simulator"
        )
    if "track" in changed and new.track.spacing_m != old.track.spacing_m:
        raise ValueError("scenario track spacing_m: cannot change at run time; start a new Simulator")
    if "track" in changed and old.sensors:
        raise ValueError(
            "scenario track: cannot change at run time with trackside sensors; start a new Simulator"
        )
    return changed


def wheelset_rows(eng, n: int, fs: float, p0, masses, seen: SeenWheels | None, out_index: int) -> np.ndarray:
    """The wheelset channels (:data:`QUANTITIES`, per wheelset) of ``n`` output samples from
    the engine rows ``eng`` (:data:`_ROWS`, wheelset, LOOKAHEAD + n + LOOKAHEAD samples):
    velocities and accelerations by the central differences D1, D2; the axle box's
    ``(P0 - F) / M``; exactly zero motion where a wheelset rests (``seen``) over the stencil."""
    k = LOOKAHEAD
    n_w = eng.shape[1]
    data = np.empty((n_w, len(QUANTITIES), n))
    for q, row in ((0, 0), (1, 1), (4, 2), (8, 3), (9, 4), (10, 5)):  # every wheelset at once
        data[:, q] = eng[row, :, k : k + n]
    data[:, 7] = (np.asarray(p0)[:, None] - data[:, 0]) / np.asarray(masses)[:, None]
    for a in range(n_w):
        if seen is not None and not seen.stepped_in(a, out_index - k, out_index + n + k):
            data[a, [2, 3, 5, 6]] = 0.0  # constant rows: no motion
            continue
        kernels.derivatives(eng[1, a, : n + 2 * k], D1, D2, fs, fs**2, data[a, 2], data[a, 3])
        kernels.derivatives(eng[2, a, : n + 2 * k], D1, D2, fs, fs**2, data[a, 5], data[a, 6])
        if seen is not None:  # exactly zero where the whole stencil is at rest
            rest = seen.at_rest(a, out_index, n, k)
            if rest.any():
                data[a, [2, 3, 5, 6]] *= ~rest
    return data.reshape(-1, n)


def modes_prediction(z: np.ndarray, lo: int, hi: int) -> float:
    """The part of the next sample's modal wheel displacement known before the current force,
    of the wheel modes ``lo .. hi - 1`` of ``z`` (kernels.Z_* rows; kernel state S_A_MODES,
    recomputed when the poles change) [m]."""
    k = kernels
    sl = slice(lo, hi)
    return float(np.sum(z[k.Z_COEF, sl] * (z[k.M_RE, sl] * z[k.Z_IM, sl] + z[k.M_IM, sl] * z[k.Z_RE, sl])))


def rest_wheel(z: np.ndarray, lo: int, hi: int, params: np.ndarray, state: np.ndarray) -> float:
    """A wheel at rest under its preload: its modes ``lo .. hi - 1`` of ``z`` in their steady
    state, its ``state`` row (kernels.S_*) at the Newton start and with the rigid body's sums
    zero, from its ``params`` row (kernels.P_*); returns its modal displacement [m]."""
    k = kernels
    sl = slice(lo, hi)
    mult = z[k.M_RE, sl] + 1j * z[k.M_IM, sl]
    rest = params[k.P_PRELOAD] * mult / (1.0 - mult)
    z[k.Z_RE, sl], z[k.Z_IM, sl] = rest.real, rest.imag
    y_modes = np.sum(z[k.Z_COEF, sl] * z[k.Z_IM, sl])
    state[[k.S_D, k.S_G, k.S_RIG_A, k.S_RIG_B]] = 0.0
    state[k.S_Y_MODES] = y_modes
    state[k.S_A_MODES] = modes_prediction(z, lo, hi)
    state[k.S_U] = np.sqrt(params[k.P_DELTA0])  # Newton: with a zero slope it starts at sqrt(delta0)
    return y_modes


def start_blend(i0: int, n: int, started: np.ndarray, ramp_n: int) -> np.ndarray:
    """The start-up blend of every wheelset at engine samples i0 .. i0 + n - 1, (n_w, n): a
    raised cosine over ``ramp_n`` samples from the sample each ``started`` at (exactly 1 once
    its ramp has ended: only the rows still ramping are evaluated)."""
    out = np.ones((started.size, n))
    idx = np.arange(i0, i0 + n)
    for a in np.flatnonzero(started + ramp_n > i0):
        t = (idx - started[a]) / ramp_n
        out[a] = 0.5 - 0.5 * np.cos(np.pi * np.clip(t, 0.0, 1.0))
    return out


def _form(name: str, value, forms) -> str | None:
    """A form option: None (the module's default) or one of ``forms``."""
    return None if value is None else validate.choice(name, value, forms)


class Simulator:
    """Streaming time-domain simulator: ``advance(n)`` returns the next n samples as a
    :class:`~rollnoise_core.span.Span`: a :class:`~rollnoise_core.chunk.Chunk` with the
    channels :func:`channel_names` (SI units, displacements positive downward, compression
    positive when pressed) of every wheelset, and what the output stages completed meanwhile.

    fs_hz: sample rate; seed: roughness seed; ir_length_s: rail impulse-response length of the table
    engine (the harmonic engine fits 1.5 times that); n_bins: source positions per bay of the table
    engine; ramp_s: start-up ramp [s] (``seen`` wheels: at most 0.2 s, each group's, seenwheels.RAMP_S);
    contact_model: ``hertz`` (nonlinear, loss of contact) or ``linear``; support: ``discrete`` or
    ``continuous`` rail support; f_max_hz: top of the band the outputs must be valid in (fs >= 2.5 f_max);
    x_contact_m: contact position in the bay for stationary kinematics (default midspan); x_start_m: track
    position of the leading wheelset at sample 0 [m]; engine: ``harmonic`` or ``table`` (one wheelset);
    progress: callable(fraction) shown while the rail is built; coupling: the rail coupling between
    wheelsets (docs/engine.md §4.6); coupling_reach_m: couple only wheelsets at most this far apart [m],
    >= 1, or ``"all"`` (every pair; None: the scenario's, whose None is the track's default,
    couplingreach.py; what is left out: ``stats["rail"]["coupling_left_out"]``); sensor_reach_m: the
    trackside sensors see wheels within this distance [m] (None: from the track's decay,
    sensorreach.default_reach: 15 m on stiff pads, 44 m on soft); wheels: ``all`` (every wheelset stepped
    at every sample) or ``seen`` (a coupling group only while the trackside sensors see it, with a warm-up
    before; otherwise it holds its static equilibrium: seenwheels.py); None: the scenario's; sensor_form:
    the trackside sensors' moving-to-fixed transfer, ``poles`` (exact heads and a fitted pole tail) or
    ``table`` (the full table, the reference); None: trackside.DEFAULT_FORM (docs/engine.md §5);
    fault_form: the wheels' transfers to and from support faults and varied supports, ``poles`` or
    ``table`` (the reference); None: faultengine.DEFAULT_FORM (docs/engine.md §6); threads: the trackside
    sensors run on this many threads, same results bit for bit.
    """

    def __init__(
        self,
        scenario: Scenario,
        fs_hz: float = 25600.0,
        seed: int = 0,
        ir_length_s: float = 0.04,
        n_bins: int = 32,
        ramp_s: float = DEFAULT_RAMP_S,
        contact_model: str = "hertz",
        support: str = "discrete",
        f_max_hz: float = 5000.0,
        x_contact_m: float | None = None,
        progress=None,
        use_cache: bool = True,
        engine: str = "harmonic",
        x_start_m: float | None = None,
        coupling: bool = True,
        sensor_reach_m: float | None = None,
        coupling_reach_m: float | str | None = None,
        wheels: str | None = None,
        sensor_form: str | None = None,
        threads: int = 1,
        fault_form: str | None = None,
    ):
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario = {type(scenario).__name__}: must be a rollnoise_core.Scenario")
        self.fs = options.check("fs_hz", fs_hz)
        f_max = options.check("f_max_hz", f_max_hz)
        if f_max > ROUGHNESS_TAPER[0] * self.fs:
            raise ValueError(
                f"fs_hz = {self.fs:g}: too low for the band up to f_max_hz = {f_max:g} Hz; "
                f"must be >= {f_max / ROUGHNESS_TAPER[0]:g} Hz"
            )
        self.seed = options.check("seed", seed)
        ir = validate.in_range("ir_length_s", ir_length_s, 0.002, 2.0, "s")
        self.n_lags = max(16, int(round(ir * self.fs)))
        self.n_bins = validate.integer("n_bins", n_bins, 1, 1024)
        self.contact_model = validate.choice("contact_model", contact_model, CONTACT_MODELS)
        self.support = validate.choice("support", support, SUPPORTS)
        self.engine = validate.choice("engine", engine, ENGINES)
        self.f_max = f_max
        self.x_contact = (
            scenario.track.spacing_m / 2
            if x_contact_m is None
            else validate.finite("x_contact_m", x_contact_m, "m")
        )
        reach = scenario.coupling_reach_m if coupling_reach_m is None else coupling_reach_m
        self.coupling, self.coupling_reach, self.coupling_reach_from_track = couplingreach.options(
            coupling, reach, scenario, f_max, self.support, use_cache
        )
        self.sensor_reach = sensorreach.for_scenario(scenario, use_cache, sensor_reach_m)
        self.sensor_form = _form("sensor_form", sensor_form, FORMS)
        self.fault_form = _form("fault_form", fault_form, FAULT_FORMS)
        self.wheels = validate.choice("wheels", scenario.wheels if wheels is None else wheels, WHEELS)
        self.threads = options.check("threads", threads)
        self.ramp_n = int(round(effective_ramp_s(options.check("ramp_s", ramp_s), self.wheels) * self.fs))
        x0 = default_x_start(scenario, ramp_s, self.sensor_reach) if x_start_m is None else x_start_m
        self.x_start = validate.in_range("x_start_m", x0, -1e7, 1e7, "m")
        self.progress = progress
        self.use_cache = use_cache
        _check_train(scenario, self.engine, self.wheels)
        check_runnable(scenario, self.fs, self.n_lags, self.f_max)
        self.names, self.units = zip(*channel_names(len(scenario.wheelsets)), strict=True)
        self.builds: list[cache.CacheInfo] = []
        self.lost_contact_samples = 0
        self._init_state(scenario)

    # ------------------------------------------------------------------ set-up
    def _speed(self, s: Scenario) -> float:
        return s.speed_mps if s.kinematics == "moving" else 0.0

    def _init_state(self, s: Scenario):
        self.scenario = s
        n_w = len(s.wheelsets)
        self.offsets = np.array([w.offset_m for w in s.wheelsets])
        self._eng_index = 0  # next engine sample
        self._rail = TableRail(self, s) if self.engine == "table" else HarmonicRail(self, s)
        (mult, coefs, start, scale), self._c_wheel, self._c_rigid = wheel_poles(s, self.fs)
        self._z = np.zeros((kernels.N_Z, mult.size))
        self._z[kernels.M_RE], self._z[kernels.M_IM], self._z[kernels.Z_COEF] = mult.real, mult.imag, coefs
        self._mode_start = start
        self._rigid_scale = scale
        self._params = np.zeros((n_w, kernels.N_PARAMS))
        self._state = np.zeros((n_w, kernels.N_STATE))
        contact_params(s, self._c_wheel, self._c_rigid, self._params)
        self._rail.initial_state(self._state)
        p0 = np.array([w.preload_n for w in s.wheelsets])
        y_r0 = self._rail.static_rail(p0)
        y_w0 = np.empty(n_w)
        for a in range(n_w):
            lo, hi = self._mode_start[a], self._mode_start[a + 1]
            y_modes = rest_wheel(self._z, lo, hi, self._params[a], self._state[a])
            y_w0[a] = -y_modes + self._c_rigid[a] * p0[a] - self._c_wheel[a] * p0[a]
            sa = s.for_wheelset(a)
            self._params[a, kernels.P_DELTA_REF] = sa.static_compression - (y_w0[a] - y_r0[a])
        self._seen = None
        if self.wheels == "seen":
            self._seen = SeenWheels(
                s, self._rail._pairs(s), self.sensor_reach, self.ramp_n / self.fs, self.x_start
            )
        self._input = RoughnessInput(self.seed, self.fs, s)
        self._seg_index, self._seg_x = 0, self.x_start
        self._seg_rolled = self.x_start  # where the roughness and the defects are read (_rolled)
        self._defects = DefectInput(s, self.fs) if s.defects else None
        if self._defects is not None:
            self._defects.start(self.x_start - self.offsets)
        self._events: list[GroundTruthEvent] = []
        self._out_index = 0  # next output sample
        self._eng = np.empty((len(_ROWS) * n_w, 4 * ENGINE_BLOCK))
        init = np.zeros((len(_ROWS), n_w))
        init[0], init[1], init[2] = p0, y_r0, y_w0
        init[3] = [s.for_wheelset(a).static_compression for a in range(n_w)]
        self._static = init[:4].copy()  # force, rail, wheel, compression at rest
        init[4] = self.x_start - self.offsets
        self._eng[:, :LOOKAHEAD] = init.reshape(-1, 1)
        self._eng_len = LOOKAHEAD  # columns of _eng in use; column 0 = sample out - LOOKAHEAD
        self._ones = np.ones(0)
        ir_s = FIT_FACTOR * self.n_lags / self.fs  # the output stages: trackside sensors, chains
        self._stages = OutputStages(
            s,
            self.fs,
            self.f_max,
            ir_s,
            self.sensor_reach,
            p0,
            self._rail.fixed_sources(),  # the sources after the wheels: the corrected supports
            self.progress,
            self.use_cache,
            self.sensor_form,
            self.threads,
        )
        self.trackside = self._stages.trackside
        self.builds.extend(self._stages.builds)

    def track_positions(self, index: int) -> np.ndarray:
        """Track position [m] of every wheelset's contact at output sample ``index``: the
        leading wheelset's position (increasing in the direction of travel) minus each
        wheelset's offset; the contact position for stationary kinematics. For indices from
        the last speed change on (earlier ones are extrapolated at the current speed)."""
        x = self._position(np.array([validate.integer("index", index, 0, 2**62)], dtype=float))[0]
        return x - self.offsets

    def _take_streams(self) -> dict[str, Chunk]:
        return self._stages.take()

    @property
    def table_builds(self) -> list[cache.CacheInfo]:
        """How each rail table or model was obtained (built or from the cache)."""
        return self.builds

    # ------------------------------------------------------------------ runtime changes
    def check(self, new: Scenario) -> None:
        """Raise ValueError (one line) if :meth:`set_scenario` would refuse ``new``; no rail build
        (a train's new default coupling reach: < 1 s), so a change can be refused before :meth:`prepare`."""
        changed = check_change(self.scenario, new)
        check_runnable(new, self.fs, self.n_lags, self.f_max)
        couplingreach.after_change(self, changed, new)

    def prepare(self, new: Scenario) -> None:
        """Validate a scenario for :meth:`set_scenario` and build (or load) its rail into the
        disk cache, without touching the running state: safe to call from a worker thread or
        another process while this simulator keeps stepping, so that the later switch is fast."""
        self.check(new)
        self._rail.prepare(new)

    def set_scenario(self, new: Scenario) -> int:
        """Apply a changed scenario between chunks. Returns the first sample index computed
        with it. Only the fields in :data:`RUNTIME_FIELDS` may change."""
        old = self.scenario
        changed = check_change(self.scenario, new)
        if not changed:
            return self._eng_index
        check_runnable(new, self.fs, self.n_lags, self.f_max)
        reach = couplingreach.after_change(self, changed, new)
        if "speed_mps" in changed and self._seen is not None:
            self._seen.set_speed(new.speed_mps)
        if "speed_mps" in changed:
            self._seg_x = self._position(np.array([self._eng_index]))[0]
            self._seg_rolled = self._rolled(np.array([self._eng_index]))[0]
            self._seg_index = self._eng_index
        self.scenario, self.coupling_reach = new, reach
        if {"speed_mps", "track"} & set(changed):
            self._rail.change(new)
        if "speed_mps" in changed:
            (mult, _, _, _), self._c_wheel, self._c_rigid = wheel_poles(new, self.fs)
            self._z[kernels.M_RE], self._z[kernels.M_IM] = mult.real, mult.imag
            for a in range(len(new.wheelsets)):
                lo, hi = self._mode_start[a], self._mode_start[a + 1]
                self._state[a, kernels.S_A_MODES] = modes_prediction(self._z, lo, hi)
        contact_params(new, self._c_wheel, self._c_rigid, self._params)
        crossfade = int(round(CROSSFADE_S * self.fs))
        if {"speed_mps", "preload_n"} & set(changed):  # new sampling grid or contact patch
            self._input.change_stream(new, crossfade)
        if "roughness_offset_db" in changed:
            self._input.change_level(new.roughness_offset_db - old.roughness_offset_db, crossfade)
        return self._eng_index

    # ------------------------------------------------------------------ engine
    def _position(self, idx: np.ndarray) -> np.ndarray:
        """Track position of the leading wheelset at engine samples ``idx`` [m]."""
        if self.scenario.kinematics == "stationary":
            return np.full(idx.size, self.x_contact)
        return self._seg_x + (self.scenario.speed_mps / self.fs) * (idx - self._seg_index)

    def _rolled(self, idx: np.ndarray) -> np.ndarray:
        """Rolled position of the leading wheelset at engine samples ``idx`` [m]: its track
        position, also with stationary kinematics, where it is the distance the roughness has
        been pulled through (from ``x_start_m``). Defects are read at it."""
        return self._seg_rolled + (self.scenario.speed_mps / self.fs) * (idx - self._seg_index)

    def _take_events(self) -> list[GroundTruthEvent]:
        """The ground-truth events (defects.py) of the engine samples computed since the last
        call, in sample order. The engine runs ahead of the output by at most a block plus
        the look-ahead, so an event may come a few samples before the chunk that holds it."""
        out, self._events = self._events, []
        return out

    def _advance(self, n: int):
        """Run the engine for n more samples into the engine buffer, split where a coupling
        group is switched on (from rest) or off (wheels = 'seen')."""
        if self._seen is None:
            return self._advance_piece(n)
        i0, end = self._eng_index, self._eng_index + n
        for index, g, on in self._seen.switches(i0, n, self._position) + [(end, -1, False)]:
            if index > self._eng_index:
                self._advance_piece(index - self._eng_index)
            if g >= 0:
                wheels = self._seen.switch(g, on, index)
                if on:
                    for a in wheels:
                        lo, hi = self._mode_start[a], self._mode_start[a + 1]
                        rest_wheel(self._z, lo, hi, self._params[a], self._state[a])
                    self._rail.restart(wheels, self._state)

    def _advance_piece(self, n: int):
        """Run the engine for n more samples into the engine buffer (no switch inside)."""
        i0 = self._eng_index
        n_w = len(self.scenario.wheelsets)
        rows = len(_ROWS)
        if self._eng_len + n > self._eng.shape[1]:
            grown = np.empty((self._eng.shape[0], 2 * (self._eng_len + n)))
            grown[:, : self._eng_len] = self._eng[:, : self._eng_len]
            self._eng = grown
        view = self._eng[:, self._eng_len : self._eng_len + n].reshape(rows, n_w, n)
        force, rail, wheel, delta, x, rough = view
        lead = self._position(np.arange(i0, i0 + n))
        x[:] = lead[None, :] - self.offsets[:, None]
        bays = x / self.scenario.track.spacing_m
        phase = bays - np.floor(bays)  # bay phase of every wheelset, [0, 1)
        active = np.ones(n_w, np.uint8) if self._seen is None else self._seen.active.copy()
        lead_rough = self._input.lead(n)
        rough[0] = lead_rough
        if n_w > 1:
            step = self._speed(self.scenario) / self.fs
            self._input.trailing(lead_rough, i0, step, self.offsets, rough, active)
        self._input.add_wheels(rough)
        started = np.zeros(n_w) if self._seen is None else self._seen.started
        live = started if self._seen is None else started[self._seen.active != 0]
        if live.size and i0 < live.max() + self.ramp_n:
            blend = start_blend(i0, n, started, self.ramp_n)
        else:
            if self._ones.shape != (n_w, n):
                self._ones = np.ones((n_w, n))
            blend = self._ones
        if blend is not self._ones:
            rough *= blend
        if self._defects is not None:  # deterministic defect input, at full size from sample 0
            rolled = self._rolled(np.arange(i0, i0 + n))
            for a in np.flatnonzero(active):
                rough[a] += self._defects.input(a, rolled - self.offsets[a])
            step = self.scenario.speed_mps / self.fs
            self._events.extend(
                self._defects.events(i0, n, self._seg_rolled, self._seg_index, step, self.offsets)
            )
        wheels = WheelArrays(self._z, self._mode_start, self._rigid_scale)
        model = kernels.HERTZ if self.contact_model == "hertz" else kernels.LINEAR
        outs = (force, rail, wheel, delta)
        self.lost_contact_samples += self._rail.run(
            model, x, phase, rough, blend, wheels, self._params, self._state, outs, active
        )
        for a in np.flatnonzero(active == 0):  # at rest
            for row, value in zip(outs, self._static[:, a], strict=True):
                row[a] = value
        self._events.extend(self._rail.take_events())
        self._stages.push_engine(i0, *self._rail.sources(force, x))
        self._eng_len += n
        self._eng_index += n

    # ------------------------------------------------------------------ output
    @property
    def sample_index(self) -> int:
        """Index of the next sample :meth:`advance` will return."""
        return self._out_index

    def advance(self, n: int) -> Span:
        """The one way to drive the simulator: the next ``n`` samples of the wheelset channels
        with everything the output stages completed meanwhile (:class:`~rollnoise_core.span.Span`:
        chunk, trackside and measured streams, ground-truth events, track positions)."""
        chunk = self._step(n)
        return Span(
            chunk,
            self._take_streams(),
            tuple(self._take_events()),
            self.track_positions(chunk.first_sample_index),
        )

    def spans(self, n_samples: int, chunk_size: int):
        """Yield :meth:`advance` spans of ``chunk_size`` samples (the last one shorter) until
        ``n_samples`` more samples have been produced."""
        n_total = validate.integer("n_samples", n_samples, 0, 1 << 62)
        size = validate.integer("chunk_size", chunk_size, 1, 1 << 24)
        done = 0
        while done < n_total:
            span = self.advance(min(size, n_total - done))
            done += span.n_samples
            yield span

    def step(self, n: int) -> Chunk:
        """Deprecated (the old path for one release): ``advance(n).chunk``, leaving the stages'
        output for :meth:`take_streams` and the events for :meth:`take_events` as before."""
        warnings.warn("Simulator.step is deprecated; use Simulator.advance", DeprecationWarning, stacklevel=2)
        return self._step(n)

    def take_streams(self) -> dict[str, Chunk]:
        """Deprecated with :meth:`step`: the streams since the last call (``Span.streams``)."""
        warnings.warn("Simulator.take_streams is deprecated; use Simulator.advance", DeprecationWarning, 2)
        return self._take_streams()

    def take_events(self) -> list[GroundTruthEvent]:
        """Deprecated with :meth:`step`: the events since the last call (``Span.events``)."""
        warnings.warn("Simulator.take_events is deprecated; use Simulator.advance", DeprecationWarning, 2)
        return self._take_events()

    def _step(self, n: int) -> Chunk:
        """The next ``n`` samples of the wheelset channels (the output stages keep theirs for
        :meth:`_take_streams`); :meth:`advance` takes both."""
        n = validate.integer("n", n, 1, 1 << 24)
        need = self._out_index + n + LOOKAHEAD - self._eng_index
        if need > 0:  # the engine runs in whole blocks, whatever n is
            self._advance(ENGINE_BLOCK * -(-need // ENGINE_BLOCK))
        n_w = len(self.scenario.wheelsets)
        nq = len(QUANTITIES)
        eng = self._eng.reshape(len(_ROWS), n_w, -1)
        masses = [w.wheel.mass_kg for w in self.scenario.wheelsets]
        data = wheelset_rows(
            eng, n, self.fs, self._params[:, kernels.P_PRELOAD], masses, self._seen, self._out_index
        )
        chunk = Chunk(self._out_index, self.fs, self.names, self.units, data)
        if self._stages.chains:
            for a in range(n_w):
                rows = slice(a * nq, (a + 1) * nq)
                sub = Chunk(chunk.first_sample_index, self.fs, QUANTITY_NAMES, self.units[rows], data[rows])
                self._stages.measure(f"wheelset_{a}", sub)
        rest = self._eng_len - n  # keep LOOKAHEAD samples of history
        self._eng[:, :rest] = self._eng[:, n : self._eng_len].copy()
        self._eng_len = rest
        self._out_index += n
        return chunk

    @property
    def stats(self) -> dict:
        current = self.builds[-self._rail.n_builds :]
        return {
            "samples": self._out_index,
            "lost_contact_samples": self.lost_contact_samples,
            "table_seconds": sum(b.seconds for b in current),
            "table_from_cache": all(b.from_cache for b in current),
            "table_builds": len(self.builds),
            "rail": self._rail.describe(),
            "wheels": dict(ALL_STEPPED) if self._seen is None else self._seen.describe(self._eng_index),
        }
