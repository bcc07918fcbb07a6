# Tuned by workbench tune from pp_output_ism.yaml in the study study_realistic.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 605 evaluations (budget 600), stop: budget.
# Before (the design's gains): J inf, e_P 0.368 m, e_psi 0.3521 rad, usage 1.47 (infeasible at admissibility)
# After (these gains):         J 0.1817, e_P 0.1258 m, e_psi 0.05475 rad, usage 1.174 (feasible)
# Gains: position.alpha[0] = 9.08052, position.alpha[1] = 61.5933, position.alpha[2] = 26.1351, position.beta[0] = 0.0565655, position.beta[1] = 0.055725, position.beta[2] = 0.0288709, yaw.alpha[0] = 0.17436, yaw.beta[0] = 0.0211806
# The nominal was tuned too (--nominal; a pole knob is the magnitude, pole i = -value): position.poles[0] = 1.46049 (was 1), position.poles[1] = 2.33145 (was 4), position.poles[2] = 17.8682 (was 15), position.poles[3] = 8.19435 (was 30), yaw.poles[0] = 16.2313 (was 15), yaw.poles[1] = 6.01572 (was 30)
# workbench verify in the study's scenario: PASS (12 of 13 checks pass)
name: pp_output_ism_estimated_tuned
description: PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta
  = 2 (Sec. 4.1.3); state estimator (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz);
  sliding-law gains and nominal poles tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: pole_placement
    poles: [-1.4604857992362705, -2.3314528941708423, -17.868186931441194, -8.194353811769673]
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [9.080516882426483, 61.59325733448629, 26.13513137988321]
      beta: [0.056565516029939165, 0.05572503631679257, 0.028870866176323277]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-16.231329599536625, -6.01572351115248]
  ism:
    manifold: output
    law: {type: second_order, alpha: 0.17435992401568087, beta: 0.021180554982364687}
    disturbance_rate_bound: 1.0
estimator:
  gnss: {every: 100, latency: 50, position_sigma: 0.02, velocity_sigma: 0.05}
  ahrs: {attitude_sigma: 0.0087, rate_sigma: 0.0055}
  acceleration_noise: 2.0
  disturbance_drift: 5.0
  angular_acceleration_noise: 50.0
  computation_delay: 1
