"""Support faults: voided (hanging) sleepers and missing fastenings, with their ground truth
(docs/engine.md §6, docs/defects.md §6).

* :class:`VoidedSleeper` -- support N's half sleeper hangs ``gap_m`` above the ballast: the
  ballast carries no load until the sleeper has moved down by the gap (supports.ONE_SIDED).
  Ballasted track only.
* :class:`MissingFastening` -- the rail is not held at support N (no pad force: a broken or
  missing clip, the rail seat lost).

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


FAULT_CLASSES = {c.type: c for c in (VoidedSleeper, MissingFastening)}
EVENT_TYPES = tuple(FAULT_CLASSES)


def check_on(faults, track) -> None:
    """One-line errors for faults that this track cannot carry."""
    seen = set()
    for i, f in enumerate(faults):
        if type(f) not in FAULT_CLASSES.values():
            raise ValueError(f"support_faults[{i}]: {type(f).__name__} is not a rollnoise_core support fault")
        if f.support in seen:
            raise ValueError(f"support_faults[{i}] support = {f.support}: support has two faults")
        seen.add(f.support)
        if isinstance(f, VoidedSleeper) and track.form == "slab":
            raise ValueError(f"support_faults[{i}] voided_sleeper: a slab track has no sleepers")


def positions(faults, spacing_m: float) -> np.ndarray:
    """Track positions of the faulted supports [m]."""
    return np.array([f.support * spacing_m for f in faults], float)
