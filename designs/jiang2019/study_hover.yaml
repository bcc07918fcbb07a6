# Hover under the wind of Sec. 4 of Jiang, Lin & Song (2019): the paper's airframe (Table 1),
# lumped disturbances (Eq. 37), flapping (Eq. 38) and wind, with the reference held at the
# origin. The issue "workbench tune" measured the paper's output ISM here: a limit cycle of
# about 0.2 m with alpha = beta = 2, under a millimetre with gains that satisfy Theorem 1
# with a margin. Paths are relative to this file.
name: jiang2019_hover
description: "Hover at the origin under the wind of Sec. 4, flapping and Eq. (37) uncertainty"
airframe: ../../models/jiang2019.yaml

designs:
  - pp_output_ism.yaml          # Sec. 4.1.3 (the paper's method)
  - lqr_output_ism.yaml         # workbench variant: LQR nominal gain + output ISM
  - hinf_output_ism.yaml        # workbench variant: H-infinity nominal gain + output ISM

scenario:
  duration: 30.0          # s; as study.yaml
  sample_time: 0.001      # s; as study.yaml
  substeps: 1
  flapping: true          # Eq. (38)
  divergence_bound: 100.0 # m
  reference:
    type: hover
    position: [0.0, 0.0, 0.0]
    psi: 0.0
  disturbances:
    uncertainty: paper    # Delta as printed after Eq. (37)
    seed: 0
  wind:                   # Sec. 4, as study.yaml
    mean: [5.0, 5.0]
    tau_c: 3.2
    sigma: 6.096
    rho: 0.5
    discretisation: exact
    seed: 0

metrics:
  window_start: 10.0      # s; as study.yaml

montecarlo:               # as study.yaml
  uncertainty: random
  perturbations:
    mass: 0.10
    inertia: 0.10
    Z_w: 0.10
    Z_col: 0.10
    omega_coefficient: 0.10
    control_matrix: 0.10
    tau_f: 0.10
