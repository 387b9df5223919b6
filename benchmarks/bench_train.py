"""A passing coach seen by trackside sensors: speed, the cost of each part, the rail coupling
per band, and a long coupled run.

* ns per sample of ``Simulator.step`` at 25.6 kHz (RTF = simulated seconds per wall-clock
  second) for a 4-axle coach at 200 km/h over stiff pads (at the default coupling reach, and
  with every coupling): without sensors, with 1 and with 4
  trackside sensors (three rail accelerometers and a WILD pair of shear gauges), and with 4
  trackside sensors plus the 4 axle-box channels through 12.8 kHz measurement chains (the
  issue's configuration). Timed only while all four wheels are within every sensor's reach,
  the most expensive part of a passage, interleaved chunk by chunk over repeated passages so
  that load on the shared machine hits all alike (minimum per configuration);
* the cost of one added sensor as a fraction of one wheel (the coach's cost per wheelset);
* the rail coupling: a bogie with and without the moving-to-moving coupling, same roughness,
  1/3-octave levels of the contact force and the rail acceleration at each contact;
* a coach and two coaches at the default coupling reach (couplingreach.py), and a coach
  within 10 m, against every coupling: the band error, stiff and soft pads;
* an 8-car train (32 wheelsets) with the coupling off, limited to 3 m and to 10 m, and the
  number of couplings the full computation would carry;
* whole passages past a monitoring site (examples/eight-car-wild.yaml: an 11-crib WILD site and
  4 rail accelerometers): the 8-car train at its speed stepping only the bogies the sensors see,
  the same with every wheelset stepped, and ``freight-20`` at 100 km/h; timed from sample 0
  (the leading bogie's warm-up) until the last wheelset has left the sensors' reach, with the
  share of the time in the trackside sensors; one core, and with the sensors on two threads
  (the dual-core figure);
* a coupled bogie over 1 h simulated (``--quick``: 2 min): peak force, rms per segment.

Run: python benchmarks/bench_train.py [--quick]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import rollnoise_core as rc
from rollnoise_core import scenario_file, spectra, train
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import Measurement, TracksideSensor
from rollnoise_core.timedomain import Simulator

FS = 25600.0
CHUNK = 2048
SENSORS = (
    TracksideSensor("midspan", 30.2475),
    TracksideSensor("sleeper", 31.61),
    TracksideSensor("quarter", 31.88),
    TracksideSensor("wild", 33.0, (32.8, 33.1)),
)
AXLEBOX = tuple(Measurement(f"axlebox_{k}", f"wheelset_{k}/axlebox_acceleration", 12800.0) for k in range(4))


def coach(sensors=(), measurements=()):
    s = from_parameters("stiff-300", speed_kmh=200.0)
    return s.replace(train=train.preset("coach", s.wheel), sensors=sensors, measurements=measurements)


CONFIGS = {
    "coach": coach(),
    "coach, every coupling": coach().replace(coupling_reach_m="all"),
    "coach + 1 sensor": coach(SENSORS[:1]),
    "coach + 4 sensors": coach(SENSORS),
    "coach + 4 sensors + 4 axle-box chains": coach(SENSORS, AXLEBOX),
}


def _in_range(chunk, sim) -> bool:
    """All wheels within every sensor of ``sim``'s reach during this chunk."""
    xs = [chunk[f"wheelset_{k}/contact_position"] for k in range(len(sim.scenario.wheelsets))]
    lo, hi = min(float(x.min()) for x in xs), max(float(x.max()) for x in xs)
    reach = sim.sensor_reach
    return all(abs(s.x_m - lo) < reach and abs(s.x_m - hi) < reach for s in sim.scenario.sensors)


def passage_costs(repeats: int, makers: dict, ref_key: str) -> dict:
    """Minimum ns per sample per configuration (``makers``: name -> callable(seed) giving its
    Simulator) over chunks with all wheels within the reach of ``ref_key``'s sensors."""
    best = {k: np.inf for k in makers}
    for r in range(repeats):
        sims = {k: make(r) for k, make in makers.items()}
        ref = sims[ref_key]
        seen = False
        while True:
            costs, inside = {}, None
            for k, sim in sims.items():
                t0 = time.perf_counter()
                c = sim.advance(CHUNK).chunk
                costs[k] = (time.perf_counter() - t0) / CHUNK * 1e9
                if sim is ref:
                    inside = _in_range(c, ref)
            if inside:
                seen = True
                for k, ns in costs.items():
                    best[k] = min(best[k], ns)
            elif seen:
                break
    return best


