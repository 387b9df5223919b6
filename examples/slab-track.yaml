# A coach at 160 km/h on slab track: 60E1 rail in fastenings every 0.65 m on a rigid concrete
# slab (no sleeper, no ballast: track.form slab). The fastening's pad is given as a datasheet
# gives it: static stiffness, and dynamic stiffness at the 20 Hz of the low-frequency test
# (EN 13146-9); the model holds the static value at DC and the dynamic one at 20 Hz
# (docs/physics.md §3.5). A rail accelerometer at a midspan and one over a fastening.
# The pad values are typical of a resilient slab-track fastening [estimate], not one product's.
# Run: rollnoise simulate --scenario examples/slab-track.yaml --seconds 3 --out slab.npz
case: stiff-300
speed_kmh: 160
train: coach
track:
  form: slab
  rail: 60E1
  spacing_m: 0.65
  pad: {static_stiffness_npm: 2.2e7, dynamic_stiffness_npm: 3.3e7, test_frequency_hz: 20, loss_factor: 0.2}
sensors:
  - {name: midspan, x_m: 32.825}    # 50.5 spacings
  - {name: fastening, x_m: 33.15}   # 51 spacings: over a fastening
