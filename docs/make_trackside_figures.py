"""Figures of the trackside sensors (docs/engine.md §5, README):
`.venv/bin/python docs/make_trackside_figures.py [OUT]` (default docs/figures/trackside).

* influence.png: a wheel at 5 m/s passing a sensor in a crib: rail displacement against the
  static influence line of an independent finite-element rail, and the wheel-load channel;
* passby.png: one wheel at 100 km/h passing a rail accelerometer at a midspan: the
  spectrogram against the wheel's distance from the sensor, and band levels against distance
  beside the slopes of the model's EN 15461 decay rate;
* coupling.png: a bogie coupled - uncoupled per 1/3-octave band (benchmarks/bench_train.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.signal

import rollnoise_core as rc
from rollnoise_core import decay, plots, spectra
from rollnoise_core.chunk import Chunk
from rollnoise_core.damping import Damping
from rollnoise_core.roughness import RoughnessSpectrum
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import TracksideSensor
from rollnoise_core.timedomain import Simulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_train import coupling_levels  # noqa: E402

plt = plots.plt
OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/trackside")


def streams(sim: Simulator, seconds: float, chunk: int = 16384) -> dict[str, Chunk]:
    got = {}
    for _ in range(int(np.ceil(seconds * sim.fs / chunk))):
        for k, c in sim.advance(chunk).streams.items():
            got.setdefault(k, []).append(c)
    return {k: Chunk.concatenate(v) for k, v in got.items()}


def wheel_position(sim: Simulator, c: Chunk) -> np.ndarray:
    t = (c.first_sample_index + np.arange(c.n_samples)) / c.fs_hz
    return sim.x_start + sim.scenario.speed_mps * t


def influence():
    s = rc.case("soft-300")
    smooth = RoughnessSpectrum((1.0, 10.0), (-np.inf, -np.inf), "smooth")
    s = s.replace(rail_roughness=smooth, speed_mps=5.0)
    s = s.replace(track=s.track.replace(damping=Damping("viscous")))
    d = s.track.spacing_m
    x_s = 20 * d + 6 / 16 * d
    gauges = (20 * d + 0.25 * d, 20 * d + 0.75 * d)
    s = s.replace(sensors=(TracksideSensor("crib", x_s, gauges),))
    sim = Simulator(s, seed=1)
    c = streams(sim, (x_s + 11.0 - sim.x_start) / s.speed_mps)["trackside/crib"]
    x = wheel_position(sim, c) - x_s
    n = int(np.ceil(10.0 / (d / 16)))
    grid = np.arange(-n, n + 1) * d / 16
    fe = decay.fe_transfer_receptances(
        s.track, [0.02], x_s, x_s + grid, elements_per_bay=16, bays_each_side=60
    )
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(
        grid, 1e3 * s.preload_n * fe[:, 0].real, "k", lw=3, alpha=0.4, label="static, FE rail (independent)"
    )
    a1.plot(x, 1e3 * c["rail_displacement"], "C0", label="sensor, time domain (5 m/s)")
    a1.set_ylabel("rail displacement [mm], down +")
    a1.legend()
    a2.plot(x, c["wheel_load"] / 1e3, "C1", label="wheel load Q1 - Q2")
    a2.axhline(s.preload_n / 1e3, color="k", lw=0.8, ls="--", label="static load")
    for g in gauges:
        a2.axvline(g - x_s, color="0.6", lw=0.8)
    a2.set_xlabel("wheel position relative to the sensor [m]")
    a2.set_ylabel("[kN]")
    a2.set_xlim(-10, 10)
    a2.legend()
    fig.suptitle("A wheel passing a sensor in a crib: influence line and wheel-load channel")
    fig.tight_layout()
    fig.savefig(OUT / "influence.png", dpi=110)
    plt.close(fig)


def passby():
    s = from_parameters("stiff-300", speed_kmh=100.0)
    d = s.track.spacing_m
    x_s = 55.5 * d
    s = s.replace(sensors=(TracksideSensor("midspan", x_s),))
    sim = Simulator(s, seed=2, sensor_reach_m=30.0)  # the far field is the subject: beyond the default 15 m
    c = streams(sim, (x_s + 30.0 - sim.x_start) / s.speed_mps)["trackside/midspan"]
    x = wheel_position(sim, c) - x_s
    acc = c["rail_acceleration"]
    fs = c.fs_hz
    f, t, sxx = scipy.signal.spectrogram(acc, fs, nperseg=512, noverlap=384)
    xt = np.interp(t, np.arange(acc.size) / fs, x)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8))
    sel = (xt > -25) & (xt < 25)
    im = a1.pcolormesh(xt[sel], f / 1e3, 10 * np.log10(sxx[:, sel] + 1e-30), shading="auto", vmin=-40)
    a1.set_ylim(0, 5)
    a1.set_xlabel("wheel position relative to the sensor [m]")
    a1.set_ylabel("frequency [kHz]")
    a1.set_title("rail acceleration at a midspan sensor, stiff pads, 100 km/h")
    fig.colorbar(im, ax=a1, label="PSD [dB re 1 (m/s²)²/Hz]")
    centres = spectra.third_octave_centres(1000, 3150)[::2]  # 1, 1.6, 2.5 kHz
    rate = decay.decay_rate_en15461(s.track, centres).decay_db_per_m
    lo_e, hi_e = spectra.band_edges(centres)
    ahead = (xt < -1) & (xt > -20)
    for k, (fc, dr) in enumerate(zip(spectra.nominal(centres), rate, strict=True)):
        inside = (f >= lo_e[k]) & (f < hi_e[k])
        lv = 10 * np.log10(sxx[inside].sum(axis=0) * (f[1] - f[0]) + 1e-30)
        a2.plot(xt[ahead], lv[ahead], f"C{k}", lw=0.8, label=f"{fc:g} Hz band")
        fit = np.polyfit(xt[ahead], lv[ahead], 1)[0]
        x0 = -2.0
        l0 = np.interp(x0, xt[ahead], lv[ahead])
        xx = np.array([-20.0, x0])
        a2.plot(
            xx, l0 + dr * (xx - x0), f"C{k}--", lw=2, label=f"EN 15461 {dr:.1f} dB/m (slope here {fit:.1f})"
        )
    a2.set_xlabel("wheel position relative to the sensor [m]")
    a2.set_ylabel("band level [dB re 1 (m/s²)²]")
    a2.set_title("approach: level against distance")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "passby.png", dpi=110)
    plt.close(fig)


def coupling():
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, name in zip(axes, ("soft-300", "stiff-300"), strict=True):
        centres, diff = coupling_levels(name, 8.0)
        nom = spectra.nominal(centres)
        w = 0.2
        for k, (ch, dv) in enumerate(diff.items()):
            ax.bar(np.arange(nom.size) + (k - 1.5) * w, dv, w, label=ch)
        ax.set_xticks(np.arange(nom.size), [f"{v:g}" for v in nom], rotation=90)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_title(f"bogie {name}: coupled - uncoupled")
        ax.set_xlabel("1/3-octave band [Hz]")
    axes[0].set_ylabel("level difference [dB]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "coupling.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    influence()
    passby()
    coupling()
    print("wrote", ", ".join(str(OUT / n) for n in ("influence.png", "passby.png", "coupling.png")))
