# Not in the paper: LQR nominal gain + output ISM (Eq. 27) with the second-order law.
# Q weights the chain levels per axis (state weight), R = 1 per axis. Q was chosen by a
# short scan on the paper study (30 s, seed 0): Q = diag(1e4, 1e4, 2.5e3, 900) gives
# K1 = -100 and a slow loop (RMS 7.3 m); this Q gives K = -[3162.3, 4346.8, 1406.3, 113.2]
# per axis (k1 = sqrt(1e7)), closed-loop poles (-1.06, -3.16, -9.48, -99.5) and RMS 0.29 m.
name: lqr_output_ism
description: "LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha = beta = 2"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: lqr, Q: [1.0e+7, 1.0e+7, 1.0e+6, 1.0e+4], R: 1}
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
yaw:
  nominal: {method: lqr, Q: [202500, 1125], R: 1}   # K = -[450, 45]: the PP yaw gain (k1 = sqrt(q1), k2 = sqrt(q2 + 2 k1))
  ism:
    manifold: output
    law: {type: second_order, alpha: 2, beta: 2}
    disturbance_rate_bound: 1.0
