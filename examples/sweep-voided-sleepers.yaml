# A voided-sleeper dataset (docs/defects.md §9): the coach of voided-sleeper.yaml over its three
# voided sleepers (supports 80-82), each with its own gap from a Latin hypercube over 0-2 mm,
# at a speed from 80 to 160 km/h, a new roughness seed per run: 200 passages of 3 s. The
# manifest's ground_truth and detections columns hold every wheelset passage over a void (with
# its gap) and every voided_sleeper detection, so the detection rate against gap and speed is
# one groupby away (docs/sweeps.md).
# Run: rollnoise sweep examples/sweep-voided-sleepers.yaml --out sweeps/voided
base: voided-sleeper.yaml
sampling: lhs
runs: 200
sample_seed: 1
seeds: {start: 0, per_run: true}
duration_s: 3.0
fs_hz: 25600
ramp_s: 0.5
bands_hz: [50, 5000]
parameters:
  speed_kmh: {range: [80, 160]}
  support_faults[0].gap_m: {range: [0.0, 2.0e-3]}
  support_faults[1].gap_m: {range: [0.0, 2.0e-3]}
  support_faults[2].gap_m: {range: [0.0, 2.0e-3]}
