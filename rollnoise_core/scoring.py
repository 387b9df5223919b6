"""Detections scored against the ground truth (docs/defects.md §6): which detections are
hits and which are false alarms, from dicts of either the core's objects (``to_dict``) or the
messages' fields, so that a live run, a bag and a sweep are scored alike."""

from __future__ import annotations

import json
import math

import numpy as np

from .monitoring import DETECTION_TYPES

#: A wheel-flat detection matches a flat impact of the ground truth within this time [s]: with
#: loss of contact the largest force comes 1-2 ms after the event (docs/defects.md §4).
MATCH_S = 0.005
#: A voided-sleeper detection matches a voided sleeper at most this many supports away.
VOID_MATCH_SUPPORTS = 1


def _support(event: dict) -> int:
    """The support index of a support fault's event (``parameters``, or the message's
    ``parameters_json``)."""
    params = event.get("parameters")
    if params is None:
        params = json.loads(event.get("parameters_json") or "{}")
    return int(params["support"])


def time_s(item: dict) -> float:
    """The time after the start [s] of a detection or a ground-truth event as a dict: its
    ``stamp_s``, or ``sample_index / fs_hz`` (the messages' fields: each index counts samples
    of its own stream, so only the ratio compares)."""
    if "stamp_s" in item:
        return float(item["stamp_s"])
    return int(item["sample_index"]) / float(item["fs_hz"])


def score(detections, events, speed_mps: float, tolerance_s: float = MATCH_S, frame_m: float = 8.0) -> dict:
    """Detections against the ground truth (docs/defects.md §6), both as dicts (``to_dict``, or
    the messages' fields) with ``type``, ``wheelset`` and a time (:func:`time_s`): a
    ``wheel_flat`` detection is a hit when a
    ``flat_impact`` lies within ``tolerance_s`` of it; a ``corrugation`` detection when its frame
    (``frame_m`` of track at ``speed_mps``, from its stamp) overlaps a corrugated span its
    wheelset runs over (entry to exit); a ``voided_sleeper`` detection when a voided sleeper of
    the ground truth is within VOID_MATCH_SUPPORTS supports of it. Returns, per detection type,
    the detections, hits and false alarms, and the events per type."""
    flats = np.array(sorted(time_s(e) for e in events if e["type"] == "flat_impact"))
    voids = {_support(e) for e in events if e["type"] == "voided_sleeper"}
    spans, open_ = [], {}
    for e in sorted(events, key=time_s):
        if e["type"] == "corrugation_entry":
            open_[(e["wheelset"], e["defect"])] = time_s(e)
        elif e["type"] == "corrugation_exit":
            t_in = open_.pop((e["wheelset"], e["defect"]), -math.inf)
            spans.append((e["wheelset"], t_in, time_s(e)))
    spans += [(w, t, math.inf) for (w, _), t in open_.items()]  # still inside at the end
    t_frame = frame_m / speed_mps
    out = {t: {"detections": 0, "hits": 0, "false_alarms": 0} for t in DETECTION_TYPES}
    for d in detections:
        t = time_s(d)
        if d["type"] == "wheel_flat":
            hit = flats.size > 0 and float(np.min(np.abs(flats - t))) <= tolerance_s
        elif d["type"] == "voided_sleeper":
            hit = any(abs(int(d["support"]) - v) <= VOID_MATCH_SUPPORTS for v in voids)
        else:
            hit = any(w == d["wheelset"] and t_in - t_frame <= t <= t_out for w, t_in, t_out in spans)
        row = out[d["type"]]
        row["detections"] += 1
        row["hits" if hit else "false_alarms"] += 1
    out["events"] = {t: sum(e["type"] == t for e in events) for t in sorted({e["type"] for e in events})}
    return out
