"""Regenerate the figures of docs/defects.md and the README (docs/figures/defects/).

Usage: python docs/make_defect_figures.py [--scores SCORES.json ...] [--scores-only] [--out DIR]
(default DIR docs/figures/defects)

SCORES.json is what ``benchmarks/score_detector.py --json`` writes (both classes merged, or
one of them); without it the score figure is skipped.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import scipy.signal

import rollnoise_core as rc
from rollnoise_core import defects, fileio, monitoring, plots, track
from rollnoise_core.roughness import RoughnessSpectrum
from rollnoise_core.sensors import Measurement
from rollnoise_core.timedomain import Simulator

SMOOTH = RoughnessSpectrum((1.0, 10.0), (-np.inf, -np.inf), "smooth")
W0 = "wheelset_0/"
R = 0.46


def _save(fig, path: Path):
    plots.save_figure(fig, path)
    print(f"wrote {path}")


def flat_vs_speed(out: Path):
    """Peak contact force and loss of contact against speed, new flats on a smooth rail."""
    plt = plots.plt

    speeds = np.array([10, 20, 30, 40, 60, 80, 120, 160, 230, 300.0])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    rows = {}
    for L in (0.02, 0.04, 0.06):
        peak, lost = [], []
        for v in speeds:
            s = rc.case("stiff-300").replace(
                speed_mps=v / 3.6,
                rail_roughness=SMOOTH,
                defects=(defects.WheelFlat(0, length_m=L, angle_rad=1.0),),
            )
            sim = Simulator(s, ramp_s=0.05)
            n = int((0.1 + 6 * 2 * np.pi * R / s.speed_mps) * sim.fs)
            span = sim.advance(n)
            f = span.chunk[W0 + "contact_force"]
            ks = [e.sample_index for e in span.events if e.sample_index + 400 < n]
            peak.append(np.mean([f[k : k + 400].max() for k in ks]) / 1e3)
            lost.append(1e3 * sim.lost_contact_samples / sim.fs / len(ks))
        rows[L] = (peak, lost)
        ax.plot(speeds, peak, "o-", label=f"{L * 1e3:g} mm")
        bx.plot(speeds, lost, "o-", label=f"{L * 1e3:g} mm")
    ax.set(xlabel="speed [km/h]", ylabel="peak contact force [kN]", title="new flat, stiff-300 track, 65 kN")
    bx.set(xlabel="speed [km/h]", ylabel="loss of contact per impact [ms]", title="loss of contact")
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
        a.legend()
    fig.tight_layout()
    _save(fig, out / "flat_force_vs_speed.png")
    table = {f"{k * 1e3:g} mm": {"peak_kN": v[0], "lost_ms": v[1]} for k, v in rows.items()}
    fileio.write_json(out / "flat_force_vs_speed.json", {"speeds_kmh": speeds.tolist(), **table})


def joint_p2(out: Path):
    """Force over a dipped joint: TD, TD low-passed, and the linearised model."""
    plt = plots.plt

    v = 100 / 3.6
    dip = defects.RailJoint(x_m=20.0, depth_m=2e-3, length_m=1.0)
    base = rc.case("soft-300").replace(speed_mps=v, rail_roughness=SMOOTH)
    runs = []
    for ds in ((), (dip,)):
        sim = Simulator(base.replace(defects=ds), ramp_s=0.2, x_start_m=0.0)
        runs.append(sim.advance(int(1.2 * sim.fs)).chunk)
    fs = sim.fs
    df = runs[1][W0 + "contact_force"] - runs[0][W0 + "contact_force"]
    r = runs[1][W0 + "roughness"] - runs[0][W0 + "roughness"]
    n = 1 << 17
    f = np.fft.rfftfreq(n, 1 / fs)
    f[0] = 1e-3
    a_r = track.receptance(base.track, f, 0.0, 0.0, support="continuous")
    a_w = rc.wheel.receptance(base.wheel, f, rigid_mass=True)
    k_h = base.contact_stiffness
    lin = np.fft.irfft(np.fft.rfft(r, n) * k_h / (1 + k_h * (a_r + a_w)), n)[: r.size]
    sos = scipy.signal.butter(4, 120.0, fs=fs, output="sos")
    x = runs[1][W0 + "contact_position"]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    bx.plot(x, r * 1e3, "k")
    bx.set(xlabel="wheel position [m]", ylabel="input [mm]", title="wheel-centre trajectory over the dip")
    ax.plot(x, (base.preload_n + df) / 1e3, color="0.7", label="TD (nonlinear Hertz)")
    ax.plot(x, (base.preload_n + scipy.signal.sosfiltfilt(sos, df)) / 1e3, label="TD, low-passed 120 Hz (P2)")
    ax.plot(
        x, (base.preload_n + scipy.signal.sosfiltfilt(sos, lin)) / 1e3, "--", label="linearised model, 120 Hz"
    )
    ax.set(
        ylabel="contact force [kN]", title="2 mm x 1 m dipped joint at 100 km/h, soft pads", xlim=(18.5, 22.5)
    )
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, out / "dipped_joint_p2.png")


def corrugation_spectrum(out: Path):
    """Axle-box acceleration PSD with and without corrugation, and the detection."""
    plt = plots.plt

    v = 160 / 3.6
    m = Measurement("aba", "wheelset_0/axlebox_acceleration", 12800.0, 1e-3, seed=2)
    corr = defects.Corrugation(40.0, 60.0, 0.05, 3e-6, taper_m=0.5)
    fig, ax = plt.subplots(figsize=(9, 4))
    for ds, label in (((), "no corrugation"), ((corr,), "3 um of 50 mm corrugation")):
        s = rc.case("stiff-300").replace(speed_mps=v, measurements=(m,), defects=ds)
        sim = Simulator(s, seed=4, ramp_s=0.2, x_start_m=40.0 - 0.2 * v - 30.0)
        aba = sim.advance(int((64.0 - sim.x_start) / v * sim.fs)).streams["measured/aba"]
        t = (aba.first_sample_index + np.arange(aba.n_samples)) / aba.fs_hz
        t_in, t_out = (40.5 - sim.x_start) / v, (59.5 - sim.x_start) / v
        sel = (t > t_in) & (t < t_out)
        f, p = scipy.signal.welch(aba.data[0][sel], aba.fs_hz, nperseg=2048)
        ax.semilogy(f, p, label=label)
        det = monitoring.CorrugationDetector.for_scenario(s, 12800.0).push(
            aba.first_sample_index, aba.data[0]
        )
        for d in det:
            label = f"detected: {d.wavelength_m * 1e3:.1f} mm, {d.amplitude_m * 1e6:.2f} um"
            ax.axvline(d.frequency_hz, color="r", ls=":", label=label)
    title = "axle-box acceleration on the corrugated span, 160 km/h (line at v / lambda = 889 Hz)"
    ax.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s^2)^2/Hz]", xlim=(0, 3000), title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, out / "corrugation_aba_spectrum.png")


def scores(out: Path, path: Path):
    """Probability of detection per flat size and speed; corrugation detection rate."""
    plt = plots.plt

    summary = json.loads(path.read_text())["summary"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    flat = summary.get("flat", {})
    for v in (80, 160, 300):
        keys = [k for k in flat if k.startswith(f"{v} km/h")]
        sizes = [float(k.split(", ")[1].split()[0]) for k in keys]
        ax.plot(sizes, [100 * flat[k]["pod"] for k in keys], "o-", label=f"{v} km/h")
    ax.axhline(95, color="k", ls=":", label="target 95 %")
    ax.set(xlabel="new flat length [mm]", ylabel="probability of detection [%]", title="WILD site, 11 cribs")
    corr = summary.get("corrugation", {})
    for v in (80, 160, 300):
        keys = [k for k in corr if k.startswith(f"{v} km/h")]
        amps = [float(k.split(", ")[1].split()[0]) for k in keys]
        bx.semilogx(amps, [100 * corr[k]["rate"] for k in keys], "o-", label=f"{v} km/h")
    bx.set(xlabel="corrugation amplitude [um]", ylabel="detection rate [%]", title="axle box, 30-100 mm")
    for a in (ax, bx):
        a.grid(True, alpha=0.3)
        a.legend()
    fig.tight_layout()
    _save(fig, out / "detector_scores.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/defects")
    ap.add_argument("--scores", nargs="*", default=[], help="score_detector.py JSON files")
    ap.add_argument("--scores-only", action="store_true", dest="scores_only", help="only the score figure")
    args = ap.parse_args(argv)
    out = fileio.check_output("--out", args.out, directory=True)
    out.mkdir(parents=True, exist_ok=True)
    if args.scores:
        merged = {"summary": {"flat": {}, "corrugation": {}, "false_alarms": {}}}
        for p in args.scores:
            for k, v in json.loads(Path(p).read_text())["summary"].items():
                merged["summary"][k].update(v)
        tmp = out / "scores.json"
        fileio.write_json(tmp, merged)
        scores(out, tmp)
    if args.scores_only:
        return 0
    joint_p2(out)
    corrugation_spectrum(out)
    flat_vs_speed(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
