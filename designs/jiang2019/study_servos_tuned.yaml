# The servo study (study_servos.yaml: the paper's figure-8, wind, Delta and flapping on the
# airframe with servos, rate limits, quantisation and amplitude limits, ideal sensors) with
# PP and LQR + output ISM at the paper's numbers beside the numbers `workbench tune --nominal`
# certified in that study (tuned/servos/*: each file states its objective, constraints,
# optimiser, seed and metrics; they pass workbench verify --study study_servos.yaml). At the
# paper's sliding gains both designs saturate: the yaw law drives the pedal into a limit cycle
# (docs/realistic.md#servos). Paths are relative to this file.
name: jiang2019_servos_tuned
description: "Sec. 4 figure-8 with real servos: output ISM at the paper's numbers against the numbers workbench tune certified"
airframe: ../../models/jiang2019_servos.yaml

designs:
  - lqr_output_ism.yaml
  - tuned/servos/lqr_output_ism/lqr_output_ism_tuned.yaml
  - pp_output_ism.yaml
  - tuned/servos/pp_output_ism/pp_output_ism_tuned.yaml

scenario:
  duration: 30.0          # s; as study.yaml
  sample_time: 0.001
  substeps: 1
  flapping: true
  divergence_bound: 100.0
  reference:
    type: figure_eight
    smooth: null
  disturbances:
    uncertainty: paper
    seed: 0
  wind:
    mean: [5.0, 5.0]
    tau_c: 3.2
    sigma: 6.096
    rho: 0.5
    discretisation: exact
    seed: 0

metrics:
  window_start: 10.0

simulation:
  backend: compiled
  chunk: 1000
