# Tuned by workbench tune from hinf_output_ism.yaml in the study study.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound
# Optimiser: cma-es, seed 0, 240 evaluations (budget 240), stop: budget.
# Before (the design's gains): J inf, e_P 0.3896 m, e_psi 2.698e-06 rad, usage 0.7257 (infeasible at admissibility)
# After (these gains):         J 0.0873, e_P 0.08699 m, e_psi 7.959e-06 rad, usage 0.3077 (feasible)
# Gains: position.alpha[0] = 2.92032, position.alpha[1] = 15.6856, position.alpha[2] = 31.0013, position.beta[0] = 0.204939, position.beta[1] = 0.0201074, position.beta[2] = 0.0797791, yaw.alpha[0] = 0.478324, yaw.beta[0] = 0.238186
# workbench verify in the study's scenario: PASS (24 of 25 checks pass)
name: hinf_output_ism_tuned
description: H-infinity (gamma = 91.124) + output ISM, alpha = beta = 2; sliding-law
  gains tuned by workbench tune
airframe: ../../../../../models/jiang2019.yaml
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
      alpha: [2.920315480692809, 15.685598500414534, 31.00134177131803]
      beta: [0.20493892563104657, 0.02010741700784224, 0.0797790988325027]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-15, -30]
  ism:
    manifold: output
    law: {type: second_order, alpha: 0.47832391063736446, beta: 0.23818623108855172}
    disturbance_rate_bound: 1.0
