# An 8-car passenger train (32 wheelsets, 211 m) at 200 km/h over stiff pads, past a WILD
# site of eleven sleeper cribs with shear gauges and four rail accelerometers. Wheelset 9 (the
# second axle of the third coach) carries a 40 mm flat: the reference detector is
# scored over the whole train against the ground truth (docs/defects.md).
# The rail couples the wheelsets within 10 m (coupling_reach_m: 10): each bogie, and the two
# bogies either side of a coach junction (4.9 to 9.9 m apart); the bogies of one coach, 16.5 to
# 21.5 m apart, are left out (docs/engine.md §4.6). The engine steps each such group only while
# the sensors see it (wheels: seen; docs/engine.md §4.8).
# Run: rollnoise up --scenario examples/eight-car-wild.yaml
case: stiff-300
speed_kmh: 200
train: eight-car
coupling_reach_m: 10
wheels: seen
sensors:   # cribs between the supports at 60 d ... 71 d (d = 0.545 m), gauges 20 mm from them
  - {name: crib0, x_m: 32.9725, shear_gauges_m: [32.72, 33.225]}
  - {name: crib1, x_m: 33.5175, shear_gauges_m: [33.265, 33.77]}
  - {name: crib2, x_m: 34.0625, shear_gauges_m: [33.81, 34.315]}
  - {name: crib3, x_m: 34.6075, shear_gauges_m: [34.355, 34.86]}
  - {name: crib4, x_m: 35.1525, shear_gauges_m: [34.90, 35.405]}
  - {name: crib5, x_m: 35.6975, shear_gauges_m: [35.445, 35.95]}
  - {name: crib6, x_m: 36.2425, shear_gauges_m: [35.99, 36.495]}
  - {name: crib7, x_m: 36.7875, shear_gauges_m: [36.535, 37.04]}
  - {name: crib8, x_m: 37.3325, shear_gauges_m: [37.08, 37.585]}
  - {name: crib9, x_m: 37.8775, shear_gauges_m: [37.625, 38.13]}
  - {name: crib10, x_m: 38.4225, shear_gauges_m: [38.17, 38.675]}
  - {name: acc_mid_a, x_m: 30.2475}   # 55.5 spacings: a midspan before the site
  - {name: acc_sleeper_a, x_m: 31.61}  # 58 spacings: over a support
  - {name: acc_mid_b, x_m: 40.0575}   # 73.5 spacings: a midspan after the site
  - {name: acc_sleeper_b, x_m: 41.42}  # 76 spacings: over a support
defects:
  - {type: wheel_flat, wheelset: 9, length_m: 0.04, angle_rad: 1.0}
