# What ArduPilot's own SITL (ArduCopter V4.7.0-dev, stock copter defaults) showed in its
# ATTITUDE stream while solo-ilc learned solo-sine over it (passes 5-9 of 10, at the
# floor): the EKF's angles nearly clean above 5 Hz (0.001 deg in 20-50 Hz), the roll and
# pitch gyro white at about 0.06 deg/s (yaw's 50x less), and a tracking error that
# differs from pass to pass, red, 0.019 deg RMS below 1 Hz and 0.008 deg in 1-5 Hz on
# roll and pitch. Not white noise on a clean vehicle: the part learning cannot remove sits
# in the band the mission flies.
# Here that part is a torque turbulence that differs every pass, sized so the simulator's
# ArduCopter loop shows the same bands under the controller the SITL flew (c 10, fixed
# lambda; sitl/conformance/attitude_stream.json holds the
# SITL's figures, tests/sitl/test_noise_stream.py holds the simulator to them).
# white-noise.yaml is the white sensor noise of the paper-loop robustness runs.
description: ArduPilot SITL's ATTITUDE stream, ArduCopter's loop, pass-to-pass turbulence
inner_loop: arducopter
firmware: "4.x"
noise:                        # white, per axis [roll, pitch, yaw]
  attitude_deg: [0.0015, 0.0012, 0.00022]
  rate_dps: [0.06, 0.06, 0.0008]
gusts:
  torque_std: [0.00026, 0.00038, 0.00057]
  tau: 0.3
