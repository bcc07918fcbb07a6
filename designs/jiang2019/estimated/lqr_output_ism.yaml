# lqr_output_ism.yaml (the paper's gains) with a state estimator between the sensors and the
# law (docs/estimator.md): the realistic study's GNSS (10 Hz, 50 ms late) and AHRS/gyro (every
# sample) fused by two steady-state Kalman filters inside the controller's Function. Its
# schedule is study_realistic.yaml's: verify it with --study study_realistic.yaml.
name: lqr_output_ism_estimated
description: "LQR (Q = diag(1e7, 1e7, 1e6, 1e4) per axis, R = 1) + output ISM, alpha = beta = 2; state estimator (GNSS 10 Hz, 50 ms late; AHRS and gyro at 1 kHz)"
airframe: ../../../models/jiang2019.yaml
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
estimator:
  gnss:                   # as study_realistic.yaml's scenario.sensors (a ZED-F9P class RTK receiver)
    every: 100            # samples: 10 Hz at 1 kHz
    latency: 50           # samples: 50 ms
    position_sigma: 0.02  # m per axis
    velocity_sigma: 0.05  # m/s per axis
  ahrs:                   # as study_realistic.yaml
    attitude_sigma: 0.0087   # rad (0.5 deg)
    rate_sigma: 0.0055       # rad/s (BMI088 class)
  # process noise (design choices, docs/estimator.md#process-noise): the translational model
  # (Eq. 10 at the controller's thrust) misses the wind's force and the collective servo's lag;
  # the attitude model (Eq. 11 at the applied command) misses flapping and the cyclic servos
  acceleration_noise: 2.0          # m/s^2/sqrt(Hz)
  disturbance_drift: 5.0           # m/s^3/sqrt(Hz)
  angular_acceleration_noise: 50.0 # rad/s^2/sqrt(Hz)
  computation_delay: 1             # samples, as study_realistic.yaml
