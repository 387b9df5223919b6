"""Compile the numba kernels into numba's on-disk cache: ``python -m rollnoise_core.warmup``.

Why: a process that compiles a kernel runs the code LLVM produced in that process, and the
kernels that vectorise their sums with ``fastmath`` reassociation (``run_harmonic``,
``_late_tails`` and what they inline) then give results that differ in the last bits
(measured: 2.7e-14 relative on the contact force after 4 s) from a process that loads the same
kernels from the cache. Every process that loads them agrees bit for bit. ``make setup`` runs
this module after installing the package, so that every later process (the ROS nodes, the
tests, a sweep's workers) loads the kernels and all of them agree.

It runs each engine path once on small tables (12.8 kHz, 20 ms impulse responses) so that every
kernel is compiled with the argument types the real runs use: one wheel on the harmonic and on
the table engine (discrete and continuous support), a bogie (the couplings) with a trackside
sensor and a measurement chain, and the bogie at 25.6 kHz (the sensor's decimator) with the
sensor's full-table form.

numba keys its cache by the path of the source file, so run it on the installed package: from a
directory other than a checkout, or with ``python -P`` (``make setup`` does); it prints the path
it compiled.
"""

from __future__ import annotations

import sys
import tempfile
import time

from .scenario import from_parameters
from .sensors import Measurement, TracksideSensor
from .timedomain import Simulator
from .train import preset


def main() -> int:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rollnoise-warmup-") as tmp:
        import os

        os.environ["ROLLNOISE_CACHE"] = tmp  # small tables of no use later: not in the user's cache
        s = from_parameters("soft-300")
        small = {"fs_hz": 12800.0, "f_max_hz": 5000.0, "ir_length_s": 0.02, "ramp_s": 0.05}
        for engine, support in (("harmonic", "discrete"), ("table", "discrete"), ("table", "continuous")):
            Simulator(s, engine=engine, support=support, **small).advance(512)
        d = s.track.spacing_m
        bogie = s.replace(
            train=preset("bogie", s.wheel),
            sensors=(TracksideSensor("warmup", 10.5 * d),),
            measurements=(Measurement("warmup", "wheelset_0/axlebox_acceleration", 4000.0),),
        )
        sim = Simulator(bogie, sensor_reach_m=3.0, **small)
        sim.advance(2048)
        # at twice the rate, where the sensors decimate their forces, and their full-table form
        fast = {**small, "fs_hz": 25600.0}
        Simulator(bogie, sensor_reach_m=3.0, sensor_form="table", **fast).advance(2048)
    from pathlib import Path

    where = Path(__file__).parent
    print(
        f"rollnoise: numba kernels of {where} compiled and cached in {time.perf_counter() - t0:.0f} s",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
