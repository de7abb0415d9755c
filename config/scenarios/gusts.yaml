# Non-repeating gusts: a torque that differs every pass (seeded by the seed and the pass
# index), which learning cannot remove, on top of section 5.2's repeating disturbance.
description: section 5.2 plus torque gusts that differ every pass
inner_loop: paper
airframe:
  inertia_mismatch: [1.2, 1.2, 1.2]
disturbance:
  torque: [-0.2, -0.2, -0.2]
  start: 10.0
gusts:
  torque_std: [0.03, 0.03, 0.015]
  tau: 0.3
params:
  ANGLE_MAX: 4500
# Wind for the path (drag acts on the airspeed): a steady 1.1 m/s from the south-east, a
# field of 0.8 m/s over 25 m that is the same at the same place every pass (learnable),
# and gusts of 0.4 m/s per axis, 2 s correlation, that differ every pass (not learnable).
wind:
  mean: [1.0, -0.5, 0.0]
  field_amplitude: 0.8
  field_wavelength: 25.0
  gust_std: 0.4
  gust_tau: 2.0
