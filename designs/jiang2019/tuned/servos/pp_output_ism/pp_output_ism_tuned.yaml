# Tuned by workbench tune from pp_output_ism.yaml in the study study_servos.yaml.
# Objective (minimised): mean over the nominal scenario and 0 Monte Carlo draw(s) of
#   J = e_P + 1 m/rad * e_psi + 0.001 m * sum_j rms_rate_j / R_j
#   (windowed RMS position and yaw errors; R_j the servo rate limit, else 10 rad/s).
# Hard constraints of every candidate: Theorem 1 with C_d and a margin (alpha - beta^2/2 - ||(G B_d)_i|| C_d > 0.05), the layer loop gain < 2, no divergence and actuation = ok in every scenario; the result passes the whole of workbench verify.
# C_d used: the design's disturbance_rate_bound: position 1, yaw 1
# Optimiser: cma-es, seed 0, 803 evaluations (budget 800), stop: budget.
# Before (the design's gains): J inf, e_P 0.2902 m, e_psi 0.3869 rad, usage 1.247 (infeasible at admissibility)
# After (these gains):         J 0.1134, e_P 0.1014 m, e_psi 0.01099 rad, usage 1.001 (feasible)
# Gains: position.alpha[0] = 6.84688, position.alpha[1] = 7.96894, position.alpha[2] = 46.0164, position.beta[0] = 1.48715, position.beta[1] = 0.053882, position.beta[2] = 1.95373, yaw.alpha[0] = 2.71713, yaw.beta[0] = 0.0264274
# The nominal was tuned too (--nominal; a pole knob is the magnitude, pole i = -value): position.poles[0] = 1.73113 (was 1), position.poles[1] = 1.28803 (was 4), position.poles[2] = 8.54604 (was 15), position.poles[3] = 62.2738 (was 30), yaw.poles[0] = 1.82724 (was 15), yaw.poles[1] = 51.2432 (was 30)
# workbench verify in the study's scenario: PASS (23 of 23 checks pass)
name: pp_output_ism_tuned
description: PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta
  = 2 (Sec. 4.1.3); sliding-law gains and nominal poles tuned by workbench tune
airframe: ../../../../../models/jiang2019_servos.yaml
sample_time: 0.001
position:
  nominal:
    method: pole_placement
    poles: [-1.7311258627423474, -1.2880339877718685, -8.546044801724632, -62.27381021014378]
  ism:
    manifold: output
    law:
      type: second_order
      alpha: [6.846880335870416, 7.968939294163629, 46.01644098007037]
      beta: [1.4871456019910507, 0.053882013146077816, 1.9537320177694124]
    disturbance_rate_bound: 1.0
yaw:
  nominal:
    method: pole_placement
    poles: [-1.8272448513863655, -51.24322401272823]
  ism:
    manifold: output
    law: {type: second_order, alpha: 2.7171283083157594, beta: 0.026427387202137508}
    disturbance_rate_bound: 1.0
