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
from pathlib import Path

from rollnoise_core import trackside
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the shared timing of bench_train
from bench_train import FS, coach, one_wheel, passage_costs  # noqa: E402

SENSOR = TracksideSensor("midspan", 30.2475)


def main(quick: bool):
    repeats = 2 if quick else 5
    print("host load (1, 5, 15 min):", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    single = one_wheel()
    makers = {"coach": lambda r: Simulator(coach(), fs_hz=FS, seed=r)} | {
        f"coach + 1 sensor, {f}": (
            lambda r, f=f: Simulator(coach((SENSOR,)), fs_hz=FS, seed=r, sensor_form=f)
        )
        for f in trackside.FORMS
    }
    best = passage_costs(repeats, makers, "coach + 1 sensor, table")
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
