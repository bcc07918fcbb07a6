# Tuned by workbench tune from lqr_output_ism.yaml in the study study_servos.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 804 evaluations (budget 800), stop: budget.
# Before (the design's gains): J inf, e_P 0.1091 m, e_psi 0.3316 rad, usage 1.279 (infeasible at admissibility)
# After (these gains):         J 0.06589, e_P 0.05942 m, e_psi 0.005866 rad, usage 0.6031 (feasible)
# Gains: position.alpha[0] = 2.77846, position.alpha[1] = 11.3118, position.alpha[2] = 3.14095, position.beta[0] = 0.0331974, position.beta[1] = 0.0218966, position.beta[2] = 0.108551, yaw.alpha[0] = 0.713304, yaw.beta[0] = 0.41348
# The nominal was tuned too (--nominal): position.Q[0] = 9.53291e+06 (was 1e+07), position.Q[1] = 1.50019e+06 (was 1e+07), position.Q[2] = 2.7091e+06 (was 1e+06), position.Q[3] = 12288.8 (was 10000), position.R = 6.88849 (was 1), yaw.Q[0] = 49885.7 (was 202500), yaw.Q[1] = 1570.03 (was 1125), yaw.R = 1.60508 (was 1)
# workbench verify in the study's scenario: PASS (23 of 23 checks pass)
name: lqr_output_ism_tuned
description: LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha
  = beta = 2; sliding-law gains and nominal weights tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: lqr
    Q: [9532908.356738197, 1500187.5201867411, 2709102.2356902696, 12288.8126206408]
    R: 6.888492838494358
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [2.7784584489105364, 11.311799721346826, 3.140951322625678]
      beta: [0.03319741901073241, 0.021896552892031223, 0.10855078251782994]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: lqr
    Q: [49885.7300539131, 1570.0266783466145]
    R: 1.6050773043615125
  ism:
    manifold: output
    law: {type: second_order, alpha: 0.7133038731223239, beta: 0.4134803787084689}
    disturbance_rate_bound: 1.0
