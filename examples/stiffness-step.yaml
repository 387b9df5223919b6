# A coach at 160 km/h onto a stiff section (a bridge deck: pads and ballast twice as stiff)
# that starts at 50 m (support 92 on the 0.545 m sleepers) and runs 8 m; rail accelerometers
# and displacement sensors over the supports 88 (before the step) and 96 (on the section).
# Every wheelset passing x_m is a ground-truth event (stiffness_step; docs/defects.md §9).
# Run: rollnoise simulate --scenario examples/stiffness-step.yaml --seconds 2 --out step.npz
case: stiff-300
speed_kmh: 160
train: coach
sensors:
  - {name: before, x_m: 47.96}
  - {name: on_step, x_m: 52.32}
support_faults:
  - {type: stiffness_step, x_m: 50.0, factor: 2.0, length_m: 8.0}   # above about 2.7 the engine refuses these stiff pads (docs/engine.md §6)
