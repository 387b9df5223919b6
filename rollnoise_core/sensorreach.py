"""How far the trackside sensors see by default: the reach of their tables, from the track's
own decay (docs/engine.md §5.1).

A sensor's table holds the rail's response at the sensor to a unit force impulse at every
source position within the reach (trackside.py); a wheel beyond it contributes nothing, and
over the last ``trackside.REACH_TAPER_M`` the rows taper to zero. The default reach is where
the response has fallen to ``REACH_LEVEL`` of the point response, plus the taper:

    reach = REACH_TAPER_M + min{ r : max_lag |g(x_s + x, lag)| <= REACH_LEVEL max |g| for all x >= r },

``g`` the displacement impulse response of the periodic track (the transfer field of a unit
force at a midspan, trackside.build_sensor_table's rows) at the stage rate of a 25.6 kHz
engine (12.8 kHz) over 40 ms, on distances every d / 4 up to MAX_REACH_M, rounded up to a whole
metre. A stiff track's waves decay within a few metres, a soft track's travel far: 15 m on the
paper's stiff pads, 43 m on its soft ones (measured errors against longer reaches: §5.1).
"""

from __future__ import annotations

import numpy as np

from . import cache, greens, track, trackside, validate
from .scenario import Scenario
from .seenwheels import site_points

REACH_LEVEL = 1e-2  # the default reach ends where the response falls to this share of its largest
MAX_REACH_M = 100.0  # the default reach is at most this [m]
RATE_HZ = 12800.0  # the rate and length of the responses the default is found from
LAGS = 512
VERSION = 1


def default_reach(tr: track.Track, use_cache: bool = True) -> float:
    """The default reach of the trackside sensors on the track ``tr`` [m] (module docstring);
    the decay is computed once per track and kept in the disk cache."""
    text = (
        f"sensor-reach v{VERSION}|{REACH_LEVEL!r}|{MAX_REACH_M!r}|{RATE_HZ!r}|{LAGS}|{tr!r}|{greens.VERSION}"
        f"|sensor v{trackside.VERSION}"
    )
    arrays, _ = cache.load_or_build(
        "reach", text, lambda: {"reach_m": np.array(_reach(tr))}, use_cache=use_cache
    )
    return float(arrays["reach_m"])


def for_scenario(scenario: Scenario, use_cache: bool = True, given_m: float | None = None) -> float | None:
    """The reach of a run of ``scenario`` [m]: ``given_m`` (checked: 2 to 200 m) or, for None,
    :func:`default_reach` of its track when it watches track positions (trackside sensors or
    corrected supports), None otherwise."""
    if given_m is not None:
        return validate.in_range("sensor_reach_m", given_m, 2.0, 200.0, "m")
    return default_reach(scenario.track, use_cache) if site_points(scenario) else None


def decay(tr: track.Track) -> tuple[np.ndarray, np.ndarray]:
    """Distances from a midspan [m], every d / 4 up to MAX_REACH_M, and the largest |value| over
    the lags of the displacement impulse response there relative to the largest of all."""
    spec = trackside.SensorTableSpec(0.5 * tr.spacing_m, RATE_HZ, LAGS, MAX_REACH_M)
    f, taper = trackside.frequency_grid(spec)
    distance = np.arange(0.0, MAX_REACH_M + 1e-9, tr.spacing_m / 4)
    w, _ = track.transfer_field(
        track.periodic_track(tr, f), f, spec.phase_m, spec.phase_m + distance, tr.rail.mass_per_length
    )
    w[:, 0] = w[:, 0].real
    peak = np.abs(trackside.to_lags(w, taper, spec)).max(axis=1)
    return distance, peak / peak.max()


def _reach(tr: track.Track) -> float:
    distance, level = decay(tr)
    beyond = np.maximum.accumulate(level[::-1])[::-1]  # the largest from each distance on
    above = np.flatnonzero(beyond > REACH_LEVEL)
    start = distance[min(above[-1] + 1, distance.size - 1)] if above.size else 0.0
    return float(min(MAX_REACH_M, np.ceil(trackside.REACH_TAPER_M + start)))
