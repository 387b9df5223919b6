"""Deterministic defects added to the random roughness, and their ground truth (docs/defects.md).

Every defect is a frozen dataclass in SI units; :class:`DefectInput` turns the defects of a
scenario into the input each wheelset's contact sees and into ground-truth events.

Wheel defects (on one wheelset, recurring once per revolution, i.e. every rolling
circumference 2 pi R of the wheelset's travel):

* :class:`WheelFlat` -- a new flat (a chord of length L: depth d = R (1 - cos(asin(L / 2R))),
  about L^2 / 8R) or a rounded (worn) flat of depth d and length L with the radius reduced
  by (d/2)(1 + cos(2 pi s / L)), |s| <= L/2 along the tread;
* :class:`OutOfRound` -- polygonisation: radius R + A cos(n phi + phase).

Rail defects (fixed in track position; every wheelset meets them at its own time):

* :class:`RailJoint` -- a dipped joint of depth d and length l after Kabo, Nielsen & Ekberg
  (2006): depth d(1 - cos(pi xi / l)) for 0 <= xi <= l/2 and d(1 + cos(pi xi / l)) for
  l/2 < xi <= l, xi measured from the start of the dip (x_m - l/2), optionally a height step
  (the rail after the joint higher by ``step_m``) and an open gap of ``gap_m`` at x_m;
* :class:`Corrugation` -- a sinusoidal or multi-harmonic rail profile between x_start_m and
  x_end_m with raised-cosine tapers, contact-filtered like the roughness.

How the geometry enters the contact. The flats and the joint are turned into the trajectory
of the wheel centre, never the raw profile (Pieringer, Kropp & Nielsen, Wear 2014: a Hertz
spring fed with the raw flat profile gives large errors; fed with the wheel-centre trajectory
it is close to a non-Hertzian 3-D model):

* wheel defects: for a wheel of polar profile rho(phi) rolling without slip on a straight
  rail, the centre height above the rail at rotation psi is the support function
  h(psi) = max_phi rho(phi) cos(phi - psi) and the centre advances dx = h(psi) dpsi. For a new
  flat this is a pivot about the flat's edges: z(u) = sqrt(R^2 - (L/2 - |u|)^2) - R for
  |u| <= L/2, u the centre's distance from the flat's middle (closed form, exact);
* rail defects: the centre height over a rail profile y(x) is max over x' of
  y(x') + sqrt(R^2 - (x - x')^2) - R (the wheel bridges the kink of the dip and the gap);
* corrugation and out-of-round: the curvature of the profile stays below the wheel's (the
  constructors check it), so the trajectory is the profile itself; both are multiplied by
  the contact filter at their wavenumbers.

Signs follow the package (docs/physics.md §1.2): the input r is positive for a bump, so a
flat or a dip gives r < 0 (the wheel centre drops).

Ground truth (:class:`GroundTruthEvent`): ``flat_impact`` every time a flat's middle
reaches the contact (the kink of the trajectory, where the wheel's downward motion is
reversed), ``joint_passage`` when a wheelset's centre passes a joint (x_m),
``corrugation_entry`` / ``corrugation_exit`` when it passes x_start_m / x_end_m. Each event is
stamped with the nearest sample.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from . import contact, validate

DEFECT_TYPES = ("wheel_flat", "rail_joint", "corrugation", "out_of_round")
EVENT_TYPES = ("flat_impact", "joint_passage", "corrugation_entry", "corrugation_exit")
GRID_M = 2e-5  # spacing of the tabulated wheel trajectories [m]
RAIL_GRID_M = 1e-4  # and of the rail trajectories (interpolation error < 1e-8 m at curvature 1/R)
MAX_FLAT_M = 0.25  # longest flat accepted [m] (an order of magnitude above removal limits)


def _pos(name, value, unit):
    return validate.positive(name, value, unit)


@dataclass(frozen=True)
class WheelFlat:
    """A flat on the tread of wheelset ``wheelset``.

    length_m: chord L of a new flat, or the length of a rounded flat [m]; depth_m: its
    depth d [m]. A new flat (``rounded=False``) takes one of the two (the other follows from
    d = R (1 - cos(asin(L / 2R)))); a rounded flat needs both. angle_rad: where the flat's
    middle is on the wheel at sample 0, as the rolling distance R * angle_rad the wheelset
    travels before the middle reaches the contact, in [0, 2 pi)."""

    wheelset: int = 0
    length_m: float | None = None
    depth_m: float | None = None
    rounded: bool = False
    angle_rad: float = 0.0

    type = "wheel_flat"

    def __post_init__(self):
        validate.integer("wheel_flat wheelset", self.wheelset, 0)
        if not isinstance(self.rounded, bool):
            raise ValueError(f"wheel_flat rounded = {self.rounded!r}: must be true or false")
        validate.in_range("wheel_flat angle_rad", self.angle_rad, 0.0, 2 * math.pi, "rad", hi_open=True)
        given = [k for k in ("length_m", "depth_m") if getattr(self, k) is not None]
        if self.rounded and len(given) != 2:
            raise ValueError("wheel_flat: a rounded flat needs both length_m and depth_m")
        if not self.rounded and len(given) != 1:
            raise ValueError("wheel_flat: a new flat takes one of length_m and depth_m (the other follows)")
        if self.length_m is not None:
            validate.in_range("wheel_flat length_m", self.length_m, 0.0, MAX_FLAT_M, "m", lo_open=True)
        if self.depth_m is not None:
            _pos("wheel_flat depth_m", self.depth_m, "m")

    def geometry(self, radius_m: float) -> tuple[float, float]:
        """(length, depth) [m] on a wheel of radius R; one line if it cannot exist there."""
        r = radius_m
        if self.rounded:
            length, depth = float(self.length_m), float(self.depth_m)
            # the worn profile must stay convex: (d/2)(2 pi / L)^2 < 1 / R
            d_max = length**2 / (2 * math.pi**2 * r)
            if depth >= d_max:
                raise ValueError(
                    f"wheel_flat depth_m = {depth:g}: must be < {d_max:.6g} m for a rounded flat "
                    f"{length:g} m long on a wheel of radius {r:g} m (else the tread is not convex)"
                )
            return length, depth
        if self.length_m is not None:
            length = float(self.length_m)
            if length >= 2 * r:
                raise ValueError(
                    f"wheel_flat length_m = {length:g}: must be < {2 * r:g} m (the wheel's diameter)"
                )
            return length, r * (1 - math.cos(math.asin(length / (2 * r))))
        depth = float(self.depth_m)
        d_max = r * (1 - math.cos(math.asin(MAX_FLAT_M / (2 * r))))
        if depth > d_max:
            raise ValueError(
                f"wheel_flat depth_m = {depth:g}: must be in (0, {d_max:.6g}] m on a wheel of radius {r:g} m"
            )
        return 2 * r * math.sin(math.acos(1 - depth / r)), depth

    def check_on(self, scenario) -> None:
        _check_wheelset("wheel_flat", self.wheelset, scenario)
        self.geometry(scenario.wheelsets[self.wheelset].wheel.radius_m)


@dataclass(frozen=True)
class OutOfRound:
    """Polygonisation of wheelset ``wheelset``: radius R + amplitude_m cos(order phi +
    phase_rad), phi the angle on the wheel from the contact point at sample 0 in the rolling
    direction [rad]; order n >= 1, amplitude A [m] < R / n^2 (a convex tread)."""

    wheelset: int = 0
    order: int = 1
    amplitude_m: float = 1e-5
    phase_rad: float = 0.0

    type = "out_of_round"

    def __post_init__(self):
        validate.integer("out_of_round wheelset", self.wheelset, 0)
        validate.integer("out_of_round order", self.order, 1, 50)
        _pos("out_of_round amplitude_m", self.amplitude_m, "m")
        validate.finite("out_of_round phase_rad", self.phase_rad, "rad")

    def check_on(self, scenario) -> None:
        _check_wheelset("out_of_round", self.wheelset, scenario)
        r = scenario.wheelsets[self.wheelset].wheel.radius_m
        a_max = r / self.order**2
        if self.amplitude_m >= a_max:
            raise ValueError(
                f"out_of_round amplitude_m = {self.amplitude_m:g}: must be < {a_max:.6g} m "
                f"(R / order^2: else the tread is not convex)"
            )


@dataclass(frozen=True)
class RailJoint:
    """A dipped rail joint or weld at track position ``x_m`` [m] (the middle of the dip):
    depth_m d >= 0 and length_m l > 0 of the dip (Kabo, Nielsen & Ekberg 2006 shape, module
    docstring), step_m: height of the rail after the joint above the rail before it [m]
    (either sign), gap_m: width of an open gap at x_m [m] (>= 0, < 0.1 m)."""

    x_m: float = 0.0
    depth_m: float = 0.0
    length_m: float = 1.0
    step_m: float = 0.0
    gap_m: float = 0.0

    type = "rail_joint"

    def __post_init__(self):
        validate.in_range("rail_joint x_m", self.x_m, -1e6, 1e6, "m")
        validate.in_range("rail_joint depth_m", self.depth_m, 0.0, 0.02, "m")
        validate.in_range("rail_joint length_m", self.length_m, 0.0, 10.0, "m", lo_open=True)
        validate.in_range("rail_joint step_m", self.step_m, -0.005, 0.005, "m")
        validate.in_range("rail_joint gap_m", self.gap_m, 0.0, 0.1, "m", hi_open=True)
        if self.depth_m == 0.0 and self.step_m == 0.0 and self.gap_m == 0.0:
            raise ValueError("rail_joint: depth_m, step_m and gap_m are all 0; give at least one")

    def check_on(self, scenario) -> None:
        pass


@dataclass(frozen=True)
class Corrugation:
    """Rail corrugation from x_start_m to x_end_m [m]: amplitude_m A (of the first harmonic)
    at wavelength_m lambda; harmonics: relative amplitudes of harmonics 1, 2, ... (default a
    pure sinusoid); phase_rad at x_start_m; taper_m: length of the raised-cosine fade at each
    end [m]. Every harmonic's wavelength must exceed the contact patch length 2a."""

    x_start_m: float = 0.0
    x_end_m: float = 10.0
    wavelength_m: float = 0.05
    amplitude_m: float = 1e-5
    harmonics: tuple[float, ...] = (1.0,)
    phase_rad: float = 0.0
    taper_m: float = 0.5

    type = "corrugation"

    def __post_init__(self):
        validate.in_range("corrugation x_start_m", self.x_start_m, -1e6, 1e6, "m")
        validate.in_range("corrugation x_end_m", self.x_end_m, self.x_start_m, 1e6, "m", lo_open=True)
        validate.in_range("corrugation wavelength_m", self.wavelength_m, 0.0, 2.0, "m", lo_open=True)
        validate.in_range("corrugation amplitude_m", self.amplitude_m, 0.0, 5e-3, "m", lo_open=True)
        h = tuple(validate.finite("corrugation harmonics", x) for x in self.harmonics)
        if not h:
            raise ValueError("corrugation harmonics = (): must hold at least one relative amplitude")
        object.__setattr__(self, "harmonics", h)
        validate.finite("corrugation phase_rad", self.phase_rad, "rad")
        span = self.x_end_m - self.x_start_m
        validate.in_range("corrugation taper_m", self.taper_m, 0.0, span / 2, "m")

    def check_on(self, scenario) -> None:
        for a, ws in enumerate(scenario.wheelsets):
            sa = scenario.for_wheelset(a)
            patch = 2 * sa.patch.rolling_semi_axis_m
            shortest = self.wavelength_m / len(self.harmonics)
            if shortest <= patch:
                raise ValueError(
                    f"corrugation wavelength_m = {self.wavelength_m:g}: harmonic {len(self.harmonics)} "
                    f"(lambda / {len(self.harmonics)}) must be > the contact patch length {patch:.4g} m"
                )
            top = max(abs(c) for c in self.harmonics) * len(self.harmonics)
            curv = self.amplitude_m * top * (2 * np.pi * len(self.harmonics) / self.wavelength_m) ** 2
            if curv >= 1 / ws.wheel.radius_m:
                a_max = self.amplitude_m / (curv * ws.wheel.radius_m)
                raise ValueError(
                    f"corrugation amplitude_m = {self.amplitude_m:g}: must be < {a_max:.4g} m at this "
                    f"wavelength (the profile must curve less than the wheel)"
                )