def coupling_levels(case_name: str, seconds: float) -> tuple[np.ndarray, dict]:
    """1/3-octave centres and levels coupled - uncoupled [dB] of a bogie (same seed) per
    channel ``wheelset_<k>/<contact_force|rail_acceleration>``."""
    centres = spectra.third_octave_centres(100.0, 5000.0)
    s = rc.case(case_name).replace(train=train.preset("bogie"))
    out = {}
    for coupled in (True, False):
        sim = Simulator(s, fs_hz=FS, seed=3, coupling=coupled)
        sim.advance(int(0.5 * FS))
        c = sim.advance(int(seconds * FS)).chunk
        out[coupled] = {
            name: spectra.band_levels(
                *spectra.welch(c[name] - np.mean(c[name]), FS, 8192),
                centres,
                "force" if name.endswith("force") else "acceleration",
            )
            for name in (f"wheelset_{k}/{q}" for k in (0, 1) for q in ("contact_force", "rail_acceleration"))
        }
    return centres, {name: out[True][name] - out[False][name] for name in out[True]}


def coupling_table(seconds: float):
    print(f"\nRail coupling: bogie (2.5 m) at 300 km/h, coupled - uncoupled [dB], {seconds:g} s, 1/3 octaves")
    for case_name in ("soft-300", "stiff-300"):
        centres, diff = coupling_levels(case_name, seconds)
        print(
            f"  {case_name}   band Hz " + " ".join(f"{int(round(f)):>6d}" for f in spectra.nominal(centres))
        )
        for name, d in diff.items():
            print(f"  {name:29s} " + " ".join(f"{x:+6.2f}" for x in d))
            print(f"  {'':29s} max |diff| {np.max(np.abs(d)):.2f} dB")


def long_run(seconds: float, segments: int = 6):
    s = rc.case("soft-300").replace(train=train.preset("bogie"))
    print(f"\nCoupled bogie (soft-300) over {seconds:g} s simulated in {segments} segments at 25.6 kHz:")
    sim = Simulator(s, fs_hz=FS, seed=6)
    sim.advance(int(FS))
    per = int(seconds * FS / segments) // 65536
    t0 = time.perf_counter()
    rows = []
    for _ in range(segments):
        peak, sq, n = 0.0, np.zeros(2), 0
        for _ in range(per):
            c = sim.advance(65536).chunk
            f = np.array([c[f"wheelset_{k}/contact_force"] for k in range(2)])
            if not np.isfinite(f).all():
                print("  NON-FINITE force")
                return
            peak = max(peak, float(f.max()))
            sq += np.sum((f - s.preload_n) ** 2, axis=1)
            n += f.shape[1]
        rows.append((peak, np.sqrt(sq / n)))
    wall = time.perf_counter() - t0
    print("  peak force per segment [kN]:", " ".join(f"{p / 1e3:.1f}" for p, _ in rows))
    print("  rms dynamic force per segment, wheelset 0 / 1 [kN]:", end="")
    print(" ".join(f" {r[0] / 1e3:.2f}/{r[1] / 1e3:.2f}" for _, r in rows))
    rms = np.array([r for _, r in rows])
    print(f"  rms last / first: {rms[-1, 0] / rms[0, 0]:.3f} / {rms[-1, 1] / rms[0, 1]:.3f};", end="")
    print(f" lost-contact samples {sim.lost_contact_samples}; {wall:.0f} s wall ({seconds / wall:.0f}x RT)")


