"""Train: the wheelsets that roll over the simulated rail, and their presets.

A train is a list of wheelsets at fixed distances ``offset_m`` *behind* its leading
wheelset (the first has offset 0). It travels in +x along the track, so wheelset k is at
``x_k(t) = x_train(t) - offset_k``. Each wheelset has its own wheel (rigid mass, modes,
rotation) and static wheel load.

One rail is simulated. The other rail is taken to be identical and to move identically
(symmetric vertical motion): each wheelset is represented by one wheel on the simulated
rail, with the unsprung mass and load per wheel; the roll motion of the wheelset and the
coupling through the axle between the two rails are not modelled [estimate].

Presets. The passenger layouts are those of a typical European passenger coach of the
UIC 567 type (26.4 m over buffers, bogie pivot distance 19 m, axle spacing 2.5 m); the freight
layout is that of a four-axle, 60-foot container wagon of the Sgns type (19.74 m over buffers,
bogie pivot distance 14.2 m, Y25 bogies of 1.8 m wheelbase). The values are representative
of those vehicle types, not those of a particular vehicle [estimate from published type
dimensions]:

=============  ==========================================  ==================  =============
preset         offsets of the wheelsets [m]                length over         static wheel
                                                           buffers [m]         load
=============  ==========================================  ==================  =============
wheelset       0                                           (none)              the scenario's
bogie          0, 2.5                                      (none)              the scenario's
coach          0, 2.5, 19, 21.5                            26.4                the scenario's
short-train    2 coaches: coach, coach + 26.4              52.8                the scenario's
eight-car      8 coaches: coach + 26.4 c, c = 0 ... 7      211.2 (32 axles)    the scenario's
freight-20     20 wagons: 0, 1.8, 14.2, 16.0, + 19.74 c    394.8 (80 axles)    110.4 kN
=============  ==========================================  ==================  =============

(The coach's bogie pivots are at 1.25 and 20.25 m, 19 m apart, and its outer axles 2.45 m from
the buffers; the wagon's pivots at 0.9 and 15.1 m, 14.2 m apart, its outer axles 1.87 m from
the buffers.) The freight preset carries its own load: 22.5 t per axle (EN 15528 line category
D, the common maximum of European freight lines), 110.4 kN per wheel with g = 9.81 m/s². The
other presets carry the scenario's ``preload_n``. A scenario's explicit load replaces either.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from . import validate
from .wheel import Wheel

COACH_LENGTH_M = 26.4
AXLE_SPACING_M = 2.5
BOGIE_CENTRES_M = 19.0
WAGON_LENGTH_M = 19.74
WAGON_AXLE_SPACING_M = 1.8
WAGON_BOGIE_CENTRES_M = 14.2
FREIGHT_WHEEL_LOAD_N = 22.5e3 * 9.81 / 2
MIN_SPACING_M = 1.0
MAX_WHEELSETS = 128
MAX_COUPLING_REACH_M = 5000.0


def check_coupling_reach(value):
    """A coupling reach as scenarios and the Simulator take it (not None): ``"all"`` (every
    pair) or a distance in [MIN_SPACING_M, MAX_COUPLING_REACH_M] [m]; one-line ValueError
    otherwise."""
    if isinstance(value, str) and value != "all":
        raise ValueError(
            f"coupling_reach_m = {value!r}: must be a number in "
            f"[{MIN_SPACING_M:g}, {MAX_COUPLING_REACH_M:g}] m or 'all'"
        )
    if value == "all":
        return value
    return validate.in_range("coupling_reach_m", value, MIN_SPACING_M, MAX_COUPLING_REACH_M, "m")


@dataclass(frozen=True)
class Wheelset:
    """One wheelset on the simulated rail.

    offset_m: distance behind the leading wheelset [m] (>= 0); wheel: its wheel model;
    preload_n: static load of the wheel on the simulated rail [N]."""

    offset_m: float = 0.0
    wheel: Wheel = field(default_factory=Wheel)
    preload_n: float = 65e3

    def __post_init__(self):
        validate.in_range("wheelset offset_m", self.offset_m, 0.0, 2000.0, "m")
        validate.in_range("wheelset preload_n", self.preload_n, 1e3, 5e5, "N")
        if not isinstance(self.wheel, Wheel):
            raise ValueError(f"wheelset wheel = {type(self.wheel).__name__}: must be a rollnoise_core Wheel")


@dataclass(frozen=True)
class Train:
    """Wheelsets in order from the front, with distinct offsets at least ``MIN_SPACING_M``
    apart; length_m: length over buffers used for pass-by averaging [m] (0 = not a vehicle,
    e.g. a single wheelset)."""

    wheelsets: tuple[Wheelset, ...] = (Wheelset(),)
    name: str = "wheelset"
    length_m: float = 0.0

    def __post_init__(self):
        ws = tuple(self.wheelsets)
        object.__setattr__(self, "wheelsets", ws)
        validate.integer("train wheelsets (count)", len(ws), 1, MAX_WHEELSETS)
        offsets = [w.offset_m for w in ws]
        if offsets[0] != 0.0:
            raise ValueError(
                f"train wheelsets[0] offset_m = {offsets[0]:g}: must be 0 (the leading wheelset)"
            )
        for k in range(1, len(ws)):
            if offsets[k] < offsets[k - 1] + MIN_SPACING_M:
                raise ValueError(
                    f"train wheelsets[{k}] offset_m = {offsets[k]:g}: must be >= the previous one "
                    f"+ {MIN_SPACING_M:g} m ({offsets[k - 1] + MIN_SPACING_M:g} m)"
                )
        validate.in_range("train length_m", self.length_m, 0.0, 5000.0, "m")
        if self.length_m and self.length_m < offsets[-1]:
            raise ValueError(
                f"train length_m = {self.length_m:g}: must be 0 or >= the last wheelset offset "
                f"{offsets[-1]:g} m"
            )

    @property
    def offsets_m(self) -> tuple[float, ...]:
        return tuple(w.offset_m for w in self.wheelsets)

    @property
    def n_wheelsets(self) -> int:
        return len(self.wheelsets)

    def replace(self, **changes) -> Train:
        return replace(self, **changes)

    def with_wheel(self, wheel: Wheel, preload_n: float | None = None) -> Train:
        """The same layout with every wheelset's wheel (and preload) replaced."""
        return self.replace(
            wheelsets=tuple(
                replace(w, wheel=wheel, preload_n=w.preload_n if preload_n is None else preload_n)
                for w in self.wheelsets
            )
        )


