"""How a loss factor becomes a complex stiffness: hysteretic, viscous or causal.

A component with static stiffness ``K`` and loss factor ``eta`` gets the complex stiffness
``K * psi(f)``; this module returns ``psi`` (dimensionless) for frequencies ``f >= 0`` [Hz]
under the time convention ``exp(+i w t)`` (a passive element has ``Im psi >= 0``).

Models
------
``hysteretic``
    ``psi = 1 + i eta``: the constant loss factor of TWINS-type frequency-domain models.
    It is *not causal*: its impulse response has energy at negative times.
``viscous``
    Kelvin-Voigt, ``psi = 1 + i eta f/f_ref``: matches the loss factor exactly at the
    element's reference frequency ``f_ref`` and the real stiffness everywhere; the loss
    grows in proportion to frequency.
``causal`` (default)
    A generalised Maxwell body (a static spring in parallel with Maxwell spring-dashpot
    arms, relaxation frequencies three per decade from a decade below to a decade above a
    stated band) fitted by non-negative least squares to ``1 + i eta`` over that band, so that
    it is causal and passive by construction (every arm has a non-negative stiffness). With
    ``static="nominal"`` (the rail and the ballast) the static spring is the nominal
    stiffness, ``psi(0) = 1``, and the arms add to it; with ``static="band"`` (a pad given
    by one stiffness, the paper's) the nominal stiffness is the band's and the static spring
    is held at >= ``STATIC_FLOOR`` of it [estimate] (without that floor the fit for
    eta >= 0.25 relaxes to zero static stiffness). :func:`datasheet_stiffness` is the pad of a
    datasheet: its static value at DC, its dynamic value at the test frequency. By the Kramers-Kronig
    relations a constant loss factor cannot come with a constant real stiffness: the fit
    trades the two off, and for large loss factors (pads 0.25, ballast 1.0) the real stiffness
    varies across the band. :func:`deviation` reports by how much (docs/physics.md §3.3-§3.4).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import validate

MODELS = ("hysteretic", "viscous", "causal")
STATIC_FLOOR = 0.5
VISCOUS_RELAX_HZ = 1e12  # a dashpot as a Maxwell arm (arms)
STATICS = ("nominal", "band")  # what the nominal stiffness of an element is (module docstring)


@dataclass(frozen=True)
class Damping:
    """Damping description shared by the frequency- and time-domain models.

    model: one of ``hysteretic``, ``viscous``, ``causal``.
    """

    model: str = "causal"

    def __post_init__(self):
        validate.choice("damping model", self.model, MODELS)


@lru_cache(maxsize=64)
def _maxwell_fit(eta: float, f_lo: float, f_hi: float, static: str = "band") -> tuple[np.ndarray, np.ndarray]:
    """Arm stiffnesses (first entry: the static spring) and relaxation frequencies [Hz] of the
    fit to ``1 + i eta`` over [f_lo, f_hi]: the static spring 1 (``static="nominal"``) or
    fitted and >= STATIC_FLOOR (``"band"``)."""
    from scipy.optimize import nnls  # lazy: keeps the simulator's start-up short

    f_relax, f, cols = _grid(f_lo, f_hi)
    a = np.concatenate([cols.real, cols.imag / eta], axis=0)
    w0 = 1.0 if static == "nominal" else STATIC_FLOOR
    b = np.ones(2 * f.size) - w0 * a[:, 0]
    if static == "nominal":
        weights = np.concatenate([[1.0], nnls(a[:, 1:], b)[0]])
    else:
        weights, _ = nnls(a, b)
        weights[0] += STATIC_FLOOR
    return weights, f_relax


def _grid(f_lo: float, f_hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relaxation frequencies (three per decade, from a decade below f_lo to a decade above
    f_hi), 200 fit frequencies over [f_lo, f_hi] and the arms' columns there."""
    n_dec = np.log10(f_hi / f_lo) + 2.0
    f_relax = np.logspace(np.log10(f_lo) - 1.0, np.log10(f_hi) + 1.0, int(round(3 * n_dec)) + 1)
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), 200)
    return f_relax, f, _arms(f, f_relax)


