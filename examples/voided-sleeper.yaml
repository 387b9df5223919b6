# A coach at 120 km/h over three voided (hanging) sleepers in a row, supports 80-82 at 80 d ...
# 82 d (d = 0.545 m: 43.6-44.69 m), each 1 mm above its ballast: the rail carries the sleeper
# until the gap closes under a wheel. Four rail displacement sensors (over the healthy support
# 78, the voided 80 and 81, the healthy 84) and a WILD site of four cribs further on
# (supports 100-104). Every wheelset passing a voided sleeper is a ground-truth event
# (voided_sleeper: support, wheelset, sample, x; docs/defects.md §6).
# Run: rollnoise simulate --scenario examples/voided-sleeper.yaml --seconds 3 --out voided.npz
# (the first run builds the sensor and fault tables, a few minutes; later runs load them)
case: stiff-300
speed_kmh: 120
train: coach
sensors:   # over supports, and cribs with gauges 20 mm from the supports
  - {name: s78, x_m: 42.51}
  - {name: s80, x_m: 43.6}
  - {name: s81, x_m: 44.145}
  - {name: s84, x_m: 45.78}
  - {name: crib0, x_m: 54.7725, shear_gauges_m: [54.52, 55.025]}
  - {name: crib1, x_m: 55.3175, shear_gauges_m: [55.065, 55.57]}
  - {name: crib2, x_m: 55.8625, shear_gauges_m: [55.61, 56.115]}
  - {name: crib3, x_m: 56.4075, shear_gauges_m: [56.155, 56.66]}
support_faults:
  - {type: voided_sleeper, support: 80, gap_m: 1.0e-3}
  - {type: voided_sleeper, support: 81, gap_m: 1.0e-3}
  - {type: voided_sleeper, support: 82, gap_m: 1.0e-3}
