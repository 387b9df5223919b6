"""Track: a Timoshenko rail on pads, sleepers and ballast; its receptances.

Conventions (stated once for the package in ``rollnoise_core/__init__.py``): time
dependence ``exp(+i w t)``, displacements positive downward, receptance = displacement of
the rail at ``x_response`` per unit downward force at ``x_force`` [m/N]; a passive point
receptance has ``Im <= 0``.

Models
------
* Continuous support (sleepers smeared, docs/physics.md §2.3-§2.4): the Timoshenko beam on the
  two-layer foundation ``s = K_s(w)/d`` has the closed-form Green's function
  ``alpha(x) = sum_j A_j exp(-i k_j |x|)`` with two wavenumbers ``k_j`` (``Im k_j < 0``).
* Discrete supports, infinite periodic track (``support="discrete"``, docs/physics.md §2.5):
  Heckl's superposition method (Heckl 1995) -- the free-rail Green's function plus reaction forces
  ``-K_s u_n`` at every support ``x_n = n d`` -- solved *in closed form for infinitely many
  supports*. The support displacements satisfy a Toeplitz system whose z-transform is
  rational; its two zeros inside the unit circle are the Floquet multipliers ``mu_p`` of
  the periodic track, so ``u_n = sum_p c_p mu_p^(n-1)`` for ``n >= 1`` (and the mirror image
  for ``n <= 0``), and the field between supports is a finite sum of free-rail waves.
  ``-20 lg|mu_p| / d`` are the decay rates of the two Floquet waves.
* ``support="heckl"``: the same superposition with a finite number of supports, solved
  numerically (reference for tests; docs/physics.md §2.6).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import validate
from .damping import Damping, datasheet_stiffness, modulus_factor
from .damping import arms as damping_arms

TWO_PI = 2.0 * np.pi

# Band over which the causal damping model holds each loss factor (see damping.py): the
# range in which that element shapes the track response. [estimate] (docs/physics.md §2.1, §2.2)
RAIL_DAMPING_BAND_HZ = (50.0, 5000.0)
PAD_DAMPING_BAND_HZ = (100.0, 3000.0)
BALLAST_DAMPING_BAND_HZ = (30.0, 300.0)


@dataclass(frozen=True)
class Rail:
    """Timoshenko rail (vertical bending). SI units.

    young_pa, shear_pa: moduli [Pa]; density_kgm3 [kg/m^3]; area_m2 [m^2];
    inertia_m4: second moment of area for vertical bending [m^4];
    shear_coefficient: Timoshenko kappa [-]; loss_factor: eta_r [-];
    f_ref_hz: reference frequency of the viscous damping model [Hz].
    """

    young_pa: float = 210e9
    shear_pa: float = 210e9 / (2 * 1.3)
    density_kgm3: float = 7850.0
    area_m2: float = 76.70e-4
    inertia_m4: float = 3038.3e-8
    shear_coefficient: float = 0.40
    loss_factor: float = 0.02
    f_ref_hz: float = 1000.0
    name: str = "UIC60"

    def __post_init__(self):
        validate.positive("rail young_pa", self.young_pa, "Pa")
        validate.positive("rail shear_pa", self.shear_pa, "Pa")
        validate.positive("rail density_kgm3", self.density_kgm3, "kg/m^3")
        validate.positive("rail area_m2", self.area_m2, "m^2")
        validate.positive("rail inertia_m4", self.inertia_m4, "m^4")
        validate.in_range("rail shear_coefficient", self.shear_coefficient, 0.0, 1.0, lo_open=True)
        validate.in_range("rail loss_factor", self.loss_factor, 0.0, 1.0)
        validate.positive("rail f_ref_hz", self.f_ref_hz, "Hz")

    @property
    def mass_per_length(self) -> float:
        """m' = rho A [kg/m]."""
        return self.density_kgm3 * self.area_m2


def uic60() -> Rail:
    """UIC60 / 60E1 rail (docs/physics.md §2.1): E 210 GPa, G = E/2(1+0.3), rho 7850 kg/m^3,
    A 76.70 cm^2, I 3038.3 cm^4, kappa 0.40, eta_r 0.02 (rolland reference data)."""
    return Rail()


