# Tuned by workbench tune from pp_output_ism.yaml in the study study.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 605 evaluations (budget 600), stop: budget.
# Before (the design's gains): J inf, e_P 0.2241 m, e_psi 3.504e-06 rad, usage 0.7678 (infeasible at admissibility)
# After (these gains):         J 0.01219, e_P 0.009908 m, e_psi 5.63e-05 rad, usage 2.23 (feasible)
# Gains: position.alpha[0] = 0.371454, position.alpha[1] = 0.323932, position.alpha[2] = 2.83233, position.beta[0] = 0.0292474, position.beta[1] = 0.0200001, position.beta[2] = 0.115918, yaw.alpha[0] = 1.11294, yaw.beta[0] = 0.139458
# The nominal was tuned too (--nominal; a pole knob is the magnitude, pole i = -value): position.poles[0] = 5.97871 (was 1), position.poles[1] = 5.42231 (was 4), position.poles[2] = 81.113 (was 15), position.poles[3] = 14.8755 (was 30), yaw.poles[0] = 85.5667 (was 15), yaw.poles[1] = 23.5267 (was 30)
# workbench verify in the study's scenario: PASS (23 of 23 checks pass)
name: pp_output_ism_tuned
description: PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta
  = 2 (Sec. 4.1.3); sliding-law gains and nominal poles tuned by workbench tune
airframe: ../../../../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal:
    method: pole_placement
    poles: [-5.978713032806912, -5.4223125765034155, -81.11303040977924, -14.875534520376103]
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [0.37145350298135954, 0.3239319284969539, 2.8323345277066494]
      beta: [0.02924740350787112, 0.020000083624014627, 0.11591774012255215]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-85.56670668725017, -23.526675326309263]
  ism:
    manifold: output
    law: {type: second_order, alpha: 1.112944304062878, beta: 0.13945794162454095}
    disturbance_rate_bound: 1.0
