"""Track decay rate: the EN 15461 procedure applied to the model's own transfer receptances.

EN 15461:2008+A1:2010 measures the attenuation of vertical rail vibration with distance from
an excitation at a midspan: transfer accelerances (or mobilities) ``Y(x_n)`` from the
excitation point to 29 positions out to 66 sleeper spacings, band-averaged in 1/3 octaves,
give (Annex A, eq. A.3)

    Delta = 4.343 / sum_n (|Y(x_n)|^2 / |Y(x_0)|^2) dx_n      [dB/m],

with ``dx_n`` the length of rail each position stands for (half the distance to each
neighbour; the first position only reaches forward, the last one a whole step back). For a
single wave ``exp(-beta |x|)`` the sum tends to ``1/(2 beta)``, so ``Delta = 8.686 beta``
(beta in Np/m) -- the decay rate of the wave's amplitude in dB/m.

Here the "measurement" is made on the model: ``|Y|^2`` is averaged over each band on a fine
frequency grid (band-RMS of ``|Y|``) and the positions are those of the standard, in units of
the model's sleeper spacing. Three beam calculations supply the transfer receptances:

``discrete``
    the infinite periodically supported Timoshenko rail in closed form
    (:func:`rollnoise_core.track.periodic_track`), all bays at once from its Floquet
    recurrence (``PeriodicTrack.bay_coefficients``);
``continuous``
    the smeared-support closed form (:func:`rollnoise_core.track.beam_waves`);
``fe``
    an *independent* finite-element calculation, :func:`fe_transfer_receptances`: linear
    Timoshenko elements (one-point shear integration, consistent mass) on point supports of
    the same dynamic stiffness, on a finite rail long enough that waves reflected at its
    free ends are negligible at the measurement points. It shares only the material data
    (:func:`~rollnoise_core.track.rail_moduli`, :func:`~rollnoise_core.track.support_stiffness`)
    with the closed forms, none of their algebra.

The decay rate gives the *effective radiating length* of the rail excited at one point,
``L_eff = 8.686 / Delta`` [m]: the two-sided integral of ``|v(x)|^2 / |v(0)|^2`` along the rail
(used by :mod:`rollnoise_core.soundpower`). :func:`effective_length_m` also evaluates that
integral directly on the model, at a midspan or averaged over the positions of a contact
within a bay.

The default lower limits of the vertical decay rate of an ISO 3095 reference track (ISO
3095:2013, Figure 3, the values printed beside the curve) are :data:`ISO3095_VERTICAL_LIMIT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import spectra, track, validate

DB_PER_NEPER = 20.0 / np.log(10.0)  # 8.686 dB per neper (amplitude)
EN15461_CONSTANT = 10.0 / np.log(10.0)  # 4.343: Delta = 4.343 / sum, the standard's constant

# EN 15461 measurement positions: distance from the excitation (a midspan) in sleeper
# spacings -- quarter-bay steps out to 2.5 spacings, half-bay steps to 4, then midspans.
EN15461_POSITIONS_BAYS = (
    0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0,
    10.0, 12.0, 16.0, 20.0, 24.0, 30.0, 36.0, 42.0, 48.0, 54.0, 66.0,
)  # fmt: skip

# ISO 3095:2013 Figure 3: lower limit of the vertical track decay rate [dB/m] by nominal
# 1/3-octave band [Hz] (the reference track must lie at or above it).
ISO3095_VERTICAL_LIMIT = {
    250.0: 2.00, 315.0: 2.00, 400.0: 6.00, 500.0: 6.00, 630.0: 6.00, 800.0: 2.19, 1000.0: 0.80,
    1250.0: 0.80, 1600.0: 0.80, 2000.0: 0.80, 2500.0: 0.80, 3150.0: 0.80, 4000.0: 0.80, 5000.0: 0.80,
}  # fmt: skip

SUPPORTS = ("discrete", "continuous", "fe")
QUANTITIES = ("mobility", "accelerance", "receptance")
LENGTH_METHODS = ("en15461", "midspan", "bay-average")
MIN_CENTRE_HZ, MAX_CENTRE_HZ = 20.0, 10000.0


def en15461_positions_m(spacing_m: float) -> np.ndarray:
    """EN 15461 measurement positions [m]: distances from the excitation point."""
    d = validate.in_range("spacing_m", spacing_m, 0.1, 2.0, "m")
    return np.asarray(EN15461_POSITIONS_BAYS) * d


def en15461_weights(x_m) -> np.ndarray:
    """Lengths ``dx_n`` [m] that the positions ``x_n`` (ascending, ``x_0 = 0``) stand for in
    the EN 15461 sum: ``(x_1 - x_0)/2`` for the first, ``(x_{n+1} - x_{n-1})/2`` inside,
    ``x_N - x_{N-1}`` for the last."""
    x = np.asarray(x_m, dtype=float)
    if x.ndim != 1 or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ValueError("x_m: must be an ascending 1-D array of at least two positions in m")
    w = np.empty_like(x)
    w[0] = 0.5 * (x[1] - x[0])
    w[1:-1] = 0.5 * (x[2:] - x[:-2])
    w[-1] = x[-1] - x[-2]
    return w


def en15461_decay(band_ms: np.ndarray, x_m) -> np.ndarray:
    """EN 15461 eq. A.3 from band mean squares ``band_ms[n, band]`` of the transfer function at
    positions ``x_m[n]`` (``x_0`` the excitation point): ``4.343 / sum_n (ms_n/ms_0) dx_n``
    [dB/m]."""
    ms = np.asarray(band_ms, dtype=float)
    w = en15461_weights(x_m)
    if ms.ndim != 2 or ms.shape[0] != w.size:
        raise ValueError("band_ms: must have shape (number of positions, number of bands)")
    return EN15461_CONSTANT / np.sum(ms / ms[0] * w[:, None], axis=0)


# ----------------------------------------------------------------------------------------
# Transfer receptances along the rail


def _periodic_along(pt: track.PeriodicTrack, xi: float, x: np.ndarray) -> np.ndarray:
    """Receptances of the infinite periodic track at ``x >= 0`` for a force at ``0 <= xi <= d``:
    free-rail Green's function plus the support-reaction waves of every bay, the bay amplitudes
    from one Floquet recurrence (``bay_coefficients``). Shape (nx, nf)."""
    d = pt.spacing
    m = np.floor(x / d).astype(int)
    left, right = pt.bay_coefficients(xi, int(m.max()) + 1)
    k = pt.waves.k
    eta = (x - m * d)[:, None]
    out = pt.waves.green(x - xi)
    for j in range(2):
        out = out + left[m, j] * np.exp(-1j * k[j] * eta) + right[m, j] * np.exp(-1j * k[j] * (d - eta))
    return out


def transfer_receptances(
    track_: track.Track, freqs_hz, x_force_m: float, x_response_m, support: str = "discrete", **fe_options
) -> np.ndarray:
    """Rail receptances [m/N] at every ``x_response_m`` for a force at ``x_force_m``,
    shape ``(n_positions, n_freqs)``. Supports at ``n * spacing_m``.

    support: ``discrete`` (closed form, vectorised over positions), ``continuous`` (smeared
    supports) or ``fe`` (:func:`fe_transfer_receptances`, the independent reference; forwards
    ``fe_options``)."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    xf = validate.finite("x_force_m", x_force_m, "m")
    xr = np.atleast_1d(np.asarray(x_response_m, dtype=float))
    if xr.ndim != 1 or xr.size == 0 or not np.all(np.isfinite(xr)):
        raise ValueError("x_response_m: must be a non-empty 1-D array of finite positions in m")
    validate.choice("support", support, SUPPORTS)
    if support == "continuous":
        return track.beam_waves(track_, f, track.foundation_stiffness(track_, f)).green(xr - xf)
    if support == "fe":
        return fe_transfer_receptances(track_, f, xf, xr, **fe_options)
    d = track_.spacing_m
    shift = np.floor(xf / d) * d
    xi, x = xf - shift, xr - shift
    pt = track.periodic_track(track_, f)
    out = np.empty((x.size, f.size), complex)
    right = x >= 0.0
    if right.any():
        out[right] = _periodic_along(pt, xi, x[right])
    if (~right).any():  # mirror about the bay centre: G(x, xi) = G(d - x, d - xi)
        out[~right] = _periodic_along(pt, d - xi, d - x[~right])
    return out


