# Not in the paper: LQR nominal gain + output ISM (Eq. 27) with the second-order law.
# Q weights the chain levels per axis (state weight), R = 1 per axis.
name: lqr_output_ism
description: "LQR (Q = diag(1e4, 1e4, 2.5e3, 900) per axis, R = 1) + output ISM, alpha = beta = 2"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: lqr, Q: [10000, 10000, 2500, 900], R: 1}
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
yaw:
  nominal: {method: lqr, Q: [225, 9], R: 1}
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
