# solo-ilc: the vehicle and the controller. Loaded by solo_ilc.config.load_config; unknown
# keys, wrong types and out-of-range values are refused with this file's name and the key.

vehicle:                      # Table 1 of Nguyen, Phung & Ha (2021): the 3DR Solo
  mass: 1.5                   # kg
  arm_length: 0.205           # m, rotor to CoG (l in eqs. (29)-(32))
  gravity: 9.81               # m/s^2
  inertia: [9.1e-3, 16.4e-3, 24.1e-3]   # Ixx, Iyy, Izz, kg m^2
  # Not in the paper. The Solo's 880 Kv motors with 10x4.5 props on 4S make about 870 g
  # (8.5 N) each at full throttle: thrust-to-weight 2.3 at 1.5 kg. Cross-check: ArduPilot's
  # Tools/Frame_params/Solo_Copter-4.param sets ACRO_THR_MID 0.4 with MOT_THST_EXPO 0.8
  # (thrust-linearised throttle), i.e. hover near 40 % of full thrust, T/W about 2.5
  # (9.2 N a motor): 8.5 N is the conservative end (a Solo with gimbal and camera is
  # heavier still). beta is the propeller torque-to-thrust ratio of a 10" prop (about
  # 0.016 m, from C_P / (2 pi C_T) D with C_P/C_T about 0.4 for a 10x4.5). With hover at
  # 3.68 N a motor, solo_ilc.config.VehicleConfig.torque_limits gives 1.508, 1.508 and
  # 0.235 N m: the yaw limit is below the 0.2 N m of eq. (63) plus the 0.10 N m that
  # eq. (62)'s yaw acceleration needs, so the paper's yaw scenario is infeasible on a Solo.
  motor_max_thrust: 8.5       # N per motor
  yaw_moment_coefficient: 0.016   # m (beta of eq. (32))

inner_loop:                   # PID of eq. (53) ("paper" inner-loop profile); the paper gives
  # no gains. Chosen per axis as kp = I wn^2, kd = 2 zeta wn I, ki = kp / 2 with
  # wn = 15 rad/s, zeta = 1: a well-damped loop at dt = 0.01 s. ILSMC cancels the PID
  # through D and H of eqs. (55)-(57), so these matter only through noise and mismatch.
  kp: [2.05, 3.69, 5.42]
  ki: [1.02, 1.85, 2.71]
  kd: [0.273, 0.492, 0.723]

controller:                   # Table 2, plus what the paper leaves open
  dt: 0.01                    # s, outer-loop sample time (the simulator's ATTITUDE period)
  c: [50.0, 50.0, 20.0]       # 1/s, sliding surface slope, eq. (3)
  mu: 10.0                    # 1/s, eq. (9)
  lambda: 0.9                 # learning rate, eq. (60)
  inertia_scale: [1.0, 1.0, 1.0]   # the controller's I_hat / I (the paper's eq. (64): 1.2)
  inertia_uncertainty: 0.2    # allow for |I_hat/I - scale| of this much when warning
  u_ilc_limit: 0.5236         # rad (30 deg): saturation of the learned term per axis
  learning_lead: 0            # samples of phase lead in the learning update

# ---- the companion service (solo-ilc fly): solo_ilc/link/config.py, solo_ilc/service/settings.py.
# Every duration is in vehicle seconds (the link measures them on the vehicle's clock).

link:                         # docs/link.md; everything else keeps LinkConfig's defaults
  sysid: 255                  # our MAVLink identity (SYSID_MYGCS of a Solo is 255)
  compid: 191                 # MAV_COMP_ID_ONBOARD_COMPUTER
  heartbeat_timeout_s: 3.0    # the vehicle counts as lost after this silence

safety:
  lean_limit_deg: null        # per-axis lean limit on every target; null: ANGLE_MAX (may only tighten)
  link_loss_s: 0.3            # no ATTITUDE this long in a pass: the pass ends (GUID_TIMEOUT is 3 s)
  link_recovery_s: 10.0       # after a link loss, wait this long for the vehicle before giving up
  safe_mode: LOITER           # what the service commands when it ends a pass itself
  max_path_error_m: 20.0      # a waypoint pass this far from its plan ends at once (pass 0 of
                              # circle-climb, unlearned, strays 16.1 m: position is open loop)
  min_altitude_m: 1.5         # m above home: a pass below this ends at once
  # A pass whose attitude stays this far from the reference (deg, roll/pitch/yaw) this long
  # ends at once: an outer loop gone unstable over a loop its model got wrong (ArduPilot's
  # SITL spun 180 deg in yaw at c 20, mu 10 with a margin check that passed). The shipped
  # missions' unlearned first pass stays under 0.5 deg, ArduCopter alone under 3.3.
  max_attitude_error_deg: [20.0, 20.0, 45.0]
  max_attitude_error_s: 0.2

preflight:                    # a vehicle that is not ready yet (its start-up: IMU, EKF, GPS, home)
  ready_timeout_s: 120.0      # mode change, arming and take-off wait this long for refusals that clear
  retry_s: 2.0                # between asking again while the vehicle is not ready
  status_rate_hz: 2.0         # SYS_STATUS, EKF_STATUS_REPORT, GPS_RAW_INT while waiting

