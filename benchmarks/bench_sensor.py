"""The cost of one trackside sensor in each form of the moving-to-fixed transfer
(trackside.py: ``"table"``, the full table scattered; ``"poles"``, exact heads and a pole
tail), beside one wheel alone.

A coach (4 wheelsets) at 200 km/h over stiff pads at 25.6 kHz, sensors at 12.8 kHz: ns per
engine sample of ``Simulator.advance`` without sensors and with one rail accelerometer
(midspan) in each form, timed only while all four wheels are within the sensor's reach,
interleaved chunk by chunk over repeated passages so that load on the shared machine hits all
alike (minimum per configuration). The cost of the sensor is the difference to the coach
without sensors; one wheel alone is a single wheelset's Simulator.

Run: python benchmarks/bench_sensor.py [--quick]
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from rollnoise_core import trackside, train
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

FS = 25600.0
CHUNK = 2048
SENSOR = TracksideSensor("midspan", 30.2475)


def coach(sensors=()):
    s = from_parameters("stiff-300", speed_kmh=200.0)
    return s.replace(train=train.preset("coach", s.wheel), sensors=sensors)


def simulator(s, seed: int, form: str | None = None) -> Simulator:
    """A Simulator whose trackside stage has the given form (the Simulator takes no form
    argument yet: the stage's default is set while it is built)."""
    keep = trackside.DEFAULT_FORM
    trackside.DEFAULT_FORM = form or keep
    try:
        return Simulator(s, fs_hz=FS, seed=seed)
    finally:
        trackside.DEFAULT_FORM = keep


def _in_range(chunk, n_w: int, reach: float) -> bool:
    xs = [chunk[f"wheelset_{k}/contact_position"] for k in range(n_w)]
    lo, hi = min(float(x.min()) for x in xs), max(float(x.max()) for x in xs)
    return abs(SENSOR.x_m - lo) < reach and abs(SENSOR.x_m - hi) < reach


def passage_costs(repeats: int) -> dict:
    """Minimum ns per engine sample per configuration over chunks with all wheels in range."""
    configs = {"coach": (coach(), None)} | {
        f"coach + 1 sensor, {f}": (coach((SENSOR,)), f) for f in trackside.FORMS
    }
    best = {k: np.inf for k in configs}
    for r in range(repeats):
        sims = {k: simulator(s, r, f) for k, (s, f) in configs.items()}
        ref = sims["coach + 1 sensor, table"]
        seen = False
        while True:
            costs, inside = {}, None
            for k, sim in sims.items():
                t0 = time.perf_counter()
                c = sim.advance(CHUNK).chunk
                costs[k] = (time.perf_counter() - t0) / CHUNK * 1e9
                if sim is ref:
                    inside = _in_range(c, 4, ref.sensor_reach)
            if inside:
                seen = True
                for k, ns in costs.items():
                    best[k] = min(best[k], ns)
            elif seen:
                break
    return best


def one_wheel() -> float:
    one = Simulator(from_parameters("stiff-300", speed_kmh=200.0), fs_hz=FS, seed=0)
    one.advance(int(FS))
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(8):
            one.advance(CHUNK)
        best = min(best, (time.perf_counter() - t0) / (8 * CHUNK) * 1e9)
    return best


def main(quick: bool):
    repeats = 2 if quick else 5
    print("host load (1, 5, 15 min):", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    single = one_wheel()
    best = passage_costs(repeats)
    print(f"Coach at 200 km/h over stiff pads, 25.6 kHz, sensor at 12.8 kHz ({repeats} passages):")
    for k, ns in best.items():
        print(f"  {k:30s} {ns:7.0f} ns per engine sample")
    print(f"  one wheel alone: {single:.0f} ns per engine sample")
    for f in trackside.FORMS:
        cost = best[f"coach + 1 sensor, {f}"] - best["coach"]
        print(
            f"  one sensor, form {f!r}: {cost:6.0f} ns per engine sample"
            f" = {cost / single:6.1%} of one wheel alone"
        )


if __name__ == "__main__":
    main("--quick" in sys.argv[1:])
