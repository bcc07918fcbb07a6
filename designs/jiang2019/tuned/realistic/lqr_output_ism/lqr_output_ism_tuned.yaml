# Tuned by workbench tune from lqr_output_ism.yaml in the study study_realistic.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 600 evaluations (budget 600), stop: budget.
# Before (the design's gains): J inf, e_P 0.7408 m, e_psi 0.3743 rad, usage 1.758 (infeasible at admissibility)
# After (these gains):         J 0.1284, e_P 0.113 m, e_psi 0.01405 rad, usage 1.34 (feasible)
# Gains: position.alpha[0] = 3.06394, position.alpha[1] = 12.6591, position.alpha[2] = 8.13261, position.beta[0] = 0.067786, position.beta[1] = 0.0428647, position.beta[2] = 0.0667634, yaw.alpha[0] = 1.1334, yaw.beta[0] = 0.0308766
# The nominal was tuned too (--nominal): position.Q[0] = 2.29747e+07 (was 1e+07), position.Q[1] = 3.35064e+06 (was 1e+07), position.Q[2] = 382032 (was 1e+06), position.Q[3] = 72759.6 (was 10000), position.R = 9.22912 (was 1), yaw.Q[0] = 239051 (was 202500), yaw.Q[1] = 3225.25 (was 1125), yaw.R = 9.98885 (was 1)
# workbench verify in the study's scenario: PASS (12 of 13 checks pass)
name: lqr_output_ism_estimated_tuned
description: LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha
  = beta = 2; state estimator (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz); sliding-law
  gains and nominal weights tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: lqr
    Q: [22974669.671374373, 3350639.971050714, 382032.39381410874, 72759.56179566604]
    R: 9.229118589920068
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [3.0639418125020237, 12.659055381231623, 8.132613045856669]
      beta: [0.06778599418396923, 0.04286470907585401, 0.06676340744049757]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: lqr
    Q: [239051.0316626101, 3225.25346069045]
    R: 9.98885352597466
  ism:
    manifold: output
    law: {type: second_order, alpha: 1.1333982505593894, beta: 0.030876556642276332}
    disturbance_rate_bound: 1.0
estimator:
  gnss: {every: 100, latency: 50, position_sigma: 0.02, velocity_sigma: 0.05}
  ahrs: {attitude_sigma: 0.0087, rate_sigma: 0.0055}
  acceleration_noise: 2.0
  disturbance_drift: 5.0
  angular_acceleration_noise: 50.0
  computation_delay: 1
