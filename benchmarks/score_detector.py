"""Score the reference detector (rollnoise_core.monitoring) against the ground truth of the
simulator (docs/defects.md §6). Not a test: it prints the figures.

Cases (each a parameter dict; :func:`run_case` returns one record, so the same cases can run
as a sweep, e.g. through dask.distributed, one call per dict):

* ``flat``: one wheelset passes a WILD site of ``CRIBS`` instrumented cribs (wheel load
  measured at the trackside stage's 12.8 kHz with a 20 N/sqrt(Hz) noise floor per crib) at
  80, 160, 300 km/h with a new flat of 0 (defect-free), 20, 40, 60 mm at a random angle;
  roughness ISO 3095 - 10 dB with a new seed per run. A flat is detected when a detection
  lies within ``MATCH_S`` of one of its impacts inside the site.
* ``corrugation``: one wheelset runs over a 20 m corrugated span (random wavelength 30-100 mm,
  amplitude from ``AMPLITUDES_M``), its axle-box acceleration measured at 12.8 kHz with a
  1e-3 m/s^2/sqrt(Hz) noise floor; detected when a corrugation detection lies inside the span.
* ``quiet``: defect-free axle-box running, ``QUIET_S`` per run, for the false alarms per hour.

Usage: python benchmarks/score_detector.py [--seeds 50] [--quiet-hours 1] [--json out.json]

The flat detector's ``threshold_sigma`` was chosen on seeds the scores do not use
(``--first-seed 500 --threshold-sigma K``, docs/defects.md §6).
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
import math
import sys
import time

import numpy as np

import rollnoise_core as rc
from rollnoise_core import defects, fileio, monitoring, sensorreach
from rollnoise_core.sensors import Measurement, TracksideSensor
from rollnoise_core.timedomain import Simulator

CASE = "stiff-300"
SPEEDS_KMH = (80.0, 160.0, 300.0)
FLATS_M = (0.0, 0.02, 0.04, 0.06)
AMPLITUDES_M = (0.1e-6, 0.3e-6, 1e-6, 3e-6, 10e-6)
CRIBS = 11  # 11 x 0.545 m = 6.0 m of track: two wheel circumferences (2 x 2.89 m), as real WILD sites
GAUGE_INSET_M = 0.02  # gauges this far from the supports
SITE_BAY = 60  # first instrumented crib starts at this support
MATCH_S = 0.005
WILD_FS = 12800.0  # the trackside stage rate: no resampling
RAMP_S = 0.3
FS = 25600.0
QUIET_S = 60.0
CORR_SPAN = (40.0, 60.0)
LEAD_M = 30.0  # defect-free track run before the span (the detector learns its baseline)


def site(spacing: float):
    """The WILD sensors and their measured wheel-load channels."""
    x0 = SITE_BAY * spacing
    sensors, meas = [], []
    for k in range(CRIBS):
        a, b = x0 + k * spacing, x0 + (k + 1) * spacing
        sensors.append(TracksideSensor(f"crib{k}", (a + b) / 2, (a + GAUGE_INSET_M, b - GAUGE_INSET_M)))
        meas.append(Measurement(f"load{k}", f"trackside/crib{k}/wheel_load", WILD_FS, 20.0, seed=k + 1))
    return tuple(sensors), tuple(meas)


def run_flat(p: dict) -> dict:
    """One passage over the WILD site: p = {speed_kmh, flat_m, seed}."""
    v = p["speed_kmh"] / 3.6
    rng = np.random.default_rng([p["seed"], 7])
    base = rc.case(CASE).replace(speed_mps=v)
    d = base.track.spacing_m
    sensors, meas = site(d)
    flats = ()
    if p["flat_m"] > 0:
        flats = (defects.WheelFlat(0, length_m=p["flat_m"], angle_rad=float(rng.uniform(0, 2 * np.pi))),)
    s = base.replace(sensors=sensors, measurements=meas, defects=flats)
    x_site = SITE_BAY * d
    x_end = x_site + CRIBS * d
    reach = sensorreach.default_reach(s.track)  # the sensors' default (15 m on these stiff pads)
    x_start = x_site - reach - v * RAMP_S - 1.0
    sim = Simulator(s, fs_hz=FS, seed=p["seed"], ramp_s=RAMP_S, sensor_reach_m=reach, x_start_m=x_start)
    options = {"threshold_sigma": p["threshold_sigma"]} if "threshold_sigma" in p else {}
    det = monitoring.WheelFlatDetector(WILD_FS, CRIBS, **options)
    n_total = int(((x_end + 1.0 - x_start) / v) * sim.fs)
    found, events, forces = [], [], []
    for span in sim.spans(n_total, 8192):
        forces.append(span.chunk["wheelset_0/contact_force"])
        events += span.events
        chunks = [span.streams.get(f"measured/load{k}") for k in range(CRIBS)]
        if chunks[0] is not None:
            found += det.push(chunks[0].first_sample_index, np.vstack([ch.data[0] for ch in chunks]))
    force = np.concatenate(forces)
    gauges = [sn.shear_gauges_m for sn in sensors]
    impacts = []
    for e in events:
        if e.type != "flat_impact" or e.sample_index + 200 > force.size:
            continue
        in_crib = any(g[0] < e.x_m < g[1] for g in gauges)
        peak = float(force[e.sample_index : e.sample_index + int(0.004 * sim.fs)].max())
        impacts.append({"stamp_s": e.stamp_s, "x_m": e.x_m, "in_crib": in_crib, "peak_force_n": peak,
                        "in_site": x_site < e.x_m < x_end})  # fmt: skip
    matched = []
    for dct in found:
        best = min(impacts, key=lambda i: abs(i["stamp_s"] - dct.stamp_s), default=None)
        ok = bool(best is not None and abs(best["stamp_s"] - dct.stamp_s) <= MATCH_S)
        matched.append({"stamp_s": dct.stamp_s, "true": ok, "peak_force_n": dct.peak_force_n,
                        "flat_length_m": dct.flat_length_m, "dynamic_ratio": dct.dynamic_ratio,
                        "true_peak_force_n": best["peak_force_n"] if ok else math.nan})  # fmt: skip
    return {"kind": "flat", **p, "seconds": n_total / sim.fs, "impacts": impacts, "detections": matched}


def run_corrugation(p: dict) -> dict:
    """One run over a corrugated span (or none): p = {speed_kmh, amplitude_m, seed, seconds}."""
    v = p["speed_kmh"] / 3.6
    rng = np.random.default_rng([p["seed"], 11])
    base = rc.case(CASE).replace(speed_mps=v)
    lam = float(rng.uniform(0.03, 0.10))
    corr = ()
    if p["amplitude_m"] > 0:
        corr = (defects.Corrugation(*CORR_SPAN, lam, p["amplitude_m"], taper_m=0.5,
                                    phase_rad=float(rng.uniform(0, 2 * np.pi))),)  # fmt: skip
    m = Measurement("aba", "wheelset_0/axlebox_acceleration", 12800.0, 1e-3, seed=p["seed"] + 1)
    s = base.replace(measurements=(m,), defects=corr)
    x_start = CORR_SPAN[0] - v * RAMP_S - LEAD_M
    sim = Simulator(s, fs_hz=FS, seed=p["seed"], ramp_s=RAMP_S, x_start_m=x_start)
    det = copy.deepcopy(_corrugation_detector(v))
    seconds = p.get("seconds") or (CORR_SPAN[1] + 2.0 - x_start) / v
    n_total = int(seconds * sim.fs)
    found = []
    for span in sim.spans(n_total, 32768):
        ch = span.streams.get("measured/aba")
        if ch is not None:  # the detector starts after the start-up ramp (as monitoring.Monitor)
            skip = max(0, int(np.ceil(RAMP_S * ch.fs_hz)) - ch.first_sample_index)
            if skip < ch.n_samples:
                found += det.push(ch.first_sample_index + skip, ch.data[0][skip:])
    t_in = (CORR_SPAN[0] - x_start) / v
    t_out = (CORR_SPAN[1] - x_start) / v
    t_frame = det.frame / det.fs  # a frame that starts this long before the span overlaps it
    dets = [{"stamp_s": x.stamp_s, "inside": t_in - t_frame <= x.stamp_s <= t_out,
             "wavelength_m": x.wavelength_m, "amplitude_m": x.amplitude_m, "prominence_db": x.prominence_db}
            for x in found]  # fmt: skip
    return {
        "kind": "corrugation",
        **p,
        "wavelength_m": lam,
        "seconds": seconds,
        "ramp_s": RAMP_S,
        "detections": dets,
    }


@functools.cache
def _corrugation_detector(v: float) -> monitoring.CorrugationDetector:
    """A fresh detector for speed v (its FD transfer computed once per speed)."""
    return monitoring.CorrugationDetector.for_scenario(rc.case(CASE).replace(speed_mps=v), 12800.0)


def run_case(p: dict) -> dict:
    """One case (a parameter dict with ``kind``) -> one record."""
    return run_flat(p) if p["kind"] == "flat" else run_corrugation(p)


def cases(seeds: int, quiet_hours: float, first_seed: int = 0, threshold_sigma=None) -> list[dict]:
    """The cases of every class; seeds ``first_seed ...``; ``threshold_sigma``: the flat
    detector's (None: its default)."""
    out = []
    flat = {} if threshold_sigma is None else {"threshold_sigma": threshold_sigma}
    seeds = range(first_seed, first_seed + seeds)
    for v in SPEEDS_KMH:
        for L in FLATS_M:
            out += [{"kind": "flat", "speed_kmh": v, "flat_m": L, "seed": k} | flat for k in seeds]
        for a in AMPLITUDES_M:
            out += [{"kind": "corrugation", "speed_kmh": v, "amplitude_m": a, "seed": k} for k in seeds]
        n_quiet = int(math.ceil(quiet_hours * 3600 / QUIET_S))
        quiet = {"kind": "corrugation", "speed_kmh": v, "amplitude_m": 0.0, "seconds": QUIET_S}
        out += [quiet | {"seed": 1000 + k} for k in range(n_quiet)]
    return out


