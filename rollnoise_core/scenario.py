"""Scenario: everything that defines one rolling-noise case, and the paper's presets.

The paper (Nordborg & Koh) compares soft (100 MN/m) and stiff (1000 MN/m) rail pads at 200,
300 and 400 km/h with rail roughness 10 dB below the TSI / ISO 3095 limit. Defaults, with the
evidence level of docs/physics.md §1.1 and the section that gives the source
(docs/physics.md §8.1 has the same table):

=======================  ==========================  =========================================
item                     value                       source
=======================  ==========================  =========================================
rail                     UIC60, Timoshenko           rolland reference data [published], §2.1
pad stiffness            100 / 1000 MN/m             the paper [unverified], §2.2
pad loss factor          0.25                        rolland reference case [published];
                                                     paper silent, so used for both [estimate]
half-sleeper mass        162 kg                      rolland reference case [published], §2.2
ballast                  50 MN/m, loss factor 1.0    rolland reference case [published], §2.2
sleeper spacing          0.545 m                     chosen so that the model's own pinned-pinned
                                                     frequency was 1246 Hz (paper: ~1250 Hz); with
                                                     the rail's static modulus nominal 1274 Hz
                                                     [derived], §2.8
wheel                    R 0.46 m, 600 kg, modes     rolland / fork [published]; the modes are
                                                     ESTIMATES [estimate], §4.2
preload                  65 kN                       rolland example [published], §5.2
rail-head crown radius   0.30 m                      EN 13674-1 60E1 [unverified], §5.1
roughness                ISO 3095 limit - 10 dB,     ISO 3095:2013 Fig. 2 [published]; -10 dB
                         CNOSSOS-extended            the paper [unverified]; extension after
                                                     CNOSSOS-EU [published in NoiseModelling];
                                                     wheel smooth [estimate], §6.1
contact filter           hertz1d                     [estimate], §5.3
damping                  causal (Maxwell fit)        [estimate], §3.3
=======================  ==========================  =========================================
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field, replace

import numpy as np

from . import contact, options, supportfaults, validate
from . import train as train_mod
from .damping import Damping
from .defects import DEFECT_CLASSES
from .roughness import RoughnessSpectrum, combine, iso3095_limit
from .sensors import WHEELSET_QUANTITIES, Measurement, TracksideSensor
from .track import Ballast, Pad, Rail, Sleeper, Track
from .train import Train, Wheelset
from .variability import SupportVariability
from .wheel import Wheel, WheelMode

PADS_NPM = {"soft": 100e6, "stiff": 1000e6}
SPEEDS_KMH = (200.0, 300.0, 400.0)
PAPER_SPACING_M = 0.545
KINEMATICS = ("moving", "stationary")


@dataclass(frozen=True)
class Scenario:
    """One case.

    speed_mps: train speed [m/s]; preload_n: static wheel load [N];
    roughness_offset_db: shift applied to ``rail_roughness`` [dB];
    wheel_roughness: None for a smooth wheel;
    kinematics: ``moving`` (the contact point travels along the track) or ``stationary``
    (the contact point stays put and the roughness is pulled through at ``speed_mps``: the
    assumption of the frequency-domain model);
    rotation: whether the wheel rotates at v/R (mode splitting);
    train: the wheelsets on the rail (train.py); None = one wheelset carrying ``wheel`` at
    ``preload_n``. ``wheel`` and ``preload_n`` are the reference wheel of the frequency-domain
    model either way (:meth:`for_wheelset` gives the scenario of one wheelset of a train);
    defects: wheel flats, rail joints, corrugation, out-of-round wheels (defects.py);
    support_faults: voided sleepers and missing fastenings (supportfaults.py);
    support_variability: a stretch of supports that differ from each other (variability.py),
    or None (a file's ``track.variability``);
    coupling_reach_m, wheels: how the time-domain engine steps the train, carried with the
    scenario so that a file can name them (the Simulator's arguments of the same names,
    when given, take precedence): the rail couples wheelsets at most ``coupling_reach_m``
    apart [m] (None: the track's default from its decay, couplingreach.py; ``"all"``: every
    pair, the reference), ``wheels`` is ``all`` or ``seen`` (only what the trackside sensors
    see, docs/engine.md §4.8)."""

    name: str = "custom"
    track: Track = field(default_factory=Track)
    wheel: Wheel = field(default_factory=Wheel)
    speed_mps: float = 300.0 / 3.6
    preload_n: float = 65e3
    crown_radius_m: float = 0.30
    rail_roughness: RoughnessSpectrum = field(default_factory=lambda: iso3095_limit(extended=True))
    roughness_offset_db: float = -10.0
    wheel_roughness: RoughnessSpectrum | None = None
    contact_filter: str = "hertz1d"
    kinematics: str = "moving"
    rotation: bool = True
    train: Train | None = None
    sensors: tuple[TracksideSensor, ...] = ()
    measurements: tuple[Measurement, ...] = ()
    defects: tuple = ()
    support_faults: tuple = ()
    support_variability: SupportVariability | None = None
    coupling_reach_m: float | str | None = None
    wheels: str = "all"

    def __post_init__(self):
        validate.positive("speed_mps", self.speed_mps, "m/s")
        validate.in_range("speed_mps", self.speed_mps, 0.0, 150.0, "m/s", lo_open=True)
        options.check("preload_n", self.preload_n)
        validate.positive("crown_radius_m", self.crown_radius_m, "m")
        options.check("roughness_offset_db", self.roughness_offset_db)
        validate.choice("contact_filter", self.contact_filter, contact.FILTERS)
        validate.choice("kinematics", self.kinematics, KINEMATICS)
        if self.coupling_reach_m is not None:
            train_mod.check_coupling_reach(self.coupling_reach_m)
        validate.choice("wheels", self.wheels, ("all", "seen"))
        if self.train is not None and not isinstance(self.train, Train):
            raise ValueError(f"train = {type(self.train).__name__}: must be a rollnoise_core Train or None")
        object.__setattr__(self, "sensors", tuple(self.sensors))
        object.__setattr__(self, "measurements", tuple(self.measurements))
        for kind, items, cls in (
            ("sensors", self.sensors, TracksideSensor),
            ("measurements", self.measurements, Measurement),
        ):
            names = [getattr(x, "name", None) for x in items]
            if not all(isinstance(x, cls) for x in items):
                raise ValueError(f"{kind}: must hold rollnoise_core {cls.__name__} objects")
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{kind}: the name {dup[0]!r} is used twice")
        for s in self.sensors:
            s.check_on(self.track.spacing_m)
        object.__setattr__(self, "defects", tuple(self.defects))
        for d in self.defects:
            if type(d) not in DEFECT_CLASSES.values():
                raise ValueError(f"defects: {type(d).__name__} is not a rollnoise_core defect")
            d.check_on(self)
        object.__setattr__(self, "support_faults", tuple(self.support_faults))
        supportfaults.check_on(self.support_faults, self.track)
        if self.support_variability is not None:
            if not isinstance(self.support_variability, SupportVariability):
                raise ValueError("support_variability: must be a rollnoise_core SupportVariability or None")
            self.support_variability.check_on(self.track)
        n_w = len(self.wheelsets)
        sensor_names = {s.name: s for s in self.sensors}
        for m in self.measurements:
            parts = m.channel.split("/")
            if parts[0] == "trackside":
                s = sensor_names.get(parts[1])
                ok = s is not None and parts[2] in dict(s.channels)
            else:
                k = parts[0][len("wheelset_") :]
                ok = k.isdigit() and int(k) < n_w and parts[1] in dict(WHEELSET_QUANTITIES)
            if not ok:
                raise ValueError(
                    f"measurement {m.name} channel = {m.channel!r}: no such channel in this scenario"
                )

    def replace(self, **changes) -> Scenario:
        """A validated copy with ``changes`` (e.g. ``speed_mps=...``)."""
        return replace(self, **changes)

    def with_train(self, name: str, preload_n: float | None = None) -> Scenario:
        """This scenario with the preset train ``name`` (train.py), every wheelset carrying
        this scenario's wheel, at ``preload_n`` [N] if given, else at the preset's own load
        (freight) or this scenario's; that load is the reference wheel's too."""
        own = train_mod.nominal_load_n(name)
        load = preload_n if preload_n is not None else own if own is not None else self.preload_n
        return self.replace(train=train_mod.preset(name, self.wheel, load), preload_n=load)

    @property
    def wheelsets(self) -> tuple[Wheelset, ...]:
        """The wheelsets that roll over the simulated rail (one unless a train is given)."""
        if self.train is None:
            return (Wheelset(0.0, self.wheel, self.preload_n),)
        return self.train.wheelsets

    def for_wheelset(self, k: int) -> Scenario:
        """The single-wheelset scenario of wheelset k (its wheel and load, no train)."""
        ws = self.wheelsets[validate.integer("wheelset", k, 0, len(self.wheelsets) - 1)]
        return self.replace(
            train=None, wheel=ws.wheel, preload_n=ws.preload_n, sensors=(), measurements=(), defects=()
        )

    @property
    def speed_kmh(self) -> float:
        return self.speed_mps * 3.6

    # -- contact
    @property
    def patch(self) -> contact.ContactPatch:
        return contact.contact_patch(
            self.preload_n, self.wheel.radius_m, self.crown_radius_m, self.track.rail.young_pa, 0.3
        )

    @property
    def hertz_constant(self) -> float:
        return self.patch.hertz_constant

    @property
    def contact_stiffness(self) -> float:
        """Linearised Hertz stiffness k_H at the preload [N/m]."""
        return contact.linear_stiffness(self.hertz_constant, self.preload_n)

    @property
    def static_compression(self) -> float:
        return contact.static_compression(self.hertz_constant, self.preload_n)

    # -- roughness
    @property
    def roughness(self) -> RoughnessSpectrum:
        """Combined (rail + wheel) roughness spectrum, offset applied to the rail part."""
        rail = self.rail_roughness.offset(self.roughness_offset_db)
        return rail if self.wheel_roughness is None else combine(rail, self.wheel_roughness)

    def filtered_roughness_psd(self, nu_cpm, part: str = "both") -> np.ndarray:
        """Roughness PSD after the contact filter, G_x(nu) |H(2 pi nu)|^2 [m^3], of the
        combined roughness (``part="both"``), of the rail's alone (``"rail"``, offset applied)
        or of the wheel's alone (``"wheel"``; zero for a smooth wheel)."""
        nu = np.asarray(nu_cpm, dtype=float)
        if part == "both":
            spec = self.roughness
        elif part == "rail":
            spec = self.rail_roughness.offset(self.roughness_offset_db)
        elif self.wheel_roughness is None:
            return np.zeros(nu.shape)
        else:
            spec = self.wheel_roughness
        return spec.psd(nu) * contact.filter_power(
            2 * np.pi * nu, self.patch.rolling_semi_axis_m, self.contact_filter
        )

    def roughness_time_psd(self, freqs_hz) -> np.ndarray:
        """Contact-filtered roughness seen in time at speed v: G_x(f/v)|H|^2 / v [m^2/Hz]."""
        f = np.asarray(freqs_hz, dtype=float)
        return self.filtered_roughness_psd(f / self.speed_mps) / self.speed_mps

    # -- serialisation
    def to_dict(self) -> dict:
        return _encode(self)

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        return _decode(cls, data)


def paper_case(pad: str, speed_kmh: float) -> Scenario:
    """The paper's case ``pad`` in {'soft', 'stiff'} at ``speed_kmh`` (any speed > 0 is
    accepted; the paper uses 200, 300, 400 km/h)."""
    validate.choice("pad", pad, tuple(PADS_NPM))
    v = options.check("speed_kmh", speed_kmh)
    track = Track(pad=Pad(PADS_NPM[pad]), spacing_m=PAPER_SPACING_M)
    return Scenario(name=f"{pad}-{v:g}", track=track, speed_mps=v / 3.6)


CASE_NAMES = tuple(f"{p}-{int(v)}" for p in PADS_NPM for v in SPEEDS_KMH)


def case(name: str) -> Scenario:
    """Parse a case name such as ``stiff-300`` (pad-speed in km/h)."""
    m = re.fullmatch(r"(soft|stiff)-(\d+(?:\.\d+)?)", str(name))
    if not m:
        raise ValueError(f"case = {name!r}: must be <soft|stiff>-<speed km/h>, e.g. " + ", ".join(CASE_NAMES))
    return paper_case(m.group(1), float(m.group(2)))


def from_parameters(
    case_name: str = "stiff-300",
    speed_kmh: float | None = None,
    pad_stiffness_npm: float | None = None,
    roughness_offset_db: float | None = None,
    base: Scenario | None = None,
) -> Scenario:
    """A paper case with optional overrides (None keeps the case's value); what the ROS
    simulator node's parameters map to. ``base``: a scenario (e.g. of a scenario file) to
    override instead of the case."""
    s = case(case_name) if base is None else base
    changes = {}
    if speed_kmh is not None:
        changes["speed_mps"] = options.check("speed_kmh", speed_kmh) / 3.6
    if pad_stiffness_npm is not None:
        options.check("pad_stiffness_npm", pad_stiffness_npm, "pad stiffness_npm")
        pad = s.track.pad  # a datasheet pad keeps its static / dynamic ratio
        static = (
            None
            if pad.static_stiffness_npm is None
            else pad.static_stiffness_npm * pad_stiffness_npm / pad.stiffness_npm
        )
        changes["track"] = s.track.replace(
            pad=replace(pad, stiffness_npm=pad_stiffness_npm, static_stiffness_npm=static)
        )
    if roughness_offset_db is not None:
        changes["roughness_offset_db"] = roughness_offset_db
    return s.replace(**changes) if changes else s


# ----------------------------------------------------------------------------------------
# JSON-able encoding of the (nested, frozen) dataclasses

_TYPES = {
    t.__name__: t
    for t in (Scenario, Track, Rail, Pad, Sleeper, Ballast, Damping, Wheel, WheelMode, RoughnessSpectrum)
    + (Train, Wheelset, TracksideSensor, Measurement)
    + tuple(DEFECT_CLASSES.values())
    + tuple(supportfaults.FAULT_CLASSES.values())
    + (SupportVariability,)
}


def _encode(obj):
    if dataclasses.is_dataclass(obj):
        out = {"__type__": type(obj).__name__}
        for f in dataclasses.fields(obj):
            if f.name in ("defects", "support_faults", "support_variability") and not getattr(obj, f.name):
                continue  # a fault-free scenario encodes as before faults existed (recorded bags)
            out[f.name] = _encode(getattr(obj, f.name))
        return out
    if isinstance(obj, (tuple, list)):
        return [_encode(x) for x in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return str(obj)
    return obj


def _decode(expected, data):
    if isinstance(data, dict) and "__type__" in data:
        cls = _TYPES.get(data["__type__"])
        if cls is None:
            raise ValueError(f"scenario: unknown type {data['__type__']!r}")
        kwargs = {}
        for f in dataclasses.fields(cls):
            if f.name in data and f.init:  # not what __post_init__ derives (drawn supports)
                kwargs[f.name] = _decode(None, data[f.name])
        return cls(**kwargs)
    if isinstance(data, list):
        return tuple(_decode(None, x) for x in data)
    if isinstance(data, str) and data in ("inf", "-inf"):
        return float(data)
    return data