fly:
  pass_mode: GUIDED           # GUIDED: no mode change between the reset and the pass
  position_rate_hz: 10.0      # LOCAL/GLOBAL_POSITION streams for the reset
  heartbeat_rate_hz: 10.0     # ArduCopter tells a disarm only in its next heartbeat (1 Hz):
                              # asked faster, a pass ends within 0.1 s of one, not 1 s
  # Same initial condition every pass (ILC needs it): the start point, then settled this
  # tightly for settle_s. The residual initial error is the floor ITAE learns down to; in
  # wind a real Solo needs looser values (and the floor rises with them).
  reset_tolerance_m: 0.3
  # m/s. A start velocity v0 carries through the open-loop pass as about v0 / drag of path
  # error (drag 0.25 1/s: 0.2 m at 0.05 m/s), and differs pass to pass, so learning cannot
  # take it out. The shipped formation's error at pass 9, 20x asked: 81x, 37x, 33x, 26x at
  # 0.05; 55x, 60x at 0.02; 61x, 68x at 0.01, for 1-2 s more reset per pass than at 0.05.
  settle_speed: 0.02
  settle_lean_deg: 0.1
  settle_rate_dps: 0.3
  settle_yaw_deg: 0.2
  settle_s: 1.0
  reset_timeout_s: 180.0
  stop_itae: null             # Remark 2: [roll, pitch, yaw] ITAE (deg s^2) at which learning stops
  divergence_ratio: 1.5       # a pass's ITAE beyond 1.5x the first's: learning diverges, stop
  divergence_floor: 1.0       # deg s^2: a pass tracking better than this is not judged by the ratio
  learn_aborted: false        # an aborted pass is logged and marked, not learned from
  learn_path: true            # a waypoint mission learns its flown path too (path:)

arducopter:                   # learning over ArduCopter's own loop: overrides of controller:
  # The paper's c = 50, mu = 10, lambda = 0.9 diverge over ArduCopter's cascade (its lag
  # pushes |1 - lambda T/G| past 1 at high frequency); these contract on the identified
  # loop (margin max |Q (1 - lambda T/G)| about 0.33) and are checked before the first
  # pass. Flown on the simulator, 10 passes of missions/solo-sine.yaml at dt 0.01: roll
  # 35.1 -> 0.111, pitch 26.9 -> 0.079 deg s^2 at c 10 (c 5, mu 2, lambda 0.5 with gyro
  # rates: 107 -> 4.2, 82.6 -> 4.05); at dt 0.02 about the same (docs: README, fly).
  # Roll and pitch slide at c 20: what differs from pass to pass (no feedforward can
  # learn it) is the floor, and a steeper surface rejects it within the pass. On
  # ArduPilot's SITL (stock copter defaults, solo-sine) the floor halved: pass 9 roll 4.11
  # -> 1.6 deg s^2 (ArduCopter alone 370). Yaw stays at 10: at c 20, mu 10 over a yaw loop
  # modelled from the vehicle's parameters the SITL spun 180 deg (safety.max_attitude_*).
  c: [20.0, 20.0, 10.0]
  mu: 5.0
  lambda: 0.7
  qfilter_hz: 2.0             # zero-phase Q-filter on u_ilc
  # A pass's first and last samples: filtfilt's odd extension leaves them raw, and under
  # sensor noise the learned roll/pitch term walked to its 30 deg limit there within a
  # few passes; Gustafsson's ends alone still let the differenced angles' noise in (up to
  # 4.1 deg there, growing); tapered (those, and the step faded over 0.2 s at 2 Hz) keeps
  # the ends at the middle's 0.2 deg, at the same still-air result (docs/robustness.md).
  qfilter_edges: tapered
  # Each pass learns lambda times the share of its S the last pass predicts (the Kalman
  # gain of stochastic ILC, control/noise_gain.py): in still air that share stays near 1
  # (solo-sine, pass 9: 0.095 deg s^2 either way); at the floor on ArduPilot's SITL the
  # pass-to-pass noise sits in the band the mission flies, and a fixed lambda learns it in.
  learning_gain: noise-adaptive
  learning_lead: 0
  rates: difference           # S from the angles' forward difference, not the gyro
  # An axis whose reference does not move (the held yaw of solo-sine) learns only the
  # roll/pitch coupling, which is deterministic and slow (DC and twice the sines'
  # frequency), gently: its S is mostly noise. Frozen, the held yaw gets 2.7 % worse in
  # still air (1.294 -> 1.329); learned like the others it gains 24x there but gets
  # 2.1 % worse under the `noise` scenario; filtered as here, 1.294 -> 0.462 in still
  # air, and under noise within frozen's own spread (passes 1-9: 16.39 vs 16.32 deg s^2,
  # 10 seeds, seed-to-seed 0.15; docs/robustness.md, Still axes).
  learn_axes: filtered
  still_lambda: 0.2           # at most lambda, and
  still_qfilter_hz: 1.5       # at most qfilter_hz: the margin checked at those holds
  excitation_lean_deg: 4.0    # the identification multisine flown before the first pass
  excitation_yaw_deg: 2.0
  excitation_s: 20.0
  predict_delay: true         # aim targets at the sample they reach the vehicle (a late link)

path:                         # learning a waypoint mission's flown path (fly.learn_path)
  # Between passes, a correction to the planned acceleration (roll and pitch re-derived by
  # flatness) and to the climb rate, from the flown velocity against the plan: the model
  # inverse of a point mass with drag, the drag identified from the first pass. Checked
  # before the second pass: |Q (1 - lambda G D/D_hat)| < 1 over the identified attitude
  # loop and the drag's uncertainty (0.64 on the simulator). figure-eight, still air:
  # path RMS 6.00 -> 0.032 m in 8 updates (circle-climb 10.07 -> 0.047 m).
  lambda: 0.5
  qfilter_hz: 0.5             # zero-phase Q on the correction
  climb_lambda: 0.5
  accel_limit: 2.5            # m/s^2: the largest horizontal correction (about 14 deg of lean)
  climb_limit: 1.0            # m/s
  drag_uncertainty: 0.5       # the margin holds for a drag half or 1.5 times the identified
  min_speed: 0.5              # m/s: a pass slower than this cannot show drag (refused)