DEFECT_CLASSES = {c.type: c for c in (WheelFlat, RailJoint, Corrugation, OutOfRound)}


def _check_wheelset(kind, k, scenario):
    n = len(scenario.wheelsets)
    if k >= n:
        raise ValueError(f"{kind} wheelset = {k}: must be an integer in [0, {n - 1}]")


def parameters(defect) -> dict:
    """The defect as a JSON-able dict, with its ``type``."""
    d = {"type": defect.type}
    for f in fields(defect):
        v = getattr(defect, f.name)
        d[f.name] = list(v) if isinstance(v, tuple) else v
    return d


@dataclass(frozen=True)
class GroundTruthEvent:
    """Where and when a defect acts: ``type`` (EVENT_TYPES), ``wheelset``, ``sample_index``
    (the nearest engine sample), ``stamp_s`` = sample_index / fs [s], ``x_m`` the track
    position of the wheelset's centre at that sample [m], ``defect`` the index of the defect
    in the scenario's list, ``parameters`` its parameters (:func:`parameters`) and ``fs_hz``
    the engine rate [Hz] its sample_index counts."""

    type: str
    wheelset: int
    sample_index: int
    stamp_s: float
    x_m: float
    defect: int
    parameters: dict
    fs_hz: float = float("nan")

    def to_dict(self) -> dict:
        return asdict(self)


