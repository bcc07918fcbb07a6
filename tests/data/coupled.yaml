# Test airframe (not from the paper): a plausible, larger helicopter with a non-zero
# product of inertia (Eq. 5), a coupled omega coefficient A and a fully coupled control
# matrix B (Eq. 9). Used by tests to exercise the off-diagonal paths of the model.
# Source of every number: invented for tests/test_airframe.py (and other tests), chosen
# to be of the same order as Table 1 of Jiang, Lin & Song (2019).
name: coupled_test
description: "Synthetic coupled airframe for tests (J_xz != 0, coupled A and B, with limits)"

mass: 12.0                       # kg; invented (Table 1 airframe: 8.2 kg)
gravity: 9.81                    # m/s^2; standard gravity

inertia:                         # kg m^2; Eq. (5): J = [[Jxx,0,-Jxz],[0,Jyy,0],[-Jxz,0,Jzz]]
  Jxx: 0.30                      # kg m^2; invented
  Jyy: 0.55                      # kg m^2; invented
  Jzz: 0.45                      # kg m^2; invented
  Jxz: 0.03                      # kg m^2; invented, non-zero product of inertia

thrust:                          # T_m = m (g - Z_w w - Z_col delta_col)
  Z_w: -0.85                     # 1/s; invented
  Z_col: -110.0                  # m/(rad s^2); invented

rotor:
  omega_coefficient:             # A of Eq. (9), 1/s; invented, with roll/pitch coupling
    - [-40.0, 3.5, 0.0]          # 1/s; invented
    - [-2.8, -22.0, 0.0]         # 1/s; invented
    - [0.0, 0.0, -1.2]           # 1/s; invented
  control_matrix:                # B of Eq. (9), 1/s^2, columns [col, lon, lat, ped]; invented, all non-zero
    - [12.0, 85.0, 1450.0, -6.0]   # 1/s^2; invented
    - [-9.0, 780.0, 60.0, 4.0]     # 1/s^2; invented
    - [-0.55, 15.0, -10.0, 120.0]  # 1/s^2; invented

flapping:
  tau_f: 0.08                    # s; invented (Eq. 38; paper airframe: 0.1 s)

actuator_limits:                 # rad; invented, each [lower, upper]
  col: [-0.25, 0.35]             # rad; invented
  lon: [-0.30, 0.30]             # rad; invented
  lat: [-0.30, 0.30]             # rad; invented
  ped: [-0.45, 0.45]             # rad; invented
