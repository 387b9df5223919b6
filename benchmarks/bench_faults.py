"""The cost of support faults: a coach (examples/voided-sleeper.yaml, 120 km/h, stiff pads, 4
rail displacement sensors and a 4-crib WILD site) over three voided sleepers in a row, against
the same coach and sensors over the uniform track.

Both runs simulate the whole passage (from sample 0 until the last wheelset has left the
faults' reach), interleaved chunk by chunk over ``--repeats`` passages so that load on the
shared machine hits both alike; the minimum per chunk is summed. Prints ns per engine sample of
each, their ratio, and the share of samples with a wheel within a fault's reach (where the
faults cost anything). One core.

Run: python benchmarks/bench_faults.py [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from rollnoise_core import scenario_file
from rollnoise_core.supportfaults import FAULT_REACH_M
from rollnoise_core.timedomain import Simulator

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "voided-sleeper.yaml"
CHUNK = 2048


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    faulted = scenario_file.load(EXAMPLE)
    uniform = faulted.replace(support_faults=())
    probe = Simulator(faulted)
    x_f = [f.support * faulted.track.spacing_m for f in faulted.support_faults]
    rear = max(w.offset_m for w in faulted.wheelsets)
    n = int((max(x_f) + FAULT_REACH_M + rear - probe.x_start) / faulted.speed_mps * probe.fs)
    n_chunks = -(-n // CHUNK)
    best = {"uniform": np.full(n_chunks, np.inf), "faults": np.full(n_chunks, np.inf)}
    print(f"load {os.getloadavg()[0]:.2f}; {n_chunks * CHUNK} samples per passage, {args.repeats} passages")
    for _ in range(args.repeats):
        sims = {"uniform": Simulator(uniform), "faults": Simulator(faulted)}
        for c in range(n_chunks):
            for name, sim in sims.items():
                t = time.perf_counter()
                sim.advance(CHUNK)
                best[name][c] = min(best[name][c], time.perf_counter() - t)
    lead = probe.x_start + faulted.speed_mps * np.arange(n_chunks * CHUNK) / probe.fs
    near = np.zeros(lead.size, bool)
    for w in faulted.wheelsets:
        for x in x_f:
            near |= np.abs(lead - w.offset_m - x) < FAULT_REACH_M
    ns = {k: v.sum() / (n_chunks * CHUNK) * 1e9 for k, v in best.items()}
    for label, key in (("uniform coach", "uniform"), ("3 voided sleepers", "faults")):
        rtf = 1e9 / ns[key] / probe.fs
        print(f"{label}: {ns[key]:.0f} ns per sample ({rtf:.2f}x real time)")
    ratio = ns["faults"] / ns["uniform"]
    print(f"ratio {ratio:.3f}; a wheel within a fault's reach in {near.mean():.0%} of samples")
    print(f"load {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
