"""The fast path for whole trains against the full computation, on a coach and on a 3-car
section of the eight-car train, at 200 km/h over stiff pads, past the sensors of
examples/eight-car-wild.yaml (an 11-crib WILD site and 4 rail accelerometers).

Fast: the example's own options (the coupling within 10 m, only the coupling groups the
sensors see: wheels seen), the sensors' pole form at their default reach. Full: every coupling, every
wheelset at every sample, the full sensor tables over FULL_REACH_M (where the rows of the
stiff track have fallen to 1e-4 of their largest). Same roughness seed, the same start, whole
passages. Prints, per channel kind, the largest 1/3-octave band difference from 100 Hz to
5 kHz over the passage (trackside channels; the wheelsets' contact force and rail
acceleration while the sensors see them: from the sample at which each enters their reach,
after its group's warm-up, until it leaves) and the largest wheel-load difference relative to
the static load at any instant.

Run: python benchmarks/check_train_accuracy.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rollnoise_core import scenario_file, spectra, train
from rollnoise_core.seenwheels import site_points
from rollnoise_core.timedomain import Simulator

FS = 25600.0
FULL_REACH_M = 45.0
CENTRES = spectra.third_octave_centres(100.0, 5000.0)


def section(base, n_coaches: int):
    eight = base.train
    ws = eight.wheelsets[: 4 * n_coaches]
    return base.replace(train=train.Train(ws, f"{n_coaches}-car section", 26.4 * n_coaches), defects=())


def run(s, n=None, **kw):
    sim = Simulator(s, fs_hz=FS, seed=5, **kw)
    if n is None:  # the whole passage
        end = max(site_points(s)) + sim.sensor_reach + s.wheelsets[-1].offset_m
        n = int(np.ceil((end - sim.x_start) / s.speed_mps * FS))
    out: dict[str, list] = {}
    for span in sim.spans(n, 4096):
        out.setdefault("", []).append(span.chunk.data)
        for k, c in span.streams.items():
            out.setdefault(k, []).append(c.data)
    return sim, {k: np.concatenate(v, axis=1) for k, v in out.items()}


def levels(x, fs, kind):
    return spectra.band_levels(*spectra.welch(x - x.mean(), fs, 4096), CENTRES, kind)


def compare(label, s):
    every = s.replace(coupling_reach_m="all", wheels="all")
    full_sim, full = run(every, sensor_form="table", sensor_reach_m=FULL_REACH_M)
    n = full[""].shape[1]
    fast_sim, fast = run(s, n, x_start_m=full_sim.x_start)
    worst: dict[str, float] = {}
    for sn in s.sensors:
        key = f"trackside/{sn.name}"
        names = [n for n, _ in sn.channels]
        for i, name in enumerate(names):
            kind = "force" if name in ("shear_force_1", "shear_force_2", "wheel_load") else "acceleration"
            d = float(
                np.max(
                    np.abs(
                        levels(fast[key][i], fast_sim.trackside.fs, kind)
                        - levels(full[key][i], full_sim.trackside.fs, kind)
                    )
                )
            )
            worst[name] = max(worst.get(name, 0.0), d)
        if sn.shear_gauges_m is not None:
            load = np.max(np.abs(fast[key][5] - full[key][5])) / s.preload_n
            worst["wheel_load / P0 [%]"] = max(worst.get("wheel_load / P0 [%]", 0.0), 100 * float(load))
    names = list(fast_sim.names)
    pts = site_points(s)
    t = np.arange(fast[""].shape[1]) / FS
    for k, w in enumerate(s.wheelsets):  # the wheelset channels while the sensors see them
        x = fast_sim.x_start - w.offset_m + s.speed_mps * t
        seen = (x >= min(pts) - fast_sim.sensor_reach) & (x <= max(pts) + fast_sim.sensor_reach)
        for q in ("contact_force", "rail_acceleration"):
            i = names.index(f"wheelset_{k}/{q}")
            kind = "force" if q == "contact_force" else "acceleration"
            a, b = full[""][i][seen], fast[""][i][seen]
            d = float(np.max(np.abs(levels(b, FS, kind) - levels(a, FS, kind))))
            worst[f"wheelset {q}"] = max(worst.get(f"wheelset {q}", 0.0), d)
    print(
        f"{label}: full {full_sim.stats['rail']['states']} states, "
        f"{full_sim.stats['rail']['coupling_left_out']['pairs']} pairs left out, "
        f"sensor reach {FULL_REACH_M:g} m; fast reach {fast_sim.sensor_reach:g} m; "
        "largest differences, fast - full:"
    )
    for name, d in worst.items():
        unit = "" if name.endswith("[%]") else " dB"
        print(f"  {name:28s} {d:7.3f}{unit}")


def main():
    base = scenario_file.load(Path(__file__).parents[1] / "examples" / "eight-car-wild.yaml")
    for n in (1, 3):
        compare(f"{n}-car section at {base.speed_mps * 3.6:.0f} km/h", section(base, n))


if __name__ == "__main__":
    main()
