"""The cost of support faults: a coach (examples/voided-sleeper.yaml, 120 km/h, stiff pads, 4
rail displacement sensors and a 4-crib WILD site) over three voided sleepers in a row, against
the same coach and sensors over the uniform track, and (``--varied N``, default 20) over the
three voided sleepers with the N supports around them varied (variability.py: pad and ballast
CoV 0.2, sleeper mass 0.05, correlation length 1 m): the issue's "coach with variability and
3 voided sleepers".

Both runs simulate the whole passage (from sample 0 until the last wheelset has left the
faults' reach), interleaved chunk by chunk over ``--repeats`` passages so that load on the
shared machine hits both alike; the minimum per chunk is summed. Prints ns per engine sample of
each, their ratio, and the share of samples with a wheel within a fault's reach (where the
faults cost anything). One core. ``--form``: the wheels' transfers to and from the corrected
supports (faultengine.FORMS; default: the Simulator's).

Run: python benchmarks/bench_faults.py [--repeats N] [--varied N] [--form poles|table]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from rollnoise_core import scenario_file
from rollnoise_core.faultengine import DEFAULT_FORM, FORMS
from rollnoise_core.supportfaults import FAULT_REACH_M
from rollnoise_core.timedomain import Simulator
from rollnoise_core.variability import SupportVariability

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "voided-sleeper.yaml"
CHUNK = 2048


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--varied", type=int, default=20)
    ap.add_argument("--form", choices=FORMS, default=DEFAULT_FORM)
    args = ap.parse_args()
    faulted = scenario_file.load(EXAMPLE)
    uniform = faulted.replace(support_faults=())
    first = faulted.support_faults[1].support - args.varied // 2
    v = SupportVariability(first, args.varied, 0.2, 0.2, 0.05, 1.0, 1, faulted.track.spacing_m)
    varied = faulted.replace(support_variability=v)
    probe = Simulator(faulted)
    x_f = [n * faulted.track.spacing_m for n in v.supports]  # the voids are among them
    rear = max(w.offset_m for w in faulted.wheelsets)
    n = int((max(x_f) + FAULT_REACH_M + rear - probe.x_start) / faulted.speed_mps * probe.fs)
    n_chunks = -(-n // CHUNK)
    best = {k: np.full(n_chunks, np.inf) for k in ("uniform", "faults", "varied")}
    print(
        f"load {os.getloadavg()[0]:.2f}; {n_chunks * CHUNK} samples per passage, {args.repeats} passages, "
        f"{args.form} form"
    )
    for _ in range(args.repeats):
        made = {"uniform": uniform, "faults": faulted, "varied": varied}
        sims = {k: Simulator(s, fault_form=args.form) for k, s in made.items()}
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
    labels = {"uniform": "uniform coach", "faults": "3 voided sleepers",
              "varied": f"3 voided sleepers among {args.varied} varied supports"}  # fmt: skip
    for key, label in labels.items():
        rtf = 1e9 / ns[key] / probe.fs
        print(f"{label}: {ns[key]:.0f} ns per sample ({rtf:.2f}x real time), "
              f"{ns[key] / ns['uniform']:.2f}x the uniform coach")  # fmt: skip
    print(f"a wheel within reach of a corrected support in {near.mean():.0%} of samples")
    print(f"load {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
