"""``rollnoise`` command line: the core's commands plus the ROS 2 ones.

    rollnoise predict|receptance|simulate|paper|passby ...   the core (rollnoise_core.cli, no ROS)
    rollnoise up [options]       simulator + spectra + record, summary and spectra PNG
    rollnoise simulator|spectra|detector|record|replay [--ros-args -p NAME:=VALUE ...]
                                 one node, exactly as `ros2 run rollnoise_ros <node> ...`

ROS is imported only by the ROS commands, so the core's commands work without it. A ROS
command without ROS prints one line and exits with 2. ``rollnoise sweep`` is the core's
(rollnoise_core.sweeprun) with this layer's bag writer injected (rollnoise_ros.sweep_bag): a
run is a bag when ROS 2 is installed, else an .npz file (the command says so on stderr).
Bad arguments: one line ``rollnoise: error: ...``, exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rollnoise_core import cli as core_cli
from rollnoise_ros import rosenv, sweep_bag, up

NODES = {
    "simulator": "stream the time-domain model (ROS node; --ros-args -p NAME:=VALUE, --help lists them)",
    "spectra": "running spectra against the FD prediction (ROS node)",
    "detector": "wheel-flat and corrugation detection on the stream (ROS node)",
    "record": "record the rollnoise topics to a rosbag2 MCAP bag (ROS node)",
    "replay": "republish a bag as if it were live (ROS node)",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2 (main prints it)
        raise core_cli.UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rollnoise", description="Railway rolling-noise simulation, and its ROS 2 virtual sensor"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    core_cli.add_commands(sub)
    sub.choices["sweep"].set_defaults(run_writer=sweep_bag.available)  # the runs as bags (with ROS 2)
    up.add_parser(sub)
    for name, text in NODES.items():
        # only for `rollnoise --help`; main() hands the arguments to the node unparsed
        sub.add_parser(name, help=text, add_help=False)
    return parser


def run_node(name: str, args: list[str]) -> int:
    try:
        module = importlib.import_module(f"rollnoise_ros.nodes.{name}")
    except ImportError as exc:
        print(f"rollnoise: error: {rosenv.ros_missing(exc)}", file=sys.stderr)
        return 2
    return int(module.main([f"rollnoise {name}", *args]))


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in NODES:
        try:
            return run_node(argv[0], argv[1:])
        except KeyboardInterrupt:
            return 130
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        rc = args.func(args)
    except (core_cli.UsageError, ValueError) as exc:
        print(f"rollnoise: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        sys.stderr.close()
        return 0
    except OSError as exc:  # an output that passed the checks but failed (disk full, ...)
        print(
            f"rollnoise: error: cannot write {exc.filename or 'the output'}: {exc.strerror}", file=sys.stderr
        )
        return 1
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
