# Platform parameter sets (ductbot_control.core.params.PlatformParams; SI units).
# A set overrides the dataclass defaults; see docs/model.md for every value and its source.

# Table 1 with a slip-law reading of mu_x and a deliberate mu_y (docs/model.md).
default:
  L_m: 0.3
  a_m: 0.15
  w_m: 0.23
  r_m: 0.05
  I_kgm2: 0.19
  m_kg: 7.823
  mu_x: 0.5          # peak traction coefficient of the slip law
  mu_y: 0.3          # Table 1: 0.1 (see paper_literal)
  tau_max_nm: 0.95
  g_mps2: 9.81
  c_rr: 0.025        # not in paper: rolling resistance of a rubber wheel on sheet steel
  C_s: 5.0
  v_slip_reg_mps: 0.2
  v_sx_mps: 0.005
  v_sy_mps: 0.005
  J_side_kgm2: 0.0025
  l_arm_m: 0.25
  m_b_kg: 0.5
  m_1_kg: 0.6
  r_b_m: 0.12
  x_joint_m: 0.0

# Table 1 read literally: mu_x is the Coulomb resistance of Eq. (2), R_x = mu_x m g / 4 sum sgn,
# and mu_y = 0.1. The platform cannot accelerate at the torque limit (38.0 N < 38.4 N).
paper_literal:
  mu_x: 0.5
  mu_y: 0.1
  c_rr: 0.5          # Eq. (2): longitudinal resistance coefficient = mu_x