@lru_cache(maxsize=64)
def _datasheet_fit(ratio: float, eta: float, f_test: float, f_hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm weights (relative to the static spring, 1) and relaxation frequencies of
    :func:`datasheet_stiffness`: non-negative least squares to ``ratio (1 + i eta)`` over
    [f_test, f_hi], with the real part at f_test weighted 100 times, then scaled so that it
    is ``ratio`` exactly."""
    from scipy.optimize import nnls

    f_relax, f, cols = _grid(f_test, f_hi)
    at_test = _arms(np.array([f_test]), f_relax)[0, 1:].real
    a = np.concatenate([cols.real[:, 1:], cols.imag[:, 1:] / eta, 100.0 * at_test[None]])
    b = np.concatenate([np.full(f.size, ratio - 1.0), np.full(f.size, ratio), [100.0 * (ratio - 1.0)]])
    w, _ = nnls(a, b)
    return w * (ratio - 1.0) / (at_test @ w), f_relax


def _arms(f: np.ndarray, f_relax: np.ndarray) -> np.ndarray:
    """Columns: static spring (1) and Maxwell arms i(f/fl)/(1 + i f/fl)."""
    x = 1j * f[:, None] / f_relax[None, :]
    return np.concatenate([np.ones((f.size, 1), complex), x / (1.0 + x)], axis=1)


def modulus_factor(
    eta: float,
    freqs_hz,
    damping: Damping,
    f_ref_hz: float,
    band_hz: tuple[float, float],
    static: str = "band",
) -> np.ndarray:
    """Complex stiffness factor ``psi(f)`` for loss factor ``eta``.

    ``f_ref_hz`` is used by the viscous model, ``band_hz`` and ``static`` (STATICS: is the
    nominal stiffness the static one, ``psi(0) = 1``, or the band's) by the causal fit; the
    hysteretic and viscous factors have ``Re psi = 1`` at every frequency.
    Frequencies must be >= 0; ``psi(0)`` is real (static stiffness) for causal models.
    """
    f = np.abs(np.asarray(freqs_hz, dtype=float))
    if eta == 0.0:
        return np.ones_like(f, dtype=complex)
    if damping.model == "hysteretic":
        return np.full(f.shape, 1.0 + 1j * eta)
    if damping.model == "viscous":
        return 1.0 + 1j * eta * f / f_ref_hz
    weights, f_relax = _maxwell_fit(float(eta), float(band_hz[0]), float(band_hz[1]), static)
    return (_arms(f.ravel(), f_relax) @ weights).reshape(f.shape)


def datasheet_stiffness(
    static_npm: float,
    dynamic_npm: float,
    test_hz: float,
    eta: float,
    freqs_hz,
    damping: Damping,
    f_ref_hz: float,
    band_hi_hz: float,
) -> np.ndarray:
    """Complex stiffness [N/m] of an element given as a datasheet gives it: ``static_npm`` at
    DC, ``dynamic_npm`` (> static_npm) at ``test_hz``, loss factor ``eta``.

    Causal model: the static spring ``static_npm`` in parallel with Maxwell arms fitted to
    ``dynamic_npm (1 + i eta)`` over [test_hz, band_hi_hz], exact in its real part at test_hz
    (:func:`_datasheet_fit`); passive and causal as every Maxwell body. By Kramers-Kronig a
    loss factor held over the band makes the pad stiffen above test_hz (docs/physics.md
    §3.5 gives by how much). Hysteretic and viscous models (not causal, or with a loss growing
    with f) keep ``dynamic_npm`` at every frequency."""
    f = np.abs(np.asarray(freqs_hz, dtype=float))
    if damping.model != "causal" or eta == 0.0:
        return dynamic_npm * modulus_factor(eta, f, damping, f_ref_hz, (test_hz, band_hi_hz))
    w, f_relax = _datasheet_fit(dynamic_npm / static_npm, float(eta), float(test_hz), float(band_hi_hz))
    psi = 1.0 + _arms(f.ravel(), f_relax)[:, 1:] @ w
    return static_npm * psi.reshape(f.shape)


def arms(
    stiffness_npm: float,
    eta: float,
    damping: Damping,
    f_ref_hz: float,
    band_hz: tuple[float, float],
    static: str = "band",
    static_npm: float | None = None,
    test_hz: float | None = None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """The element of :func:`modulus_factor` (or, with ``static_npm`` and ``test_hz``, of
    :func:`datasheet_stiffness`) as a time-domain body: its static spring [N/m], and the
    stiffnesses [N/m] and relaxation frequencies [Hz] of its Maxwell arms, so that
    ``K(f) = k0 + sum k_i (i f/f_i) / (1 + i f/f_i)``. The viscous model is one arm of
    infinite relaxation frequency (a dashpot ``c = eta K / (2 pi f_ref)``: the arm's
    stiffness is ``c 2 pi f_i``, with ``f_i`` = VISCOUS_RELAX_HZ). The hysteretic model has no
    time-domain form (it is not causal): ValueError."""
    if eta == 0.0:
        return float(static_npm or stiffness_npm), np.zeros(0), np.zeros(0)
    if damping.model == "hysteretic":
        raise ValueError(
            "damping model = 'hysteretic': support faults need a time-domain support, so a causal "
            "or viscous damping model"
        )
    if damping.model == "viscous":
        c = eta * stiffness_npm / (2.0 * np.pi * f_ref_hz)
        return (
            float(stiffness_npm),
            np.array([c * 2.0 * np.pi * VISCOUS_RELAX_HZ]),
            np.array([VISCOUS_RELAX_HZ]),
        )
    if static_npm is not None:
        w, f_relax = _datasheet_fit(stiffness_npm / static_npm, float(eta), float(test_hz), float(band_hz[1]))
        return float(static_npm), static_npm * w, f_relax
    weights, f_relax = _maxwell_fit(float(eta), float(band_hz[0]), float(band_hz[1]), static)
    return float(stiffness_npm * weights[0]), stiffness_npm * weights[1:], f_relax


def deviation(
    eta: float,
    damping: Damping,
    f_ref_hz: float,
    band_hz: tuple[float, float],
    f_lo: float = 50.0,
    f_hi: float = 5000.0,
    static: str = "band",
) -> dict:
    """How far ``psi`` departs from the constant loss factor ``1 + i eta`` over [f_lo, f_hi].

    Returns the ranges of ``Re psi`` and of ``Im psi / Re psi / eta``.
    """
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), 400)
    psi = modulus_factor(eta, f, damping, f_ref_hz, band_hz, static)
    ratio = psi.imag / psi.real / eta
    return {
        "real_min": float(psi.real.min()),
        "real_max": float(psi.real.max()),
        "loss_ratio_min": float(ratio.min()),
        "loss_ratio_max": float(ratio.max()),
    }
