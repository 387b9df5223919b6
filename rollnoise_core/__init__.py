"""rollnoise core: railway rolling-noise physics and signal processing (no ROS).

The models, their equations and the source of every parameter value are in docs/physics.md;
the time-domain algorithm and its numerics in docs/engine.md; the defects, their ground truth
and the reference detector in docs/defects.md.

Modules, by layer (bottom up; a module imports only from its own layer and those below,
and the layer fed by chunks never imports the engine's driver: tests/test_structure.py)
------------------------------------------------------------------------------------------
The package is flat on purpose: every module is ``rollnoise_core.<name>``, one import path each,
and the layers below are checked by a test rather than implied by folders (a module that is
used by every layer, such as spectra or validate, would otherwise sit in an arbitrary one).

base: signal processing and plumbing
  validate     argument checks with one-line errors naming parameter, value and range
  _moved       old import paths of moved names, with a DeprecationWarning, for one release
  fileio       atomic_path(): every output file written whole or not at all; output-path checks
  yamlio       the YAML 1.2 loader of scenario and sweep files, with one-line errors
  cache        disk cache of built tables and models (atomic, keyed by their parameters)
  chunk        Chunk: a block of multichannel samples stamped with its first sample index
  stages       Stage: the output stages' streaming protocol (push a chunk, get chunks; a | b)
  spectra      1/3-octave bands and levels, Welch PSDs (offline and running), H1, windows
  vectfit      z-domain vector fitting: rational (pole-residue) models of sampled responses
  kernels      numba kernels of the engines: the per-sample wheel/rail/contact loops
  tablekernels numba kernels of the tables (Green's function rows) and the fixed sensors

model: the physics of the components, and the frequency-domain model
  options      the simulator's options, declared once (type, unit, range, default, help), from
               which the node parameters, CLI flags, scenario and sweep keys are generated
  damping      how a loss factor becomes a complex stiffness: hysteretic, viscous, causal fit
  wheel        modal wheel (rigid mass and modes), stationary and rotating receptances
  contact      elliptic Hertz contact: constant, linear stiffness, static compression, filter
  track        Timoshenko rail on pads, sleepers and ballast: continuous, infinite periodic and
               finite-Heckl receptances, decay rate, pinned-pinned frequency
  train        Train: the wheelsets on the rail (offsets, wheels, loads) and its presets
  roughness    1/3-octave roughness spectra, ISO 3095 limit, PSD conversions, streaming synthesis
  defects      wheel flats, rail joints, corrugation, out-of-round wheels: trajectories, ground truth
  supportfaults voided sleepers, missing fastenings, stiffness steps (definitions and checks)
  variability  support variability: a stretch of supports with drawn pad, ballast and mass factors
  sensors      trackside sensors and measurement chains (definitions; the chains' streaming block)
  scenario     Scenario (one case: track, wheel, speed, load, roughness, train) and the presets
  freqdomain   frequency-domain (TWINS-like) model: the paper's eqs. 3-5 and the extended model
  decay        track decay rate by the EN 15461 procedure on the model's transfer receptances
  radiation    radiation efficiencies of rail, sleeper and wheel
  section2d    2-D boundary elements for a rigid cross-section (checks the rail radiation)

engine: the streaming time-domain model
  greens       moving-point Green's function table of the track (the table engine's rail)
  railfit      the harmonic engine's rail: head table plus bay-harmonic pole filters, couplings
  couplingreach how far the rail couples a train's wheelsets by default, and what a reach leaves out
  railengines  the Simulator's two rail back-ends (table and harmonic) and their loops
  faultengine  support faults, variability and stiffness steps as correction points (tables, laws)
  faultpoles   the pole form of the wheels' transfers to and from those points (heads, shared poles)
  supportloop  the support-correction loop's stability, checked before a run (Nyquist criterion)
  contactinput the roughness each contact rolls over: synthesis, cross-fades, trailing wheelsets
  seenwheels   which coupling groups of a train are stepped while the trackside sensors see them
  fixedsources the sensors' view of fixed sources (support corrections): their rows blended once
  trackside    fixed trackside sensors: the rail's response at a fixed point to the moving forces
  outputstages the Simulator's output stages (trackside sensors, measurement chains) and streams
  span         Span: what one Simulator.advance produces (chunk, streams, events, positions)
  timedomain   Simulator: the streaming time-domain model; advance(n) is the one drive loop
  warmup       compiles the kernels into numba's cache once (make setup), so that processes agree

fed by chunks: acoustics and monitoring (they take chunks or spectra, never build a Simulator)
  soundpower   sound power of rail, sleepers and wheel from band velocity spectra
  passby       pass-by level L_pAeq,Tp (ISO 3095) at a trackside microphone
  mictable     the virtual microphone's rail table (pressure per unit force, by position and lag)
  microphone   virtual microphone: a streaming block, chunks of the rails in, pressure out; WAV
  cnossos      CNOSSOS-EU rolling-noise emission, an independent absolute-level check
  monitoring   the reference detector: wheel flats at a WILD site, corrugation from the axle box
  rests        where a wheelset's channels rest (wheels: seen), found the same in any chunking
  scoring      detections against the ground truth: hits and false alarms per type

runs and tools: what composes the engine with the stages, and the data tools
  runs         engine -> chunks -> radiation: far rail, microphone stream, pass-by, TD spectra
  paper        the paper's six-case comparison of both models, its figures and summary
  sweep        sweep files: a base scenario, ranges/choices/distributions over its keys, seeds;
               grid, seeded random and Latin hypercube sampling, run keys (docs/sweeps.md)
  sweeprun     ``rollnoise sweep``: the driver on dask.distributed (plan, execute, progress, lock,
               manifest) and its tasks, each run through Simulator.spans into a run writer
  runwriter    the run-writer interface of a sweep's runs and its ROS-free writer (.npz per run)
  manifest     a sweep's features (1/3-octave levels, events), content hashes, Parquet manifest
  scenario_file YAML scenario files (docs/scenarios.md)
  plots        figures (matplotlib, Agg backend), written atomically
  cli          the ``rollnoise`` command line (the ROS layer adds its commands)
data/          iso3095_2013_rail_roughness_limit.csv, the ISO 3095:2013 rail roughness limit

Conventions, stated once for the whole package (in full: docs/physics.md §1)
-----------------------------------------------------------------------------
* SI units everywhere (m, s, N, Pa, kg, Hz); names carry the unit where it helps.
* Time dependence ``exp(+i w t)``; a receptance is displacement per unit force of the body
  the force acts on, in the force's direction, so a passive point receptance has
  ``Im alpha <= 0``, a spring ``+1/K`` and a mass ``-1/(M w^2)``.
* Vertical displacements are positive *downward* (rail and wheel alike); the contact
  compression ``delta = delta0 + y_wheel - y_rail + r`` is positive when the wheel presses
  on the rail, with roughness ``r`` positive for a bump.
* PSDs are one-sided: per Hz for time signals, per cycle/m for roughness profiles
  (``mean square = integral over f >= 0``). Band levels use base-ten 1/3-octave bands and the
  references force 1 N, displacement 1e-12 m, velocity 1e-9 m/s, acceleration 1e-6 m/s^2,
  roughness 1e-6 m.
* Evidence levels of parameter values ([published], [derived], [estimate], [unverified]):
  docs/physics.md §1.1.
* ROS-facing data follow REP-103, z up: the ROS layer negates the accelerations
  (docs/physics.md §1.5, docs/ROS.md).
"""

from importlib import import_module

#: The front door, imported on first use (``import rollnoise_core`` stays cheap: the engine
#: loads numba): name -> module that defines it.
_EXPORTS = {
    "Simulator": "timedomain",
    "Span": "span",
    "Chunk": "chunk",
    "Scenario": "scenario",
    "case": "scenario",
    "paper_case": "scenario",
    "CASE_NAMES": "scenario",
    "predict": "freqdomain",
}

__all__ = sorted(_EXPORTS)
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
