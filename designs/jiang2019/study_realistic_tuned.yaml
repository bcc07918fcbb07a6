# The realistic world of study_realistic.yaml (servos, rate limits, quantisation, IMU/AHRS,
# 10 Hz RTK-GNSS 50 ms late, one sample of computation delay), with the output ISMs in three
# forms each: the paper's numbers reading the raw sensors, the paper's numbers with the
# state estimator (docs/estimator.md), and the numbers workbench tune certified in this world
# with the estimator (designs/jiang2019/tuned/realistic/, docs/tuning.md#results). The
# scenario is study_realistic.yaml's, key for key. Paths are relative to this file.
name: jiang2019_realistic_tuned
description: "Sec. 4 figure-8 in the realistic world: output ISM reading raw sensors, with the state estimator, and tuned with it"
airframe: ../../models/jiang2019_servos.yaml   # as study_realistic.yaml

designs:
  - lqr_output_ism.yaml                                           # raw sensors, the file's numbers
  - estimated/lqr_output_ism.yaml                                 # + state estimator
  - tuned/realistic/lqr_output_ism/lqr_output_ism_tuned.yaml      # + estimator, tuned in this world
  - pp_output_ism.yaml
  - estimated/pp_output_ism.yaml
  - tuned/realistic/pp_output_ism/pp_output_ism_tuned.yaml
  - hinf_output_ism.yaml
  - estimated/hinf_output_ism.yaml
  - tuned/realistic/hinf_output_ism/hinf_output_ism_tuned.yaml    # gains only (--nominal does not tune H-infinity)
scenario:
  duration: 30.0          # s; as study.yaml
  sample_time: 0.001      # s; as study.yaml (1 kHz controller)
  substeps: 1             # as study.yaml
  flapping: true          # Eq. (38), as study.yaml
  divergence_bound: 100.0 # m; as study.yaml
  reference:
    type: figure_eight    # Eq. (39), as study.yaml (the literal velocity jump at t = 7 s)
    smooth: null
  disturbances:
    uncertainty: paper    # as study.yaml
    seed: 0
  wind:                   # as study.yaml (Sec. 4)
    mean: [5.0, 5.0]
    tau_c: 3.2
    sigma: 6.096
    rho: 0.5
    discretisation: exact
    seed: 0
  sensors:
    # GNSS position, RTK class is assumed (not standard GNSS): u-blox ZED-F9P class, RTK
    # horizontal accuracy 0.01 m + 1 ppm CEP (datasheet), i.e. sigma ~ 0.0085 m per axis at a
    # short baseline (CEP = 1.1774 sigma for a circular normal).
    position:
      sigma: 0.02         # m per axis; assumption: about twice the ZED-F9P RTK CEP figure above (baseline ppm, multipath, the weaker vertical)
      bias: 0.0           # m; assumption: an RTK fixed solution, no offset
      every: 100          # samples at 1 kHz = 10 Hz; assumption: a common RTK output rate (the ZED-F9P class allows up to 20 Hz RTK, datasheet)
      latency: 50         # samples = 50 ms; assumption: the order of a receiver's solution latency plus the serial link
    velocity:
      sigma: 0.05         # m/s per axis; ZED-F9P class velocity accuracy 0.05 m/s (datasheet)
      bias: 0.0           # m/s; assumption: Doppler velocity has no offset
      every: 100          # 10 Hz; as position (same receiver)
      latency: 50         # 50 ms; as position (same receiver)
    attitude:
      sigma: 0.0087       # rad (0.5 deg), white at every sample; assumption: the order of a small autopilot's AHRS attitude error
      bias: [0.0087, -0.0087, 0.0087]   # rad (0.5 deg per axis, signs chosen); assumption: AHRS misalignment / heading error
      every: 1            # every sample; assumption: the estimator's output is read by the 1 kHz loop
      latency: 0          # assumption: the attitude estimate is as fresh as the gyro sample
    body_rates:
      sigma: 0.0055       # rad/s per axis; BMI088 class gyro noise density 0.014 deg/s/sqrt(Hz) (datasheet) x sqrt(500 Hz) = 0.31 deg/s (white noise up to Nyquist at 1 kHz)
      bias: [0.002, -0.002, 0.001]      # rad/s (~0.1 deg/s); assumption: the residual after the start-up gyro calibration (the BMI088 class zero-rate offset before it is up to 1 deg/s, datasheet)
      every: 1            # 1 kHz; assumption: the gyro is sampled at the loop rate (BMI088 class gyros output up to 2 kHz, datasheet)
      latency: 0          # assumption
    computation_delay: 1  # samples; assumption: one sample of computation (the command of sample k is applied at k + 1)
    seed: 0               # assumption: the first realisation of the sensor noise (its own stream, apart from the wind's)

metrics:
  window_start: 10.0      # s; as study.yaml

simulation:
  backend: compiled
  chunk: 1000

