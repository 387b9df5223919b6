"""The cost of one trackside sensor in each form of the moving-to-fixed transfer
(trackside.py: ``"table"``, the full table scattered; ``"poles"``, exact heads and a pole
tail), beside one wheel alone.

A coach (4 wheelsets) at 200 km/h over stiff pads at 25.6 kHz, sensors at 12.8 kHz: ns per
engine sample of ``Simulator.advance`` without sensors and with one rail accelerometer
(midspan) in each form, timed only while all four wheels are within the sensor's reach,
interleaved chunk by chunk over repeated passages so that load on the shared machine hits all
alike (minimum per configuration). The cost of the sensor is the difference to the coach
without sensors; one wheel alone is a single wheelset's Simulator.

Then the pole form's kernel alone (tablekernels.scatter_poles on the sensor's own fitted
table): the coach's four wheels crossing the 8.5 m where all are within the sensor's reach at
200 km/h, with forces (the whole kernel) and with zero forces (every wheel's group skipped: the
pole updates, the rings and the output only, the part that does not depend on the wheels); and
the stage's push and its kernel timed inside a coach passage.

Run: python benchmarks/bench_sensor.py [--quick]
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from rollnoise_core import tablekernels, trackside
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the shared timing of bench_train
from bench_train import CHUNK, FS, _in_range, coach, one_wheel, passage_costs  # noqa: E402

SENSOR = TracksideSensor("midspan", 30.2475)


def kernel_alone(repeats: int) -> tuple[float, float, int, float]:
    """ns per sensor sample of the pole kernel with the coach's four wheels in reach, and with
    zero forces; the number of complex poles; engine samples per sensor sample."""
    sim = Simulator(coach((SENSOR,)), fs_hz=FS, seed=0, sensor_form="poles")
    unit = sim.trackside._batches[0][0]
    s, fs, reach = sim.scenario, sim.trackside.fs, sim.sensor_reach
    axles = np.array([w.offset_m for w in s.wheelsets])  # behind the leading wheelset [m]
    load = np.array([w.preload_n for w in s.wheelsets])
    n = int((2 * reach - axles[-1]) / s.speed_mps * fs) // tablekernels.GROUP * tablekernels.GROUP
    front = SENSOR.x_m - reach + axles[-1] + s.speed_mps * np.arange(n) / fs  # the last enters at 0
    pos = np.ascontiguousarray(front[None, :] - axles[:, None])
    rng = np.random.default_rng(0)
    loaded = np.ascontiguousarray(load[:, None] * (1.0 + 0.03 * rng.standard_normal(pos.shape)))
    out = np.empty((len(unit.index), n))
    best = {}
    for name, force in (("wheels", loaded), ("zero", np.zeros_like(loaded))) * repeats:
        arrays = [a.copy() for a in (unit.ring, unit.pring, unit.state, unit.where)]
        t0 = time.perf_counter()
        tablekernels.scatter_poles(unit.head, unit.base, unit.res, unit.lam, unit.rel0, unit.step,
                                   unit.bay_rows, unit.fhead, unit.fbase, unit.fres, *arrays, force, pos,
                                   out)  # fmt: skip
        best[name] = min(best.get(name, np.inf), (time.perf_counter() - t0) / n * 1e9)
    return best["wheels"], best["zero"], unit.lam.size // 2, FS / fs


def stage_split(repeats: int) -> tuple[float, float]:
    """ns per engine sample of the trackside stage's push and of its pole kernel inside it, in a
    coach passage while all four wheels are within the sensor's reach (the least over chunks)."""
    spent = {}

    def timed(name, f):
        def call(*args, **kw):
            t0 = time.perf_counter()
            out = f(*args, **kw)
            spent[name] = spent.get(name, 0.0) + time.perf_counter() - t0
            return out

        return call

    kernel, push = tablekernels.scatter_poles, trackside.TracksideStage.push
    tablekernels.scatter_poles = timed("kernel", kernel)
    trackside.TracksideStage.push = timed("push", push)
    best = {"push": np.inf, "kernel": np.inf}
    try:
        for r in range(repeats):
            sim, seen = Simulator(coach((SENSOR,)), fs_hz=FS, seed=r, sensor_form="poles"), False
            while True:
                spent.clear()
                inside = _in_range(sim.advance(CHUNK).chunk, sim)
                if inside:
                    seen = True
                    for k in best:
                        best[k] = min(best[k], spent[k] / CHUNK * 1e9)
                elif seen:
                    break
    finally:
        tablekernels.scatter_poles, trackside.TracksideStage.push = kernel, push
    return best["push"], best["kernel"]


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
    wheels, zero, n_poles, dcm = kernel_alone(3 if quick else 10)
    print(f"The pole kernel alone ({n_poles} complex poles, a sensor sample every {dcm:g} engine samples):")
    for what, ns in (("four wheels in reach", wheels), ("zero forces", zero)):
        print(f"  {what:22s} {ns:6.1f} ns per sensor sample = {ns / dcm:6.1f} ns per engine sample")
    print(f"  25 % of one wheel alone: {0.25 * single:.1f} ns per engine sample")
    push, kernel = stage_split(repeats)
    print(f"In a coach passage: the stage's push {push:.0f} ns per engine sample, its kernel {kernel:.0f} ns")


if __name__ == "__main__":
    main("--quick" in sys.argv[1:])