def summarise(records: list[dict]) -> dict:
    out = {"flat": {}, "corrugation": {}, "false_alarms": {}}
    for v in SPEEDS_KMH:
        fr = [r for r in records if r["kind"] == "flat" and r["speed_kmh"] == v]
        for L in FLATS_M:
            rs = [r for r in fr if r["flat_m"] == L]
            if not rs:
                continue
            if L == 0:
                n_false = sum(len(r["detections"]) for r in rs)
                hours = sum(r["seconds"] for r in rs) / 3600
                out["false_alarms"][f"wild {v:g} km/h"] = {"passages": len(rs), "false": n_false,
                                                           "hours": hours}  # fmt: skip
                continue
            hit = [any(d["true"] for d in r["detections"]) for r in rs]
            false = sum(not d["true"] for r in rs for d in r["detections"])
            true = [d for r in rs for d in r["detections"] if d["true"]]
            f_err = [d["peak_force_n"] / d["true_peak_force_n"] - 1 for d in true]
            l_err = [d["flat_length_m"] / L - 1 for d in true]
            coverage = [any(i["in_crib"] for i in r["impacts"]) for r in rs]
            out["flat"][f"{v:g} km/h, {L * 1e3:g} mm"] = {
                "runs": len(rs), "pod": float(np.mean(hit)), "impact_in_a_crib": float(np.mean(coverage)),
                "false_in_flat_runs": false,
                "peak_force_error_median": float(np.median(f_err)) if f_err else math.nan,
                "peak_force_error_p90_abs": float(np.percentile(np.abs(f_err), 90)) if f_err else math.nan,
                "length_error_median": float(np.median(l_err)) if l_err else math.nan,
                "length_error_p90_abs": float(np.percentile(np.abs(l_err), 90)) if l_err else math.nan,
            }  # fmt: skip
        cr = [r for r in records if r["kind"] == "corrugation" and r["speed_kmh"] == v]
        quiet = [r for r in cr if r["amplitude_m"] == 0]
        if quiet:
            out["false_alarms"][f"axle box {v:g} km/h"] = {
                "false": sum(len(r["detections"]) for r in quiet),
                "hours": sum(r["seconds"] - r["ramp_s"] for r in quiet) / 3600,
            }
        for a in AMPLITUDES_M:
            rs = [r for r in cr if r["amplitude_m"] == a]
            if not rs:
                continue
            hit = [[d for d in r["detections"] if d["inside"]] for r in rs]
            lam_err = [
                h[0]["wavelength_m"] / r["wavelength_m"] - 1 for h, r in zip(hit, rs, strict=True) if h
            ]
            amp_err = [h[0]["amplitude_m"] / a - 1 for h in hit if h]
            out["corrugation"][f"{v:g} km/h, {a * 1e6:g} um"] = {
                "runs": len(rs), "rate": float(np.mean([bool(h) for h in hit])),
                "false_outside": sum(not d["inside"] for r in rs for d in r["detections"]),
                "wavelength_error_p90_abs": _p90(lam_err),
                "amplitude_error_median": float(np.median(amp_err)) if amp_err else math.nan,
                "amplitude_error_p90_abs": float(np.percentile(np.abs(amp_err), 90)) if amp_err else math.nan,
            }  # fmt: skip
    for v in out["false_alarms"].values():
        v["per_hour"] = v["false"] / v["hours"] if v["hours"] > 0 else math.nan
        v["per_hour_95_upper"] = _poisson_upper(v["false"]) / v["hours"] if v["hours"] > 0 else math.nan
    return out


