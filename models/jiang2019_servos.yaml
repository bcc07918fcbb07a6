# Small unmanned helicopter of Jiang, Lin & Song (2019), "Novel integral sliding mode control
# for small-scale unmanned helicopters", J. Franklin Inst. 356, 2668-2689 (docs/paper-notes.md).
# Model of Section 2, Eqs. (1)-(11); parameters from Table 1.
# Format and validation: docs/files.md#airframe-file.
#
# This file: models/jiang2019.yaml (Table 1, numbers and comments unchanged) plus the actuators
# of a small (8 kg class) helicopter with digital servos: amplitude limits, servo dynamics, rate
# limits and the quantisation of a 12-bit PWM servo. The paper gives none of these; each number
# below says where it comes from, and most are plainly assumptions of the right order.
name: jiang2019_servos
description: "Jiang, Lin & Song (2019), Table 1; diagonal omega coefficient per docs/paper-notes.md#item-6; with assumed digital-servo actuators"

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

# Amplitude limits, rad. delta_col is the collective about hover: the model's hover trim is
# u_c = [0, 0, 0, 0] (Eqs. 35-36 at T_m = m g, w = 0; FeedbackLinearization.hover_trim), well inside
# every bound. Note: one design of the paper's study (designs/jiang2019/study.yaml) commands pedal
# angles of tens of rad; these limits are physical, so that design saturates here, on purpose.
actuator_limits:
  col: [-0.15, 0.30]             # rad (-8.6 to +17 deg about hover); assumption, the order of a small helicopter's collective range
  lon: [-0.30, 0.30]             # rad (+-17 deg); assumption, a generous cyclic blade-pitch range for a small helicopter
  lat: [-0.30, 0.30]             # rad (+-17 deg); assumption, as lon
  ped: [-0.50, 0.50]             # rad (+-29 deg); assumption, the order of a small tail rotor's pitch range

# Servos. Rate limit = servo arm speed x linkage ratio (blade-pitch travel / arm travel of +-60 deg
# = +-1.05 rad). Arm speeds are of the datasheet class of digital helicopter servos, about 0.1 s/60 deg
# (10.5 rad/s) loaded for the swashplate servos and 0.06 s/60 deg (17.5 rad/s) for a tail servo.
# Quantisation: 4096 counts of a 12-bit PWM command spread over the channel's travel above
# (upper - lower) / 4096 (assumption: the servo's full resolution spans exactly that travel).
actuators:
  col:
    time_constant: 0.03          # s; assumption, digital servo class (20-40 ms)
    rate_limit: 2.3              # rad/s; assumption, 10.5 rad/s x 0.45 / 2.09 (arm speed x linkage ratio, above)
    quantization: 1.1e-4         # rad; assumption, 0.45 rad / 4096 (12-bit over the col travel)
  lon:
    natural_frequency: 40.0      # rad/s; assumption, 2nd-order equivalent of a 35 ms servo (lag 2 zeta / wn = 35 ms)
    damping: 0.7                 # assumption, a well-damped position servo
    rate_limit: 3.0              # rad/s; assumption, 10.5 rad/s x 0.60 / 2.09 (arm speed x linkage ratio, above)
    quantization: 1.46e-4        # rad; assumption, 0.60 rad / 4096 (12-bit over the cyclic travel)
  lat:
    natural_frequency: 40.0      # rad/s; assumption, as lon (the swashplate servos are alike)
    damping: 0.7                 # assumption, as lon
    rate_limit: 3.0              # rad/s; assumption, as lon
    quantization: 1.46e-4        # rad; assumption, as lon
  ped:
    time_constant: 0.02          # s; assumption, a faster tail servo (digital servo class, 20-40 ms)
    rate_limit: 8.0              # rad/s; assumption, 17.5 rad/s x 1.0 / 2.09 = 8.4 (arm speed x linkage ratio, above)
    quantization: 2.44e-4        # rad; assumption, 1.0 rad / 4096 (12-bit over the pedal travel)