# ----------------------------------------------------------------------------------------
# trajectories


def flat_trajectory(radius_m: float, length_m: float, u_m) -> np.ndarray:
    """Wheel-centre drop [m] (<= 0) of a new flat of chord L at distances u [m] of the centre
    from the flat's middle: sqrt(R^2 - (L/2 - |u|)^2) - R for |u| <= L/2, else 0."""
    u = np.abs(np.asarray(u_m, float))
    inside = u <= length_m / 2
    arm = np.where(inside, length_m / 2 - u, 0.0)
    return np.where(inside, np.sqrt(radius_m**2 - arm**2) - radius_m, 0.0)


def wheel_trajectory(radius_m: float, drop_m, phi_rad) -> tuple[np.ndarray, np.ndarray]:
    """Wheel-centre trajectory of a wheel whose radius is R - drop(phi) near phi = 0 (uniform
    grid ``phi_rad``, drop 0 at both ends): returns (x, z) with x the centre's travel from
    phi = 0 [m] and z = h - R the centre height change [m], from the support function
    h(psi) = max_phi rho(phi) cos(phi - psi) and dx = h dpsi (rolling without slip)."""
    phi = np.asarray(phi_rad, float)
    rho = radius_m - np.asarray(drop_m, float)
    dphi = phi[1] - phi[0]
    # the support point lies within +-w of psi: w bounds the angle at which a point of the
    # profile can still be the lowest one (drop range / R, generous)
    w = max(4, int(np.ceil(np.sqrt(2 * (rho.max() - rho.min() + 1e-12) / radius_m) / dphi)) + 2)
    pad = np.concatenate([np.full(w, radius_m), rho, np.full(w, radius_m)])
    padphi = phi[0] + dphi * np.arange(-w, phi.size + w)
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * w + 1)
    winphi = np.lib.stride_tricks.sliding_window_view(padphi, 2 * w + 1)
    h = np.max(win * np.cos(winphi - phi[:, None]), axis=1)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * dphi)])
    return x + phi[0] * radius_m, h - radius_m