def fe_transfer_receptances(
    track_: track.Track,
    freqs_hz,
    x_force_m: float,
    x_response_m,
    elements_per_bay: int = 64,
    bays_each_side: int = 200,
    removed_m=(),
    seat_tracks=(),
) -> np.ndarray:
    """Reference receptances [m/N] from a finite-element Timoshenko rail on discrete supports.

    The rail spans ``bays_each_side`` bays either side of the force bay, with free ends;
    ``elements_per_bay`` linear Timoshenko elements per bay (deflection and rotation linear,
    shear strain integrated at the element centre, consistent mass and rotary inertia), point
    supports of stiffness :func:`~rollnoise_core.track.support_stiffness` at every bay end. The
    banded system is solved once per frequency. The supports at the positions ``removed_m``
    [m] are left out (missing fastenings); ``seat_tracks``, pairs ``(x_m, track)``, give the
    seat at x_m the support stiffness of its own track (varied supports). The elements
    converge as ``h^2``: with the default 64 elements per bay (8.5 mm at d = 0.545 m) the
    EN 15461 decay rates of the paper tracks, 100 Hz - 5 kHz, are within 0.005 dB/m (soft
    pads) and 0.026 dB/m (stiff pads) of the closed form; halving the elements changes them
    by less than 0.01 dB/m.

    Force and response positions must lie on nodes (multiples of
    ``spacing_m / elements_per_bay``) within ``bays_each_side`` bays of the force bay.
    Shape ``(n_positions, n_freqs)``."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    ne = validate.integer("elements_per_bay", elements_per_bay, 2, 1024)
    nb = validate.integer("bays_each_side", bays_each_side, 5, 5000)
    return _fe_solve(track_, f, x_force_m, x_response_m, ne, nb, removed_m, seat_tracks)


def _fe_solve(track_, f, x_force_m, x_response_m, ne, nb, removed_m=(), seat_tracks=()) -> np.ndarray:
    from scipy.linalg import solve_banded

    d = track_.spacing_m
    h = d / ne
    bay0 = np.floor(x_force_m / d)
    x0 = (bay0 - nb) * d  # first node
    n_nodes = (2 * nb + 1) * ne + 1

    def node(x, name):
        q = (np.asarray(x, dtype=float) - x0) / h
        i = np.rint(q).astype(int)
        if np.any(np.abs(q - i) > 1e-6) or np.any(i < 0) or np.any(i >= n_nodes):
            raise ValueError(
                f"{name}: FE positions must be multiples of {h:g} m within {nb} bays of the force bay"
            )
        return i

    i_force = int(node(x_force_m, "x_force_m"))
    i_resp = node(np.atleast_1d(x_response_m), "x_response_m")
    r = track_.rail
    e_mod, g_mod = track.rail_moduli(track_, f)
    ei = e_mod * r.inertia_m4
    kga = r.shear_coefficient * g_mod * r.area_m2
    ks = track.support_stiffness(track_, f)
    w2 = (2.0 * np.pi * f) ** 2
    rho_a, rho_i = r.density_kgm3 * r.area_m2, r.density_kgm3 * r.inertia_m4
    # element matrices, dofs (w1, theta1, w2, theta2); shear strain w' - theta at the centre
    bend = np.zeros((4, 4))
    bend[np.ix_([1, 3], [1, 3])] = np.array([[1.0, -1.0], [-1.0, 1.0]]) / h
    b_s = np.array([-1.0 / h, -0.5, 1.0 / h, -0.5])
    shear = h * np.outer(b_s, b_s)
    mass = np.zeros((4, 4))
    mass[np.ix_([0, 2], [0, 2])] = rho_a * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    mass[np.ix_([1, 3], [1, 3])] = rho_i * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    n_dof = 2 * n_nodes

    def banded(el):  # assemble a 4x4 element matrix over all elements into LAPACK band storage
        ab = np.zeros((7, n_dof))
        cols = 2 * np.arange(n_nodes - 1)
        for a in range(4):
            for b in range(4):
                ab[3 + a - b, cols + b] += el[a, b]
        return ab

    ab_bend, ab_shear, ab_mass = banded(bend), banded(shear), banded(mass)
    seats = np.arange(0, n_nodes, ne)
    removed = node(np.asarray(removed_m, float), "removed_m") if len(removed_m) else np.zeros(0, int)
    supports = 2 * seats[~np.isin(seats, removed)]
    ks_seats = np.broadcast_to(ks, (supports.size, f.size)).copy()
    for x, tr in seat_tracks:
        (at,) = np.nonzero(supports == 2 * int(node(x, "seat_tracks x_m")))
        ks_seats[at] = track.support_stiffness(tr, f)
    rhs = np.zeros(n_dof, complex)
    rhs[2 * i_force] = 1.0
    out = np.empty((i_resp.size, f.size), complex)
    for q in range(f.size):
        ab = ei[q] * ab_bend + kga[q] * ab_shear - w2[q] * ab_mass
        ab[3, supports] += ks_seats[:, q]
        u = solve_banded((3, 3), ab, rhs, check_finite=False)
        out[:, q] = u[2 * i_resp]
    return out


# ----------------------------------------------------------------------------------------
# Band averages and the decay rate


def _check_centres(centres_hz) -> np.ndarray:
    c = validate.frequencies("centres_hz", centres_hz)
    bad = (c < MIN_CENTRE_HZ) | (c > MAX_CENTRE_HZ)
    if bad.any():
        raise ValueError(
            f"centres_hz = {c[bad][0]:g}: band centres must be in [{MIN_CENTRE_HZ:g}, {MAX_CENTRE_HZ:g}] Hz"
        )
    return c


def band_grid(centres_hz, points_per_band: int) -> np.ndarray:
    """Log-spaced frequencies [Hz] covering the bands, ``points_per_band`` per band."""
    lo, hi = spectra.band_edges(centres_hz)
    n = validate.integer("points_per_band", points_per_band, 4, 10000)
    return np.geomspace(lo[0], hi[-1], n * np.size(centres_hz) + 1)


def band_mean_square(freqs_hz, values, centres_hz) -> np.ndarray:
    """Band average of ``|values|^2`` over each 1/3-octave band (values sampled at ``freqs_hz``
    along the last axis); the square of the band-RMS of ``|values|``. The integration is that
    of :func:`rollnoise_core.spectra.band_power`, row by row."""
    f = np.asarray(freqs_hz, dtype=float)
    v2 = np.abs(np.asarray(values)) ** 2
    lo, hi = spectra.band_edges(centres_hz)
    return spectra.band_power(f, v2, centres_hz) / (hi - lo)


def _weight(freqs_hz, quantity):
    validate.choice("quantity", quantity, QUANTITIES)
    order = {"receptance": 0, "mobility": 1, "accelerance": 2}[quantity]
    return (2.0 * np.pi * np.asarray(freqs_hz)) ** order


@dataclass(frozen=True)
class DecayRate:
    """Track decay rate per 1/3-octave band.

    centres_hz: band centres [Hz]; decay_db_per_m: Delta [dB/m]; support: which beam
    calculation; positions_m: the measurement positions [m] from the excitation point;
    band_ms_ratio: ``|Y(x_n)|^2 / |Y(x_0)|^2`` per position and band [-]."""

    centres_hz: np.ndarray
    decay_db_per_m: np.ndarray
    support: str
    positions_m: np.ndarray
    band_ms_ratio: np.ndarray

    @property
    def effective_length_m(self) -> np.ndarray:
        """``L_eff = 8.686 / Delta`` [m]: two-sided integral of ``|v(x)/v(0)|^2``."""
        return DB_PER_NEPER / self.decay_db_per_m

    @property
    def minimum_measurable_db_per_m(self) -> float:
        """``4.343 / x_max`` [dB/m], the smallest decay rate the positions can resolve (EN
        15461 takes results below twice this value as unreliable)."""
        return EN15461_CONSTANT / float(self.positions_m[-1])


def decay_rate_en15461(
    track_: track.Track,
    centres_hz,
    support: str = "discrete",
    quantity: str = "mobility",
    points_per_band: int = 24,
    **fe_options,
) -> DecayRate:
    """Decay rate [dB/m] of the model's track by the EN 15461 procedure.

    Excitation at a midspan (``spacing_m / 2``), responses at the 29 positions of
    :data:`EN15461_POSITIONS_BAYS` on one side, ``|Y|^2`` averaged over each band on
    ``points_per_band`` log-spaced frequencies, then eq. A.3 (:func:`en15461_decay`).

    Parameters
    ----------
    track_ : Track
        The track model.
    centres_hz : array_like
        1/3-octave band centres [Hz], within [20, 10000] Hz.
    support : {'discrete', 'continuous', 'fe'}
        Beam calculation supplying ``Y`` (module docstring).
    quantity : {'mobility', 'accelerance', 'receptance'}
        Which transfer function is band-averaged (they differ only in the weighting
        ``w^0, w^1, w^2`` inside a band).
    points_per_band : int
        Frequencies per band for the band averages.
    **fe_options
        Passed to :func:`fe_transfer_receptances` for ``support='fe'``.
    """
    c = _check_centres(centres_hz)
    validate.choice("support", support, SUPPORTS)
    f = band_grid(c, points_per_band)
    d = track_.spacing_m
    x = en15461_positions_m(d)
    y = transfer_receptances(track_, f, d / 2, d / 2 + x, support, **fe_options) * _weight(f, quantity)
    ms = band_mean_square(f, y, c)
    return DecayRate(
        centres_hz=c,
        decay_db_per_m=en15461_decay(ms, x),
        support=support,
        positions_m=x,
        band_ms_ratio=ms / ms[0],
    )


def iso3095_vertical_limit(centres_hz) -> np.ndarray:
    """ISO 3095:2013 lower limit of the vertical decay rate [dB/m] at the given band centres
    (by nominal centre); NaN outside 250-5000 Hz."""
    nom = spectra.nominal(validate.frequencies("centres_hz", centres_hz))
    return np.array([ISO3095_VERTICAL_LIMIT.get(float(n), np.nan) for n in nom])


def effective_length_m(
    track_: track.Track,
    centres_hz,
    method: str = "en15461",
    support: str = "discrete",
    points_per_band: int = 16,
    contact_positions: int = 8,
    bays: int = 200,
    points_per_bay: int = 24,
) -> np.ndarray:
    """Effective radiating length [m] of the rail per band: ``int |Y(x)|^2 dx / |Y(x_c)|^2``
    over the whole (two-sided) rail, band-averaged.

    method:
      ``en15461``: ``8.686 / Delta`` from :func:`decay_rate_en15461`;
      ``midspan``: the integral evaluated directly (trapezoid, ``points_per_bay`` per bay out
      to ``bays`` bays on each side) for a force at a midspan;
      ``bay-average``: numerator and denominator averaged over ``contact_positions`` force
      positions spread over a bay -- the length that turns the mean-square velocity *at a
      contact that travels over the bays* into the spatial integral of the rail's vibration.

    With ``support='continuous'`` all methods reduce to one (the smeared track has no bays)."""
    c = _check_centres(centres_hz)
    validate.choice("method", method, LENGTH_METHODS)
    validate.choice("support", support, ("discrete", "continuous"))
    if method == "en15461":
        return decay_rate_en15461(track_, c, support, points_per_band=points_per_band).effective_length_m
    d = track_.spacing_m
    n_bays = validate.integer("bays", bays, 5, 2000)
    n_pts = validate.integer("points_per_bay", points_per_bay, 4, 1000)
    f = band_grid(c, points_per_band)
    w = _weight(f, "mobility")
    if method == "midspan" or support == "continuous":
        xcs = np.array([d / 2])
    else:
        n_c = validate.integer("contact_positions", contact_positions, 1, 256)
        xcs = (np.arange(n_c) + 0.5) / n_c * d
    num = np.zeros(c.size)
    den = np.zeros(c.size)
    for xc in xcs:
        x = xc + np.linspace(-n_bays * d, n_bays * d, 2 * n_bays * n_pts + 1)
        y = transfer_receptances(track_, f, xc, x, support) * w
        y0 = transfer_receptances(track_, f, xc, np.array([xc]), support)[0] * w
        ms = band_mean_square(f, y, c)
        num += np.trapezoid(ms, x, axis=0)
        den += band_mean_square(f, y0, c)
    return num / den
