"""What ``rollnoise up`` reports (no ROS): the summary of a run, its text and its figure.

:func:`summarize` joins the nodes' ``summary_json`` documents (simulator, spectra, record)
and the bag into one dict (``rollnoise up --json``); :func:`format_summary` is its text,
per channel; :func:`save_spectra_figure` plots the final measured 1/3-octave levels of
every analysed channel against the FD prediction the spectra node used (by default the
paper's model with the wheel's rigid mass, as the time-domain wheel has it).
:func:`write_json` writes a document to a file or, for ``-``, to stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from rollnoise_core import fileio
from rollnoise_ros import topics as T

__all__ = ["summarize", "format_summary", "save_spectra_figure", "write_json"]


def write_json(path, doc) -> None:
    """``doc`` as JSON to the file ``path``, or to stdout for ``-``."""
    if str(path) == "-":
        sys.stdout.write(json.dumps(doc, indent=1, default=fileio._json_default) + "\n")
        sys.stdout.flush()
    else:
        fileio.write_json(path, doc)


def summarize(out: Path, sim: dict, spec: dict, rec: dict, wall_s: float, png, discovery: str,
              detector: dict | None = None) -> dict:  # fmt: skip
    """The run's summary from the nodes' summaries (``detector``: the detector node's, if it
    ran) and the bag ``out``; writes the figure ``png`` if the spectra node had complete Welch
    segments. A bag that cannot be read raises its BagError (rollnoise_ros.bag.errors)."""
    from rollnoise_ros.bag import open_bag

    reader = open_bag(out)
    counts = {name: t.message_count for name, t in reader.topics.items()}
    published = sim.get("chunks_per_topic", 0)
    sent = sim.get("messages_per_topic", {})
    lost = {T.absolute(c): n - counts.get(T.absolute(c), 0) for c, n in sent.items()}
    png_written = None
    if spec.get("channels"):
        title = f"{sim.get('scenario', '')}: final measured spectra vs FD prediction"
        png_written = str(save_spectra_figure(spec, png, title))
    behind = [
        (lost_n, lag or 0.0)
        for lost_n, lag in (
            (rec.get("lost_messages", 0), rec.get("lag_max_s")),
            (spec.get("lost_chunks", 0), spec.get("lag_max_s")),
        )
    ]
    keys = ("averages", "band_nominal_hz", "measured_band_db", "fd_model", "fd_band_db", "td_minus_fd_db")
    return {
        "bag": str(out),
        "bag_messages": reader.message_count,
        "bag_topics": counts,
        "bag_bytes": sum(f.stat().st_size for f in out.iterdir() if f.is_file()),
        "channels": sim.get("channels", []),
        "chunks_per_topic": published,
        "samples_per_channel": sim.get("samples", 0),
        "simulated_s": sim.get("simulated_s", 0.0),
        "stream_wall_s": sim.get("wall_s"),
        "wall_s": wall_s,
        "real_time_factor": sim.get("real_time_factor"),
        "pacing": sim.get("pacing"),
        "late_chunks": sim.get("late_chunks"),
        "late_fraction": sim.get("late_fraction"),
        "lateness_p99_ms": sim.get("lateness_p99_ms"),
        "lost_chunks_per_topic": lost,
        "lost_chunks": max(lost.values()) if lost else 0,
        "lost_contact_samples": sim.get("lost_contact_samples"),
        "scenario_changes": sim.get("scenario_changes_total", len(sim.get("scenario_changes", []))),
        "spectra_chunks": spec.get("chunks_received"),
        "spectra_gaps": spec.get("gaps"),
        "spectra_lost_chunks": spec.get("lost_chunks", 0),
        "spectra_lag_max_s": spec.get("lag_max_s"),
        "record_lost_messages": rec.get("lost_messages", 0),
        "record_lost_per_topic": {n: v.get("lost", 0) for n, v in rec.get("topics", {}).items()},
        "record_resubscriptions": rec.get("resubscriptions", 0),
        "spectra_resubscriptions": spec.get("resubscriptions", 0),
        "record_new_participants": rec.get("new_participants", 0),
        "spectra_new_participants": spec.get("new_participants", 0),
        "bag_files": rec.get("files", 1),
        "record_lag_max_s": rec.get("lag_max_s"),
        "consumers_behind": sum(1 for n, lag in behind if n or lag > T.BEHIND_S),
        "spectra": {name: {k: ch.get(k) for k in keys} for name, ch in spec.get("channels", {}).items()},
        "monitoring": _monitoring(sim, detector),
        "png": png_written,
        "discovery": discovery,
        "simulator": sim,
    }


def _monitoring(sim: dict, detector: dict | None) -> dict | None:
    """Ground truth and detections, scored (scoring.score), or None without a detector."""
    if not detector:
        return None
    from rollnoise_core.scoring import score

    speed = sim.get("speed_kmh", 0.0) / 3.6
    found = detector.get("detections_list", [])
    scored = score(found, sim.get("ground_truth", []), speed) if speed > 0 else None
    return {
        "ground_truth_events": sim.get("ground_truth_events", 0),
        "detections": detector.get("detections", 0),
        "gaps": detector.get("gaps", 0),
        "dropped_before_scenario": detector.get("dropped_before_scenario", 0),
        "score": scored,
    }


def _fmt(x, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def format_summary(s: dict, prog: str = "rollnoise up") -> str:
    """The summary as text: one line per figure, one per topic and analysed channel."""
    sim = s["simulator"]
    late = s["late_chunks"] if s["late_fraction"] is not None else "n/a (not paced)"
    if s["late_fraction"] is not None:
        p99 = _fmt(s["lateness_p99_ms"], ".2f")
        late = f"{late} ({100 * s['late_fraction']:.2f} %, p99 lateness {p99} ms)"
    lines = [
        f"{prog}: summary",
        f"  scenario        {sim.get('scenario')}, train {sim.get('train')} ({len(s['channels'])} channels; "
        f"seed {sim.get('seed')}, {sim.get('fs_hz', 0):g} Hz, chunks of {sim.get('chunk_size')})",
        f"  simulated       {s['simulated_s']:.3f} s = {s['samples_per_channel']} samples per channel, "
        f"{s['chunks_per_topic']} chunks per topic",
        f"  real-time factor {_fmt(s['real_time_factor'], '.2f')} (pacing {s['pacing']}; "
        f"stream {_fmt(s['stream_wall_s'], '.2f')} s, total {s['wall_s']:.2f} s incl. start-up)",
        f"  late chunks     {late}",
        f"  lost chunks     {s['lost_chunks']} (published minus recorded, the most of any chunk topic)",
        f"  consumers       {s['consumers_behind']} fell behind: record lost {s['record_lost_messages']} "
        f"message(s) (publisher sequence gaps), max lag {_fmt(s['record_lag_max_s'], '.2f')} s; spectra "
        f"lost {s['spectra_lost_chunks']} chunk(s), max lag {_fmt(s['spectra_lag_max_s'], '.2f')} s; "
        f"stalled feeds resubscribed: record {s['record_resubscriptions']}, "
        f"spectra {s['spectra_resubscriptions']}; cut off and moved to a new participant: record "
        f"{s['record_new_participants']}, spectra {s['spectra_new_participants']}",
        f"  bag             {s['bag']}: {s['bag_messages']} messages, {s['bag_bytes'] / 1e6:.2f} MB in "
        f"{s['bag_files']} file(s)",
    ]
    lost = s["lost_chunks_per_topic"]
    for topic, n in sorted(s["bag_topics"].items()):
        lost_text = f" ({lost[topic]} lost)" if lost.get(topic) else ""
        lines.append(f"                  {topic}: {n}{lost_text}")
    lines.append(
        f"  spectra         {_fmt(s['spectra_chunks'], 'd')} chunks analysed, "
        f"{_fmt(s['spectra_gaps'], 'd')} gap(s)"
    )
    for name, ch in s["spectra"].items():
        d = ch.get("td_minus_fd_db")
        if d:
            lines.append(
                f"                  {name}: {ch['averages']} averages, TD - FD ({ch['fd_model']}) over "
                f"{len(d)} bands: mean {np.mean(d):+.1f} dB, max |.| {np.max(np.abs(d)):.1f} dB"
            )
        elif ch.get("measured_band_db"):
            lines.append(f"                  {name}: {ch['averages']} averages, no FD prediction")
    mon = s.get("monitoring")
    if mon is not None:
        lines.append(
            f"  detector        {mon['detections']} detection(s), {mon['ground_truth_events']} ground-truth "
            f"event(s), {mon['gaps']} input gap(s)"
        )
        sc = mon["score"] or {}
        if sc.get("events"):
            lines.append(
                "                  events: " + ", ".join(f"{n} {t}" for t, n in sc["events"].items())
            )
        for kind in ("wheel_flat", "corrugation", "voided_sleeper"):
            row = sc.get(kind)
            if row and row["detections"]:
                lines.append(
                    f"                  {kind}: {row['detections']} detection(s), {row['hits']} matching the "
                    f"ground truth, {row['false_alarms']} false alarm(s)"
                )
    lines.append(f"  lost contact    {s['lost_contact_samples']} samples")
    lines.append(f"  figure          {s['png'] or 'none (no complete Welch segment)'}")
    lines.append(f"  discovery       {s['discovery']}")
    return "\n".join(lines)


def save_spectra_figure(summary: dict, path, title: str):
    """One column per channel of the spectra node's summary: band levels (measured and FD)
    above, TD - FD below."""
    import matplotlib.pyplot as plt

    from rollnoise_core import plots  # matplotlib only when a figure is drawn

    names = list(summary["channels"])
    fig, axs = plt.subplots(
        2,
        len(names),
        figsize=(5 * len(names), 7),
        squeeze=False,
        gridspec_kw={"height_ratios": [2, 1]},
        sharex="col",
    )
    for i, name in enumerate(names):
        ch = summary["channels"][name]
        spec = T.channel(name)
        top, bottom = axs[0][i], axs[1][i]
        centres = np.asarray(ch.get("band_centres_hz") or [], float)
        if centres.size == 0:
            top.set_title(f"{name}: no bands")
            continue
        top.plot(centres, ch["measured_band_db"], "o-", label=f"measured ({ch['averages']} averages)")
        if ch.get("fd_band_db"):
            top.plot(centres, ch["fd_band_db"], "s--", label=f"FD prediction ({ch.get('fd_model')})")
            bottom.plot(centres, ch["td_minus_fd_db"], "o-", color="C2")
        else:
            bottom.text(0.5, 0.5, "no FD prediction", ha="center", transform=bottom.transAxes)
        bottom.axhline(0.0, color="k", lw=0.8)
        what = spec.quantity.name.replace("_", " ") if spec else name
        top.set_ylabel(f"{what} [dB re {ch['reference']:g} {ch['reference_unit']}]")
        bottom.set_ylabel("TD - FD [dB]")
        top.set_title(name + (" (upward, REP-103)" if spec and spec.quantity.sign < 0 else ""), fontsize=10)
        top.legend(fontsize=8)
        plots.band_axis(top, centres)
        plots.band_axis(bottom, centres)
        top.set_xlabel("")
    fig.suptitle(title)
    fig.tight_layout()
    return plots.save_figure(fig, path)