def rail_trajectory(radius_m: float, x_m, y_m) -> np.ndarray:
    """Wheel-centre height change [m] over a rail profile y(x) (uniform grid, height positive
    up, NaN where there is no rail: a gap): max over x' of y(x') + sqrt(R^2 - (x - x')^2) - R."""
    x = np.asarray(x_m, float)
    y = np.where(np.isnan(y_m), -np.inf, np.asarray(y_m, float))
    dx = x[1] - x[0]
    finite = y[np.isfinite(y)]
    span = finite.max() - finite.min() + 1e-12
    gap = int(np.sum(~np.isfinite(y)))
    w = int(np.ceil(np.sqrt(2 * radius_m * span) / dx)) + gap + 2
    pad = np.concatenate([np.full(w, y[0]), y, np.full(w, y[-1])])
    offs = dx * np.arange(-w, w + 1)
    arc = np.sqrt(np.maximum(radius_m**2 - offs**2, 0.0)) - radius_m
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * w + 1)
    return np.max(win + arc[None, :], axis=1)


def joint_profile(joint: RailJoint, x_m) -> np.ndarray:
    """Rail height [m] (positive up, NaN in the gap) of a joint at positions x [m]: minus the
    Kabo-Nielsen-Ekberg dip, plus the step after x_m."""
    x = np.asarray(x_m, float)
    d, ell = joint.depth_m, joint.length_m
    xi = x - (joint.x_m - ell / 2)
    dip = np.where(
        (xi >= 0) & (xi <= ell / 2),
        d * (1 - np.cos(np.pi * xi / ell)),
        np.where((xi > ell / 2) & (xi <= ell), d * (1 + np.cos(np.pi * xi / ell)), 0.0),
    )
    y = -dip + np.where(x > joint.x_m, joint.step_m, 0.0)
    if joint.gap_m > 0:
        y = np.where(np.abs(x - joint.x_m) < joint.gap_m / 2, np.nan, y)
    return y


