"""The ``rollnoise`` commands of the acoustics: ``passby`` (the pass-by level from the FD
prediction and/or the TD model's spectra) and ``auralise`` (the virtual microphone: a WAV file
and levels). Added to the parser by :func:`rollnoise_core.cli.add_commands`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import options, scenario_file, spectra, validate
from .cli import FS_ALIAS, Progress, _check_outputs, _finite_or_none, _scenario, _text, _write_json
from .damping import MODELS
from .scenario import CASE_NAMES
from .train import PRESETS


def cmd_passby(args):
    """Pass-by level of a train from the FD prediction and/or the TD spectra (rollnoise_core.passby)."""
    from . import passby, plots, runs, soundpower  # plots (matplotlib) only when this command runs
    from . import train as train_mod

    validate.choice("--train", args.train, train_mod.PRESETS)
    validate.choice("--route", args.route, ("fd", "td", "both"))
    distance = validate.in_range(
        "--distance", args.distance, 1.5, 300.0, "m from the track centre line (the rails are at +-0.75 m)"
    )
    height = validate.in_range("--height", args.height, -0.5, 50.0, "m above the rail head")
    centres = soundpower.check_band_range(args.f_min, args.f_max, ("--f-min", "--f-max"))
    if args.plot and Path(args.plot).suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"--plot = {args.plot!r}: must end in .png, .svg or .pdf")
    td_seconds = validate.in_range("--td-seconds", args.td_seconds, 1.0, 3600.0, "s")
    seed = options.check("seed", args.seed)
    _check_outputs(args, directories=())
    s = _scenario(args, args.case)
    trn = s.with_train(args.train).train
    s = s.replace(preload_n=trn.wheelsets[0].preload_n)  # a freight preset's own load
    mic = passby.Microphone(distance, height)
    prop = passby.Propagation(directivity=args.directivity, ground=args.ground)
    routes = {}
    if args.route in ("fd", "both"):
        bands = soundpower.fd_velocity_bands(s, centres, extended=args.extended, rigid_mass=args.rigid_mass)
        model = "extended FD" if args.extended else "FD (paper eqs. 3-5)"
        routes["fd"] = (bands, model)
    if args.route in ("td", "both"):
        bands = runs.td_velocity_bands(
            s, centres, td_seconds, args.fs_hz, seed, progress=Progress(f"TD run, {td_seconds:g} s")
        )
        routes["td"] = (
            bands,
            f"TD ({td_seconds:g} s, {args.fs_hz:g} Hz, seed {seed}; one wheelset's spectra)",
        )
    docs, results = {}, {}
    for name, (bands, model) in routes.items():
        power = soundpower.sound_power(bands, s, decay_support=args.decay_support, leff_method=args.leff)
        pb = passby.passby(power, trn, s.speed_mps, mic, prop)
        results[name] = (power, pb)
        lw = power.levels_db()
        docs[name] = {
            "case": s.name,
            "train": trn.name,
            "train_length_m": trn.length_m,
            "wheelsets": trn.n_wheelsets,
            "speed_kmh": s.speed_kmh,
            "route": name,
            "model": model,
            "rigid_mass": args.rigid_mass if name == "fd" else True,
            "microphone": {"distance_m": mic.distance_m, "height_above_rail_head_m": mic.height_m},
            "propagation": {"directivity": prop.directivity, "ground": prop.ground},
            "decay": {"support": args.decay_support, "effective_length_method": args.leff},
            **passby.spectrum_summary(pb),
            "sound_power_per_wheel_db_re_1pW": {k: lw[k] for k in ("rail", "wheel", "sleeper", "total")},
            "decay_rate_db_per_m": power.decay_db_per_m,
            "effective_length_m": power.effective_length_m,
            "rail_radiation_efficiency": power.rail_efficiency,
            "velocity_levels_db_re_1e-9_m_per_s": bands.levels_db(),
        }
    if args.route == "both":
        (p_fd, pb_fd), (p_td, pb_td) = results["fd"], results["td"]
        key = "LpAeq_Tp_dBA" if pb_fd.LpAeq_Tp_dBA is not None else "LAE_dBA"
        doc = {
            "case": s.name,
            "train": trn.name,
            "fd": docs["fd"],
            "td": docs["td"],
            "td_minus_fd": {
                key: {
                    k: getattr(pb_td, key)[k] - getattr(pb_fd, key)[k]
                    for k in (*passby.CONTRIBUTIONS, "total")
                },
                "rail_sound_power_db": soundpower.rail_power_difference_db(p_td, p_fd),
                "band_nominal_hz": spectra.nominal(centres),
            },
        }
    else:
        doc = docs[args.route]
    doc = _finite_or_none(doc)
    _write_json(args, doc)
    shown = "td" if args.route in ("td", "both") else "fd"
    pb = results[shown][1]
    if args.plot:
        what = "L_pAeq,Tp" if pb.LpAeq_Tp_dBA is not None else "L_AE (no train length)"
        plots.save_figure(
            plots.passby_figure(
                pb.centres_hz,
                pb.band_LpAeq_dBA,
                pb.LpAeq_Tp_dBA or pb.LAE_dBA,
                f"{s.name}, {trn.name}: {what} at {mic.distance_m:g} m / {mic.height_m:g} m "
                f"({docs[shown]['model'].split(';')[0]})",
                f"{what} per band [dB(A)]",
            ),
            args.plot,
        )
    for name, (_, pb) in results.items():
        head = pb.LpAeq_Tp_dBA or pb.LAE_dBA
        label = "L_pAeq,Tp" if pb.LpAeq_Tp_dBA is not None else "L_AE (no length: T_p undefined)"
        parts = ", ".join(f"{k} {head[k]:.1f}" for k in ("rail", "wheel", "sleeper"))
        where = f"{s.name} {trn.name} at {mic.distance_m:g} m / {mic.height_m:g} m"
        print(f"{where} [{name.upper()}]: {label} {head['total']:.1f} dB(A) ({parts})", file=_text(args))


def cmd_auralise(args):
    """The virtual microphone: a train passing, as a WAV file and levels (rollnoise_core.microphone)."""
    from . import microphone, passby, runs, soundpower
    from . import train as train_mod

    if args.scenario is not None:
        if args.case is not None:
            raise ValueError("--scenario and --case: give one of them (the file names its case)")
        s = scenario_file.load(args.scenario)
        if args.train is not None:
            raise ValueError("--train: the scenario file gives the train")
    else:
        s = _scenario(args, args.case or "stiff-300")
        name = args.train or "coach"
        validate.choice("--train", name, train_mod.PRESETS)
        s = s.with_train(name)
    if s.sensors or s.measurements:
        s = s.replace(sensors=(), measurements=())
    rate = (
        None
        if args.wav_rate == "native"
        else int(validate.choice("--wav-rate", args.wav_rate, ("44100", "48000")))
    )
    if Path(args.wav).suffix.lower() != ".wav":
        raise ValueError(f"--wav = {args.wav!r}: must end in .wav")
    full_scale = (
        None if args.full_scale_pa is None else validate.positive("--full-scale-pa", args.full_scale_pa, "Pa")
    )
    seconds = None if args.seconds is None else validate.in_range("--seconds", args.seconds, 0.1, 600.0, "s")
    pos = microphone.MicrophonePosition(
        validate.finite("--x", args.x, "m"),
        validate.in_range("--distance", args.distance, 0.0, 300.0, "m from the track centre line"),
        validate.in_range("--height", args.height, -0.5, 50.0, "m above the rail head"),
    )
    _check_outputs(args, files=("wav", "json"), directories=())
    rec = runs.record_passby(
        s,
        pos,
        seconds,
        fs_hz=args.fs_hz,
        seed=validate.integer("seed", args.seed, 0, 2**63 - 2),  # the far rail takes seed + 1
        rails=validate.integer("--rails", args.rails, 1, 2),
        window_m=args.window,
        f_max_hz=args.f_max,
        progress=Progress(f"auralising {s.name}"),
    )
    p = rec.pressure
    rate, clipped = microphone.write_wav(args.wav, p["pressure"], p.fs_hz, rate, full_scale)
    top = spectra.third_octave_centres(100.0, min(args.f_max, 0.4 * p.fs_hz) / 1.12)
    centres = soundpower.check_band_range(100.0, spectra.nominal(top)[-1], ("--f-min", "--f-max"))
    levels = {}
    for key, ch in (("total", "pressure"), ("rail", "pressure_rail"), ("wheel", "pressure_wheel")):
        bands, overall = microphone.band_levels(p[ch], p.fs_hz, centres, rec.window_s, p.first_sample_index)
        levels[key] = (bands, overall)
    what = "LpAeq_Tp_dBA" if rec.window_s is not None else "LAE_dBA"
    doc = {
        "case": s.name,
        "train": s.train.name if s.train is not None else "wheelset",
        "speed_kmh": s.speed_kmh,
        "microphone": {
            "x_m": pos.x_m,
            "distance_m": pos.distance_m,
            "height_above_rail_head_m": pos.height_m,
        },
        "rails": rec.stage.rails,
        "stage_rate_hz": p.fs_hz,
        "seconds": p.n_samples / p.fs_hz,
        "pass_by_window_s": rec.window_s,
        what: {k: v[1] for k, v in levels.items()},
        "band_" + what: {k: v[0] for k, v in levels.items()},
        "band_centres_hz": centres,
        "band_nominal_hz": spectra.nominal(centres),
        "A_weighting_db": passby.a_weighting_db(centres),
        "max_abs_pressure_pa": float(np.max(np.abs(p["pressure"]))) if p.n_samples else 0.0,
        "exposure_pa2s": float(np.sum(p["pressure"] ** 2) / p.fs_hz),
        "wav": {
            "path": str(args.wav),
            "rate_hz": rate,
            "format": "PCM_16" if full_scale is not None else "FLOAT",
            "calibration": (
                f"full scale = {full_scale:g} Pa"
                if full_scale is not None
                else "float samples in Pa (1.0 = 1 Pa)"
            ),
            "clipped_samples": clipped,
        },
        "rail_table_tail_energy_share": rec.stage.tail,
    }
    _write_json(args, _finite_or_none(doc))
    lv = doc[what]
    print(
        f"{s.name} at {pos.distance_m:g} m / {pos.height_m:g} m: {what.split('_')[0]} "
        f"{lv['total']:.1f} dB(A) "
        f"(rail and sleepers {lv['rail']:.1f}, wheels {lv['wheel']:.1f}); wrote {args.wav} ({rate} Hz, "
        f"{doc['wav']['calibration']})",
        file=_text(args),
    )


def add_commands(sub) -> None:
    """Add ``passby`` and ``auralise`` to the subparsers ``sub``."""
    sp = sub.add_parser("passby", help="pass-by level L_pAeq,Tp of a train (FD prediction and/or TD spectra)")
    sp.add_argument("--case", default="stiff-300", help=f"paper case, e.g. {', '.join(CASE_NAMES)}")
    sp.add_argument("--train", default="coach", help=f"train preset: {', '.join(PRESETS)}")
    sp.add_argument("--distance", type=float, default=7.5, help="microphone from the track centre [m]")
    sp.add_argument("--height", type=float, default=1.2, help="microphone above the rail head [m]")
    sp.add_argument("--f-min", type=float, default=100.0, dest="f_min", help="lowest band, nominal [Hz]")
    sp.add_argument("--f-max", type=float, default=5000.0, dest="f_max", help="highest band, nominal [Hz]")
    sp.add_argument("--directivity", default="monopole", choices=("monopole", "dipole"))
    sp.add_argument("--ground", default="reflecting", choices=("reflecting", "free-field"))
    sp.add_argument(
        "--decay-support", default="discrete", choices=("discrete", "continuous"), dest="decay_support"
    )
    sp.add_argument("--leff", default="en15461", choices=("en15461", "midspan", "bay-average"))
    sp.add_argument("--extended", action="store_true", help="extended FD: discrete rail, rotating wheel")
    sp.add_argument("--rigid-mass", action="store_true", dest="rigid_mass", help="wheel rigid-mass term")
    sp.add_argument("--damping", choices=MODELS, help="damping model (default: causal)")
    options.add_arguments(sp, ["roughness_offset_db"])
    sp.add_argument("--json", metavar="FILE", help="write results as JSON to FILE ('-': stdout)")
    sp.add_argument("--plot", help="write the stacked band figure (.png/.svg/.pdf)")
    sp.add_argument("--route", default="fd", help="fd (prediction), td (time-domain spectra) or both")
    sp.add_argument(
        "--td-seconds", type=float, default=20.0, dest="td_seconds", help="TD run after the ramp [s]"
    )
    options.add_arguments(sp, ["fs_hz", "seed"], aliases=FS_ALIAS)
    sp.set_defaults(func=cmd_passby)

    sp = sub.add_parser("auralise", help="virtual microphone: a train passing, as a WAV file and levels")
    sp.add_argument("--case", help="paper case, e.g. stiff-300 (default)")
    sp.add_argument("--scenario", help="scenario file (YAML) with its train")
    sp.add_argument("--train", help=f"train preset: {', '.join(PRESETS)} (default: coach)")
    sp.add_argument(
        "--seconds", type=float, help="recorded duration [s] (default: until the train has passed)"
    )
    sp.add_argument("--x", type=float, default=0.0, help="microphone position along the track [m]")
    sp.add_argument("--distance", type=float, default=7.5, help="microphone from the track centre [m]")
    sp.add_argument("--height", type=float, default=1.2, help="microphone above the rail head [m]")
    sp.add_argument("--wav", required=True, help="output WAV file")
    sp.add_argument(
        "--wav-rate", default="48000", dest="wav_rate", help="44100, 48000 or native (the stage rate)"
    )
    sp.add_argument(
        "--full-scale-pa",
        type=float,
        dest="full_scale_pa",
        help="16-bit PCM with this full scale [Pa] (default: float Pa)",
    )
    sp.add_argument(
        "--rails", type=int, default=2, help="simulated rails: 1 (near) or 2 (near and far, seeds s, s+1)"
    )
    sp.add_argument(
        "--window", type=float, default=30.0, help="radiating rail on each side of the microphone [m]"
    )
    options.add_arguments(sp, ["fs_hz"], aliases=FS_ALIAS)
    sp.add_argument(
        "--f-max",
        type=float,
        default=5000.0,
        dest="f_max",
        help="top of the band [Hz]; <= fs/5 halves the rate",
    )
    options.add_arguments(sp, ["seed"])  # of the near rail; the far rail's is seed + 1
    sp.add_argument("--damping", choices=MODELS, help="damping model (default: causal)")
    options.add_arguments(sp, ["roughness_offset_db"])
    sp.add_argument("--json", help="write levels as JSON ('-': stdout)")
    sp.set_defaults(func=cmd_auralise)
