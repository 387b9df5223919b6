"""``rollnoise-bag``: inspect and repair rollnoise/rosbag2 MCAP bags (no ROS needed).

    rollnoise-bag info BAG            topics, types, counts, time range, QoS
    rollnoise-bag recover BAG_DIR     rebuild an interrupted recording (after SIGKILL,
                                      power loss, disk full): keeps every complete
                                      MCAP chunk, writes a new indexed .mcap and
                                      metadata.yaml; the original is kept as *.orig
                                      unless --no-backup

Also available as ``python -m rollnoise_ros.bagtool``. Exit code 2 with one
line on stderr for a missing, foreign or unrecoverable bag.
"""

from __future__ import annotations

import argparse
import sys

from rollnoise_ros.bag import BagError, open_bag, recover

PROG = "rollnoise-bag"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _info(args) -> int:
    r = open_bag(args.bag)
    dur = (r.end_ns - r.start_ns) / 1e9 if r.message_count else 0.0
    print(f"bag:       {r.path}")
    print(f"files:     {', '.join(str(f) for f in r.mcap_files)}")
    print(f"messages:  {r.message_count}")
    print(f"duration:  {dur:.3f} s")
    print(f"start:     {r.start_ns} ns")
    for t in sorted(r.topics.values(), key=lambda t: t.name):
        q = t.offered_qos_profiles[0] if t.offered_qos_profiles else {}
        qs = f"{q.get('reliability', '?')}/{q.get('durability', '?')}" if q else "no QoS"
        print(f"topic:     {t.name}  [{t.type}]  {t.message_count} msgs  {qs}")
    return 0


def _recover(args) -> int:
    res = recover(args.bag, backup=not args.no_backup)
    if res.already_complete:
        print(f"{PROG}: {res.mcap_file} is complete ({res.message_count} messages); nothing to recover")
        return 0
    print(
        f"{PROG}: recovered {res.message_count} messages from {res.chunks} complete chunks "
        f"into {res.mcap_file} ({res.dropped_bytes} trailing bytes dropped)"
        + (f"; original kept as {res.backup}" if res.backup else "")
    )
    return 0


def main(argv=None) -> int:
    ap = _Parser(prog=PROG, description="Inspect and repair rollnoise (rosbag2 v9 MCAP) bags.")
    sub = ap.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    p = sub.add_parser("info", help="show topics, counts and time range")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.set_defaults(func=_info)
    p = sub.add_parser("recover", help="rebuild an interrupted recording")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--no-backup", action="store_true", help="delete the damaged original")
    p.set_defaults(func=_recover)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except BagError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
