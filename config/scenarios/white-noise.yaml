# Sensor noise: the vehicle's loops and its telemetry see the same noisy measurement, so
# the cascade equations still hold sample by sample. Paper inner loop, as in paper-5.2.
description: white sensor noise on attitude, rates and position (paper inner loop)
inner_loop: paper
noise:
  attitude_deg: 0.1
  rate_dps: 0.5
  position_m: 0.05
  velocity_ms: 0.02
