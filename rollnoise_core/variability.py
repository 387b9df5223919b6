"""Support variability: every support of a stretch of track differs a little from its
neighbours (docs/engine.md §6, docs/defects.md §9.3).

:class:`SupportVariability` draws, for the ``n_supports`` supports from ``first_support`` on,
a factor on the pad stiffness, one on the ballast stiffness and one on the half-sleeper
mass. Each factor is lognormal with mean 1 and coefficient of variation ``cov_*`` (positive,
as a stiffness must be), ``exp(sigma z - sigma^2 / 2)`` with ``sigma^2 = ln(1 + cov^2)``;
along the track z is a stationary Gauss-Markov sequence of unit variance whose correlation
between supports n apart is ``exp(-n d / correlation_length_m)`` (0: independent supports).
Stochastic track properties of this kind: Oscarsson, Vehicle System Dynamics 37 (2002)
449-469, who found CoVs of 0.1-0.4 on measured pads and ballast. The factors scale the
support's whole K(f) (static spring and arms), so the frequency dependence of every support
is the track's. The drawn values are part of the scenario (``drawn``, encoded with it, so
the bag's scenario message and the manifest carry them); the same seed draws the same
supports. The harmonic engine runs each varied support as a correction point
(faultengine.py); outside the stretch the track is periodic.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import validate

MAX_SUPPORTS = 100  # the largest stretch: the engine's support-to-support table holds
# n^2 rows of 40 ms (84 MB at 100 supports) and its passes grow with n^2 (docs/engine.md §6)
MAX_COV = 1.0

#: The columns of ``SupportVariability.drawn``
DRAWN_COLUMNS = ("support", "pad_factor", "ballast_factor", "sleeper_mass_factor")


@dataclass(frozen=True)
class SupportVariability:
    """``n_supports`` supports from support ``first_support`` (at ``first_support * d``) on
    whose pad stiffness, ballast stiffness and sleeper mass vary with coefficients of
    variation ``cov_pad``, ``cov_ballast``, ``cov_sleeper_mass`` (0 .. 1) and correlation
    length ``correlation_length_m`` [m] (0 .. 1000), drawn with ``seed`` (module docstring)."""

    first_support: int
    n_supports: int = 40
    cov_pad: float = 0.0
    cov_ballast: float = 0.0
    cov_sleeper_mass: float = 0.0
    correlation_length_m: float = 0.0
    seed: int = 0
    spacing_m: float = 0.6
    drawn: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        validate.integer("variability first_support", self.first_support, -(10**7), 10**7)
        validate.integer("variability n_supports", self.n_supports, 1, MAX_SUPPORTS)
        for name in ("cov_pad", "cov_ballast", "cov_sleeper_mass"):
            validate.in_range(f"variability {name}", getattr(self, name), 0.0, MAX_COV, "")
        validate.in_range("variability correlation_length_m", self.correlation_length_m, 0.0, 1000.0, "m")
        validate.integer("variability seed", self.seed, 0, 2**63 - 1)
        validate.in_range("variability spacing_m", self.spacing_m, 0.1, 2.0, "m")
        rows = self._draw().tolist()
        object.__setattr__(self, "drawn", tuple((int(r[0]), r[1], r[2], r[3]) for r in rows))

    def _draw(self) -> np.ndarray:
        n = self.n_supports
        rng = np.random.default_rng(self.seed)
        e = rng.standard_normal((3, n))
        lc = self.correlation_length_m
        rho = np.exp(-self.spacing_m / lc) if lc > 0 else 0.0
        z = np.empty_like(e)
        z[:, 0] = e[:, 0]
        for k in range(1, n):  # Gauss-Markov: unit variance, correlation rho^|k - j|
            z[:, k] = rho * z[:, k - 1] + np.sqrt(1.0 - rho * rho) * e[:, k]
        cov = np.array([self.cov_pad, self.cov_ballast, self.cov_sleeper_mass])[:, None]
        s = np.sqrt(np.log1p(cov * cov))
        factors = np.exp(s * z - 0.5 * s * s)
        supports = self.first_support + np.arange(n)
        return np.column_stack([supports, factors.T])

    @property
    def supports(self) -> np.ndarray:
        """The indices of the varied supports."""
        return self.first_support + np.arange(self.n_supports)

    def factors(self) -> dict[int, tuple[float, float, float]]:
        """{support: (pad, ballast, sleeper mass) factors}."""
        return {int(r[0]): (r[1], r[2], r[3]) for r in self.drawn}

    def check_on(self, track) -> None:
        """One-line errors for a stretch that this track cannot carry."""
        if abs(self.spacing_m - track.spacing_m) > 1e-12:
            raise ValueError(
                f"variability spacing_m = {self.spacing_m:g} m: must be the track's spacing_m "
                f"{track.spacing_m:g} m"
            )
        if track.form == "slab" and (self.cov_ballast or self.cov_sleeper_mass):
            raise ValueError(
                "variability cov_ballast / cov_sleeper_mass: a slab track has no ballast and no sleepers"
            )


def seat_track(tr, factors):
    """The track whose periodic support is the varied one (``factors`` as in
    :meth:`SupportVariability.factors`): for references such as the finite-element rail's
    seats (decay.fe_transfer_receptances ``seat_tracks``)."""
    f_pad, f_bal, f_mass = factors
    static = tr.pad.static_stiffness_npm
    pad = replace(
        tr.pad, stiffness_npm=tr.pad.stiffness_npm * f_pad, static_stiffness_npm=static and static * f_pad
    )
    return tr.replace(
        pad=pad,
        ballast=replace(tr.ballast, stiffness_npm=tr.ballast.stiffness_npm * f_bal),
        sleeper=replace(tr.sleeper, mass_kg=tr.sleeper.mass_kg * f_mass),
    )
