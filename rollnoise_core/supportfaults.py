"""Support faults: voided (hanging) sleepers, missing fastenings and stiffness steps, with
their ground truth (docs/engine.md §6, docs/defects.md §9).

* :class:`VoidedSleeper` -- support N's half sleeper hangs ``gap_m`` above the ballast: the
  ballast carries no load until the sleeper has moved down by the gap (supports.ONE_SIDED).
  Ballasted track only.
* :class:`MissingFastening` -- the rail is not held at support N (no pad force: a broken or
  missing clip, the rail seat lost).
* :class:`StiffnessStep` -- from x on, the supports' pad and ballast stiffness is F times the
  track's, over a stiff or soft section of ``length_m`` (a bridge, a transition zone).

Support N is at track position ``N d`` (d the support spacing). faultengine.py runs them in
the harmonic engine and gives their ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import validate

FAULT_REACH_M = 10.0  # a fault acts on the wheels within this distance, and they on it [m]
GAP_MAX_M = 0.01  # the largest void accepted [m]


@dataclass(frozen=True)
class VoidedSleeper:
    """Support ``support`` (its index along the track, position support * d) hangs
    ``gap_m`` [m] (0 .. GAP_MAX_M) above the ballast."""

    support: int
    gap_m: float = 1e-3
    type = "voided_sleeper"

    def __post_init__(self):
        validate.integer("voided_sleeper support", self.support, -(10**7), 10**7)
        validate.in_range("voided_sleeper gap_m", self.gap_m, 0.0, GAP_MAX_M, "m")


@dataclass(frozen=True)
class MissingFastening:
    """The rail is not held at support ``support`` (no pad force there)."""

    support: int
    type = "missing_fastening"

    def __post_init__(self):
        validate.integer("missing_fastening support", self.support, -(10**7), 10**7)


@dataclass(frozen=True)
class StiffnessStep:
    """From ``x_m`` [m] on, the pad and ballast stiffness of every support is ``factor``
    (0.1 .. 10) times the track's, over ``length_m`` [m] (1 .. 60), after which the track is
    the nominal one again: a section whose entry is the step (its exit is a step back). The
    engine corrects every support of the section (docs/engine.md §6), so its cost grows with
    the length."""

    x_m: float
    factor: float
    length_m: float = 20.0
    type = "stiffness_step"

    def __post_init__(self):
        validate.in_range("stiffness_step x_m", self.x_m, -1e7, 1e7, "m")
        validate.in_range("stiffness_step factor", self.factor, 0.1, 10.0, "")
        validate.in_range("stiffness_step length_m", self.length_m, 1.0, 60.0, "m")

    def supports(self, spacing_m: float) -> list[int]:
        """The indices of the supports of the section, x_m <= n d < x_m + length_m."""
        first = int(np.ceil(self.x_m / spacing_m - 1e-9))
        last = int(np.ceil((self.x_m + self.length_m) / spacing_m - 1e-9))
        return list(range(first, last))


FAULT_CLASSES = {c.type: c for c in (VoidedSleeper, MissingFastening, StiffnessStep)}
EVENT_TYPES = tuple(FAULT_CLASSES)


def check_on(faults, track) -> None:
    """One-line errors for faults that this track cannot carry."""
    seen, stepped = set(), set()
    for i, f in enumerate(faults):
        if type(f) not in FAULT_CLASSES.values():
            raise ValueError(f"support_faults[{i}]: {type(f).__name__} is not a rollnoise_core support fault")
        if isinstance(f, StiffnessStep):
            section = set(f.supports(track.spacing_m))
            if section & stepped:
                raise ValueError(
                    f"support_faults[{i}] stiffness_step x_m = {f.x_m:g} m: overlaps another step"
                )
            stepped |= section
            continue
        if f.support in seen:
            raise ValueError(f"support_faults[{i}] support = {f.support}: support has two faults")
        seen.add(f.support)
        if isinstance(f, VoidedSleeper) and track.form == "slab":
            raise ValueError(f"support_faults[{i}] voided_sleeper: a slab track has no sleepers")


def positions(faults, spacing_m: float) -> np.ndarray:
    """Track positions of the faults [m]: the faulted supports', a stiffness step's x_m."""
    return np.array([f.x_m if isinstance(f, StiffnessStep) else f.support * spacing_m for f in faults], float)


def correction_supports(scenario) -> list[int]:
    """The supports the harmonic engine corrects (docs/engine.md §6): the faulted ones in the
    order of ``scenario.support_faults``, then those of stiffness steps and the varied ones
    (variability.py), each once."""
    d = scenario.track.spacing_m
    out = [int(f.support) for f in scenario.support_faults if not isinstance(f, StiffnessStep)]
    more = [n for f in scenario.support_faults if isinstance(f, StiffnessStep) for n in f.supports(d)]
    if scenario.support_variability is not None:
        more += [int(n) for n in scenario.support_variability.supports]
    for n in more:
        if n not in out:
            out.append(n)
    return out


def support_factors(scenario) -> dict[int, tuple[float, float, float]]:
    """{support: (pad, ballast, sleeper mass) factors} of the supports that stiffness steps
    and variability change (their factors multiply where both do)."""
    out = dict(scenario.support_variability.factors()) if scenario.support_variability else {}
    for f in scenario.support_faults:
        if isinstance(f, StiffnessStep):
            for n in f.supports(scenario.track.spacing_m):
                p, b, m = out.get(n, (1.0, 1.0, 1.0))
                out[n] = (p * f.factor, b * f.factor, m)
    return out
