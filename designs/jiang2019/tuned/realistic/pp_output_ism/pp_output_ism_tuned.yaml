# Tuned by workbench tune from pp_output_ism.yaml in the study study_realistic.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 605 evaluations (budget 600), stop: budget.
# Before (the design's gains): J inf, e_P 0.368 m, e_psi 0.3521 rad, usage 1.47 (infeasible at admissibility)
# After (these gains):         J 0.2148, e_P 0.2014 m, e_psi 0.0123 rad, usage 1.097 (feasible)
# Gains: position.alpha[0] = 12.0579, position.alpha[1] = 30.1003, position.alpha[2] = 129.181, position.beta[0] = 0.133743, position.beta[1] = 0.0310715, position.beta[2] = 0.862797, yaw.alpha[0] = 2.82961, yaw.beta[0] = 0.181087
# The nominal was tuned too (--nominal; a pole knob is the magnitude, pole i = -value): position.poles[0] = 1.70899 (was 1), position.poles[1] = 0.895575 (was 4), position.poles[2] = 32.4722 (was 15), position.poles[3] = 6.705 (was 30), yaw.poles[0] = 17.8438 (was 15), yaw.poles[1] = 5.03621 (was 30)
# workbench verify in the study's scenario: PASS (18 of 19 checks pass)
name: pp_output_ism_estimated_tuned
description: PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta
  = 2 (Sec. 4.1.3); state estimator (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz);
  sliding-law gains and nominal poles tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: pole_placement
    poles: [-1.7089905258215072, -0.8955752265736572, -32.472214212550625, -6.704996629758294]
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [12.057890544679475, 30.10030546259764, 129.18110132009284]
      beta: [0.13374254287730677, 0.031071458270187258, 0.8627971486381808]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-17.843776301476645, -5.036211513595973]
  ism:
    manifold: output
    law: {type: second_order, alpha: 2.8296108146933494, beta: 0.1810872604130869}
    disturbance_rate_bound: 1.0
estimator:
  gnss: {every: 100, latency: 50, position_sigma: 0.02, velocity_sigma: 0.05}
  ahrs: {attitude_sigma: 0.0087, rate_sigma: 0.0055}
  acceleration_noise: 2.0
  disturbance_drift: 5.0
  angular_acceleration_noise: 50.0
  computation_delay: 1
