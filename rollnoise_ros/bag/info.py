"""What ``rollnoise-bag info`` shows and checks: the index's summary of a bag, then a full scan.

:func:`summary_lines` is what the index says (files, counts, time range, topics with type,
count and QoS), :func:`check_intact` reads every file whole and raises BagDamaged, one line
with the recover command, for the first one that is damaged.
"""

from __future__ import annotations

from rollnoise_ros.bag.errors import BagDamaged
from rollnoise_ros.bag.reader import BagReader
from rollnoise_ros.bag.scan import scan_mcap

__all__ = ["summary_lines", "check_intact"]


def summary_lines(r: BagReader) -> list[str]:
    """The lines of ``rollnoise-bag info`` about an opened bag (from its index, no scan)."""
    dur = (r.end_ns - r.start_ns) / 1e9 if r.message_count else 0.0
    lines = [
        f"bag:       {r.path}",
        f"files:     {', '.join(str(f) for f in r.mcap_files)}",
        f"messages:  {r.message_count}",
        f"duration:  {dur:.3f} s",
        f"start:     {r.start_ns} ns",
    ]
    for t in sorted(r.topics.values(), key=lambda t: t.name):
        q = t.offered_qos_profiles[0] if t.offered_qos_profiles else {}
        qs = f"{q.get('reliability', '?')}/{q.get('durability', '?')}" if q else "no QoS"
        lines.append(f"topic:     {t.name}  [{t.type}]  {t.message_count} msgs  {qs}")
    return lines


def check_intact(r: BagReader) -> int:
    """Scan every MCAP file of the bag (every chunk's CRC, the data section CRC); returns how
    many were checked, or raises BagDamaged for the first damaged one."""
    for f in r.mcap_files:
        d = scan_mcap(f)
        if not d.ok:
            raise BagDamaged(
                f"bag is damaged: {f}: {d.describe(r.start_ns or None)}; "
                f"recover the intact part with: rollnoise-bag recover {r.directory}",
                f,
            )
    return len(r.mcap_files)
