# The study of Sec. 4 of Jiang, Lin & Song (2019) (designs/jiang2019/study.yaml: the same
# designs, reference, wind, Delta, duration and Ts = 1 ms) with real actuators and ideal
# sensors: the airframe with servos, rate limits, quantisation and amplitude limits
# (models/jiang2019_servos.yaml; the designs are synthesised on it, so their controllers
# carry those limits and their anti-windup). Between the paper's world (study.yaml) and the
# realistic one (study_realistic.yaml, which adds the IMU/AHRS, the 10 Hz RTK-GNSS and the
# computation delay): what the servos alone do to a design (docs/realistic.md#servos).
name: jiang2019_servos
description: "Sec. 4 of Jiang, Lin & Song (2019) with the servos, rate limits, quantisation and amplitude limits of a small helicopter, ideal sensors"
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
  duration: 30.0          # s; not stated in the paper: take-off plus one 23 s figure-8 (docs/paper-notes.md#open-duration-sample-time)
  sample_time: 0.001      # s; not stated in the paper; must equal every design's sample_time
  substeps: 1             # RK4 steps per controller sample (plant step 1 ms)
  flapping: true          # Eq. (38), tau_f = 0.1 s
  divergence_bound: 100.0 # m; a position error above it ends the run (reported, not hidden)
  reference:
    type: figure_eight    # Eq. (39) literally: the velocity jumps by 5.46 m/s at t = 7 s
    smooth: null          # e.g. 3.0: a C^4 blend over [7, 10] s (a workbench option; 48 deg, 1.5 g at most; 1.0 is refused: 3.95 g at a 75 deg tilt)
  disturbances:
    uncertainty: paper    # Delta as printed after Eq. (37) ("0165" read as 0.165)
    seed: 0               # used only by uncertainty: random
  wind:                   # Sec. 4: d_wind = [5, 5] + d_r, d_r' = -d_r/tau_c + rho q
    mean: [5.0, 5.0]      # m/s, body x_b, y_b
    tau_c: 3.2            # s
    sigma: 6.096          # m/s (20 ft/s)
    rho: 0.5
    discretisation: exact # the paper is silent; q as continuous white noise, exact discretisation
    seed: 0               # the paper's realisation (Fig. 2) is not available; stated with every result

metrics:
  window_start: 10.0      # s; the post-transient RMS starts here (after the t = 7 s switch)

simulation:
  backend: compiled       # compiled | vm | python
  chunk: 1000             # samples per call of the compiled rollout

published:
  source: "Jiang, Lin & Song (2019), Table 2, RMS of the position tracking error (m), in the ideal world of the paper (shown for reference only)"
  rms_position_error:
    pp: 2.151
    pp_ism: 1.954
    pp_output_ism: 0.453
    hinf_ism: 3.114
    bsdo: 0.584

montecarlo:               # `workbench montecarlo`: robustness over Delta, wind and airframe
  uncertainty: random     # Delta uniform on (-0.5, 0.5) per sample (Sec. 4)
  perturbations:          # relative half-widths: factor uniform on (1 - f, 1 + f), per entry
    mass: 0.10
    inertia: 0.10
    Z_w: 0.10
    Z_col: 0.10
    omega_coefficient: 0.10
    control_matrix: 0.10
    tau_f: 0.10
