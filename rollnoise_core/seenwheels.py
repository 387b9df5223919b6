"""Which wheelsets the engine steps when only what the trackside sensors see is wanted
(``Simulator(wheels="seen")``, docs/engine.md §4.8).

A train splits into coupling groups: the wheelsets that the rail couples (the Simulator's
``coupling`` and ``coupling_reach_m``), joined transitively. A group is stepped from the
sample at which its front wheelset reaches

    x_on = (first sensor point or fault) - reach - v ramp_s - MARGIN_M

to the sample at which its rear wheelset has passed

    x_off = (last sensor point or fault) + reach + MARGIN_M,

``reach`` the sensors' reach, ``v ramp_s`` the distance of a start-up ramp at the current
speed (the warm-up the leading wheelset gets by default, :func:`default_x_start`). It starts
from the static equilibrium, as the whole train does at sample 0, and ramps its roughness and
parametric excitation in over ``ramp_s`` from there, so no start-up transient falls inside any
sensor's reach. With ``wheels = 'seen'`` that ramp is at most RAMP_S (:func:`effective_ramp_s`;
the run still starts where the full ``ramp_s`` puts it, :func:`default_x_start`, so a scenario's
roughness and wheel angles are those of every wheel stepped, and the leading group waits there):
measured against stepping every wheel from a 0.5 s ramp, a coach at 200 km/h enters the reach
with its contact force within 0.019 % (stiff pads) and 0.075 % (soft pads) of its static load
(docs/engine.md §4.8). Before and after, it holds its static equilibrium: force = preload, the
displacements of the static start, velocities and accelerations zero. A group with a measured
wheelset (a measurement chain on a ``wheelset_<k>/...`` channel) is stepped throughout.

Switches fall on multiples of ``kernels.GROUP`` samples of absolute index, found from the
wheelsets' positions, so a run does not depend on how it is chunked. Positions in the track
frame [m], increasing in the direction of travel; indices are engine samples.
"""

from __future__ import annotations

import numpy as np

from .kernels import GROUP
from .scenario import Scenario
from .supportfaults import FAULT_REACH_M, correction_supports

MARGIN_M = 1.0  # beyond the reach and the warm-up [m]
RAMP_S = 0.2  # a coupling group's start-up ramp with wheels = 'seen', at most [s]
PENDING, ACTIVE, DONE = 0, 1, 2


def site_points(scenario: Scenario) -> list[float]:
    """The track positions a run watches [m]: every trackside sensor point (gauges included)
    and every corrected (faulted or varied) support."""
    points = [x for sn in scenario.sensors for x in (sn.x_m, *(sn.shear_gauges_m or ()))]
    return points + [n * scenario.track.spacing_m for n in correction_supports(scenario)]


def effective_ramp_s(ramp_s: float, wheels: str) -> float:
    """The start-up ramp of a run [s]: ``ramp_s``, with ``wheels = 'seen'`` at most RAMP_S, the
    warm-up of every coupling group (module docstring)."""
    return min(ramp_s, RAMP_S) if wheels == "seen" else ramp_s


def default_x_start(scenario: Scenario, ramp_s: float, reach_m: float) -> float:
    """Where the leading wheelset starts by default [m]: at 0, or, with trackside sensors or
    support faults, far enough back that its start-up ramp ends before any of them is within
    ``reach_m`` (at least FAULT_REACH_M with faults)."""
    points = site_points(scenario)
    if not (points and scenario.kinematics == "moving"):
        return 0.0
    reach = max(reach_m, FAULT_REACH_M) if correction_supports(scenario) else reach_m
    return min(points) - reach - scenario.speed_mps * ramp_s - MARGIN_M


def coupling_groups(n_w: int, pairs) -> list[tuple[int, ...]]:
    """The connected groups of wheelsets ``0 .. n_w - 1`` joined by the coupled ``pairs``
    (a, b), each sorted, in the order of their first wheelset."""
    root = list(range(n_w))

    def find(a):
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    for a, b in pairs:
        root[find(a)] = find(b)
    groups: dict[int, list[int]] = {}
    for a in range(n_w):
        groups.setdefault(find(a), []).append(a)
    return sorted(tuple(g) for g in groups.values())


