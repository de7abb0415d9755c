# Where learning stops contracting over ArduCopter's own 400 Hz cascade, and whether the
# margin check (identification.check, run before every first pass) says so beforehand:
# the arducopter profile's lambda against mu (c 10, Q 2 Hz as shipped), missions/solo-sine
# in still air, 8 passes each. `solo-ilc sweep report` draws the final ITAE, the passes to
# 10x / 100x and the boundary (contracted or not) against the check's verdict, counting
# its false accepts (a bug: reported loudly) and false refusals (conservatism).
name: lambda-mu
base:
  mission: ../solo-sine.yaml
  scenario: nominal
  inner_loop: arducopter
axes:
  - {key: config.arducopter.lambda, values: [0.3, 0.7, 1.1, 1.5, 1.9]}
  - {key: config.arducopter.mu, values: [2.0, 5.0, 10.0, 20.0]}
seeds: [0]
passes: 8
report: {x: config.arducopter.lambda, y: config.arducopter.mu}
