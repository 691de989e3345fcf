# Tracking-controller configuration (ductbot_control.core.controller.make_controller; SI units).
# ONE gain set for every scenario; reasoning, measurements and paper interpretations:
# docs/control.md. Scenario overrides: controller.gains in the scenario file.
backstepping:                 # Eqs. (16)-(17)
  k1: 2.0                     # [1/s]   e_x -> v_xc
  k2: 100.0                   # [1/m^2] e_y -> omega_c (times v_r): omega_n = v_r sqrt(k2) = 0.5 rad/s
  k3: 16.0                    # [1/m]   sin(e_yaw) -> omega_c (times v_r): zeta = k3 / (2 sqrt(k2)) = 0.8
  k4: 10.0                    # [1/s]   velocity loop of Eq. (17)
  resistance_velocity: commanded   # R-bar of Eq. (7) at v_c (commanded) or at the measured v
pd_backstepping:              # Eq. (18) as read in docs/control.md
  kp: [2.0, 100.0, 16.0]      # P gains on [e_x, e_y, sin e_yaw] = (k1, k2, k3): bumpless switch
  kd: [0.5, 10.0, 2.0]        # D gains on the low-passed derivatives [-, s/m^2, s/m]
  k4: 10.0                    # [1/s]
  derivative_cutoff_hz: 1.0   # first-order low-pass of the derivative, eta = 1 - exp(-2 pi f_c dt)
  resistance_velocity: commanded
icr_estimator:                # used when icr_x_mode = estimated; limit_m defaults to L/2
  omega_threshold_radps: 0.05 # update only while |omega| exceeds this
  time_constant_s: 2.0        # low-pass time constant of the estimate
