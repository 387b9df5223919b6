"""Sound power of the rail, the wheel and the sleepers from band velocity spectra at the contact.

The inputs are 1/3-octave band mean squares of the vertical velocity of the rail and of the
wheel at the contact (:class:`VelocityBands`), so the same calculation serves the
frequency-domain prediction (:func:`fd_velocity_bands`) and spectra measured on the
time-domain model (:func:`velocity_bands_from_psd`). Per wheel, on one rail, in band ``b``
(``rho c`` of air, efficiencies band-averaged over linear frequency):

* **rail** (TWINS-type; Thompson, *Railway Noise and Vibration*, Elsevier 2009):
  ``W_r = rho c sigma_r P kappa <v_r^2> L_eff``. The rail vibration decays away from the
  contact in both directions; ``L_eff`` is the two-sided integral of ``|v(x)/v(0)|^2`` along
  the rail, ``8.686 / Delta`` for a decay rate ``Delta`` [dB/m] (:mod:`rollnoise_core.decay`:
  EN 15461 on the model's own track by default, or the direct integral on the model).
* **wheel**: ``W_w = rho c sum_c sigma_c S kappa (1/2) <v_c^2>`` over the wheel's radial
  families ``c`` (rigid-body motion, ``n = 1``; each mode with its ``n`` nodal diameters;
  :class:`rollnoise_core.radiation.WheelRadiation`). Families of different circumferential
  order radiate independently (their fields are orthogonal around the axis), so their
  powers add. The contact-point mean square of family ``c`` is
  ``<v_c^2> = s_c <v_w^2>`` with ``s_c = int G_F |w alpha_c|^2 df / int G_F |w alpha_w|^2 df``
  over the band: exact for the FD prediction, and for time-domain spectra computed from the
  model's own receptances with the extended-FD force spectrum as weight [estimate].
* **sleepers**: ``W_s = rho c sigma_s S_s sum_n <v_s(x_n)^2>``, the sleeper velocity
  ``v_s = T_s v_r`` at every support, ``T_s = K_p / (K_p + K_b - M_s w^2)`` (rail pad, ballast
  and half-sleeper mass of the track model), and ``sum_n |v_r(x_n)|^2 / |v_r(x_c)|^2`` from the
  model's transfer receptances at the supports (discrete track) or ``L_eff / d`` (continuous).
  Half a sleeper per rail seat radiates (:class:`rollnoise_core.radiation.SleeperRadiation`).

One rail is simulated; the second rail and its wheel are taken to radiate the same power,
incoherently (independent roughness) -- :mod:`rollnoise_core.passby` places both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import decay, freqdomain, spectra, track, validate, wheel
from ._moved import moved
from .radiation import Radiators
from .scenario import Scenario

#: moved in 0.2 (the old path warns for one release): the TD run composes a Simulator
__getattr__ = moved(__name__, {"td_velocity_bands": "runs"})

TWO_PI = 2.0 * np.pi
W_REF = 1e-12  # reference sound power [W]
LEFF_METHODS = ("en15461", "midspan", "bay-average")
MIN_CENTRE_HZ, MAX_CENTRE_HZ = 50.0, 10000.0


def check_band_range(f_lo: float, f_hi: float, names=("f_lo", "f_hi")) -> np.ndarray:
    """Exact centres of the bands with nominal centres in [f_lo, f_hi]; the range must lie
    within the supported 50 Hz - 10 kHz (nominal) and contain at least one band."""
    lo = validate.in_range(names[0], f_lo, MIN_CENTRE_HZ, MAX_CENTRE_HZ, "Hz")
    hi = validate.in_range(names[1], f_hi, MIN_CENTRE_HZ, MAX_CENTRE_HZ, "Hz")
    if hi < lo:
        raise ValueError(f"{names[1]} = {hi:g}: must be >= {names[0]} = {lo:g} Hz")
    c = spectra.third_octave_centres(lo, hi)
    if c.size == 0:
        raise ValueError(f"{names[0]}, {names[1]} = {lo:g}, {hi:g}: contain no 1/3-octave band centre")
    return c


@dataclass(frozen=True)
class WheelFamily:
    """One radiating family of the wheel: name, nodal diameters (1 = rigid-body motion)."""

    name: str
    nodal_diameters: int


def wheel_families(whl: wheel.Wheel, freqs_hz, rigid_mass: bool, speed_mps: float):
    """The wheel's radial families and their contact-point receptances [m/N] (the rotating
    wheel's modes split as in :func:`rollnoise_core.wheel.receptance`)."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    w = TWO_PI * f
    omega = wheel.rotation_rate(whl, speed_mps)
    fams, alphas = [], []
    if rigid_mass:
        fams.append(WheelFamily("rigid body", 1))
        alphas.append(-1.0 / (whl.mass_kg * w * w) + 0j)
    for mode in whl.modes:
        single = wheel.Wheel(radius_m=whl.radius_m, mass_kg=whl.mass_kg, modes=(mode,))
        a = wheel.receptance(single, f, rigid_mass=False, speed_mps=speed_mps if omega else 0.0)
        fams.append(
            WheelFamily(f"mode {mode.frequency_hz:g} Hz (n = {mode.nodal_diameters})", mode.nodal_diameters)
        )
        alphas.append(a)
    return fams, np.array(alphas)


