# Sec. 4.1.5: "1st output ISM": the output manifold with the classic boundary-layer law
# rho = 1e4, epsilon = 1e-3 instead of the second-order law. Yaw uses G_psi = [0 1] =
# B_psi_e^T as Sec. 3.2 states ("regardless of the controller value"). In discrete time at
# Ts = 1 ms the yaw loop gain inside the layer is rho Ts / eps = 1e4 >> 2 (docs/paper-notes.md#fact-boundary-layer-yaw):
# `workbench verify` flags it.
name: first_order_output_ism
description: "PP + output ISM with the boundary-layer law rho = 1e4, eps = 1e-3 (Sec. 4.1.5)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}
  ism:
    manifold: output
    law: {type: boundary_layer, rho: 10000, epsilon: 0.001}
yaw:
  nominal: {method: pole_placement, poles: [-15, -30]}
  ism:
    manifold: projection
    law: {type: boundary_layer, rho: 10000, epsilon: 0.001}
