# Sec. 4.1.6: backstepping + disturbance observers (BSDO), gains as printed.
name: bsdo
description: "Backstepping k = (1, 4, 15, 30), yaw (15, 30), observers k_f = 2 (Sec. 4.1.6)"
airframe: ../../models/jiang2019.yaml
sample_time: 0.001
position:
  backstepping: {gains: [1, 4, 15, 30]}
yaw:
  backstepping: {gains: [15, 30]}
observer: {k_f: 2}
