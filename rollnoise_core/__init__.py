"""rollnoise core: railway rolling-noise physics and signal processing (no ROS).

The models, their equations and the source of every parameter value are in docs/physics.md;
the time-domain algorithm and its numerics in docs/engine.md; the defects, their ground truth
and the reference detector in docs/defects.md.

Modules
-------
scenario     Scenario (one case: track, wheel, speed, load, roughness, train) and the presets
train        Train: the wheelsets on the rail (offsets, wheels, loads) and its presets
track        Timoshenko rail on pads, sleepers and ballast: continuous, infinite periodic and
             finite-Heckl receptances, decay rate, pinned-pinned frequency
damping      how a loss factor becomes a complex stiffness: hysteretic, viscous, causal fit
wheel        modal wheel (rigid mass and modes), stationary and rotating receptances
contact      elliptic Hertz contact: constant, linear stiffness, static compression, filter
roughness    1/3-octave roughness spectra, ISO 3095 limit, PSD conversions, streaming synthesis
defects      wheel flats, rail joints, corrugation, out-of-round wheels: trajectories, ground truth
monitoring   the reference detector: wheel flats at a WILD site, corrugation from the axle box
spectra      1/3-octave bands and levels, Welch PSDs (offline and running), H1 estimate
freqdomain   frequency-domain (TWINS-like) model: the paper's eqs. 3-5 and the extended model
greens       moving-point Green's function table of the track (the table engine's rail)
vectfit      z-domain vector fitting: rational (pole-residue) models of sampled responses
railfit      the harmonic engine's rail: head table plus bay-harmonic pole filters, couplings
cache        disk cache of built tables and models (atomic, keyed by their parameters)
kernels      numba kernels: table rows and the per-sample wheel/rail/contact loops
warmup       compiles the kernels into numba's cache once (make setup), so that processes agree
timedomain   Simulator: the streaming time-domain model (harmonic and table engines)
chunk        Chunk: a block of multichannel samples stamped with its first sample index
decay        track decay rate by the EN 15461 procedure on the model's transfer receptances
radiation    radiation efficiencies of rail, sleeper and wheel
section2d    2-D boundary elements for a rigid cross-section (checks the rail radiation)
soundpower   sound power of rail, sleepers and wheel from band velocity spectra
passby       pass-by level L_pAeq,Tp (ISO 3095) at a trackside microphone
microphone   virtual microphone: pressure over time from moving wheels and the rail line, WAV
cnossos      CNOSSOS-EU rolling-noise emission, an independent absolute-level check
paper        the paper's six-case comparison of both models, its figures and summary
plots        figures (matplotlib, Agg backend), written atomically
sweep        sweep files: a base scenario, ranges/choices/distributions over its keys, seeds;
             grid, seeded random and Latin hypercube sampling, run keys (docs/sweeps.md)
sweeprun     ``rollnoise sweep``: the driver on dask.distributed (plan, execute, progress, lock,
             manifest) and its tasks, each run through Simulator.spans into a run writer
runwriter    the run-writer interface of a sweep's runs and its ROS-free writer (.npz per run)
manifest     a sweep's features (1/3-octave levels, events), content hashes, Parquet manifest
cli          the ``rollnoise`` command line (ROS commands imported lazily)
fileio       atomic file output and output-path checks
yamlio       the YAML 1.2 loader of scenario and sweep files, with one-line errors
validate     argument checks with one-line errors naming parameter, value and range
data/        iso3095_2013_rail_roughness_limit.csv, the ISO 3095:2013 rail roughness limit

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

from .scenario import CASE_NAMES, Scenario, case, paper_case

__all__ = ["Scenario", "paper_case", "case", "CASE_NAMES"]
__version__ = "0.1.0"
