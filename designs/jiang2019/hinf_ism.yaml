# Sec. 4.1.4: H-infinity nominal gain + classic ISM (G = B^T). The H-inf problem per
# docs/paper-notes.md#fact-hinf-gain: disturbance on the unmatched channel (e_P2), z = [Q e; u], Q = diag(100, 100,
# 50, 30) per axis as an output weight, R = 1. gamma = 91.124 reproduces the printed gain
# [865, 1576.4, 654.5, 50.1] (applied negated, docs/paper-notes.md#item-7) to 0.03 %; the optimal
# gamma is 85.598. The yaw channel has only matched disturbance: pole placement as in PP.
name: hinf_ism
description: "H-infinity (gamma = 91.124) + ISM with G = B^T, alpha = beta = 2 (Sec. 4.1.4)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: hinf, Q: [100, 100, 50, 30], R: 1, gamma: 91.124, disturbance: unmatched}
  ism:
    manifold: projection
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
yaw:
  nominal: {method: pole_placement, poles: [-15, -30]}
  ism:
    manifold: projection
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
