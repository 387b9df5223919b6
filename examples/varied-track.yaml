# The coach of voided-sleeper.yaml at 120 km/h over one voided sleeper (support 81, 1 mm gap)
# on track whose supports differ: the 20 supports 72-91 around the sensors vary (pad and
# ballast stiffness CoV 0.2, sleeper mass 0.05, correlation length 1 m, seed 1; docs/defects.md
# §9.3). The drawn factors are in the scenario (support_variability.drawn), so the bag's
# scenario message and the sweep manifest carry them. Four rail displacement sensors over the
# supports 78, 80, 81 and 84, as in the voided-sleeper example.
# Run: rollnoise simulate --scenario examples/varied-track.yaml --seconds 3 --out varied.npz
# (about real time: every varied support is a correction point, docs/engine.md §6)
case: stiff-300
speed_kmh: 120
train: coach
track:
  variability: {first_support: 72, n_supports: 20, cov_pad: 0.2, cov_ballast: 0.2,
                cov_sleeper_mass: 0.05, correlation_length_m: 1.0, seed: 1}
sensors:
  - {name: s78, x_m: 42.51}
  - {name: s80, x_m: 43.6}
  - {name: s81, x_m: 44.145}
  - {name: s84, x_m: 45.78}
support_faults:
  - {type: voided_sleeper, support: 81, gap_m: 1.0e-3}
