"""``rollnoise`` command line.

Every bad argument is reported on one line (``rollnoise: error: ...``) with exit code 2 and
no traceback; outputs are validated before anything is written and then written atomically.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from . import CASE_NAMES, case, fileio, freqdomain, options, scenario_file, spectra, track, validate
from .damping import MODELS, Damping
from .scenario import from_parameters

#: the spelling of the sample-rate flag before the options spec (kept as an alias)
FS_ALIAS = {"fs_hz": ["--fs"]}


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2
        raise UsageError(message)


#: Accepted rail pad stiffness [N/m] (as the simulator node's parameter): far beyond it the
#: track model overflows (1e300 N/m gives NaN receptances).
PAD_STIFFNESS_MAX = 1e11


def _scenario(args, name):
    pad = getattr(args, "pad_stiffness", None)
    if pad is not None and math.isfinite(pad) and pad > PAD_STIFFNESS_MAX:
        raise ValueError(f"--pad-stiffness = {pad:g}: must be <= {PAD_STIFFNESS_MAX:g} N/m")
    s = from_parameters(
        name,
        roughness_offset_db=getattr(args, "roughness_offset_db", None),
        pad_stiffness_npm=pad,
    )
    if getattr(args, "damping", None):
        s = s.replace(track=s.track.replace(damping=Damping(args.damping)))
    return s


def _check_outputs(args, files=("json", "plot"), directories=("out",)):
    """Every output path given can be written: checked before any work (one-line ValueError);
    ``--json -`` is stdout."""
    for attr in directories:
        if getattr(args, attr, None) is not None:
            fileio.check_output(f"--{attr}", getattr(args, attr), directory=True)
    for attr in files:
        if getattr(args, attr, None) is not None and not (attr == "json" and args.json == "-"):
            fileio.check_output(f"--{attr}", getattr(args, attr))


def _write_json(args, doc) -> None:
    """``--json FILE`` writes ``doc`` to FILE, ``--json -`` to stdout."""
    if args.json == "-":
        sys.stdout.write(json.dumps(doc, indent=1, default=fileio._json_default) + "\n")
    elif args.json:
        fileio.write_json(args.json, doc)


def _text(args):
    """Where the human-readable lines go: stdout, or stderr while stdout carries the JSON."""
    return sys.stderr if getattr(args, "json", None) == "-" else sys.stdout


def _fd_options(args) -> dict:
    opts = {"extended": args.extended, "rigid_mass": args.rigid_mass}
    if args.x_response is not None:
        opts["x_response_m"] = args.x_response
    return opts


def _band_limits(args, bands: bool = False):
    f_lo = validate.positive("--f-min", args.f_min, "Hz")
    f_hi = validate.positive("--f-max", args.f_max, "Hz")
    if f_hi <= f_lo:
        raise ValueError(f"--f-max = {f_hi:g}: must be > --f-min = {f_lo:g} Hz")
    if bands and spectra.third_octave_centres(f_lo, f_hi).size == 0:
        below, above = (
            spectra.third_octave_centres(f_lo / 1.3, f_lo),
            spectra.third_octave_centres(f_hi, f_hi * 1.3),
        )
        raise ValueError(
            f"--f-min, --f-max = {f_lo:g}, {f_hi:g} Hz: no 1/3-octave band centre in between (the nearest "
            f"are {below[-1]:.5g} and {above[0]:.5g} Hz); widen the range"
        )
    return f_lo, f_hi


def _check_levels(centres, levels, f_lo, f_hi, s):
    """Bands without any excitation (outside the rail roughness's wavelength range at this
    speed) have no level (-inf dB): refuse the band limits instead of writing -Infinity."""
    empty = ~np.all([np.isfinite(v) for v in levels.values()], axis=0)
    if not empty.any():
        return
    full = centres[~empty]
    where = f"at {s.speed_kmh:g} km/h the rail roughness excites no band"
    if full.size == 0:
        raise ValueError(f"--f-min, --f-max = {f_lo:g}, {f_hi:g} Hz: {where} in this range")
    nominal = spectra.nominal(centres)
    if empty[0]:
        below = centres[empty & (centres < full[0])][-1]
        raise ValueError(
            f"--f-min = {f_lo:g}: {where} below the {nominal[~empty][0]:g} Hz band; must be > {below:.5g} Hz"
        )
    above = centres[empty & (centres > full[-1])][0]
    raise ValueError(
        f"--f-max = {f_hi:g}: {where} above the {nominal[~empty][-1]:g} Hz band; must be < {above:.5g} Hz"
    )


def _predict_one(args, name):
    s = _scenario(args, name)
    f_lo, f_hi = _band_limits(args, bands=True)
    opts = _fd_options(args)
    centres, levels = freqdomain.predict_bands(s, f_lo, f_hi, **opts)
    _check_levels(centres, levels, f_lo, f_hi, s)
    freqs = np.geomspace(f_lo, f_hi, 2000)
    res = freqdomain.predict(s, freqs, **opts)
    doc = {
        "case": name,
        "model": "extended FD" if args.extended else "FD (paper eqs. 3-5)",
        "options": opts,
        "speed_mps": s.speed_mps,
        "pad_stiffness_npm": s.track.pad.stiffness_npm,
        "damping": s.track.damping.model,
        "contact_stiffness_npm": s.contact_stiffness,
        "pinned_pinned_hz": track.pinned_pinned_frequency(s.track),
        "band_centres_hz": centres,
        "band_nominal_hz": spectra.nominal(centres),
        "band_levels_db": levels,
        "references": {k: f"{v[0]:g} {v[1]}" for k, v in spectra.REFERENCES.items()},
    }
    return s, centres, levels, freqs, res, doc


def cmd_predict(args):
    from . import plots  # matplotlib only when a figure is drawn

    names = list(CASE_NAMES) if args.case == "all" else [args.case]
    for n in names:
        case(n)  # validate every name before any work
    if args.case == "all" and not args.out:
        raise ValueError("--out: required with --case all (a directory for the figures and JSON)")
    _check_outputs(args)
    results, docs, force = {}, {}, {}
    for name in names:
        _, centres, levels, freqs, res, doc = _predict_one(args, name)
        results[name] = (centres, levels)
        docs[name] = doc
        force[name] = (freqs, res.psd("force"))
        for png in ([Path(args.out) / f"{name}.png"] if args.out else []) + (
            [args.plot] if args.plot else []
        ):
            plots.save_figure(plots.fd_case_figure(name, freqs, res.psd("force"), centres, levels), png)
        if args.out:
            fileio.write_json(Path(args.out) / f"{name}.json", doc)
        _print_levels(name, centres, levels, _text(args))
    _write_json(args, docs if len(names) > 1 else docs[names[0]])
    if args.out and len(names) > 1:
        plots.save_figure(plots.fd_overview_figure(results), Path(args.out) / "fd_overview.png")
        plots.save_figure(plots.fd_force_grid_figure(force), Path(args.out) / "fd_force_spectra.png")
        fileio.write_json(Path(args.out) / "summary.json", docs)
        print(f"wrote {len(names)} cases to {args.out}/", file=_text(args))


def _print_levels(name, centres, levels, out):
    print(f"{name}: band [Hz]  force [dB re 1 N]  rail vel [dB re 1e-9 m/s]  wheel vel", file=out)
    rows = (spectra.nominal(centres), levels["force"], levels["rail_velocity"], levels["wheel_velocity"])
    for c, lf, lr, lw in zip(*rows, strict=True):
        print(f"  {c:7g} {lf:7.1f} {lr:7.1f} {lw:7.1f}", file=out)


def cmd_receptance(args):
    from . import plots  # matplotlib only when a figure is drawn

    _check_outputs(args)
    s = _scenario(args, args.case)
    tr = s.track
    if args.spacing is not None:
        tr = tr.replace(spacing_m=args.spacing)
    f_lo, f_hi = _band_limits(args)
    n = validate.integer("--points", args.points, 2, 200000)
    freqs = np.geomspace(f_lo, f_hi, n)
    xf = tr.spacing_m / 2 if args.x_force is None else args.x_force
    xr = xf if args.x_response is None else args.x_response
    supports = track.SUPPORTS if args.support == "all" else (args.support,)
    curves = {sup: track.receptance(tr, freqs, xf, xr, support=sup) for sup in supports}
    doc = {
        "case": args.case,
        "spacing_m": tr.spacing_m,
        "pad_stiffness_npm": tr.pad.stiffness_npm,
        "damping": tr.damping.model,
        "x_force_m": xf,
        "x_response_m": xr,
        "pinned_pinned_hz": track.pinned_pinned_frequency(tr),
        "freqs_hz": freqs,
        "receptance_m_per_n": {k: {"real": v.real, "imag": v.imag} for k, v in curves.items()},
    }
    _write_json(args, doc)
    if args.plot:
        plots.save_figure(
            plots.receptance_figure(
                freqs,
                curves,
                f"rail receptance, force at {xf:g} m, response at {xr:g} m (d = {tr.spacing_m:g} m)",
            ),
            args.plot,
        )
    print(f"pinned-pinned frequency of the model: {doc['pinned_pinned_hz']:.1f} Hz", file=_text(args))
    for k, v in curves.items():
        i = int(np.argmax(np.abs(v)))
        print(
            f"{k}: max |alpha| = {20 * np.log10(np.abs(v[i])):.1f} dB re 1 m/N at {freqs[i]:.1f} Hz",
            file=_text(args),
        )


class Progress:
    """A one-line text progress bar on stderr: ``Progress("label")(fraction)``."""

    def __init__(self, label: str, width: int = 30):
        self.label, self.width, self.last = label, width, -1

    def __call__(self, fraction: float):
        k = int(min(max(fraction, 0.0), 1.0) * 100)
        if k != self.last:
            self.last = k
            bar = "#" * (k * self.width // 100)
            sys.stderr.write(f"\r{self.label} [{bar:<{self.width}}] {k:3d}%")
            if k == 100:
                sys.stderr.write("\n")
            sys.stderr.flush()


def cmd_simulate(args):
    from .monitoring import Monitor
    from .timedomain import Simulator

    if args.scenario is not None:
        if args.case is not None:
            raise ValueError("--scenario and --case: give one of them (the file names its case)")
        s = scenario_file.load(args.scenario)
    else:
        s = _scenario(args, args.case or "stiff-300")
    seconds = validate.in_range("--seconds", args.seconds, 0.0, 86400.0, "s", lo_open=True)
    chunk = validate.integer("--chunk", args.chunk, 1, 1 << 22)
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out = {args.out!r}: must be a .npz file")
    _check_outputs(args, files=("out",), directories=())
    sim = Simulator(
        s,
        fs_hz=args.fs_hz,
        seed=options.check("seed", args.seed),
        progress=Progress("rail table"),
        threads=options.check("threads", args.threads),
    )
    n_total = int(round(seconds * sim.fs))
    bar = Progress(f"simulating {seconds:g} s of {s.name}")
    streams = {}  # stream -> (writer group, first index, rate, names, units)
    monitor = Monitor.for_simulator(sim)
    events, detections = [], []  # ground truth of the defects, the reference detector's output
    with fileio.NpzStreamWriter(out, sim.names, n_total) as writer:
        for span in sim.spans(n_total, chunk):
            writer.write(span.chunk.data)
            events += [e.to_dict() for e in span.events_before(n_total)]
            detections += [d.to_dict() for d in monitor.push(span.chunk, span.streams)]
            for name, sc in span.streams.items():  # the sensors, at their own rates
                if name not in streams:
                    keys = [f"{name}/{q}" for q in sc.names]
                    group = writer.group(keys, int(n_total * sc.fs_hz / sim.fs) + 1)
                    streams[name] = (group, sc.first_sample_index, sc.fs_hz, sc.names, sc.units)
                writer.write(sc.data, streams[name][0])
            bar((span.first_sample_index + span.n_samples) / n_total)
        meta = {f"{k}/first_sample_index": v[1] for k, v in streams.items()}
        meta |= {f"{k}/fs_hz": v[2] for k, v in streams.items()}
        meta |= {f"{k}/units": np.array(v[4]) for k, v in streams.items()}
        writer.meta(
            fs_hz=sim.fs,
            first_sample_index=0,
            units=np.array(sim.units),
            scenario_json=np.array(json.dumps(s.to_dict())),
            seed=sim.seed,
            lost_contact_samples=sim.lost_contact_samples,
            ground_truth_json=np.array(json.dumps(events)),
            detections_json=np.array(json.dumps(_finite_or_none(detections))),
            **meta,
        )
    extra = f" and the streams {', '.join(streams)}" if streams else ""
    shown = (
        ", ".join(sim.names) if len(sim.names) <= 22 else f"{', '.join(sim.names[:11])}, ..."
    )  # a train: 11 per wheelset
    print(f"wrote {n_total} samples x {len(sim.names)} channels ({shown}){extra} to {out}")
    if s.defects or s.support_faults or detections:
        print(f"ground truth: {len(events)} events; reference detector: {len(detections)} detections")


def cmd_paper(args):
    from . import paper

    seconds = validate.in_range("--seconds", args.seconds, 1.0, 3600.0, "s")
    _check_outputs(args, files=())
    names = list(CASE_NAMES) if args.cases == "all" else [case(n).name for n in args.cases.split(",")]
    results = paper.run(names, seconds, args.fs_hz, options.check("seed", args.seed), Progress("TD runs"))
    doc = paper.write(results, args.out)
    print(f"wrote figures and summary.json to {args.out}/")
    print("rail TD - FD [dB]  at 1250 Hz | max 1000-1600 Hz | mean |diff| 100-2000 Hz | 2500-5000 Hz")
    for name, c in doc["claims"].items():
        print(
            f"  {name:10s} {c['rail_td_minus_fd_at_1250_hz_db']:+6.1f}   "
            f"{c['rail_td_minus_fd_max_1000_1600_hz_db']:+6.1f}"
            f" ({c['rail_td_minus_fd_band_of_max']:g} Hz)   {c['mean_abs_diff_100_2000_hz_db']['rail']:5.1f}"
            f"   {c['mean_abs_diff_2500_5000_hz_db']['rail']:5.1f}"
        )


def _finite_or_none(obj):
    """JSON-safe copy: non-finite floats become None (JSON has no infinities)."""
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_finite_or_none(v) for v in obj.tolist()]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


def cmd_sweep(args):
    """Parameter sweep on dask.distributed (sweeprun). The runs are written by the run writer
    that the command line injects as the ``run_writer`` default of this command (a function
    returning a writer, or None: the ``rollnoise`` command of the ROS layer gives its bag
    writer when ROS 2 is installed); without one as .npz files (runwriter.NpzRunWriter)."""
    from . import sweeprun

    return sweeprun.cmd_sweep(args, getattr(args, "run_writer", None))


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="rollnoise", description="Railway rolling-noise simulation")
    add_commands(p.add_subparsers(dest="command", required=True, parser_class=_Parser))
    return p


def add_commands(sub) -> None:
    """Add the core's commands to the subparsers ``sub`` (the ROS ``rollnoise`` adds its own)."""

    def common(sp, default_case="stiff-300"):
        sp.add_argument(
            "--case",
            default=default_case,
            help=f"paper case <soft|stiff>-<km/h>, e.g. {', '.join(CASE_NAMES)}",
        )
        sp.add_argument("--damping", choices=MODELS, help="damping model (default: causal)")
        sp.add_argument(
            "--roughness-offset-db",
            type=float,
            dest="roughness_offset_db",
            help="rail roughness relative to the ISO 3095 limit [dB] (default -10)",
        )
        sp.add_argument("--f-min", type=float, default=50.0, dest="f_min", help="[Hz]")
        sp.add_argument("--f-max", type=float, default=10000.0, dest="f_max", help="[Hz]")
        sp.add_argument("--json", metavar="FILE", help="write results as JSON to FILE ('-': stdout)")
        sp.add_argument("--plot", help="write a PNG figure")

    sp = sub.add_parser("predict", help="frequency-domain prediction (paper eqs. 3-5)")
    common(sp)
    sp.add_argument("--out", help="directory for per-case PNG/JSON (required with --case all)")
    sp.add_argument(
        "--extended", action="store_true", help="extended FD: discrete-support rail and rotating wheel"
    )
    sp.add_argument(
        "--x-response",
        type=float,
        dest="x_response",
        help="extended FD: contact position in the bay [m] (default midspan)",
    )
    sp.add_argument(
        "--rigid-mass", action="store_true", dest="rigid_mass", help="include the wheel's rigid-mass term"
    )
    sp.set_defaults(func=cmd_predict)

    sp = sub.add_parser("receptance", help="track receptance")
    common(sp)
    sp.add_argument("--support", default="all", choices=track.SUPPORTS + ("all",))
    sp.add_argument("--x-force", type=float, dest="x_force", help="[m], default midspan")
    sp.add_argument("--x-response", type=float, dest="x_response", help="[m], default = x-force")
    sp.add_argument("--spacing", type=float, help="sleeper spacing [m]")
    sp.add_argument("--pad-stiffness", type=float, dest="pad_stiffness", help="[N/m]")
    sp.add_argument("--points", type=int, default=2000)
    sp.set_defaults(func=cmd_receptance)

    sp = sub.add_parser("simulate", help="time-domain run written as raw chunks (.npz)")
    sp.add_argument("--case", help="paper case, e.g. stiff-300 (default)")
    sp.add_argument("--scenario", help="scenario file (YAML: train, track, sensors; docs/scenarios.md)")
    sp.add_argument("--seconds", type=float, default=10.0, help="simulated duration [s]")
    sp.add_argument("--out", required=True, help="output .npz (one array per channel + metadata)")
    options.add_arguments(sp, ["fs_hz", "seed", "roughness_offset_db", "threads"], aliases=FS_ALIAS)
    sp.add_argument("--chunk", type=int, default=25600, help="samples per step")
    sp.add_argument("--damping", choices=MODELS, help="damping model (default: causal)")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("paper", help="the paper's six cases in both models: figures + summary.json")
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per case after the ramp")
    sp.add_argument("--cases", default="all", help="comma-separated case names or 'all'")
    options.add_arguments(sp, ["fs_hz", "seed"], aliases=FS_ALIAS)
    sp.set_defaults(func=cmd_paper)

    sp = sub.add_parser(
        "sweep", help="parameter sweep on dask.distributed: a bag or .npz per run + Parquet manifest"
    )
    sp.add_argument("sweep", help="sweep file (YAML: base scenario, parameters, seeds; docs/sweeps.md)")
    sp.add_argument("--out", required=True, help="output directory (runs/, manifest.parquet)")
    sp.add_argument("--workers", type=int, help="worker processes of the local cluster (default: cores)")
    sp.add_argument("--scheduler", help="an existing dask cluster, tcp://HOST:8786")
    sp.add_argument("--cache", help="table cache directory shared by the workers (default $ROLLNOISE_CACHE)")
    sp.add_argument(
        "--retry-failed", action="store_true", dest="retry_failed", help="run the failed runs again"
    )
    # run_writer: a function giving the runs' writer (or None); the ROS command line injects its bag writer
    sp.set_defaults(func=cmd_sweep, run_writer=None)
    from . import cli_acoustics  # its commands use this module's helpers

    cli_acoustics.add_commands(sub)


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        args.func(args)
    except (UsageError, ValueError) as exc:
        print(f"rollnoise: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    except OSError as exc:  # an output that passed the checks but failed (disk full, ...)
        print(
            f"rollnoise: error: cannot write {exc.filename or 'the output'}: {exc.strerror}", file=sys.stderr
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
