# Sec. 4.1.1 of Jiang, Lin & Song (2019): pole placement (PP), no sliding mode.
name: pp
description: "Pole placement: position poles (-1, -4, -15, -30) per axis, yaw (-15, -30) (Sec. 4.1.1)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001            # s; the paper does not state it (docs/paper-notes.md#open-duration-sample-time: study default 1 ms)
position:
  nominal: {method: pole_placement, poles: [-1, -4, -15, -30]}   # gives K_Pe = -[1800 I, 2430 I, 679 I, 50 I]
yaw:
  nominal: {method: pole_placement, poles: [-15, -30]}            # gives K_psi_e = -[450, 45]
