# ArduCopter's start-up as its 4.7 SITL shows it (issue 11, docs/conformance.md): 41.6 s
# from boot until its EKF uses the GPS and it arms in GUIDED. Until then arming is refused with ArduCopter's own
# texts ("Arm: Accels inconsistent", "Arm: AHRS: waiting for home", "Arm: Gyros
# inconsistent", "Arm: Need Position Estimate"), SYS_STATUS's pre-arm bit is
# unhealthy, EKF_STATUS_REPORT goes from not aligned to navigating, GPS_RAW_INT to a 3D
# fix, and HOME_POSITION comes once home is set (sitl/vehicle/boot.py). In lockstep the
# wait costs little wall time; in real time, all of it.
description: ArduCopter's start-up, 41.6 s before it will arm
inner_loop: arducopter
boot:
  ready_s: 41.6