def corrugation_profile(c: Corrugation, x_m, semi_axis_m: float, filter_kind: str) -> np.ndarray:
    """Contact-filtered corrugation height [m] at positions x [m] (0 outside the span)."""
    x = np.asarray(x_m, float)
    out = np.zeros_like(x)
    inside = (x >= c.x_start_m) & (x <= c.x_end_m)
    if not inside.any():
        return out
    xi = x[inside] - c.x_start_m
    span = c.x_end_m - c.x_start_m
    w = np.ones_like(xi)
    if c.taper_m > 0:
        edge = np.minimum(xi, span - xi) / c.taper_m
        w = np.where(edge < 1, 0.5 - 0.5 * np.cos(np.pi * np.clip(edge, 0, 1)), 1.0)
    total = np.zeros_like(xi)
    for k, rel in enumerate(c.harmonics, start=1):
        kk = 2 * np.pi * k / c.wavelength_m
        h = float(contact.filter_amplitude(np.array([kk]), semi_axis_m, filter_kind)[0])
        total += rel * h * np.sin(kk * xi + k * c.phase_rad)
    out[inside] = c.amplitude_m * w * total
    return out


# ----------------------------------------------------------------------------------------
# the input of a simulation


class _Table:
    """A tabulated function of track distance, zero outside [x0, x0 + (n-1) dx]."""

    def __init__(self, x0: float, dx: float, z: np.ndarray):
        self.x0, self.dx, self.z = x0, dx, np.asarray(z, float)
        self.x1 = x0 + dx * (self.z.size - 1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.interp(x, self.x0 + self.dx * np.arange(self.z.size), self.z, left=0.0, right=0.0)


class DefectInput:
    """The deterministic input of each wheelset (m, positive for a bump) and the ground-truth
    events of a scenario's defects. ``rolled`` positions are those of the wheelset's centre
    along the track [m] (with ``kinematics='stationary'``: where it would be if it moved)."""

    def __init__(self, scenario, fs_hz: float):
        self.fs = float(fs_hz)
        self.defects = tuple(scenario.defects)
        self.n_w = len(scenario.wheelsets)
        self.wheel_defects = [[] for _ in range(self.n_w)]  # (index, circumference, table|None, defect)
        self.rail_defects = [[] for _ in range(self.n_w)]  # (index, table or None, defect)
        for i, d in enumerate(self.defects):
            if isinstance(d, (WheelFlat, OutOfRound)):
                radius = scenario.wheelsets[d.wheelset].wheel.radius_m
                table = self._flat_table(d, radius) if isinstance(d, WheelFlat) else None
                self.wheel_defects[d.wheelset].append((i, 2 * np.pi * radius, table, d))
            else:
                for a in range(self.n_w):
                    sa = scenario.for_wheelset(a)
                    if isinstance(d, RailJoint):
                        table = self._joint_table(d, sa.wheel.radius_m)
                    else:
                        table = (sa.patch.rolling_semi_axis_m, sa.contact_filter)
                    self.rail_defects[a].append((i, table, d))
        self.params = [parameters(d) for d in self.defects]

    @staticmethod
    def _flat_table(flat: WheelFlat, radius: float) -> _Table:
        length, depth = flat.geometry(radius)
        if not flat.rounded:
            u = np.arange(-length / 2, length / 2 + GRID_M / 2, GRID_M)
            return _Table(u[0], GRID_M, flat_trajectory(radius, length, u))
        half = length / (2 * radius) * 1.5  # angles beyond the flat: rho = R
        n = int(np.ceil(2 * half * radius / GRID_M)) | 1
        phi = np.linspace(-half, half, n)
        s = phi * radius
        drop = np.where(np.abs(s) <= length / 2, 0.5 * depth * (1 + np.cos(2 * np.pi * s / length)), 0.0)
        x, z = wheel_trajectory(radius, drop, phi)
        x = x - x[n // 2]  # the flat's middle (psi = 0) at u = 0
        grid = np.arange(x[0], x[-1], GRID_M)
        return _Table(grid[0], GRID_M, np.interp(grid, x, z))

    @staticmethod
    def _joint_table(joint: RailJoint, radius: float) -> _Table:
        margin = 0.1 + joint.gap_m
        lo, hi = joint.x_m - joint.length_m / 2 - margin, joint.x_m + joint.length_m / 2 + margin
        x = lo + RAIL_GRID_M * np.arange(int(np.ceil((hi - lo) / RAIL_GRID_M)) + 1)
        table = _Table(x[0], RAIL_GRID_M, rail_trajectory(radius, x, joint_profile(joint, x)))
        table.after = joint.step_m  # the level beyond the table
        return table

    def input(self, a: int, rolled: np.ndarray) -> np.ndarray:
        """Input of wheelset a [m] at its rolled positions (a 1-D array)."""
        out = np.zeros(rolled.size)
        for _, circ, table, d in self.wheel_defects[a]:
            if isinstance(d, WheelFlat):
                # distance from the nearest passage of the flat's middle
                centre = d.angle_rad * circ / (2 * np.pi)
                u = rolled - self._x0[a] - centre
                u = u - circ * np.round(u / circ)
                out += table(u)
            else:
                k = d.order / (circ / (2 * np.pi))
                out += d.amplitude_m * np.cos(k * (rolled - self._x0[a]) + d.phase_rad)
        for _, table, d in self.rail_defects[a]:
            if isinstance(d, RailJoint):
                out += table(rolled) + np.where(rolled > table.x1, table.after, 0.0)
            else:
                out += corrugation_profile(d, rolled, *table)
        return out

    def start(self, rolled0: np.ndarray):
        """The rolled position of every wheelset at sample 0 (the wheel angles refer to it)."""
        self._x0 = np.asarray(rolled0, float)

    def events(
        self, i0: int, n: int, seg_m: float, seg_index: int, step_m: float, offsets_m
    ) -> list[GroundTruthEvent]:
        """Events with sample index in [i0, i0 + n): the leading wheelset is at
        seg_m + step_m (k - seg_index) at sample k (constant speed since seg_index), wheelset a
        offsets_m[a] behind it (the positions the engine computes, bit for bit)."""
        if step_m <= 0:
            return []
        out = []
        for a in range(self.n_w):
            pos = _Positions(seg_m, seg_index, step_m, float(offsets_m[a]))
            lo, hi = pos(i0) - 0.5 * step_m, pos(i0 + n) - 0.5 * step_m  # nearest-sample cells
            for i, circ, _, d in self.wheel_defects[a]:
                if not isinstance(d, WheelFlat):
                    continue
                centre = self._x0[a] + d.angle_rad * circ / (2 * np.pi)
                m0 = int(np.ceil((lo - centre) / circ)) - 1
                for m in range(m0, m0 + 3 + int((hi - lo) / circ)):
                    out.append(self._event("flat_impact", a, centre + m * circ, i, i0, n, pos))
            for i, _, d in self.rail_defects[a]:
                if isinstance(d, RailJoint):
                    out.append(self._event("joint_passage", a, d.x_m, i, i0, n, pos))
                else:
                    out.append(self._event("corrugation_entry", a, d.x_start_m, i, i0, n, pos))
                    out.append(self._event("corrugation_exit", a, d.x_end_m, i, i0, n, pos))
        out = [e for e in out if e is not None]
        out.sort(key=lambda e: (e.sample_index, e.wheelset, e.defect))
        return out

    def _event(self, kind, a, x, i, i0, n, pos):
        k = pos.index(x)
        if not i0 <= k < i0 + n:
            return None
        return GroundTruthEvent(kind, a, k, k / self.fs, pos(k), i, dict(self.params[i]), self.fs)


class _Positions:
    """Rolled position of one wheelset at sample k, as the engine computes it."""

    def __init__(self, seg_m, seg_index, step_m, offset_m):
        self.seg, self.si, self.step, self.off = seg_m, seg_index, step_m, offset_m

    def __call__(self, k: int) -> float:
        return float((self.seg + self.step * (k - self.si)) - self.off)

    def index(self, x: float) -> int:
        """The sample nearest to position x."""
        return self.si + int(math.floor((x + self.off - self.seg) / self.step + 0.5))
