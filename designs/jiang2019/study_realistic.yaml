# The paper's study (designs/jiang2019/study.yaml: the same eight designs, reference, wind,
# Delta, duration and Ts = 1 ms) in a realistic world: the airframe with servos, rate limits,
# quantisation and amplitude limits (models/jiang2019_servos.yaml; the designs are synthesised
# on it, so their controllers carry those limits and their anti-windup, docs/design.md#anti-windup),
# and the sensors and timing of a small helicopter's autopilot (scenario.sensors).
# Results and what they mean: docs/realistic.md. Paths are relative to this file.
#
# Every number of scenario.sensors says beside it where it comes from: a datasheet class, or
# "assumption". The measurement model is the workbench's (white noise + constant bias + hold +
# latency per group, workbench/simulation/sensors.py): no estimator fuses GNSS with the IMU, so
# position and velocity reach the controller as raw 10 Hz GNSS fixes, held between fixes. A real
# autopilot's estimator would interpolate them with the accelerometers; this is the pessimistic
# side (assumption).
name: jiang2019_realistic
description: "Sec. 4 of Jiang, Lin & Song (2019) with servos, rate limits, quantisation, amplitude limits, IMU/AHRS, RTK-GNSS at 10 Hz and one sample of computation delay"
airframe: ../../models/jiang2019_servos.yaml   # Table 1 + assumed digital servos; used for every design and as the plant

designs:
  - pp.yaml                     # Sec. 4.1.1
  - pp_ism.yaml                 # Sec. 4.1.2
  - pp_output_ism.yaml          # Sec. 4.1.3 (the paper's method)
  - hinf_ism.yaml               # Sec. 4.1.4
  - first_order_output_ism.yaml # Sec. 4.1.5
  - bsdo.yaml                   # Sec. 4.1.6
  - lqr_output_ism.yaml         # workbench variant: LQR nominal gain + output ISM
  - hinf_output_ism.yaml        # workbench variant: H-infinity nominal gain + output ISM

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

published:
  source: "Jiang, Lin & Song (2019), Table 2, RMS of the position tracking error (m), in the ideal world of the paper (shown for reference only)"
  rms_position_error:
    pp: 2.151
    pp_ism: 1.954
    pp_output_ism: 0.453
    hinf_ism: 3.114
    bsdo: 0.584
