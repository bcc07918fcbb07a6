# Sec. 4.1.3: the paper's method, PP + output ISM, G = C (A + B K)^-1 (Eq. 27) for both
# subsystems (docs/paper-notes.md#fact-yaw-manifold), second-order law alpha = beta = 2.
name: pp_output_ism
description: "PP + output ISM, G = C (A+BK)^-1 (Eq. 27), second-order law alpha = beta = 2 (Sec. 4.1.3)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
yaw:
  nominal: {method: pole_placement, poles: [-15, -30]}
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
