# Tuned by workbench tune from hinf_output_ism.yaml in the study study_realistic.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 400 evaluations (budget 400), stop: budget.
# Before (the design's gains): J inf, e_P 0.4744 m, e_psi 0.3913 rad, usage 1.223 (infeasible at admissibility)
# After (these gains):         J 0.1647, e_P 0.1532 m, e_psi 0.01051 rad, usage 0.9498 (feasible)
# Gains: position.alpha[0] = 1.20734, position.alpha[1] = 4.32121, position.alpha[2] = 9.09886, position.beta[0] = 0.49811, position.beta[1] = 0.0229465, position.beta[2] = 0.159883, yaw.alpha[0] = 0.219429, yaw.beta[0] = 0.0345303
# workbench verify in the study's scenario: PASS (19 of 21 checks pass)
name: hinf_output_ism_estimated_tuned
description: H-infinity (gamma = 91.124) + output ISM, alpha = beta = 2; state estimator
  (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz); sliding-law gains tuned by workbench
  tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: hinf
    Q: [100, 100, 50, 30]
    R: 1
    gamma: 91.124
    disturbance: unmatched
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [1.2073440223085499, 4.321214719401581, 9.098860598797378]
      beta: [0.498109550389592, 0.02294653699937931, 0.15988329675288945]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-15, -30]
  ism:
    manifold: output
    law: {type: second_order, alpha: 0.21942907879352172, beta: 0.034530332778143345}
    disturbance_rate_bound: 1.0
estimator:
  gnss: {every: 100, latency: 50, position_sigma: 0.02, velocity_sigma: 0.05}
  ahrs: {attitude_sigma: 0.0087, rate_sigma: 0.0055}
  acceleration_noise: 2.0
  disturbance_drift: 5.0
  angular_acceleration_noise: 50.0
  computation_delay: 1
