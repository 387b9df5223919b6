"""How far the rail couples the wheelsets of a train by default, and what a coupling reach
leaves out (docs/engine.md §4.6).

The rail couples two wheelsets Δ apart through its transfer receptance. Its weight against
each wheel's own response is measured per 1/3-octave band, as the accuracy of a run is:

    L(Δ) = max over the bands from 100 Hz to f_max of
           10 lg( ∫ |G(x0, x0 + Δ; f)|² df / ∫ |G(x0, x0; f)|² df ),

``G`` the receptance of the track for a stationary load (physics.md §2.5: the periodic
track for ``discrete`` support, the smeared one for ``continuous``), x0 a midspan. The default
coupling reach is the distance beyond which L stays below ``COUPLING_LEVEL_DB``:

    reach = ceil( min{ r : L(Δ) < COUPLING_LEVEL_DB for all Δ >= r } ),

on distances every d / 4 up to ``MAX_COUPLING_REACH_M``, in whole metres (at least 1 m). A
track whose couplings have not fallen below the level by then couples every pair (None).
16 m on the paper's stiff pads (a coach keeps its bogies), 40 m on its soft ones (a coach keeps
every pair). The level's evidence (docs/engine.md §4.6): leaving out the couplings at
L <= -21 dB (a coach's 16.5-21.5 m pairs, stiff pads; two coaches' pairs beyond the default,
stiff and soft pads) moved the contact force and rail acceleration by at most 0.13-0.16 dB per
band; at -8.6 and -8.7 dB (a 3-car section coupled only within its bogies; a coach on soft
pads within 10 m) by 0.37 and 0.75 dB.
"""

from __future__ import annotations

import numpy as np

from . import cache, spectra, track
from .scenario import Scenario
from .train import check_coupling_reach

COUPLING_LEVEL_DB = -20.0  # the default reach ends where every coupling beyond is this far below
MAX_COUPLING_REACH_M = 200.0  # a track not decayed below the level by then couples every pair [m]
BAND_LO_HZ = 100.0  # the bands the level is measured in: from here to f_max
POINTS_PER_BAND = 24  # frequencies per 1/3 octave (geometric grid)
VERSION = 1


def band_levels(tr: track.Track, distances_m, f_max_hz: float, support: str = "discrete") -> np.ndarray:
    """L(Δ) of the module docstring [dB] at each distance Δ >= 0 [m] from a midspan."""
    centres = spectra.third_octave_centres(BAND_LO_HZ, f_max_hz)
    lo, hi = spectra.band_edges(centres)
    f = np.geomspace(lo[0], hi[-1], POINTS_PER_BAND * centres.size + 1)
    x0 = 0.5 * tr.spacing_m
    x = x0 + np.concatenate([[0.0], np.asarray(distances_m, dtype=float)])
    if support == "discrete":
        g, _ = track.transfer_field(track.periodic_track(tr, f), f, x0, x, tr.rail.mass_per_length)
    else:
        g = np.array([track.receptance(tr, f, x0, xr, support=support) for xr in x])
    power = spectra.band_power(f, np.abs(g) ** 2, centres)
    with np.errstate(divide="ignore"):
        return np.max(10.0 * np.log10(power[1:] / power[0]), axis=1)


def default_reach(tr: track.Track, f_max_hz: float, support: str = "discrete", use_cache: bool = True):
    """The default coupling reach on the track ``tr`` [m], or None (every pair): the module
    docstring's rule, computed once per track and kept in the disk cache."""
    text = (
        f"coupling-reach v{VERSION}|{COUPLING_LEVEL_DB!r}|{MAX_COUPLING_REACH_M!r}|{BAND_LO_HZ!r}"
        f"|{POINTS_PER_BAND}|{f_max_hz!r}|{support}|{tr!r}"
    )

    def build():
        distance = np.arange(0.0, MAX_COUPLING_REACH_M + 1e-9, tr.spacing_m / 4)
        beyond = np.maximum.accumulate(band_levels(tr, distance, f_max_hz, support)[::-1])[::-1]
        above = np.flatnonzero(beyond >= COUPLING_LEVEL_DB)
        if above.size and above[-1] == distance.size - 1:
            return {"reach_m": np.array(np.nan)}  # not decayed: every pair
        start = distance[above[-1] + 1] if above.size else 0.0
        return {"reach_m": np.array(max(1.0, float(np.ceil(start))))}

    arrays, _ = cache.load_or_build(
        "couplingreach", text, build, check=lambda a: "reach_m" in a, use_cache=use_cache
    )
    reach = float(arrays["reach_m"])
    return None if np.isnan(reach) else reach


LEFT_OUT_NEAREST = 8  # left-out couplings estimated: the nearest separations


def left_out(s: Scenario, pairs, f_max_hz: float, support: str = "discrete") -> dict:
    """What a coupling reach leaves out: the number of ordered pairs, and the largest L(Δ) of
    the module docstring over the ``LEFT_OUT_NEAREST`` nearest left-out separations (the
    coupling decays with distance) [dB], with its separation [m]."""
    if not pairs:
        return {"pairs": 0}
    offsets = [w.offset_m for w in s.wheelsets]
    seps = sorted({round(abs(offsets[b] - offsets[a]), 9) for a, b in pairs})[:LEFT_OUT_NEAREST]
    levels = band_levels(s.track, seps, f_max_hz, support)
    i = int(np.argmax(levels))
    return {"pairs": len(pairs), "largest_db": float(levels[i]), "at_separation_m": seps[i]}


def options(coupling, reach_m, s: Scenario, f_max_hz: float, support: str, use_cache: bool = True):
    """A Simulator's ``coupling`` and ``coupling_reach_m``, checked, and the reach resolved [m]:
    ``(coupling, reach, from_track)``. A reach of None couples every pair (``"all"``); a
    ``reach_m`` of None (the scenario's None) is the track's default (:func:`default_reach`),
    found only for a train, which is then ``from_track``: found again for a new track at run
    time (:func:`after_change`)."""
    if not isinstance(coupling, bool):
        raise ValueError(f"coupling = {coupling!r}: must be True or False")
    if reach_m is None:
        if coupling and len(s.wheelsets) > 1:
            return coupling, default_reach(s.track, f_max_hz, support, use_cache), True
        return coupling, None, False
    reach = check_coupling_reach(reach_m)
    return coupling, None if reach == "all" else reach, False


def _said(reach) -> str:
    return "every pair" if reach is None else f"{reach:g} m"


def after_change(sim, changed, new: Scenario):
    """The coupling reach [m] (None: every pair) of ``sim``, a Simulator, once ``new`` replaces
    its scenario at run time in the fields ``changed``: the new track's default where the
    reach is the track's own (``sim.coupling_reach_from_track``), else the running one. With
    ``wheels: seen`` the coupling groups are fixed for the run, so a default that moves is
    refused (one-line ValueError, raised before anything changes)."""
    if "track" not in changed or not sim.coupling_reach_from_track:
        return sim.coupling_reach
    reach = default_reach(new.track, sim.f_max, sim.support, sim.use_cache)
    if reach != sim.coupling_reach and sim.wheels == "seen":
        raise ValueError(
            f"scenario track: its default coupling reach is {_said(reach)}, not the running "
            f"{_said(sim.coupling_reach)}, and with wheels = 'seen' the coupling groups cannot change "
            "at run time; set coupling_reach_m, or start a new Simulator"
        )
    return reach
