# Tuned by workbench tune from lqr_output_ism.yaml in the study study.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound
# Optimiser: cma-es, seed 0, 240 evaluations (budget 240), stop: budget.
# Before (the design's gains): J inf, e_P 0.09373 m, e_psi 4.428e-06 rad, usage 0.7798 (infeasible at admissibility)
# After (these gains):         J 0.03863, e_P 0.03793 m, e_psi 2.159e-05 rad, usage 0.6819 (feasible)
# Gains: position.alpha[0] = 1.26567, position.alpha[1] = 11.0845, position.alpha[2] = 1.09744, position.beta[0] = 0.0214039, position.beta[1] = 0.0200545, position.beta[2] = 0.0654104, yaw.alpha[0] = 1.1882, yaw.beta[0] = 0.153733
# workbench verify in the study's scenario: PASS (23 of 23 checks pass)
name: lqr_output_ism_tuned
description: LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha
  = beta = 2; sliding-law gains tuned by workbench tune
airframe: ../../../../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal:
    method: lqr
    Q: [10000000.0, 10000000.0, 1000000.0, 10000.0]
    R: 1
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [1.2656721990254924, 11.084505170193752, 1.0974389506576359]
      beta: [0.021403906961104453, 0.020054515258382723, 0.06541043719398527]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: lqr
    Q: [202500, 1125]
    R: 1
  ism:
    manifold: output
    law: {type: second_order, alpha: 1.1882023059916287, beta: 0.1537329741025651}
    disturbance_rate_bound: 1.0
