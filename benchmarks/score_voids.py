"""Score the voided-sleeper detector (rollnoise_core.voids) against the ground truth
(docs/defects.md §9.2). Not a test: it prints the figures.

A coach (``train: coach``) passes four rail displacement sensors over the supports 78, 80,
81 and 84 of the stiff-pad track (examples/voided-sleeper.yaml without its WILD site), at 80,
120 and 160 km/h, over:

* ``3 x 1 mm``: voided sleepers at supports 80, 81 and 82, gaps 1 mm (the example);
* ``1 x 2 mm`` ... ``1 x 0.2 mm``: one voided sleeper at support 81;
* ``healthy``: no fault (false alarms per hour of traffic: the runs' simulated time).

Each run is one passage with a new roughness seed, from the default start until the last
wheelset is 3 m past the last sensor. A voided sleeper is detected when a detection lies
within one support of it; a detection with no voided sleeper within one support is a false
alarm; the position error is the distance in supports from a detection to the nearest void.
The sensors are ideal (no noise). By default the healthy supports are identical, so the
false-alarm rate measures the detector on a uniform track; ``--cov C`` varies the 20 supports
72 .. 91 around the sensors (variability.py: pad and ballast stiffness CoV C, sleeper mass
C / 3, independent supports, a new draw per run), the real track's spread the threshold must
stand against. ``--cases`` picks cases (comma-separated names of CASES).

Usage: python benchmarks/score_voids.py [--seeds 50] [--workers 2] [--cov 0.2]
       [--cases "healthy,1 x 1 mm"] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from rollnoise_core import monitoring, scenario_file, scoring
from rollnoise_core.supportfaults import VoidedSleeper
from rollnoise_core.timedomain import Simulator
from rollnoise_core.variability import SupportVariability

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "voided-sleeper.yaml"
SPEEDS_KMH = (80.0, 120.0, 160.0)
CASES = {
    "3 x 1 mm": tuple(VoidedSleeper(n, 1e-3) for n in (80, 81, 82)),
    "1 x 2 mm": (VoidedSleeper(81, 2e-3),),
    "1 x 1 mm": (VoidedSleeper(81, 1e-3),),
    "1 x 0.5 mm": (VoidedSleeper(81, 0.5e-3),),
    "1 x 0.2 mm": (VoidedSleeper(81, 0.2e-3),),
    "healthy": (),
}
PAST_M = 3.0


def scenario(case: str, speed_kmh: float, cov: float = 0.0, seed: int = 0):
    s = scenario_file.load(EXAMPLE)
    sensors = tuple(x for x in s.sensors if x.shear_gauges_m is None)
    s = s.replace(sensors=sensors, support_faults=CASES[case], speed_mps=speed_kmh / 3.6)
    if cov > 0:
        v = SupportVariability(72, 20, cov, cov, cov / 3, 0.0, seed, s.track.spacing_m)
        s = s.replace(support_variability=v)
    return s


def run_case(args: tuple) -> dict:
    """One passage: (case, speed, seed, cov) -> its detections scored."""
    case, speed_kmh, seed, cov = args
    s = scenario(case, speed_kmh, cov, seed)
    sim = Simulator(s, seed=seed)
    mon = monitoring.Monitor.for_simulator(sim)
    last = max(x.x_m for x in s.sensors) + max(w.offset_m for w in s.wheelsets) + PAST_M
    n = int((last - sim.x_start) / s.speed_mps * sim.fs)
    found = []
    for span in sim.spans(n, 8192):
        found += mon.push(span.chunk, span.streams)
    voids = [f.support for f in s.support_faults]
    dets = [d.to_dict() for d in found]
    errors = [min(abs(d["support"] - v) for v in voids) for d in dets] if voids else []
    detected = [any(abs(d["support"] - v) <= scoring.VOID_MATCH_SUPPORTS for d in dets) for v in voids]
    false = sum(all(abs(d["support"] - v) > scoring.VOID_MATCH_SUPPORTS for v in voids) for d in dets)
    return {
        "case": case, "speed_kmh": speed_kmh, "seed": seed, "simulated_s": n / sim.fs,
        "detections": len(dets), "voids": len(voids), "detected": int(sum(detected)),
        "false_alarms": int(false), "position_errors": errors,
        "ratios": [d["deflection_m"] / d["reference_m"] for d in dets],
        "peak_ratio": mon_ratio(mon),
    }  # fmt: skip


def mon_ratio(mon) -> float:
    """The largest ratio of a sensor's median deflection peak to the other sensors' over the
    whole passage (what the detector's threshold is compared with), detection or not."""
    return float(np.nanmax(mon.voided_sleeper_ratios()))


def summarize(records: list[dict], cases) -> list[dict]:
    rows = []
    for case in cases:
        for v in SPEEDS_KMH:
            rs = [r for r in records if r["case"] == case and r["speed_kmh"] == v]
            voids = sum(r["voids"] for r in rs)
            hours = sum(r["simulated_s"] for r in rs) / 3600.0
            errs = [e for r in rs for e in r["position_errors"]]
            fa = sum(r["false_alarms"] for r in rs)
            rows.append({
                "case": case, "speed_kmh": v, "runs": len(rs),
                "detection_rate": sum(r["detected"] for r in rs) / voids if voids else math.nan,
                "false_alarms": fa, "hours": hours,
                "false_alarms_per_hour": fa / hours if hours else math.nan,
                "fa_per_hour_95": (3.0 if fa == 0 else math.nan) / hours if hours else math.nan,
                "position_error_max": max(errs) if errs else math.nan,
                "position_error_median": float(np.median(errs)) if errs else math.nan,
                "ratio_median": float(np.median([r["peak_ratio"] for r in rs])),
            })  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cov", type=float, default=0.0)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    cases = [c.strip() for c in a.cases.split(",")]
    bad = [c for c in cases if c not in CASES]
    if bad:
        raise SystemExit(f"--cases: {bad[0]!r} is not a case ({', '.join(CASES)})")
    for v in SPEEDS_KMH:  # build the tables once, before the workers load them from the cache
        Simulator(scenario("3 x 1 mm", v, a.cov))
    jobs = [(c, v, seed, a.cov) for c in cases for v in SPEEDS_KMH for seed in range(a.seeds)]
    t0 = time.monotonic()
    print(f"{len(jobs)} passages on {a.workers} worker(s), support CoV {a.cov:g}, load "
          f"{os.getloadavg()[0]:.2f}", flush=True)  # fmt: skip
    with ProcessPoolExecutor(a.workers) as pool:
        records = list(pool.map(run_case, jobs, chunksize=4))
    rows = summarize(records, cases)
    print(f"{time.monotonic() - t0:.0f} s, load {os.getloadavg()[0]:.2f}")
    print(f"{'case':12s} {'km/h':>5s} {'runs':>4s} {'detected':>8s} {'FA':>3s} {'FA/h (95%)':>11s} "
          f"{'pos. err max/med':>16s} {'max ratio, median':>17s}")  # fmt: skip
    for r in rows:
        fa_h = f"{r['false_alarms_per_hour']:.0f}"
        if r["false_alarms"] == 0:
            fa_h += f" (<{r['fa_per_hour_95']:.0f})"
        err = f"{r['position_error_max']:.0f} / {r['position_error_median']:.1f}"
        print(
            f"{r['case']:12s} {r['speed_kmh']:5.0f} {r['runs']:4d} {r['detection_rate']:8.0%} "
            f"{r['false_alarms']:3d} {fa_h:>11s} {err:>16s} {r['ratio_median']:17.3f}"
        )
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "records": records}, indent=1))


if __name__ == "__main__":
    main()
