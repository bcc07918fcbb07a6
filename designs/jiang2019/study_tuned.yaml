# The paper study (study.yaml: Sec. 4 of Jiang, Lin & Song (2019), the figure-8 of Eq. (39)
# under the wind of Sec. 4, Eq. (37) uncertainty, flapping) with the output-ISM designs at
# the paper's sliding gains (alpha = beta = 2, which violate Theorem 1) beside the gains
# `workbench tune` found in this study (tuned/ideal/*: each file states its objective,
# constraints, optimiser, seed and metrics; they pass workbench verify). PP + output ISM's
# tuned file also retunes its poles (`workbench tune --nominal`): with the paper's poles its
# nominal loop fails the lateral phase margin (35.9 deg < 45) whatever its sliding gains
# (docs/tuning.md). Paths are relative to this file.
name: jiang2019_tuned
description: "Sec. 4 figure-8: output ISM at the paper's sliding gains against the gains workbench tune certified"
airframe: ../../models/jiang2019.yaml

designs:
  - lqr_output_ism.yaml
  - tuned/ideal/lqr_output_ism/lqr_output_ism_tuned.yaml
  - hinf_output_ism.yaml
  - tuned/ideal/hinf_output_ism/hinf_output_ism_tuned.yaml
  - pp_output_ism.yaml
  - tuned/ideal/pp_output_ism/pp_output_ism_tuned.yaml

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