#: Vee-profile sections of EN 13674-1 (docs/physics.md §2.1): area [m^2] and second moment of
#: area for vertical bending [m^4]; the steel, kappa and eta_r as for 60E1.
RAIL_SECTIONS = {
    "60E1": (76.70e-4, 3038.3e-8),
    "54E1": (69.77e-4, 2337.9e-8),
    "49E1": (62.92e-4, 1816.0e-8),
}
RAIL_ALIASES = {"UIC60": "60E1", "UIC54": "54E1", "S49": "49E1"}


def rail_section(name: str) -> Rail:
    """The rail of section ``name`` (RAIL_SECTIONS, or an alias: UIC60, UIC54, S49)."""
    key = RAIL_ALIASES.get(name, name)
    if key not in RAIL_SECTIONS:
        allowed = ", ".join([*RAIL_SECTIONS, *RAIL_ALIASES])
        raise ValueError(f"rail section = {name!r}: must be one of {allowed}")
    area, inertia = RAIL_SECTIONS[key]
    return Rail(area_m2=area, inertia_m4=inertia, name=key)


class _Spring:
    """Shared checks of the resilient elements (stiffness [N/m], loss factor, reference
    frequency of the viscous damping model [Hz])."""

    label = "spring"
    max_loss = 2.0
    stiffness_range_npm = (1e3, 1e11)  # beyond 1e11 N/m the closed forms lose all precision

    def __post_init__(self):
        validate.in_range(f"{self.label} stiffness_npm", self.stiffness_npm, *self.stiffness_range_npm, "N/m")
        validate.in_range(f"{self.label} loss_factor", self.loss_factor, 0.0, self.max_loss)
        validate.positive(f"{self.label} f_ref_hz", self.f_ref_hz, "Hz")


@dataclass(frozen=True)
class Pad(_Spring):
    """Rail pad: stiffness per rail seat [N/m] and loss factor [-].

    Given by one stiffness (``static_stiffness_npm`` None, the paper's pads), ``stiffness_npm``
    is the stiffness in the pad's band; given as a datasheet gives it, ``static_stiffness_npm``
    is the static stiffness (the value at DC) and ``stiffness_npm`` the dynamic stiffness at
    ``test_frequency_hz`` (EN 13146-9's low-frequency test), greater than the static one, as
    a pad that damps must stiffen with frequency (damping.datasheet_stiffness)."""

    stiffness_npm: float
    loss_factor: float = 0.25
    f_ref_hz: float = 500.0
    static_stiffness_npm: float | None = None
    test_frequency_hz: float = 20.0
    label = "pad"

    def __post_init__(self):
        super().__post_init__()
        validate.in_range("pad test_frequency_hz", self.test_frequency_hz, 0.1, 1000.0, "Hz")
        if self.static_stiffness_npm is not None:
            ks = validate.in_range(
                "pad static_stiffness_npm", self.static_stiffness_npm, *self.stiffness_range_npm, "N/m"
            )
            if not ks < self.stiffness_npm or self.loss_factor <= 0.0:
                raise ValueError(
                    f"pad static_stiffness_npm = {ks:g}: must be below the dynamic stiffness "
                    f"{self.stiffness_npm:g} N/m, with loss_factor > 0 (a causal pad that damps "
                    "stiffens with frequency)"
                )

    def stiffness(self, freqs_hz, damping: Damping) -> np.ndarray:
        """Complex stiffness K_p(f) [N/m] (class docstring, docs/physics.md §3.5)."""
        if self.static_stiffness_npm is None:
            return self.stiffness_npm * modulus_factor(
                self.loss_factor, freqs_hz, damping, self.f_ref_hz, PAD_DAMPING_BAND_HZ
            )
        return datasheet_stiffness(
            self.static_stiffness_npm,
            self.stiffness_npm,
            self.test_frequency_hz,
            self.loss_factor,
            freqs_hz,
            damping,
            self.f_ref_hz,
            PAD_DAMPING_BAND_HZ[1],
        )

    def arms(self, damping: Damping) -> tuple[float, np.ndarray, np.ndarray]:
        """The pad as a time-domain body (damping.arms): static spring [N/m], arm stiffnesses
        [N/m] and relaxation frequencies [Hz]; the same K_p(f) as :meth:`stiffness`."""
        return damping_arms(
            self.stiffness_npm,
            self.loss_factor,
            damping,
            self.f_ref_hz,
            PAD_DAMPING_BAND_HZ,
            static_npm=self.static_stiffness_npm,
            test_hz=self.test_frequency_hz,
        )


