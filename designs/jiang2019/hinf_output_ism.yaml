# Not in the paper: the H-infinity nominal gain of Sec. 4.1.4 with the output manifold
# (Eq. 27) instead of the projection: constant disturbances are removed from the outputs
# (Theorem 2). The H-inf bound holds for the nominal loop A + B K only: with the output
# manifold the equivalent control reshapes the disturbance path (verify reports both).
name: hinf_output_ism
description: "H-infinity (gamma = 91.124) + output ISM, alpha = beta = 2"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: hinf, Q: [100, 100, 50, 30], R: 1, gamma: 91.124, disturbance: unmatched}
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
