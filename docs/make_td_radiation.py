"""The time-domain side of docs/radiation.md (§6, §7):
`.venv/bin/python docs/make_td_radiation.py [OUT] [--only routes|microphone] [--mic-cases a,b]`.

For the six paper cases and the coach: the pass-by from the FD prediction and from the TD
spectra (TD - FD rail sound power per band and L_pAeq,Tp), and the virtual microphone against
the band calculation fed with the contact spectra of the same run. Writes PNGs to OUT (default
docs/figures/radiation) and prints the Markdown tables. Heavy: 20 s of TD per case; the
microphone part (default soft-300 and stiff-300) builds per case the coach's rail model
(about 75 s cold) and two microphone tables (about 30-50 s each cold, then cached).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from rollnoise_core import microphone, passby, plots, runs, soundpower, spectra, train
from rollnoise_core.scenario import CASE_NAMES, case

plt = plots.plt
ARGS = sys.argv[1:]
ONLY = ARGS[ARGS.index("--only") + 1] if "--only" in ARGS else None
MIC_CASES = (ARGS[ARGS.index("--mic-cases") + 1] if "--mic-cases" in ARGS else "soft-300,stiff-300").split(
    ","
)
POSITIONAL = [
    a for i, a in enumerate(ARGS) if not a.startswith("--") and (i == 0 or not ARGS[i - 1].startswith("--"))
]
OUT = Path(POSITIONAL[0] if POSITIONAL else "docs/figures/radiation")
C = spectra.third_octave_centres(100, 5000)
NOM = spectra.nominal(C)
PP = [list(NOM).index(b) for b in (1000, 1250, 1600)]


def energy(levels) -> float:
    lv = np.asarray(levels, float)
    return float(10 * np.log10(np.sum(10 ** (lv[np.isfinite(lv)] / 10))))


def routes():
    """FD and TD routes of the coach, six cases."""
    print("\n### FD route vs TD route, coach, 100 Hz - 5 kHz, 7.5 m / 1.2 m [dB(A)]\n")
    print(
        "| case | FD L_pAeq,Tp (rail / wheel / sleeper) | TD L_pAeq,Tp (rail / wheel / sleeper) "
        "| TD - FD total | TD - FD rail | TD - FD total, bay-averaged L_eff |"
    )
    print("|---|---|---|---|---|---|")
    out = {}
    for name in CASE_NAMES:
        s = case(name)
        coach = train.preset("coach", wheel=s.wheel, preload_n=s.preload_n)
        fd_bands = soundpower.fd_velocity_bands(s, C)
        td_bands = runs.td_velocity_bands(s, C, 20.0)
        res = {}
        for leff in ("en15461", "bay-average"):
            for route, bands in (("fd", fd_bands), ("td", td_bands)):
                power = soundpower.sound_power(bands, s, leff_method=leff)
                res[route, leff] = (power, passby.passby(power, coach, s.speed_mps))
        (pf, bf), (pt, bt) = res["fd", "en15461"], res["td", "en15461"]
        lf, lt = bf.LpAeq_Tp_dBA, bt.LpAeq_Tp_dBA
        ba = (
            res["td", "bay-average"][1].LpAeq_Tp_dBA["total"]
            - res["fd", "bay-average"][1].LpAeq_Tp_dBA["total"]
        )
        print(
            f"| {name} | {lf['total']:.1f} ({lf['rail']:.1f} / {lf['wheel']:.1f} / {lf['sleeper']:.1f}) "
            f"| {lt['total']:.1f} ({lt['rail']:.1f} / {lt['wheel']:.1f} / {lt['sleeper']:.1f}) "
            f"| {lt['total'] - lf['total']:+.1f} | {lt['rail'] - lf['rail']:+.1f} | {ba:+.1f} |"
        )
        out[name] = (pf, bf, pt, bt, fd_bands, td_bands)
    return out


def open_question(out):
    print("\n### The open question: TD - FD per band, coach [dB]\n")
    print("Rail sound power (= rail vibration at the contact, same L_eff):\n")
    print("| band [Hz] | " + " | ".join(CASE_NAMES) + " |")
    print("|---" * (len(CASE_NAMES) + 1) + "|")
    diffs = {n: soundpower.rail_power_difference_db(o[2], o[0]) for n, o in out.items()}
    for i, b in enumerate(NOM):
        print(f"| {b:g} | " + " | ".join(f"{diffs[n][i]:+.1f}" for n in CASE_NAMES) + " |")
    print("\nA-weighted L_pAeq,Tp per band, total (rail + wheel + sleeper), TD - FD:\n")
    print("| band [Hz] | " + " | ".join(CASE_NAMES) + " |")
    print("|---" * (len(CASE_NAMES) + 1) + "|")
    for i, b in enumerate(NOM):
        cells = [
            out[n][3].band_LpAeq_dBA["total"][i] - out[n][1].band_LpAeq_dBA["total"][i] for n in CASE_NAMES
        ]
        print(f"| {b:g} | " + " | ".join(f"{c:+.1f}" for c in cells) + " |")
    print("\nThe pinned-pinned bands (1000-1600 Hz) and the rest, L_pAeq,Tp [dB(A)]:\n")
    print(
        "| case | rail power TD - FD, 1000/1250/1600 Hz | total TD - FD | total TD - FD with the FD "
        "spectrum put into 1000-1600 Hz | share of the total in 1000-1600 Hz, TD |"
    )
    print("|---|---|---|---|---|")
    for n in CASE_NAMES:
        pf, bf, pt, bt = out[n][:4]
        d = diffs[n][PP]
        tot_td, tot_fd = bt.band_LpAeq_dBA["total"], bf.band_LpAeq_dBA["total"]
        mixed = tot_td.copy()
        mixed[PP] = tot_fd[PP]
        share = energy(tot_td[PP]) - energy(tot_td)
        print(
            f"| {n} | {d[0]:+.1f} / {d[1]:+.1f} / {d[2]:+.1f} | {energy(tot_td) - energy(tot_fd):+.1f} "
            f"| {energy(mixed) - energy(tot_fd):+.1f} | {share:+.1f} dB |"
        )
    fig, axs = plt.subplots(1, 2, figsize=(13, 4.4), sharey=True)
    for n in CASE_NAMES:
        style = "-" if n.startswith("soft") else "--"
        axs[0].plot(C, diffs[n], style, marker=".", label=n)
        axs[1].plot(
            C,
            out[n][3].band_LpAeq_dBA["total"] - out[n][1].band_LpAeq_dBA["total"],
            style,
            marker=".",
            label=n,
        )
    axs[0].set_title("rail sound power, TD - FD [dB]")
    axs[1].set_title("coach L_pAeq,Tp per band (all sources), TD - FD [dB]")
    for ax in axs:
        ax.axhline(0, color="k", lw=0.6)
        ax.axvspan(890, 1780, color="0.9", zorder=0)
        plots.band_axis(ax, C)
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    plots.save_figure(fig, OUT / "td_minus_fd_radiation.png")
    fig, ax = plt.subplots(figsize=(8, 4.2))
    x = np.arange(len(CASE_NAMES))
    for k, (label, key) in enumerate(
        (("total", "total"), ("rail", "rail"), ("wheel", "wheel"), ("sleeper", "sleeper"))
    ):
        fd = [out[n][1].LpAeq_Tp_dBA[key] for n in CASE_NAMES]
        td = [out[n][3].LpAeq_Tp_dBA[key] for n in CASE_NAMES]
        ax.plot(x + 0.05 * k, fd, "o", color=f"C{k}", mfc="none", label=f"{label} FD")
        ax.plot(x + 0.05 * k, td, "s", color=f"C{k}", label=f"{label} TD")
    ax.set_xticks(x, CASE_NAMES)
    ax.set_ylabel("coach L_pAeq,Tp [dB(A)]")
    ax.set_title("FD route (open) and TD route (filled), 7.5 m / 1.2 m")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    plots.save_figure(fig, OUT / "fd_vs_td_route.png")


def microphone_section():
    print("\n### Virtual microphone vs the band calculation (TD route), coach [dB(A)]\n")
    print(
        "| case | mic L_pAeq,Tp (rail+sleeper / wheel) | TD route: one wheelset's spectra (rail+sleeper / "
        "wheel) | mic - TD route: total / rail+sleeper / wheel | band calc with the coach's own contact "
        "spectra: total (rail+sleeper) | run [s] |"
    )
    print("|---|---|---|---|---|---|")
    rows = {}
    for name in MIC_CASES:
        s0 = case(name)
        coach = train.preset("coach", wheel=s0.wheel, preload_n=s0.preload_n)
        s = s0.replace(train=coach)
        pos = microphone.MicrophonePosition(0.0)
        kept = {}  # (rail, wheelset, quantity) -> samples while the wheelset is in the pass-by window

        def observe(chunks, s=s, kept=kept, coach=coach):
            for r, ch in enumerate(chunks):
                for k in range(len(s.wheelsets)):
                    inside = np.abs(ch[f"wheelset_{k}/contact_position"]) < 0.5 * coach.length_m
                    for q in ("rail", "wheel"):
                        kept.setdefault((r, k, q), []).append(ch[f"wheelset_{k}/{q}_velocity"][inside])

        t0 = time.perf_counter()
        rec = runs.record_passby(s, pos, window_m=30.0, observe=observe)
        secs = time.perf_counter() - t0
        p = rec.pressure
        mic = {
            k: microphone.band_levels(p[ch], p.fs_hz, C, rec.window_s, p.first_sample_index)
            for k, ch in (("total", "pressure"), ("rail", "pressure_rail"), ("wheel", "pressure_wheel"))
        }
        psd = {"rail": [], "wheel": []}
        for (_, _, q), parts in kept.items():
            f, pxx = spectra.welch(np.concatenate(parts), rec.pressure.fs_hz * rec.stage.decimation, 2048)
            psd[q].append(pxx)
        bands = soundpower.velocity_bands_from_psd(
            f[1:], np.mean(psd["rail"], axis=0)[1:], np.mean(psd["wheel"], axis=0)[1:], C, s0
        )
        own = passby.passby(soundpower.sound_power(bands, s0), coach, s0.speed_mps).LpAeq_Tp_dBA
        td = runs.td_velocity_bands(s0, C, 20.0)
        pb = passby.passby(soundpower.sound_power(td, s0), coach, s0.speed_mps)
        lv = pb.LpAeq_Tp_dBA
        rs = energy([lv["rail"], lv["sleeper"]])
        m = {k: v[1] for k, v in mic.items()}
        print(
            f"| {name} | {m['total']:.1f} ({m['rail']:.1f} / {m['wheel']:.1f}) "
            f"| {lv['total']:.1f} ({rs:.1f} / {lv['wheel']:.1f}) | {m['total'] - lv['total']:+.1f} / "
            f"{m['rail'] - rs:+.1f} / {m['wheel'] - lv['wheel']:+.1f} "
            f"| {own['total']:.1f} ({energy([own['rail'], own['sleeper']]):.1f}) | {secs:.0f} |"
        )
        rows[name] = (mic, pb)
    fig, axs = plt.subplots(1, 2, figsize=(13, 4.4), sharey=True)
    for ax, name in zip(axs, ("soft-300", "stiff-300"), strict=True):
        mic, pb = rows[name]
        b = pb.band_LpAeq_dBA
        ax.plot(C, mic["rail"][0], "C0-", lw=2.2, label="microphone: rail + sleepers")
        ax.plot(
            C,
            10 * np.log10(10 ** (b["rail"] / 10) + 10 ** (b["sleeper"] / 10)),
            "C0--",
            label="TD route: rail + sleepers",
        )
        ax.plot(C, mic["wheel"][0], "C3-", lw=2.2, label="microphone: wheels")
        ax.plot(C, b["wheel"], "C3--", label="TD route: wheels")
        ax.set_title(f"{name}, coach, 7.5 m / 1.2 m")
        plots.band_axis(ax, C)
    axs[0].set_ylabel("L_pAeq,Tp per band [dB(A)]")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    plots.save_figure(fig, OUT / "microphone_vs_band.png")


if __name__ == "__main__":
    if ONLY in (None, "routes"):
        open_question(routes())
    if ONLY in (None, "microphone"):
        microphone_section()
    print(f"\nfigures in {OUT}/")