@dataclass(frozen=True)
class Sleeper:
    """Sleeper: mass per rail seat (half sleeper) [kg]."""

    mass_kg: float = 162.0

    def __post_init__(self):
        validate.positive("sleeper mass_kg", self.mass_kg, "kg")


@dataclass(frozen=True)
class Ballast(_Spring):
    """Ballast: stiffness under one half sleeper [N/m] and loss factor [-]."""

    stiffness_npm: float = 50e6
    loss_factor: float = 1.0
    f_ref_hz: float = 100.0
    label = "ballast"
    max_loss = 3.0

    def stiffness(self, freqs_hz, damping: Damping) -> np.ndarray:
        """Complex stiffness K_b(f) [N/m]: ``stiffness_npm`` is the static value (psi(0) = 1)."""
        return self.stiffness_npm * modulus_factor(
            self.loss_factor, freqs_hz, damping, self.f_ref_hz, BALLAST_DAMPING_BAND_HZ, "nominal"
        )

    def arms(self, damping: Damping) -> tuple[float, np.ndarray, np.ndarray]:
        """The ballast as a time-domain body (damping.arms), as :meth:`Pad.arms`."""
        return damping_arms(
            self.stiffness_npm, self.loss_factor, damping, self.f_ref_hz, BALLAST_DAMPING_BAND_HZ, "nominal"
        )


FORMS = ("ballasted", "slab")  # track forms (Track.form)


@dataclass(frozen=True)
class Track:
    """Rail on periodic supports spaced ``spacing_m`` [m]: ``form="ballasted"`` (pad, half
    sleeper, ballast in series) or ``"slab"`` (the fastening's pad on a rigid slab: the sleeper
    and the ballast take no part)."""

    rail: Rail = field(default_factory=uic60)
    pad: Pad = field(default_factory=lambda: Pad(100e6))
    sleeper: Sleeper = field(default_factory=Sleeper)
    ballast: Ballast = field(default_factory=Ballast)
    spacing_m: float = 0.6
    damping: Damping = field(default_factory=Damping)
    form: str = "ballasted"

    def __post_init__(self):
        validate.in_range("track spacing_m", self.spacing_m, 0.1, 2.0, "m")
        validate.choice("track form", self.form, FORMS)

    def replace(self, **changes) -> Track:
        """A copy with the given fields changed (checked like a new one)."""
        return replace(self, **changes)


# ----------------------------------------------------------------------------------------
# Complex properties


