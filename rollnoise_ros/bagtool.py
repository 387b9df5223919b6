"""``rollnoise-bag``: inspect and repair rollnoise/rosbag2 MCAP bags (no ROS needed).

    rollnoise-bag info BAG            topics, types, counts, time range, QoS; reads the
                                      whole file and checks every chunk's CRC
    rollnoise-bag recover BAG_DIR     rebuild an interrupted recording (after SIGKILL,
                                      power loss, disk full) or a damaged one: keeps
                                      every intact MCAP chunk (damaged ones are skipped,
                                      the rest after them kept), writes a new indexed
                                      .mcap and metadata.yaml and says what it dropped;
                                      rebuilds a missing or broken metadata.yaml; the
                                      original is kept as *.orig unless --no-backup

Also available as ``python -m rollnoise_ros.bagtool``. Exit code 2 with one
line on stderr for a missing, foreign, damaged or unrecoverable bag (``info``
prints what the index says first, then the line about the damage).
"""

from __future__ import annotations

import argparse
import sys

from rollnoise_ros.bag import BagError, open_bag, recover
from rollnoise_ros.bag.info import check_intact, summary_lines

PROG = "rollnoise-bag"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _info(args) -> int:
    r = open_bag(args.bag)
    print("\n".join(summary_lines(r)))
    sys.stdout.flush()  # what the index says stays on stdout if the scan finds damage
    n = check_intact(r)
    print(f"checked:   every chunk's CRC ({n} file(s)): no damage")
    return 0


def _recover(args) -> int:
    res = recover(args.bag, backup=not args.no_backup)
    if res.already_complete:
        done = "; metadata.yaml rebuilt from the MCAP" if res.metadata_rebuilt else "; nothing to recover"
        print(f"{PROG}: {res.mcap_file} is complete and intact ({res.message_count} messages){done}")
        return 0
    d = res.damage
    dropped = d.describe() if d is not None else "nothing"
    if res.unknown_channel_messages:
        dropped += f"; {res.unknown_channel_messages} messages of channels whose definition was lost"
    print(
        f"{PROG}: recovered {res.message_count} messages from {res.chunks} intact chunks into "
        f"{res.mcap_file}; dropped: {dropped}" + (f"; original kept as {res.backup}" if res.backup else "")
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
    except BagError as exc:  # every refusal of the bag code, each one line naming the path
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
