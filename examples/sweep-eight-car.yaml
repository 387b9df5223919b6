# Whole-train passages for a monitoring dataset: the 8-car train of eight-car-wild.yaml past
# its WILD site and accelerometers, 10 s each (the whole train passes within 6 s), four
# roughness seeds. Its wall time with 2 workers is in docs/sweeps.md §6.
# Run: rollnoise sweep examples/sweep-eight-car.yaml --out sweeps/eight-car --workers 2
base: eight-car-wild.yaml
sampling: grid
seeds: [0, 1, 2, 3]
duration_s: 10.0
fs_hz: 25600
ramp_s: 0.5
bands_hz: [50, 5000]
level_channels: ["trackside/*"]
parameters:
  speed_kmh: {values: [200]}