def rail_moduli(track: Track, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Complex E(f), G(f) of the rail [Pa]; the nominal moduli are the static ones
    (psi(0) = 1 in every damping model: docs/physics.md §3.3)."""
    r = track.rail
    psi = modulus_factor(r.loss_factor, f, track.damping, r.f_ref_hz, RAIL_DAMPING_BAND_HZ, "nominal")
    return r.young_pa * psi, r.shear_pa * psi


def sleeper_transmissibility(track: Track, freqs_hz) -> np.ndarray:
    """``T_s = u_sleeper / u_rail = K_p / (K_p + K_b - M_s w^2)`` at a support (0 on a slab)."""
    f = np.asarray(freqs_hz, dtype=float)
    if track.form == "slab":
        return np.zeros(f.shape, complex)
    kp, kb = track.pad.stiffness(f, track.damping), track.ballast.stiffness(f, track.damping)
    return kp / (kp + kb - track.sleeper.mass_kg * (TWO_PI * f) ** 2)


def support_stiffness(track: Track, freqs_hz) -> np.ndarray:
    """Dynamic stiffness of one support seen by the rail [N/m]: ballasted,
    ``K_s = K_p (K_b - M_s w^2) / (K_p + K_b - M_s w^2)`` (docs/physics.md §2.3); on a slab
    ``K_s = K_p``."""
    f = np.asarray(freqs_hz, dtype=float)
    kp = track.pad.stiffness(f, track.damping)
    if track.form == "slab":
        return kp
    return kp * (1.0 - sleeper_transmissibility(track, f))


# ----------------------------------------------------------------------------------------
# Timoshenko beam on an elastic foundation


@dataclass(frozen=True)
class BeamWaves:
    """Green's function ``g(x) = sum_j amp[j] exp(-i k[j] |x|)`` per frequency.
    ``k`` and ``amp`` have shape (2, nf); ``Im k < 0``."""

    k: np.ndarray
    amp: np.ndarray

    def green(self, x) -> np.ndarray:
        """g at distance(s) x [m]; x broadcast against the frequency axis as (..., nf)."""
        ax = np.abs(np.asarray(x, dtype=float))[..., None]
        return self.amp[0] * np.exp(-1j * self.k[0] * ax) + self.amp[1] * np.exp(-1j * self.k[1] * ax)


def beam_waves(track: Track, f: np.ndarray, foundation_npm2) -> BeamWaves:
    """Wavenumbers and amplitudes of the Timoshenko beam on foundation ``s`` [N/m^2]
    (docs/physics.md §2.4): roots k^2 of ``a4 k^4 + a2 k^2 + a0 = 0``."""
    r = track.rail
    w2 = (TWO_PI * f) ** 2
    e_mod, g_mod = rail_moduli(track, f)
    ei = e_mod * r.inertia_m4
    kga = r.shear_coefficient * g_mod * r.area_m2
    rho_i = r.density_kgm3 * r.inertia_m4
    m = r.mass_per_length
    sm = foundation_npm2 - m * w2
    a4 = kga * ei
    a2 = sm * ei - kga * rho_i * w2
    a0 = sm * (kga - rho_i * w2)
    disc = np.sqrt(a2 * a2 - 4.0 * a4 * a0)
    sgn = np.where((np.conj(a2) * disc).real >= 0.0, 1.0, -1.0)
    q = -0.5 * (a2 + sgn * disc)
    k2 = np.stack([q / a4, a0 / q])
    k = np.sqrt(k2)
    k = np.where(k.imag > 0.0, -k, k)
    b = ei * k2 + kga - rho_i * w2
    amp = b / (a4 * (k2 - k2[::-1])) * (-0.5j / k)
    return BeamWaves(k=k, amp=amp)


def foundation_stiffness(track: Track, freqs_hz) -> np.ndarray:
    """Smeared foundation stiffness per unit length ``s = K_s / d`` [N/m^2]."""
    return support_stiffness(track, freqs_hz) / track.spacing_m


# ----------------------------------------------------------------------------------------
# Infinite periodic track (Heckl superposition in closed form)


@dataclass(frozen=True)
class PeriodicTrack:
    """Per-frequency constants of the infinite periodically supported rail."""

    waves: BeamWaves  # free rail
    ks: np.ndarray  # support stiffness (nf,)
    lam: np.ndarray  # exp(-i k_j d), (2, nf)
    mu: np.ndarray  # Floquet multipliers |mu| < 1, (2, nf)
    w: np.ndarray  # mu + 1/mu, (2, nf)
    dn: np.ndarray  # dN/dw at w_p, (2, nf)
    spacing: float

    def support_coefficients(self, xi: float) -> np.ndarray:
        """``c_p(xi)`` with ``u_n = sum_p c_p mu_p^(n-1)`` (n >= 1), force at 0 <= xi <= d.
        Residue of U(z) = B(z)/(1 + K G(z)) at z = mu_p; shape (2, nf)."""
        k, a, lam, mu = self.waves.k, self.waves.amp, self.lam, self.mu
        e_plus = np.exp(-1j * k * (self.spacing - xi))  # exp(i k xi) * lam
        e_minus = np.exp(-1j * k * xi)
        alpha = 1.0 + lam * lam
        out = np.empty_like(mu)
        for p in range(2):
            m = mu[p]
            beta = e_plus * (1.0 - lam * m) / m + e_minus * (1.0 - lam / m)  # (2, nf)
            d_j = alpha - lam * self.w[p]  # (2, nf)
            num = a[0] * beta[0] * d_j[1] + a[1] * beta[1] * d_j[0]
            out[p] = num / (self.dn[p] * (1.0 - 1.0 / (m * m)))
        return out

    def bay_coefficients(self, xi: float, n_bays: int) -> tuple[np.ndarray, np.ndarray]:
        """Amplitudes of the support-reaction waves in bays m = 0..n_bays-1 for a force at
        0 <= xi <= d: the field there is ``sum_j left[m, j] exp(-i k_j eta) + right[m, j]
        exp(-i k_j (d - eta))`` (eta = x - m d), with ``left = -K_s A_j L_j(m)`` from the supports
        at or left of x and ``right = -K_s A_j R_j(m)`` from those right of it,
        ``L_j(m) = sum_{n<=m} lam_j^(m-n) u_n``, ``R_j(m) = sum_{n>m} lam_j^(n-m-1) u_n``.
        Shapes (n_bays, 2, nf)."""
        c = self.support_coefficients(xi)
        c_mirror = self.support_coefficients(self.spacing - xi)
        lam, mu, a = self.lam, self.mu, self.waves.amp
        left = np.empty((n_bays, 2, lam.shape[1]), complex)
        right = np.empty_like(left)
        den = [(1.0 - lam[j] * mu[0], 1.0 - lam[j] * mu[1]) for j in range(2)]
        lsum = [c_mirror[0] / den[j][0] + c_mirror[1] / den[j][1] for j in range(2)]
        gain = [-self.ks * a[j] for j in range(2)]
        u = [c[0], c[1]]  # c_p mu_p^m, by one multiplication per bay (|mu| < 1)
        for m in range(n_bays):
            if m > 0:
                for j in range(2):
                    lsum[j] = lam[j] * lsum[j] + u[0] + u[1]  # u: c_p mu_p^(m - 1)
                u = [u[0] * mu[0], u[1] * mu[1]]
            for j in range(2):
                left[m, j] = gain[j] * lsum[j]
                right[m, j] = gain[j] * (u[0] / den[j][0] + u[1] / den[j][1])
        return left, right

    def receptance(self, x_force: float, x_response: float) -> np.ndarray:
        """Transfer receptance [m/N] for arbitrary force and response positions."""
        d = self.spacing
        shift = np.floor(x_force / d) * d
        xi, x = x_force - shift, x_response - shift
        if x < 0.0:  # mirror about d/2: G(x, xi) = G(d - x, d - xi)
            xi, x = d - xi, d - x
        m = int(np.floor(x / d))
        eta = x - m * d
        left, right = self.bay_coefficients(xi, m + 1)
        k = self.waves.k
        total = self.waves.green(x - xi)
        for j in range(2):
            total = (
                total + left[m, j] * np.exp(-1j * k[j] * eta) + right[m, j] * np.exp(-1j * k[j] * (d - eta))
            )
        return total


def transfer_field(pt: PeriodicTrack, f: np.ndarray, xi: float, x, mass_per_length: float, bays=None):
    """Displacement and vertical shear force of the rail at points ``x`` [m] (any sign,
    measured from the support left of the force) per unit force at ``0 <= xi < d``, at the
    frequencies ``f`` [Hz] of ``pt``: ``(w, q)``, each (n_points, nf), [m/N] and [N/N].

    ``w`` is the field of :meth:`PeriodicTrack.receptance`, evaluated for all points at once.
    The shear force ``Q = kappa G A (dw/dx - phi)`` obeys ``dQ/dx = -m w^2 w`` between
    supports and loads (the rail's vertical equation of motion, w downward, m the mass per
    length), so a wave ``A exp(-+i k x)`` carries ``Q = -+i m w^2 A / k``: the shear of every
    free-rail wave in the field follows from its displacement. Q jumps by ``-F`` across a
    downward force F (statically ``Q(x1) - Q(x2)`` is the load between x1 < x2, the quantity
    a wheel-load detector in a sleeper crib measures). Points to the left of the force are
    evaluated in the mirror image about d/2, where Q changes sign.

    ``bays``: optional dict that keeps :meth:`PeriodicTrack.bay_coefficients` between calls for
    the same force (keyed by the source phase; recomputed when the points need more bays), for a
    caller that evaluates one force's field in blocks of points."""
    d = pt.spacing
    x = np.atleast_1d(np.asarray(x, dtype=float))
    nf = pt.mu.shape[1]
    w_out = np.empty((x.size, nf), complex)
    q_out = np.empty_like(w_out)
    inertia = mass_per_length * (TWO_PI * np.asarray(f, dtype=float)) ** 2  # m w^2, (nf,)
    for side in (1.0, -1.0):
        sel = (x >= xi) if side > 0 else (x < xi)
        if not sel.any():
            continue
        xs, src = (x[sel], xi) if side > 0 else (d - x[sel], d - xi)  # mirror: x -> d - x
        m = np.floor(xs / d).astype(int)
        n_bays = int(m.max()) + 1
        if bays is None:
            left, right = pt.bay_coefficients(src, n_bays)
        else:
            if src not in bays or bays[src][0].shape[0] < n_bays:
                bays[src] = pt.bay_coefficients(src, n_bays)
            left, right = bays[src]
        k, amp = pt.waves.k, pt.waves.amp
        # exponentials per distinct position in the bay and per bay (points on a grid repeat
        # them): exp(-i k eta), exp(-i k (d - eta)), and exp(-i k |x - xi|) = lam^m exp(-i k (eta - xi))
        eta_u, at = np.unique(np.round(xs - m * d, 12), return_inverse=True)
        m_u, at_m = np.unique(m, return_inverse=True)
        sgn = np.sign(xs - src)[:, None]
        w = np.zeros((xs.size, nf), complex)
        q = np.zeros_like(w)
        for j in range(2):
            e_eta = np.exp(-1j * k[j] * eta_u[:, None])
            e_rest = np.exp(-1j * k[j] * (d - eta_u[:, None]))
            e_free = np.exp(-1j * k[j] * (eta_u[:, None] - src))
            lam_m = pt.lam[j] ** m_u[:, None]
            free = amp[j] * e_free[at] * lam_m[at_m]
            lw = left[m, j] * e_eta[at]
            rw = right[m, j] * e_rest[at]
            w += free + lw + rw
            q += (-1j * inertia / k[j]) * (sgn * free + lw - rw)
        w_out[sel] = w
        q_out[sel] = side * q
    return w_out, q_out


def periodic_track(track: Track, f: np.ndarray) -> PeriodicTrack:
    """Floquet constants of the infinite periodic track at frequencies f [Hz]."""
    d = track.spacing_m
    waves = beam_waves(track, f, 0.0)
    ks = support_stiffness(track, f)
    lam = np.exp(-1j * waves.k * d)
    alpha = 1.0 + lam * lam
    aa = waves.amp * (1.0 - lam * lam)
    # N(w) = D1 D2 + K (a1 D2 + a2 D1), D_j = alpha_j - lam_j w
    c2 = lam[0] * lam[1]
    c1 = -(alpha[0] * lam[1] + alpha[1] * lam[0] + ks * (aa[0] * lam[1] + aa[1] * lam[0]))
    c0 = alpha[0] * alpha[1] + ks * (aa[0] * alpha[1] + aa[1] * alpha[0])
    disc = np.sqrt(c1 * c1 - 4.0 * c2 * c0)
    sgn = np.where((np.conj(c1) * disc).real >= 0.0, 1.0, -1.0)
    q = -0.5 * (c1 + sgn * disc)
    w = np.stack([q / c2, c0 / q])
    dn = 2.0 * c2 * w + c1
    s = np.sqrt(w * w - 4.0)
    s = np.where((np.conj(w) * s).real >= 0.0, s, -s)
    mu = 2.0 / (w + s)  # the root of z^2 - w z + 1 with |z| < 1
    return PeriodicTrack(waves=waves, ks=ks, lam=lam, mu=mu, w=w, dn=dn, spacing=d)


# ----------------------------------------------------------------------------------------
# Finite superposition (reference)


def heckl_receptance(
    track: Track, freqs_hz, x_force: float, x_response: float, n_supports: int = 201
) -> np.ndarray:
    """Heckl's superposition with ``n_supports`` discrete supports centred on the force bay
    (free rail beyond them), solved numerically; the Toeplitz system per frequency is
    ``(I + K_s G) u = g(x_n - x_F)``, ``G_mn = g((m - n) d)``."""
    from scipy.linalg import solve_toeplitz

    f = validate.frequencies("freqs_hz", freqs_hz)
    n_supports = validate.integer("n_supports", n_supports, 3, 4001)
    d = track.spacing_m
    n0 = np.floor(x_force / d)
    xs = (np.arange(n_supports) - n_supports // 2 + n0) * d
    waves = beam_waves(track, f, 0.0)
    ks = support_stiffness(track, f)
    col = waves.green(xs - xs[0])  # (N, nf)
    rhs = waves.green(xs - x_force)
    g_resp = waves.green(x_response - xs)
    out = waves.green(np.array(x_response - x_force))
    for i in range(f.size):
        c = ks[i] * col[:, i]
        c[0] += 1.0
        u = solve_toeplitz((c, c), rhs[:, i])  # complex symmetric, not Hermitian
        out[i] -= ks[i] * (g_resp[:, i] @ u)
    return out


# ----------------------------------------------------------------------------------------
# Public API

SUPPORTS = ("continuous", "discrete", "heckl")


def receptance(
    track: Track,
    freqs_hz,
    x_force: float = 0.0,
    x_response: float = 0.0,
    support: str = "continuous",
    n_supports: int = 201,
) -> np.ndarray:
    """Rail receptance [m/N] at ``x_response`` for a force at ``x_force`` (positions along
    the rail [m]; supports at ``n * spacing_m``, so ``spacing_m/2`` is a midspan).

    support: ``continuous`` (smeared sleepers, closed form), ``discrete`` (infinite periodic
    supports, closed form) or ``heckl`` (``n_supports`` discrete supports, numerical)."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    x_force = validate.finite("x_force", x_force, "m")
    x_response = validate.finite("x_response", x_response, "m")
    validate.choice("support", support, SUPPORTS)
    if support == "continuous":
        return beam_waves(track, f, foundation_stiffness(track, f)).green(x_response - x_force)
    if support == "discrete":
        return periodic_track(track, f).receptance(x_force, x_response)
    return heckl_receptance(track, f, x_force, x_response, n_supports)


def decay_rate(track: Track, freqs_hz, support: str = "discrete") -> np.ndarray:
    """Decay rate of the least attenuated wave [dB/m]: ``-20 lg|mu|/d`` for the periodic
    track, ``8.686 |Im k|`` for the continuous one."""
    f = validate.frequencies("freqs_hz", freqs_hz)
    validate.choice("support", support, ("continuous", "discrete"))
    if support == "continuous":
        k = beam_waves(track, f, foundation_stiffness(track, f)).k
        return 20.0 / np.log(10.0) * np.min(np.abs(k.imag), axis=0)
    mu = periodic_track(track, f).mu
    return -20.0 * np.log10(np.max(np.abs(mu), axis=0)) / track.spacing_m


def pinned_pinned_formula(rail: Rail, spacing_m: float, theory: str = "timoshenko") -> float:
    """Free-rail bending frequency at wavelength 2d [Hz] (docs/physics.md §2.8), lowest root of
    ``rho I m' w^4 - [m'(EI k^2 + kGA) + rho I kGA k^2] w^2 + kGA EI k^4 = 0``, k = pi/d."""
    k = np.pi / spacing_m
    ei = rail.young_pa * rail.inertia_m4
    m = rail.mass_per_length
    if theory == "euler-bernoulli":
        return float(k * k * np.sqrt(ei / m) / TWO_PI)
    kga = rail.shear_coefficient * rail.shear_pa * rail.area_m2
    rho_i = rail.density_kgm3 * rail.inertia_m4
    a, b, c = rho_i * m, -(m * (ei * k * k + kga) + rho_i * kga * k * k), kga * ei * k**4
    w2 = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return float(np.sqrt(w2) / TWO_PI)


def pinned_pinned_frequency(track: Track) -> float:
    """The model's own pinned-pinned frequency [Hz]: the peak of the midspan point
    receptance of the infinite periodic track near the free-rail estimate."""
    from scipy.optimize import minimize_scalar

    d = track.spacing_m
    f0 = pinned_pinned_formula(track.rail, d)

    def neg_mag(f):
        return -abs(periodic_track(track, np.array([f])).receptance(d / 2, d / 2)[0])

    grid = np.linspace(0.8 * f0, 1.2 * f0, 161)
    mags = np.abs(periodic_track(track, grid).receptance(d / 2, d / 2))
    i = int(np.argmax(mags))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    return float(minimize_scalar(neg_mag, bounds=(lo, hi), method="bounded", options={"xatol": 1e-3}).x)


def spacing_for_pinned_pinned(track: Track, f_target_hz: float) -> float:
    """Sleeper spacing [m] at which the model's pinned-pinned frequency is f_target_hz."""
    from scipy.optimize import brentq

    f_target_hz = validate.positive("f_target_hz", f_target_hz, "Hz")
    return float(
        brentq(
            lambda d: pinned_pinned_frequency(track.replace(spacing_m=d)) - f_target_hz, 0.35, 0.9, xtol=1e-5
        )
    )