def _layout(offsets, name, length_m, wheel: Wheel | None, preload_n: float) -> Train:
    wheel = wheel or Wheel()
    return Train(tuple(Wheelset(o, wheel, preload_n) for o in offsets), name, length_m)


def _vehicles(axles: tuple[float, ...], length_m: float, n: int) -> tuple[float, ...]:
    """The axle offsets of ``n`` identical vehicles coupled buffer to buffer."""
    return tuple(c * length_m + o for c in range(n) for o in axles)


_COACH = (0.0, AXLE_SPACING_M, BOGIE_CENTRES_M, BOGIE_CENTRES_M + AXLE_SPACING_M)
_WAGON = (0.0, WAGON_AXLE_SPACING_M, WAGON_BOGIE_CENTRES_M, WAGON_BOGIE_CENTRES_M + WAGON_AXLE_SPACING_M)
#: preset -> (wheelset offsets [m], length over buffers [m], own static wheel load [N] or None)
_PRESETS = {
    "wheelset": ((0.0,), 0.0, None),
    "bogie": (_COACH[:2], 0.0, None),
    "coach": (_COACH, COACH_LENGTH_M, None),
    "short-train": (_vehicles(_COACH, COACH_LENGTH_M, 2), 2 * COACH_LENGTH_M, None),
    "eight-car": (_vehicles(_COACH, COACH_LENGTH_M, 8), 8 * COACH_LENGTH_M, None),
    "freight-20": (_vehicles(_WAGON, WAGON_LENGTH_M, 20), 20 * WAGON_LENGTH_M, FREIGHT_WHEEL_LOAD_N),
}
PRESETS = tuple(_PRESETS)


def nominal_load_n(name: str) -> float | None:
    """The preset's own static wheel load [N] (module docstring), or None: the scenario's."""
    validate.choice("train", name, PRESETS)
    return _PRESETS[name][2]


def preset(name: str, wheel: Wheel | None = None, preload_n: float | None = None) -> Train:
    """A preset train (module docstring), every wheelset with ``wheel`` and ``preload_n`` [N]
    (None: the preset's own load, 65 kN for those that have none)."""
    validate.choice("train", name, PRESETS)
    offsets, length_m, own = _PRESETS[name]
    load = preload_n if preload_n is not None else (own or 65e3)
    return _layout(offsets, name, length_m, wheel, load)