def _p90(x) -> float:
    return float(np.percentile(np.abs(x), 90)) if len(x) else math.nan


def _poisson_upper(k: int) -> float:
    """One-sided 95 % upper limit of a Poisson mean after k events."""
    from scipy.stats import chi2

    return 0.5 * chi2.ppf(0.95, 2 * k + 2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--quiet-hours", type=float, default=1.0, dest="quiet_hours")
    ap.add_argument("--json", help="write the records and the summary")
    ap.add_argument("--only", choices=("flat", "corrugation"), help="run one class")
    ap.add_argument("--first-seed", type=int, default=0, dest="first_seed")
    ap.add_argument("--threshold-sigma", type=float, dest="threshold_sigma", help="the flat detector's")
    args = ap.parse_args(argv)
    todo = cases(args.seeds, args.quiet_hours, args.first_seed, args.threshold_sigma)
    if args.only:
        todo = [c for c in todo if c["kind"] == args.only]
    if args.json:
        fileio.check_output("--json", args.json)
    t0 = time.time()
    records = []
    for i, p in enumerate(todo):
        records.append(run_case(p))
        if i % 50 == 0:
            print(f"{i}/{len(todo)} cases, {time.time() - t0:.0f} s", file=sys.stderr)
    summary = summarise(records)
    print(json.dumps(summary, indent=1))
    print(f"{len(records)} runs in {time.time() - t0:.0f} s", file=sys.stderr)
    if args.json:
        fileio.write_json(args.json, {"summary": summary, "records": records})
    return 0


if __name__ == "__main__":
    sys.exit(main())