@dataclass(frozen=True)
class VelocityBands:
    """Band mean squares of the vertical velocity at the contact, per wheel on one rail.

    centres_hz: exact 1/3-octave centres [Hz]; rail_ms2, wheel_ms2: band mean squares
    [(m/s)^2]; wheel_share: ``s_c`` per family and band (``<v_c^2> / <v_w^2>``, shape
    (n_families, n_bands)); families: the :class:`WheelFamily` of each row; source: a label
    ("FD", "TD", ...)."""

    centres_hz: np.ndarray
    rail_ms2: np.ndarray
    wheel_ms2: np.ndarray
    wheel_share: np.ndarray
    families: tuple[WheelFamily, ...]
    source: str = ""

    def __post_init__(self):
        c = validate.frequencies("centres_hz", self.centres_hz)
        for name in ("rail_ms2", "wheel_ms2"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != c.shape or np.any(~np.isfinite(v)) or np.any(v < 0):
                raise ValueError(
                    f"{name}: must be {c.size} finite mean squares >= 0 in (m/s)^2, one per band"
                )
        s = np.asarray(self.wheel_share, dtype=float)
        if s.shape != (len(self.families), c.size) or np.any(~np.isfinite(s)) or np.any(s < 0):
            raise ValueError("wheel_share: must be finite, >= 0, shape (number of families, number of bands)")

    def levels_db(self) -> dict[str, np.ndarray]:
        """Band velocity levels [dB re 1e-9 m/s]."""
        ref = spectra.REFERENCES["velocity"][0]
        return {"rail": spectra.level_db(self.rail_ms2, ref), "wheel": spectra.level_db(self.wheel_ms2, ref)}


def _band_integrals(freqs, values, centres):
    """Band integrals (not means) of rows of ``values`` sampled at ``freqs``."""
    v = np.atleast_2d(values)
    return np.array([spectra.band_power(freqs, row, centres) for row in v])


def fd_velocity_bands(
    scenario: Scenario,
    centres_hz,
    extended: bool = False,
    rigid_mass: bool = False,
    x_response_m: float | None = None,
    points_per_band: int = 200,
) -> VelocityBands:
    """Band velocity spectra of the frequency-domain prediction (:func:`freqdomain.predict`
    with the same options), with the exact wheel family shares."""
    c = validate.frequencies("centres_hz", centres_hz)
    f = freqdomain.band_grid(c, points_per_band)
    res = freqdomain.predict(scenario, f, extended=extended, x_response_m=x_response_m, rigid_mass=rigid_mass)
    speed = scenario.speed_mps if (extended and scenario.rotation) else 0.0
    fams, alphas = wheel_families(scenario.wheel, f, rigid_mass, speed)
    gf_w2 = res.psd("force") * (TWO_PI * f) ** 2
    comp = _band_integrals(f, np.abs(alphas) ** 2 * gf_w2, c)
    wheel_ms = spectra.band_power(f, res.psd("wheel_velocity"), c)
    share = comp / np.where(wheel_ms > 0, wheel_ms, 1.0)
    return VelocityBands(
        centres_hz=c,
        rail_ms2=spectra.band_power(f, res.psd("rail_velocity"), c),
        wheel_ms2=wheel_ms,
        wheel_share=share,
        families=tuple(fams),
        source="FD (extended)" if extended else "FD",
    )


def model_wheel_share(scenario: Scenario, centres_hz, rigid_mass: bool = True, points_per_band: int = 200):
    """Wheel family shares ``s_c`` for spectra that do not come from the FD model (e.g. the
    time-domain wheel, which has its rigid mass and rotates): the model's receptances of each
    family weighted by the extended-FD contact-force spectrum. Returns (families, shares)."""
    c = validate.frequencies("centres_hz", centres_hz)
    f = freqdomain.band_grid(c, points_per_band)
    res = freqdomain.predict(scenario, f, extended=True, rigid_mass=rigid_mass)
    speed = scenario.speed_mps if scenario.rotation else 0.0
    fams, alphas = wheel_families(scenario.wheel, f, rigid_mass, speed)
    total = wheel.receptance(scenario.wheel, f, rigid_mass=rigid_mass, speed_mps=speed)
    gf = res.psd("force")
    comp = _band_integrals(f, np.abs(alphas) ** 2 * gf * (TWO_PI * f) ** 2, c)
    tot = spectra.band_power(f, np.abs(total) ** 2 * gf * (TWO_PI * f) ** 2, c)
    return tuple(fams), comp / np.where(tot > 0, tot, 1.0)


def velocity_bands_from_psd(
    freqs_hz,
    rail_velocity_psd,
    wheel_velocity_psd,
    centres_hz,
    scenario: Scenario,
    rigid_mass: bool = True,
    source: str = "TD",
) -> VelocityBands:
    """Band velocity spectra from one-sided velocity PSDs [(m/s)^2/Hz] at ascending
    ``freqs_hz`` (e.g. Welch spectra of the time-domain model's rail and wheel velocity at the
    contact; divide acceleration PSDs by ``(2 pi f)^2`` first). The wheel family shares come
    from :func:`model_wheel_share`."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    c = validate.frequencies("centres_hz", centres_hz)
    lo, hi = spectra.band_edges(c)
    if lo[0] < f[0] or hi[-1] > f[-1]:
        raise ValueError(f"freqs_hz: cover {f[0]:g}-{f[-1]:g} Hz; the bands need {lo[0]:g}-{hi[-1]:g} Hz")
    fams, share = model_wheel_share(scenario, c, rigid_mass)
    return VelocityBands(
        centres_hz=c,
        rail_ms2=spectra.band_power(f, np.asarray(rail_velocity_psd, dtype=float), c),
        wheel_ms2=spectra.band_power(f, np.asarray(wheel_velocity_psd, dtype=float), c),
        wheel_share=share,
        families=fams,
        source=source,
    )


def velocity_bands_from_levels(
    centres_hz, rail_velocity_db, wheel_velocity_db, scenario: Scenario, rigid_mass: bool = True, source="TD"
) -> VelocityBands:
    """Band velocity spectra from band levels [dB re 1e-9 m/s]."""
    c = validate.frequencies("centres_hz", centres_hz)
    ref = spectra.REFERENCES["velocity"][0]
    fams, share = model_wheel_share(scenario, c, rigid_mass)
    return VelocityBands(
        centres_hz=c,
        rail_ms2=ref**2 * 10.0 ** (np.asarray(rail_velocity_db, dtype=float) / 10.0),
        wheel_ms2=ref**2 * 10.0 ** (np.asarray(wheel_velocity_db, dtype=float) / 10.0),
        wheel_share=share,
        families=fams,
        source=source,
    )


# ----------------------------------------------------------------------------------------
# Sound power


def _band_mean(centres, fn, points_per_band: int = 32) -> np.ndarray:
    """Mean over linear frequency of ``fn(f)`` in each band."""
    f = decay.band_grid(centres, points_per_band)
    lo, hi = spectra.band_edges(centres)
    return spectra.band_power(f, fn(f), centres) / (hi - lo)


def sleeper_transmissibility(track_: track.Track, freqs_hz) -> np.ndarray:
    """``T_s = u_sleeper / u_rail`` at a support (track.sleeper_transmissibility), checked."""
    return track.sleeper_transmissibility(track_, validate.frequencies("freqs_hz", freqs_hz))


def support_sum(
    track_: track.Track, centres_hz, support: str = "discrete", bays: int = 200, points_per_band=16
):
    """``sum_n <|v_r(x_n)|^2> / <|v_r(x_c)|^2>`` over all supports ``x_n`` for a contact at a
    midspan ``x_c``, band-averaged (mobility weighting) [-]; for the continuous track
    ``L_eff / d``."""
    c = validate.frequencies("centres_hz", centres_hz)
    d = track_.spacing_m
    if support == "continuous":
        return decay.effective_length_m(track_, c, "en15461", "continuous") / d
    validate.choice("support", support, ("discrete",))
    f = decay.band_grid(c, points_per_band)
    n = validate.integer("bays", bays, 5, 5000)
    xs = d * np.arange(-n, n + 2, dtype=float)
    w = TWO_PI * f
    y = decay.transfer_receptances(track_, f, d / 2, xs, "discrete") * w
    y0 = decay.transfer_receptances(track_, f, d / 2, np.array([d / 2]), "discrete") * w
    return np.sum(decay.band_mean_square(f, y, c), axis=0) / decay.band_mean_square(f, y0, c)[0]


@dataclass(frozen=True)
class SoundPower:
    """Sound power per wheel on one rail, per band [W], and what it was computed from.

    rail_w, wheel_w, sleeper_w: the three sources; wheel_family_w: per family (n_families,
    n_bands); decay_db_per_m and effective_length_m: the rail's decay used; rail_factor_m,
    sleeper_factor_m2: ``W / (rho c <v_r^2>)`` of rail and sleepers; bands: the input."""

    centres_hz: np.ndarray
    rail_w: np.ndarray
    wheel_w: np.ndarray
    sleeper_w: np.ndarray
    wheel_family_w: np.ndarray
    decay_db_per_m: np.ndarray
    effective_length_m: np.ndarray
    rail_efficiency: np.ndarray
    sleeper_factor_m2: np.ndarray
    bands: VelocityBands
    options: dict = field(default_factory=dict)

    @property
    def total_w(self) -> np.ndarray:
        return self.rail_w + self.wheel_w + self.sleeper_w

    def levels_db(self) -> dict[str, np.ndarray]:
        """Sound power levels per band [dB re 1 pW]."""
        with np.errstate(divide="ignore"):
            return {
                name: 10.0 * np.log10(getattr(self, f"{name}_w") / W_REF)
                for name in ("rail", "wheel", "sleeper", "total")
            }


def sound_power(
    bands: VelocityBands,
    scenario: Scenario,
    radiators: Radiators | None = None,
    decay_support: str = "discrete",
    leff_method: str = "en15461",
) -> SoundPower:
    """Sound power of rail, wheel and sleepers per wheel on one rail (module docstring).

    Parameters
    ----------
    bands : VelocityBands
        Band mean-square velocities at the contact.
    scenario : Scenario
        Track, wheel and speed (the track's decay, the sleepers' dynamics, the wheel radius).
    radiators : Radiators, optional
        Radiation models and air properties (defaults of :mod:`rollnoise_core.radiation`).
    decay_support : {'discrete', 'continuous'}
        Which track model supplies the decay rate, the effective length and the sleeper sum.
    leff_method : {'en15461', 'midspan', 'bay-average'}
        How the effective length is obtained (:func:`rollnoise_core.decay.effective_length_m`).
    """
    rad = radiators or Radiators()
    validate.choice("decay_support", decay_support, ("discrete", "continuous"))
    validate.choice("leff_method", leff_method, LEFF_METHODS)
    c = bands.centres_hz
    tr = scenario.track
    dr = decay.decay_rate_en15461(tr, c, decay_support)
    if leff_method == "en15461":
        leff = dr.effective_length_m
    else:
        leff = decay.effective_length_m(tr, c, leff_method, decay_support)
    cs = rad.sound_speed_mps
    rail_factor = _band_mean(c, lambda f: rad.rail.power_per_length_factor(f, cs))
    rail_w = rad.rho_c * rail_factor * bands.rail_ms2 * leff
    radius = scenario.wheel.radius_m
    fam_w = np.array(
        [
            rad.rho_c
            * _band_mean(c, lambda f, n=fam.nodal_diameters: rad.wheel.power_factor(f, radius, n, cs))
            * share
            * bands.wheel_ms2
            for fam, share in zip(bands.families, bands.wheel_share, strict=True)
        ]
    ).reshape(len(bands.families), c.size)
    ts2 = _band_mean(c, lambda f: np.abs(sleeper_transmissibility(tr, f)) ** 2)
    sig_s = _band_mean(c, lambda f: rad.sleeper.efficiency(f, cs))
    sleeper_factor = sig_s * rad.sleeper.top_area_m2 * ts2 * support_sum(tr, c, decay_support)
    return SoundPower(
        centres_hz=c,
        rail_w=rail_w,
        wheel_w=fam_w.sum(axis=0),
        sleeper_w=rad.rho_c * sleeper_factor * bands.rail_ms2,
        wheel_family_w=fam_w,
        decay_db_per_m=decay.DB_PER_NEPER / leff,
        effective_length_m=leff,
        rail_efficiency=rail_factor / (rad.rail.perimeter_m * rad.rail.form_factor),
        sleeper_factor_m2=sleeper_factor,
        bands=bands,
        options={"decay_support": decay_support, "leff_method": leff_method},
    )


def rail_power_difference_db(td: SoundPower, fd: SoundPower) -> np.ndarray:
    """TD-route minus FD-route rail sound power per band [dB], ``10 lg(W_r,TD / W_r,FD)``; the
    two must share their band centres."""
    if td.centres_hz.shape != fd.centres_hz.shape or not np.allclose(td.centres_hz, fd.centres_hz):
        raise ValueError("td, fd: the two sound powers must have the same band centres")
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(td.rail_w / fd.rail_w)
