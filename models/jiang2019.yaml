# Small unmanned helicopter of Jiang, Lin & Song (2019), "Novel integral sliding mode control
# for small-scale unmanned helicopters", J. Franklin Inst. 356, 2668-2689 (docs/paper-notes.md).
# Model of Section 2, Eqs. (1)-(11); parameters from Table 1.
# Format and validation: docs/files.md#airframe-file.
name: jiang2019
description: "Jiang, Lin & Song (2019), Table 1; diagonal omega coefficient per docs/paper-notes.md#item-6"

mass: 8.2                        # kg; Table 1 "Mass of unmanned helicopter 8.2 kg"
gravity: 9.8                     # m/s^2; Table 1 "Acceleration of gravity 9.8 m/s2"

inertia:                         # kg m^2; Eq. (5), Table 1 "diag(0.18 0.34 0.28) kg m2"
  Jxx: 0.18                      # kg m^2; Table 1
  Jyy: 0.34                      # kg m^2; Table 1
  Jzz: 0.28                      # kg m^2; Table 1
  Jxz: 0.0                       # kg m^2; Table 1 gives a diagonal J, so J_xz = 0

thrust:                          # T_m = m (g - Z_w w - Z_col delta_col), after Eq. (11)
  Z_w: -0.7615                   # 1/s; Table 1 "Linkage gain ratio of Tm to w"
  Z_col: -131.4125               # m/(rad s^2); Table 1 "Linkage gain ratio of Tm to delta_col"

rotor:                           # M_b = J (A omega + B u_c), Eq. (9)
  omega_coefficient:             # A, 1/s; Table 1 diag(-48.1757, -25.5048, -0.9808), docs/paper-notes.md#item-6
    - [-48.1757, 0.0, 0.0]       # 1/s; Table 1 / docs/paper-notes.md#item-6 (roll row)
    - [0.0, -25.5048, 0.0]       # 1/s; Table 1 / docs/paper-notes.md#item-6 (pitch row)
    - [0.0, 0.0, -0.9808]        # 1/s; Table 1 / docs/paper-notes.md#item-6 (yaw row)
  control_matrix:                # B, 1/s^2, columns u_c = [col, lon, lat, ped]; Table 1, docs/paper-notes.md#item-6
    - [0.0, 0.0, 1689.5, 0.0]    # 1/s^2; Table 1 / docs/paper-notes.md#item-6 (L_lat = 1689.5)
    - [0.0, 894.5, 0.0, 0.0]     # 1/s^2; Table 1 / docs/paper-notes.md#item-6 (M_lon = 894.5)
    - [-0.3705, 0.0, 0.0, 135.8] # 1/s^2; Table 1 / docs/paper-notes.md#item-6 (N_col = -0.3705, N_ped = 135.8)

flapping:
  tau_f: 0.1                     # s; Sec. 4, Eq. (38): "tau_f = 0.1 is the main rotor's dynamics time constant"

# actuator_limits: deliberately absent. The paper gives no actuator (command) limits,
# so none are assumed here; designs and simulations run unsaturated for this airframe.