class SeenWheels:
    """The stepping windows of the coupling groups of ``scenario`` (module docstring).

    pairs: the ordered pairs the rail couples; reach_m: the sensors' reach [m]; ramp_s: the
    start-up ramp [s]; start: the track position of the leading wheelset at sample 0 [m].
    ``active`` (uint8 per wheelset) says which are stepped now, ``started`` the engine sample
    from which each ramps in (its blend origin), ``span(a)`` the samples it was stepped."""

    def __init__(self, scenario: Scenario, pairs, reach_m: float, ramp_s: float, start_m: float):
        points = site_points(scenario)
        if not points or scenario.kinematics != "moving":
            raise ValueError(
                "wheels = 'seen': needs trackside sensors or support faults, and moving kinematics"
            )
        n_w = len(scenario.wheelsets)
        self._lo, self._hi = min(points), max(points)
        self.reach, self.ramp_s = reach_m, ramp_s
        self.groups = coupling_groups(n_w, pairs)
        offsets = np.array([w.offset_m for w in scenario.wheelsets])
        self._front = np.array([offsets[list(g)].min() for g in self.groups])
        self._rear = np.array([offsets[list(g)].max() for g in self.groups])
        measured = {
            int(m.channel.split("/")[0].split("_")[1])
            for m in scenario.measurements
            if m.channel.startswith("wheelset_")
        }
        self.always = np.array([bool(measured & set(g)) for g in self.groups])
        self.active = np.zeros(n_w, np.uint8)
        self.started = np.zeros(n_w)
        self._on = np.full(n_w, np.inf)  # first and one past the last sample stepped
        self._off = np.full(n_w, np.inf)
        self.status = np.full(len(self.groups), PENDING)
        self.set_speed(scenario.speed_mps)
        for g, wheels in enumerate(self.groups):  # the groups stepped from sample 0
            if self.always[g] or start_m - self._front[g] >= self.x_on:
                self.status[g] = ACTIVE
                self.active[list(wheels)] = 1
                self._on[list(wheels)] = 0

    def set_speed(self, speed_mps: float) -> None:
        """The window at a (new) speed [m/s]: the warm-up is a ramp at that speed."""
        self.x_on = self._lo - self.reach - speed_mps * self.ramp_s - MARGIN_M
        self.x_off = self._hi + self.reach + MARGIN_M

    def switches(self, i0: int, n: int, position) -> list[tuple[int, int, bool]]:
        """The switches (index, group, on) in engine samples ``i0 .. i0 + n - 1`` (``i0`` and
        ``n`` multiples of GROUP), in index order; ``position(idx)`` gives the leading
        wheelset's track position [m] at engine samples ``idx``. A group that would be switched
        on and off at the same sample is never stepped."""
        idx = np.arange(i0, i0 + n, GROUP)
        lead = position(idx.astype(float))
        out = []
        for g in range(len(self.groups)):
            if self.always[g] or self.status[g] == DONE:
                continue
            on = i0
            if self.status[g] == PENDING:
                hit = np.flatnonzero(lead - self._front[g] >= self.x_on)
                if hit.size == 0:
                    continue
                on = int(idx[hit[0]])
            gone = np.flatnonzero((lead - self._rear[g] > self.x_off) & (idx >= on))
            off = int(idx[gone[0]]) if gone.size else None
            if self.status[g] == PENDING and on != off:
                out.append((on, g, True))
            if off is not None:
                out.append((off, g, False))
        return sorted(out)

    def switch(self, g: int, on: bool, index: int) -> tuple[int, ...]:
        """Record the switch of group ``g`` at engine sample ``index``; its wheelsets."""
        wheels = self.groups[g]
        if on and self.status[g] == PENDING:
            self.status[g] = ACTIVE
            self.active[list(wheels)] = 1
            self.started[list(wheels)] = index
            self._on[list(wheels)] = index
        elif not on:
            if self.status[g] == PENDING:
                self._on[list(wheels)] = index
            self.status[g] = DONE
            self.active[list(wheels)] = 0
            self._off[list(wheels)] = index
        return wheels

    def stepped_in(self, a: int, lo: int, hi: int) -> bool:
        """Whether wheelset ``a`` was stepped at any engine sample in ``lo .. hi - 1``."""
        return self._on[a] < hi and self._off[a] > lo

    def at_rest(self, a: int, i0: int, n: int, half: int) -> np.ndarray:
        """For samples ``i0 .. i0 + n - 1``: whether wheelset ``a`` rested at every sample
        within ``half`` of it (a stencil of ``2 half + 1`` sees a constant)."""
        idx = np.arange(i0, i0 + n)
        return (idx + half < self._on[a]) | (idx - half >= self._off[a])

    def describe(self, upto: int) -> dict:
        """The mode, the groups and the share of the wheelset-samples stepped up to engine
        sample ``upto`` (Simulator.stats["wheels"])."""
        on, off = np.minimum(self._on, upto), np.minimum(self._off, upto)
        done = float(np.sum(np.maximum(off - on, 0)))
        return {"mode": "seen", "groups": len(self.groups), "stepped_share": done / max(1, on.size * upto)}
