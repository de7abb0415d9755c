# Figure 7 of Nguyen, Phung & Ha (2021) as a sweep: eq. (62)'s reference in section 5.2's
# world (eq. (63)'s disturbance from t = 10 s, eq. (64)'s 1.2x inertia error) over the
# paper's PID (53), Table 2's gains, lambda from 0.3 to 1.5; 10 passes each. The message:
# every lambda converges, 0.9 fastest. Unlike `solo-ilc paper` (the control core alone)
# this flies the simulator's vehicle: take-off, the reset to the start, float32 samples.
name: figure7
base:
  mission: ../paper-eq62.yaml
  scenario: paper-5.2
  inner_loop: paper
axes:
  - {key: config.controller.lambda, values: [0.3, 0.6, 0.9, 1.2, 1.5]}
seeds: [0]
passes: 10
