# Sec. 4.1.2: PP + classic ISM by projection, G_P = B_Pe^T, G_psi = B_psi_e^T,
# second-order sliding law (Eq. 23) with alpha = beta = 2.
name: pp_ism
description: "PP + ISM with G = B^T and the second-order sliding law alpha = beta = 2 (Sec. 4.1.2)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}
  ism:
    manifold: projection
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0   # C_d (Assumption 3), m/s^3: the paper gives none; stated here for Theorem 1
yaw:
  nominal: {method: pole_placement, poles: [-15, -30]}
  ism:
    manifold: projection
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
