"""The paper's comparison (Nordborg & Koh): six cases in the time-domain and the frequency-
domain model, the TD - FD differences per 1/3-octave band, and the figures.

TD: moving contact on the periodically supported rail, nonlinear Hertz contact, rotating
wheel (rigid mass + modes). FD: the paper's eqs. 3-5 (continuous rail, stationary wheel
without its rigid mass). Both use the same roughness, contact filter and (causal) damping.
Rail and wheel vibration are the accelerations at the contact point (dB re 1e-6 m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import CASE_NAMES, case, fileio, freqdomain, plots, spectra, track, wheel
from .chunk import Chunk
from .timedomain import Simulator

BANDS_HZ = (50.0, 5000.0)
W0 = "wheelset_0/"  # the one wheelset of a paper case
QUANTITIES = {
    "force": ("contact_force", "force", "force"),
    "rail": ("rail_acceleration", "acceleration", "rail_acceleration"),
    "wheel": ("wheel_acceleration", "acceleration", "wheel_acceleration"),
}


@dataclass
class CaseResult:
    name: str
    fs_hz: float
    freqs: np.ndarray  # narrowband grid [Hz]
    td_psd: dict  # quantity -> one-sided PSD
    fd_psd: dict
    centres: np.ndarray  # band centres [Hz]
    td_levels: dict  # quantity -> dB
    fd_levels: dict
    fd_wheel_rigid_db: np.ndarray  # FD wheel levels with the rigid-mass term (not in the paper)
    ext_rail_db: np.ndarray  # extended FD rail levels, energy average over the bay
    wheel_h1: tuple  # (freqs, |H1| of wheel displacement per force)
    pinned_pinned_hz: float
    speed_mps: float

    def diff(self, q: str) -> np.ndarray:
        return self.td_levels[q] - self.fd_levels[q]


def run_case(
    name: str, seconds: float = 20.0, fs_hz: float = 25600.0, seed: int = 0, progress=None
) -> CaseResult:
    """Simulate ``seconds`` after the start-up ramp and predict with the FD model."""
    s = case(name)
    sim = Simulator(s, fs_hz=fs_hz, seed=seed)
    sim.advance(int(round((sim.ramp_n / sim.fs + 0.1) * sim.fs)))
    n_total, chunk = int(round(seconds * sim.fs)), 25600
    parts = []
    for i in range(0, n_total, chunk):
        parts.append(sim.advance(min(chunk, n_total - i)).chunk)
        if progress:
            progress((i + chunk) / n_total)
    c = Chunk.concatenate(parts)
    centres = spectra.third_octave_centres(*BANDS_HZ)
    td_psd, td_levels = {}, {}
    for q, (ch, quantity, _) in QUANTITIES.items():
        x = c[W0 + ch] - (c[W0 + ch].mean() if q == "force" else 0.0)
        f, p = spectra.welch(x, sim.fs, 8192)
        td_psd[q] = p
        td_levels[q] = spectra.band_levels(f, p, centres, quantity)
    res = freqdomain.predict(s, f[1:])
    fd_psd = {q: np.concatenate([[0.0], res.psd(k)]) for q, (_, _, k) in QUANTITIES.items()}
    _, fd_bands = freqdomain.predict_bands(s, *BANDS_HZ)
    fd_levels = {q: fd_bands[k] for q, (_, _, k) in QUANTITIES.items()}
    fd_rigid = freqdomain.predict_bands(s, *BANDS_HZ, rigid_mass=True)[1]["wheel_acceleration"]
    ext = [
        freqdomain.predict_bands(s, *BANDS_HZ, extended=True, x_response_m=x)[1]["rail_acceleration"]
        for x in np.arange(8) * s.track.spacing_m / 8
    ]
    ext_rail = 10 * np.log10(np.mean(10 ** (np.array(ext) / 10), axis=0))
    fw, h1, _ = spectra.h1_estimate(-c[W0 + "contact_force"], c[W0 + "wheel_displacement"], sim.fs, 1 << 15)
    return CaseResult(
        name,
        sim.fs,
        f,
        td_psd,
        fd_psd,
        centres,
        td_levels,
        fd_levels,
        fd_rigid,
        ext_rail,
        (fw, np.abs(h1)),
        track.pinned_pinned_frequency(s.track),
        s.speed_mps,
    )


def band_mask(centres, lo, hi):
    nom = spectra.nominal(centres)
    return (nom >= lo) & (nom <= hi)


def claims(results: dict) -> dict:
    """The paper's claims evaluated in this model (numbers, no verdicts)."""
    out = {}
    for name, r in results.items():
        rail = r.diff("rail")
        pp = band_mask(r.centres, 1000, 1600)
        lo, hi = band_mask(r.centres, 100, 2000), band_mask(r.centres, 2500, 5000)
        nom = spectra.nominal(r.centres)
        nb = (r.freqs >= 1000) & (r.freqs <= 1600)
        at = nom == 1250
        out[name] = {
            "rail_extended_fd_bay_average_minus_fd_at_1250_hz_db": float(
                (r.ext_rail_db - r.fd_levels["rail"])[at][0]
            ),
            "rail_td_minus_extended_fd_at_1250_hz_db": float((r.td_levels["rail"] - r.ext_rail_db)[at][0]),
            "rail_td_minus_extended_fd_max_400_630_hz_db": float(
                (r.td_levels["rail"] - r.ext_rail_db)[band_mask(r.centres, 400, 630)].max()
            ),
            "rail_td_minus_fd_narrowband_max_1000_1600_hz_db": float(
                np.max(10 * np.log10(r.td_psd["rail"][nb] / r.fd_psd["rail"][nb]))
            ),
            "rail_td_minus_fd_at_1250_hz_db": float(rail[nom == 1250][0]),
            "rail_td_minus_fd_max_1000_1600_hz_db": float(rail[pp].max()),
            "rail_td_minus_fd_band_of_max": float(nom[pp][np.argmax(rail[pp])]),
            "mean_abs_diff_100_2000_hz_db": {q: float(np.mean(np.abs(r.diff(q)[lo]))) for q in QUANTITIES},
            "mean_abs_diff_2500_5000_hz_db": {q: float(np.mean(np.abs(r.diff(q)[hi]))) for q in QUANTITIES},
            "wheel_td_minus_fd_with_rigid_mass_mean_abs_db": float(
                np.mean(np.abs(r.td_levels["wheel"] - r.fd_wheel_rigid_db))
            ),
            "wheel_split_peaks_hz": _wheel_split_peaks(r),
        }
    return out


