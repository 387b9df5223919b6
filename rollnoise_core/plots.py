"""Figures (matplotlib, Agg backend), written atomically."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import spectra  # noqa: E402
from .fileio import atomic_path  # noqa: E402

LEVEL_LABELS = {
    "force": "contact force [dB re 1 N]",
    "rail_velocity": "rail velocity [dB re 1e-9 m/s]",
    "wheel_velocity": "wheel velocity [dB re 1e-9 m/s]",
    "rail_acceleration": "rail acceleration [dB re 1e-6 m/s²]",
    "wheel_acceleration": "wheel acceleration [dB re 1e-6 m/s²]",
}


def save_figure(fig, path) -> Path:
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=(path.suffix or ".png").lstrip("."))
    finally:
        plt.close(fig)
    return path


def band_axis(ax, centres):
    labels = spectra.nominal(centres)
    step = max(1, len(centres) // 12)
    ax.set_xscale("log")
    ax.set_xticks(centres[::step])
    ax.set_xticklabels([f"{x:g}" for x in labels[::step]], rotation=45)
    ax.minorticks_off()
    ax.set_xlabel("1/3-octave band [Hz]")
    ax.grid(True, alpha=0.3)


def fd_case_figure(name: str, freqs, force_psd, centres, levels: dict):
    """Narrowband force PSD and the band levels of force and rail/wheel vibration."""
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.4))
    axs[0].semilogx(freqs, 10 * np.log10(force_psd))
    axs[0].set_xlabel("frequency [Hz]")
    axs[0].set_ylabel("contact force PSD [dB re 1 N²/Hz]")
    axs[0].grid(True, which="both", alpha=0.3)
    axs[1].plot(centres, levels["force"], "o-")
    axs[1].set_ylabel(LEVEL_LABELS["force"])
    band_axis(axs[1], centres)
    axs[2].plot(centres, levels["rail_velocity"], "o-", label="rail")
    axs[2].plot(centres, levels["wheel_velocity"], "s-", label="wheel")
    axs[2].set_ylabel("velocity [dB re 1e-9 m/s]")
    axs[2].legend()
    band_axis(axs[2], centres)
    fig.suptitle(f"Frequency-domain prediction, {name}")
    fig.tight_layout()
    return fig


def fd_overview_figure(results: dict):
    """All cases: force and rail/wheel velocity levels (one line per case)."""
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.4), sharex=True)
    for name, (centres, lv) in results.items():
        style = "-" if name.startswith("soft") else "--"
        for ax, key in zip(axs, ("force", "rail_velocity", "wheel_velocity"), strict=False):
            ax.plot(centres, lv[key], style, marker=".", label=name)
    for ax, key in zip(axs, ("force", "rail_velocity", "wheel_velocity"), strict=False):
        ax.set_ylabel(LEVEL_LABELS[key])
        band_axis(ax, next(iter(results.values()))[0])
    axs[0].legend(fontsize=8)
    fig.suptitle("Frequency-domain model (paper eqs. 3-5): six cases")
    fig.tight_layout()
    return fig


def fd_force_grid_figure(spectra_by_case: dict):
    """Narrowband FD contact-force spectra of several cases, one panel each."""
    names = list(spectra_by_case)
    cols = 3
    rows = -(-len(names) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(15, 4 * rows), sharex=True, sharey=True, squeeze=False)
    for ax, name in zip(axs.ravel(), names, strict=False):
        f, p = spectra_by_case[name]
        ax.semilogx(f[p > 0], 10 * np.log10(p[p > 0]))
        ax.set_title(name)
        ax.grid(True, which="both", alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel("frequency [Hz]")
    for ax in axs[:, 0]:
        ax.set_ylabel("force PSD [dB re 1 N²/Hz]")
    fig.suptitle("Frequency-domain contact force spectra (paper eqs. 3-5)")
    fig.tight_layout()
    return fig


def receptance_figure(freqs, curves: dict, title: str):
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, a in curves.items():
        axs[0].semilogx(freqs, 20 * np.log10(np.abs(a)), label=label)
        axs[1].semilogx(freqs, np.degrees(np.angle(a)), label=label)
    axs[0].set_ylabel("|receptance| [dB re 1 m/N]")
    axs[1].set_ylabel("phase [deg]")
    axs[1].set_xlabel("frequency [Hz]")
    for ax in axs:
        ax.grid(True, which="both", alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


PASSBY_COLOURS = {"rail": "tab:blue", "wheel": "tab:red", "sleeper": "tab:green"}


def passby_figure(centres, band_levels: dict, overall: dict | None, title: str, ylabel: str):
    """Pass-by spectrum: per band a bar as high as the total A-weighted level, split into the
    rail, wheel and sleeper contributions in proportion to their energy (left); the three
    contributions and the total as levels (right)."""
    c = np.asarray(centres)
    names = [n for n in PASSBY_COLOURS if n in band_levels]
    total = np.asarray(band_levels["total"])
    energy = {n: 10.0 ** (np.asarray(band_levels[n]) / 10.0) for n in names}
    etot = sum(energy.values())
    floor = np.floor(np.nanmin(total[np.isfinite(total)]) / 10.0) * 10.0 - 10.0
    x = np.arange(c.size)
    fig, axs = plt.subplots(1, 2, figsize=(14, 4.8))
    bottom = np.full(c.size, floor)
    for n in names:
        h = (total - floor) * energy[n] / etot
        lbl = n if overall is None else f"{n} ({overall[n]:.1f} dB(A))"
        axs[0].bar(x, h, bottom=bottom, color=PASSBY_COLOURS[n], label=lbl, width=0.8)
        bottom = bottom + h
    labels = [f"{v:g}" for v in spectra.nominal(c)]
    step = max(1, c.size // 12)
    axs[0].set_xticks(x[::step])
    axs[0].set_xticklabels(labels[::step], rotation=45)
    axs[0].set_xlabel("1/3-octave band [Hz]")
    axs[0].set_ylabel(ylabel + " (bar split by energy share)")
    axs[0].set_ylim(floor, np.nanmax(total) + 5.0)
    axs[0].grid(True, axis="y", alpha=0.3)
    axs[0].legend(fontsize=8, title=None if overall is None else f"total {overall['total']:.1f} dB(A)")
    for n in names:
        axs[1].plot(c, band_levels[n], "o-", color=PASSBY_COLOURS[n], label=n, ms=3)
    axs[1].plot(c, total, "k-", lw=2, label="total")
    axs[1].set_ylabel(ylabel)
    axs[1].set_ylim(floor, np.nanmax(total) + 5.0)
    band_axis(axs[1], c)
    axs[1].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