def _ns_per_sample(sim: Simulator, seconds: float) -> float:
    sim.advance(int(0.25 * FS))
    n = max(1, int(seconds * FS) // CHUNK)
    t0 = time.perf_counter()
    for _ in range(n):
        sim.advance(CHUNK)
    return (time.perf_counter() - t0) / (n * CHUNK) * 1e9


def whole_train(single_ns: float, seconds: float):
    """An 8-car train (32 wheelsets) with the coupling off, within the bogies (reach 3 m) and
    up to the neighbouring coach's bogie (10 m), beside the size of the full coupling."""
    s = from_parameters("stiff-300", speed_kmh=200.0).with_train("eight-car")
    offsets = s.train.offsets_m
    seps = {round(b - a, 9) for a in offsets for b in offsets if a != b}
    print(f"\nEight-car train (32 wheelsets) at 200 km/h, stiff pads, no sensors ({seconds:g} s each):")
    for label, kw in (
        ("coupling off", {"coupling": False}),
        ("coupling_reach_m 3", {"coupling_reach_m": 3.0}),
        ("coupling_reach_m 10", {"coupling_reach_m": 10.0}),
    ):
        sim = Simulator(s, fs_hz=FS, seed=0, **kw)
        ns = _ns_per_sample(sim, seconds)
        left = sim.stats["rail"]["coupling_left_out"]
        print(
            f"  {label:20s} {ns:6.0f} ns per sample ({1e9 / (ns * FS):4.1f}x real time), "
            f"{ns / single_ns:4.1f}x one wheel alone; left out {left['pairs']} pairs, "
            f"largest {left['largest_db']:+.1f} dB at {left['at_separation_m']:g} m"
        )
    pairs = len(offsets) * (len(offsets) - 1)
    print(f"  the full coupling: {pairs} ordered pairs, {len(seps)} distinct separations (not run)")


def passage_cost(s, **kw) -> tuple[float, float, float, dict]:
    """One whole passage of ``s`` past its sensors, from the sample at which the leading
    wheelset enters the sensors' reach until the last wheelset has left it (the leading
    bogie's warm-up before it is run but not timed): ns per sample, simulated seconds, the
    share of the time in the trackside stage, the wheel stats."""
    sim = Simulator(s, fs_hz=FS, seed=0, **kw)
    pts = [x for sn in s.sensors for x in (sn.x_m, *(sn.shear_gauges_m or ()))]
    first = min(pts) - sim.sensor_reach  # the lead enters the reach
    end = max(pts) + sim.sensor_reach + s.wheelsets[-1].offset_m  # the lead when the last has left
    warm = int((first - sim.x_start) / s.speed_mps * FS)
    n = int(np.ceil((end - first) / s.speed_mps * FS))
    for _ in sim.spans(warm, CHUNK):
        pass
    stage = sim.trackside
    push, spent = stage.push, [0.0]

    def timed(*a):
        t = time.perf_counter()
        out = push(*a)
        spent[0] += time.perf_counter() - t
        return out

    stage.push = timed
    t0 = time.perf_counter()
    for _ in sim.spans(n, CHUNK):
        pass
    wall = time.perf_counter() - t0
    return wall / n * 1e9, n / FS, spent[0] / wall, sim.stats["wheels"]


def whole_passages(single_ns: float):
    base = scenario_file.load(Path(__file__).parents[1] / "examples" / "eight-car-wild.yaml")
    n_pts = sum(1 + len(sn.shear_gauges_m or ()) for sn in base.sensors)
    print(
        f"\nWhole passages past examples/eight-car-wild.yaml ({len(base.sensors)} sensors, {n_pts} "
        f"sensor points), coupling within {base.coupling_reach_m:g} m, "
        "from the first wheel into the reach to the last out of it:"
    )
    runs = (
        ("eight-car, wheels seen", base, {}),
        ("eight-car, wheels all", base, {"wheels": "all"}),
        ("eight-car, seen, 2 threads", base, {"threads": 2}),
        ("freight-20, wheels seen", base.with_train("freight-20").replace(speed_mps=100 / 3.6), {}),
        (
            "freight-20, seen, 2 threads",
            base.with_train("freight-20").replace(speed_mps=100 / 3.6),
            {"threads": 2},
        ),
    )
    for name, s, kw in runs:
        label = f"{name} {s.speed_mps * 3.6:.0f} km/h"
        ns, seconds, share, wheels = passage_cost(s, **kw)
        print(
            f"  {label:34s} {ns:7.0f} ns per sample ({1e9 / (ns * FS):4.2f}x real time, "
            f"{ns / single_ns:5.1f}x one wheel alone) over {seconds:.1f} s; sensors {share:.0%} of it; "
            f"wheel-samples stepped {wheels['stepped_share']:.0%}"
        )


def reach_errors(seconds: float):
    """A coach and two coaches (``short-train``) at 200 km/h at the default coupling reach
    (couplingreach.py; on stiff pads 16 m, on soft 40 m), and a coach within 10 m, against
    every coupling, same roughness: the largest 1/3-octave band difference, 100 Hz - 5 kHz, of
    the contact force and the rail acceleration over the wheelsets (their costs: the coach
    passages above, interleaved; one long run each is not a timing on this host)."""
    centres = spectra.third_octave_centres(100.0, 5000.0)
    print(f"\nThe default coupling reach and 10 m against every coupling, 200 km/h ({seconds:g} s):")
    for case_name, preset, fast in (
        ("stiff-300", "coach", None),
        ("soft-300", "coach", None),
        ("soft-300", "coach", 10.0),
        ("stiff-300", "short-train", None),
        ("soft-300", "short-train", None),
    ):
        s = from_parameters(case_name, speed_kmh=200.0).with_train(preset)
        names = [
            f"wheelset_{k}/{q}"
            for k in range(len(s.wheelsets))
            for q in ("contact_force", "rail_acceleration")
        ]
        levels = []
        for reach in ("all", fast):
            sim = Simulator(s, fs_hz=FS, seed=3, coupling_reach_m=reach)
            sim.advance(int(0.5 * FS))
            c = sim.advance(int(seconds * FS)).chunk
            kind = {n: "force" if n.endswith("force") else "acceleration" for n in names}
            levels.append(
                {
                    n: spectra.band_levels(*spectra.welch(c[n] - c[n].mean(), FS, 8192), centres, kind[n])
                    for n in names
                }
            )
        err = {n: float(np.max(np.abs(levels[1][n] - levels[0][n]))) for n in names}
        worst = max(err, key=err.get)
        left = sim.stats["rail"]["coupling_left_out"]
        est = f"{left['largest_db']:+.1f} dB" if left["pairs"] else "none"
        print(
            f"  {case_name}, {preset}, reach {sim.coupling_reach} m: largest band difference "
            f"{err[worst]:.2f} dB ({worst}); {left['pairs']} pairs left out, largest estimate {est}"
        )


def one_wheel() -> float:
    """ns per sample of one wheelset alone (stiff-300, 200 km/h): the minimum of five passes,
    since the machine is shared."""
    one = Simulator(from_parameters("stiff-300", speed_kmh=200.0), fs_hz=FS, seed=0)
    one.advance(int(FS))
    single = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(8):
            one.advance(CHUNK)
        single = min(single, (time.perf_counter() - t0) / (8 * CHUNK) * 1e9)
    return single


def main(quick: bool):
    repeats = 2 if quick else 5
    before = one_wheel()
    makers = {k: (lambda r, s=s: Simulator(s, fs_hz=FS, seed=r)) for k, s in CONFIGS.items()}
    best = passage_costs(repeats, makers, "coach + 4 sensors")
    single = min(before, one_wheel())  # before and after the coach: the host's speed drifts
    print(
        f"Coach at 200 km/h over stiff pads, 25.6 kHz, all wheels within reach of the sensors"
        f" ({repeats} passages):"
    )
    for k, ns in best.items():
        print(f"  {k:40s} {ns:7.0f} ns per sample ({1e9 / (ns * FS):5.1f}x real time)")
    wheel = best["coach"] / 4
    per_sensor = (best["coach + 4 sensors"] - best["coach"]) / 4
    first = best["coach + 1 sensor"] - best["coach"]
    chains = best["coach + 4 sensors + 4 axle-box chains"] - best["coach + 4 sensors"]
    print(f"  one wheel in the coach: {wheel:.0f} ns = {wheel / single:.2f}x one wheel alone ({single:.0f})")
    every = best["coach, every coupling"] / 4
    print(f"  the same with every coupling (the reference): {every:.0f} ns = {every / single:.2f}x")
    share = per_sensor / single
    print(f"  per trackside sensor: {per_sensor:.0f} ns = {share:.0%} of one wheel alone", end="")
    print(f" (the first: {first:.0f} ns, incl. the shared force decimation)")
    print(f"  4 axle-box chains at 12.8 kHz: {chains:.0f} ns ({chains / 4:.0f} ns each)")
    whole_passages(single)
    reach_errors(6.0 if quick else 24.0)
    whole_train(single, 1.0 if quick else 4.0)
    coupling_table(8.0 if quick else 32.0)
    long_run(120.0 if quick else 3600.0)


if __name__ == "__main__":
    main("--quick" in sys.argv[1:])