def _wheel_split_peaks(r: CaseResult) -> list:
    """For each wheel mode: (expected f - n Omega/2pi, expected +, found peaks of the TD H1)."""
    from scipy.signal import find_peaks

    s = case(r.name)
    f, mag = r.wheel_h1
    out = []
    for mode, (lo, hi) in zip(s.wheel.modes, wheel.split_frequencies(s.wheel, s.speed_mps), strict=False):
        sel = (f > lo - 40) & (f < hi + 40)
        peaks, _ = find_peaks(mag[sel], prominence=0.05 * mag[sel].max())
        top = np.sort(f[sel][peaks[np.argsort(mag[sel][peaks])[-2:]]])
        out.append(
            {
                "mode_hz": mode.frequency_hz,
                "n": mode.nodal_diameters,
                "expected_hz": [lo, hi],
                "found_hz": [float(x) for x in top],
            }
        )
    return out


def summary(results: dict) -> dict:
    doc = {
        "bands_hz": list(spectra.nominal(next(iter(results.values())).centres)),
        "references": {"force": "dB re 1 N", "rail": "dB re 1e-6 m/s^2", "wheel": "dB re 1e-6 m/s^2"},
        "models": {
            "TD": "moving contact, periodic supports, nonlinear Hertz, rotating wheel",
            "FD": "paper eqs. 3-5: continuous support, stationary wheel without rigid mass",
        },
        "cases": {},
        "claims": claims(results),
    }
    for name, r in results.items():
        doc["cases"][name] = {
            "pinned_pinned_hz": r.pinned_pinned_hz,
            "speed_mps": r.speed_mps,
            **{f"{q}_td_db": r.td_levels[q] for q in QUANTITIES},
            **{f"{q}_fd_db": r.fd_levels[q] for q in QUANTITIES},
            **{f"{q}_td_minus_fd_db": r.diff(q) for q in QUANTITIES},
            "wheel_fd_with_rigid_mass_db": r.fd_wheel_rigid_db,
            "rail_extended_fd_bay_average_db": r.ext_rail_db,
        }
    return doc


# ----------------------------------------------------------------------------------------
# Figures


