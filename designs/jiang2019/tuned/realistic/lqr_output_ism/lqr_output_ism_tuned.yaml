# Tuned by workbench tune from lqr_output_ism.yaml in the study study_realistic.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 600 evaluations (budget 600), stop: budget.
# Before (the design's gains): J inf, e_P 0.7408 m, e_psi 0.3743 rad, usage 1.758 (infeasible at admissibility)
# After (these gains):         J 0.2094, e_P 0.1703 m, e_psi 0.03811 rad, usage 1.058 (feasible)
# Gains: position.alpha[0] = 2.099, position.alpha[1] = 7.56678, position.alpha[2] = 41.7784, position.beta[0] = 0.0813228, position.beta[1] = 0.0311761, position.beta[2] = 0.0989468, yaw.alpha[0] = 0.357205, yaw.beta[0] = 0.0649823
# The nominal was tuned too (--nominal): position.Q[0] = 7.32929e+06 (was 1e+07), position.Q[1] = 5.11328e+06 (was 1e+07), position.Q[2] = 302428 (was 1e+06), position.Q[3] = 89455.3 (was 10000), position.R = 9.88451 (was 1), yaw.Q[0] = 32441.3 (was 202500), yaw.Q[1] = 5417.13 (was 1125), yaw.R = 6.50609 (was 1)
# workbench verify in the study's scenario: PASS (18 of 19 checks pass)
name: lqr_output_ism_estimated_tuned
description: LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha
  = beta = 2; state estimator (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz); sliding-law
  gains and nominal weights tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: lqr
    Q: [7329290.47645983, 5113277.709448332, 302428.44037127314, 89455.30013675698]
    R: 9.884507007567684
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [2.0989996038979464, 7.566775657225215, 41.778444852282504]
      beta: [0.08132275230038666, 0.03117612147464538, 0.0989467559109427]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: lqr
    Q: [32441.314532771703, 5417.132359975963]
    R: 6.506088684390024
  ism:
    manifold: output
    law: {type: second_order, alpha: 0.3572051585001485, beta: 0.06498234332332342}
    disturbance_rate_bound: 1.0
estimator:
  gnss: {every: 100, latency: 50, position_sigma: 0.02, velocity_sigma: 0.05}
  ahrs: {attitude_sigma: 0.0087, rate_sigma: 0.0055}
  acceleration_noise: 2.0
  disturbance_drift: 5.0
  angular_acceleration_noise: 50.0
  computation_delay: 1