def force_figure(r: CaseResult):
    fig, ax = plots.plt.subplots(figsize=(8, 4.2))
    sel = (r.freqs >= 20) & (r.freqs <= 5000)
    for psd, lw, label in ((r.td_psd["force"], 1.2, "TD"), (r.fd_psd["force"], 1.0, "FD (eqs. 3-5)")):
        p = psd[sel]
        ax.semilogx(r.freqs[sel][p > 0], 10 * np.log10(p[p > 0]), lw=lw, label=label)
    ax.axvline(r.pinned_pinned_hz, color="k", ls=":", lw=0.8, label="pinned-pinned")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("contact force PSD [dB re 1 N²/Hz]")
    ax.set_title(f"Contact force spectrum, {r.name}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def levels_figure(r: CaseResult, quantities=("rail", "wheel")):
    fig, ax = plots.plt.subplots(figsize=(8, 4.2))
    colours = {"rail": "C0", "wheel": "C3", "force": "C2"}
    for q in quantities:
        ax.plot(r.centres, r.td_levels[q], color=colours[q], lw=2.6, label=f"{q} TD")
        ax.plot(r.centres, r.fd_levels[q], color=colours[q], lw=1.0, ls="--", label=f"{q} FD")
    if "wheel" in quantities:
        ax.plot(
            r.centres,
            r.fd_wheel_rigid_db,
            color=colours["wheel"],
            lw=1.0,
            ls=":",
            label="wheel FD + rigid mass",
        )
    ax.set_ylabel("acceleration [dB re 1e-6 m/s²]")
    ax.set_title(f"Rail and wheel vibration at the contact, {r.name} (TD thick, FD thin)")
    plots.band_axis(ax, r.centres)
    ax.legend()
    fig.tight_layout()
    return fig


def rail_300_figure(results: dict):
    fig, ax = plots.plt.subplots(figsize=(8, 4.2))
    for name, col in (("soft-300", "C0"), ("stiff-300", "C1")):
        r = results[name]
        ax.plot(r.centres, r.td_levels["rail"], color=col, lw=2.6, label=f"{name} TD")
        ax.plot(r.centres, r.fd_levels["rail"], color=col, lw=1.0, ls="--", label=f"{name} FD")
    ax.set_ylabel("rail acceleration [dB re 1e-6 m/s²]")
    ax.set_title("Rail vibration at 300 km/h (TD thick, FD thin)")
    plots.band_axis(ax, next(iter(results.values())).centres)
    ax.legend()
    fig.tight_layout()
    return fig


def difference_figure(results: dict):
    fig, axs = plots.plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
    for ax, q in zip(axs, QUANTITIES, strict=False):
        for name, r in results.items():
            ax.plot(r.centres, r.diff(q), "-" if name.startswith("soft") else "--", marker=".", label=name)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_title(f"{q}: TD - FD [dB]")
        plots.band_axis(ax, next(iter(results.values())).centres)
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def wheel_split_figure(results: dict):
    fig, ax = plots.plt.subplots(figsize=(9, 4.2))
    for name in ("stiff-200", "stiff-300", "stiff-400"):
        f, mag = results[name].wheel_h1
        sel = (f > 1600) & (f < 3100)
        ax.semilogy(f[sel], mag[sel], lw=0.8, label=f"TD {name}")
    s = case("stiff-300")
    fw = np.linspace(1600, 3100, 6000)
    ax.semilogy(
        fw, np.abs(wheel.receptance(s.wheel, fw, rigid_mass=True)), "k", lw=0.8, label="stationary wheel"
    )
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|wheel displacement / force| [m/N]")
    ax.set_title("Rotating wheel: peaks split to f ± nΩ/2π (H1 from the TD runs)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def write(results: dict, out: Path) -> dict:
    """Figures and summary.json into ``out``."""
    out = Path(out)
    for name, r in results.items():
        plots.save_figure(force_figure(r), out / f"force_{name}.png")
        plots.save_figure(levels_figure(r), out / f"levels_{name}.png")
    if all(n in results for n in ("soft-300", "stiff-300")):
        plots.save_figure(rail_300_figure(results), out / "rail_300.png")
    plots.save_figure(difference_figure(results), out / "td_minus_fd.png")
    if all(n in results for n in ("stiff-200", "stiff-300", "stiff-400")):
        plots.save_figure(wheel_split_figure(results), out / "wheel_splitting.png")
    doc = summary(results)
    fileio.write_json(out / "summary.json", doc)
    return doc


def run(
    names=CASE_NAMES, seconds: float = 20.0, fs_hz: float = 25600.0, seed: int = 0, progress=None
) -> dict:
    results = {}
    for k, name in enumerate(names):
        results[name] = run_case(
            name,
            seconds,
            fs_hz,
            seed,
            (lambda x, k=k: progress((k + min(x, 1.0)) / len(names))) if progress else None,
        )
    return results
